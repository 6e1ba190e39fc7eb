"""Where a batch's results go: chunk files in a parts folder, a manifest, the final Parquet file.

``results.parquet`` is written at the end, assembled from ``results.parquet.parts/`` (one Parquet file per chunk,
``chunk-000012.parquet``, each written atomically and exclusively through :mod:`powergrasp.output`, and a
``manifest.json`` describing the run). ``--resume`` accepts a parts folder only when its manifest matches the run
(same table, settings, hand, tolerance, chunk size) and computes only the chunks not written yet. Nothing is
replaced without ``overwrite``: an existing output or parts folder is refused (:class:`~powergrasp.errors.InputError`
naming the option), and with ``overwrite`` the parts folder is emptied of its chunk files only.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..output import check_output, write_output

__all__ = ["Store", "schema", "records_table", "file_digest"]

_INT = ("n", "m", "rank_G", "g", "q", "h")
_BOOL = ("feasible", "converged")
_FLOAT = ("V", "min_margin", "max_load")
_TEXT = ("grasp_id", "status", "message", "limiting_contact", "limiting_constraint", "max_load_limiting", "warnings")
_CHUNK = re.compile(r"^chunk-(\d{6,})\.parquet$")


def schema(columns: tuple[str, ...], quality: tuple[str, ...] = ()) -> Any:
    """The pyarrow schema of the computed columns (``row`` first: the input row index)."""
    import pyarrow as pa

    fields = [pa.field("row", pa.int64()), pa.field("grasp_id", pa.string()), pa.field("status", pa.string()),
              pa.field("message", pa.string())]
    fields += [pa.field(k, pa.int32()) for k in _INT]
    fields += [pa.field(k, pa.bool_()) for k in _BOOL]
    fields += [pa.field("V", pa.float64()), pa.field("min_margin", pa.float64()),
               pa.field("limiting_contact", pa.string()), pa.field("limiting_constraint", pa.string())]
    fields += [pa.field(f"tau[{c}]", pa.float64()) for c in columns]
    fields += [pa.field("max_load", pa.float64()), pa.field("max_load_limiting", pa.string())]
    fields += [pa.field(q, pa.bool_() if q == "force_closure" else pa.float64()) for q in quality]
    fields += [pa.field("warnings", pa.string()), pa.field("time_s", pa.float64())]
    return pa.schema(fields)


def records_table(records: list[dict], start: int, sch: Any) -> Any:
    """The records of rows ``start...`` as a pyarrow table of schema ``sch``."""
    import pyarrow as pa

    cols = {}
    for f in sch:
        if f.name == "row":
            cols["row"] = pa.array(range(start, start + len(records)), pa.int64())
        else:
            cols[f.name] = pa.array([r.get(f.name) for r in records], f.type)
    return pa.table(cols, schema=sch)


def file_digest(path: str | os.PathLike[str]) -> str:
    """SHA-256 of a file (the manifest's identity of the input table)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _parquet_bytes(table: Any) -> bytes:
    import pyarrow.parquet as pq

    buf = io.BytesIO()
    pq.write_table(table, buf)
    return buf.getvalue()


@dataclass
class Store:
    """The parts folder of one output file.

    Attributes:
        output: The final Parquet file.
        parts: Its parts folder (``<output>.parts``).
        manifest: What the run is (compared on resume).
        schema: The chunk files' schema.
    """

    output: Path
    parts: Path
    manifest: dict
    schema: Any

    @classmethod
    def open(cls, output: str | os.PathLike[str], manifest: dict, sch: Any, *, resume: bool, overwrite: bool,
             option: str = "-o") -> "Store":
        """Check the output and prepare its parts folder (new, resumed, or emptied with ``overwrite``)."""
        out = Path(os.fspath(output))
        check_output(out, option, overwrite or resume, suffix=(".parquet", ".pq"))
        if resume and out.exists() and not overwrite:
            raise InputError("is complete already (it exists); nothing to resume", file=str(out), field="--resume",
                             hint="pass --overwrite to compute it again")
        parts = out.with_name(out.name + ".parts")
        store = cls(out, parts, manifest, sch)
        if parts.exists() and not parts.is_dir():
            raise InputError("exists and is not a folder; not replaced", file=str(parts), field=option)
        if parts.is_dir() and any(parts.iterdir()):
            if resume:
                store._check_manifest()
            elif overwrite:
                store._clear()
            else:
                raise InputError("holds the partial results of an earlier run; not replaced", file=str(parts),
                                 field=option, hint="pass --resume to continue it or --overwrite to start again")
        elif resume:
            raise InputError("no partial results to resume", file=str(parts), field="--resume",
                             hint="run without --resume")
        try:
            parts.mkdir(exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot create: {exc.strerror or exc}", file=str(parts), field=option) from None
        mf = parts / "manifest.json"
        if not mf.exists():
            write_output(mf, json.dumps(manifest, indent=1, sort_keys=True), option=option)
        return store

    def _check_manifest(self) -> None:
        mf = self.parts / "manifest.json"
        try:
            old = json.loads(mf.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            raise InputError("has no readable manifest.json: not the parts folder of a batch", file=str(self.parts),
                             field="--resume") from None
        diff = [k for k in sorted(set(old) | set(self.manifest)) if old.get(k) != self.manifest.get(k)]
        if diff:
            raise InputError(f"was made by a different run ({', '.join(diff)} differ); not resumed",
                             file=str(self.parts), field="--resume", hint="pass --overwrite to start again")

    def _clear(self) -> None:
        for p in self.parts.iterdir():
            if _CHUNK.match(p.name) or p.name == "manifest.json":
                p.unlink()

    def chunk_path(self, k: int) -> Path:
        return self.parts / f"chunk-{k:06d}.parquet"

    def done(self) -> set[int]:
        """The chunks already written."""
        out = set()
        for p in self.parts.iterdir():
            m = _CHUNK.match(p.name)
            if m:
                out.add(int(m.group(1)))
        return out

    def write_chunk(self, k: int, records: list[dict], start: int) -> None:
        """Write chunk ``k`` (rows ``start...``) atomically, never over an existing chunk file."""
        write_output(self.chunk_path(k), _parquet_bytes(records_table(records, start, self.schema)), option="-o")

    def read_all(self, n_chunks: int) -> Any:
        """Every chunk, in order, as one table (``row`` column dropped)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        tables = [pq.read_table(self.chunk_path(k), schema=self.schema) for k in range(n_chunks)]
        tab = pa.concat_tables(tables) if tables else self.schema.empty_table()
        return tab

    def assemble(self, table: Any, overwrite: bool) -> int:
        """Write the final file; then remove the parts folder. Returns the file's size [bytes]."""
        size = write_output(self.output, _parquet_bytes(table), option="-o", overwrite=overwrite)
        for p in self.parts.iterdir():
            if _CHUNK.match(p.name) or p.name == "manifest.json":
                p.unlink()
        try:
            self.parts.rmdir()
        except OSError:  # a file of the user's in it: left alone
            pass
        return size
