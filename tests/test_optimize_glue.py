"""The shortcuts of optimize()'s Python glue give the answers of the long way (issue 15: cold and warm speed).

- :attr:`ForceCost.every_load_in_range` (check_load skips the per-load equilibrium test) is True only where that test
  passes for every load, and a load outside R(G), a nan or an infinite load is still refused, also by a warm start
  (which tests the load's size from the kernel's ``w.w`` after the kernel call);
- the packed output of the compiled ``solve_from`` (one array, viewed) equals particular + minimize + state, also for
  a start that is not strictly feasible;
- the result built without the dataclass's ``__init__`` is the dataclass's own (its Hessian V's at y, the smallest
  eigenvalue computed when first read, its message written when first read and kept through pickle);
- ``cost_for``'s memo of its last answer returns what the cache returns (other grasp, analysis, weights, backend).
"""

from __future__ import annotations

import dataclasses
import pickle
import re

import numpy as np
import pytest

from conftest import random_grasp
from powergrasp.analysis import analyze
from powergrasp.backend import numba_available
from powergrasp.cost import ForceCost, Weights, cost_for
from powergrasp.errors import InfeasibleError
from powergrasp.kernels import Method, Status
from powergrasp.optimize import ROUNDOFF, ForceSolution, _eye, check_load, optimize

BACKENDS = ["numpy"] + (["numba"] if numba_available() else [])


def _largest_residual(a, rng, k=2000) -> float:
    """The largest equilibrium residual of many random loads (an independent look at the sup over w)."""
    return max(a.equilibrium(w).residual for w in rng.normal(size=(k, 6)) * 10 ** rng.uniform(-3, 3, size=(k, 1)))


def test_every_load_in_range_only_when_every_load_passes(fig6):
    rng = np.random.default_rng(15)
    a = analyze(fig6)
    assert a.rank_G == 6 and ForceCost(fig6, a, backend="numpy").every_load_in_range
    assert _largest_residual(a, rng) <= a.equilibrium_tol
    for n in (1, 2):  # one or two point contacts: rank G = 3 or 5, some loads are not in R(G)
        g = random_grasp(rng, n=n, m=3 * n)
        an = analyze(g)
        c = ForceCost(g, an, backend="numpy")
        assert an.rank_G < 6 and not c.every_load_in_range
        bad = [w for w in rng.normal(size=(50, 6)) if not an.equilibrium(w).ok]
        assert bad, "a rank-deficient G must leave loads out of R(G)"
        with pytest.raises(InfeasibleError) as e:
            check_load(c, bad[0])
        assert e.value.field == "load"


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_nan_or_infinite_load_is_still_refused(fig6, backend):
    a = analyze(fig6)
    c = cost_for(fig6, a, backend=backend)
    assert c.every_load_in_range
    for w in ([np.nan, 0, 0, 0, 0, 0], [np.inf, 0, 0, 0, 0, 0], [1e200, 0, 0, 0, 0, 1e200]):
        with pytest.raises(InfeasibleError) as e:
            optimize(fig6, a, load=w, backend=backend)
        assert e.value.field == "load"
        # warm: the kernel runs first and reports w.w; the same refusal, with the same message
        optimize(fig6, a, load=fig6.load, backend=backend)
        with pytest.raises(InfeasibleError) as e2:
            optimize(fig6, a, load=w, warm=True, backend=backend)
        assert e2.value.field == "load" and str(e2.value) == str(e.value)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_warm_start_still_refuses_a_load_outside_the_range_of_G(backend):
    rng = np.random.default_rng(7)
    for _ in range(50):  # two contacts (rank G = 5: some loads are not in R(G)) that can squeeze without a load
        g = random_grasp(rng, n=2, m=6)
        a = analyze(g)
        try:
            optimize(g, a, load=np.zeros(6), backend=backend)  # an optimum to start the next one from
            break
        except InfeasibleError:
            continue
    assert a.rank_G < 6
    bad = next(w for w in rng.normal(size=(50, 6)) if not a.equilibrium(w).ok)
    assert cost_for(g, a, backend=backend).last_y is not None
    with pytest.raises(InfeasibleError) as e:
        optimize(g, a, load=bad, warm=True, backend=backend)
    with pytest.raises(InfeasibleError) as e_cold:
        optimize(g, a, load=bad, backend=backend)
    assert e.value.field == "load" and str(e.value) == str(e_cold.value)


