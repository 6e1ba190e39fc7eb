"""The kernel contract (powergrasp.kernels): the same cases over every backend, and the backends against each other.

Every numeric check names the backend and the array that differs (``err_msg``), with the size of the difference
printed by ``numpy.testing.assert_allclose``.
"""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from powergrasp import kernels as contract
from powergrasp.analysis import analyze
from powergrasp.backend import kernels
from powergrasp.conic import max_min_margin
from powergrasp.control import controller_step, simulate
from powergrasp.cost import ForceCost, Weights, cost_for
from powergrasp.errors import InfeasibleError
from powergrasp.kernels import KERNELS, Method, Packed, Phase1Status, Status, StepReason
from powergrasp.optimize import PHASE1_KAPPA, ROUNDOFF, barrier_start, feasible_start, minimize, optimize
from powergrasp.controller import Controller, LoadEvent, LoadHistory

from conftest import random_grasp

BACKENDS = ["numpy", "numba"]  # numba is a dependency (pyproject): a missing numba is a failure, not a skip
RTOL = 1e-10
WEIGHTS = Weights(1.3, 0.7, 2.0)


def close(actual, desired, what: str, rtol: float = RTOL, atol_scale: float | None = None):
    """assert_allclose with an absolute tolerance relative to the size of ``desired`` and a message naming ``what``."""
    desired = np.asarray(desired, dtype=float)
    scale = float(np.abs(desired[np.isfinite(desired)]).max(initial=0.0)) if desired.size else 0.0
    atol = (rtol if atol_scale is None else atol_scale) * max(scale, 1.0)
    np.testing.assert_allclose(np.asarray(actual, dtype=float), desired, rtol=rtol, atol=atol, err_msg=what)


def _grasps(fig1, fig6):
    out = [("fig1", fig1), ("fig6", fig6)]
    rng = np.random.default_rng(6)
    while len(out) < 7:
        g = random_grasp(rng)
        if analyze(g).h == 0:
            continue
        try:
            feasible_start(cost_for(g, backend="numpy"), np.asarray(g.load))
        except InfeasibleError:
            continue
        out.append((f"random{len(out)}", g))
    # larger grasps (h >= 16): the numba kernels assemble the Hessians with one BLAS product there
    while len(out) < 9:
        n = 9 if len(out) == 7 else 12
        g = random_grasp(rng, n=n, m=3 * n)
        if analyze(g).h < 16:
            continue
        try:
            feasible_start(cost_for(g, backend="numpy"), np.asarray(g.load))
        except InfeasibleError:
            continue
        out.append((f"large{len(out)}", g))
    return out


@pytest.fixture(scope="module")
def grasps(fig1, fig6):
    return _grasps(fig1, fig6)


def _points(cost: ForceCost, w, rng, k: int = 4) -> list[np.ndarray]:
    """Strictly feasible points around the phase-1 point (the SOCP, independent of the kernels under test)."""
    y0 = max_min_margin(cost, w).y
    pts = [y0]
    while len(pts) < k:
        y = y0 + 0.3 * rng.normal(size=cost.h) * rng.uniform(0, 1)
        if np.isfinite(cost.value(y, w)):
            pts.append(y)
    return pts


def _sigma_reference(cost: ForceCost, y, w) -> np.ndarray:
    """sigma (n, 3) written out from the definition (cost.py's table), contact by contact."""
    t = -cost.G_KR @ w + cost.E @ y
    g = cost.grasp
    rows = []
    for i in range(g.n):
        p = t[3 * i : 3 * i + 3]
        r, pn = np.linalg.norm(p), p @ g.normals[i]
        rows.append((r - g.f_max[i], g.f_min[i] - pn, r / np.sqrt(1 + g.mu[i] ** 2) - pn))
    return np.array(rows).reshape(g.n, 3)


# ------------------------------------------------------------------------------------------ the contract itself
@pytest.mark.parametrize("backend", BACKENDS)
def test_backend_exposes_exactly_the_contract(backend):
    k = kernels(backend)
    assert k.BACKEND == backend
    assert sorted(k.__all__) == sorted([*KERNELS, "BACKEND"]), f"{backend}: public names"
    public = {n for n in vars(k) if not n.startswith("_") and callable(getattr(k, n))
              and getattr(getattr(k, n), "__module__", None) == k.__name__}
    assert public <= set(KERNELS), f"{backend}: public functions outside the contract: {public - set(KERNELS)}"
    for name in KERNELS:
        want = [p for p in inspect.signature(getattr(contract.Kernels, name)).parameters if p != "self"]
        got = list(inspect.signature(getattr(k, name)).parameters)
        assert got == want, f"{backend}.{name}: arguments {got}, the contract says {want}"


