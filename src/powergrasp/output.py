"""Output files: checked before any work, written atomically, never replaced without ``overwrite``.

Every file powergrasp writes (the HTML scene, the PNG pictures, ``simulate --csv``/``--plot``,
``powergrasp contacts -o``) goes through this module:

* :func:`check_output` / :func:`check_outputs` refuse, *before* anything is computed, a path that
  cannot or must not be written: a folder, a name ending in ``/``, a missing folder, a dangling
  symbolic link, a path under ``/proc`` or ``/sys``, a folder that is not writable, something that
  is not a regular file, an existing file without ``overwrite``, a wrong or missing extension, and
  the same file given to two options of one command. Each is an :class:`~powergrasp.errors.InputError`
  (exit code 2) naming the option.
* :func:`open_output` writes to a temporary file in the same folder and links it into place with an
  exclusive operation (``os.link``; an ``O_EXCL`` create where hard links are not supported), so a
  file that appears at the path while the command runs is never replaced; with ``overwrite`` the
  temporary file replaces the path (``os.replace``). An error or Ctrl-C while writing leaves neither
  a partial output nor the temporary file. ``OSError`` while writing (full disk, read-only file
  system, permission) becomes an InputError naming the option.
"""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
import shutil
import stat
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import IO, Any

from .errors import InputError

__all__ = ["OutputExistsError", "check_output", "check_outputs", "open_output", "write_output", "same_path"]

SYSTEM_FOLDERS = ("/proc", "/sys")
"""Virtual file systems no output may go to."""

Suffix = str | Sequence[str] | None


class OutputExistsError(InputError, FileExistsError):
    """The output file exists and ``overwrite`` is false (an InputError, exit code 2, and a FileExistsError)."""


def _suffixes(suffix: Suffix) -> tuple[str, ...]:
    if suffix is None:
        return ()
    if isinstance(suffix, str):
        return (suffix.lower(),)
    return tuple(s.lower() for s in suffix)


def _under(path: str, folder: str) -> bool:
    return path == folder or path.startswith(folder.rstrip("/") + "/")


def check_output(path: str | os.PathLike[str] | None, option: str | None, overwrite: bool,
                 suffix: Suffix = None) -> Path | None:
    """Refuse an output path that would lose a user's file or cannot be written (InputError, exit 2).

    Args:
        path: The output file (``None``: nothing to check).
        option: The option or argument that named it (``--png``), for the message.
        overwrite: An existing regular file may be replaced.
        suffix: The extension(s) the name must end with (``".png"`` or ``(".yaml", ".yml")``),
            compared case-insensitively; ``None``: any name.

    Returns:
        The path as a :class:`~pathlib.Path` (``None`` when ``path`` is ``None``).
    """
    if path is None:
        return None
    text = os.fspath(path)
    shown = text
    if not text.strip():
        raise InputError("is empty; give a file name", field=option)
    if "\x00" in text:
        raise InputError("contains a NUL character", file=shown, field=option)
    if text.endswith(("/", os.sep)) or (os.altsep and text.endswith(os.altsep)):
        raise InputError("ends with a path separator; give a file name, not a folder", file=shown, field=option)
    p = Path(text)
    try:
        if p.is_dir():
            raise InputError("is a folder; give a file name", file=shown, field=option)
        lexists = os.path.lexists(p)
        exists = p.exists()
    except OSError as exc:  # e.g. a name too long, a loop of symbolic links
        raise InputError(f"cannot be used as an output file: {exc.strerror or exc}", file=shown, field=option) from None
    suffixes = _suffixes(suffix)
    if suffixes and p.suffix.lower() not in suffixes:
        got = f"'{p.suffix}'" if p.suffix else "no extension"
        raise InputError(f"must be a {' or '.join(suffixes)} file (got {got})", file=shown, field=option,
                         hint=f"e.g. {p.stem or 'out'}{suffixes[0]}")
    if lexists and not exists:
        raise InputError("is a symbolic link to a missing file", file=shown, field=option,
                         hint="remove the link or give another name")
    real = os.path.realpath(p)
    for folder in SYSTEM_FOLDERS:
        if _under(real, folder):
            raise InputError(f"is under {folder}, a virtual file system of the operating system", file=shown,
                             field=option, hint="write the output to a normal folder")
    if exists:
        if not overwrite:
            raise OutputExistsError("file exists; not overwritten", file=shown, field=option,
                                    hint="pass --overwrite to replace it")
        if not stat.S_ISREG(os.stat(p).st_mode):
            raise InputError("exists and is not a regular file; not replaced", file=shown, field=option)
    parent = Path(real).parent
    if not parent.is_dir():
        raise InputError(f"folder {parent} does not exist", file=shown, field=option)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"folder {parent} is not writable", file=shown, field=option)
    return p


