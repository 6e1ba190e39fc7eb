#!/usr/bin/env python
"""powergrasp benchmark: one table, every row measured in this process on the same problem.

Run from the repository root::

    python benchmarks/run.py              # full run (a few minutes on 2 cores)
    python benchmarks/run.py --quick      # fewer repeats, n <= 10, 1,000-load batch
    python benchmarks/run.py --markdown   # the table as Markdown (for the README)

Times are medians over repeats (``time.perf_counter`` around each call, after
warm-up calls). "ours" is powergrasp (``powergrasp.optimize.optimize``,
``powergrasp.control.controller_step``, ``powergrasp.analysis.analyze``), once per
kernel backend (``[numba]``, ``[numpy]``: the pure-numpy fallback); "theirs" is
the alternative named in the row, solving the same problem (measured once). Every final V is
evaluated by one independent function (``benchmarks/conic.py:Problem.V``).
See the README section "Benchmark" for what each row means.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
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
from powergrasp.control import controller_step  # noqa: E402
from powergrasp.cost import ForceCost, cost_for  # noqa: E402
from powergrasp.loading import build_grasp, load_grasp  # noqa: E402
from powergrasp.optimize import optimize  # noqa: E402

from conic import CvxpyMinV, Problem, clarabel_max_margin, clarabel_min_V  # noqa: E402
from synthetic import synthetic_grasp  # noqa: E402
from timing import machine_info, median_time  # noqa: E402

V_RTOL = 1e-7
"""'Equal or better V': V_ours <= V_theirs * (1 + V_RTOL) (solver tolerances are ~1e-8)."""


@dataclass
class Row:
    """One line of the table. Times in seconds; ``targets`` = [(text, met)]."""

    problem: str
    task: str
    ours: float | None
    theirs_name: str = "-"
    theirs: float | None = None
    V_ours: float | None = None
    V_theirs: float | None = None
    targets: list = field(default_factory=list)
    note: str = ""

    @property
    def ratio(self) -> float | None:
        if self.ours and self.theirs:
            return self.theirs / self.ours
        return None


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
def bench_optimum(label: str, grasp, a, opts, backends, *, cold_target: float | None = None,
                  step_target: bool = False):
    """Cold optimum (vs Nelder-Mead, cvxpy+Clarabel, Clarabel direct) and one warm step on one grasp, per backend."""
    from scipy.optimize import minimize as sp_minimize

    rows = []
    w = np.asarray(grasp.load, float)
    pb = Problem.from_analysis(a)
    label = f"{label} (n={grasp.n}, m={grasp.m}, h={a.h})"
    # A strictly feasible start, independent of powergrasp: the max-min-margin point (benchmarks/conic.py).
    y_start, s_start, _ = clarabel_max_margin(pb, w)
    assert s_start > 0 and np.isfinite(pb.V(y_start, w)), f"{label}: no strictly feasible start"
    rep = opts.repeats

    # the competitors, once: Nelder-Mead on V from the same start, cvxpy + Clarabel, Clarabel direct
    cost_np = ForceCost(grasp, a, backend="numpy")  # V for Nelder-Mead (numpy: what a user without numba has)
    nm = {}

    def run_nm():
        nm["res"] = sp_minimize(lambda y: cost_np.value(y, w), y_start, method="Nelder-Mead")

    t_nm = median_time(run_nm, max(3, rep // 20), warmup=0, budget=opts.nm_budget)
    V_nm = pb.V(nm["res"].x, w)
    cv = CvxpyMinV(pb)
    y_cv, st_cv = cv.solve(w)  # first solve compiles; not timed
    t_cv = median_time(lambda: cv.solve(w), max(3, rep // 10), warmup=1, budget=opts.solver_budget)
    V_cv = pb.V(y_cv, w)
    out = {}

    def run_cl():
        out["y"], out["st"] = clarabel_min_V(pb, w)

    t_cl = median_time(run_cl, max(3, rep // 10), warmup=1, budget=opts.solver_budget)
    V_cl = pb.V(out["y"], w)

    for be in backends:
        tag = f"[{be}] "
        # 1. cold optimum from the given strictly feasible start vs Nelder-Mead from the same start
        sol = optimize(grasp, a, load=w, y0=y_start, backend=be)
        t_ours = median_time(lambda: optimize(grasp, a, load=w, y0=y_start, backend=be), rep)
        V_o = pb.V(sol.y, w)
        tg = []
        if cold_target is not None:
            tg.append((f"≤ {cold_target * 1e3:g} ms", t_ours <= cold_target))
        tg.append(("≥ 100x, V ≤", t_nm / t_ours >= 100 and v_ok(V_o, V_nm)))
        rows.append(
            Row(label, tag + "optimum, cold (feasible y0 given)", t_ours, "scipy Nelder-Mead on V (same y0)", t_nm,
                V_o, V_nm, tg,
                f"ours {sol.iterations} Newton it.{'' if sol.converged else ' NOT converged'}; "
                f"NM {nm['res'].nfev} V evals{'' if nm['res'].success else ', stopped at its limit'}")
        )

        # 2. cold optimum with our phase 1 (no start given) vs cvxpy + Clarabel (problem built once, load a Parameter)
        sol2 = optimize(grasp, a, load=w, backend=be)
        t_auto = median_time(lambda: optimize(grasp, a, load=w, backend=be), rep)
        V_a = pb.V(sol2.y, w)
        rows.append(
            Row(label, tag + "optimum, cold (phase 1 included)", t_auto, "cvxpy + Clarabel (same V)", t_cv, V_a, V_cv,
                ([(f"≤ {cold_target * 1e3:g} ms", t_auto <= cold_target)] if cold_target is not None else [])
                + [("≥ 10x, V ≤", t_cv / t_auto >= 10 and v_ok(V_a, V_cv))],
                f"cvxpy status {st_cv}; ours {sol2.phase1} phase 1 (start margin {sol2.start_margin:.3g} x f_max) "
                f"+ {sol2.iterations} Newton it.")
        )

        # 3. same, vs Clarabel called directly on the same V through its power cones (problem assembled per call)
        rows.append(
            Row(label, tag + "optimum, cold (phase 1 included)", t_auto, "Clarabel direct (same V, power cones)", t_cl,
                V_a, V_cl, [], f"Clarabel status {out['st']}; V ≤: {'yes' if v_ok(V_a, V_cl) else 'NO'}")
        )

        # 4. one warm controller step after a 2 % load change, from the optimum for w
        cost = cost_for(grasp, a, backend=be)
        w2 = 1.02 * w
        loads = [w2, w2 * (1 + 1e-13)]  # alternate two loads so that no per-load cache hides the load update
        y_star = sol.y
        k = [0]

        def step():
            k[0] ^= 1
            return newton_step(cost, y_star, loads[k[0]])

        y1 = newton_step(cost, y_star, w2)
        t_step = median_time(step, rep * 5, warmup=20)
        opt2 = optimize(grasp, a, load=w2, y0=y1, backend=be)
        tg = [("≤ 50 µs", t_step <= 50e-6)] if step_target else []
        rows.append(
            Row(label, tag + "one warm step after +2 % load", t_step, "(V: after 1 step | optimum)", None, pb.V(y1, w2),
                pb.V(opt2.y, w2), tg, "controller_step(): gradient + Hessian + Newton solve + line search")
        )
    return rows


def bench_batch(grasp, a, opts, backends) -> list[Row]:
    """Optimum for many loads on one grasp, each warm-started from the previous optimum, per backend."""
    import time

    w = np.asarray(grasp.load, float)
    rng = np.random.default_rng(6)
    N = opts.batch
    W = w[None, :] * (1.0 + 0.2 * rng.uniform(-1, 1, size=(N, 6)))
    pb = Problem.from_analysis(a)
    n_cv = min(N, opts.batch_cvxpy)
    cv = CvxpyMinV(pb)
    cv.solve(W[0])
    t0 = time.perf_counter()
    Vc = [pb.V(cv.solve(W[k])[0], W[k]) for k in range(n_cv)]
    t_cv = (time.perf_counter() - t0) / n_cv
    rows = []
    for be in backends:
        cost = cost_for(grasp, a, backend=be)

        def run(count):
            y = None
            conv = roundoff = 0
            Vs = []
            for k in range(count):
                yk = y if (y is not None and np.isfinite(cost.value(y, W[k]))) else None
                s = optimize(grasp, a, load=W[k], y0=yk, backend=be)
                y = s.y
                conv += s.converged
                roundoff += s.message.startswith("converged to round-off")
                Vs.append(s.V)
            return conv, roundoff, Vs

        run(min(50, N))  # warm-up
        t0 = time.perf_counter()
        conv, roundoff, Vs = run(N)
        t_ours = (time.perf_counter() - t0) / N
        worse = sum(1 for k in range(n_cv) if not v_ok(Vs[k], Vc[k]))
        label = f"fig. 6 (n={grasp.n}, m={grasp.m}, h={a.h})"
        rows.append(
            Row(label, f"[{be}] batch: {N:,} loads (±20 %), warm-started", t_ours,
                f"cvxpy + Clarabel, first {n_cv:,} loads", t_cv, None, None, [("V ≤ on compared loads", worse == 0)],
                f"{1 / t_ours:,.0f} loads/s ours vs {1 / t_cv:,.0f} loads/s cvxpy; {conv:,}/{N:,} converged "
                f"({roundoff:,} of them to round-off); V worse on {worse}/{n_cv}")
        )
    return rows


def bench_analysis(opts) -> list[Row]:
    rows = []
    fig6 = load_grasp(ROOT / "urdf" / "fig6_two_fingers.urdf", ROOT / "contacts" / "fig6.yaml")
    hand6 = fig6.hand
    spec6 = fig6.spec
    a6 = analyze(fig6.grasp)
    t_an = median_time(lambda: analyze(fig6.grasp), opts.repeats)
    t_full = median_time(lambda: analyze(build_grasp(hand6, spec6).grasp), opts.repeats)
    lab = f"fig. 6 (n={fig6.grasp.n}, m={fig6.grasp.m}, h={a6.h})"
    rows.append(Row(lab, "analysis: D, K + analyze", t_full, note=f"analyze() alone {fmt_t(t_an)}"))
    # The bundled Allegro power grasp (12 contacts, the cylinder's weight): analysis here, optimum rows later.
    allegro = load_grasp("allegro_right_hand", ROOT / "contacts" / "allegro_power.yaml")
    hand, spec, ga = allegro.hand, allegro.spec, allegro.grasp
    aa = analyze(ga)
    t_an = median_time(lambda: analyze(ga), opts.repeats)
    t_full = median_time(lambda: analyze(build_grasp(hand, spec).grasp), opts.repeats)
    rows.append(
        Row(f"Allegro power (n={ga.n}, m={ga.m}, h={aa.h})", "analysis: D, K + analyze", t_full,
            targets=[("≤ 5 ms", t_full <= 5e-3)],
            note=f"analyze() alone {fmt_t(t_an)}; g={aa.g}; contacts/allegro_power.yaml")
    )
    return rows, fig6, ga


def _env() -> dict:
    env = dict(os.environ)
    if (ROOT / "src" / "powergrasp").is_dir():
        env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), str(ROOT / "cli")] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env.pop("POWERGRASP_BACKEND", None)
    return env


def _process_time(cmd, env, runs) -> float:
    def run():
        r = subprocess.run(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        if r.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed: {r.stderr.decode()[-300:]}")

    return median_time(run, runs, warmup=1)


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
print(json.dumps({"import": t1 - t0, "first": t2 - t1, "second": t3 - t2, "numba": "numba" in sys.modules}))
"""


