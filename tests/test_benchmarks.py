"""The benchmark's own pieces: synthetic grasps, the competing formulations.

The benchmark compares powergrasp with other solvers of "the same problem";
these tests check that the problems really are the same (equal optima) and
that the generated grasps have the structure and feasibility claimed.
No timing here (speed is measured by benchmarks/run.py only).
"""

from __future__ import annotations

import sys

import numpy as np
import pytest

from conftest import ROOT

sys.path.insert(0, str(ROOT / "benchmarks"))

from powergrasp.analysis import analyze  # noqa: E402
from powergrasp.cost import ForceCost  # noqa: E402
from powergrasp.optimize import optimize  # noqa: E402

from conic import CvxpyMinV, Problem, clarabel_max_margin, clarabel_min_V  # noqa: E402
from synthetic import synthetic_grasp  # noqa: E402


@pytest.mark.parametrize("n", [3, 4, 6, 10])
@pytest.mark.parametrize("kind", ["full", "defective"])
def test_synthetic_structure_and_feasibility(n, kind):
    sg = synthetic_grasp(n, kind)
    g, a = sg.grasp, sg.analysis
    assert g.n == n
    np.testing.assert_allclose(np.linalg.norm(g.points, axis=1), 3.0, rtol=1e-12)
    np.testing.assert_allclose(g.normals, -g.points / 3.0, atol=1e-12)  # inward normals
    assert a.rank_G == 6 and a.g == 3 * n - 6
    if kind == "full":
        assert g.m == 3 * n and a.h == a.g
    else:
        assert g.m == max(1, (3 * n - 6) // 2) and a.h == g.m < a.g
    # the load is resistible: the conic solver finds a strictly feasible y, and so does powergrasp
    pb = Problem.from_analysis(a)
    y, s, status = clarabel_max_margin(pb, g.load)
    assert s == pytest.approx(sg.margin) and s > 0 and np.isfinite(pb.V(y, g.load))
    assert np.all(pb.sigma(y, g.load) <= -0.99 * s)
    assert optimize(g, a).converged


def test_synthetic_is_deterministic():
    a, b = synthetic_grasp(6, "defective", seed=3), synthetic_grasp(6, "defective", seed=3)
    np.testing.assert_array_equal(a.grasp.points, b.grasp.points)
    np.testing.assert_array_equal(a.grasp.D, b.grasp.D)
    np.testing.assert_array_equal(a.grasp.load, b.grasp.load)
    c = synthetic_grasp(6, "defective", seed=4)
    assert not np.allclose(a.grasp.points, c.grasp.points)


def test_reference_V_matches_forcecost(fig6):
    """benchmarks' V (written from the paper) equals powergrasp's at random strictly feasible points."""
    rng = np.random.default_rng(1)
    for g in (fig6, synthetic_grasp(6, "full").grasp, synthetic_grasp(10, "defective").grasp):
        a = analyze(g)
        pb, cost = Problem.from_analysis(a), ForceCost(g, a)
        y0, s, _ = clarabel_max_margin(pb, g.load)
        for _ in range(5):
            y = y0 + 0.3 * s * rng.normal(size=a.h) / np.sqrt(a.h)
            np.testing.assert_allclose(pb.sigma(y, g.load), cost.sigma(y, g.load), rtol=1e-12, atol=1e-12)
            assert pb.V(y, g.load) == pytest.approx(cost.value(y, g.load), rel=1e-12)
        y_bad = y0 + 100.0 * rng.normal(size=a.h)
        assert pb.V(y_bad, g.load) == np.inf == cost.value(y_bad, g.load)


@pytest.mark.parametrize("case", ["fig6", "full4", "defective10"])
def test_competitors_solve_the_same_problem(case, fig6):
    """cvxpy + Clarabel, Clarabel's power cones and powergrasp reach the same optimum of V."""
    g = {"fig6": lambda: fig6, "full4": lambda: synthetic_grasp(4, "full").grasp,
         "defective10": lambda: synthetic_grasp(10, "defective").grasp}[case]()
    a = analyze(g)
    pb = Problem.from_analysis(a)
    sol = optimize(g, a)
    V_ours = pb.V(sol.y, g.load)
    y_cl, st = clarabel_min_V(pb, g.load)
    assert "Solved" in st
    y_cv, st2 = CvxpyMinV(pb).solve(g.load)
    assert st2 == "optimal"
    for y in (y_cl, y_cv):
        assert pb.V(y, g.load) == pytest.approx(V_ours, rel=1e-6)
        np.testing.assert_allclose(y, sol.y, atol=1e-3 * np.abs(sol.y).max())
    # and the optimum is strictly better than the phase-1 point (the comparison is not trivial)
    y_start, _, _ = clarabel_max_margin(pb, g.load)
    assert pb.V(y_start, g.load) > V_ours * (1 + 1e-6)


def test_cvxpy_problem_reused_for_new_load(fig6):
    a = analyze(fig6)
    pb = Problem.from_analysis(a)
    cv = CvxpyMinV(pb)
    w2 = 1.1 * np.asarray(fig6.load)
    y, _ = cv.solve(w2)
    assert pb.V(y, w2) == pytest.approx(optimize(fig6, a, load=w2).V, rel=1e-6)


def test_newton_step_decreases_V(fig6):
    from run import newton_step

    a = analyze(fig6)
    cost = ForceCost(fig6, a)
    w = np.asarray(fig6.load)
    y_star = optimize(fig6, a).y
    w2 = 1.02 * w
    y1 = newton_step(cost, y_star, w2)
    V_opt = optimize(fig6, a, load=w2).V
    assert cost.value(y1, w2) < cost.value(y_star, w2)
    assert cost.value(y1, w2) - V_opt < 1e-3 * (cost.value(y_star, w2) - V_opt)  # Newton: near-quadratic




# ----------------------------------------------------------------------------------------------- the method
def test_interleave_alternates_the_order_per_round():
    """Round r runs the methods in order for even r, reversed for odd r; `inner` calls back to back each."""
    from timing import interleave

    log: list[str] = []
    T = interleave({"ours": lambda: log.append("o"), "theirs": lambda: log.append("t")}, 4,
                   inner={"ours": 2}, warmup=1)
    assert "".join(log) == "ot" + "oot" + "too" + "oot" + "too"
    assert len(T["ours"].rounds) == len(T["theirs"].rounds) == 4
    assert len(T["ours"].calls) == 8 and len(T["theirs"].calls) == 4


def test_interleave_budget_stops_after_min_rounds():
    import time

    from timing import interleave

    T = interleave({"a": lambda: time.sleep(0.002)}, 100, warmup=0, budget=0.001, min_rounds=3)
    assert len(T["a"].rounds) == 3


def test_paired_ratio_pairs_rounds():
    """The ratio is taken per round (a slow round for both cancels), then summarised: median, quartiles, range."""
    from timing import Timings, paired_ratio

    ours = [1.0, 10.0, 1.0, 2.0, 1.0]  # round 2 slow for both methods: load change
    theirs = [20.0, 200.0, 20.0, 30.0, 25.0]
    st = paired_ratio(ours, theirs)
    assert st.median == 20.0 and st.n == 5
    assert (st.lo, st.hi) == (15.0, 25.0)
    assert (st.q1, st.q3) == (20.0, 20.0)
    # not the ratio of the medians (25 / 1 = 25) nor of the means
    assert paired_ratio(Timings(tuple(ours), ()), Timings(tuple(theirs), ())) == st
    even = paired_ratio([1.0] * 4, [1.0, 2.0, 3.0, 4.0])
    assert even.median == 2.5 and even.q1 == pytest.approx(1.75) and even.q3 == pytest.approx(3.25)
    assert "IQR 1.8-3.2" in even.spread() and "range 1.0-4.0" in even.spread()
    with pytest.raises(ValueError):
        paired_ratio([1.0, 2.0], [1.0])
    with pytest.raises(ValueError):
        paired_ratio([0.0], [1.0])


def test_table_reports_paired_ratio_and_targets(capsys):
    """The table prints the paired median and its spread, first-call latency, and each target met / NOT met."""
    from run import Row, cells, print_table, summary
    from timing import paired_ratio

    st = paired_ratio([1e-4, 1e-4, 2e-4], [4e-3, 3e-3, 2e-3])
    r = Row("fig. 6", "[numba] optimum, cold (phase 1 included)", 1e-4, "cvxpy + Clarabel", 3e-3, 1.0, 1.0,
            [("≥ 40x, V ≤", st.median >= 40)], "", st, 2e-4, 9e-3)
    c = cells(r)
    assert c[5] == "30.0x" and c[6].startswith("IQR") and c[6].endswith("(3)")
    assert c[7] == "200.0 µs / 9.00 ms" and c[10] == "≥ 40x, V ≤: NOT met"
    inv = Row("fig. 6", "`powergrasp analyze` process", 0.6, "import pinocchio", 0.4, stats=paired_ratio([0.4], [0.6]),
              inverse=True, targets=[("≤ 1.6x theirs", True)])
    assert cells(inv)[5] == "ours = 1.50x theirs"
    print_table([r, inv], {"cpu": "x"}, markdown=True)
    out = capsys.readouterr().out
    assert "| ratio (paired median) | ratio spread (rounds) | first call ours / theirs |" in out
    assert summary([r, inv], ["numba"]) == ["targets, backend-independent rows: 1 met, 0 NOT met",
                                             "targets, [numba] rows: 0 met, 1 NOT met"]


def test_synthetic_hand_shapes():
    from synthetic import synthetic_hand

    g = synthetic_hand(50, joints=16)
    assert g.n == 50 and g.m == 16 and g.D.shape == (150, 16) and g.load.shape == (6,)
    assert synthetic_hand(5).m == 15
    np.testing.assert_array_equal(synthetic_hand(7, joints=4).D, synthetic_hand(7, joints=4).D)
