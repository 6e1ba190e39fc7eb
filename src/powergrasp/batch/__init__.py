"""Evaluate a whole table of grasps: every row analysed and optimised, on all local cores or a Dask cluster.

Python::

    from powergrasp.batch import evaluate
    table = evaluate("grasps.jsonl", hand="hand.urdf", settings="settings.yaml", tol=2e-3)   # pyarrow.Table
    df = evaluate(rows, hand="hand.urdf", settings={"load": {"force": [0, 0, -5]}}, as_pandas=True)

The command line (``powergrasp batch``) writes the same table to a Parquet file chunk by chunk (:func:`run`),
resumable. Columns: ``docs/batch.md``; the input table: :mod:`powergrasp.batch.rows`; one row:
:mod:`powergrasp.batch.worker`; the engines: :mod:`powergrasp.batch.engines`; the files: :mod:`powergrasp.batch.store`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

from ..errors import InputError

__all__ = ["evaluate", "run", "make_job", "summary", "BatchResult", "DEFAULT_CHUNK", "quality_columns"]

DEFAULT_CHUNK = 64
"""Rows per chunk (one task, one chunk file)."""


QUALITY_COLUMNS = ("force_closure", "epsilon_l1", "epsilon_linf")


def quality_columns(job=None) -> tuple[str, ...]:
    """The quality-metric columns of a job (``quality=True``), else none."""
    return QUALITY_COLUMNS if job is not None and job.quality else ()


def _settings_doc(settings: Any) -> tuple[dict, str]:
    """The settings document and its name: a contacts file without contacts (path), a mapping, or ``None``."""
    from ..spec import _document
    from ..yamlio import read_text

    if settings is None:
        return {}, "<settings>"
    if isinstance(settings, dict):
        return dict(settings), "<settings>"
    src = os.fspath(settings)
    doc = _document(read_text(src, src), src)
    return doc, src


def make_job(hand: str | os.PathLike[str], settings: Any = None, *, folder: str | os.PathLike[str] = ".",
             source: str = "<rows>", tol: float = 1e-4, max_load: bool = True, backend: str | None = None,
             quality: bool = False):
    """The :class:`~powergrasp.batch.worker.Job` of a batch, its settings checked (a contacts file without
    contacts: defaults, actuated, root, transmission, torque_limits, load, configuration shared by every row; not
    ``simulate``'s history or controller, which a batch does not read)."""
    from ..models import resolve_hand
    from ..spec import parse_document
    from .rows import NOT_READ_KEYS, NOT_READ_MESSAGE
    from .worker import Job

    if not (isinstance(tol, (int, float)) and math.isfinite(tol) and tol >= 0):
        raise InputError(f"must be a finite number >= 0, got {tol}", field="--tol")
    doc, src = _settings_doc(settings)
    if doc.get("contacts") is not None:
        raise InputError("a settings file has no contacts: each row gives its own or they are found from its object",
                         file=src, field="contacts")
    for key in NOT_READ_KEYS:
        if doc.get(key) is not None:
            raise InputError(NOT_READ_MESSAGE, file=src, field=key)
    base = os.path.dirname(os.path.abspath(src)) if src != "<settings>" else os.path.abspath(folder)
    parse_document(dict(doc), src, base, contacts_required=False)  # every field checked once, here
    hand_path = resolve_hand(hand)
    hand_text = os.path.abspath(hand_path) if os.path.exists(str(hand_path)) else str(hand_path)
    return Job(hand=hand_text, settings=doc, settings_source=src, folder=os.path.abspath(folder), source=source,
               tol=float(tol), max_load=max_load, backend=_job_backend(backend), quality=quality)


def _job_backend(backend: str | None) -> str:
    """The one backend of every worker of a batch: ``auto`` (or ``None``, the environment's choice) is decided here,
    once, as numba when it can be imported (the workers wait for, or do, its compilation), else numpy. Every row
    then comes from the same kernels, whatever the engine and the number of workers: with ``auto`` left to each
    worker, one that starts while the compiled kernels are being built would answer with the numpy kernels, whose
    numbers agree with numba's to round-off only."""
    from ..backend import env_backend, numba_available, resolve_backend

    name = (env_backend() or "auto") if backend is None else str(backend).strip().lower()
    if name == "auto":
        return "numba" if numba_available() else "numpy"
    return resolve_backend(name)


def _chunks(rows: list, size: int, skip: set[int]) -> Iterator[tuple[int, int, list]]:
    for k, start in enumerate(range(0, len(rows), size)):
        if k not in skip:
            yield k, start, rows[start : start + size]


@dataclass
class BatchResult:
    """What :func:`run` did: the table written, its size, how many chunks were computed now."""

    table: Any = field(repr=False)
    computed: int = 0
    resumed: int = 0
    first_failure: dict | None = None


class FailFast(Exception):
    """A row was not ``ok`` and ``fail_fast`` was asked (carries the record)."""

    def __init__(self, record: dict, row: int):
        self.record, self.row = record, row
        super().__init__(record.get("message", ""))


def _join_extra(table: Any, extra: Any) -> Any:
    import pyarrow as pa

    tab = table.drop(["row"]) if "row" in table.column_names else table
    if extra is None:
        return tab
    cols = {name: tab.column(name) for name in tab.column_names}
    for name in extra.column_names:
        key = name if name not in cols else f"input.{name}"
        cols[key] = extra.column(name)
    return pa.table(cols)


def run(table, job, *, engine: Any = None, chunk_size: int = DEFAULT_CHUNK, output: str | os.PathLike[str] | None = None,
        resume: bool = False, overwrite: bool = False, fail_fast: bool = False,
        progress: Callable[[int], None] | None = None) -> BatchResult:
    """Evaluate every row of ``table`` (:class:`~powergrasp.batch.rows.Table`) with ``job``.

    Args:
        engine: From :func:`~powergrasp.batch.engines.make_engine` (default: this process).
        chunk_size: Rows per chunk.
        output: The Parquet file to write (chunk by chunk in ``<output>.parts/``, assembled at the end);
            ``None``: the table is only returned.
        resume: Continue the run whose parts folder is there (only the chunks not written are computed).
        overwrite: Replace an existing output (and an earlier run's parts).
        fail_fast: Stop at the first row whose status is not ``ok`` (:class:`FailFast`).
        progress: Called with the number of rows finished each time a chunk finishes.

    Returns:
        The :class:`BatchResult`; its table has one row per input row, in input order, the computed columns then
        the carried-through ones.
    """
    import pyarrow as pa

    from .engines import SerialEngine
    from .store import Store, file_digest, records_table, schema
    if not isinstance(chunk_size, int) or chunk_size < 1:
        raise InputError(f"must be an integer >= 1, got {chunk_size}", field="--chunk-size")
    engine = engine or SerialEngine()
    columns = _columns(job)
    sch = schema(columns, quality_columns(job))
    n_rows = len(table.rows)
    n_chunks = (n_rows + chunk_size - 1) // chunk_size
    store = None
    done: set[int] = set()
    if output is not None:
        manifest = {"table": table.source, "table_sha256": file_digest(table.source) if os.path.isfile(table.source)
                    else None, "rows": n_rows, "chunk_size": chunk_size, "job": job.key, "columns": list(sch.names)}
        store = Store.open(output, manifest, sch, resume=resume, overwrite=overwrite)
        done = store.done() & set(range(n_chunks))
    results: dict[int, Any] = {}
    finished = [sum(min(chunk_size, n_rows - k * chunk_size) for k in done)]
    if progress is not None and finished[0]:
        progress(finished[0])

    def on_done(k: int, start: int, records: list) -> None:
        if fail_fast:
            for j, r in enumerate(records):
                if r["status"] != "ok":
                    raise FailFast(r, start + j)
        if store is not None:
            store.write_chunk(k, records, start)
        else:
            results[k] = records_table(records, start, sch)
        finished[0] += len(records)
        if progress is not None:
            progress(finished[0])

    engine.run(job, _chunks(table.rows, chunk_size, done), on_done)
    if store is not None:
        tab = store.read_all(n_chunks)
    else:
        tab = pa.concat_tables([results[k] for k in range(n_chunks)]) if n_chunks else sch.empty_table()
    final = _join_extra(tab, table.extra)
    if store is not None:
        store.assemble(final, overwrite)
    return BatchResult(final, computed=n_chunks - len(done), resumed=len(done))


def _columns(job) -> tuple[str, ...]:
    """D's column names of the job (the torque columns), from its context loaded here (a bad hand: the batch's
    error, not every row's)."""
    from .worker import context

    return context(job).columns


def evaluate(rows, *, hand: str | os.PathLike[str], settings: Any = None, tol: float = 1e-4, workers: int | None = 0,
             scheduler: str | None = None, chunk_size: int = DEFAULT_CHUNK, as_pandas: bool = False,
             folder: str | os.PathLike[str] | None = None, max_load: bool = True, backend: str | None = None,
             quality: bool = False) -> Any:
    """Evaluate grasps: a table file (JSON Lines, Parquet) or a list of row mappings.

    Args:
        rows: A path, or mappings with ``grasp_id``, ``configuration``, ``hand_pose``, ``object`` and optionally
            ``contacts`` and ``load`` (other keys are carried through; a row that gives a key only the settings
            give, or one of ``simulate``'s, is an ``input_error``: :data:`powergrasp.batch.rows.REFUSED_KEYS`).
        hand: The URDF file or model name.
        settings: A contacts file without contacts (path) or its mapping (shared by every row).
        tol: Largest link-object gap counted as contact, for rows without contacts [length].
        workers: 0 (default): in this process; ``None``: every core; n: n local processes.
        scheduler: A Dask scheduler's address (then ``workers`` is ignored).
        folder: Where relative mesh paths of rows given in Python are resolved (default: the current folder).
        as_pandas: Return a ``pandas.DataFrame`` instead of a ``pyarrow.Table``.
        quality: Add ``force_closure``, ``epsilon_l1``, ``epsilon_linf`` (:func:`powergrasp.quality.classic`).

    Returns:
        One row per input row, in order: ``grasp_id``, ``status``, ``message``, ``n``, ``m``, ``rank_G``, ``g``,
        ``q``, ``h``, ``feasible``, ``converged``, ``V``, ``min_margin``, ``limiting_contact``,
        ``limiting_constraint``, ``tau[<joint>]``..., ``max_load``, ``max_load_limiting``, ``warnings``,
        ``time_s``, then the carried-through columns.
    """
    from .engines import make_engine
    from .rows import read_table, rows_table

    if isinstance(rows, (str, os.PathLike)):
        table = read_table(rows)
    else:
        table = rows_table(list(rows), None if folder is None else os.fspath(folder))
    job = make_job(hand, settings, folder=table.folder, source=table.source, tol=tol, max_load=max_load,
                   backend=backend, quality=quality)
    engine = make_engine(workers, scheduler)
    try:
        res = run(table, job, engine=engine, chunk_size=chunk_size)
    finally:
        close = getattr(engine, "close", None)
        if close is not None:
            close()
    return res.table.to_pandas() if as_pandas else res.table


def summary(table: Any) -> dict:
    """Counts by status and the distributions (min, 5 %, median, 95 %, max) of h, V and the smallest margin."""
    import numpy as np

    status = table.column("status").to_pylist()
    counts = {s: status.count(s) for s in ("ok", "input_error", "infeasible", "error")}
    out: dict[str, Any] = {"rows": len(status), "status": counts}
    for name in ("h", "V", "min_margin"):
        vals = np.array([v for v in table.column(name).to_pylist() if v is not None], dtype=float)
        if vals.size:
            q = np.quantile(vals, [0.0, 0.05, 0.5, 0.95, 1.0])
            out[name] = {"count": int(vals.size), "min": q[0], "p5": q[1], "median": q[2], "p95": q[3], "max": q[4]}
        else:
            out[name] = {"count": 0}
    t = np.array(table.column("time_s").to_pylist(), dtype=float)
    out["time_s"] = float(t.sum()) if t.size else 0.0
    return out