def bench_cli(opts, backends) -> list[Row]:
    import json
    import tempfile

    env = _env()
    base = [sys.executable, "-m", "powergrasp_cli"]
    files = ["urdf/fig6_two_fingers.urdf", "contacts/fig6.yaml"]
    t = _process_time(base + ["analyze"] + files, env, opts.cli_runs)
    t_py = median_time(lambda: subprocess.run([sys.executable, "-c", "pass"]), opts.cli_runs, warmup=1)
    rows = [Row("fig. 6", "`powergrasp analyze` process, end to end", t, targets=[("≤ 1.5 s", t <= 1.5)],
                note=f"new process each run; imports no numba; bare `python -c pass` {fmt_t(t_py)}")]
    for be in backends:
        e = dict(env, POWERGRASP_BACKEND=be)
        if be == "numba":
            with tempfile.TemporaryDirectory() as d:
                e["NUMBA_CACHE_DIR"] = d  # an empty on-disk cache: the first run compiles the kernels
                t0 = __import__("time").perf_counter()
                r = subprocess.run(base + ["optimize"] + files, cwd=ROOT, env=e, stdout=subprocess.DEVNULL)
                t_cold = __import__("time").perf_counter() - t0
                assert r.returncode == 0
                first_cold = json.loads(subprocess.run([sys.executable, "-c", _FIRST_CALL], cwd=ROOT, env=dict(
                    e, NUMBA_CACHE_DIR=d + "/fresh"), capture_output=True, text=True, check=True).stdout)
                t_warm = _process_time(base + ["optimize"] + files, e, opts.cli_runs)
                first_warm = json.loads(subprocess.run([sys.executable, "-c", _FIRST_CALL], cwd=ROOT, env=e,
                                                       capture_output=True, text=True, check=True).stdout)
            rows.append(Row("fig. 6", "[numba] `powergrasp optimize` process, empty numba cache (compiles)", t_cold,
                            targets=[("≤ 1.5 s", t_cold <= 1.5)],
                            note="one run; the kernels are compiled and written to the on-disk cache"))
            rows.append(Row("fig. 6", "[numba] `powergrasp optimize` process, warm numba cache", t_warm,
                            targets=[("≤ 1.5 s", t_warm <= 1.5)], note="new process each run; kernels loaded from the cache"))
            rows.append(Row("fig. 6", "[numba] first optimize() call in a process, empty cache (JIT)", first_cold["first"],
                            note=f"second call {fmt_t(first_cold['second'])}; import + load {fmt_t(first_cold['import'])}"))
            rows.append(Row("fig. 6", "[numba] first optimize() call in a process, warm cache", first_warm["first"],
                            note=f"second call {fmt_t(first_warm['second'])}; import + load {fmt_t(first_warm['import'])}"))
        else:
            t_np = _process_time(base + ["optimize"] + files, e, opts.cli_runs)
            rows.append(Row("fig. 6", f"[{be}] `powergrasp optimize` process, end to end", t_np,
                            targets=[("≤ 1.5 s", t_np <= 1.5)], note="new process each run; numba not imported"))
    return rows


