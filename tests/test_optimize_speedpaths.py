"""The fast starts of :func:`powergrasp.optimize.optimize` (issue 15) give the same optimum as the centred phase 1.

* cold (``y0`` omitted, nothing remembered): the barrier phase 1 stopped early (:func:`quick_start`), or y = 0
  when the particular solution already is a good start; the optimum is today's (start: the centred phase-1 point
  of :func:`feasible_start`) to 1e-9, on fig. 6, the Allegro power grasp and random grasps, with both backends;
* warm (``warm=True``): the previous optimum of the grasp when it is strictly feasible for the new load, else the
  cold start; a load the grasp cannot resist still raises :class:`InfeasibleError` with its data;
* ``ForceSolution.start_from`` says which start was used, and a cold call never uses a remembered optimum.
"""

from __future__ import annotations

import numpy as np
import pytest

from powergrasp.analysis import analyze
from powergrasp.cost import ForceCost, cost_for
from powergrasp.errors import InfeasibleError
from powergrasp.grasp import Grasp
from powergrasp.kernels import Phase1Status
from powergrasp.loading import load_grasp
from powergrasp.optimize import (PHASE1_CENTERED, PHASE1_KAPPA, PHASE1_MAX_NEWTON, PHASE1_MU, START_FROM,
                                 STRICT_MARGIN, feasible_start, optimize)

from conftest import CONTACTS, random_grasp

BACKENDS = ["numpy", "numba"]
RTOL = 1e-9


