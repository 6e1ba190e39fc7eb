"""The force optimiser with soft-finger and frictionless contacts (issue 12): V, its derivatives, the optimum, phase 1
and the max load of grasps mixing the three contact models, in both kernel backends, against finite differences and
an independent cvxpy + Clarabel formulation written here in the contacts' own components."""

from __future__ import annotations

import numpy as np
import pytest

from test_contact_models import _mixed, _pinch

from powergrasp import Grasp, analyze
from powergrasp.backend import numba_available
from powergrasp.conic import max_load_multiple, max_min_margin
from powergrasp.control import simulate
from powergrasp.controller import Controller
from powergrasp.cost import ForceCost
from powergrasp.errors import InfeasibleError
from powergrasp.optimize import optimize, robustness

BACKENDS = ["numpy", pytest.param("numba", marks=pytest.mark.skipif(not numba_available(), reason="no numba"))]


def _grasp(seed: int = 3, m: int = 9) -> Grasp:
    """:func:`_mixed` (point, soft, frictionless, soft, point) with bounds that leave it strictly feasible."""
    g = _mixed(seed, m=m)
    return Grasp.from_arrays(g.points, g.normals, g.D, g.K, model=g.models, mu=0.9, mu_torsion=0.004, f_min=0.05,
                             f_max=30.0, load=g.load)


def _split(g: Grasp, t: np.ndarray) -> list[tuple[np.ndarray, float]]:
    """Each contact's (force, torsional moment) from its components t (c,), written from the models' definitions."""
    out, k = [], 0
    for nrm, model in zip(g.normals, g.models):
        if model == "frictionless":
            out.append((nrm * t[k], 0.0))
            k += 1
        elif model == "soft":
            out.append((t[k : k + 3], t[k + 3]))
            k += 4
        else:
            out.append((t[k : k + 3], 0.0))
            k += 3
    return out


def _sigma(g: Grasp, t: np.ndarray) -> np.ndarray:
    """sigma (n, 3) of each contact's constraints (max force, min normal, friction; -inf: no friction constraint),
    with the soft-finger limit surface sqrt(|f_t|^2 + (m_n / mu_torsion)^2) <= mu f_n."""
    sig = np.empty((g.n, 3))
    for i, ((f, m), model) in enumerate(zip(_split(g, t), g.models)):
        fn = float(g.normals[i] @ f)
        ft = np.linalg.norm(f - fn * g.normals[i])
        sig[i, 0] = np.linalg.norm(f) - g.f_max[i]
        sig[i, 1] = g.f_min[i] - fn
        if model == "frictionless":
            sig[i, 2] = -np.inf
        else:
            z = m / g.mu_torsion[i] if model == "soft" else 0.0
            sig[i, 2] = np.sqrt(fn**2 + ft**2 + z**2) / np.sqrt(1 + g.mu[i] ** 2) - fn  # the cone in |(f, z)| form
    return sig


@pytest.fixture(scope="module")
def mixed() -> Grasp:
    return _grasp()


@pytest.mark.parametrize("backend", BACKENDS)
def test_sigma_and_derivatives_of_every_model(mixed, backend):
    g = mixed
    a = analyze(g)
    cost = ForceCost(g, a, backend=backend)
    assert cost.b == 4 and cost.K.free.tolist() == [2]
    sol = optimize(g, a, backend=backend)
    w = np.asarray(g.load)
    y = sol.y + 0.3 * np.random.default_rng(1).normal(size=a.h)
    t = a.particular_forces + a.E @ y  # the components, as the analysis reports them
    np.testing.assert_allclose(cost.sigma(y, w), _sigma(g, t), rtol=1e-10, atol=1e-12)
    V, grad, H = cost.derivatives(y, w)
    assert V == pytest.approx(0.5 * float(np.sum(1.0 / _sigma(g, t) ** 2)), rel=1e-10)
    eps = 1e-6
    E = np.eye(a.h)
    g_fd = np.array([(cost.value(y + eps * e, w) - cost.value(y - eps * e, w)) / (2 * eps) for e in E])
    H_fd = np.array([(cost.derivatives(y + eps * e, w)[1] - cost.derivatives(y - eps * e, w)[1]) / (2 * eps)
                     for e in E])
    np.testing.assert_allclose(grad, g_fd, rtol=1e-6, atol=1e-7 * np.abs(grad).max())
    np.testing.assert_allclose(H, H_fd, rtol=1e-5, atol=1e-6 * np.abs(H).max())
    np.testing.assert_allclose(H, H.T, atol=1e-12 * np.abs(H).max())


