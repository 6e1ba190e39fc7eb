"""The background compilation of the numba kernels (started by :func:`powergrasp.backend.start_background_compile`).

Run as ``python -c "from powergrasp.kernels._warmup import main; main()" KEY LOCK_FD`` in a detached process
(its own session, output to ``powergrasp-warmup.log`` in the cache folder) holding the lock file of the cache
folder open (the lock ends when this process does). It calls every compiled kernel through the same public
paths a user's call takes (so with the same argument types: the same specialisations), which makes numba compile
them into its on-disk cache (``cache=True``), then writes the marker file
(:func:`powergrasp.backend.compiled_kernels_ready`): a JSON record of the key, the time taken and the kernels
left uncompiled (none expected). An exception writes the ``.failed`` file instead (the traceback goes to the
log). It writes nothing else, and nothing outside the cache folder.
"""

from __future__ import annotations

import json
import os
import sys
import time
import traceback
from pathlib import Path

__all__ = ["exercise", "uncompiled", "main"]


def _grasps():
    """Small grasps: fig. 6 of the paper (h = 4) and a random one with h >= 16 (as large as the bundled hands)."""
    import numpy as np

    from ..grasp import Grasp

    points = np.array([[0, 0, 1], [2, 0, 1], [0, 3, 1], [2, 3, 1]], dtype=float)
    normals = np.array([[1, 0, 0], [-1, 0, 0], [1, 0, 0], [-1, 0, 0]], dtype=float)
    D = np.zeros((12, 6))
    for r, c, v in ((1, 0, -1), (3, 1, -1), (3, 2, -1), (4, 0, -1), (5, 1, -2), (7, 3, -1), (9, 4, -1), (9, 5, -1),
                    (10, 3, -1), (11, 4, -2)):
        D[r, c] = v
    fig6 = Grasp.from_arrays(points, normals, D, 1.0, load=np.array([0, 0, 1, 1.5, -1, 0.0]))
    rng = np.random.default_rng(7)
    n = 8
    pts = rng.normal(size=(n, 3))
    pts /= np.linalg.norm(pts, axis=1)[:, None]
    big = Grasp.from_arrays(pts, -pts, rng.normal(size=(3 * n, 3 * n)), 1.0, mu=0.8, f_min=0.1, f_max=10.0,
                            load=0.3 * rng.normal(size=6))
    return [fig6, big]


def exercise() -> None:
    """Call every compiled kernel once per argument kind, through the public API, with the numba backend."""
    import numpy as np

    from ..analysis import analyze
    from ..control import simulate
    from ..controller import Controller
    from ..cost import ForceCost
    from ..optimize import optimize

    grasps = _grasps()
    for g in grasps + [grasps[0].with_torque_limits(50.0)]:  # and one with torque limits (the same specialisations)
        sol = optimize(g, backend="numba")  # phase 1 (barrier), then solve_from
        optimize(g, backend="numba", y0=sol.y)  # from a given start
        optimize(g, backend="numba", method="gradient")
        for method in ("newton", "gradient"):
            simulate(g, controller=Controller(method=method, duration=0.03), backend="numba")
        c = ForceCost(g, backend="numba")
        w = np.asarray(g.load, dtype=float)
        y = np.asarray(sol.y, dtype=float)
        c.value(y, w)
        c.values(np.stack([y, y + 1e3]), w)
        c.derivatives(y, w)
        c.state(y, w)
        c.forces_state(c.forces(y, w)[None])
        c.joint_state(c.forces(y, w)[None])
        c.min_margin(y, w)
        k = c.kernels
        k.min_margin(c.sigma(y, w), c.force_scale)
        k.min_eig(np.eye(max(c.h, 1)))
        analyze(g, dense=False, kernels=k)  # the reduced analysis in one call (powergrasp batch's)


def uncompiled() -> list[str]:
    """The cached kernels of :mod:`powergrasp.kernels._numba` that have no compiled specialisation yet."""
    from numba.core.dispatcher import Dispatcher

    from . import _numba

    return sorted(name for name, f in vars(_numba).items()
                  if isinstance(f, Dispatcher) and f.targetoptions.get("cache") and not f.signatures)


def _write(path: Path, text: str) -> None:
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)  # readers see the whole file or none


def _log(msg: str) -> None:
    print(f"{time.strftime('%Y-%m-%d %H:%M:%S')} powergrasp warm-up pid {os.getpid()}: {msg}", flush=True)


def main() -> None:
    """The background process: compile, then write the marker (or the failure). Exit status 0 unless a bug."""
    key, lock_fd = sys.argv[1], int(sys.argv[2])
    try:
        os.nice(10)  # after the user's own work
    except (OSError, AttributeError):
        pass
    from .. import backend

    backend._waited = True  # this process holds the lock: its numba requests must not wait for it
    files = backend._files()
    t0 = time.monotonic()
    _log(f"start (key {key}, cache {backend.numba_cache_dir()})")
    try:
        if backend.kernel_key() != key:  # the sources changed between the caller's look and this start
            _log(f"the kernels changed since the caller looked (key {backend.kernel_key()}): nothing done")
            return
        exercise()
        missing = uncompiled()
        seconds = time.monotonic() - t0
        _write(files["ready"], json.dumps({"key": key, "seconds": round(seconds, 3), "uncompiled": missing,
                                           "python": sys.version.split()[0],
                                           "numba": sys.modules["numba"].__version__}) + "\n")
        files["failed"].unlink(missing_ok=True)
        _log(f"done in {seconds:.1f} s" + (f"; not compiled: {', '.join(missing)}" if missing else ""))
    except Exception:
        _log("failed:\n" + traceback.format_exc())
        try:
            _write(files["failed"], traceback.format_exc(limit=3)[-2000:])
        except OSError:
            pass
    finally:
        try:
            os.close(lock_fd)
        except OSError:
            pass