def rel(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


@pytest.fixture(scope="module")
def allegro():
    return load_grasp("allegro_right_hand", CONTACTS / "allegro_power.yaml").grasp


@pytest.fixture(scope="module")
def grasps(fig6, allegro):
    out = [("fig6", fig6), ("allegro_power", allegro)]
    rng = np.random.default_rng(15)
    while len(out) < 6:
        g = random_grasp(rng, n=int(rng.integers(3, 10)))
        if analyze(g).h == 0:
            continue
        try:
            feasible_start(cost_for(g, backend="numpy"), np.asarray(g.load), phase1="clarabel")
        except InfeasibleError:
            continue
        out.append((f"random{len(out)}", g))
    return out


def same_optimum(sol, ref, what: str) -> None:
    assert sol.converged and ref.converged, what
    for f in ("y", "forces", "torques", "margins"):
        d = rel(getattr(sol, f), getattr(ref, f))
        assert d <= RTOL, f"{what}: {f} differs by {d:.1e}"
    assert abs(sol.V - ref.V) <= RTOL * ref.V, f"{what}: V"


@pytest.mark.parametrize("backend", BACKENDS)
def test_cold_start_gives_the_centred_phase1_optimum(grasps, backend):
    for name, g in grasps:
        a = analyze(g)
        w = np.asarray(g.load, dtype=float)
        y_c, _ = feasible_start(ForceCost(g, a, backend=backend), w, phase1="barrier")  # today's start
        ref = optimize(g, a, y0=y_c, backend=backend)
        for phase1 in ("auto", "barrier", "clarabel"):
            sol = optimize(g, a, backend=backend, phase1=phase1)
            assert sol.start_from in ("phase1", "particular") and sol.phase1 in ("barrier", "clarabel"), name
            assert np.all(sol.margins < 0) and sol.start_margin > STRICT_MARGIN, name
            same_optimum(sol, ref, f"{backend} {name} cold ({phase1})")


@pytest.mark.parametrize("backend", BACKENDS)
def test_warm_start_gives_the_cold_optimum(grasps, backend):
    for name, g in grasps:
        a = analyze(g)
        w = np.asarray(g.load, dtype=float)
        first = optimize(g, a, backend=backend)
        assert first.start_from != "previous"
        for k, f in enumerate((1.02, 0.97, 1.0, 1.05)):
            sol = optimize(g, a, load=f * w, backend=backend, warm=True)
            assert sol.start_from == "previous" and sol.phase1 == "", f"{name} {f}"
            if k == 2:  # back at w: the start is the optimum for 0.97 w, not w's (only the last is kept)
                assert rel(sol.start, first.y) > 0
            cold = optimize(g, a, load=f * w, backend=backend)
            assert cold.start_from in ("phase1", "particular")
            same_optimum(sol, cold, f"{backend} {name} warm after a load change to {f} w")
            optimize(g, a, load=f * w, backend=backend, warm=True)  # the previous optimum is f w's again


def test_a_cold_call_never_uses_the_remembered_optimum(fig6):
    a = analyze(fig6)
    s1 = optimize(fig6, a, backend="numba")
    optimize(fig6, a, load=1.1 * np.asarray(fig6.load), backend="numba")  # remembers another optimum
    s2 = optimize(fig6, a, backend="numba")
    assert s1.start_from == s2.start_from == "phase1"
    assert np.array_equal(s1.start, s2.start) and np.array_equal(s1.y, s2.y) and s1.iterations == s2.iterations


def test_start_from_names_every_start(fig6):
    a = analyze(fig6)
    assert optimize(fig6, a, backend="numba").start_from == "phase1"
    assert optimize(fig6, a, backend="numpy").start_from == "phase1"  # Clarabel
    sol = optimize(fig6, a, backend="numba", warm=True)
    assert sol.start_from == "previous" and sol.iterations == 0 and np.array_equal(sol.start, sol.y)
    given = optimize(fig6, a, y0=sol.y, backend="numba", warm=True)  # y0 wins over the remembered optimum
    assert given.start_from == "y0" and given.phase1 == ""
    assert set(START_FROM) == {"y0", "previous", "particular", "phase1"}


@pytest.mark.parametrize("backend", BACKENDS)
def test_an_infeasible_previous_optimum_falls_back_to_phase1(fig6, backend):
    a = analyze(fig6)
    ref = optimize(fig6, a, backend=backend)
    cost = cost_for(fig6, a, None, backend)
    for bad in (np.full(cost.h, 1e3), np.zeros(cost.h), np.full(cost.h, np.nan)):
        cost.last_y = bad  # not strictly feasible for w (y = 0 violates the minimum normal force here)
        sol = optimize(fig6, a, backend=backend, warm=True)
        assert sol.start_from == "phase1", bad
        same_optimum(sol, ref, f"{backend}: fallback from {bad[:1]}")
        assert np.array_equal(cost.last_y, sol.y)  # and the new optimum is remembered


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_warm_load_change_the_grasp_cannot_resist_still_raises(fig6, backend):
    a = analyze(fig6)
    w = np.asarray(fig6.load, dtype=float)
    optimize(fig6, a, backend=backend)
    cost = cost_for(fig6, a, None, backend)
    kept = cost.last_y.copy()
    with pytest.raises(InfeasibleError) as cold:
        optimize(fig6, a, load=1e3 * w, backend=backend)
    with pytest.raises(InfeasibleError) as warm:
        optimize(fig6, a, load=1e3 * w, backend=backend, warm=True)
    assert warm.value.exit_code == 3 and warm.value.field == "load"
    assert warm.value.active and warm.value.best_margin is not None and warm.value.best_margin <= STRICT_MARGIN
    assert warm.value.load == cold.value.load and warm.value.active == cold.value.active
    assert str(warm.value) == str(cold.value)
    assert np.array_equal(cost.last_y, kept)  # a failed call does not replace the remembered optimum
    sol = optimize(fig6, a, backend=backend, warm=True)
    assert sol.start_from == "previous" and sol.iterations == 0


def test_a_warm_load_outside_the_range_of_G_still_raises():
    """A load with a part no contact force can resist is refused before the remembered optimum is tried
    (two contacts on the x axis: rank G = 5, the moment about x is not resistible)."""
    rng = np.random.default_rng(3)
    g = Grasp.from_arrays(np.array([[0.1, 0, 0], [-0.1, 0, 0]]), np.array([[-1.0, 0, 0], [1.0, 0, 0]]),
                          rng.normal(size=(6, 6)), np.eye(6), mu=0.8, f_min=0.1, f_max=10.0)
    a = analyze(g)
    assert a.rank_G == 5 and a.h > 0
    assert optimize(g, a, backend="numba").converged
    for warm in (False, True):
        with pytest.raises(InfeasibleError) as e:
            optimize(g, a, load=[0, 0, 0, 1, 0, 0], backend="numba", warm=warm)
        assert e.value.exit_code == 3 and e.value.field == "load" and e.value.residual is not None
        assert "no contact force can resist" in str(e.value)


@pytest.mark.parametrize("backend", BACKENDS)
def test_early_phase1_stops_at_once_when_the_particular_solution_is_central(fig6, backend):
    """y = 0 as the start (``start_from="particular"``) when -G_K^R w is already a near-central strict point:
    here the kernel's load terms are set to the optimum's contact forces, so y = 0 is the optimum itself."""
    a = analyze(fig6)
    sol = optimize(fig6, a, backend=backend)
    c = cost_for(fig6, a, None, backend)
    P0 = np.ascontiguousarray(sol.forces)
    pn0 = np.einsum("ni,ni->n", P0, c.normals)
    args = (P0, pn0, c.K, c.force_scale, PHASE1_KAPPA, PHASE1_MU, PHASE1_CENTERED, PHASE1_MAX_NEWTON, STRICT_MARGIN)
    y, s, status, steps, bound = c.kernels.phase1(*args, True)
    assert status == Phase1Status.FOUND and steps == 0 and not np.any(y) and bound == np.inf
    assert s == pytest.approx(c.kernels.min_margin(sol.margins, c.force_scale), rel=1e-12)
    y2, s2, status2, steps2, bound2 = c.kernels.phase1(*args)  # not early: centres to its bound
    assert status2 == Phase1Status.FOUND and steps2 > 0 and np.isfinite(bound2)


def test_early_phase1_same_in_both_backends(grasps):
    for name, g in grasps:
        w = np.asarray(g.load, dtype=float)
        out = {}
        for be in BACKENDS:
            c = cost_for(g, backend=be)
            P0, pn0 = c.load_terms(w)
            out[be] = c.kernels.phase1(P0, pn0, c.K, c.force_scale, PHASE1_KAPPA, PHASE1_MU, PHASE1_CENTERED,
                                       PHASE1_MAX_NEWTON, STRICT_MARGIN, True)
        (yn, sn, stn, kn, _), (yb, sb, stb, kb, _) = out["numpy"], out["numba"]
        assert stn == stb == Phase1Status.FOUND and kn == kb, name
        assert rel(yb, yn) <= 1e-8 and abs(sb - sn) <= 1e-8 * abs(sn), name


def test_early_phase1_takes_fewer_newton_steps(fig6, allegro):
    """The point of the early stop: fewer phase-1 Newton steps than centring to the bound (fig. 6: 10, Allegro: 20)."""
    for g in (fig6, allegro):
        c = cost_for(g, backend="numpy")
        P0, pn0 = c.load_terms(np.asarray(g.load, dtype=float))
        args = (P0, pn0, c.K, c.force_scale, PHASE1_KAPPA, PHASE1_MU, PHASE1_CENTERED, PHASE1_MAX_NEWTON,
                STRICT_MARGIN)
        assert c.kernels.phase1(*args, True)[3] <= c.kernels.phase1(*args)[3] // 2
