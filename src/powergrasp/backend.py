"""Choice of the kernel backend: compiled (numba) or pure numpy (same algorithms, same numbers to round-off).

``backend`` arguments and the environment variable ``POWERGRASP_BACKEND`` take ``auto`` (numba when it
can be imported, else numpy), ``numba`` or ``numpy``; an explicit argument wins over the variable.
numba is imported only when a kernel is first asked for (never by ``powergrasp analyze``); its
compiled kernels are cached on disk (numba ``cache=True``), so only the first run on a machine
pays the compilation (seconds).
"""

from __future__ import annotations

import os
from types import ModuleType

from .errors import InputError

__all__ = ["BACKENDS", "resolve_backend", "kernels", "numba_available"]

BACKENDS = ("auto", "numba", "numpy")
ENV = "POWERGRASP_BACKEND"

_numba_ok: bool | None = None


def numba_available() -> bool:
    """numba can be imported (checked once, by importing the compiled kernels)."""
    global _numba_ok
    if _numba_ok is None:
        try:
            from . import _kernels_numba  # noqa: F401
            _numba_ok = True
        except ImportError:
            _numba_ok = False
    return _numba_ok


def resolve_backend(backend: str | None = None) -> str:
    """``"numba"`` or ``"numpy"`` for a requested backend (``None``: the environment variable, default auto)."""
    name = backend if backend is not None else (os.environ.get(ENV) or "auto")
    name = str(name).strip().lower()
    if name not in BACKENDS:
        raise InputError(f"unknown backend {name!r}", field="backend" if backend is not None else ENV,
                         hint="auto, numba or numpy")
    if name == "auto":
        return "numba" if numba_available() else "numpy"
    if name == "numba" and not numba_available():
        raise InputError("the numba backend was asked for but numba cannot be imported",
                         field="backend" if backend is not None else ENV, hint="pip install numba, or use numpy")
    return name


def kernels(backend: str | None = None) -> ModuleType:
    """The kernel module of a backend (:mod:`powergrasp._kernels_numba` or :mod:`powergrasp._kernels_numpy`)."""
    if resolve_backend(backend) == "numba":
        from . import _kernels_numba as k
    else:
        from . import _kernels_numpy as k
    return k