# ----------------------------------------------------------------------------------------------- output
COLUMNS = ("problem", "task", "ours", "theirs (method)", "theirs", "ratio", "V ours", "V theirs", "target", "note")


def cells(r: Row) -> list[str]:
    ratio = r.ratio
    tg = "; ".join(f"{t}: {'met' if ok else 'NOT met'}" for t, ok in r.targets) or "-"
    return [r.problem, r.task, fmt_t(r.ours), r.theirs_name, fmt_t(r.theirs),
            "-" if ratio is None else f"{ratio:,.1f}x", fmt_V(r.V_ours), fmt_V(r.V_theirs), tg, r.note]


def print_table(rows: list[Row], info: dict, markdown: bool) -> None:
    head = (f"powergrasp {powergrasp.__version__} ({Path(powergrasp.__file__).parent}); "
            + "; ".join(f"{k}: {v}" for k, v in info.items()))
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
    console = Console(width=None if sys.stdout.isatty() else 250)
    console.print(head)
    t = Table(show_lines=False)
    for c in COLUMNS:
        t.add_column(c, overflow="fold")
    from rich.markup import escape

    for r in rows:
        t.add_row(*(escape(c) for c in cells(r)))
    console.print(t)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats, n <= 10, 1,000-load batch")
    ap.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    ap.add_argument("--sizes", default=None, help="comma-separated contact counts of the synthetic grasps")
    ap.add_argument("--backends", default=None, help="comma-separated kernel backends (default: numba,numpy)")
    args = ap.parse_args(argv)
    opts = argparse.Namespace(
        repeats=30 if args.quick else 100,
        nm_budget=0.5 if args.quick else 2.0,
        solver_budget=0.5 if args.quick else 2.0,
        batch=1_000 if args.quick else 10_000,
        batch_cvxpy=50 if args.quick else 200,
        cli_runs=3 if args.quick else 5,
        sim_steps=200 if args.quick else 1000,
    )
    sizes = [3, 4, 6, 10] if args.quick else [3, 4, 6, 10, 16, 32]
    if args.sizes:
        sizes = [int(s) for s in args.sizes.split(",")]
    info = machine_info()
    backends = ["numba", "numpy"] if numba_available() else ["numpy"]
    if args.backends:
        backends = [b.strip() for b in args.backends.split(",")]
    info["backends"] = ", ".join(backends) + ("" if numba_available() else " (numba not importable)")
    rows: list[Row] = []
    arows, fig6, allegro = bench_analysis(opts)
    rows += arows
    a6 = analyze(fig6.grasp)
    rows += bench_optimum("fig. 6", fig6.grasp, a6, opts, backends, cold_target=2e-3, step_target=True)
    for be in backends:
        rows += bench_simulate("fig. 6", fig6.grasp, a6, opts, be)
    rows += bench_optimum("Allegro power", allegro, analyze(allegro), opts, backends)
    for kind in ("full", "defective"):
        for n in sizes:
            sg = synthetic_grasp(n, kind)
            rows += bench_optimum(f"sphere {kind}", sg.grasp, sg.analysis, opts, backends, step_target=n <= 10)
    rows += bench_batch(fig6.grasp, a6, opts, backends)
    rows += bench_cli(opts, backends)
    print_table(rows, info, args.markdown)
    print()
    for be in [None] + backends:
        sel = [r for r in rows if (be is None and not r.task.startswith("[")) or (be and r.task.startswith(f"[{be}]"))]
        n_t = sum(len(r.targets) for r in sel)
        n_ok = sum(ok for r in sel for _, ok in r.targets)
        what = "backend-independent rows" if be is None else f"[{be}] rows"
        print(f"targets, {what}: {n_ok} met, {n_t - n_ok} NOT met")
    return 0


if __name__ == "__main__":
    sys.exit(main())
