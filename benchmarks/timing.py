"""Timing helpers and a description of the machine the benchmark ran on."""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from typing import Callable

__all__ = ["median_time", "machine_info"]


def median_time(fn: Callable[[], object], repeats: int, warmup: int = 2, budget: float | None = None) -> float:
    """Median wall time [s] of ``fn()`` over ``repeats`` calls, after ``warmup`` untimed calls.

    Each call is timed separately with :func:`time.perf_counter`. When
    ``budget`` [s] is given, stops early once the timed calls used it up (at
    least 3 timed calls are made).
    """
    for _ in range(warmup):
        fn()
    ts = []
    spent = 0.0
    for k in range(max(1, repeats)):
        t0 = time.perf_counter()
        fn()
        dt = time.perf_counter() - t0
        ts.append(dt)
        spent += dt
        if budget is not None and spent > budget and k >= 2:
            break
    return statistics.median(ts)


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _blas() -> str:
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return "threadpoolctl not installed"
    parts = []
    for info in threadpool_info():
        if info.get("user_api") == "blas":
            parts.append(
                f"{info.get('internal_api')} {info.get('version')} ({info.get('num_threads')} threads, "
                f"{info.get('threading_layer', '')}, {info.get('architecture', '')})".replace(", )", ")")
            )
    return "; ".join(parts) or "no BLAS found"


def machine_info() -> dict:
    """CPU model, core count, Python, numpy and its BLAS, load average (1, 5, 15 min), solver versions."""
    import numpy as np
    import scipy

    info = {
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "python": f"{platform.python_implementation()} {sys.version.split()[0]}",
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "blas": _blas(),
    }
    try:
        info["load average at start"] = " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        pass
    for mod in ("clarabel", "cvxpy"):
        try:
            info[mod] = __import__(mod).__version__
        except Exception:  # not installed
            info[mod] = "not installed"
    return info
