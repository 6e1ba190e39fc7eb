"""Choice of the kernel backend: compiled (numba) or pure numpy (same algorithms, same numbers to round-off).

``backend`` arguments and the environment variable ``POWERGRASP_BACKEND`` take ``auto`` (numba when it
can be imported, else numpy), ``numba`` or ``numpy``; an explicit argument wins over the variable.
An empty ``POWERGRASP_BACKEND`` counts as unset.

numba is imported only when a kernel is first asked for (never by ``powergrasp analyze``); its
compiled kernels are cached on disk (numba ``cache=True``), so only the first run on a machine
pays the compilation (seconds). The cache is never written inside the installed package: unless
the user set ``NUMBA_CACHE_DIR``, it goes to ``$XDG_CACHE_HOME/powergrasp/numba`` (default
``~/.cache/powergrasp/numba``; a private temporary folder when that is not writable), set before
numba is imported (:func:`numba_cache_dir`).
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

from .errors import InputError, excerpt

if TYPE_CHECKING:
    from .kernels import Kernels

__all__ = ["BACKENDS", "ENV", "env_backend", "resolve_backend", "kernels", "numba_available", "numba_cache_dir"]

BACKENDS = ("auto", "numba", "numpy")
ENV = "POWERGRASP_BACKEND"
CACHE_ENV = "NUMBA_CACHE_DIR"

_numba_ok: bool | None = None


def _writable_dir(p: Path) -> bool:
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return p.is_dir() and os.access(p, os.W_OK | os.X_OK)


def numba_cache_dir() -> str:
    """Point numba's on-disk cache away from the package folder (unless ``NUMBA_CACHE_DIR`` is set); the folder.

    Called before numba is imported; if numba is already imported, its configuration is updated too
    (numba reads ``NUMBA_CACHE_DIR`` at import). Without a usable folder numba would fall back to the
    ``__pycache__`` next to the kernels' source, inside the installed package.
    """
    user = os.environ.get(CACHE_ENV)
    if user:
        return user
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg and os.path.isabs(xdg) else Path.home() / ".cache"
    folder = base / "powergrasp" / "numba"
    if not _writable_dir(folder):
        uid = os.getuid() if hasattr(os, "getuid") else os.getpid()
        folder = Path(tempfile.gettempdir()) / f"powergrasp-numba-{uid}"
        _writable_dir(folder)
    os.environ[CACHE_ENV] = str(folder)
    cfg = sys.modules.get("numba.core.config")
    if cfg is not None and not getattr(cfg, "CACHE_DIR", ""):
        cfg.CACHE_DIR = str(folder)  # type: ignore[attr-defined]
    return str(folder)


def numba_available() -> bool:
    """numba can be imported (checked once, by importing the compiled kernels)."""
    global _numba_ok
    if _numba_ok is None:
        numba_cache_dir()
        try:
            from .kernels import _numba  # noqa: F401
            _numba_ok = True
        except ImportError:
            _numba_ok = False
    return _numba_ok


def env_backend() -> str | None:
    """The backend named by ``POWERGRASP_BACKEND`` (lower case), ``None`` when unset or empty.

    Raises:
        InputError: the variable holds something else than auto, numba or numpy.
    """
    raw = os.environ.get(ENV)
    if raw is None or not raw.strip():
        return None
    name = raw.strip().lower()
    if name not in BACKENDS:
        raise InputError(f"unknown backend {excerpt(raw)}", field=f"environment variable {ENV}",
                         hint="valid: auto, numba or numpy; empty or unset: the default, numpy on the command line")
    return name


def resolve_backend(backend: str | None = None) -> str:
    """``"numba"`` or ``"numpy"`` for a requested backend (``None``: the environment variable, default auto)."""
    if backend is None:
        name = env_backend() or "auto"
    else:
        name = str(backend).strip().lower()
        if name not in BACKENDS:
            raise InputError(f"unknown backend {excerpt(backend)}", field="backend", hint="valid: auto, numba or numpy")
    if name == "auto":
        return "numba" if numba_available() else "numpy"
    if name == "numba" and not numba_available():
        raise InputError("the numba backend was asked for but numba cannot be imported",
                         field="backend" if backend is not None else ENV, hint="pip install numba, or use numpy")
    return name


def kernels(backend: str | None = None) -> Kernels:
    """The kernel module of a backend (:mod:`powergrasp.kernels._numba` or :mod:`powergrasp.kernels._numpy`),
    which implements the contract :class:`powergrasp.kernels.Kernels` (mypy checks both modules against it)."""
    if resolve_backend(backend) == "numba":
        from .kernels import _numba

        return _numba
    from .kernels import _numpy

    return _numpy
