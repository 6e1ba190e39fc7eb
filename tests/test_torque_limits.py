"""Joint torque limits (``torque_limits:``, ``Grasp.tau_max``): the constraint kind ``|tau_k| <= tau_max,k`` with
``tau = D^T t`` in V, phase 1, the optimiser, ``--max-load``, the controller and the margins.

Every number is checked against a computation written here: V and sigma from their definitions, finite differences
of V and of its gradient, a cvxpy + Clarabel formulation of the feasibility and max-load programs, a direct scipy
minimisation of V; and the results without limits against the outputs recorded before torque limits existed.
"""

from __future__ import annotations

import json
import cvxpy as cp
import numpy as np
import pytest
from scipy.optimize import minimize as scipy_minimize

from powergrasp import load_grasp
from powergrasp.analysis import analyze
from powergrasp.conic import max_min_margin
from powergrasp.control import simulate
from powergrasp.controller import Controller, LoadEvent, LoadHistory
from powergrasp.cost import TORQUE, ForceCost, Weights, cost_for
from powergrasp.errors import InfeasibleError
from powergrasp.optimize import optimize, robustness

from conftest import CONTACTS, DATA, FIG1, FIG6, random_grasp

BACKENDS = ["numpy", "numba"]
WEIGHTS = Weights(1.3, 0.7, 2.0, 1.7)
DEFAULT_WEIGHTS = Weights()
TIGHT = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10}  # cvxpy's Clarabel, as tight as ours


# ------------------------------------------------------------------------------------- independent definitions
def ref_sigmas(g, a, y, w):
    """(contact sigma (n, 3), joint sigma (l, 2), the limited columns) from the definitions (docs/torque-limits.md)."""
    t = -a.G_KR @ np.asarray(w, float) + a.E @ np.asarray(y, float)
    P = t.reshape(g.n, 3)
    r = np.linalg.norm(P, axis=1)
    pn = np.einsum("ni,ni->n", P, g.normals)
    alpha = 1.0 / np.sqrt(1.0 + g.mu ** 2)
    sig = np.stack([r - g.f_max, g.f_min - pn, alpha * r - pn], axis=1)
    lim = np.flatnonzero(np.isfinite(g.torque_limits))
    tau = (g.D.T @ t)[lim]
    tm = g.torque_limits[lim]
    F = g.f_max.max()
    sig_t = np.stack([(F / tm) * (tau - tm), (F / tm) * (-tau - tm)], axis=1)
    return sig, sig_t, lim


def ref_V(g, a, y, w, weights=DEFAULT_WEIGHTS):
    sig, sig_t, _ = ref_sigmas(g, a, y, w)
    if np.any(sig >= 0) or np.any(sig_t >= 0):
        return np.inf
    wv = weights.as_array()
    return float(0.5 * (wv[:3] / sig ** 2).sum() + 0.5 * wv[3] * (1.0 / sig_t ** 2).sum())


def _V_of_y(y, g, a, w, weights):
    """:func:`ref_V` with y first (scipy's argument order)."""
    return ref_V(g, a, y, w, weights)


def _socp(g, a, w_base, d=None, margin=False):
    """cvxpy + Clarabel: max s with every constraint (contacts and joints) met by t = -G_K^R (w0 + s d) + E y
    (``d``), or the largest smallest normalised margin s for the load w0 (``margin``). Returns (status, s, y)."""
    y = cp.Variable(a.h)
    s = cp.Variable()
    w = w_base if d is None else w_base + s * d
    t = -a.G_KR @ w + a.E @ y
    F = float(g.f_max.max())
    sc = s if margin else 0.0
    alpha = 1.0 / np.sqrt(1.0 + g.mu ** 2)
    cons = []
    for i in range(g.n):
        p = t[3 * i:3 * i + 3]
        pn = g.normals[i] @ p
        Fi = g.f_max[i] if g.f_max[i] > 0 else 1.0
        cons += [cp.norm(p) <= g.f_max[i] - sc * Fi, pn - g.f_min[i] >= sc * Fi, alpha[i] * cp.norm(p) <= pn - sc * Fi]
    lim = np.flatnonzero(np.isfinite(g.torque_limits))
    for k in lim:
        tm = g.torque_limits[k]
        cons += [cp.abs(g.D[:, k] @ t) * (F / tm) <= F - sc * F]
    prob = cp.Problem(cp.Maximize(s), cons + ([s <= 1e6] if d is not None else []))
    prob.solve(solver=cp.CLARABEL, **TIGHT)
    return prob.status, (float(s.value) if s.value is not None else np.nan), y.value