def test_status_codes_keep_their_values():
    """The integers the kernels return (and that saved results may hold) do not move."""
    assert [(m.name, m.value) for m in Method] == [("NEWTON", 0), ("GRADIENT", 1)]
    assert [(s.name, s.value) for s in Status] == [("CONVERGED", 0), ("MAX_ITER", 1), ("LINE_SEARCH_FAILED", 2),
                                                   ("ROUNDOFF", 3), ("NO_DESCENT", 4), ("NOT_FEASIBLE", 5)]
    assert [(s.name, s.value) for s in StepReason] == [("ACCEPTED", 0), ("AT_REST", 1), ("LEAVES_FEASIBLE", 2),
                                                       ("V_GROWS", 3), ("NOT_MOVED", 4)]
    assert [(s.name, s.value) for s in Phase1Status] == [("FOUND", 0), ("NO_MARGIN", 1), ("STEP_LIMIT", 2),
                                                         ("NUMERICAL", 3)]


@pytest.mark.parametrize("backend", BACKENDS)
def test_pack_builds_the_record(fig6, backend):
    c = ForceCost(fig6, backend=backend)
    K = c.K
    assert isinstance(K, Packed) and K._fields == Packed._fields
    n, h = c.n, c.h
    shapes = dict(E3=(n, 3, h), NE=(n, h), f_max=(n,), f_min=(n,), alpha=(n,), weights=(4,), normals=(n, 3),
                  TD=(0, 3 * n), TE=(0, h), t_lim=(0,))  # weights: the 3 contact kinds and torque; no joint limited
    for f, shape in shapes.items():
        a = getattr(K, f)
        assert a.shape == shape and a.dtype == np.float64 and a.flags.c_contiguous, f"{backend}: {f}"
    # E_i^T E_i only where a kernel reads it (the numpy Hessians); never a second n h^2 array
    if backend == "numpy":
        close(K.EtE.reshape(n, h, h), np.einsum("nih,nik->nhk", K.E3, K.E3), f"{backend}: EtE", rtol=1e-15)
    else:
        assert K.EtE.size == 0, f"{backend}: EtE is built but never read"
    assert not any(hasattr(c, a) for a in ("EtE", "NENE")), "ForceCost keeps unused n h^2 arrays"


def test_conic_keeps_its_caches_to_itself(fig6):
    c = ForceCost(fig6, backend="numpy")
    before = set(vars(c))
    max_min_margin(c, np.asarray(fig6.load))
    max_min_margin(c, np.asarray(fig6.load))  # the second solve reuses the cached matrix
    assert set(vars(c)) == before, f"the SOCP wrote into the cost: {set(vars(c)) - before}"


# ------------------------------------------------------------------------------------------ V, gradient, Hessian
@pytest.mark.parametrize("backend", BACKENDS)
def test_derivatives_match_finite_differences(grasps, backend):
    rng = np.random.default_rng(1)
    for name, g in grasps[:7]:
        c = ForceCost(g, analyze(g), WEIGHTS, backend)
        w = np.asarray(g.load)
        for y in _points(c, w, rng, 3):
            V, grad, H = c.derivatives(y, w)
            eps = 1e-6 * max(1.0, float(np.linalg.norm(y)))
            E = eps * np.eye(c.h)
            fd_g = np.array([(c.value(y + e, w) - c.value(y - e, w)) / (2 * eps) for e in E])
            fd_H = np.array([(c.derivatives(y + e, w)[1] - c.derivatives(y - e, w)[1]) / (2 * eps) for e in E]).T
            close(grad, fd_g, f"{backend} {name}: gradient vs finite differences of V", rtol=1e-5, atol_scale=1e-7)
            close(H, fd_H, f"{backend} {name}: Hessian vs finite differences of the gradient", rtol=1e-5,
                  atol_scale=1e-7)
            close(H, H.T, f"{backend} {name}: Hessian symmetry", rtol=1e-12, atol_scale=1e-14)


