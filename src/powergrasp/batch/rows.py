"""The input table of a batch: JSON Lines or Parquet, one grasp per row.

Columns (see ``docs/batch.md``)::

    grasp_id        string, the row's name (missing: ``row <i>``)
    configuration   {joint: value}                        (a Parquet struct or map)
    hand_pose       [x, y, z, roll, pitch, yaw]           the URDF root link in the world
    object          {mesh, scale, pose, origin} or {shape, size, pose, origin}
    contacts        [{link, point, normal, frame, ...}]   optional: found from the object when absent
    load            {force, at, moment} or {wrench}       optional: else the settings' load

Every other column is carried through to the output unchanged; a row that gives a contacts-file key only the
settings give, or one a batch does not read (:data:`REFUSED_KEYS`), is an ``input_error``. A JSON Lines file is
read with the bounds of :data:`MAX_TABLE_BYTES` and :data:`MAX_LINE_BYTES`; a line that is not a JSON object is a
row with status ``input_error`` (the rest of the table is read). Parquet nulls are absent keys (a struct column has
every field).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import InputError, excerpt

__all__ = ["ROW_KEYS", "SHARED_KEYS", "NOT_READ_KEYS", "NOT_READ_MESSAGE", "REFUSED_KEYS", "Table", "read_table",
           "MAX_TABLE_BYTES", "MAX_LINE_BYTES", "MAX_ROWS", "TABLE_SUFFIXES"]

ROW_KEYS = ("grasp_id", "configuration", "hand_pose", "object", "contacts", "load")
"""The columns a batch reads; every other column is carried through (except :data:`REFUSED_KEYS`)."""
SHARED_KEYS = ("actuated", "root", "transmission", "defaults", "torque_limits")
"""Contacts-file keys only the settings give (every row shares them: the first four fix D's columns, the torque
limits are the hand's joints'): a row that gives one is an ``input_error`` naming it, not a carried-through column
whose value would be ignored."""
NOT_READ_KEYS = ("history", "controller")
"""Contacts-file keys a batch does not read (``simulate``'s): refused in the settings and in a row."""
NOT_READ_MESSAGE = "is not read by powergrasp batch (a key of simulate: a batch does not simulate): remove it"
"""The message of a :data:`NOT_READ_KEYS` key, in the settings or a row."""
REFUSED_KEYS = SHARED_KEYS + NOT_READ_KEYS
"""The contacts-file keys a row may not give (:func:`powergrasp.batch.worker.evaluate_row` names them); they are
read from a Parquet table's rows as from a JSON row, and still carried through."""

MAX_TABLE_BYTES = 8 * 1024**3
"""The largest input table [bytes]."""
MAX_LINE_BYTES = 16 * 1024**2
"""The longest JSON line (one row) [bytes]."""
MAX_ROWS = 50_000_000
"""The most rows of a table."""
TABLE_SUFFIXES = (".jsonl", ".ndjson", ".json", ".parquet", ".pq")


def _bad_row(message: str) -> dict:
    return {"__error__": message}


def _strict_float(text: str) -> float:
    """JSON's NaN / Infinity tokens: kept as floats (the number rule refuses them naming the field)."""
    return float(text)


def _parse_line(line: bytes, k: int) -> dict:
    try:
        value = json.loads(line, parse_constant=_strict_float)
    except (ValueError, RecursionError) as exc:
        return _bad_row(f"line {k + 1}: not JSON ({str(exc)[:120]})")
    if not isinstance(value, dict):
        return _bad_row(f"line {k + 1}: must be a JSON object (one grasp), got {excerpt(value)}")
    return value


def _no_nulls(value: Any) -> Any:
    """Parquet rows as plain values: null struct fields dropped (absent keys), maps as dicts."""
    if isinstance(value, dict):
        return {k: _no_nulls(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        if value and all(isinstance(x, tuple) and len(x) == 2 for x in value):  # a Parquet map: [(key, value)]
            return {k: _no_nulls(v) for k, v in value}
        return [_no_nulls(x) for x in value]
    if isinstance(value, float) and math.isnan(value):
        return value
    return value


@dataclass
class Table:
    """The rows of an input table.

    Attributes:
        source: The file (messages name it).
        folder: The folder relative mesh paths are resolved against (the table's).
        rows: Per row its mapping (a row that could not be read: ``{"__error__": message}``).
        extra: The carried-through columns (a ``pyarrow.Table`` with one row per row), or ``None``.
    """

    source: str
    folder: str
    rows: list[dict] = field(repr=False)
    extra: Any = field(default=None, repr=False)

    def __len__(self) -> int:
        return len(self.rows)


def _check_file(p: Path, shown: str) -> int:
    try:
        if not p.exists():
            raise InputError("file not found", file=shown, field="GRASPS")
        if not p.is_file():
            raise InputError("not a regular file", file=shown, field="GRASPS")
        size = p.stat().st_size
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror or exc}", file=shown, field="GRASPS") from None
    if size > MAX_TABLE_BYTES:
        raise InputError(f"is larger than {MAX_TABLE_BYTES:,} bytes", file=shown, field="GRASPS")
    return size


def _read_jsonl(p: Path, shown: str) -> list[dict]:
    rows: list[dict] = []
    try:
        with p.open("rb") as fh:
            for k, line in enumerate(iter(lambda: fh.readline(MAX_LINE_BYTES + 1), b"")):
                if len(line) > MAX_LINE_BYTES:
                    raise InputError(f"line {k + 1} is longer than {MAX_LINE_BYTES:,} bytes", file=shown,
                                     field="GRASPS")
                if not line.strip():
                    continue
                if len(rows) >= MAX_ROWS:
                    raise InputError(f"has more than {MAX_ROWS:,} rows", file=shown, field="GRASPS")
                rows.append(_parse_line(line, k))
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror or exc}", file=shown, field="GRASPS") from None
    except UnicodeDecodeError:  # pragma: no cover (json.loads of bytes decodes itself)
        raise InputError("is not UTF-8 text", file=shown, field="GRASPS") from None
    return rows


def _extra_table(rows: list[dict]) -> Any:
    """The carried-through columns of JSON rows as a pyarrow table (a column of mixed kinds as JSON text)."""
    import pyarrow as pa

    names: list[str] = []
    for r in rows:
        for k in r:
            if k not in ROW_KEYS and k != "__error__" and k not in names:
                names.append(k)
    cols = {}
    for name in names:
        values = [r.get(name) for r in rows]
        try:
            cols[name] = pa.array(values)
        except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError, OverflowError):
            cols[name] = pa.array([None if v is None else json.dumps(v) for v in values], pa.string())
    return pa.table(cols) if cols else None