def _feasible(g, a, w) -> bool:
    """Some y meets every constraint (contacts and joints) for the load w (cvxpy + Clarabel feasibility)."""
    y = cp.Variable(a.h)
    t = -a.G_KR @ w + a.E @ y
    alpha = 1.0 / np.sqrt(1.0 + g.mu ** 2)
    cons = []
    for i in range(g.n):
        p = t[3 * i:3 * i + 3]
        cons += [cp.norm(p) <= g.f_max[i], g.normals[i] @ p >= g.f_min[i], alpha[i] * cp.norm(p) <= g.normals[i] @ p]
    for k in np.flatnonzero(np.isfinite(g.torque_limits)):
        cons += [cp.abs(g.D[:, k] @ t) <= g.torque_limits[k]]
    prob = cp.Problem(cp.Minimize(0), cons)
    prob.solve(solver=cp.CLARABEL, **TIGHT)
    return prob.status == cp.OPTIMAL


def _limited_random(seed: int):
    """A random grasp (conftest) with torque limits 1.2 |tau| at its phase-1 point on about half of its columns."""
    rng = np.random.default_rng(seed)
    while True:
        g = random_grasp(rng)
        a = analyze(g)
        if a.h == 0:
            continue
        res = max_min_margin(ForceCost(g, a, backend="numpy"), g.load)
        if not (res.ok and res.s > 0.01):
            continue
        tau = g.D.T @ (-a.G_KR @ g.load + a.E @ res.y)
        tm = np.where(rng.uniform(size=g.m) < 0.5, 1.2 * np.abs(tau) + 0.05, np.inf)
        if not np.isfinite(tm).any():
            tm[0] = 1.2 * abs(tau[0]) + 0.05
        return g.with_torque_limits(tm), res.y


@pytest.fixture(scope="module")
def fig1_grasp():
    return load_grasp(*FIG1).grasp


@pytest.fixture(scope="module")
def limited_cases(fig1_grasp):
    g6 = load_grasp(*FIG6).grasp
    out = [("fig1", fig1_grasp.with_torque_limits(19.5), None),
           ("fig6", g6.with_torque_limits([1.0, np.inf, 2.0, 1.0, np.inf, 2.0]), None)]
    for seed in (3, 11, 17):
        g, y = _limited_random(seed)
        out.append((f"random{seed}", g, y))
    return out


def _points(cost, w, y0, rng, k=3):
    pts = [y0]
    while len(pts) < k:
        y = y0 + 0.05 * rng.normal(size=cost.h)
        if np.isfinite(cost.value(y, w)):
            pts.append(y)
    return pts


