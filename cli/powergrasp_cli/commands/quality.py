"""``powergrasp quality``: classic force closure and Ferrari-Canny epsilon, and the hand-aware max loads (issue 11)."""

from __future__ import annotations

import typer
from rich import box

from powergrasp.quality import CONE_EDGES, QUASI_UNIFORM

from ..common import HAND_HELP, Table, check_outputs, err, fmt_vec, load, note, out, print_json, timed, warn_all
from ._args import JSON, QUIET, VERBOSE, finite


def register(app: typer.Typer) -> None:
    app.command("quality")(quality_cmd)


def quality_cmd(
    hand: str = typer.Argument(..., help=HAND_HELP),
    contacts: str = typer.Argument(..., help="Contacts YAML file (its 'load' w0 is always present)."),
    json_out: bool = JSON,
    cone_edges: int = typer.Option(CONE_EDGES, "--cone-edges", help="Edges per linearised friction cone (>= 3)."),
    torque_length: float = typer.Option(
        None, "--torque-length", callback=finite,
        help="Torque length L of the scaled wrench (f, m/L), in length units; default: the largest distance of a contact "
        "from the object origin."
    ),
    directions: int = typer.Option(
        QUASI_UNIFORM, "--directions", help="Quasi-uniform load directions on the 6-D unit sphere, added to the 12 axis ones."
    ),
    plot: str = typer.Option(None, "--plot", help="Write the polar plots of the max loads (force and moment planes)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Allow --plot to replace an existing file."),
    quiet: bool = QUIET,
    verbose: bool = VERBOSE,
) -> None:
    """Grasp quality: force closure, epsilon (Ferrari-Canny), and the loads this hand's actuation can resist."""
    from powergrasp.errors import InputError

    if cone_edges < 3:
        raise InputError(f"must be at least 3, got {cone_edges}", field="--cone-edges")
    if cone_edges > 64:
        raise InputError(f"must be at most 64, got {cone_edges}", field="--cone-edges")
    if torque_length is not None and not torque_length > 0:
        raise InputError(f"must be > 0, got {torque_length:g}", field="--torque-length")
    if not 0 <= directions <= 2000:
        raise InputError(f"must lie in 0..2000, got {directions}", field="--directions")
    check_outputs([(plot, "--plot", (".png", ".svg", ".pdf"))], overwrite)

    from powergrasp.analysis import analyze
    from powergrasp.quality import polar_loads, quality

    loaded = load(hand, contacts)
    grasp = loaded.grasp
    a = analyze(grasp)
    note(f"{cone_edges} edges per cone; {12 + directions} load directions, two second-order-cone programs each "
         "(Clarabel)")
    with timed("quality"):
        res = quality(grasp, a, cone_edges=cone_edges, torque_length=torque_length, directions=directions)
    if plot is not None:
        from powergrasp.view.quality import plot_quality

        with timed("polar plots"):
            plot_quality(plot, polar_loads(grasp, res, a), res, overwrite=overwrite, option="--plot")
    if json_out:
        print_json(res.to_dict())
    else:
        render(grasp, a, res)
        warn_all(res.notes)
    if plot is not None:
        err.print(f"powergrasp: wrote {plot}")


def _num(x: float) -> str:
    if x != x:
        return "-"
    if x == float("inf"):
        return "unbounded"
    return "0" if abs(x) < 1e-12 else f"{x:.4g}"


def render(grasp, a, res) -> None:
    """Readable tables on stdout."""
    from powergrasp.quality import AXES

    out.print(f"Grasp: n = {grasp.n} contacts, m = {grasp.m} joints; g = {a.g}, h = {a.h}; load w0 = {fmt_vec(res.load)}")
    out.print(f"Classic (all cone forces available; {res.cone_edges} edges per cone, torque length L = "
              f"{res.torque_length:.5g}):")
    out.print(f"  force closure: {'yes' if res.force_closure else 'no'}   epsilon_l1 = {_num(res.epsilon_l1)}   "
              f"epsilon_linf = {_num(res.epsilon_linf)}   (per unit normal force; rank of the edge wrenches "
              f"{res.rank})")
    out.print(f"Hand-aware (max load s along unit directions u of (f, m/L), on top of w0; {len(res.directions)} "
              "directions):")
    out.print(f"  epsilon_hand = {_num(res.epsilon_hand)}   epsilon_full = {_num(res.epsilon_full)}   "
              f"actuation_ratio = {_num(res.actuation_ratio)}")
    for label, w in (("hand", res.worst_hand), ("full", res.worst_full)):
        out.print(f"  weakest ({label}): u = {fmt_vec(w.direction, 3)}, s = {_num(w.value)}, limited by "
                  f"{', '.join(w.limiting[:3]) or '-'}")
    t = Table(title="Axis directions (force and moment/L)", title_justify="left", box=box.SIMPLE_HEAD)
    for col in ("direction", "max_load_hand", "max_load_full", "hand limited by"):
        t.add_column(col, justify="left" if col in ("direction", "hand limited by") else "right", no_wrap=True)
    for k in range(min(12, len(res.directions))):
        j = int(abs(res.directions[k]).argmax())
        sign = "+" if res.directions[k, j] > 0 else "-"
        t.add_row(f"{sign}{AXES[j]}", _num(res.max_load_hand[k]), _num(res.max_load_full[k]),
                  ", ".join(res.limiting_hand[k][:3]))
    out.print(t)
    if res.torque_limits:
        out.print("Torque limits: " + ", ".join(f"{j} {v:g}" for j, v in res.torque_limits.items()))
