"""The bundled Allegro grasps optimise: strictly feasible, converged, in equilibrium, V not above cvxpy's."""

import numpy as np
import pytest

from powergrasp.analysis import analyze
from powergrasp.control import simulate
from powergrasp.cost import ForceCost
from powergrasp.errors import InfeasibleError
from powergrasp.loading import load_grasp
from powergrasp.optimize import optimize, robustness
from powergrasp.scenario import scenario_from_spec

from conftest import CONTACTS

NAMES = ["allegro_power", "allegro_fingertip"]


@pytest.fixture(scope="module", params=NAMES)
def bundled(request):
    lg = load_grasp("allegro_right_hand", CONTACTS / f"{request.param}.yaml")
    a = analyze(lg.grasp)
    return request.param, lg, a, optimize(lg.grasp, a)


def equilibrium_residual(grasp, forces, w):
    """Relative |G t + w|: forces against the contact forces' size, moments against it times the grasp size."""
    r = grasp.G @ forces.ravel() + w
    scale = np.abs(forces).sum() + np.linalg.norm(w[:3])
    L = np.linalg.norm(grasp.points - grasp.origin, axis=1).max()
    return max(np.linalg.norm(r[:3]) / scale, np.linalg.norm(r[3:]) / (L * scale))


def test_optimum_strictly_feasible_converged_in_equilibrium(bundled):
    name, lg, a, sol = bundled
    g = lg.grasp
    assert sol.feasible and sol.converged, sol.message
    assert np.all(sol.margins < 0)
    assert np.all(np.isfinite(sol.forces)) and sol.min_hess_eig > 0
    np.testing.assert_allclose(sol.load, g.load)
    assert np.linalg.norm(g.load) == pytest.approx(0.3 * 9.81)  # the cylinder's weight is really resisted
    assert equilibrium_residual(g, sol.forces, sol.load) < 1e-9
    # every contact pushes (p.n >= f_min > 0) inside its cone, below f_max: checked on the forces themselves
    pn = np.einsum("ni,ni->n", sol.forces, g.normals)
    norm = np.linalg.norm(sol.forces, axis=1)
    assert np.all(pn > g.f_min) and np.all(norm < g.f_max)
    assert np.all(np.linalg.norm(sol.forces - pn[:, None] * g.normals, axis=1) < g.mu * pn)
    np.testing.assert_allclose(sol.torques, g.D.T @ sol.forces.ravel(), atol=1e-12)


def test_V_not_above_cvxpy_clarabel(bundled):
    import cvxpy as cp

    name, lg, a, sol = bundled
    g = lg.grasp
    cost = ForceCost(g, a)
    w = np.asarray(g.load)
    y = cp.Variable(a.h)
    t = cost.forces(np.zeros(a.h), w) + a.E @ y
    terms = []
    for i in range(g.n):
        p = t[3 * i : 3 * i + 3]
        pn = g.normals[i] @ p
        neg_sigma = [g.f_max[i] - cp.norm(p), pn - g.f_min[i], pn - cp.norm(p) / np.sqrt(1 + g.mu[i] ** 2)]
        terms += [0.5 * cp.power(s, -2) for s in neg_sigma]  # 1 / (2 sigma^2), convex for -sigma > 0
    prob = cp.Problem(cp.Minimize(cp.sum(cp.hstack(terms))))
    prob.solve(solver=cp.CLARABEL)
    assert prob.status == "optimal"
    V_ref = float(prob.value)
    assert sol.V <= V_ref * (1 + 1e-6)
    assert sol.V == pytest.approx(V_ref, rel=1e-4)  # the same objective: both find the same minimum
    assert cost.value(np.asarray(y.value), w) == pytest.approx(V_ref, rel=1e-4)


def test_power_grasp_has_uncontrollable_forces_fingertip_none(bundled):
    name, lg, a, sol = bundled
    if name == "allegro_power":
        assert a.h < a.g and a.uncontrollable.shape[1] == a.g - a.h > 0
    else:
        assert a.h == a.g and a.uncontrollable.shape[1] == 0


def test_weight_is_resisted_with_room_to_spare(bundled):
    name, lg, a, sol = bundled
    rob = robustness(lg.grasp, lg.grasp.load, a)
    assert rob.s_max > 2.0  # the grasp holds more than twice the cylinder's weight
    # just above s_max the load is no longer resistible, just below it is
    with pytest.raises(InfeasibleError):
        optimize(lg.grasp, a, load=lg.grasp.load * rob.s_max * 1.01)
    assert optimize(lg.grasp, a, load=lg.grasp.load * rob.s_max * 0.99).feasible


def test_bundled_history_simulates_within_the_cones(bundled):
    name, lg, a, sol = bundled
    history, controller = scenario_from_spec(lg.spec)
    hist = simulate(lg.grasp, a, history=history, controller=controller)
    assert hist.times[-1] == pytest.approx(2.0)
    assert np.all(hist.margins < 0)  # strictly feasible all along
    assert hist.V[0] > sol.V  # started at the phase-1 point, not at the optimum
    np.testing.assert_allclose(hist.y[49], sol.y, atol=1e-3 * np.linalg.norm(sol.y))  # converged before the step