# -------------------------------------------------------------------------------------------- sigma, V, dV, d2V
@pytest.mark.parametrize("backend", BACKENDS)
def test_sigma_value_and_derivatives_against_definitions_and_finite_differences(limited_cases, backend):
    rng = np.random.default_rng(1)
    for name, g, y0 in limited_cases:
        a = analyze(g)
        cost = ForceCost(g, a, WEIGHTS, backend=backend)
        assert cost.n_limited == int(np.isfinite(g.torque_limits).sum()) > 0, name
        w = np.asarray(g.load, float)
        if y0 is None:
            y0 = optimize(g, a, backend=backend).y
        for y in _points(cost, w, y0, rng):
            sig, sig_t, lim = ref_sigmas(g, a, y, w)
            np.testing.assert_allclose(cost.sigma(y, w), sig, rtol=1e-10, atol=1e-10, err_msg=f"{name} sigma")
            np.testing.assert_allclose(cost.joint_sigma(y, w), sig_t, rtol=1e-10, atol=1e-10,
                                       err_msg=f"{name} joint sigma")
            assert tuple(cost.joints) == tuple(lim)
            V, grad, H = cost.derivatives(y, w)
            assert V == pytest.approx(ref_V(g, a, y, w, WEIGHTS), rel=1e-11), name
            assert cost.value(y, w) == pytest.approx(V, rel=1e-13)
            assert cost.values(np.stack([y, y]), w) == pytest.approx([V, V], rel=1e-13)
            assert cost.forces_state(cost.forces(y, w)[None])[1][0] == pytest.approx(V, rel=1e-11), name
            eps = 1e-6 * max(1.0, float(np.abs(y).max()))
            fd_g = np.empty(cost.h)
            fd_H = np.empty((cost.h, cost.h))
            for j in range(cost.h):
                e = np.zeros(cost.h)
                e[j] = eps
                fd_g[j] = (ref_V(g, a, y + e, w, WEIGHTS) - ref_V(g, a, y - e, w, WEIGHTS)) / (2 * eps)
                fd_H[:, j] = (cost.gradient(y + e, w) - cost.gradient(y - e, w)) / (2 * eps)
            scale_g = max(np.abs(grad).max(), 1e-12)
            np.testing.assert_allclose(grad, fd_g, rtol=1e-5, atol=1e-6 * scale_g, err_msg=f"{name} grad ({backend})")
            scale_H = max(np.abs(H).max(), 1e-12)
            np.testing.assert_allclose(H, fd_H, rtol=1e-5, atol=1e-6 * scale_H, err_msg=f"{name} hess ({backend})")
            # dV/dw by finite differences of the load (the joints' terms included)
            dw = cost.dV_dw(y, w)
            fd_w = np.array([(ref_V(g, a, y, w + 1e-6 * e, WEIGHTS) - ref_V(g, a, y, w - 1e-6 * e, WEIGHTS)) / 2e-6
                             for e in np.eye(6)])
            np.testing.assert_allclose(dw, fd_w, rtol=1e-5, atol=1e-6 * max(np.abs(fd_w).max(), 1e-12),
                                       err_msg=f"{name} dV/dw")


def test_backends_agree_with_torque_limits(limited_cases):
    rng = np.random.default_rng(2)
    for name, g, y0 in limited_cases:
        a = analyze(g)
        c_np, c_nb = (ForceCost(g, a, WEIGHTS, backend=b) for b in BACKENDS)
        w = np.asarray(g.load, float)
        if y0 is None:
            y0 = optimize(g, a, backend="numpy").y
        for y in _points(c_np, w, y0, rng):
            for x, z, what in zip(c_np.derivatives(y, w), c_nb.derivatives(y, w), ("V", "grad", "hess")):
                np.testing.assert_allclose(z, x, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(x).max()),
                                           err_msg=f"{name} {what}")
            P = c_np.forces(y, w)[None]
            np.testing.assert_allclose(c_nb.joint_state(P), c_np.joint_state(P), rtol=1e-12, atol=1e-12)
            assert c_nb.min_margin(y, w) == pytest.approx(c_np.min_margin(y, w), rel=1e-12)
            far = y + 1e3
            assert np.isinf(c_np.value(far, w)) and np.isinf(c_nb.value(far, w))
        # phase 1 of each backend: a strictly feasible point, the joints included, with the SOCP's margin in reach
        s_socp = max_min_margin(c_np, w).s
        for c in (c_np, c_nb):
            P0, pn0 = c.load_terms(w)
            y, s, status, *_ = c.kernels.phase1(P0, pn0, c.K, c.force_scale, 0.25, 64.0, 0.5, 200, 1e-9)
            assert s > 0 and c.min_margin(y, w) >= s * (1 - 1e-9), (name, c.backend)
            assert s <= s_socp * (1 + 1e-6), (name, c.backend)
            assert np.all(c.joint_sigma(y, w) < 0)
        s_np, s_nb = (optimize(g, a, backend=b, weights=WEIGHTS) for b in BACKENDS)
        np.testing.assert_allclose(s_nb.y, s_np.y, rtol=1e-7, atol=1e-9 * max(1.0, np.abs(s_np.y).max()))
        assert s_nb.V == pytest.approx(s_np.V, rel=1e-10)


