"""powergrasp.conic: the two Clarabel SOCPs against formulations written here from the paper's constraints.

* :func:`max_min_margin` (phase 1): on the 1-D fig. 1 problem against a scan over y, on random grasps against cvxpy;
  its multipliers against what makes them a certificate (stationarity in s, complementary slackness, sensitivity).
* :func:`max_load_multiple`: against a bisection on the scan (fig. 1) and against cvxpy (fig. 6); its answer is
  where phase 1's margin crosses zero.
* Infeasible problems: a negative margin that no y beats, the limiting constraints named, Clarabel's
  infeasibility status when no s at all works.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from powergrasp import Grasp
from powergrasp.analysis import Analysis, analyze
from powergrasp.conic import ConicResult, max_load_multiple, max_min_margin
from powergrasp.cost import CONSTRAINTS, ForceCost

from conftest import FIG1_DT, FIG1_K, FIG1_LOAD, FIG1_NORMALS, FIG1_POINTS, random_grasp

# ----------------------------------------------------------------------------------------------- the constraints, again


def sigma(g: Grasp, a: Analysis, y, w) -> np.ndarray:
    """Constraint values (max force, min normal, friction) of t = -G_K^R w + E y from the paper's (6)-(8):
    (n, 3) for one y of shape (h,), (k, n, 3) for k of them, shape (k, h)."""
    Y = np.atleast_2d(np.asarray(y, dtype=float))
    P = (-a.G_KR @ np.asarray(w, dtype=float) + Y @ a.E.T).reshape(len(Y), g.n, 3)
    norm = np.linalg.norm(P, axis=2)
    pn = np.einsum("kij,ij->ki", P, g.normals)
    f_min, f_max, mu = (np.broadcast_to(np.asarray(v, dtype=float), (g.n,)) for v in (g.f_min, g.f_max, g.mu))
    out = np.stack([norm - f_max, f_min - pn, norm / np.sqrt(1 + mu**2) - pn], axis=2)
    return out[0] if np.ndim(y) == 1 else out


def scaled_margin(g: Grasp, a: Analysis, y, w):
    """The smallest margin min_ij -sigma_ij / f_max,i (phase 1's objective) at y (h,), or at each of k points (k, h)."""
    m = -sigma(g, a, y, w) / np.asarray(g.f_max, dtype=float)[:, None]
    return float(m.min()) if np.ndim(y) == 1 else m.min(axis=(1, 2))


def best_margin_1d(g: Grasp, a: Analysis, w: np.ndarray, lo: float = -80.0, hi: float = 80.0) -> tuple[float, float]:
    """(y*, max_y scaled_margin) for h = 1: a scan over [lo, hi], refined around the best grid point (the margin
    is concave in y, a minimum of concave functions)."""
    assert a.h == 1
    grid = np.linspace(lo, hi, 16001)
    k = int(np.argmax(scaled_margin(g, a, grid[:, None], w)))
    assert 0 < k < len(grid) - 1, "the best y is inside the scanned interval"
    step = grid[1] - grid[0]
    res = minimize_scalar(lambda y: -scaled_margin(g, a, np.array([y]), w), bounds=(grid[k] - step, grid[k] + step),
                          method="bounded", options={"xatol": 1e-12})
    return float(res.x), float(-res.fun)


def fig1(**kw) -> Grasp:
    return Grasp.from_arrays(FIG1_POINTS, FIG1_NORMALS, FIG1_DT.reshape(9, 1), FIG1_K, load=FIG1_LOAD, **kw)


def feasible_random_grasps(count: int) -> list[Grasp]:
    rng = np.random.default_rng(20)
    out: list[Grasp] = []
    while len(out) < count:
        g = random_grasp(rng)
        a = analyze(g)
        if a.h >= 2 and a.load_residual < 1e-9:
            out.append(g)
    return out


# ----------------------------------------------------------------------------------------------- phase 1


@pytest.mark.parametrize("case", ["printed", "heavy_load", "weak_fingers", "strong_squeeze"])
def test_max_min_margin_equals_a_scan_over_y(case):
    """fig. 1 has h = 1: the best margin over y is found by scanning y. Feasible, and three ways to be infeasible."""
    g = {"printed": fig1(), "heavy_load": fig1(), "weak_fingers": fig1(f_max=5.0), "strong_squeeze": fig1(f_min=6.0)}[case]
    w = 1e3 * FIG1_LOAD if case == "heavy_load" else FIG1_LOAD
    a = analyze(g)
    res = max_min_margin(ForceCost(g, a), w)
    assert isinstance(res, ConicResult) and res.ok, res.status
    y_scan, s_scan = best_margin_1d(g, a, w)
    assert res.s == pytest.approx(s_scan, abs=1e-7)
    assert scaled_margin(g, a, res.y, w) == pytest.approx(res.s, abs=1e-7)  # y attains it
    assert res.y.shape == (1,)
    if case != "heavy_load":  # there the limit is c1's maximum force, which y does not change: no unique y
        assert res.y[0] == pytest.approx(y_scan, abs=1e-4)
    assert (res.s > 0) == (case == "printed")  # s > 0 iff some y is strictly feasible
    assert res.s_upper == res.s and res.method == "clarabel" and res.multipliers.shape == (3, 3)


@pytest.mark.parametrize("g", feasible_random_grasps(4), ids=lambda g: f"n{g.n}")
def test_max_min_margin_against_cvxpy_with_unequal_force_limits(g):
    """Random grasps, f_max different per contact: margins are normalised by each contact's own f_max."""
    a = analyze(g)
    w = np.asarray(g.load)
    res = max_min_margin(ForceCost(g, a), w)
    y, s = cp.Variable(a.h), cp.Variable()
    t = -a.G_KR @ w + a.E @ y
    cons = []
    for i in range(g.n):
        p = t[3 * i:3 * i + 3]
        pn = g.normals[i] @ p
        F = g.f_max[i]
        cons += [cp.norm(p) - g.f_max[i] <= -s * F, g.f_min[i] - pn <= -s * F,
                 cp.norm(p) / np.sqrt(1 + g.mu[i] ** 2) - pn <= -s * F]
    cp.Problem(cp.Maximize(s), cons).solve(solver=cp.CLARABEL)
    assert res.ok and res.s == pytest.approx(float(s.value), abs=1e-6)
    # every constraint at the returned y has at least the margin s (relative to its contact's f_max)
    sig = sigma(g, a, res.y, w)
    assert np.all(sig <= -res.s * g.f_max[:, None] + 1e-7), sig + res.s * g.f_max[:, None]


@pytest.mark.parametrize("g", [fig1(), fig1(f_max=5.0), fig1(f_min=6.0), *feasible_random_grasps(2)],
                         ids=["fig1", "fig1_weak", "fig1_squeeze", "random_a", "random_b"])
def test_multipliers_certify_the_optimal_margin(g):
    """The multipliers are the dual of ``max s``: sum_ij f_max,i lambda_ij = 1 (stationarity in s), lambda >= 0,
    a constraint with slack has lambda = 0, and ``active`` lists exactly the tight ones, strongest first."""
    a = analyze(g)
    w = np.asarray(g.load)
    res = max_min_margin(ForceCost(g, a), w)
    lam = res.multipliers
    assert lam.min() > -1e-9
    np.testing.assert_allclose((lam * g.f_max[:, None]).sum(), 1.0, rtol=1e-6, err_msg="sum_ij f_max,i lambda_ij")
    slack = -sigma(g, a, res.y, w) / g.f_max[:, None] - res.s  # >= 0; zero where the constraint limits s
    assert slack.min() > -1e-7
    top = lam.max()
    for i, j in np.argwhere(slack > 1e-4):
        assert lam[i, j] < 1e-6 * top, (i, CONSTRAINTS[j], slack[i, j], lam[i, j])
    assert res.active, "a bounded optimum has limiting constraints"
    for i, name in res.active:
        assert slack[i, CONSTRAINTS.index(name)] < 1e-5, (i, name)
    strengths = [lam[i, CONSTRAINTS.index(name)] for i, name in res.active]
    assert strengths == sorted(strengths, reverse=True)


def test_multipliers_are_the_sensitivity_of_the_margin():
    """With f_min = 6 the palm contacts' minimum-normal constraints limit fig. 1: moving f_min of both by d moves
    the optimal margin by -(lambda_2 + lambda_3) d (either way); f_min of c1, not limiting, does not move it.
    (One palm contact alone is a degenerate direction: three constraints are tight with two unknowns y, s.)"""
    g = fig1(f_min=6.0)
    res = max_min_margin(ForceCost(g), FIG1_LOAD)
    assert {(1, "min_normal"), (2, "min_normal")} <= set(res.active)
    j = CONSTRAINTS.index("min_normal")
    lam = res.multipliers[1, j] + res.multipliers[2, j]
    d = 1e-4
    for sign in (1.0, -1.0):
        moved = max_min_margin(ForceCost(fig1(f_min=np.array([6.0, 6.0 + sign * d, 6.0 + sign * d]))), FIG1_LOAD)
        assert (moved.s - res.s) / (sign * d) == pytest.approx(-lam, rel=1e-3)
        c1 = max_min_margin(ForceCost(fig1(f_min=np.array([6.0 + sign * d, 6.0, 6.0]))), FIG1_LOAD)
        assert abs(c1.s - res.s) < 1e-3 * lam * d


def test_infeasible_load_names_the_constraints_that_cannot_be_met():
    """f_max = 5 N: the palm contacts cannot take enough normal force for friction (docs/paper-notes.md)."""
    g = fig1(f_max=5.0)
    a = analyze(g)
    res = max_min_margin(ForceCost(g, a), FIG1_LOAD)
    assert res.ok and res.s < 0
    assert best_margin_1d(g, a, FIG1_LOAD)[1] < 0  # no y at all has every margin positive
    assert {(1, "friction"), (2, "friction")} <= set(res.active)


# ----------------------------------------------------------------------------------------------- largest load


def max_load_by_bisection(g: Grasp, a: Analysis, d: np.ndarray, base: np.ndarray) -> float:
    """Largest s with max_y min_ij(-sigma_ij(y; base + s d)) >= 0, by bisection on s (that maximum is concave in s)."""
    lo, hi = 0.0, 1.0
    assert best_margin_1d(g, a, base + lo * d)[1] > 0
    while best_margin_1d(g, a, base + hi * d)[1] > 0:
        hi *= 2
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if best_margin_1d(g, a, base + mid * d)[1] >= 0 else (lo, mid)
    return 0.5 * (lo + hi)


def test_max_load_multiple_fig1_against_a_bisection():
    g = fig1()
    a = analyze(g)
    d = FIG1_LOAD
    res = max_load_multiple(ForceCost(g, a), d)
    assert res.ok and res.s > 1
    assert res.s == pytest.approx(max_load_by_bisection(g, a, d, np.zeros(6)), rel=1e-6)
    # the returned y resists s d: every sigma <= 0, and one is 0 (the load is the largest)
    sig = sigma(g, a, res.y, res.s * d)
    assert sig.max() == pytest.approx(0.0, abs=1e-7)


def test_max_load_multiple_fig6_against_cvxpy_with_a_base_load(fig6):
    a = analyze(fig6)
    cost = ForceCost(fig6, a)
    base = np.asarray(fig6.load)
    d = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])  # more weight, along z
    res = max_load_multiple(cost, d, base=base)
    y, s = cp.Variable(a.h), cp.Variable()
    t = -a.G_KR @ (base + s * d) + a.E @ y  # affine in (y, s)
    cons = []
    for i in range(fig6.n):
        p = t[3 * i:3 * i + 3]
        pn = fig6.normals[i] @ p
        cons += [cp.norm(p) <= fig6.f_max[i], pn >= fig6.f_min[i], cp.norm(p) / np.sqrt(1 + fig6.mu[i] ** 2) <= pn]
    cp.Problem(cp.Maximize(s), cons).solve(solver=cp.CLARABEL)
    assert res.ok and res.s == pytest.approx(float(s.value), rel=1e-6)
    # phase 1's margin crosses zero there: strictly feasible below, not above
    assert abs(max_min_margin(cost, base + res.s * d).s) < 1e-6
    assert max_min_margin(cost, base + 0.99 * res.s * d).s > 0
    assert max_min_margin(cost, base + 1.01 * res.s * d).s < 0


