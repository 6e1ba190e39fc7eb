#!/usr/bin/env python
"""powergrasp benchmark: one table, every row measured in this process on the same problem.

Run from the repository root::

    python benchmarks/run.py              # full run (a few minutes on 2 cores)
    python benchmarks/run.py --quick      # fewer repeats, n <= 10, 1,000-load batch
    python benchmarks/run.py --markdown   # the table as Markdown (for the README)

Times are medians over repeats (``time.perf_counter`` around each call, after
warm-up calls). "ours" is powergrasp (``powergrasp.optimize.optimize``,
``powergrasp.cost.ForceCost``, ``powergrasp.analysis.analyze``); "theirs" is
the alternative named in the row, solving the same problem. Every final V is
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
from powergrasp.control import V_ROUNDOFF  # noqa: E402
from powergrasp.cost import ForceCost  # noqa: E402
from powergrasp.hand import Hand  # noqa: E402
from powergrasp.loading import build_grasp, load_grasp  # noqa: E402
from powergrasp.optimize import optimize  # noqa: E402
from powergrasp.spec import parse_spec, read_spec  # noqa: E402

from allegro import allegro_spec_text, allegro_urdf  # noqa: E402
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

    The operations of one step of :func:`powergrasp.control.simulate` (which has
    the step inline): gradient and Hessian (``ForceCost.derivatives``), Newton
    solve, and the step halved while V would grow or the step would leave the
    strictly feasible set. Returns the new y.
    """
    V, g, H = cost.derivatives(y, w)
    d = -np.linalg.solve(H, g)
    frac = 1.0
    for _ in range(41):
        y_new = y + frac * d
        if cost.value(y_new, w) <= V * (1.0 + V_ROUNDOFF):
            return y_new
        frac *= 0.5
    return y


def bench_simulate(label: str, grasp, a, opts) -> list[Row]:
    """Controller steps inside powergrasp.control.simulate (Newton law), amortised per step."""
    from powergrasp.control import simulate
    from powergrasp.scenario import Controller, LoadEvent, LoadHistory

    w = np.asarray(grasp.load, float)
    y_star = optimize(grasp, a, load=w).y
    steps = opts.sim_steps
    hist = LoadHistory(base=w, events=(LoadEvent("step", 0.02 * w, start=0.5 * steps * 0.001),))
    ctrl = Controller(method="newton", zeta=200.0, dt=0.001, duration=steps * 0.001, y0=y_star)
    H = simulate(grasp, a, history=hist, controller=ctrl)
    t = median_time(lambda: simulate(grasp, a, history=hist, controller=ctrl), 5, warmup=1) / steps
    lab = f"{label} (n={grasp.n}, m={grasp.m}, h={a.h})"
    return [Row(lab, f"controller step inside simulate(), amortised over {steps:,} steps", t,
                "(V: final | optimum for 1.02 w)", None, float(H.V[-1]), float(optimize(grasp, a, load=1.02 * w).V), [],
                "Newton law, zeta dt = 0.2, +2 % load step half-way; includes recording forces, margins, torques")]


