"""Timing helpers and a description of the machine the benchmark ran on.

Comparisons are measured by :func:`interleave`: in every round each method runs (a few calls back to back), the
order alternating from round to round, so that a change of the machine's load hits every method alike; the speed
ratio is then taken per round (:func:`paired_ratio`: the rounds are paired) and summarised by its median and spread.
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

__all__ = ["median_time", "machine_info", "Timings", "interleave", "RatioStats", "paired_ratio", "single_call"]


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


@dataclass(frozen=True)
class Timings:
    """Times [s] of one method in an :func:`interleave` run.

    Attributes:
        rounds: Per round, the median of that round's back-to-back calls (what :func:`paired_ratio` pairs).
        calls: Every timed call, in order.
    """

    rounds: tuple[float, ...]
    calls: tuple[float, ...]

    @property
    def median(self) -> float:
        """Median of all back-to-back calls."""
        return statistics.median(self.calls)


def interleave(methods: Mapping[str, Callable[[], object]], rounds: int, *, inner: Mapping[str, int] | int = 1,
               warmup: int = 1, budget: float | None = None, min_rounds: int = 3) -> dict[str, Timings]:
    """Time several methods side by side: per round, each method's ``inner`` calls back to back.

    Round r runs the methods in the given order when r is even, in the reverse order when r is odd (round 0:
    A, B, C; round 1: C, B, A; ...). ``warmup`` untimed rounds come first. With ``budget`` [s], stops after the
    round in which the timed calls used it up (at least ``min_rounds`` rounds). Returns, per method, the median
    of each round's calls and every call's time.
    """
    names = list(methods)
    counts = {k: max(1, inner if isinstance(inner, int) else inner.get(k, 1)) for k in names}
    for _ in range(warmup):
        for k in names:
            methods[k]()
    per_round: dict[str, list[float]] = {k: [] for k in names}
    calls: dict[str, list[float]] = {k: [] for k in names}
    spent = 0.0
    for r in range(max(1, rounds)):
        for k in (names if r % 2 == 0 else names[::-1]):
            fn = methods[k]
            ts = []
            for _ in range(counts[k]):
                t0 = time.perf_counter()
                fn()
                ts.append(time.perf_counter() - t0)
            spent += sum(ts)
            per_round[k].append(statistics.median(ts))
            calls[k].extend(ts)
        if budget is not None and spent > budget and r + 1 >= min_rounds:
            break
    return {k: Timings(tuple(per_round[k]), tuple(calls[k])) for k in names}


@dataclass(frozen=True)
class RatioStats:
    """Summary of per-round speed ratios theirs / ours: median, quartiles, extremes, number of rounds."""

    median: float
    q1: float
    q3: float
    lo: float
    hi: float
    n: int

    def spread(self) -> str:
        """``"IQR 11.2-13.0, 9.8-14.1"``: interquartile range, then min-max over the rounds."""
        return f"IQR {self.q1:,.1f}-{self.q3:,.1f}, range {self.lo:,.1f}-{self.hi:,.1f}"


def _quantile(xs: Sequence[float], q: float) -> float:
    """Linear-interpolation quantile of sorted ``xs`` (numpy's default method)."""
    pos = q * (len(xs) - 1)
    i = int(pos)
    j = min(i + 1, len(xs) - 1)
    return xs[i] + (xs[j] - xs[i]) * (pos - i)


def paired_ratio(ours: Sequence[float] | Timings, theirs: Sequence[float] | Timings) -> RatioStats:
    """Per-round ratio theirs[r] / ours[r] of two interleaved methods (paired by round), summarised.

    The median of the ratios, not the ratio of the medians: a round in which the machine was slow for both
    methods cancels out. Rounds must correspond (same length).
    """
    a = ours.rounds if isinstance(ours, Timings) else tuple(ours)
    b = theirs.rounds if isinstance(theirs, Timings) else tuple(theirs)
    if len(a) != len(b) or not a:
        raise ValueError(f"need the same number (>= 1) of rounds, got {len(a)} and {len(b)}")
    if min(a) <= 0:
        raise ValueError("times must be > 0")
    r = sorted(y / x for x, y in zip(a, b))
    return RatioStats(statistics.median(r), _quantile(r, 0.25), _quantile(r, 0.75), r[0], r[-1], len(r))


def single_call(build: Callable[[], object], call: Callable[[object], object]) -> float:
    """Wall time [s] of ``call(build())``, only the call timed: a first call on a freshly built problem."""
    obj = build()
    t0 = time.perf_counter()
    call(obj)
    return time.perf_counter() - t0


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