# --------------------------------------------------------------------------------- independent optimum, feasibility
def test_phase1_margin_matches_cvxpy(limited_cases):
    for name, g, _ in limited_cases:
        a = analyze(g)
        w = np.asarray(g.load, float)
        res = max_min_margin(cost_for(g, a), w)
        status, s_ref, _ = _socp(g, a, w, margin=True)
        assert status == cp.OPTIMAL, name
        assert res.s == pytest.approx(s_ref, rel=1e-6, abs=1e-8), name


def test_optimum_matches_scipy_minimisation(limited_cases):
    for name, g, _ in limited_cases[:4]:
        a = analyze(g)
        w = np.asarray(g.load, float)
        sol = optimize(g, a, weights=WEIGHTS)
        start = _socp(g, a, w, margin=True)[2]  # a strictly feasible start found without powergrasp
        ref = scipy_minimize(_V_of_y, start, args=(g, a, w, WEIGHTS), method="Nelder-Mead",
                             options={"xatol": 1e-11, "fatol": 1e-14, "maxiter": 40000, "maxfev": 80000})
        assert sol.V <= ref.fun * (1 + 1e-12), name  # nothing better than our optimum
        assert sol.V == pytest.approx(ref.fun, rel=1e-7), name
        np.testing.assert_allclose(sol.y, ref.x, rtol=1e-4, atol=1e-4 * max(1.0, np.abs(sol.y).max()), err_msg=name)
        # the reported margins are those of the optimum
        sig, sig_t, lim = ref_sigmas(g, a, sol.y, w)
        np.testing.assert_allclose(sol.joint_margins, sig_t.max(axis=1), rtol=1e-10, atol=1e-10)
        assert sol.limited_joints == tuple(lim)
        assert sol.min_margin == pytest.approx(-max(sig.max(), sig_t.max()), rel=1e-10)


def test_max_load_matches_cvxpy_and_is_certified(limited_cases):
    for name, g, _ in limited_cases:
        a = analyze(g)
        d = np.asarray(g.load, float)
        rob = robustness(g, d, a)
        status, s_ref, _ = _socp(g, a, np.zeros(6), d)
        assert status == cp.OPTIMAL, name
        assert rob.s_max == pytest.approx(s_ref, rel=1e-6), name
        assert _feasible(g, a, 0.99 * rob.s_max * d), name
        assert not _feasible(g, a, 1.01 * rob.s_max * d), name


