"""``powergrasp simulate``: the grasp-force controller of Section 5 under a load history (figs. 4, 5, 7)."""

from __future__ import annotations

import csv
import dataclasses
import sys
from typing import List, Optional

import numpy as np
import typer

from powergrasp.analysis import analyze
from powergrasp.control import History, simulate
from powergrasp.controller import COMPENSATIONS, MAX_STEPS, METHODS
from powergrasp.cost import CONSTRAINTS
from powergrasp.errors import InfeasibleError, InputError
from powergrasp.optimize import optimize
from powergrasp.scenario import scenario_from_spec, scenario_warnings

from ..common import HAND_HELP, check_outputs, err, fmt_vec, load, note, out, print_json, require, timed, warn_all
from ._args import QUIET, VERBOSE, finite, parse_vector, parse_weights


def register(app: typer.Typer) -> None:
    app.command("simulate")(simulate_cmd)


def simulate_cmd(
    hand: str = typer.Argument(..., help=HAND_HELP),
    contacts: str = typer.Argument(..., help="Contacts YAML file (load, history:, controller:; '-': stdin)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
    csv_file: str = typer.Option(None, "--csv", help="Write the histories to this CSV file."),
    plot_file: str = typer.Option(None, "--plot", help="Write plots (torques, y, V, smallest margin) to this PNG."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Allow --csv/--plot to replace existing files."),
    method: str = typer.Option(None, "--method", help="newton or gradient (overrides controller.method)."),
    zeta: float = typer.Option(None, "--zeta", callback=finite, help="Gain zeta, in 1/s (overrides controller.zeta)."),
    dt: float = typer.Option(None, "--dt", callback=finite, help="Time step, in s."),
    duration: float = typer.Option(None, "--duration", callback=finite, help="Simulated time, in s."),
    y0: Optional[List[str]] = typer.Option(
        None, "--y0", help="Start y0 (h comma-separated values, or 'auto'); repeat for several runs in one plot."
    ),
    compensation: str = typer.Option(None, "--compensation", help="servo (hybrid, fig. 3) or measured (fig. 2)."),
    delay: float = typer.Option(
        None, "--delay", callback=finite,
        help="Sensor delay of the measured load, in s (implies measured)."
    ),
    weights: str = typer.Option(None, "--weights", help="Weights of max_force,min_normal,friction[,torque]."),
    max_steps: int = typer.Option(
        MAX_STEPS, "--max-steps", help="The most time steps (duration / dt) a run may have; raise it for long, fine runs."
    ),
    quiet: bool = QUIET,
    verbose: bool = VERBOSE,
) -> None:
    """Simulate the grasp-force controller (quasi-static, discrete time) under the file's load history."""
    check_outputs([(csv_file, "--csv", None), (plot_file, "--plot", ".png")], overwrite)
    if plot_file is not None:
        require("matplotlib", "--plot")
    loaded = load(hand, contacts)
    grasp = loaded.grasp
    a = analyze(grasp)
    if max_steps < 1:
        raise InputError(f"must be at least 1, got {max_steps}", field="--max-steps")
    hist, ctrl = scenario_from_spec(loaded.spec, a.h, max_steps=max_steps)
    changes: dict = {}
    if method is not None:
        if method not in METHODS:
            raise InputError(f"must be newton or gradient, got {method!r}", field="--method")
        changes["method"] = method
    for name, val in (("zeta", zeta), ("dt", dt), ("duration", duration)):
        if val is not None:
            if not val > 0:
                raise InputError(f"must be > 0, got {val:g}", field=f"--{name}")
            changes[name] = val
    if compensation is not None:
        if compensation not in COMPENSATIONS:
            raise InputError(f"must be servo or measured, got {compensation!r}", field="--compensation")
        changes["compensation"] = compensation
    if delay is not None:
        if not delay >= 0:
            raise InputError(f"must be >= 0, got {delay:g}", field="--delay")
        changes["delay"] = delay
        if compensation is None:
            changes["compensation"] = "measured"
    if changes.get("compensation") == "servo" and (changes.get("delay") or 0) > 0:
        raise InputError("a sensor delay needs --compensation measured", field="--delay")
    if weights is not None:
        changes["weights"] = parse_weights(weights)
    try:
        ctrl = dataclasses.replace(ctrl, **changes)
    except InputError as exc:  # e.g. the step cap, with --dt / --duration
        name = (exc.field or "").removeprefix("controller.")
        if name == "dt" and dt is None:
            name = "duration"
        raise InputError(exc.message, field=f"--{name}" if name in changes else exc.field, hint=exc.hint) from None
    warn_all(scenario_warnings(hist, ctrl, contacts))
    if ctrl.compensation == "servo" and ctrl.delay > 0:
        ctrl = dataclasses.replace(ctrl, delay=0.0)
    if ctrl.dt > ctrl.duration:
        raise InputError("the time step exceeds the duration", field="--dt")
    starts = [ctrl.y0] if not y0 else [None if s.strip() == "auto" else np.array(parse_vector(s, "--y0", a.h)) for s in y0]

    runs: list[History] = []
    for s in starts:
        c = dataclasses.replace(ctrl, y0=s)
        try:
            note(f"controller: {c.method}, zeta = {c.zeta:g} 1/s, dt = {c.dt:g} s, duration = {c.duration:g} s,"
                 f" {c.steps} steps; rank decisions relative {a.tol:g}")
            with timed("simulation"):
                runs.append(_run(grasp, a, hist, c))
        except InputError as exc:
            if exc.field == "controller.y0" and y0:
                raise InputError(exc.message, field="--y0", hint=exc.hint) from None
            raise
    # what the delay does: the same run with servo compensation (no delay)
    reference = None
    if ctrl.compensation == "measured" and ctrl.delay > 0:
        reference = _run(grasp, a, hist, dataclasses.replace(ctrl, compensation="servo", delay=0.0, y0=starts[0]))
    final_w = runs[0].loads[-1]
    try:
        opt = optimize(grasp, a, load=final_w, weights=ctrl.weights)
    except InfeasibleError:
        opt = None

    if csv_file is not None:
        write_csv(csv_file, runs, grasp, overwrite=overwrite)
    if plot_file is not None:
        write_plot(plot_file, runs, grasp, opt, reference, overwrite=overwrite)
    if json_out:
        print_json(to_json(runs, a, opt, reference))
    else:
        render(runs, grasp, a, opt, reference)
    if csv_file is not None:
        err.print(f"powergrasp: wrote {csv_file}")
    if plot_file is not None:
        err.print(f"powergrasp: wrote {plot_file}")
    stopped = [h for h in runs if h.stopped]
    if stopped:  # the histories up to the stop were written; the exit code says the load became unresistible
        raise InfeasibleError(stopped[0].message, file=contacts, field="history")


def _run(grasp, a, hist, ctrl) -> History:
    if not sys.stderr.isatty():
        return simulate(grasp, a, history=hist, controller=ctrl)
    from rich.progress import Progress

    with Progress(console=err, transient=True) as bar:
        task = bar.add_task("simulating", total=ctrl.steps)
        return simulate(grasp, a, history=hist, controller=ctrl, progress=lambda k, n: bar.update(task, completed=k))


def to_json(runs, a, opt, reference) -> dict:
    """JSON: the run (or ``runs``), the optimum for the final load, the delay comparison."""
    out_d: dict = {"g": a.g, "q": a.q, "h": a.h}
    ctrl = runs[0].controller
    out_d["controller"] = {
        "method": ctrl.method, "zeta": ctrl.zeta, "dt": ctrl.dt, "duration": ctrl.duration,
        "compensation": ctrl.compensation, "delay": ctrl.delay,
    }
    dicts = []
    for h in runs:
        d = h.to_dict()
        d["y0"] = h.y[0]
        dicts.append(d)
    if len(dicts) == 1:
        out_d.update(dicts[0])
    else:
        out_d["runs"] = dicts
    if runs[0].limited_joints:
        lims = runs[0].torque_limits
        out_d["torque_limits"] = {j: float(v) for j, v in zip(runs[0].limited_joints, lims)}
    if opt is not None:
        out_d["optimum_final_load"] = {"y": opt.y, "V": opt.V, "torques": dict(zip(runs[0].joint_names, opt.torques))}
    if reference is not None:
        out_d["delay_effect"] = {
            "delay": ctrl.delay,
            "worst_min_margin_measured": float(runs[0].min_margin.min()),
            "worst_min_margin_servo": float(reference.min_margin.min()),
        }
    return out_d


def render(runs, grasp, a, opt, reference) -> None:
    ctrl = runs[0].controller
    out.print(
        f"Controller: {ctrl.method} law, zeta = {ctrl.zeta:g} 1/s, dt = {ctrl.dt:g} s, duration = {ctrl.duration:g} s, "
        f"{ctrl.compensation} compensation" + (f", sensor delay {ctrl.delay:g} s" if ctrl.compensation == "measured" else "")
    )
    out.print(f"Grasp: h = {a.h} controllable internal forces; joints {', '.join(grasp.joint_names)}")
    for r, h in enumerate(runs):
        lab = f"Run {r + 1}: " if len(runs) > 1 else ""
        out.print(f"{lab}y0 = {fmt_vec(h.y[0], 6)}; {h.message}")
        out.print(f"  final y = {fmt_vec(h.y[-1], 6)}  V = {h.V[-1]:.8g}  smallest margin {h.min_margin[-1]:.5g}")
        out.print("  final torques: " + ", ".join(f"{j} = {v:.5g}" for j, v in zip(h.joint_names, h.torques[-1])))
        if h.limited_joints and h.joint_margins is not None:
            out.print("  final joint margins (sigma = (F / limit)(|tau| - limit), < 0): " + ", ".join(
                f"{j} = {v:.5g}" for j, v in zip(h.limited_joints, h.joint_margins[-1])))
        for e in h.events:
            out.print(f"  event: {e}")
    if opt is not None:
        out.print(
            f"Optimum for the final load (powergrasp optimize): y = {fmt_vec(opt.y, 6)}, V = {opt.V:.8g}; "
            f"|y_final - y*| = {np.linalg.norm(runs[0].y[-1] - opt.y):.3e}"
        )
    if reference is not None:
        out.print(
            f"Sensor delay {ctrl.delay:g} s: worst smallest margin {runs[0].min_margin.min():.5g} "
            f"(servo compensation, no delay: {reference.min_margin.min():.5g})"
        )


def write_csv(path: str, runs, grasp, *, overwrite: bool = False) -> None:
    """One row per time step (and run): time, load, y, torques, V, smallest margin, every sigma (``-inf``: a
    frictionless contact's friction, which it does not have), then the soft contacts' torsional moments m_n.

    Written atomically, never replacing a file without ``overwrite`` (:func:`powergrasp.output.open_output`).
    """
    from powergrasp.output import open_output

    h = runs[0].y.shape[1]
    header = ["run", "time"] + [f"w_{c}" for c in ("fx", "fy", "fz", "mx", "my", "mz")]
    header += [f"y{k + 1}" for k in range(h)] + [f"tau_{j}" for j in grasp.joint_names] + ["V", "min_margin"]
    header += [f"sigma_{c}_{k}" for c in grasp.contact_names for k in CONSTRAINTS]
    header += [f"sigma_{j}_torque" for j in runs[0].limited_joints]
    soft = runs[0].torsion is not None
    if soft:
        header += [f"m_n_{c}" for c in grasp.contact_names]
    with open_output(path, option="--csv", overwrite=overwrite, text=True, newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(header)
        for r, H in enumerate(runs):
            mm = H.min_margin
            for k in range(len(H.times)):
                row = [r + 1, f"{H.times[k]:.10g}"] + [f"{x:.12g}" for x in H.loads[k]]
                row += [f"{x:.12g}" for x in H.y[k]] + [f"{x:.12g}" for x in H.torques[k]]
                row += [f"{H.V[k]:.12g}" if np.isfinite(H.V[k]) else "inf", f"{mm[k]:.12g}"]
                row += [f"{x:.12g}" for x in H.margins[k].ravel()]
                if H.limited_joints and H.joint_margins is not None:
                    row += [f"{x:.12g}" for x in H.joint_margins[k]]
                if soft:
                    row += [f"{x:.12g}" for x in H.torsion[k]]
                wr.writerow(row)


def write_plot(path: str, runs, grasp, opt, reference, *, overwrite: bool = False) -> None:
    """Figs. 4, 5, 7 of the paper: torque histories; plus y, V and the smallest margin (written atomically)."""
    from powergrasp.view import plot_simulation

    plot_simulation(path, runs, opt, reference, overwrite=overwrite, option="--plot")