@pytest.mark.parametrize("backend", BACKENDS)
def test_solve_from_views_equal_minimize_and_state(fig6, backend):
    c = cost_for(fig6, backend=backend)
    w = np.asarray(fig6.load, float)
    P0, pn0 = c.load_terms(w)
    y0 = optimize(fig6, load=w, backend=backend, phase1="barrier").start
    Z = _eye(c.h)
    out = c.kernels.solve_from(y0, w, c.S, c.F, 1e-8, 50, Method.NEWTON, Z, ROUNDOFF)
    m0, y, V, fb, status, it, gnorm, H, slope, P, sig, tau, ww = out
    assert ww == pytest.approx(float(w @ w), rel=1e-15), "the kernel returns w.w"
    Y2, Vs2, fb2, status2, it2, g2, H2, slope2 = c.kernels.minimize(y0, P0, pn0, c.K, c.F, 1e-8, 50, Method.NEWTON, Z,
                                                                   ROUNDOFF)
    assert isinstance(status, Status) and status == status2 and it == it2 and slope == slope2
    for x, x2 in ((y, Y2[-1]), (fb, fb2), (H, H2)):
        assert x.shape == x2.shape and np.array_equal(x, x2)
    assert V == Vs2[-1] and gnorm == pytest.approx(np.linalg.norm(g2), rel=1e-15)
    Pe, sige = c.kernels.state(Y2[-1], P0, pn0, c.K)
    assert np.array_equal(P, Pe) and np.array_equal(sig, sige)
    assert np.allclose(tau, fig6.D.T @ P.ravel(), rtol=1e-14, atol=1e-14 * np.abs(fig6.D).sum() * np.abs(P).max())
    # not strictly feasible: nothing minimised, P and sigma those of the start
    ybad = np.full(c.h, 1e3)
    m0, y, V, fb, status, it, gnorm, H, slope, P, sig, tau, _ = c.kernels.solve_from(
        ybad, w, c.S, c.F, 1e-8, 50, Method.NEWTON, Z, ROUNDOFF)
    Pb, sigb = c.kernels.state(ybad, P0, pn0, c.K)
    assert status == Status.NOT_FEASIBLE and not m0 > 0 and it == 0 and np.isnan(V) and np.isnan(gnorm)
    assert np.array_equal(P, Pb) and np.array_equal(sig, sigb) and np.allclose(tau, fig6.D.T @ Pb.ravel())


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_result_is_the_dataclass_own(fig6, backend):
    sol = optimize(fig6, load=fig6.load, backend=backend)
    names = [f.name for f in dataclasses.fields(ForceSolution)]
    # the message is written when first read; a pickled copy keeps what writes it
    assert "message" not in vars(sol) and sorted(vars(sol)) == sorted({*names} - {"message"} | {"_ending"})
    unread = pickle.loads(pickle.dumps(sol))
    assert re.fullmatch(r"converged: relative gradient \d\.\d\de-\d\d <= 1e-08", sol.message), sol.message
    assert sorted(vars(sol)) == sorted(names) and unread.message == sol.message
    with pytest.raises(AttributeError, match="no attribute 'mesage'"):
        sol.mesage  # type: ignore[attr-defined]  # noqa: B018
    again = ForceSolution(**{k: getattr(sol, k) for k in names})
    assert again == sol and dataclasses.replace(sol) == sol
    # the Hessian is V's at the optimum; its smallest eigenvalue is computed when first read, and kept
    c = cost_for(fig6, backend=backend)
    _, _, H = c.derivatives(sol.y, sol.load)
    assert np.allclose(sol.hessian, H, rtol=1e-12, atol=0)
    lam = sol.min_hess_eig
    assert lam == pytest.approx(np.linalg.eigvalsh(0.5 * (H + H.T))[0], rel=1e-10) and lam > 0
    assert vars(sol)["min_hess_eig"] == lam and again.min_hess_eig == lam
    with pytest.raises(dataclasses.FrozenInstanceError):
        sol.V = 0.0  # type: ignore[misc]
    # the solution's arrays are its own: changing them changes neither the next warm start nor a later solution
    y = sol.y.copy()
    sol.y[:] = 0.0
    sol.start[:] = 0.0
    again = optimize(fig6, load=fig6.load, warm=True, backend=backend)
    assert again.start_from == "previous" and np.array_equal(again.start, y)


def test_cost_for_memo_returns_what_the_cache_does(fig6):
    rng = np.random.default_rng(3)
    other = random_grasp(rng)
    a6 = analyze(fig6)
    heavy = Weights(max_force=2.0)
    seq = [(fig6, None, None, "numpy"), (fig6, None, None, "numpy"), (fig6, a6, None, "numpy"),
           (other, None, None, "numpy"), (fig6, a6, heavy, "numpy"), (fig6, a6, None, "numpy")]
    seq += [(fig6, a6, None, be) for be in BACKENDS] + [(fig6, a6, None, be) for be in BACKENDS]
    for g, a, wt, be in seq:
        c = cost_for(g, a, wt, be)
        assert c.grasp is g and (a is None or c.analysis is a) and c.backend == be
        assert c.weights == (wt or Weights())
        assert cost_for(g, a, wt, be) is c
    assert cost_for(fig6, a6, heavy, "numpy") is not cost_for(fig6, a6, None, "numpy")