def read_table(path: str | os.PathLike[str]) -> Table:
    """Read a JSON Lines or Parquet table of grasps (:class:`Table`).

    Raises:
        InputError: the file cannot be read, is too large, or has no row (a bad line is a bad row, not an error).
    """
    p = Path(path)
    shown = str(path)
    _check_file(p, shown)
    suffix = p.suffix.lower()
    if suffix not in TABLE_SUFFIXES:
        raise InputError(f"must be a JSON Lines (.jsonl) or Parquet (.parquet) file (got '{p.suffix}')", file=shown,
                         field="GRASPS")
    folder = str(p.resolve().parent)
    if suffix in (".parquet", ".pq"):
        import pyarrow as pa
        import pyarrow.parquet as pq

        try:
            tab = pq.read_table(p)
        except (OSError, pa.ArrowException) as exc:
            raise InputError(f"not a readable Parquet file ({exc})", file=shown, field="GRASPS") from None
        if tab.num_rows > MAX_ROWS:
            raise InputError(f"has more than {MAX_ROWS:,} rows", file=shown, field="GRASPS")
        keep = [c for c in tab.column_names if c in ROW_KEYS or c in REFUSED_KEYS]  # (a row's refused key: its error)
        rows = [_no_nulls(r) for r in tab.select(keep).to_pylist()] if keep else [{} for _ in range(tab.num_rows)]
        extra_names = [c for c in tab.column_names if c not in ROW_KEYS]
        extra = tab.select(extra_names) if extra_names else None
        table = Table(shown, folder, rows, extra)
    else:
        rows = _read_jsonl(p, shown)
        table = Table(shown, folder, rows, _extra_table(rows))
    if not table.rows:
        raise InputError("has no rows", file=shown, field="GRASPS")
    return table


def rows_table(rows: list[dict], folder: str | None = None, source: str = "<rows>") -> Table:
    """A :class:`Table` of rows given in Python (:func:`powergrasp.batch.evaluate`)."""
    rows = [r if isinstance(r, dict) else _bad_row(f"row {k}: must be a mapping, got {excerpt(r)}")
            for k, r in enumerate(rows)]
    return Table(source, os.path.abspath(folder or os.getcwd()), rows, _extra_table(rows))