def test_max_load_multiple_is_in_units_of_the_direction(fig6):
    cost = ForceCost(fig6)
    d = np.asarray(fig6.load)
    one, two = max_load_multiple(cost, d), max_load_multiple(cost, 2 * d)
    assert two.s == pytest.approx(one.s / 2, rel=1e-7)
    with_base = max_load_multiple(cost, d, base=d)  # d already present: one d less to go
    assert with_base.s == pytest.approx(one.s - 1, rel=1e-7)


def test_max_load_multiple_reports_clarabel_infeasibility(fig6):
    """No direction (d = 0): with a base load nothing resists, no s works (primal infeasible); with a resistible base
    every s works (unbounded). Neither is an answer: ok is False and s is nan."""
    cost = ForceCost(fig6)
    w = np.asarray(fig6.load)
    none = max_load_multiple(cost, np.zeros(6), base=1e3 * w)
    assert not none.ok and "Infeasible" in none.status and np.isnan(none.s) and not none.active
    every = max_load_multiple(cost, np.zeros(6), base=w)
    assert not every.ok and np.isnan(every.s)
    # a base load that is itself too large: the largest multiple is negative (fewer d would be resisted)
    over = max_load_multiple(cost, w, base=1e3 * w)
    assert over.ok and over.s < -900
