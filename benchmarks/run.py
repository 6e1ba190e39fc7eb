#!/usr/bin/env python
"""powergrasp benchmark: one table, every row measured in this process on the same problem.

Run from the repository root::

    python benchmarks/run.py              # full run; its last line states how long it took
    python benchmarks/run.py --quick      # fewer rounds, n <= 10, 1,000-load batch
    python benchmarks/run.py --markdown   # the table as Markdown (the README's table is this output)

"ours" is powergrasp (``powergrasp.optimize.optimize``, ``powergrasp.control.controller_step``,
``powergrasp.analysis.analyze``), once per kernel backend (``[numba]``, ``[numpy]``: the pure-numpy
fallback); "theirs" is the alternative named in the row, solving the same problem. Every comparison is
interleaved (``benchmarks/timing.py:interleave``): in each round every method runs (ours a few calls back
to back), the order alternating between rounds, and both backends and the competitor share the rounds; the
ratio is taken per round (paired) and reported as its median with the interquartile range and the min-max
over the rounds, next to the medians of the back-to-back times. "first call" is the latency of one call on
a freshly built problem (new analysis / new cvxpy problem: caches cold). Each target is printed met / NOT met
from the paired median ratio (or the median time). Every final V is evaluated by one independent function
(``benchmarks/conic.py:Problem.V``). See the README section "Benchmark" for what each row means.
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
if (ROOT / "src" / "powergrasp").is_dir():  # run from a checkout: use it, installed or not
    sys.path.insert(0, str(ROOT / "cli"))
    sys.path.insert(0, str(ROOT / "src"))

import numpy as np  # noqa: E402

import powergrasp  # noqa: E402
from powergrasp.analysis import analyze  # noqa: E402
from powergrasp.backend import numba_available  # noqa: E402
from powergrasp.blas import blas_threads  # noqa: E402
from powergrasp.control import controller_step  # noqa: E402
from powergrasp.cost import ForceCost, cost_for  # noqa: E402
from powergrasp.loading import build_grasp, load_grasp  # noqa: E402
from powergrasp.optimize import optimize  # noqa: E402

from conic import CvxpyMinV, Problem, clarabel_max_margin, clarabel_min_V  # noqa: E402
from synthetic import synthetic_grasp, synthetic_hand  # noqa: E402
from timing import RatioStats, Timings, interleave, machine_info, median_time, paired_ratio, single_call  # noqa: E402

V_RTOL = 1e-7
"""'Equal or better V': V_ours <= V_theirs * (1 + V_RTOL) (solver tolerances are ~1e-8)."""


@dataclass
class Row:
    """One line of the table. Times in seconds; ``targets`` = [(text, met)].

    ``ours`` / ``theirs``: medians of the back-to-back calls; ``stats``: the paired per-round ratio theirs / ours
    (``inverse``: ours / theirs, for a row whose target is a time relative to a reference, shown as "ours = 2.1x
    theirs"); ``first_ours`` / ``first_theirs``: single-call latency on a freshly built problem.
    """

    problem: str
    task: str
    ours: float | None
    theirs_name: str = "-"
    theirs: float | None = None
    V_ours: float | None = None
    V_theirs: float | None = None
    targets: list = field(default_factory=list)
    note: str = ""
    stats: RatioStats | None = None
    first_ours: float | None = None
    first_theirs: float | None = None
    inverse: bool = False

    @property
    def ratio(self) -> float | None:
        """The paired median ratio (theirs / ours, or ours / theirs when ``inverse``)."""
        return None if self.stats is None else self.stats.median


def fmt_t(t: float | None) -> str:
    if t is None:
        return "-"
    if t < 1e-3:
        return f"{t * 1e6:.1f} µs"
    if t < 1.0:
        return f"{t * 1e3:.2f} ms"
    return f"{t:.2f} s"


def fmt_V(v: float | None) -> str:
    if v is None:
        return "-"
    return "inf" if not np.isfinite(v) else f"{v:.10g}"


def v_ok(v_ours, v_theirs) -> bool:
    return bool(np.isfinite(v_ours) and (not np.isfinite(v_theirs) or v_ours <= v_theirs * (1 + V_RTOL)))


# ----------------------------------------------------------------------------------------------- our controller step
def newton_step(cost: ForceCost, y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """One discrete Newton-law step (eq. 34) of the controller from y for load w, zeta dt = 1.

    The library's own step, :func:`powergrasp.control.controller_step` (the one
    :func:`powergrasp.control.simulate` runs): gradient and Hessian, Newton solve,
    and the step halved while V would grow or the step would leave the strictly
    feasible set. Returns the new y.
    """
    return controller_step(cost, y, w, method="newton", zeta=1.0, dt=1.0, max_reductions=40).y


def bench_simulate(label: str, grasp, a, opts, backend: str) -> list[Row]:
    """Controller steps inside powergrasp.control.simulate (Newton law), amortised per step."""
    from powergrasp.control import simulate
    from powergrasp.controller import Controller, LoadEvent, LoadHistory

    w = np.asarray(grasp.load, float)
    y_star = optimize(grasp, a, load=w).y
    steps = opts.sim_steps
    hist = LoadHistory(base=w, events=(LoadEvent("step", 0.02 * w, start=0.5 * steps * 0.001),))
    ctrl = Controller(method="newton", zeta=200.0, dt=0.001, duration=steps * 0.001, y0=y_star)
    H = simulate(grasp, a, history=hist, controller=ctrl, backend=backend)
    t = median_time(lambda: simulate(grasp, a, history=hist, controller=ctrl, backend=backend), 5, warmup=1) / steps
    lab = f"{label} (n={grasp.n}, m={grasp.m}, h={a.h})"
    return [Row(lab, f"[{backend}] controller step inside simulate(), amortised over {steps:,} steps", t,
                "(V: final | optimum for 1.02 w)", None, float(H.V[-1]), float(optimize(grasp, a, load=1.02 * w).V), [],
                "Newton law, zeta dt = 0.2, +2 % load step half-way; includes recording forces, margins, torques")]


# ----------------------------------------------------------------------------------------------- rows per problem
def _takes_warm() -> bool:
    """Whether optimize() has the ``warm`` option (start from the previous optimum of the same grasp)."""
    return "warm" in inspect.signature(optimize).parameters


def bench_optimum(label: str, grasp, a, opts, backends, *, cold_target: float | None = None,
                  step_target: bool = False, cvxpy_target: float = 10.0, warm_target: float | None = None):
    """Cold optimum (vs Nelder-Mead, cvxpy+Clarabel, Clarabel direct), warm re-solve (vs cvxpy) and one warm
    controller step on one grasp. Every comparison interleaves all backends and the competitor(s) per round."""
    from scipy.optimize import minimize as sp_minimize

    rows = []
    w = np.asarray(grasp.load, float)
    pb = Problem.from_analysis(a)
    label = f"{label} (n={grasp.n}, m={grasp.m}, h={a.h})"
    # A strictly feasible start, independent of powergrasp: the max-min-margin point (benchmarks/conic.py).
    y_start, s_start, _ = clarabel_max_margin(pb, w)
    assert s_start > 0 and np.isfinite(pb.V(y_start, w)), f"{label}: no strictly feasible start"
    inner = {f"ours[{be}]": opts.inner for be in backends}
    fresh = lambda: analyze(grasp)  # noqa: E731 - a new analysis: nothing cached for the first call

    # 1. cold optimum from the given strictly feasible start vs Nelder-Mead from the same start
    cost_np = ForceCost(grasp, a, backend="numpy")  # V for Nelder-Mead (numpy: what a user without numba has)
    nm = {}

    def run_nm():
        nm["res"] = sp_minimize(lambda y: cost_np.value(y, w), y_start, method="Nelder-Mead")

    meth = {f"ours[{be}]": (lambda be=be: optimize(grasp, a, load=w, y0=y_start, backend=be)) for be in backends}
    meth["theirs"] = run_nm
    T = interleave(meth, opts.nm_rounds, inner=inner, budget=opts.nm_budget)
    V_nm = pb.V(nm["res"].x, w)
    first_nm = single_call(lambda: None, lambda _: run_nm())
    cold_y0 = {}
    for be in backends:
        sol = optimize(grasp, a, load=w, y0=y_start, backend=be)
        V_o = pb.V(sol.y, w)
        st = paired_ratio(T[f"ours[{be}]"], T["theirs"])
        tg = []
        if cold_target is not None:
            tg.append((f"≤ {cold_target * 1e3:g} ms", T[f"ours[{be}]"].median <= cold_target))
        tg.append(("≥ 100x, V ≤", st.median >= 100 and v_ok(V_o, V_nm)))
        first = single_call(fresh, lambda aa, be=be: optimize(grasp, aa, load=w, y0=y_start, backend=be))
        cold_y0[be] = sol
        rows.append(Row(label, f"[{be}] optimum, cold (feasible y0 given)", T[f"ours[{be}]"].median,
                        "scipy Nelder-Mead on V (same y0)", T["theirs"].median, V_o, V_nm, tg,
                        f"ours {sol.iterations} Newton it.{'' if sol.converged else ' NOT converged'}; "
                        f"NM {nm['res'].nfev} V evals{'' if nm['res'].success else ', stopped at its limit'}",
                        st, first, first_nm))

    # 2./3. cold optimum with our phase 1 (no start given) vs cvxpy + Clarabel (problem built once, load a
    # Parameter) and vs Clarabel called directly (problem assembled per call)
    cv = CvxpyMinV(pb)
    y_cv, st_cv = cv.solve(w)  # first solve compiles; not timed here (see "first call")
    out = {}

    def run_cl():
        out["y"], out["st"] = clarabel_min_V(pb, w)

    meth = {f"ours[{be}]": (lambda be=be: optimize(grasp, a, load=w, backend=be)) for be in backends}
    meth["cvxpy"] = lambda: cv.solve(w)
    meth["clarabel"] = run_cl
    T = interleave(meth, opts.rounds, inner=inner, budget=opts.solver_budget)
    V_cv = pb.V(y_cv, w)
    V_cl = pb.V(out["y"], w)
    first_cv = single_call(lambda: CvxpyMinV(pb), lambda c: c.solve(w))
    first_cl = single_call(lambda: None, lambda _: clarabel_min_V(pb, w))
    for be in backends:
        sol2 = optimize(grasp, a, load=w, backend=be)
        V_a = pb.V(sol2.y, w)
        t_auto = T[f"ours[{be}]"]
        first = single_call(fresh, lambda aa, be=be: optimize(grasp, aa, load=w, backend=be))
        st = paired_ratio(t_auto, T["cvxpy"])
        rows.append(
            Row(label, f"[{be}] optimum, cold (phase 1 included)", t_auto.median, "cvxpy + Clarabel (same V)",
                T["cvxpy"].median, V_a, V_cv,
                ([(f"≤ {cold_target * 1e3:g} ms", t_auto.median <= cold_target)] if cold_target is not None else [])
                + [(f"≥ {cvxpy_target:g}x, V ≤", st.median >= cvxpy_target and v_ok(V_a, V_cv))],
                f"cvxpy status {st_cv}; ours {sol2.phase1} phase 1 (start margin {sol2.start_margin:.3g} x f_max) "
                f"+ {sol2.iterations} Newton it.; first call of cvxpy includes building (canonicalising) its problem",
                st, first, first_cv)
        )
        rows.append(
            Row(label, f"[{be}] optimum, cold (phase 1 included)", t_auto.median,
                "Clarabel direct (same V, power cones)", T["clarabel"].median, V_a, V_cl, [],
                f"Clarabel status {out['st']}; V ≤: {'yes' if v_ok(V_a, V_cl) else 'NO'}",
                paired_ratio(t_auto, T["clarabel"]), first, first_cl)
        )

    # 4. warm re-solve after a small load change: the loads alternate w, 1.02 w, each solve warm-started from
    # the previous optimum (optimize(..., warm=True), or y0 = the previous optimum), vs cvxpy re-solving
    w2 = 1.02 * w
    loads = (w, w2)
    warm_api = _takes_warm()

    def resolver(be, aa):
        state = {"k": 0, "y": optimize(grasp, aa, load=w, backend=be).y}

        def run():
            state["k"] ^= 1
            wk = loads[state["k"]]
            s = (optimize(grasp, aa, load=wk, warm=True, backend=be) if warm_api
                 else optimize(grasp, aa, load=wk, y0=state["y"], backend=be))
            state["y"] = s.y
            return s
        return run

    kc = {"k": 0}

    def cv_resolve():
        kc["k"] ^= 1
        return cv.solve(loads[kc["k"]])

    meth = {f"ours[{be}]": resolver(be, a) for be in backends}
    meth["theirs"] = cv_resolve
    T = interleave(meth, opts.rounds, inner={k: 2 * opts.inner for k in inner} | {"theirs": 2},
                   budget=opts.solver_budget)
    y_cv2, _ = cv.solve(w2)
    V_cv2 = pb.V(y_cv2, w2)

    def cv_first():
        c = CvxpyMinV(pb)
        c.solve(w)
        return c

    first_cv2 = single_call(cv_first, lambda c: c.solve(w2))
    for be in backends:
        run = resolver(be, a)
        s2 = run()  # from the optimum for w to w2
        st = paired_ratio(T[f"ours[{be}]"], T["theirs"])
        first = single_call(lambda be=be: resolver(be, fresh()), lambda r: r())
        tg = ([(f"≥ {warm_target:g}x, V ≤", st.median >= warm_target and v_ok(pb.V(s2.y, w2), V_cv2))]
              if warm_target is not None else [])
        rows.append(Row(label, f"[{be}] optimum, warm re-solve after ±2 % load", T[f"ours[{be}]"].median,
                        "cvxpy + Clarabel re-solve (same V)", T["theirs"].median, pb.V(s2.y, w2), V_cv2, tg,
                        f"loads alternate w, 1.02 w; ours {'optimize(warm=True)' if warm_api else 'y0 = previous optimum'}"
                        f", {s2.iterations} Newton it., start from {s2.start_from or 'y0'}; cvxpy problem reused",
                        st, first, first_cv2))

    # 5. one warm controller step after a 2 % load change, from the optimum for w (no competitor)
    for be in backends:
        cost = cost_for(grasp, a, backend=be)
        pair = [w2, w2 * (1 + 1e-13)]  # alternate two loads so that no per-load cache hides the load update
        y_star = cold_y0[be].y
        k = [0]

        def step(cost=cost, y_star=y_star, k=k, pair=pair):
            k[0] ^= 1
            return newton_step(cost, y_star, pair[k[0]])

        y1 = newton_step(cost, y_star, w2)
        t_step = median_time(step, opts.repeats * 5, warmup=20)
        first = single_call(lambda be=be: cost_for(grasp, fresh(), backend=be),
                            lambda c, y_star=y_star: newton_step(c, y_star, w2))
        opt2 = optimize(grasp, a, load=w2, y0=y1, backend=be)
        tg = [("≤ 50 µs", t_step <= 50e-6)] if step_target else []
        rows.append(
            Row(label, f"[{be}] one warm step after +2 % load", t_step, "(V: after 1 step | optimum)", None,
                pb.V(y1, w2), pb.V(opt2.y, w2), tg, "controller_step(): gradient + Hessian + Newton solve + line search",
                first_ours=first)
        )
    return rows


def bench_batch(grasp, a, opts, backends) -> list[Row]:
    """Optimum for many loads on one grasp, each warm-started from the previous optimum, per backend, vs cvxpy.

    Interleaved in rounds: each round, every backend solves its next chunk of loads and cvxpy its next (smaller)
    chunk; the ratio is paired per round on the time per load.
    """
    w = np.asarray(grasp.load, float)
    rng = np.random.default_rng(6)
    N = opts.batch
    W = w[None, :] * (1.0 + 0.2 * rng.uniform(-1, 1, size=(N, 6)))
    pb = Problem.from_analysis(a)
    n_cv = min(N, opts.batch_cvxpy)
    R = max(3, min(opts.rounds, n_cv))
    chunk, chunk_cv = N // R, n_cv // R
    cv = CvxpyMinV(pb)
    cv.solve(W[0])
    Vc: list[float] = []
    state = {be: {"y": None, "conv": 0, "roundoff": 0, "V": [], "k": 0} for be in backends}
    costs = {be: cost_for(grasp, a, backend=be) for be in backends}

    def ours(be):
        st, cost = state[be], costs[be]
        for _ in range(chunk):
            k = st["k"]
            y = st["y"]
            yk = y if (y is not None and np.isfinite(cost.value(y, W[k]))) else None
            s = optimize(grasp, a, load=W[k], y0=yk, backend=be)
            st["y"] = s.y
            st["conv"] += s.converged
            st["roundoff"] += s.message.startswith("converged to round-off")
            st["V"].append(s.V)
            st["k"] += 1

    def theirs():
        k0 = len(Vc)
        for k in range(k0, k0 + chunk_cv):
            Vc.append(pb.V(cv.solve(W[k])[0], W[k]))

    for be in backends:  # warm-up on other loads
        for k in range(min(50, N)):
            optimize(grasp, a, load=W[-1 - k], backend=be)
    meth = {f"ours[{be}]": (lambda be=be: ours(be)) for be in backends}
    meth["theirs"] = theirs
    T = interleave(meth, R, warmup=0)
    per_load = {k: Timings(tuple(t / (chunk_cv if k == "theirs" else chunk) for t in v.rounds),
                           tuple(t / (chunk_cv if k == "theirs" else chunk) for t in v.calls)) for k, v in T.items()}
    rows = []
    n_done = R * chunk
    for be in backends:
        st = state[be]
        worse = sum(1 for k in range(len(Vc)) if not v_ok(st["V"][k], Vc[k]))
        t_ours, t_cv = per_load[f"ours[{be}]"].median, per_load["theirs"].median
        label = f"fig. 6 (n={grasp.n}, m={grasp.m}, h={a.h})"
        rows.append(
            Row(label, f"[{be}] batch: {n_done:,} loads (±20 %), warm-started, time per load", t_ours,
                f"cvxpy + Clarabel, first {len(Vc):,} loads", t_cv, None, None, [("V ≤ on compared loads", worse == 0)],
                f"{1 / t_ours:,.0f} loads/s ours vs {1 / t_cv:,.0f} loads/s cvxpy; {st['conv']:,}/{n_done:,} converged "
                f"({st['roundoff']:,} of them to round-off); V worse on {worse}/{len(Vc)}; {R} rounds of "
                f"{chunk:,} | {chunk_cv} loads", paired_ratio(per_load[f"ours[{be}]"], per_load["theirs"]))
        )
    return rows


_ANALYSIS_BIG = """
import json, resource, sys, time
sys.path.insert(0, sys.argv[1])
from synthetic import synthetic_hand
from powergrasp.analysis import analyze
g = synthetic_hand(int(sys.argv[2]), joints=int(sys.argv[3]))
rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
a = analyze(g)
t = time.perf_counter() - t0
rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"t": t, "h": a.h, "g": a.g, "m": g.m, "peak_mb": rss1 / 1024, "before_mb": rss0 / 1024}))
"""


def bench_analysis(opts) -> list[Row]:
    rows = []
    fig6 = load_grasp(ROOT / "urdf" / "fig6_two_fingers.urdf", ROOT / "contacts" / "fig6.yaml")
    hand6 = fig6.hand
    spec6 = fig6.spec
    a6 = analyze(fig6.grasp)
    t_an = median_time(lambda: analyze(fig6.grasp), opts.repeats)
    t_full = median_time(lambda: analyze(build_grasp(hand6, spec6).grasp), opts.repeats)
    lab = f"fig. 6 (n={fig6.grasp.n}, m={fig6.grasp.m}, h={a6.h})"
    rows.append(Row(lab, "analysis: D, K + analyze", t_full, note=f"analyze() alone {fmt_t(t_an)}",
                    first_ours=single_call(lambda: None, lambda _: analyze(build_grasp(hand6, spec6).grasp))))
    # The bundled Allegro power grasp (12 contacts, the cylinder's weight): analysis here, optimum rows later.
    allegro = load_grasp("allegro_right_hand", ROOT / "contacts" / "allegro_power.yaml")
    hand, spec, ga = allegro.hand, allegro.spec, allegro.grasp
    aa = analyze(ga)
    t_an = median_time(lambda: analyze(ga), opts.repeats)
    t_full = median_time(lambda: analyze(build_grasp(hand, spec).grasp), opts.repeats)
    rows.append(
        Row(f"Allegro power (n={ga.n}, m={ga.m}, h={aa.h})", "analysis: D, K + analyze", t_full,
            targets=[("≤ 5 ms", t_full <= 5e-3)],
            note=f"analyze() alone {fmt_t(t_an)}; g={aa.g}; contacts/allegro_power.yaml",
            first_ours=single_call(lambda: None, lambda _: analyze(build_grasp(hand, spec).grasp)))
    )
    # The fully actuated sphere hand at n = 128 (m = 384): analyze() alone
    g128 = synthetic_hand(128)
    a128 = analyze(g128)
    t128 = median_time(lambda: analyze(g128), opts.repeats, warmup=1, budget=opts.analysis_budget)
    t128_dense = single_call(lambda: None, lambda _: analyze(g128, dense=True))  # the paper's dense route, once
    # E's columns are singular vectors (ordered by singular value): at h = 378 they need one symmetric eigenproblem
    # of that size, whatever the route; timed alone, in the same way, to show the floor it sets
    Cg = np.random.default_rng(0).normal(size=(a128.h, g128.m))
    Cg = Cg @ Cg.T
    with blas_threads(0):
        t_eigh = median_time(lambda: np.linalg.eigh(Cg), opts.repeats, warmup=1, budget=opts.analysis_budget)
    rows.append(Row(f"sphere full hand (n=128, m={g128.m}, h={a128.h})", "analysis: analyze", t128,
                    targets=[("≤ 20 ms", t128 <= 20e-3)],
                    note=f"benchmarks/synthetic.py synthetic_hand(128); dense route (dense=True) {fmt_t(t128_dense)} "
                         f"once; a bare {a128.h} x {a128.h} numpy.linalg.eigh (E's singular vectors need one) "
                         f"{fmt_t(t_eigh)}",
                    first_ours=single_call(lambda: synthetic_hand(128), analyze)))
    # 2,000 contacts, 16 joints, in a new process (peak memory; stopped after a time limit)
    n_big, m_big = 2000, 16
    lab = f"sphere, {m_big} joints (n={n_big:,}, m={m_big})"
    try:
        r = subprocess.run([sys.executable, "-c", _ANALYSIS_BIG, str(HERE), str(n_big), str(m_big)], cwd=ROOT,
                           env=dict(_env(), POWERGRASP_BACKEND="numpy"), capture_output=True, text=True,
                           timeout=opts.big_timeout)
        if r.returncode != 0:
            raise RuntimeError(r.stderr.strip().splitlines()[-1] if r.stderr.strip() else f"exit {r.returncode}")
        d = json.loads(r.stdout)
        rows.append(Row(f"sphere, {m_big} joints (n={n_big:,}, m={m_big}, h={d['h']})", "analysis: analyze", d["t"],
                        targets=[("≤ 2 s", d["t"] <= 2.0)],
                        note=f"one run in a new process; peak RSS {d['peak_mb']:,.0f} MB ({d['before_mb']:,.0f} MB "
                             f"before analyze); g={d['g']}; synthetic_hand({n_big}, joints={m_big})"))
    except subprocess.TimeoutExpired:
        rows.append(Row(lab, "analysis: analyze", None, targets=[("≤ 2 s", False)],
                        note=f"stopped after {opts.big_timeout:g} s"))
    except (RuntimeError, ValueError) as exc:
        rows.append(Row(lab, "analysis: analyze", None, targets=[("≤ 2 s", False)], note=f"failed: {exc}"))
    return rows, fig6, ga


def _env() -> dict:
    env = dict(os.environ)
    if (ROOT / "src" / "powergrasp").is_dir():
        env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), str(ROOT / "cli")]
                                            + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env.pop("POWERGRASP_BACKEND", None)
    return env


def _proc(cmd, env):
    """A callable running ``cmd`` in a new process (stdout discarded); RuntimeError if it fails."""
    def run():
        r = subprocess.run(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        if r.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed: {r.stderr.decode()[-300:]}")

    return run


def _process_time(cmd, env, runs) -> float:
    return median_time(_proc(cmd, env), runs, warmup=1)


_FIRST_CALL = """
import json, sys, time
t0 = time.perf_counter()
from powergrasp.loading import load_grasp
from powergrasp.optimize import optimize
g = load_grasp('urdf/fig6_two_fingers.urdf', 'contacts/fig6.yaml').grasp
t1 = time.perf_counter()
optimize(g)
t2 = time.perf_counter()
optimize(g)
t3 = time.perf_counter()


