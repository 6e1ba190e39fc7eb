"""V, its gradient and Hessian (eqs. 20-28) against direct formulas and finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from powergrasp.analysis import analyze
from powergrasp.conic import max_min_margin
from powergrasp.cost import ForceCost, Weights

from conftest import random_grasp


def _direct_V(grasp, E, GKR, y, w, wts=(1.0, 1.0, 1.0)):
    """V written out contact by contact from the coefficient table of docs/paper-notes.md (a loop, independent of ForceCost)."""
    t = -GKR @ w + E @ y
    V = 0.0
    for i in range(grasp.n):
        p = t[3 * i : 3 * i + 3]
        nrm, pn = np.linalg.norm(p), p @ grasp.normals[i]
        sig = (nrm - grasp.f_max[i], -pn + grasp.f_min[i], nrm / np.sqrt(1 + grasp.mu[i] ** 2) - pn)
        if max(sig) >= 0:
            return np.inf
        V += sum(wj / (2 * s**2) for wj, s in zip(wts, sig))
    return V


def _feasible_points(cost, w, rng, k=4):
    """Random strictly feasible points around the phase-1 point."""
    res = max_min_margin(cost, w)
    assert res.ok and res.s > 0
    pts = []
    while len(pts) < k:
        y = res.y + rng.normal(size=cost.h) * rng.uniform(0.05, 1.0)
        if np.isfinite(cost.value(y, w)):
            pts.append(y)
    return pts


def _cases():
    rng = np.random.default_rng(7)
    out = []
    while len(out) < 6:
        g = random_grasp(rng)
        a = analyze(g)
        if a.h == 0:
            continue
        c = ForceCost(g, a, Weights(1.3, 0.7, 2.0))
        r = max_min_margin(c, g.load)
        if r.ok and r.s > 0.02:
            out.append(g)
    return out


CASES = _cases()


@pytest.mark.parametrize("k", range(len(CASES)))
def test_value_matches_direct_formula(k):
    g = CASES[k]
    a = analyze(g)
    wts = Weights(1.3, 0.7, 2.0)
    cost = ForceCost(g, a, wts)
    rng = np.random.default_rng(k)
    for y in _feasible_points(cost, g.load, rng):
        assert cost.value(y, g.load) == pytest.approx(_direct_V(g, a.E, a.G_KR, y, g.load, (1.3, 0.7, 2.0)), rel=1e-12)
    # batched values agree with single values, inf outside
    Y = np.array(_feasible_points(cost, g.load, rng) + [1e6 * np.ones(cost.h)])
    Vs = cost.values(Y, g.load)
    assert np.isinf(Vs[-1])
    np.testing.assert_allclose(Vs[:-1], [cost.value(y, g.load) for y in Y[:-1]], rtol=1e-13, atol=1e-8,
                               err_msg="values() vs value()")


@pytest.mark.parametrize("k", range(len(CASES)))
def test_gradient_and_hessian_match_finite_differences(k):
    g = CASES[k]
    cost = ForceCost(g, analyze(g), Weights(1.3, 0.7, 2.0))
    w = g.load
    rng = np.random.default_rng(100 + k)
    for y in _feasible_points(cost, w, rng):
        V, grad, H = cost.derivatives(y, w)
        eps = 1e-6 * max(1.0, np.linalg.norm(y))
        fd_g = np.zeros(cost.h)
        fd_H = np.zeros((cost.h, cost.h))
        for j in range(cost.h):
            e = np.zeros(cost.h)
            e[j] = eps
            fd_g[j] = (cost.value(y + e, w) - cost.value(y - e, w)) / (2 * eps)
            fd_H[:, j] = (cost.derivatives(y + e, w)[1] - cost.derivatives(y - e, w)[1]) / (2 * eps)
        np.testing.assert_allclose(grad, fd_g, rtol=1e-5, atol=1e-7 * np.abs(grad).max(),
                                   err_msg="gradient vs finite differences")
        np.testing.assert_allclose(H, fd_H, rtol=1e-5, atol=1e-7 * np.abs(H).max(), err_msg="Hessian vs finite differences")
        np.testing.assert_allclose(H, H.T, rtol=1e-12, atol=1e-14 * np.abs(H).max(), err_msg="Hessian symmetry")
        assert np.linalg.eigvalsh(H).min() > 0  # V is convex on the feasible set


def test_dV_dw_matches_finite_differences(fig6):
    cost = ForceCost(fig6)
    w = np.asarray(fig6.load)
    y = max_min_margin(cost, w).y
    dw = cost.dV_dw(y, w)
    fd = np.array([(cost.value(y, w + 1e-6 * e) - cost.value(y, w - 1e-6 * e)) / 2e-6 for e in np.eye(6)])
    np.testing.assert_allclose(dw, fd, rtol=1e-5, atol=1e-8, err_msg="dV/dw vs finite differences")


def test_sigma_columns_and_infeasible_value(fig1):
    cost = ForceCost(fig1)
    w = np.asarray(fig1.load)
    y = np.array([0.0])
    t = cost.forces(y, w).reshape(3, 3)
    sig = cost.sigma(y, w)
    for i in range(3):
        nrm, pn = np.linalg.norm(t[i]), t[i] @ fig1.normals[i]
        assert sig[i, 0] == pytest.approx(nrm - 10.0)
        assert sig[i, 1] == pytest.approx(0.1 - pn)
        assert sig[i, 2] == pytest.approx(nrm / np.sqrt(1.49) - pn)
    assert np.any(sig >= 0) and cost.value(y, w) == np.inf
    V, grad, H = cost.derivatives(y, w)
    assert V == np.inf and np.all(np.isnan(grad))


def test_weights_validation():
    with pytest.raises(ValueError):
        Weights(max_force=0.0)
    with pytest.raises(ValueError):
        Weights(friction=float("nan"))
