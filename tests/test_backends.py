"""The two kernel backends (numba, numpy) give the same numbers; backend selection; the barrier phase 1."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from powergrasp.analysis import analyze
from powergrasp.backend import resolve_backend
from powergrasp.conic import max_min_margin
from powergrasp.control import controller_step, simulate
from powergrasp.cost import ForceCost, Weights, cost_for
from powergrasp.errors import InfeasibleError, InputError
from powergrasp.optimize import PHASE1_KAPPA, barrier_start, feasible_start, minimize, optimize
from powergrasp.scenario import Controller, LoadEvent, LoadHistory

from optimize_helpers import ROOT, fig1, fig6, random_grasp  # noqa: F401  (fixtures)

numba = pytest.importorskip("numba")

RTOL = 1e-10


def _close(a, b, rtol=RTOL):
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = max(1.0, float(np.abs(b).max(initial=0.0)))
    return a.shape == b.shape and float(np.abs(a - b).max(initial=0.0)) <= rtol * scale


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


def test_backends_same_V_gradient_hessian(grasps):
    rng = np.random.default_rng(0)
    for name, g in grasps:
        a = analyze(g)
        cn, cb = ForceCost(g, a, Weights(1.3, 0.7, 2.0), "numpy"), ForceCost(g, a, Weights(1.3, 0.7, 2.0), "numba")
        assert (cn.backend, cb.backend) == ("numpy", "numba")
        w = np.asarray(g.load)
        y0 = max_min_margin(cn, w).y
        for _ in range(5):
            y = y0 + 0.3 * rng.normal(size=cn.h) * rng.uniform(0, 1)
            Vn, gn, Hn = cn.derivatives(y, w)
            Vb, gb, Hb = cb.derivatives(y, w)
            if not np.isfinite(Vn):
                assert not np.isfinite(Vb)
                continue
            assert Vb == pytest.approx(Vn, rel=1e-13), name
            assert _close(gb, gn, 1e-12) and _close(Hb, Hn, 1e-12), name
            assert cb.value(y, w) == pytest.approx(Vn, rel=1e-13)


@pytest.mark.parametrize("method", ["newton", "gradient"])
def test_backends_same_newton_iterates(grasps, method):
    for name, g in grasps:
        w = np.asarray(g.load)
        cn, cb = cost_for(g, backend="numpy"), cost_for(g, backend="numba")
        y0 = max_min_margin(cn, w).y
        trails = []
        for c in (cn, cb):
            tr = []
            out = minimize(c, w, y0, method=method, max_iter=300, callback=lambda y, V: tr.append((y, V)))
            trails.append((tr, out))
        (tn, on), (tb, ob) = trails
        if method == "newton":  # a few iterations: the whole trail agrees
            assert len(tn) == len(tb) and on[4] == ob[4] and on[5] == ob[5], name  # iterations, converged
        else:  # hundreds of zig-zag steps on ill-conditioned grasps amplify round-off: the first 20 agree
            tn, tb = tn[:20], tb[:20]
            assert on[1] == pytest.approx(ob[1], rel=1e-9), name  # final V
        for (yn, Vn), (yb, Vb) in zip(tn, tb):
            assert _close(yb, yn) and Vb == pytest.approx(Vn, rel=RTOL), name


def test_backends_same_phase1_and_optimum(grasps):
    for name, g in grasps:
        w = np.asarray(g.load)
        rn = barrier_start(cost_for(g, backend="numpy"), w)
        rb = barrier_start(cost_for(g, backend="numba"), w)
        assert rn is not None and rb is not None, name
        assert rn.status == rb.status and _close(rb.y, rn.y) and rb.s == pytest.approx(rn.s, rel=RTOL), name
        sn, sb = optimize(g, backend="numpy", phase1="barrier"), optimize(g, backend="numba", phase1="barrier")
        assert sn.iterations == sb.iterations and sn.converged and sb.converged, name
        assert _close(sb.y, sn.y) and sb.V == pytest.approx(sn.V, rel=RTOL), name
        assert _close(sb.forces, sn.forces) and _close(sb.margins, sn.margins) and _close(sb.torques, sn.torques)
        assert sb.min_hess_eig == pytest.approx(sn.min_hess_eig, rel=1e-8)


def test_barrier_phase1_bound_and_factor(grasps):
    """Barrier phase 1: strictly feasible, s <= s_max <= its bound, and s >= s_max / (1 + kappa) (Clarabel's s_max)."""
    for name, g in grasps:
        w = np.asarray(g.load)
        c = cost_for(g)
        res = barrier_start(c, w)
        ref = max_min_margin(c, w)
        assert np.all(c.sigma(res.y, w) < 0)
        assert np.min(-c.sigma(res.y, w) / c.force_scale[:, None]) == pytest.approx(res.s, rel=1e-12)
        assert res.s <= ref.s * (1 + 1e-7) and ref.s <= res.s_upper * (1 + 1e-7), name
        assert res.s >= ref.s / (1 + PHASE1_KAPPA), name


def test_infeasible_load_falls_back_to_clarabel_report(fig6):
    w = 1e3 * np.asarray(fig6.load)
    assert barrier_start(cost_for(fig6), w) is None
    msgs = []
    for be in ("numba", "numpy"):
        with pytest.raises(InfeasibleError) as e:
            optimize(fig6, load=w, backend=be, phase1="barrier")
        msgs.append(str(e.value))
    assert msgs[0] == msgs[1] and "cannot be met together" in msgs[0]


def test_phase1_policy(fig6):
    assert optimize(fig6, backend="numba").phase1 == "barrier"
    assert optimize(fig6, backend="numpy").phase1 == "clarabel"  # faster than the barrier in pure numpy
    assert optimize(fig6, backend="numba", phase1="clarabel").phase1 == "clarabel"
    assert optimize(fig6, y0=optimize(fig6).y).phase1 == ""
    a, b = optimize(fig6, backend="numba"), optimize(fig6, backend="numpy")
    assert b.V == pytest.approx(a.V, rel=1e-12) and np.allclose(a.y, b.y, rtol=1e-6, atol=1e-8)


def test_backends_same_controller_steps_and_simulation(fig6):
    w = np.asarray(fig6.load)
    y = optimize(fig6).y
    for method in ("newton", "gradient"):
        a = controller_step(cost_for(fig6, backend="numpy"), y, 1.3 * w, method=method, zeta=50.0, dt=0.01)
        b = controller_step(cost_for(fig6, backend="numba"), y, 1.3 * w, method=method, zeta=50.0, dt=0.01)
        assert _close(b.y, a.y) and (a.frac, a.reason) == (b.frac, b.reason)
    hist = LoadHistory(w, (LoadEvent("step", 2.0 * w, start=0.2),))
    for ctrl in (Controller(method="newton", zeta=50.0, dt=0.01, duration=0.6),
                 Controller(method="gradient", zeta=1e5, dt=0.01, duration=0.6),
                 Controller(method="newton", zeta=50.0, dt=0.01, duration=0.6, compensation="measured", delay=0.05)):
        hn = simulate(fig6, history=hist, controller=ctrl, backend="numpy", phase1="barrier")
        hb = simulate(fig6, history=hist, controller=ctrl, backend="numba", phase1="barrier")
        assert hn.events == hb.events
        assert _close(hb.y, hn.y) and _close(hb.torques, hn.torques) and _close(hb.margins, hn.margins)


def test_backend_selection(fig6, monkeypatch):
    monkeypatch.setenv("POWERGRASP_BACKEND", "numpy")
    assert resolve_backend() == "numpy" and ForceCost(fig6).backend == "numpy"
    assert resolve_backend("numba") == "numba"  # an argument wins over the variable
    monkeypatch.setenv("POWERGRASP_BACKEND", "auto")
    assert resolve_backend() == "numba"
    monkeypatch.setenv("POWERGRASP_BACKEND", "fortran")
    with pytest.raises(InputError):
        resolve_backend()
    with pytest.raises(InputError):
        optimize(fig6, backend="cuda")


def test_cost_for_caches_per_grasp(fig6):
    a = analyze(fig6)
    assert cost_for(fig6, a) is cost_for(fig6, a)
    assert cost_for(fig6, a, Weights(2.0)) is not cost_for(fig6, a)
    assert cost_for(fig6, a, backend="numpy") is not cost_for(fig6, a, backend="numba")


def test_analyze_cli_imports_neither_numba_nor_the_kernels():
    code = (
        "import sys, runpy\n"
        "sys.argv = ['powergrasp', 'analyze', 'urdf/fig6_two_fingers.urdf', 'contacts/fig6.yaml']\n"
        "try:\n    runpy.run_module('powergrasp_cli', run_name='__main__')\nexcept SystemExit as e:\n"
        "    assert not e.code, e.code\n"
        "bad = [m for m in ('numba', 'powergrasp._kernels_numba', 'scipy.sparse') if m in sys.modules]\n"
        "assert not bad, bad\n"
    )
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "src"), str(ROOT / "cli")]))
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_bad_y0_reported_on_both_backends(fig6, backend):
    for y0, text in (([np.nan, 0, 0, 0], "finite"), ([0.0, 0, 0, 0], "not strictly feasible"), ([1.0, 2.0], "h = 4")):
        with pytest.raises(InputError) as e:
            optimize(fig6, y0=y0, backend=backend)
        assert text in str(e.value)


def test_min_eig_kernels_agree_with_lapack():
    from powergrasp import _kernels_numba as kn
    from powergrasp import _kernels_numpy as kp

    rng = np.random.default_rng(3)
    for h in (1, 2, 5, 8, 9, 17, 40):
        A = rng.normal(size=(h, h))
        A = A @ A.T + 10.0 ** rng.uniform(-8, 0) * np.eye(h)
        ref = np.linalg.eigvalsh(A)[0]
        for k in (kn, kp):
            assert abs(k.min_eig(A) - ref) <= 1e-13 * np.linalg.norm(A, 2)
    assert kn.min_eig(np.zeros((0, 0))) == np.inf and np.isnan(kn.min_eig(np.full((3, 3), np.nan)))