@pytest.mark.parametrize("backend", BACKENDS)
def test_value_values_state_and_forces_state_agree(grasps, backend):
    rng = np.random.default_rng(2)
    for name, g in grasps:
        c = ForceCost(g, analyze(g), WEIGHTS, backend)
        k = c.kernels
        w = np.asarray(g.load)
        P0, pn0 = c.load_terms(w)
        Y = np.array(_points(c, w, rng, 4) + [1e6 * np.ones(c.h)])  # the last one is infeasible
        Vs = k.values(Y, P0, pn0, c.K)
        assert np.isinf(Vs[-1]) and np.isinf(k.value(Y[-1], P0, pn0, c.K)), f"{backend} {name}: V outside"
        close(Vs[:-1], [k.value(y, P0, pn0, c.K) for y in Y[:-1]], f"{backend} {name}: values vs value", rtol=1e-13)
        close(Vs[:-1], [k.derivatives(y, P0, pn0, c.K)[0] for y in Y[:-1]], f"{backend} {name}: values vs derivatives",
              rtol=1e-13)
        states = [k.state(y, P0, pn0, c.K) for y in Y]
        for y, (P, sig) in zip(Y, states):
            close(P.ravel(), -c.G_KR @ w + c.E @ y, f"{backend} {name}: state P", rtol=1e-12)
            close(sig, _sigma_reference(c, y, w), f"{backend} {name}: state sigma", rtol=1e-12)
            assert k.min_margin(sig, c.force_scale) == pytest.approx(float(np.min(-sig / c.force_scale[:, None])),
                                                                     rel=1e-15), f"{backend} {name}: min_margin"
        # sigma and V of given contact forces (the simulation's recording) are the same kernels' numbers
        sigF, VF = k.forces_state(np.array([P for P, _ in states]), c.K)
        close(sigF, np.array([s for _, s in states]), f"{backend} {name}: forces_state sigma", rtol=1e-12)
        assert np.isinf(VF[-1]), f"{backend} {name}: forces_state V outside"
        close(VF[:-1], Vs[:-1], f"{backend} {name}: forces_state V", rtol=1e-12)
    assert kernels(backend).min_margin(np.zeros((0, 3)), np.zeros(0)) == np.inf


def test_backends_same_V_gradient_hessian(grasps):
    rng = np.random.default_rng(0)
    for name, g in grasps:
        a = analyze(g)
        cn, cb = ForceCost(g, a, WEIGHTS, "numpy"), ForceCost(g, a, WEIGHTS, "numba")
        w = np.asarray(g.load)
        y0 = max_min_margin(cn, w).y
        for _ in range(5):
            y = y0 + 0.3 * rng.normal(size=cn.h) * rng.uniform(0, 1)
            Vn, gn, Hn = cn.derivatives(y, w)
            Vb, gb, Hb = cb.derivatives(y, w)
            if not np.isfinite(Vn):
                assert not np.isfinite(Vb), f"{name}: numba V finite where numpy's is not"
                continue
            close(Vb, Vn, f"numba vs numpy {name}: V", rtol=1e-13)
            close(gb, gn, f"numba vs numpy {name}: gradient", rtol=1e-12)
            close(Hb, Hn, f"numba vs numpy {name}: Hessian", rtol=1e-12)
            close(cb.value(y, w), Vn, f"numba vs numpy {name}: value", rtol=1e-13)
            close(cb.sigma(y, w), cn.sigma(y, w), f"numba vs numpy {name}: sigma", rtol=1e-13)


