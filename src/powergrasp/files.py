"""The one bounded reader of powergrasp's input text files (contacts and configuration YAML, URDF XML).

:func:`read_text` (and :func:`read_bytes`, for binary formats such as meshes) reads at most
``max_bytes + 1`` bytes, so a huge file (or a device that never ends)
is refused after that many bytes, never read whole; it refuses a binary file (a NUL byte) and text
that is not UTF-8, naming the byte and its line. Each refusal is one
:class:`~powergrasp.errors.InputError` naming the file (exit code 2).
"""

from __future__ import annotations

import os
from pathlib import Path

from .errors import InputError

__all__ = ["decode_text", "read_bytes", "read_text"]


def read_bytes(
    path: str | os.PathLike[str], *, kind: str, max_bytes: int, source: str | None = None, field: str | None = None
) -> bytes:
    """The bytes of an input file of at most ``max_bytes`` bytes (read at most ``max_bytes + 1``).

    Args:
        path: The file.
        kind: What the file should be, for the messages ("is larger than ...: not a mesh file").
        max_bytes: The largest size accepted.
        source: The file's name in messages (default ``str(path)``).
        field: The field the messages name (``None``: the file only).

    Raises:
        InputError: missing, not a regular file, unreadable or larger than ``max_bytes``.
    """
    p = Path(path)
    src = str(path) if source is None else source
    try:
        if not p.exists():
            raise InputError("file not found", file=src, field=field)
        if not p.is_file():
            raise InputError("not a regular file", file=src, field=field)
        with p.open("rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror or exc}", file=src, field=field) from None
    if len(data) > max_bytes:
        raise InputError(f"is larger than {max_bytes:,} bytes: not a {kind}", file=src, field=field)
    return data


def read_text(
    path: str | os.PathLike[str], *, kind: str, max_bytes: int, source: str | None = None, field: str | None = None
) -> str:
    """The UTF-8 text of an input file of at most ``max_bytes`` bytes (:func:`read_bytes`, then the text checks).

    Args:
        path: The file.
        kind: What the file should be, for the messages (``"YAML text file"``: "is a binary file, not a
            YAML text file").
        max_bytes: The largest size accepted.
        source: The file's name in messages (default ``str(path)``).
        field: The field the messages name (``None``: the file only).

    Raises:
        InputError: missing, not a regular file, unreadable, larger than ``max_bytes``, binary or not UTF-8.
    """
    src = str(path) if source is None else source
    return decode_text(read_bytes(path, kind=kind, max_bytes=max_bytes, source=src, field=field),
                       kind=kind, max_bytes=max_bytes, source=src, field=field)


def decode_text(data: bytes, *, kind: str, max_bytes: int, source: str, field: str | None = None) -> str:
    """The text checks of :func:`read_text` on bytes already read (a file, or standard input read up to
    ``max_bytes + 1`` bytes): at most ``max_bytes``, no NUL byte, UTF-8.

    Raises:
        InputError: larger than ``max_bytes``, binary or not UTF-8, naming ``source``.
    """
    src = source
    if len(data) > max_bytes:
        raise InputError(f"is larger than {max_bytes:,} bytes: not a {kind}", file=src, field=field)
    if b"\x00" in data:
        raise InputError(f"is a binary file, not a {kind}", file=src, field=field)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise InputError(
            f"is not UTF-8 text (byte 0x{data[exc.start]:02x} on line {line})", file=src, field=field,
            hint="save the file as UTF-8",
        ) from None