def same_path(a: str | os.PathLike[str], b: str | os.PathLike[str]) -> bool:
    """``a`` and ``b`` name the same file (after resolving ``..`` and symbolic links; hard links too)."""
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def check_outputs(outputs: Iterable[tuple[str | os.PathLike[str] | None, str, Suffix]], overwrite: bool) -> None:
    """:func:`check_output` for each ``(path, option, suffix)``, and refuse one file given to two options."""
    seen: list[tuple[str | os.PathLike[str], str]] = []
    for path, option, suffix in outputs:
        if path is None:
            continue
        for other, other_option in seen:
            if same_path(path, other):
                raise InputError(f"is the same file as {other_option}; give each output its own name",
                                 file=os.fspath(path), field=option)
        check_output(path, option, overwrite, suffix)
        seen.append((path, option))


def _temp_name(target: Path) -> Path:
    return target.with_name(f".{target.name[:200]}.{secrets.token_hex(6)}.tmp")


def _write_error(exc: OSError, path: str, option: str | None) -> InputError:
    reason = exc.strerror or type(exc).__name__
    hint = {errno.ENOSPC: "the disk is full", errno.EROFS: "the file system is read-only",
            errno.EACCES: "no permission", errno.EDQUOT: "the disk quota is exceeded"}.get(exc.errno or 0)
    return InputError(f"cannot write: {reason}", file=path, field=option, hint=hint if hint != reason.lower() else None)


def _publish(tmp: Path, target: Path, overwrite: bool) -> None:
    """Put the finished ``tmp`` at ``target``: replace it (overwrite) or create it exclusively."""
    if overwrite:
        os.replace(tmp, target)
        return
    try:
        os.link(tmp, target)  # atomic, and fails if target exists (whatever appeared meanwhile)
        return
    except FileExistsError:
        raise
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV, errno.EMLINK, errno.ENOSYS,
                             errno.EACCES):
            raise
    # no hard links here (some FUSE, vfat, SMB file systems): an exclusive create, then copy
    fd = os.open(target, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
    done = False
    try:
        with os.fdopen(fd, "wb") as dst, open(tmp, "rb") as src:
            shutil.copyfileobj(src, dst)
        done = True
    finally:
        if not done:
            with contextlib.suppress(OSError):
                os.unlink(target)


@contextlib.contextmanager
def open_output(path: str | os.PathLike[str], *, option: str | None = None, overwrite: bool = False,
                text: bool = False, encoding: str = "utf-8", newline: str | None = None) -> Iterator[IO[Any]]:
    """A file object to write ``path`` atomically; the file appears at ``path`` only when the block succeeds.

    Raises:
        OutputExistsError: ``path`` exists (or appeared while writing) and ``overwrite`` is false.
        InputError: the file cannot be written (full disk, read-only, permission), naming ``option``.
    """
    target = Path(os.fspath(path))
    shown = os.fspath(path)
    tmp = _temp_name(target)
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
    except OSError as exc:
        raise _write_error(exc, shown, option) from None
    try:
        try:
            fh: IO[Any]
            if text:
                fh = os.fdopen(fd, "w", encoding=encoding, newline=newline)
            else:
                fh = os.fdopen(fd, "wb")
            with fh:
                yield fh
                fh.flush()
                os.fsync(fh.fileno())
            _publish(tmp, target, overwrite)
        except FileExistsError:
            raise OutputExistsError("file exists (it appeared while the command ran); not overwritten", file=shown,
                                    field=option, hint="pass --overwrite to replace it") from None
        except InputError:
            raise
        except OSError as exc:
            raise _write_error(exc, shown, option) from None
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)


def write_output(path: str | os.PathLike[str], data: bytes | str | Callable[[IO[bytes]], object], *,
                 option: str | None = None, overwrite: bool = False) -> int:
    """Write ``data`` (bytes, text as UTF-8, or a function writing to a binary file object) atomically.

    Returns:
        The size of the written file in bytes.
    """
    with open_output(path, option=option, overwrite=overwrite) as fh:
        if callable(data):
            data(fh)
        else:
            fh.write(data.encode("utf-8") if isinstance(data, str) else data)
        size = fh.tell()
    return size