# ------------------------------------------------------------------------------------------ minimisation
@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("method", ["newton", "gradient"])
def test_minimize_descends_and_reports_named_status(grasps, backend, method):
    for name, g in grasps:
        c = cost_for(g, backend=backend)
        w = np.asarray(g.load)
        P0, pn0 = c.load_terms(w)
        y0 = max_min_margin(c, w).y
        m = Method.NEWTON if method == "newton" else Method.GRADIENT
        Y, Vs, fb, status, it, gr, H, slope = c.kernels.minimize(y0, P0, pn0, c.K, c.F, 1e-8, 300, m,
                                                                 np.eye(c.h), ROUNDOFF)
        assert isinstance(status, Status) and len(Y) == len(Vs) == it + 1 == len(fb) + 1, f"{backend} {name}"
        assert np.all(np.diff(Vs) <= Vs[1:] * contract.V_ROUNDOFF), f"{backend} {name}: V grew"
        if method == "newton":
            assert status in (Status.CONVERGED, Status.ROUNDOFF), f"{backend} {name}: {status!r}"
        # the solve_from kernel is particular + minimize + state in one call
        out = c.kernels.solve_from(y0, np.array(w, float), c.S, c.F, 1e-8, 300, m, np.eye(c.h), ROUNDOFF)
        m0, y2, V2, _, status2, it2, gn2, H2, _, P2, sig2, tau2, ww2 = out
        close(ww2, float(np.dot(w, w)), f"{backend} {name}: solve_from w.w", rtol=1e-15)
        assert (status2, it2) == (status, it), f"{backend} {name}: solve_from vs minimize"
        close(y2, Y[-1], f"{backend} {name}: solve_from last iterate", rtol=0, atol_scale=0)
        close(V2, Vs[-1], f"{backend} {name}: solve_from V", rtol=0, atol_scale=0)
        close(gn2, np.linalg.norm(gr), f"{backend} {name}: solve_from gradient norm", rtol=1e-14)
        P, sig = c.kernels.state(Y[-1], P0, pn0, c.K)
        close(P2, P, f"{backend} {name}: solve_from P", rtol=0, atol_scale=0)
        close(sig2, sig, f"{backend} {name}: solve_from sigma", rtol=0, atol_scale=0)
        close(H2, H, f"{backend} {name}: solve_from Hessian", rtol=0, atol_scale=0)
        close(tau2, g.D.T @ P.ravel(), f"{backend} {name}: solve_from torques", rtol=1e-13)
        close(m0, c.kernels.min_margin(c.kernels.state(y0, P0, pn0, c.K)[1], c.force_scale),
              f"{backend} {name}: solve_from start margin", rtol=0, atol_scale=0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_minimize_status_codes(fig6, backend):
    c = cost_for(fig6, backend=backend)
    w = np.asarray(fig6.load)
    P0, pn0 = c.load_terms(w)
    y0 = max_min_margin(c, w).y
    Z = np.eye(c.h)
    st = c.kernels.minimize(y0, P0, pn0, c.K, c.F, 1e-8, 0, Method.NEWTON, Z, ROUNDOFF)[3]
    assert st == Status.MAX_ITER, backend
    st = c.kernels.minimize(np.zeros(c.h), P0, pn0, c.K, c.F, 1e-8, 10, Method.NEWTON, Z, ROUNDOFF)[3]
    assert st == Status.NOT_FEASIBLE, backend
    out = c.kernels.solve_from(np.zeros(c.h), np.array(w, float), c.S, c.F, 1e-8, 10, Method.NEWTON, Z, ROUNDOFF)
    assert out[4] == Status.NOT_FEASIBLE and not out[0] > 0 and np.isnan(out[2]), backend


@pytest.mark.parametrize("method", ["newton", "gradient"])
def test_backends_same_newton_iterates(grasps, method):
    for name, g in grasps:
        w = np.asarray(g.load)
        cn, cb = cost_for(g, backend="numpy"), cost_for(g, backend="numba")
        y0 = max_min_margin(cn, w).y
        trails = []
        for c in (cn, cb):
            tr: list = []
            out = minimize(c, w, y0, method=method, max_iter=300, callback=lambda y, V, tr=tr: tr.append((y, V)))
            trails.append((tr, out))
        (tn, on), (tb, ob) = trails
        if method == "newton":  # a few iterations: the whole trail agrees
            assert (len(tn), on[4], on[5]) == (len(tb), ob[4], ob[5]), f"{name}: trail length, iterations, converged"
        else:  # hundreds of zig-zag steps on ill-conditioned grasps amplify round-off: the first 20 agree
            tn, tb = tn[:20], tb[:20]
            close(ob[1], on[1], f"numba vs numpy {name}: final V", rtol=1e-9)
        for k, ((yn, Vn), (yb, Vb)) in enumerate(zip(tn, tb)):
            close(yb, yn, f"numba vs numpy {name}: iterate {k} y")
            close(Vb, Vn, f"numba vs numpy {name}: iterate {k} V")


# ------------------------------------------------------------------------------------------ phase 1
@pytest.mark.parametrize("backend", BACKENDS)
def test_barrier_phase1_bound_and_factor(grasps, backend):
    """Barrier phase 1: strictly feasible, s <= s_max <= its bound, and s >= s_max / (1 + kappa) (Clarabel's s_max)."""
    for name, g in grasps:
        w = np.asarray(g.load)
        c = cost_for(g, backend=backend)
        res = barrier_start(c, w)
        ref = max_min_margin(c, w)
        assert res is not None, f"{backend} {name}: no barrier start"
        sig = c.sigma(res.y, w)
        assert np.all(sig < 0), f"{backend} {name}: barrier start not strictly feasible"
        close(np.min(-sig / c.force_scale[:, None]), res.s, f"{backend} {name}: barrier margin", rtol=1e-12)
        assert res.s <= ref.s * (1 + 1e-7) and ref.s <= res.s_upper * (1 + 1e-7), f"{backend} {name}: bound"
        assert res.s >= ref.s / (1 + PHASE1_KAPPA), f"{backend} {name}: factor"


@pytest.mark.parametrize("backend", BACKENDS)
def test_phase1_status_on_an_unresistible_load(fig6, backend):
    c = cost_for(fig6, backend=backend)
    P0, pn0 = c.load_terms(1e3 * np.asarray(fig6.load))
    y, s, status, steps, bound = c.kernels.phase1(P0, pn0, c.K, c.force_scale, PHASE1_KAPPA, 64.0, 0.5, 200, 1e-9)
    assert status == Phase1Status.NO_MARGIN and s + bound <= 1e-9, f"{backend}: {status!r}"
    assert barrier_start(c, 1e3 * np.asarray(fig6.load)) is None


def test_backends_same_phase1_and_optimum(grasps):
    for name, g in grasps:
        w = np.asarray(g.load)
        rn = barrier_start(cost_for(g, backend="numpy"), w)
        rb = barrier_start(cost_for(g, backend="numba"), w)
        assert rn is not None and rb is not None and rn.status == rb.status, name
        close(rb.y, rn.y, f"numba vs numpy {name}: phase-1 y")
        close(rb.s, rn.s, f"numba vs numpy {name}: phase-1 s")
        sn, sb = optimize(g, backend="numpy", phase1="barrier"), optimize(g, backend="numba", phase1="barrier")
        assert sn.iterations == sb.iterations and sn.converged and sb.converged, name
        for f in ("y", "V", "forces", "margins", "torques"):
            close(getattr(sb, f), getattr(sn, f), f"numba vs numpy {name}: optimum {f}")
        close(sb.hessian, sn.hessian, f"numba vs numpy {name}: optimum Hessian", rtol=1e-8)
        close(sb.min_hess_eig, sn.min_hess_eig, f"numba vs numpy {name}: min_hess_eig", rtol=1e-8)


# ------------------------------------------------------------------------------------------ controller
@pytest.mark.parametrize("backend", BACKENDS)
def test_controller_step_reasons(fig6, backend):
    c = cost_for(fig6, backend=backend)
    w = np.asarray(fig6.load)
    y = optimize(fig6, backend=backend).y
    for method in ("newton", "gradient"):
        st = controller_step(c, y, 1.3 * w, method=method, zeta=50.0, dt=0.01)
        assert st.frac == 1.0 and st.reason == "" and np.isfinite(st.V), f"{backend} {method}: {st}"
        rest = controller_step(c, y, w, method=method, zeta=50.0, dt=0.01)  # at the optimum: (almost) nothing to do
        assert rest.reason in ("", "rest", "not moved"), f"{backend} {method}: {rest}"
        close(rest.y, y, f"{backend} {method}: a step from the optimum", rtol=1e-6)
    P0, pn0 = c.load_terms(w)
    out = c.kernels.controller_step(np.zeros(c.h), P0, pn0, c.K, c.F, Method.NEWTON, np.eye(c.h), 0.5, 40,
                                    contract.V_ROUNDOFF)
    assert out[3] == StepReason.NOT_MOVED and out[2] == 0.0 and not np.isfinite(out[1]), f"{backend}: {out}"
    P1, pn1 = c.load_terms(1.3 * w)  # away from the optimum: a huge step must be reduced
    big = c.kernels.controller_step(y, P1, pn1, c.K, c.F, Method.GRADIENT, np.eye(c.h), 1e9, 40, contract.V_ROUNDOFF)
    assert big[3] in (StepReason.LEAVES_FEASIBLE, StepReason.V_GROWS) and 0 < big[2] < 1, f"{backend}: {big}"


def test_backends_same_controller_steps_and_simulation(fig6):
    w = np.asarray(fig6.load)
    y = optimize(fig6).y
    for method in ("newton", "gradient"):
        a = controller_step(cost_for(fig6, backend="numpy"), y, 1.3 * w, method=method, zeta=50.0, dt=0.01)
        b = controller_step(cost_for(fig6, backend="numba"), y, 1.3 * w, method=method, zeta=50.0, dt=0.01)
        close(b.y, a.y, f"numba vs numpy {method}: step y")
        assert (a.frac, a.reason) == (b.frac, b.reason), method
    hist = LoadHistory(w, (LoadEvent("step", 2.0 * w, start=0.2),))
    for ctrl in (Controller(method="newton", zeta=50.0, dt=0.01, duration=0.6),
                 Controller(method="gradient", zeta=1e5, dt=0.01, duration=0.6),
                 Controller(method="newton", zeta=50.0, dt=0.01, duration=0.6, compensation="measured", delay=0.05)):
        hn = simulate(fig6, history=hist, controller=ctrl, backend="numpy", phase1="barrier")
        hb = simulate(fig6, history=hist, controller=ctrl, backend="numba", phase1="barrier")
        assert hn.phase1 == hb.phase1 == "barrier"  # the argument was once shadowed: both ran Clarabel
        assert hn.events == hb.events, ctrl
        for f in ("y", "torques", "forces", "margins", "V"):
            close(getattr(hb, f), getattr(hn, f), f"numba vs numpy {ctrl.method}/{ctrl.compensation}: history {f}")


# ------------------------------------------------------------------------------------------ eigenvalues
@pytest.mark.parametrize("backend", BACKENDS)
def test_min_eig_agrees_with_lapack(backend):
    k = kernels(backend)
    rng = np.random.default_rng(3)
    for h in (1, 2, 5, 8, 9, 17, 40):
        A = rng.normal(size=(h, h))
        A = A @ A.T + 10.0 ** rng.uniform(-8, 0) * np.eye(h)
        ref = np.linalg.eigvalsh(A)[0]
        assert abs(k.min_eig(A) - ref) <= 1e-13 * np.linalg.norm(A, 2), f"{backend}: min_eig at h = {h}"
    assert k.min_eig(np.zeros((0, 0))) == np.inf and np.isnan(k.min_eig(np.full((3, 3), np.nan))), backend


# ------------------------------------------------------------------------------------------ max load (barrier)
def _load_directions(g, count: int = 12) -> np.ndarray:
    """The 6 + axes and some fixed oblique unit directions (force; moment scaled by 0.1 m)."""
    rng = np.random.default_rng(11)
    D = np.vstack([np.eye(6), rng.normal(size=(count - 6, 6))])
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    D[:, 3:] *= 0.1
    return D


def _max_load_cases(grasps):
    """(name, cost maker, base load, directions in R(G)): every contract grasp and fig. 6 with torque limits."""
    out = [(name, g) for name, g in grasps]
    out.append(("fig6 torque-limited", dict(grasps)["fig6"].with_torque_limits([1.0, np.inf, 2.0, 1.0, np.inf, 2.0])))
    return out


def test_max_load_status_codes_keep_their_values():
    assert [(s.name, s.value) for s in contract.LoadStatus] == [("FOUND", 0), ("NOT_FEASIBLE", 1), ("UNBOUNDED", 2),
                                                               ("STEP_LIMIT", 3), ("NUMERICAL", 4)]


@pytest.mark.parametrize("backend", BACKENDS)
def test_max_load_is_attained_and_certified_against_clarabel(grasps, backend):
    """The barrier max load: y strictly feasible at the s it returns, Clarabel's s* (an independent SOCP) within
    [s, s + bound], the bound at most 1e-8 s, and the same limiting constraints as Clarabel's duals name."""
    from powergrasp.conic import LOAD_CENTERED, LOAD_MU, LOAD_RTOL, _active, _solve

    checked = 0
    for name, g in _max_load_cases(grasps):
        c = cost_for(g, backend=backend)
        w0 = np.asarray(g.load)
        start = barrier_start(c, w0)
        assert start is not None, f"{backend} {name}: no start"
        P0, pn0 = c.load_terms(w0)
        for k, d in enumerate(_load_directions(g)):
            if not c.analysis.equilibrium(d).ok:
                continue
            L = (-(c.G_KR @ d)).reshape(c.n, 3)
            y, s, status, steps, bound, mult, jmult = c.kernels.max_load(start.y, P0, pn0, L, c.K, LOAD_RTOL, LOAD_MU,
                                                                        LOAD_CENTERED, 300, 1e12)
            what = f"{backend} {name} direction {k}"
            if status != contract.LoadStatus.FOUND:  # round-off near the end: kept by conic only with a small bound
                assert status == contract.LoadStatus.NUMERICAL, f"{what}: {status!r}"
                continue
            ref = _solve(c, P0.copy(), L, np.zeros((c.n, 3)))  # Clarabel on the same cones
            assert ref.ok, f"{what}: Clarabel {ref.status}"
            P = (-c.G_KR @ (w0 + s * d) + c.E @ y).reshape(c.n, 3)  # the forces at (y, s), from the definitions
            r, pn = np.linalg.norm(P, axis=1), (P * np.asarray(g.normals)).sum(1)
            sig = np.column_stack([r - g.f_max, g.f_min - pn, r / np.sqrt(1 + np.asarray(g.mu) ** 2) - pn])
            assert np.all(sig < 0), f"{what}: the returned (y, s) is not strictly feasible"
            if c.n_limited:
                T = c.TD @ P.ravel()
                assert np.all(np.abs(T) < c.t_lim), f"{what}: a torque limit is violated at s"
            assert 0 <= bound <= LOAD_RTOL * s, f"{what}: bound {bound} for s {s}"
            # Clarabel's own accuracy (its gap tolerance 1e-10; "AlmostSolved", seen on fig. 1, is ~1e-8 off and
            # slightly infeasible there, where SCS at 1e-12 agrees with the barrier to 1e-14)
            tol = 1e-9 if ref.status.endswith(".Solved") or ref.status == "Solved" else 1e-7
            assert s <= ref.s * (1 + tol) and ref.s <= (s + bound) * (1 + tol), \
                f"{what}: Clarabel's s* {ref.s!r} ({ref.status}) outside [{s!r}, {s + bound!r}]"
            assert set(_active(c, mult, jmult)) == set(ref.active), f"{what}: limiting constraints"
            checked += 1
    assert checked >= 40, f"{backend}: only {checked} directions certified"


def test_max_load_backends_agree(grasps):
    from powergrasp.conic import LOAD_CENTERED, LOAD_MU, LOAD_RTOL

    for name, g in _max_load_cases(grasps):
        w0 = np.asarray(g.load)
        cs = {be: cost_for(g, backend=be) for be in BACKENDS}
        start = barrier_start(cs["numpy"], w0).y
        for k, d in enumerate(_load_directions(g)):
            out = {}
            for be, c in cs.items():
                P0, pn0 = c.load_terms(w0)
                L = (-(c.G_KR @ d)).reshape(c.n, 3)
                out[be] = c.kernels.max_load(start, P0, pn0, L, c.K, LOAD_RTOL, LOAD_MU, LOAD_CENTERED, 300, 1e12)
            (yn, sn, stn, kn, bn, mn, jn), (yb, sb, stb, kb, bb, mb, jb) = out["numpy"], out["numba"]
            if stn == stb == contract.LoadStatus.FOUND:
                close(sb, sn, f"numba vs numpy {name} direction {k}: s", rtol=1e-8)


@pytest.mark.parametrize("backend", BACKENDS)
def test_max_load_statuses(fig6, backend):
    """NOT_FEASIBLE from a start outside the cones (nothing solved); UNBOUNDED once s passes s_cap."""
    from powergrasp.conic import LOAD_CENTERED, LOAD_MU, LOAD_RTOL

    c = cost_for(fig6, backend=backend)
    w0 = np.asarray(fig6.load)
    P0, pn0 = c.load_terms(w0)
    d = np.array([1.0, 0, 0, 0, 0, 0])
    L = (-(c.G_KR @ d)).reshape(c.n, 3)
    far = np.full(c.h, 1e6)
    r = c.kernels.max_load(far, P0, pn0, L, c.K, LOAD_RTOL, LOAD_MU, LOAD_CENTERED, 300, 1e12)
    assert r[2] == contract.LoadStatus.NOT_FEASIBLE and r[1] == 0.0 and r[3] == 0, f"{backend}: {r[2]!r}"
    y0 = barrier_start(c, w0).y
    r = c.kernels.max_load(y0, P0, pn0, L, c.K, LOAD_RTOL, LOAD_MU, LOAD_CENTERED, 300, 1e-3)
    assert r[2] == contract.LoadStatus.UNBOUNDED and r[1] > 1e-3, f"{backend}: {r[2]!r}"