# ------------------------------------------------------------------------------------------ binding and reporting
def test_binding_limit_changes_the_optimum_and_names_the_joint(fig1_grasp):
    g0 = fig1_grasp
    free = optimize(g0)
    assert free.joint_margins.size == 0 and free.limiting(g0)[1] != TORQUE
    tau_free = abs(float(free.torques[0]))  # 18.9 N m; |tau| >= 11.7 N m over the feasible y
    g = g0.with_torque_limits(12.5)
    sol = optimize(g)
    assert abs(float(sol.torques[0])) < 12.5 < tau_free
    assert sol.V > free.V and abs(sol.y[0] - free.y[0]) > 0.1
    # a limit just above the free optimum's torque, with a small torque weight: the optimum stays near, the joint's
    # margin is the smallest and is named
    g2 = g0.with_torque_limits(1.002 * tau_free)
    sol2 = optimize(g2, weights=Weights(torque=1e-4))
    assert sol2.limiting(g2) == ("finger_joint", TORQUE)
    a = analyze(g2)
    sig, sig_t, _ = ref_sigmas(g2, a, sol2.y, g2.load)
    assert sol2.min_margin == pytest.approx(-sig_t.max(), rel=1e-10) and -sig_t.max() < -sig.max()
    # with the default weight V pushes the torque away from the limit (the optimum moves)
    sol3 = optimize(g2)
    assert abs(float(sol3.torques[0])) < abs(float(sol2.torques[0])) and sol3.joint_margins[0] < sol2.joint_margins[0]
    # the max load along the load is bounded by the joint, named as limiting, below the unlimited one
    rob, rob0 = robustness(g, g.load), robustness(g0, g0.load)
    assert rob.s_max < rob0.s_max
    assert ("finger_joint", TORQUE) in rob.limiting and "finger_joint.torque" in rob.message


def _write(tmp_path, src, extra: str, name="c.yaml"):
    text = src.read_text() + "\n" + extra + "\n"
    p = tmp_path / name
    p.write_text(text)
    return p


def test_infeasible_limits_exit_3_naming_the_joint(cli, tmp_path):
    p = _write(tmp_path, FIG1[1], "torque_limits: {finger_joint: 10.0}")
    code, out, err = cli("optimize", FIG1[0], p)
    assert code == 3, err
    assert "finger_joint.torque" in err and "torque_limits" in err
    with pytest.raises(InfeasibleError) as exc:
        optimize(load_grasp(FIG1[0], p).grasp)
    assert "finger_joint.torque" in exc.value.active


@pytest.mark.parametrize("extra, field", [
    ("torque_limits: {fingerjoint: 10}", "torque_limits.fingerjoint"),
    ("torque_limits: {finger_joint: -1}", "torque_limits.finger_joint"),
    ("torque_limits: {finger_joint: .inf}", "torque_limits.finger_joint"),
    ("torque_limits: urdff", "torque_limits"),
    ("torque_limits: [1, 2]", "torque_limits"),
    ("torque_limits: {}", "torque_limits"),
])
def test_user_mistakes_exit_2_naming_the_field(cli, tmp_path, extra, field):
    p = _write(tmp_path, FIG1[1], extra)
    code, out, err = cli("optimize", FIG1[0], p)
    assert code == 2, err
    assert f"{field}:" in err and len(err.strip().splitlines()) == 1, err


def test_urdf_limits_with_a_transmission_exit_2(cli, tmp_path):
    p = _write(tmp_path, FIG6[1], "transmission: {matrix: [[1, 0], [1, 0], [0, 0], [0, 1], [0, 1], [0, 0]], "
               "actuators: [a1, a2]}\ntorque_limits: urdf")
    code, out, err = cli("optimize", FIG6[0], p)
    assert code == 2 and "torque_limits:" in err and "actuator" in err, err
    p2 = _write(tmp_path, FIG6[1], "transmission: {matrix: [[1, 0], [1, 0], [0, 0], [0, 1], [0, 1], [0, 0]], "
                "actuators: [a1, a2]}\ntorque_limits: {a1: 5.0}", name="c2.yaml")
    g = load_grasp(FIG6[0], p2).grasp
    assert g.joint_names == ("a1", "a2") and np.isinf(g.torque_limits[1]) and g.torque_limits[0] == 5.0
    sol = optimize(g)
    tau = g.D.T @ sol.forces.ravel()  # S^T D^T t: D is D S
    assert sol.joint_margins[0] == pytest.approx(g.f_max.max() / 5.0 * (abs(tau[0]) - 5.0), rel=1e-10)