# ----------------------------------------------------------------------------------------------- rows per problem
def bench_optimum(label: str, grasp, a, opts, *, cold_target: float | None = None, step_target: bool = False):
    """Cold optimum (vs Nelder-Mead, cvxpy+Clarabel, Clarabel direct) and one warm step on one grasp."""
    from scipy.optimize import minimize as sp_minimize

    rows = []
    w = np.asarray(grasp.load, float)
    pb = Problem.from_analysis(a)
    cost = ForceCost(grasp, a)
    label = f"{label} (n={grasp.n}, m={grasp.m}, h={a.h})"
    # A strictly feasible start, independent of powergrasp: the max-min-margin point (benchmarks/conic.py).
    y_start, s_start, _ = clarabel_max_margin(pb, w)
    assert s_start > 0 and np.isfinite(pb.V(y_start, w)), f"{label}: no strictly feasible start"
    rep = opts.repeats

    # 1. cold optimum from the given strictly feasible start vs Nelder-Mead from the same start
    sol = optimize(grasp, a, load=w, y0=y_start)
    t_ours = median_time(lambda: optimize(grasp, a, load=w, y0=y_start), rep)
    V_o = pb.V(sol.y, w)
    nm = {}

    def run_nm():
        nm["res"] = sp_minimize(lambda y: cost.value(y, w), y_start, method="Nelder-Mead")

    t_nm = median_time(run_nm, max(3, rep // 20), warmup=0, budget=opts.nm_budget)
    V_nm = pb.V(nm["res"].x, w)
    tg = []
    if cold_target is not None:
        tg.append((f"≤ {cold_target * 1e3:g} ms", t_ours <= cold_target))
    tg.append(("≥ 100x, V ≤", t_nm / t_ours >= 100 and v_ok(V_o, V_nm)))
    rows.append(
        Row(label, "optimum, cold (feasible y0 given)", t_ours, "scipy Nelder-Mead on V (same y0)", t_nm, V_o, V_nm, tg,
            f"ours {sol.iterations} Newton it.{'' if sol.converged else ' NOT converged'}; "
            f"NM {nm['res'].nfev} V evals{'' if nm['res'].success else ', stopped at its limit'}")
    )

    # 2. cold optimum with our phase 1 (no start given) vs cvxpy + Clarabel (problem built once, load a Parameter)
    sol2 = optimize(grasp, a, load=w)
    t_auto = median_time(lambda: optimize(grasp, a, load=w), rep)
    V_a = pb.V(sol2.y, w)
    cv = CvxpyMinV(pb)
    y_cv, st = cv.solve(w)  # first solve compiles; not timed
    t_cv = median_time(lambda: cv.solve(w), max(3, rep // 10), warmup=1, budget=opts.solver_budget)
    V_cv = pb.V(y_cv, w)
    rows.append(
        Row(label, "optimum, cold (phase 1 included)", t_auto, "cvxpy + Clarabel (same V)", t_cv, V_a, V_cv,
            ([(f"≤ {cold_target * 1e3:g} ms", t_auto <= cold_target)] if cold_target is not None else [])
            + [("≥ 10x, V ≤", t_cv / t_auto >= 10 and v_ok(V_a, V_cv))], f"cvxpy status {st}")
    )

    # 3. same, vs Clarabel called directly on the same V through its power cones (problem assembled per call)
    out = {}

    def run_cl():
        out["y"], out["st"] = clarabel_min_V(pb, w)

    t_cl = median_time(run_cl, max(3, rep // 10), warmup=1, budget=opts.solver_budget)
    V_cl = pb.V(out["y"], w)
    rows.append(
        Row(label, "optimum, cold (phase 1 included)", t_auto, "Clarabel direct (same V, power cones)", t_cl, V_a,
            V_cl, [], f"Clarabel status {out['st']}; V ≤: {'yes' if v_ok(V_a, V_cl) else 'NO'}")
    )

    # 4. one warm controller step after a 2 % load change, from the optimum for w
    w2 = 1.02 * w
    loads = [w2, w2 * (1 + 1e-13)]  # alternate two loads so that no per-load cache hides the load update
    y_star = sol.y
    k = [0]

    def step():
        k[0] ^= 1
        return newton_step(cost, y_star, loads[k[0]])

    y1 = newton_step(cost, y_star, w2)
    t_step = median_time(step, rep * 5, warmup=20)
    opt2 = optimize(grasp, a, load=w2, y0=y1)
    tg = [("≤ 50 µs", t_step <= 50e-6)] if step_target else []
    rows.append(
        Row(label, "one warm step after +2 % load", t_step, "(V: after 1 step | optimum)", None, pb.V(y1, w2),
            pb.V(opt2.y, w2), tg, "gradient + Hessian + Newton solve + line search")
    )
    return rows


def bench_batch(grasp, a, opts) -> list[Row]:
    """Optimum for many loads on one grasp, each warm-started from the previous optimum."""
    import time

    w = np.asarray(grasp.load, float)
    rng = np.random.default_rng(6)
    N = opts.batch
    W = w[None, :] * (1.0 + 0.2 * rng.uniform(-1, 1, size=(N, 6)))
    cost = ForceCost(grasp, a)
    pb = Problem.from_analysis(a)

    def run(count):
        y = None
        conv = 0
        Vs = []
        for k in range(count):
            yk = y if (y is not None and np.isfinite(cost.value(y, W[k]))) else None
            s = optimize(grasp, a, load=W[k], y0=yk)
            y = s.y
            conv += s.converged
            Vs.append(s.V)
        return conv, Vs

    run(min(50, N))  # warm-up
    t0 = time.perf_counter()
    conv, Vs = run(N)
    t_ours = (time.perf_counter() - t0) / N
    n_cv = min(N, opts.batch_cvxpy)
    cv = CvxpyMinV(pb)
    cv.solve(W[0])
    t0 = time.perf_counter()
    Vc = [pb.V(cv.solve(W[k])[0], W[k]) for k in range(n_cv)]
    t_cv = (time.perf_counter() - t0) / n_cv
    worse = sum(1 for k in range(n_cv) if not v_ok(Vs[k], Vc[k]))
    label = f"fig. 6 (n={grasp.n}, m={grasp.m}, h={a.h})"
    return [
        Row(label, f"batch: {N:,} loads (±20 %), warm-started", t_ours, f"cvxpy + Clarabel, first {n_cv:,} loads", t_cv,
            None, None, [("V ≤ on compared loads", worse == 0)],
            f"{1 / t_ours:,.0f} loads/s ours vs {1 / t_cv:,.0f} loads/s cvxpy; {conv:,}/{N:,} converged; "
            f"V worse on {worse}/{n_cv}")
    ]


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
    # Allegro power grasp: the hands helper's contacts file when present, else benchmarks/allegro.py.
    urdf = allegro_urdf()
    hand = Hand.from_urdf(urdf)
    yaml_path = ROOT / "contacts" / "allegro_power.yaml"
    if yaml_path.is_file():
        spec, src = read_spec(yaml_path), "contacts/allegro_power.yaml"
    else:
        spec, src = parse_spec(allegro_spec_text(hand), "benchmarks/allegro.py"), "benchmarks/allegro.py"
    ga = build_grasp(hand, spec).grasp
    aa = analyze(ga)
    t_an = median_time(lambda: analyze(ga), opts.repeats)
    t_full = median_time(lambda: analyze(build_grasp(hand, spec).grasp), opts.repeats)
    rows.append(
        Row(f"Allegro power (n={ga.n}, m={ga.m}, h={aa.h})", "analysis: D, K + analyze", t_full,
            targets=[("≤ 5 ms", t_full <= 5e-3)], note=f"analyze() alone {fmt_t(t_an)}; g={aa.g}; grasp from {src}")
    )
    # The optimum needs a load: use the benchmark's own Allegro power grasp (a bar's weight, feasible).
    spec_b = parse_spec(allegro_spec_text(hand), "benchmarks/allegro.py")
    g_b = build_grasp(hand, spec_b).grasp
    return rows, fig6, g_b


def bench_cli(opts) -> list[Row]:
    env = dict(os.environ)
    if (ROOT / "src" / "powergrasp").is_dir():
        env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), str(ROOT / "cli")] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    cmd = [sys.executable, "-m", "powergrasp_cli", "analyze", "urdf/fig6_two_fingers.urdf", "contacts/fig6.yaml"]

    def run():
        r = subprocess.run(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        if r.returncode != 0:
            raise RuntimeError(f"CLI failed: {r.stderr.decode()[:300]}")

    t = median_time(run, opts.cli_runs, warmup=1)
    t_py = median_time(lambda: subprocess.run([sys.executable, "-c", "pass"]), opts.cli_runs, warmup=1)
    return [Row("fig. 6", "`powergrasp analyze` process, end to end", t, targets=[("≤ 1.5 s", t <= 1.5)],
                note=f"new process each run; bare `python -c pass` {fmt_t(t_py)}")]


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
    for r in rows:
        t.add_row(*cells(r))
    console.print(t)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats, n <= 10, 1,000-load batch")
    ap.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    ap.add_argument("--sizes", default=None, help="comma-separated contact counts of the synthetic grasps")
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
    rows: list[Row] = []
    arows, fig6, allegro_bar = bench_analysis(opts)
    rows += arows
    a6 = analyze(fig6.grasp)
    rows += bench_optimum("fig. 6", fig6.grasp, a6, opts, cold_target=2e-3, step_target=True)
    rows += bench_simulate("fig. 6", fig6.grasp, a6, opts)
    rows += bench_optimum("Allegro bar", allegro_bar, analyze(allegro_bar), opts)
    for kind in ("full", "defective"):
        for n in sizes:
            sg = synthetic_grasp(n, kind)
            rows += bench_optimum(f"sphere {kind}", sg.grasp, sg.analysis, opts, step_target=n <= 10)
    rows += bench_batch(fig6.grasp, a6, opts)
    rows += bench_cli(opts)
    print_table(rows, info, args.markdown)
    missed = [f"{r.problem} / {r.task} / {t}" for r in rows for t, ok in r.targets if not ok]
    print(f"\ntargets: {sum(len(r.targets) for r in rows) - len(missed)} met, {len(missed)} NOT met")
    return 0


if __name__ == "__main__":
    sys.exit(main())
