"""The optimiser against an independent minimiser (scipy) and an independent conic solver (cvxpy)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize as sp_minimize

from powergrasp.analysis import analyze
from powergrasp.conic import max_min_margin
from powergrasp.cost import ForceCost, Weights
from powergrasp.errors import InfeasibleError, InputError
from powergrasp.grasp import Grasp
from powergrasp.optimize import optimize, robustness

from conftest import assert_norm_close, random_grasp


def _rel_eq_residual(grasp, sol):
    G = grasp.G
    t = sol.forces.ravel()
    w = sol.load
    return np.linalg.norm(G @ t + w) / max(np.linalg.norm(w), np.linalg.norm(G @ np.abs(t)))


def _check_optimum(grasp, sol, weights=None):
    assert sol.feasible and sol.converged, sol.message
    assert np.all(sol.margins < 0)
    assert _rel_eq_residual(grasp, sol) < 1e-9
    cost = ForceCost(grasp, analyze(grasp), weights or Weights())
    V, g, H = cost.derivatives(sol.y, sol.load)
    assert V == pytest.approx(sol.V, rel=1e-12)
    F = grasp.f_max.max()
    assert_norm_close(g * F, 0, atol=1e-8 * V, err_msg="gradient at the optimum (times f_max)")
    assert sol.min_hess_eig > 0
    # independent minimiser from the same start, on V alone (no derivatives of ours)
    ref = sp_minimize(lambda y: cost.value(y, sol.load), sol.start, method="Nelder-Mead",
                      options={"xatol": 1e-10, "fatol": 1e-14, "maxiter": 20000, "maxfev": 40000})
    assert sol.V <= ref.fun * (1 + 1e-9)
    np.testing.assert_allclose(sol.y, ref.x, rtol=1e-5, atol=1e-4 * max(1.0, np.linalg.norm(sol.y)), err_msg="y vs Nelder-Mead")


def test_fig1_optimum(fig1):
    sol = optimize(fig1)
    _check_optimum(fig1, sol)
    assert sol.y.shape == (1,) and sol.torques.shape == (1,)
    # the palm contacts need |tau| >= 11.6 Nm of squeeze for friction (docs/paper-notes.md), so the paper's -7.7371 is out
    assert abs(sol.torques[0]) > 11.6


def test_fig6_optimum_and_symmetry(fig6):
    sol = optimize(fig6)
    _check_optimum(fig6, sol)
    assert sol.y.shape == (4,)
    # torques of joints 1 and 4 (prismatic, contacts c1/c3 on them only push along x) are zero
    np.testing.assert_allclose(sol.torques[[0, 3]], 0, atol=1e-8, err_msg="torques of the prismatic joints 1 and 4")


@pytest.mark.parametrize("seed", range(5))
def test_random_grasps(seed):
    rng = np.random.default_rng(1000 + seed)
    for _ in range(50):
        g = random_grasp(rng)
        if analyze(g).h == 0:
            continue
        try:
            sol = optimize(g, weights=Weights(1.0, 2.0, 0.5))
        except InfeasibleError:
            continue
        _check_optimum(g, sol, Weights(1.0, 2.0, 0.5))
        return
    pytest.fail("no feasible random grasp generated")


def test_gradient_method_reaches_same_optimum(fig6):
    newton = optimize(fig6)
    grad = optimize(fig6, method="gradient", max_iter=20000, tol=1e-6)
    assert grad.converged, grad.message
    assert grad.V == pytest.approx(newton.V, rel=1e-8)
    np.testing.assert_allclose(grad.y, newton.y, rtol=1e-5, atol=1e-3, err_msg="y: gradient vs Newton")


def test_not_converged_is_reported(fig6):
    sol = optimize(fig6, method="gradient", max_iter=3, phase1="barrier")  # from the centred phase-1 point
    assert not sol.converged and sol.iterations == 3 and "NOT converged" in sol.message


def test_invariant_under_contact_reordering(fig6):
    sol = optimize(fig6)
    order = [2, 0, 3, 1]
    sol_p = optimize(fig6.permuted(order))
    assert sol_p.V == pytest.approx(sol.V, rel=1e-9)
    np.testing.assert_allclose(sol_p.forces, sol.forces[order], rtol=1e-5, atol=1e-7, err_msg="forces of the permuted grasp")


def test_unit_scaling(fig6):
    # lengths in metres instead of centimetres: forces unchanged, torques scale by 0.01 (revolute) or 1 (prismatic)
    g = fig6
    s = 0.01
    gm = Grasp.from_arrays(g.points * s, g.normals, g.D * s, g.K / s, mu=g.mu, f_min=g.f_min, f_max=g.f_max,
                           load=np.r_[g.load[:3], g.load[3:] * s])
    a, b = optimize(g), optimize(gm)
    np.testing.assert_allclose(a.forces, b.forces, rtol=1e-5, atol=1e-7, err_msg="forces in metres vs centimetres")
    assert b.V == pytest.approx(a.V, rel=1e-9)


def test_phase1_against_cvxpy(fig1, fig6):
    import cvxpy as cp

    for g in (fig1, fig6):
        cost = ForceCost(g)
        w = np.asarray(g.load)
        res = max_min_margin(cost, w)
        y, s = cp.Variable(cost.h), cp.Variable()
        t = cost.forces(np.zeros(cost.h), w) + cost.E @ y
        cons = []
        for i in range(g.n):
            p = t[3 * i : 3 * i + 3]
            pn = g.normals[i] @ p
            F = g.f_max[i]
            cons += [cp.norm(p) - g.f_max[i] + s * F <= 0, g.f_min[i] - pn + s * F <= 0,
                     cp.norm(p) / np.sqrt(1 + g.mu[i] ** 2) - pn + s * F <= 0]
        cp.Problem(cp.Maximize(s), cons).solve()
        assert res.s == pytest.approx(float(s.value), abs=1e-6)


def test_infeasible_names_contacts(fig1):
    # f_max = 5 N: the palm contacts cannot get enough normal force for friction
    g = Grasp.from_arrays(fig1.points, fig1.normals, fig1.D, fig1.K, mu=0.7, f_min=0.1, f_max=5.0, load=fig1.load,
                          contact_names=["finger", "palm_low", "palm_high"])
    with pytest.raises(InfeasibleError) as exc:
        optimize(g)
    msg = str(exc.value)
    assert "palm_low.friction" in msg and "palm_high.friction" in msg
    assert exc.value.exit_code == 3


def test_unresistible_load_direction():
    # two contacts: no contact force makes a moment about the line through them (rank G = 5)
    g = Grasp.from_arrays([[0, 0, 0], [1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], np.eye(6), mu=0.7, f_min=0.1, f_max=10.0)
    a = analyze(g)
    assert a.rank_G == 5
    with pytest.raises(InfeasibleError, match="no contact force can resist") as exc:
        optimize(g, load=[0, 0, 0, 1.0, 0, 0])
    assert exc.value.exit_code == 3
    rob = robustness(g, [0, 0, 0, 1.0, 0, 0])
    assert rob.s_max == 0.0


def test_infeasible_user_start_is_reported(fig6):
    with pytest.raises(InputError, match="not strictly feasible"):
        optimize(fig6, y0=np.zeros(4))
    with pytest.raises(InputError, match="h = 4"):
        optimize(fig6, y0=np.zeros(3))
    sol = optimize(fig6)
    again = optimize(fig6, y0=sol.y + 0.1)
    assert again.converged and again.V == pytest.approx(sol.V, rel=1e-10)


def test_max_load_against_bisection(fig6):
    d = np.asarray(fig6.load)
    rob = robustness(fig6, d)
    assert rob.s_max > 1
    # just below s_max a strictly feasible y exists, just above none does
    optimize(fig6, load=0.99 * rob.s_max * d)
    with pytest.raises(InfeasibleError):
        optimize(fig6, load=1.01 * rob.s_max * d)


def test_h_zero_path():
    # three palm contacts (D = 0): nothing to optimise, the particular solution is the answer
    P = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]])
    N = np.array([[0, 0, 1.0]] * 3)
    g = Grasp.from_arrays(P, N, np.zeros((9, 1)), load=[0, 0, -3, -1, 1, 0])
    a = analyze(g)
    assert a.h == 0
    sol = optimize(g, a)
    assert sol.converged and sol.iterations == 0 and sol.y.shape == (0,) and not sol.events
    np.testing.assert_allclose(sol.forces[:, 2], 1.0, rtol=1e-5, atol=1e-8, err_msg="normal forces of the palm contacts")
    assert np.all(sol.margins < 0)
    with pytest.raises(InfeasibleError):  # squeezing is impossible, so a load that needs it is not resistible
        optimize(g, a, load=[0, 0, -3, 1, -1, 0])


def test_rigid_motion_invariance(fig6):
    from scipy.spatial.transform import Rotation

    R = Rotation.from_rotvec([0.3, -0.5, 0.9]).as_matrix()
    p = np.array([1.0, -2.0, 0.5])
    g = fig6
    Rb = np.kron(np.eye(g.n), R)
    w = np.asarray(g.load)
    # wrench about the moved origin (the origin moves with the scene)
    wm = np.r_[R @ w[:3], R @ w[3:]]
    gm = Grasp.from_arrays(g.points @ R.T + p, g.normals @ R.T, Rb @ g.D, Rb @ g.K @ Rb.T, mu=g.mu, f_min=g.f_min,
                           f_max=g.f_max, origin=R @ g.origin + p, load=wm)
    a, b = optimize(g), optimize(gm)
    assert b.V == pytest.approx(a.V, rel=1e-9)
    np.testing.assert_allclose(b.forces, a.forces @ R.T, rtol=1e-5, atol=1e-7, err_msg="forces of the moved grasp")
    np.testing.assert_allclose(b.torques, a.torques, rtol=1e-5, atol=1e-7, err_msg="torques of the moved grasp")


@pytest.mark.parametrize("method", ["newton", "gradient"])
def test_V_decreases_and_iterates_stay_feasible(fig6, method):
    from powergrasp.optimize import feasible_start, minimize

    cost = ForceCost(fig6)
    w = np.asarray(fig6.load)
    y0, _ = feasible_start(cost, w)
    trail = []
    minimize(cost, w, y0, method=method, max_iter=300, callback=lambda y, V: trail.append((y, V)))
    Vs = np.array([V for _, V in trail])
    assert len(Vs) > 3 and np.all(np.diff(Vs) < 0)
    assert all(np.all(cost.sigma(y, w) < 0) for y, _ in trail)
