"""Barrier phase 1 skips the line-search trials whose s alone leaves the barrier's domain (``_s_outside``).

The skip must be exact: a trial it skips is one the barrier would have refused (inf), so phase 1's iterates, status
and step count are those of evaluating every trial. Checked on the kernel contract's grasps, a torque-limited one
and a mixed-model (soft, frictionless) one, in both backends.
"""

from __future__ import annotations

import numpy as np
import pytest

from powergrasp.backend import numba_available
from powergrasp.cost import cost_for
from powergrasp.kernels import _numpy as NP
from powergrasp.optimize import PHASE1_CENTERED, PHASE1_KAPPA, PHASE1_MAX_NEWTON, PHASE1_MU, STRICT_MARGIN

from test_contact_models_optimize import _grasp as mixed_grasp
from test_kernels_contract import _grasps


@pytest.fixture(scope="module")
def cases(fig1, fig6):
    out = _grasps(fig1, fig6)
    out.append(("fig6 torque-limited", fig6.with_torque_limits([1.0, np.inf, 2.0, 1.0, np.inf, 2.0])))
    out.append(("mixed models", mixed_grasp()))
    return out


def _phase1(cost, w, early: bool):
    P0, pn0 = cost.load_terms(w)
    return cost.kernels.phase1(P0, pn0, cost.K, cost.force_scale, PHASE1_KAPPA, PHASE1_MU, PHASE1_CENTERED,
                               PHASE1_MAX_NEWTON, STRICT_MARGIN, early)


def test_a_skipped_trial_is_one_the_barrier_refuses(cases):
    """Around each contact's and joint's domain edge in s (f_max / F, 1), at the particular solution and a random y:
    whenever ``_s_outside`` says so, the barrier is inf; and numba's test says the same as numpy's."""
    rng = np.random.default_rng(4)
    seen = 0
    for name, g in cases:
        cost = cost_for(g, backend="numpy")
        K, Fs = cost.K, cost.force_scale
        P0, pn0 = cost.load_terms(np.asarray(g.load, dtype=float))
        edges = list(K.f_max / Fs) + ([1.0] if K.t_lim.size else [])
        for e in edges:
            for s in (np.nextafter(e, -np.inf), e, np.nextafter(e, np.inf), e * (1 + 1e-9), e * (1 - 1e-9)):
                for y in (np.zeros(cost.h), 1e-3 * rng.normal(size=cost.h)):
                    x = np.append(y, s)
                    out = NP._s_outside(float(s), K, Fs)
                    if out:
                        seen += 1
                        assert NP._barrier(x, P0, pn0, K, Fs, 1.0, False)[0] == np.inf, f"{name}: s {s!r} skipped"
                    if numba_available():
                        from powergrasp.kernels import _numba as NB

                        assert bool(NB._s_outside(float(s), K.f_max, Fs, K.t_lim)) == out, f"{name}: s {s!r}"
    assert seen > 20


@pytest.mark.parametrize("early", [True, False], ids=["early", "centred"])
def test_phase1_is_unchanged_by_the_skip(cases, monkeypatch, early):
    """numpy's phase 1 with the skip and with every trial evaluated (the skip switched off): the same bits; numba's
    equals numpy's to round-off with the same status and steps."""
    for name, g in cases:
        w = np.asarray(g.load, dtype=float)
        cost = cost_for(g, backend="numpy")
        y, s, status, steps, bound = _phase1(cost, w, early)
        with monkeypatch.context() as mp:
            mp.setattr(NP, "_s_outside", lambda *a: False)
            y0, s0, status0, steps0, bound0 = _phase1(cost, w, early)
        assert (status, steps) == (status0, steps0), name
        assert np.array_equal(y, y0) and s == s0 and (bound == bound0 or (np.isnan(bound) and np.isnan(bound0))), name
        if numba_available():
            yb, sb, statusb, stepsb, _ = _phase1(cost_for(g, backend="numba"), w, early)
            assert (int(statusb), stepsb) == (int(status), steps), name
            np.testing.assert_allclose(yb, y, rtol=1e-8, atol=1e-10 * max(1.0, float(np.abs(y).max(initial=0))),
                                       err_msg=name)
