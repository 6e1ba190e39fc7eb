#!/usr/bin/env python
"""Benchmark row of issue 11: ``powergrasp quality``'s max loads against the same computed with cvxpy + Clarabel.

"ours": :func:`powergrasp.quality.max_loads` for the hand and for every internal force (``full``), along the
default 64 directions (the 12 axes and 52 quasi-uniform ones), on the bundled Allegro power grasp: what
``powergrasp quality`` computes besides the classic hull (timed separately, in the note). "theirs": the same
two SOCPs per direction written in cvxpy from the paper's definitions (not from powergrasp.conic): variables
(y, s), ``p = -G_K^R (w0 + s d) + E y`` (E: the hand's, or a basis of N(G)), every contact's three constraints,
maximise s; direction d a cvxpy Parameter so each problem is built and canonicalised once, solved by Clarabel.
Equal values: every s within :data:`S_RTOL` of the other's.

Run from the repository root: ``python benchmarks/bench_quality.py [--quick]``; :func:`bench_quality` returns
the rows for benchmarks/run.py (``Row`` passed in, so this file duplicates nothing of run.py).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
if (ROOT / "src" / "powergrasp").is_dir():
    sys.path.insert(0, str(ROOT / "src"))

import numpy as np  # noqa: E402

from timing import interleave, paired_ratio  # noqa: E402

S_RTOL = 1e-6
"""'Equal values': |s_ours - s_theirs| <= S_RTOL * max(1, |s_theirs|) for every direction (solver tolerances ~1e-8)."""
TARGET = 10.0


class CvxpyMaxLoad:
    """max s s.t. ``w0 + s d`` is resisted by ``p = -G_K^R (w0 + s d) + E y``; d a Parameter (built once)."""

    def __init__(self, E, G_KR, normals, f_min, f_max, mu, w0):
        import cvxpy as cp

        n, h = normals.shape[0], E.shape[1]
        self.d = cp.Parameter(6)
        self.y, self.s = cp.Variable(h), cp.Variable()
        p = -G_KR @ np.asarray(w0, float) - self.s * (G_KR @ self.d) + E @ self.y
        cons = []
        for i in range(n):
            pi = p[3 * i:3 * i + 3]
            pn = normals[i] @ pi
            cons += [cp.norm(pi) <= f_max[i], pn >= f_min[i], cp.norm(pi) <= np.sqrt(1 + mu[i] ** 2) * pn]
        self.problem = cp.Problem(cp.Maximize(self.s), cons)

    def solve(self, d) -> float:
        import cvxpy as cp

        self.d.value = np.asarray(d, float)
        self.problem.solve(solver=cp.CLARABEL)
        return float(self.s.value) if self.problem.status == "optimal" else float("nan")


def allegro_power():
    from powergrasp.analysis import analyze
    from powergrasp.loading import load_grasp

    g = load_grasp("allegro_right_hand", ROOT / "contacts" / "allegro_power.yaml").grasp
    return g, analyze(g)


def bench_quality(Row, quick: bool = False) -> list:
    """The row "quality: max loads (hand + full), default directions" on the Allegro power grasp."""
    from powergrasp.quality import default_directions, max_loads, quality, torque_length

    g, a = allegro_power()
    U = default_directions()
    L = torque_length(g)
    w0 = np.asarray(g.load, float)
    D = U.copy()
    D[:, 3:] *= L
    mine = {}

    def ours():
        mine["hand"] = max_loads(g, U, a, length=L, base=w0)[0]
        mine["full"] = max_loads(g, U, a, length=L, base=w0, full=True)[0]

    args = (np.asarray(g.normals, float), np.asarray(g.f_min, float), np.asarray(g.f_max, float),
            np.asarray(g.mu, float), w0)
    cv_hand = CvxpyMaxLoad(np.asarray(a.E, float), np.asarray(a.G_KR, float), *args)
    cv_full = CvxpyMaxLoad(np.asarray(a.A, float), np.asarray(a.G_KR, float), *args)
    theirs_s = {}

    def theirs():
        theirs_s["hand"] = np.array([cv_hand.solve(d) for d in D])
        theirs_s["full"] = np.array([cv_full.solve(d) for d in D])

    T = interleave({"ours": ours, "theirs": theirs}, 3 if quick else 9, warmup=1)
    st = paired_ratio(T["ours"], T["theirs"])
    err = max(float(np.max(np.abs(mine[k] - theirs_s[k]) / np.maximum(1.0, np.abs(theirs_s[k]))))
              for k in ("hand", "full"))
    equal = err <= S_RTOL
    t0 = time.perf_counter()
    q = quality(g, a)
    t_all = time.perf_counter() - t0
    label = f"Allegro power (n={g.n}, m={g.m}, h={a.h})"
    note = (f"{len(U)} directions x 2 SOCPs; largest relative difference of s {err:.1e}; epsilon_hand "
            f"{q.epsilon_hand:.4g}, epsilon_full {q.epsilon_full:.4g}; whole `quality` (with the classic hulls) "
            f"{t_all:.2f} s")
    return [Row(label, "quality: max loads hand + full, default directions", T["ours"].median,
                "cvxpy + Clarabel (d a Parameter)", T["theirs"].median, None, None,
                [(f"≥ {TARGET:g}x at equal values", bool(st.median >= TARGET and equal))], note, st)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="3 interleaved rounds instead of 9")
    args = ap.parse_args(argv)
    from run import Row

    for r in bench_quality(Row, quick=args.quick):
        print(f"{r.problem}: {r.task}: ours {r.ours:.3f} s, theirs ({r.theirs_name}) {r.theirs:.3f} s; paired ratio "
              f"{r.stats.median:.2f}x ({r.stats.spread()}); targets {r.targets}; {r.note}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