@pytest.mark.parametrize("backend", BACKENDS)
def test_optimum_equals_cvxpy_clarabel_in_the_contacts_components(mixed, backend):
    import cvxpy as cp

    g = mixed
    a = analyze(g)
    sol = optimize(g, a, backend=backend)
    assert sol.feasible and sol.converged, sol.message
    y = cp.Variable(a.h)
    t = a.particular_forces + a.E @ y
    terms, k = [], 0
    for i, model in enumerate(g.models):
        nrm, alpha = g.normals[i], 1 / np.sqrt(1 + g.mu[i] ** 2)
        if model == "frictionless":
            fn = t[k]
            neg = [g.f_max[i] - cp.abs(fn), fn - g.f_min[i]]
            k += 1
        else:
            f = t[k : k + 3]
            fn = nrm @ f
            block = cp.hstack([f, t[k + 3] / g.mu_torsion[i]]) if model == "soft" else f
            neg = [g.f_max[i] - cp.norm(f), fn - g.f_min[i], fn - alpha * cp.norm(block)]
            k += 4 if model == "soft" else 3
        terms += [0.5 * cp.power(s, -2) for s in neg]
    prob = cp.Problem(cp.Minimize(cp.sum(cp.hstack(terms))))
    prob.solve(solver=cp.CLARABEL)
    assert prob.status == "optimal"
    assert sol.V <= float(prob.value) * (1 + 1e-6)
    assert sol.V == pytest.approx(float(prob.value), rel=1e-5)
    # the optimum's forces, torsional moments and torques, from the components cvxpy found
    t_ref = a.particular_forces + a.E @ np.asarray(y.value)
    parts = _split(g, t_ref)
    np.testing.assert_allclose(sol.forces, [f for f, _ in parts], atol=2e-3 * g.f_max.max())
    np.testing.assert_allclose(sol.torsion, [m for _, m in parts], atol=2e-3 * g.f_max.max() * 0.004)
    t_opt = a.particular_forces + a.E @ sol.y
    np.testing.assert_allclose(sol.torques, g.D.T @ t_opt, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(sol.forces, [f for f, _ in _split(g, t_opt)], atol=1e-12)
    np.testing.assert_allclose(sol.margins, _sigma(g, t_opt), rtol=1e-9, atol=1e-12)
    # the object is in equilibrium under the forces and the moments about the normals
    w = sum(np.r_[f, np.cross(p - g.origin, f) + m * nrm] for (f, m), p, nrm in zip(_split(g, t_opt), g.points,
                                                                                 g.normals))
    np.testing.assert_allclose(w, -g.load, atol=1e-10)


@pytest.mark.skipif(not numba_available(), reason="no numba")
def test_backends_agree_on_every_model(mixed):
    a = analyze(mixed)
    s1, s2 = optimize(mixed, a, backend="numpy"), optimize(mixed, a, backend="numba")
    assert s1.V == pytest.approx(s2.V, rel=1e-10)
    np.testing.assert_allclose(s1.forces, s2.forces, atol=1e-8)
    np.testing.assert_allclose(s1.torsion, s2.torsion, atol=1e-10)
    np.testing.assert_allclose(s1.torques, s2.torques, atol=1e-8)
    c1, c2 = ForceCost(mixed, a, backend="numpy"), ForceCost(mixed, a, backend="numba")
    w = np.asarray(mixed.load)
    assert max_min_margin(c1, w).s == pytest.approx(c2.kernels.phase1(*c2.load_terms(w), c2.K, c2.force_scale,
                                                                       0.01, 8.0, 0.25, 200, 1e-9)[1], rel=2e-2)


def _pinch_loaded(model: str, load) -> Grasp:
    g = _pinch(model)
    return Grasp.from_arrays(g.points, g.normals, g.D, g.K, model=model, mu=0.8, mu_torsion=0.005, f_min=0.5,
                             f_max=20.0, load=load)


@pytest.mark.parametrize("backend", BACKENDS)
def test_pinch_resists_a_torque_about_its_axis_only_with_soft_pads(backend):
    torque = [0, 0, -2.0, 0.003, 0, 0]  # its weight and a twist about the pinch axis
    with pytest.raises(InfeasibleError, match="no contact force can resist") as exc:
        optimize(_pinch_loaded("point", torque), backend=backend)
    assert exc.value.exit_code == 3
    soft = _pinch_loaded("soft", torque)
    sol = optimize(soft, backend=backend)
    assert sol.feasible and sol.converged
    # the pads' torsional moments about their (opposite) normals carry the twist
    twist = sol.torsion[0] * soft.normals[0] + sol.torsion[1] * soft.normals[1]
    np.testing.assert_allclose(twist, [-0.003, 0, 0], atol=1e-12)
    # max load about the axis: none with points; with soft pads the barrier's equals Clarabel's
    assert robustness(_pinch_loaded("point", np.zeros(6)), [0, 0, 0, 1.0, 0, 0]).s_max == 0.0
    cost = ForceCost(_pinch_loaded("soft", np.zeros(6)), backend=backend)
    s_bar = max_load_multiple(cost, [0, 0, 0, 1.0, 0, 0], method="barrier").s
    s_cla = max_load_multiple(cost, [0, 0, 0, 1.0, 0, 0], method="clarabel").s
    assert s_bar == pytest.approx(s_cla, rel=1e-6)
    # the limit surface: the largest twist uses every pad's torsional friction (|m_n| <= mu_torsion mu f_n at
    # f_t = 0, both pads at f_max): 2 * 0.005 * 0.8 * 20 / sqrt(1 + 0) = 0.16
    assert s_cla == pytest.approx(2 * 0.005 * 0.8 * 20.0, rel=1e-6)


@pytest.mark.parametrize("backend", BACKENDS)
def test_soft_contacts_tend_to_point_contacts(backend):
    g = _grasp(5)
    points = ["point" if m == "soft" else m for m in g.models]
    keep = np.ones(g.c, bool)
    for i, model in enumerate(g.models):
        if model == "soft":
            keep[g.layout.rows(i).start + 3] = False
    gp = Grasp.from_arrays(g.points, g.normals, g.D[keep], g.K[np.ix_(keep, keep)], model=points, mu=g.mu,
                           f_min=g.f_min, f_max=g.f_max, load=g.load)
    ref = optimize(gp, backend=backend)
    for eps in (1e-4, 1e-6):
        K = g.K.copy()
        for i, model in enumerate(g.models):
            if model == "soft":
                r = g.layout.rows(i).start + 3
                K[r, :] *= eps
                K[:, r] *= eps
                K[r, r] /= eps  # the torsional stiffness times eps
        gs = Grasp.from_arrays(g.points, g.normals, g.D, K, model=g.models, mu=g.mu, mu_torsion=eps * 0.004,
                               f_min=g.f_min, f_max=g.f_max, load=g.load)
        sol = optimize(gs, backend=backend)
        assert np.abs(sol.torsion).max() <= 2 * eps * 0.004 * g.f_max.max()
        assert sol.V == pytest.approx(ref.V, rel=50 * eps)
        np.testing.assert_allclose(sol.forces, ref.forces, atol=50 * eps * g.f_max.max())


def _box(model: str | None, mu: float) -> Grasp:
    """Twelve contacts on the faces of a cube, two per face, each pushed by its own joint(s) (D = I)."""
    P, N = [], []
    for ax in range(3):
        for sgn in (1.0, -1.0):
            for a, b in ((0.5, 0.3), (-0.5, -0.3)):
                p = np.zeros(3)
                p[ax], p[(ax + 1) % 3], p[(ax + 2) % 3] = sgn, a * sgn, b
                nrm = np.zeros(3)
                nrm[ax] = -sgn
                P.append(p)
                N.append(nrm)
    c = 12 if model == "frictionless" else 36
    return Grasp.from_arrays(np.array(P) * 0.04, N, np.eye(c), 500.0, model=model, mu=mu, f_min=0.2, f_max=10.0,
                             load=np.array([0, 0, -3.0, 0.01, 0, 0.02]))


def test_frictionless_contacts_equal_point_contacts_without_friction_where_both_apply():
    # every internal force controllable (D = I) in both models: the same feasible forces, so the same max load
    fl, pt = _box("frictionless", 0.5), _box(None, 0.0)
    a_fl, a_pt = analyze(fl), analyze(pt)
    assert (a_fl.g, a_fl.h) == (6, 6) and a_pt.h == a_pt.g == 30
    for d in ([0, 0, -1.0, 0, 0, 0], [0.3, 0.2, 0, 0, 0.01, 0]):
        s_fl = max_load_multiple(ForceCost(fl, a_fl), d, method="clarabel").s
        s_pt = max_load_multiple(ForceCost(pt, a_pt), d, method="clarabel").s
        assert s_fl == pytest.approx(s_pt, rel=1e-5)
        assert max_load_multiple(ForceCost(fl, a_fl), d, method="barrier").s == pytest.approx(s_fl, rel=1e-6)
    sol = optimize(fl)
    assert sol.feasible and np.all(np.isneginf(sol.margins[:, 2]))  # no friction constraint to report
    np.testing.assert_allclose(np.cross(sol.forces, fl.normals), 0, atol=1e-12)  # forces along the normals
    assert sol.min_margin > 0 and np.isfinite(sol.min_margin)


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_controller_runs_with_every_model(mixed, backend):
    hist = simulate(mixed, controller=Controller(dt=0.05, duration=1.0, compensation="measured"), backend=backend)
    assert hist.forces.shape == (21, mixed.n, 3) and hist.torsion.shape == (21, mixed.n)
    assert np.all(hist.torsion[:, [0, 2, 4]] == 0.0) and np.all(np.isfinite(hist.V))
    ref = optimize(mixed, backend=backend)
    assert hist.V[-1] == pytest.approx(ref.V, rel=1e-3)  # it converges to the optimum
    assert hist.V[-1] <= hist.V[0] * (1 + 1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_optimum_is_invariant_under_rigid_motion_units_and_order(mixed, backend):
    from test_contact_models import _moved, _rot, _scaled

    ref = optimize(mixed, backend=backend)
    R, p = _rot(7), np.array([0.2, -0.4, 0.1])
    moved = optimize(_moved(mixed, R, p)[0], backend=backend)
    assert moved.V == pytest.approx(ref.V, rel=1e-7)
    np.testing.assert_allclose(moved.forces, ref.forces @ R.T, atol=1e-6 * mixed.f_max.max())
    np.testing.assert_allclose(moved.torsion, ref.torsion, atol=1e-9)
    np.testing.assert_allclose(moved.torques, ref.torques, atol=1e-7)
    mm = optimize(_scaled(mixed, 1000.0)[0], backend=backend)  # lengths in millimetres: forces and V unchanged
    assert mm.V == pytest.approx(ref.V, rel=1e-7)
    np.testing.assert_allclose(mm.forces, ref.forces, atol=1e-6 * mixed.f_max.max())
    np.testing.assert_allclose(mm.torsion, 1000.0 * ref.torsion, rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(mm.torques, 1000.0 * ref.torques, rtol=1e-5, atol=1e-7)
    order = [3, 0, 4, 2, 1]
    perm = optimize(mixed.permuted(order), backend=backend)
    assert perm.V == pytest.approx(ref.V, rel=1e-9)
    np.testing.assert_allclose(perm.forces, ref.forces[order], atol=1e-8)
    np.testing.assert_allclose(perm.torsion, ref.torsion[order], atol=1e-11)


def test_histories_carry_the_torsional_moments(tmp_path, mixed):
    import csv

    from powergrasp_cli.commands.simulate import write_csv

    hist = simulate(mixed, controller=Controller(dt=0.1, duration=0.5), backend="numpy")
    d = hist.to_dict()
    np.testing.assert_array_equal(d["torsional_moments"]["c2"], hist.torsion[:, 1])
    out = tmp_path / "h.csv"
    write_csv(str(out), [hist], mixed)
    rows = list(csv.reader(out.open()))
    head, last = rows[0], rows[-1]
    assert head[-5:] == [f"m_n_c{i}" for i in range(1, 6)]
    np.testing.assert_allclose([float(x) for x in last[-5:]], hist.torsion[-1], rtol=1e-11)
    assert last[head.index("sigma_c3_friction")] == "-inf"  # the frictionless contact has no friction constraint
