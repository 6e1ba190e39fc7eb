"""Backend selection and the phase-1 policy per backend (the kernels' numbers: tests/test_kernels_contract.py)."""

from __future__ import annotations

import numpy as np
import pytest

from powergrasp.analysis import analyze
from powergrasp.backend import resolve_backend
from powergrasp.control import simulate
from powergrasp.cost import ForceCost, Weights, cost_for
from powergrasp.errors import InfeasibleError, InputError
from powergrasp.optimize import barrier_start, optimize
from powergrasp.controller import Controller

from conftest import FIG6, cli_env, run_python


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
    short = Controller(duration=0.02)  # simulate's start follows the same policy (one function, feasible_start)
    assert simulate(fig6, controller=short, backend="numba").phase1 == "barrier"
    assert simulate(fig6, controller=short, backend="numpy").phase1 == "clarabel"
    a, b = optimize(fig6, backend="numba"), optimize(fig6, backend="numpy")
    assert b.V == pytest.approx(a.V, rel=1e-12)
    np.testing.assert_allclose(a.y, b.y, rtol=1e-6, atol=1e-8, err_msg="y: numba vs numpy")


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
        "sys.argv = ['powergrasp', 'analyze', sys.argv[1], sys.argv[2]]\n"
        "try:\n    runpy.run_module('powergrasp_cli', run_name='__main__')\nexcept SystemExit as e:\n"
        "    assert not e.code, e.code\n"
        "bad = [m for m in ('numba', 'powergrasp.kernels._numba', 'scipy.sparse') if m in sys.modules]\n"
        "assert not bad, bad\n"
    )
    r = run_python(code, *FIG6, env=cli_env(POWERGRASP_BACKEND=None))
    assert r.code == 0, r.err[-2000:]


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_bad_y0_reported_on_both_backends(fig6, backend):
    for y0, text in (([np.nan, 0, 0, 0], "finite"), ([0.0, 0, 0, 0], "not strictly feasible"), ([1.0, 2.0], "h = 4")):
        with pytest.raises(InputError) as e:
            optimize(fig6, y0=y0, backend=backend)
        assert text in str(e.value)
