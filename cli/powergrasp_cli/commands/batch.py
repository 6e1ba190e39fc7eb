"""``powergrasp batch``: evaluate a table of grasps (JSON Lines or Parquet) into a Parquet file, on every core or Dask."""

from __future__ import annotations

import sys
from typing import Any

import typer

from powergrasp.errors import InputError, PowerGraspError

from ..common import HAND_HELP, Table, err, out, print_json, styled
from ._args import JSON, QUIET, VERBOSE, finite


def register(app: typer.Typer) -> None:
    app.command("batch")(batch_cmd)


_BACKENDS = ("auto", "numba", "numpy")


def batch_cmd(
    hand: str = typer.Argument(..., help=HAND_HELP),
    grasps: str = typer.Argument(..., help="Grasps table: JSON Lines (.jsonl) or Parquet, one grasp per row."),
    output: str = typer.Option(..., "-o", "--output", help="Results Parquet file (one row per grasp, input order)."),
    settings: str = typer.Option(None, "--settings",
                                 help="A contacts file without contacts, shared by every row: defaults, actuated, root, "
                                      "transmission, torque_limits, load, a base configuration."),
    tol: float = typer.Option(1e-4, "--tol", callback=finite,
                              help="Largest link-object gap counted as contact, rows without contacts (URDF unit)."),
    workers: int = typer.Option(None, "--workers", help="Local worker processes (default: every core; 0: this one)."),
    scheduler: str = typer.Option(None, "--scheduler", help="Dask scheduler address (tcp://host:8786): run there."),
    chunk_size: int = typer.Option(64, "--chunk-size", help="Rows per chunk (one task, one file of the parts folder)."),
    resume: bool = typer.Option(False, "--resume", help="Continue an interrupted run (its <output>.parts folder)."),
    overwrite: bool = typer.Option(False, "--overwrite", "--force", help="Replace the output and earlier partial results."),
    fail_fast: bool = typer.Option(False, "--fail-fast", help="Stop at the first row that is not ok (its exit code)."),
    max_load: bool = typer.Option(True, "--max-load/--no-max-load",
                                  help="Largest multiple of the load each grasp resists (one conic solve per row)."),
    backend: str = typer.Option("auto", "--backend", help="Kernel backend of the workers: auto, numba or numpy."),
    quality: bool = typer.Option(False, "--quality", help="Add force_closure, epsilon_l1, epsilon_linf (classic metrics)."),
    json_out: bool = JSON,
    quiet: bool = QUIET,
    verbose: bool = VERBOSE,
) -> None:
    """Evaluate every grasp of a table: analysis, optimal forces, torques, margins, max load; Parquet out."""
    from powergrasp.batch import FailFast, make_job, run, summary
    from powergrasp.batch.engines import make_engine
    from powergrasp.batch.rows import read_table
    from powergrasp.output import check_output

    if backend not in _BACKENDS:
        raise InputError(f"must be one of {', '.join(_BACKENDS)}, got {backend!r}", field="--backend")
    if chunk_size < 1:
        raise InputError(f"must be >= 1, got {chunk_size}", field="--chunk-size")
    if workers is not None and workers < 0:
        raise InputError(f"must be >= 0, got {workers}", field="--workers")
    if not tol >= 0:
        raise InputError(f"must be >= 0, got {tol:g}", field="--tol")
    check_output(output, "-o", overwrite or resume, suffix=(".parquet", ".pq"))
    table = read_table(grasps)
    job = make_job(hand, settings, folder=table.folder, source=table.source, tol=tol, max_load=max_load,
                   backend=backend, quality=quality)
    engine = make_engine(workers, scheduler)
    where = f"Dask at {scheduler}" if scheduler else f"{engine.workers} {engine.name} worker(s)"
    err.print(f"{len(table.rows)} rows, {where}", soft_wrap=True)
    try:
        with _progress(len(table.rows)) as tick:
            res = run(table, job, engine=engine, chunk_size=chunk_size, output=output, resume=resume,
                      overwrite=overwrite, fail_fast=fail_fast, progress=tick)
    except FailFast as exc:
        r = exc.record
        code = {"input_error": 2, "infeasible": 3}.get(r["status"], 1)
        raise _RowError(f"row {exc.row} ({r['grasp_id']}): {r['status']}: {r['message']}", code) from None
    except KeyboardInterrupt:
        err.print(f"interrupted: the finished chunks are kept in {output}.parts; run again with --resume",
                  soft_wrap=True)
        raise
    finally:
        close = getattr(engine, "close", None)
        if close is not None:
            close()
    s = summary(res.table)
    if json_out:
        print_json({"written": output, "resumed_chunks": res.resumed, "summary": s})
        return
    _render(s)
    note = f" ({res.resumed} chunk(s) from the earlier run)" if res.resumed else ""
    err.print(f"{s['rows']} rows written to {output}{note}", soft_wrap=True)


class _RowError(PowerGraspError):
    """``--fail-fast``: the first row that is not ok, with its exit code."""

    def __init__(self, message: str, code: int):
        super().__init__(message)
        self.exit_code = code


class _progress:
    """A rich progress bar (rows/s, ETA) on a terminal's stderr; nothing otherwise."""

    def __init__(self, total: int):
        self.total = total
        self.bar: Any = None

    def __enter__(self):
        if not sys.stderr.isatty():
            return lambda done: None
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        self.bar = Progress(TextColumn("grasps"), BarColumn(), MofNCompleteColumn(),
                            TextColumn("{task.fields[rate]}"), TimeRemainingColumn(), console=err, transient=True)
        self.bar.start()
        task = self.bar.add_task("batch", total=self.total, rate="")
        import time

        t0 = time.perf_counter()
        first: list[int | None] = [None]

        def tick(done: int) -> None:
            if first[0] is None:
                first[0] = done
            dt = time.perf_counter() - t0
            rate = (done - (first[0] or 0)) / dt if dt > 0 else 0.0
            self.bar.update(task, completed=done, rate=f"{rate:,.0f} rows/s")

        return tick

    def __exit__(self, *exc) -> None:
        if self.bar is not None:
            self.bar.stop()


def _fmt(x) -> str:
    return "-" if x is None else (f"{x:.4g}" if isinstance(x, float) else str(x))


def _render(s: dict) -> None:
    """The summary: counts by status; the distributions of h (every row analysed, an infeasible one too), V and the
    smallest margin (the feasible rows), each with its count (:func:`powergrasp.batch.summary`)."""
    t = Table(title="Batch summary", title_justify="left")
    t.add_column("status")
    t.add_column("rows", justify="right")
    for k, v in s["status"].items():
        t.add_row(k, str(v))
    out.print(t)
    d = Table(title="Distributions", title_justify="left")
    for col in ("quantity", "count", "min", "5 %", "median", "95 %", "max"):
        d.add_column(col, justify="left" if col == "quantity" else "right")
    for name, label in (("h", "h (analysed rows)"), ("V", "V (feasible rows)"),
                        ("min_margin", "smallest margin (feasible rows)")):
        q = s[name]
        if not q.get("count"):
            d.add_row(label, "0", "-", "-", "-", "-", "-")
            continue
        d.add_row(label, str(q["count"]), *[_fmt(float(q[k])) for k in ("min", "p5", "median", "p95", "max")])
    out.print(d)
    out.print(styled(("time", "bold"), f": {s['time_s']:.3g} s of row evaluation in all"))
