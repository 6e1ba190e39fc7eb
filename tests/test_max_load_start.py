"""The max load of the optimised load's direction, started from that optimum (``robustness(..., start=sol)``).

The barrier then skips its own phase 1 and starts at (y*, s0), y* the optimum of ``base + s0 d``. It must find the
same s_max to the barrier's certificate (``LOAD_RTOL``) and the same limiting set as an independent solver (Clarabel,
the numpy backend's method); an optimum that does not fit (another load, another grasp or analysis) is not used.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from powergrasp import load_grasp
from powergrasp.analysis import analyze
from powergrasp.backend import numba_available
from powergrasp.conic import LOAD_RTOL
from powergrasp.optimize import optimize, robustness

from conftest import CONTACTS, FIG1, FIG6, random_grasp

optimize_module = importlib.import_module("powergrasp.optimize")  # (the package's name optimize is the function)
conic_module = importlib.import_module("powergrasp.conic")
pytestmark = pytest.mark.skipif(not numba_available(), reason="the barrier max load is the numba backend's")


def _cases():
    out = [("fig1", load_grasp(*FIG1).grasp), ("fig6", load_grasp(*FIG6).grasp),
           ("allegro", load_grasp("allegro_right_hand", CONTACTS / "allegro_power.yaml").grasp)]
    rng = np.random.default_rng(11)
    while len(out) < 7:
        g = random_grasp(rng)
        try:
            optimize(g, backend="numpy")
        except Exception:  # noqa: BLE001 (infeasible or no internal force: not a case)
            continue
        out.append((f"random{len(out)}", g))
    return out


CASES = _cases()


@pytest.mark.parametrize("name,g", CASES, ids=[c[0] for c in CASES])
@pytest.mark.parametrize("s0", [1.0, 0.4])
def test_started_from_the_optimum_equals_its_own_phase_1_and_clarabel(name, g, s0, monkeypatch):
    """d = w / s0 with no base (s0 = 1: the load itself), or base = (1 - s0) w, d = w: the optimum of w lies on the
    ray at s0; s_max within the certificate of both the barrier's own start and Clarabel's, the same limiting set."""
    a = analyze(g)
    w = np.asarray(g.load, dtype=float)
    sol = optimize(g, a, backend="numba")
    for base, d in ((None, w / s0), ((1 - s0) * w, w)):
        own = robustness(g, d, a, base=base, backend="numba")
        with monkeypatch.context() as mp:  # the start is used: neither the barrier's own phase 1 nor Clarabel runs
            mp.setattr(optimize_module, "barrier_start", _not_called)
            mp.setattr(conic_module, "_solve", _not_called)
            started = robustness(g, d, a, base=base, backend="numba", start=sol)
        ref = robustness(g, d, a, base=base, backend="numpy")  # Clarabel
        assert started.s_max == pytest.approx(own.s_max, rel=3 * LOAD_RTOL), name
        assert started.s_max == pytest.approx(ref.s_max, rel=3 * LOAD_RTOL), name
        assert set(started.limiting) == set(ref.limiting), f"{name}: {started.limiting} vs Clarabel {ref.limiting}"


def _not_called(*args, **kwargs):
    raise AssertionError("the barrier's own phase 1 or Clarabel ran although the start fits")


def _same(r1, r2) -> bool:
    """Two Robustness results equal field by field (bits included)."""
    return (np.array_equal(r1.direction, r2.direction) and np.array_equal(r1.base, r2.base)
            and (r1.s_max == r2.s_max or (np.isnan(r1.s_max) and np.isnan(r2.s_max)))
            and r1.limiting == r2.limiting and r1.message == r2.message)


def test_an_optimum_that_does_not_fit_is_not_used(fig6, monkeypatch):
    """An optimum off the direction's ray, another grasp's optimum, another analysis' optimum: the result is the one
    without a start, bit for bit; an optimum of another load on the ray (1.1 w from base 0.5 w, s0 = 1.2) is used."""
    a = analyze(fig6)
    w = np.asarray(fig6.load, dtype=float)
    sol = optimize(fig6, a, backend="numba")
    other = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    assert _same(robustness(fig6, other, a, backend="numba", start=sol), robustness(fig6, other, a, backend="numba"))
    base = 0.5 * w
    sol2 = optimize(fig6, a, load=1.1 * w, backend="numba")
    assert _same(robustness(fig6, other, a, base=base, backend="numba", start=sol2),
                 robustness(fig6, other, a, base=base, backend="numba"))
    plain = robustness(fig6, w, a, base=base, backend="numba")
    with monkeypatch.context() as mp:  # used: the barrier's own phase 1 is not run
        mp.setattr(optimize_module, "barrier_start", _not_called)
        on_ray = robustness(fig6, w, a, base=base, backend="numba", start=sol2)
    assert on_ray.s_max == pytest.approx(plain.s_max, rel=3 * LOAD_RTOL)
    fig1 = load_grasp(*FIG1).grasp
    assert _same(robustness(fig6, w, a, backend="numba", start=optimize(fig1, backend="numba")),
                 robustness(fig6, w, a, backend="numba"))
    a_dense = analyze(fig6, dense=True)  # the same grasp, another analysis: its E may be another basis of R(E)
    sol_dense = optimize(fig6, a_dense, backend="numba")
    if not np.allclose(a_dense.E, a.E, atol=1e-12):
        assert _same(robustness(fig6, w, a, backend="numba", start=sol_dense), robustness(fig6, w, a, backend="numba"))