def test_json_reports_the_joints(cli, tmp_path):
    p = _write(tmp_path, FIG1[1], "torque_limits: urdf")  # <limit effort="20"> of the fig. 1 gripper
    code, out, err = cli("optimize", FIG1[0], p, "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["torque_limits"] == {"finger_joint": 20.0}
    tau = d["torques"]["finger_joint"]
    assert d["margins"]["finger_joint"]["torque"] == pytest.approx(10.0 / 20.0 * (abs(tau) - 20.0), rel=1e-10)
    contact_min = min(-v for c in ("c1", "c2", "c3") for v in d["margins"][c].values())
    assert d["min_margin"]["value"] == pytest.approx(min(contact_min, -d["margins"]["finger_joint"]["torque"]))


# --------------------------------------------------------------------------------------------- Allegro, urdf
def test_allegro_power_urdf_limits_name_the_limiting_joints(tmp_path):
    src = CONTACTS / "allegro_power.yaml"
    lg = load_grasp("allegro_right_hand", _write(tmp_path, src, "torque_limits: urdf"))
    g = lg.grasp
    eff = np.array([lg.hand.joint(j).effort for j in g.joint_names])
    assert np.all(eff == 15.0) and np.array_equal(g.torque_limits, eff)  # the URDF's effort values
    sol = optimize(g)
    assert len(sol.limited_joints) == 16 and np.all(sol.joint_margins < 0)
    # with f_max 10 N the 15 N m efforts are far: the optimum is that of the unlimited grasp to round-off
    free = optimize(load_grasp("allegro_right_hand", src).grasp)
    np.testing.assert_allclose(sol.y, free.y, rtol=1e-6, atol=1e-6 * np.abs(free.y).max())
    # with strong contacts (f_max 1000 N) the joints limit the load along -z, and are named
    text = src.read_text().replace("f_max: 10.0", "f_max: 1000.0")
    strong = tmp_path / "strong.yaml"
    strong.write_text(text)
    g_free = load_grasp("allegro_right_hand", strong).grasp
    g_lim = g_free.with_torque_limits(eff)
    d = np.array([0, 0, -1.0, 0, 0, 0])
    rob, rob_free = robustness(g_lim, d), robustness(g_free, d)
    assert rob.s_max < 0.9 * rob_free.s_max
    joints = [j for j, c in rob.limiting if c == TORQUE]
    assert joints and all(j in g.joint_names for j in joints), rob.limiting
    a = analyze(g_lim)
    assert _feasible(g_lim, a, 0.99 * rob.s_max * d)
    assert not _feasible(g_lim, a, 1.01 * rob.s_max * d)
    # without the torque rows the same load is resistible: the joints are what limits it
    assert _feasible(g_free, analyze(g_free), 1.01 * rob.s_max * d)
    # at the max load the named joints are at their limit (the SOCP's point)
    status, s_ref, y = _socp(g_lim, a, np.zeros(6), d)
    tau = g_lim.D.T @ (-a.G_KR @ (s_ref * d) + a.E @ y)
    tight = {g.joint_names[k] for k in np.flatnonzero(np.abs(tau) >= 15.0 * (1 - 1e-5))}
    assert set(joints) & tight


# ------------------------------------------------------------------------------------------------ the controller
def test_simulate_keeps_and_reports_the_joint_limits(fig1_grasp):
    g = fig1_grasp.with_torque_limits(19.0)
    w = np.asarray(g.load, float)
    hist = LoadHistory(w, (LoadEvent("step", 0.25 * w, start=0.3),))
    run = simulate(g, history=hist, controller=Controller(method="gradient", duration=0.6))
    assert not run.stopped
    tau = np.einsum("kj,kj->k", run.forces.reshape(len(run.times), -1), np.tile(g.D[:, 0], (len(run.times), 1)))
    ref = 10.0 / 19.0 * (np.abs(tau) - 19.0)
    np.testing.assert_allclose(run.joint_margins[:, 0], ref, rtol=1e-10, atol=1e-10)
    assert np.all(run.joint_margins < 0)
    assert np.all(np.isfinite(run.V))
    np.testing.assert_allclose(run.min_margin, np.minimum(-run.margins.reshape(len(run.times), -1).max(axis=1),
                                                          -run.joint_margins.max(axis=1)))
    assert np.array_equal(run.to_dict()["margins"]["finger_joint"]["torque"], run.joint_margins[:, 0])
    # a load the joint cannot hold (found by cvxpy): the run stops, naming the joint
    g = fig1_grasp.with_torque_limits(12.5)
    a = analyze(g)
    s_max = _socp(g, a, np.zeros(6), w)[1]
    assert s_max < robustness(fig1_grasp, w).s_max  # the joint limits the load
    stop = simulate(g, history=LoadHistory(w, (LoadEvent("step", (1.2 * s_max - 1.0) * w, start=0.3),)),
                    controller=Controller(method="gradient", duration=0.6))
    assert stop.stopped and stop.stop_error is not None
    assert "finger_joint.torque" in stop.stop_error.active


# ------------------------------------------------------------------------------------- nothing changes without it
def test_without_the_key_the_results_are_those_recorded_before(cli):
    base = json.loads((DATA / "no_torque_limits_baseline.json").read_text())
    urdfs = {"fig1": FIG1[0], "fig6": FIG6[0], "allegro_power": "allegro_right_hand",
             "allegro_fingertip": "allegro_right_hand"}
    for name, hand in urdfs.items():
        lg = load_grasp(hand, CONTACTS / f"{name}.yaml")
        g = lg.grasp
        assert g.tau_max is None and lg.spec.torque_limits is None
        cost = cost_for(g)
        assert cost.n_limited == 0 and cost.K.TD.shape == (0, 3 * g.n) and cost.K.TE.shape == (0, cost.h)
        sol = optimize(g)
        b = base[name]
        assert sol.V == pytest.approx(b["V"], rel=1e-12), name
        # y itself depends on the basis E the analysis picks: compare what it gives, the forces and torques
        np.testing.assert_allclose(sol.torques, [b["torques"][j] for j in g.joint_names], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(sol.forces, [b["forces"][c] for c in g.contact_names], rtol=1e-9, atol=1e-9)
        assert sol.joint_margins.size == 0 and sol.limited_joints == ()
        d = g.load if b["max_load"]["direction"] == "load" else np.array([0, 0, -1.0, 0, 0, 0])
        assert robustness(g, d).s_max == pytest.approx(b["max_load"]["s_max"], rel=1e-9), name
        code, out, err = cli("optimize", hand, CONTACTS / f"{name}.yaml", "--json")
        assert code == 0 and "torque_limits" not in json.loads(out), err


def test_huge_limits_do_not_move_the_optimum(fig1_grasp):
    """sigma of a joint tends to -F as tau_max grows: V gains the constant w / F^2 per joint, y does not move."""
    g = load_grasp(*FIG6).grasp
    free = optimize(g)
    lim = optimize(g.with_torque_limits(1e9))
    F = g.f_max.max()
    np.testing.assert_allclose(lim.y, free.y, rtol=1e-7, atol=1e-7 * np.abs(free.y).max())
    assert lim.V == pytest.approx(free.V + g.m * 1.0 / F ** 2, rel=1e-9)


def test_the_torque_weight_is_set_like_the_others_in_options_and_files() -> None:
    from powergrasp.errors import InputError
    from powergrasp_cli.commands._args import parse_weights

    assert parse_weights("1,2,3,4").as_array().tolist() == [1, 2, 3, 4]
    assert parse_weights("1,2,3").as_array().tolist() == [1, 2, 3, 1]
    assert parse_weights("torque=0.5").torque == 0.5
    with pytest.raises(InputError, match="unknown weight"):
        parse_weights("torq=0.5")
    with pytest.raises(InputError, match="3 components"):
        parse_weights("1,2,3,4,5")
