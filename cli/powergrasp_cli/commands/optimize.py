"""``powergrasp optimize``: optimal grasp forces, joint torques, margins, V (and ``--max-load`` robustness)."""

from __future__ import annotations

import numpy as np
import typer
from rich import box

from powergrasp.analysis import analyze
from powergrasp.cost import CONSTRAINTS, TORQUE
from powergrasp.errors import InfeasibleError, InputError
from powergrasp.optimize import ForceSolution, optimize, robustness

from ..common import HAND_HELP, Table, fmt_vec, load, note, out, print_json, styled, timed
from ._args import QUIET, VERBOSE, finite, parse_vector, parse_weights


def register(app: typer.Typer) -> None:
    app.command("optimize")(optimize_cmd)


def optimize_cmd(
    hand: str = typer.Argument(..., help=HAND_HELP),
    contacts: str = typer.Argument(..., help="Contacts YAML file (its 'load' is the wrench to resist; '-': stdin)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
    method: str = typer.Option("newton", "--method", help="newton (eq. 34) or gradient (eq. 31)."),
    weights: str = typer.Option(None, "--weights", help="Weights max_force,min_normal,friction[,torque]: '1,1,1' or 'torque=2'."),
    y0: str = typer.Option(None, "--y0", help="Strictly feasible start y0 (h comma-separated values); default: phase 1."),
    tol: float = typer.Option(1e-8, "--tol", callback=finite, help="Stop when ||dV/dy|| * max f_max / V <= tol."),
    max_iter: int = typer.Option(200, "--max-iter", help="Iteration limit."),
    max_load: str = typer.Option(
        None, "--max-load", help="Load direction d = 'fx,fy,fz,mx,my,mz' (or 'load'): largest s with s*d resistible."
    ),
    quiet: bool = QUIET,
    verbose: bool = VERBOSE,
) -> None:
    """Optimal grasp forces: minimise V over the controllable internal forces, from a strictly feasible start."""
    if method not in ("newton", "gradient"):
        raise InputError(f"must be 'newton' or 'gradient', got {method!r}", field="--method")
    if not (0 < tol < 1):
        raise InputError(f"must lie in (0, 1), got {tol:g}", field="--tol")
    if max_iter < 0:
        raise InputError(f"must be >= 0, got {max_iter}", field="--max-iter")
    wts = parse_weights(weights)
    loaded = load(hand, contacts)
    grasp = loaded.grasp
    a = analyze(grasp)
    y0v = None if y0 is None else np.array(parse_vector(y0, "--y0"))
    direction = None
    if max_load is not None:
        if max_load.strip() == "load":
            if grasp.load is None:
                raise InputError("'load' given but the contacts file has no load", field="--max-load")
            direction = np.asarray(grasp.load)
        else:
            direction = np.array(parse_vector(max_load, "--max-load", 6))
    try:
        note(f"tolerances: stop at ||dV/dy|| * max f_max / V <= {tol:g} ({method}, at most {max_iter} iterations);"
             f" rank decisions relative {a.tol:g}")
        with timed("optimisation"):
            sol = optimize(grasp, a, method=method, weights=wts, y0=y0v, tol=tol, max_iter=max_iter)
    except InfeasibleError as exc:
        if json_out:
            print_json({"feasible": False, "converged": False, "error": exc.one_line(), "g": a.g, "q": a.q, "h": a.h})
        raise
    except InputError as exc:
        if exc.field == "y0":
            raise InputError(exc.message, field="--y0", hint=exc.hint) from None
        raise
    rob = robustness(grasp, direction, a, start=sol) if direction is not None else None
    data = solution_dict(grasp, a, sol, rob)
    if json_out:
        print_json(data)
    else:
        render(grasp, a, sol, rob)


def solution_dict(grasp, a, sol: ForceSolution, rob=None) -> dict:
    """The JSON form of a solution (keys documented in the README)."""
    names = grasp.contact_names
    normal = np.einsum("ni,ni->n", sol.forces, grasp.normals)
    tang = sol.forces - normal[:, None] * grasp.normals
    lim = sol.limiting(grasp)
    d = {
        "feasible": sol.feasible,
        "converged": sol.converged,
        "message": sol.message,
        "method": sol.method,
        "iterations": sol.iterations,
        "grad_norm": sol.grad_norm,
        "min_hess_eig": sol.min_hess_eig,
        "V": sol.V,
        "y": sol.y,
        "y_start": sol.start,
        "start_margin": sol.start_margin,
        "load": sol.load,
        "forces": {c: sol.forces[i] for i, c in enumerate(names)},
        "normal_force": {c: float(normal[i]) for i, c in enumerate(names)},
        "tangential_force": {c: float(np.linalg.norm(tang[i])) for i, c in enumerate(names)},
        "torques": {j: float(sol.torques[k]) for k, j in enumerate(grasp.joint_names)},
        **({"torsional_moments": {c: float(sol.torsion[i]) for i, c in enumerate(names)}}
           if sol.torsion is not None else {}),
        "margins": {  # (a frictionless contact has no friction constraint: no "friction" entry)
            **{c: {k: float(sol.margins[i, j]) for j, k in enumerate(CONSTRAINTS) if np.isfinite(sol.margins[i, j])}
               for i, c in enumerate(names)},
            **{grasp.joint_names[k]: {TORQUE: float(v)} for k, v in zip(sol.limited_joints, sol.joint_margins)},
        },
        "min_margin": {"value": sol.min_margin, "contact": lim[0], "constraint": lim[1]},
        "g": a.g,
        "q": a.q,
        "h": a.h,
        "events": list(sol.events),
    }
    if sol.limited_joints:
        d["torque_limits"] = {grasp.joint_names[k]: float(grasp.torque_limits[k]) for k in sol.limited_joints}
    if rob is not None:
        d["max_load"] = {
            "direction": rob.direction,
            "s_max": rob.s_max,
            "limiting": [{"contact": c, "constraint": k} for c, k in rob.limiting],
            "message": rob.message,
        }
    return d


def _num(x: float) -> str:
    return "0" if abs(x) < 1e-12 else f"{x:.4g}"


def render(grasp, a, sol: ForceSolution, rob=None) -> None:
    """Readable tables on stdout."""
    out.print(
        f"Grasp: n = {grasp.n} contacts, m = {grasp.m} joints; g = {a.g}, q = {a.q}, h = {a.h} "
        f"(controllable internal forces); load w = {fmt_vec(sol.load)}"
    )
    t = Table(title="Optimal contact forces p_i (applied by the hand to the object)", title_justify="left",
              box=box.SIMPLE_HEAD)
    soft = sol.torsion is not None
    for col in ("contact", "force p_i", "p.n", "|p_t|") + (("m_n",) if soft else ()) + ("s_max", "s_min", "s_fric"):
        t.add_column(col, justify="left" if col in ("contact", "force p_i") else "right", no_wrap=True)
    for i, c in enumerate(grasp.contact_names):
        p = sol.forces[i]
        pn = float(p @ grasp.normals[i])
        pt = float(np.linalg.norm(p - pn * grasp.normals[i]))
        mn = (_num(float(sol.torsion[i])),) if sol.torsion is not None else ()
        t.add_row(c, fmt_vec(p), _num(pn), _num(pt), *mn, *[_num(x) if np.isfinite(x) else "-" for x in sol.margins[i]])
    out.print(t)
    out.print(
        "  p.n normal part, |p_t| tangential part; sigma values (< 0, force units): s_max = |p| - f_max,"
        " s_min = f_min - p.n, s_fric = |p|/sqrt(1+mu^2) - p.n"
    )
    if grasp.models:
        out.print("  m_n: a soft contact's torsional moment about its normal; a soft contact's friction is"
                  " s_fric = sqrt(|p|^2 + (m_n/mu_torsion)^2)/sqrt(1+mu^2) - p.n; a frictionless contact has none (-)")
    out.print("Joint torques tau = D^T t")
    tq = Table(box=box.SIMPLE_HEAD)
    tq.add_column("joint")
    tq.add_column("torque", justify="right")
    sig_t = dict(zip(sol.limited_joints, sol.joint_margins))
    if sig_t:
        tq.add_column("limit", justify="right")
        tq.add_column("s_tau", justify="right")
    for jc, (j, v) in enumerate(zip(grasp.joint_names, sol.torques)):
        extra = ([_num(float(grasp.torque_limits[jc])), _num(float(sig_t[jc]))] if jc in sig_t
                 else (["-", "-"] if sig_t else []))
        tq.add_row(j, _num(v), *extra)
    out.print(tq)
    if sig_t:
        out.print("  s_tau = (F / limit) (|tau| - limit) (< 0, force units, F = largest f_max): the joint's margin")
    c, k = sol.limiting(grasp)
    out.print(f"V = {sol.V:.8g}   y = {fmt_vec(sol.y, 6)}")
    out.print(f"smallest margin {sol.min_margin:.5g} at {c}.{k}")
    status = ("converged", "green") if sol.converged else ("NOT converged", "bold red")
    out.print(styled(
        status,
        f" ({sol.method}): {sol.iterations} iterations, |dV/dy| = {sol.grad_norm:.3e}, "
        f"smallest Hessian eigenvalue {sol.min_hess_eig:.3e}; {sol.message}",
    ))
    for e in sol.events:
        out.print(f"  note: {e}")
    if rob is not None:
        out.print(
            f"max load: s_max = {rob.s_max:.6g} along d = {fmt_vec(rob.direction)} ({rob.message})"
        )
