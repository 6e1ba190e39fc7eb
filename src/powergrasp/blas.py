"""Two calls into the BLAS/LAPACK library numpy itself links (its wheel's bundled OpenBLAS), by ctypes.

* :func:`blas_threads`: run a block single-threaded when its work is small. On a busy machine OpenBLAS threads
  make small products several times slower, never faster; the results do not depend on the thread count.
* :func:`qr_pivots`: the column order of LAPACK's pivoted QR (``dgeqp3``), the one step of
  :func:`powergrasp.linalg.readable_basis` numpy does not offer, so that ``powergrasp analyze`` does not import
  scipy (~170 ms) for it.

Both are optional: with another BLAS (a conda MKL numpy, a system OpenBLAS without the symbols) the thread count
is left alone and :func:`qr_pivots` returns None (the caller falls back to scipy). Nothing is downloaded or
compiled; the library is the one numpy has already loaded.
"""

from __future__ import annotations

import contextlib
import ctypes
import glob
import os
from dataclasses import dataclass
from typing import Any, Iterator

import numpy as np

__all__ = ["SMALL_FLOPS", "blas_threads", "qr_pivots", "library"]

SMALL_FLOPS = 2e9
"""Below about this many floating-point operations a block runs with one BLAS thread (:func:`blas_threads`)."""


@dataclass(frozen=True)
class _Lib:
    """The resolved entry points of numpy's OpenBLAS (any may be None)."""

    path: str
    get_threads: Any
    set_threads: Any
    geqp3: Any  # LAPACKE_dgeqp3 (row or column major, lapack_int pivots)
    lapack_int: Any  # ctypes.c_int64 (ILP64 build, symbols ending in 64_) or ctypes.c_int32


def _candidates() -> list[str]:
    """Shared libraries numpy's wheel bundles (Linux ``numpy.libs``, macOS ``numpy/.dylibs``, Windows ``numpy.libs``)."""
    root = os.path.dirname(np.__file__)
    out: list[str] = []
    for d in (os.path.join(os.path.dirname(root), "numpy.libs"), os.path.join(root, ".dylibs"),
              os.path.join(root, ".libs")):
        for pattern in ("*openblas*.so*", "*openblas*.dylib", "*openblas*.dll"):
            out += sorted(glob.glob(os.path.join(d, pattern)))
    return out


def _symbol(lib: ctypes.CDLL, base: str) -> tuple[Any, bool] | None:
    """(function, ILP64?) of ``base`` under the names the OpenBLAS builds use, or None."""
    for prefix in ("scipy_", ""):
        for suffix, ilp64 in (("64_", True), ("_64", True), ("", False)):
            f = getattr(lib, f"{prefix}{base}{suffix}", None)
            if f is not None:
                return f, ilp64
    return None


def _load() -> _Lib | None:
    for path in _candidates():
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        get = _symbol(lib, "openblas_get_num_threads")
        put = _symbol(lib, "openblas_set_num_threads")
        qr = _symbol(lib, "LAPACKE_dgeqp3")
        if get is None and qr is None:
            continue
        ilp64 = (qr or get)[1]  # type: ignore[index]
        lapack_int = ctypes.c_int64 if ilp64 else ctypes.c_int32
        g = p = q = None
        if get is not None and put is not None:
            g, p = get[0], put[0]
            g.restype, g.argtypes = ctypes.c_int, []
            p.restype, p.argtypes = None, [ctypes.c_int]
        if qr is not None:
            q = qr[0]
            q.restype = lapack_int
            q.argtypes = [ctypes.c_int, lapack_int, lapack_int, ctypes.c_void_p, lapack_int, ctypes.c_void_p,
                          ctypes.c_void_p]
        return _Lib(path, g, p, q, lapack_int)
    return None


_LIB: list[_Lib | None] = []  # resolved on first use


def library() -> _Lib | None:
    """numpy's OpenBLAS entry points, or None (another BLAS); resolved once."""
    if not _LIB:
        try:
            _LIB.append(_load())
        except (OSError, AttributeError, ValueError, TypeError):  # an unusual install: no ctypes route
            _LIB.append(None)
    return _LIB[0]


@contextlib.contextmanager
def blas_threads(flops: float) -> Iterator[None]:
    """Run the block with one BLAS thread when ``flops`` (the work's estimated size) is below :data:`SMALL_FLOPS`;
    otherwise, or without numpy's OpenBLAS, leave the thread count alone.

    A ctypes call of a microsecond (threadpoolctl costs ~0.1 ms per use). The setting is process-wide while the
    block runs.
    """
    lib = library() if flops < SMALL_FLOPS else None
    if lib is None or lib.get_threads is None:
        yield
        return
    before = int(lib.get_threads())
    if before <= 1:
        yield
        return
    lib.set_threads(1)
    try:
        yield
    finally:
        lib.set_threads(before)


def qr_pivots(M: np.ndarray) -> np.ndarray | None:
    """The column permutation (0-based) of LAPACK's column-pivoted QR of ``M`` (``dgeqp3``, as
    ``scipy.linalg.qr(M, pivoting=True)`` returns it), or None when numpy's OpenBLAS does not export it."""
    lib = library()
    if lib is None or lib.geqp3 is None:
        return None
    A = np.array(M, dtype=np.float64, order="F", copy=True)  # dgeqp3 overwrites its input
    rows, cols = A.shape
    if cols == 0:
        return np.zeros(0, dtype=np.intp)
    itype = np.int64 if lib.lapack_int is ctypes.c_int64 else np.int32
    jpvt = np.zeros(cols, dtype=itype)  # 0: every column is free to move
    tau = np.zeros(max(1, min(rows, cols)), dtype=np.float64)
    info = lib.geqp3(102, rows, cols, A.ctypes.data, max(1, rows), jpvt.ctypes.data, tau.ctypes.data)  # 102: column major
    if info != 0:
        return None
    return jpvt.astype(np.intp) - 1