def later():
    ts = []
    for _ in range(20):
        t = time.perf_counter()
        optimize(g)
        ts.append(time.perf_counter() - t)
    return sorted(ts)[10]


out = {"import": t1 - t0, "first": t2 - t1, "second": t3 - t2, "later": later()}
wait = float(sys.argv[1])
if wait > 0:  # a background compilation may be running: wait for it, then time the calls again
    from powergrasp import backend
    ready = getattr(backend, "compiled_kernels_ready", None)
    out["ready_after"] = None
    if ready is not None:
        while not ready() and time.perf_counter() - t0 < wait:
            optimize(g)
            time.sleep(0.5)
        if ready():
            out["ready_after"] = time.perf_counter() - t0
            time.sleep(0.6)
            optimize(g)
            out["after_compile"] = later()
out["numba"] = "numba" in sys.modules
print(json.dumps(out), flush=True)
"""


def _first_call(env, wait: float = 0.0) -> dict:
    """Run _FIRST_CALL in a new process; its numbers and the process wall time (start to exit). With ``wait`` [s],
    the process also waits (at most that long) for a background compilation of the numba kernels and times the
    calls once the compiled kernels are ready."""
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", _FIRST_CALL, str(wait)], cwd=ROOT, env=env, capture_output=True,
                       text=True, check=True)
    d = json.loads(r.stdout.strip().splitlines()[-1])
    d["wall"] = time.perf_counter() - t0
    return d


def bench_cli(opts, backends) -> list[Row]:
    env = _env()
    base = [sys.executable, "-m", "powergrasp_cli"]
    files = ["urdf/fig6_two_fingers.urdf", "contacts/fig6.yaml"]
    # `powergrasp analyze` vs `python -c "import pinocchio"`, interleaved, the ratio paired per round; both with
    # Python's bytecode cached (as an installed package has it: pip compiles it), in a temporary folder outside the
    # checkout (PYTHONPYCACHEPREFIX), warmed by one run of each
    with tempfile.TemporaryDirectory() as pyc:
        env_pyc = {k: v for k, v in env.items() if k != "PYTHONDONTWRITEBYTECODE"}
        env_pyc["PYTHONPYCACHEPREFIX"] = pyc
        T = interleave({"analyze": _proc(base + ["analyze"] + files, env_pyc),
                        "pinocchio": _proc([sys.executable, "-c", "import pinocchio"], env_pyc)}, opts.cli_runs,
                       warmup=1)
    st = paired_ratio(T["pinocchio"], T["analyze"])
    t_py = median_time(lambda: subprocess.run([sys.executable, "-c", "pass"]), opts.cli_runs, warmup=1)
    rows = [Row("fig. 6", "`powergrasp analyze` process, end to end", T["analyze"].median,
                "`python -c \"import pinocchio\"`", T["pinocchio"].median, targets=[("≤ 1.6x theirs", st.median <= 1.6)],
                note=f"new process each run, ratio = ours / theirs per round; bytecode cached (PYTHONPYCACHEPREFIX, "
                     f"a temporary folder); imports no numba; bare `python -c pass` "
                     f"{fmt_t(t_py)}", stats=st, inverse=True)]
    # the first optimize() in a fresh environment: empty numba cache, POWERGRASP_BACKEND unset
    # (the process waits for a background compilation it started, so that none outlives the temporary cache)
    with tempfile.TemporaryDirectory() as d:
        fc = _first_call(dict(env, NUMBA_CACHE_DIR=d), wait=opts.compile_wait)
    if fc.get("ready_after") is not None:
        bg = (f"compiled kernels ready {fc['ready_after']:.1f} s after the start, then median call "
              f"{fmt_t(fc['after_compile'])}")
    elif "ready_after" in fc:
        bg = f"compiled kernels not ready after {opts.compile_wait:g} s"
    else:
        bg = "no background compilation"
    rows.append(Row("fig. 6", "first optimize() in a fresh environment (empty numba cache, POWERGRASP_BACKEND unset)",
                    fc["first"], targets=[("≤ 2 s", fc["first"] <= 2.0)],
                    note=f"second call {fmt_t(fc['second'])}, median of calls 3-22 {fmt_t(fc['later'])}; {bg}; "
                         f"import + load {fmt_t(fc['import'])}; numba imported: {'yes' if fc['numba'] else 'no'}"))
    for be in backends:
        e = dict(env, POWERGRASP_BACKEND=be)
        if be == "numba":
            with tempfile.TemporaryDirectory() as d:
                e["NUMBA_CACHE_DIR"] = d  # an empty on-disk cache: the first run compiles the kernels
                t0 = time.perf_counter()
                r = subprocess.run(base + ["optimize"] + files, cwd=ROOT, env=e, stdout=subprocess.DEVNULL)
                t_cold = time.perf_counter() - t0
                assert r.returncode == 0
                t_warm = _process_time(base + ["optimize"] + files, e, opts.cli_runs)
                first_warm = _first_call(e)
            rows.append(Row("fig. 6", "[numba] `powergrasp optimize` process, empty numba cache", t_cold,
                            targets=[("≤ 1.5 s", t_cold <= 1.5)],
                            note="one run; POWERGRASP_BACKEND=numba, NUMBA_CACHE_DIR a new folder"))
            rows.append(Row("fig. 6", "[numba] `powergrasp optimize` process, warm numba cache", t_warm,
                            targets=[("≤ 1.5 s", t_warm <= 1.5)], note="new process each run; kernels loaded from the cache"))
            rows.append(Row("fig. 6", "[numba] first optimize() call in a process, warm cache", first_warm["first"],
                            note=f"second call {fmt_t(first_warm['second'])}; import + load {fmt_t(first_warm['import'])}"))
        else:
            t_np = _process_time(base + ["optimize"] + files, e, opts.cli_runs)
            rows.append(Row("fig. 6", f"[{be}] `powergrasp optimize` process, end to end", t_np,
                            targets=[("≤ 1.5 s", t_np <= 1.5)], note="new process each run; numba not imported"))
    return rows


# ----------------------------------------------------------------------------------------------- output
COLUMNS = ("problem", "task", "ours", "theirs (method)", "theirs", "ratio (paired median)", "ratio spread (rounds)",
           "first call ours / theirs", "V ours", "V theirs", "target", "note")


def fmt_ratio(r: Row) -> str:
    if r.stats is None:
        return "-"
    return f"ours = {r.stats.median:,.2f}x theirs" if r.inverse else f"{r.stats.median:,.1f}x"


def fmt_spread(r: Row) -> str:
    if r.stats is None:
        return "-"
    return f"{r.stats.spread()} ({r.stats.n})"


def cells(r: Row) -> list[str]:
    tg = "; ".join(f"{t}: {'met' if ok else 'NOT met'}" for t, ok in r.targets) or "-"
    first = "-" if r.first_ours is None and r.first_theirs is None else f"{fmt_t(r.first_ours)} / {fmt_t(r.first_theirs)}"
    return [r.problem, r.task, fmt_t(r.ours), r.theirs_name, fmt_t(r.theirs), fmt_ratio(r), fmt_spread(r), first,
            fmt_V(r.V_ours), fmt_V(r.V_theirs), tg, r.note]


def print_table(rows: list[Row], info: dict, markdown: bool) -> None:
    where = "" if markdown else f" ({Path(powergrasp.__file__).parent})"  # the published table: the machine line only
    head = f"powergrasp {powergrasp.__version__}{where}; " + "; ".join(f"{k}: {v}" for k, v in info.items())
    if markdown:
        print(head + "\n")
        print("| " + " | ".join(COLUMNS) + " |")
        print("|" + "---|" * len(COLUMNS))
        for r in rows:
            print("| " + " | ".join(c.replace("|", "/") for c in cells(r)) + " |")
        return
    try:
        from rich.console import Console
        from rich.table import Table
    except ImportError:
        print(head)
        for r in rows:
            print(" | ".join(cells(r)))
        return
    console = Console(width=None if sys.stdout.isatty() else 300)
    console.print(head)
    t = Table(show_lines=False)
    for c in COLUMNS:
        t.add_column(c, overflow="fold")
    from rich.markup import escape

    for r in rows:
        t.add_row(*(escape(c) for c in cells(r)))
    console.print(t)


def summary(rows: list[Row], backends: list[str]) -> list[str]:
    """One line per backend (and the backend-independent rows): how many targets are met."""
    lines = []
    for be in [None] + backends:
        sel = [r for r in rows if (be is None and not r.task.startswith("[")) or (be and r.task.startswith(f"[{be}]"))]
        n_t = sum(len(r.targets) for r in sel)
        n_ok = sum(ok for r in sel for _, ok in r.targets)
        what = "backend-independent rows" if be is None else f"[{be}] rows"
        lines.append(f"targets, {what}: {n_ok} met, {n_t - n_ok} NOT met")
    return lines


def fmt_duration(seconds: float) -> str:
    m, s = divmod(int(round(seconds)), 60)
    return f"{m} min {s:02d} s" if m else f"{s} s"


def main(argv=None) -> int:
    t_start = time.perf_counter()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer rounds, n <= 10, 1,000-load batch")
    ap.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    ap.add_argument("--sizes", default=None, help="comma-separated contact counts of the synthetic grasps")
    ap.add_argument("--backends", default=None, help="comma-separated kernel backends (default: numba,numpy)")
    ap.add_argument("--no-datasets", action="store_true", help="skip the dataset rows (powergrasp batch, Dask)")
    args = ap.parse_args(argv)
    quick = args.quick
    opts = argparse.Namespace(
        repeats=30 if quick else 100,  # back-to-back calls of the rows without a competitor
        rounds=9 if quick else 31,  # interleaved rounds of a comparison with a conic solver
        inner=3 if quick else 5,  # our back-to-back calls per round
        nm_rounds=3 if quick else 7,  # rounds against Nelder-Mead (slow)
        nm_budget=0.5 if quick else 2.0,
        solver_budget=1.0 if quick else 4.0,
        analysis_budget=1.0 if quick else 3.0,
        big_timeout=30.0 if quick else 120.0,  # the 2,000-contact analysis
        batch=1_000 if quick else 10_000,
        batch_cvxpy=50 if quick else 200,
        cli_runs=5 if quick else 11,
        compile_wait=300.0,  # the fresh-environment row waits at most this long for the background compilation
        sim_steps=200 if quick else 1000,
    )
    sizes = [3, 4, 6, 10] if quick else [3, 4, 6, 10, 16, 32]
    if args.sizes:
        sizes = [int(s) for s in args.sizes.split(",")]
    info = machine_info()
    backends = ["numba", "numpy"] if numba_available() else ["numpy"]
    if args.backends:
        backends = [b.strip() for b in args.backends.split(",")]
    info["backends"] = ", ".join(backends) + ("" if numba_available() else " (numba not importable)")
    info["mode"] = "quick" if quick else "full"
    rows: list[Row] = []
    arows, fig6, allegro = bench_analysis(opts)
    rows += arows
    a6 = analyze(fig6.grasp)
    rows += bench_optimum("fig. 6", fig6.grasp, a6, opts, backends, cold_target=2e-3, step_target=True,
                          cvxpy_target=40.0, warm_target=100.0)
    for be in backends:
        rows += bench_simulate("fig. 6", fig6.grasp, a6, opts, be)
    rows += bench_optimum("Allegro power", allegro, analyze(allegro), opts, backends, cvxpy_target=30.0,
                          warm_target=100.0)
    for kind in ("full", "defective"):
        for n in sizes:
            sg = synthetic_grasp(n, kind)
            rows += bench_optimum(f"sphere {kind}", sg.grasp, sg.analysis, opts, backends, step_target=n <= 10)
    rows += bench_batch(fig6.grasp, a6, opts, backends)
    rows += bench_cli(opts, backends)
    from bench_quality import bench_quality  # the quality metrics (max loads over the default directions)

    rows += bench_quality(Row, quick)
    from bench_models import bench_models  # contact models: soft-finger against point contacts (issue 12)

    rows += bench_models(Row, quick, backends)
    if not args.no_datasets:
        from bench_batch import bench_batch as bench_datasets  # powergrasp batch: rows/s, workers, Dask

        rows += bench_datasets(Row, quick)
    print_table(rows, info, args.markdown)
    print()
    for line in summary(rows, backends):
        print(line + ("  " if args.markdown else ""))
    try:
        load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        load = "unknown"
    print(f"run time: {fmt_duration(time.perf_counter() - t_start)} (measured, {info['mode']} run); "
          f"load average at the end: {load}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
