"""``powergrasp analyze``: D, G, K, g, q, h, E and the uncontrollable internal forces.

The command line is read without typer when :mod:`powergrasp_cli.fast` can (:data:`FAST`); the typer declaration
(:func:`register`, ``analyze_cmd``) is built only when typer reads it, so this module does not import typer.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from powergrasp.analysis import DEFAULT_TOL, Analysis, analyze
from powergrasp.contact_models import Layout, force_part
from powergrasp.linalg import readable_basis

from ..common import CONTACTS_HELP, HAND_HELP, Table, fmt_vec, load, note, out, print_json, styled, timed
from ..fast import Spec

if TYPE_CHECKING:
    import typer


def _finite_float(text: str) -> float:
    """``--tol``'s value as typer reads it (powergrasp_cli._coerce), refused when not finite (the `finite` callback)."""
    from .._coerce import parse_float

    value = parse_float(text)
    if not math.isfinite(value):
        raise ValueError(text)
    return value


FAST = Spec(positional=("hand", "contacts"),
            flags={"--json": "json_out", "--full": "full", "-q": "quiet", "--quiet": "quiet", "-v": "verbose",
                   "--verbose": "verbose"},
            values={"--tol": ("tol", _finite_float)},
            exclusive=(frozenset({"quiet", "verbose"}),))
"""The command line of ``analyze_cmd`` for :func:`powergrasp_cli.fast.parse` (tests/test_cli_fast.py checks it
against the typer declaration)."""


def run_fast(params: dict[str, Any]) -> None:
    """The command with the parameters :func:`powergrasp_cli.fast.parse` read: what typer would call, including the
    -q/-v callbacks (their conflict is left to typer: the parser refuses it)."""
    from ..common import set_verbosity

    if params.get("quiet"):
        set_verbosity(-1)
    if params.get("verbose"):
        set_verbosity(1)
    run(params["hand"], params["contacts"], json_out=params.get("json_out", False), tol=params.get("tol", DEFAULT_TOL),
        full=params.get("full", False))


def _command() -> Any:
    """The typer command function (typer imported here): the options, their help and their callbacks."""
    import typer

    from ._args import JSON, QUIET, VERBOSE, finite

    def analyze_cmd(
        hand: str = typer.Argument(..., help=HAND_HELP),
        contacts: str = typer.Argument(..., help=CONTACTS_HELP),
        json_out: bool = JSON,
        tol: float = typer.Option(DEFAULT_TOL, "--tol", callback=finite,
                                  help="Relative tolerance of the rank decisions (SVD)."),
        full: bool = typer.Option(
            False, "--full", help="Print the whole basis of R(E) (split to fit the terminal), not a summary when it is wide."
        ),
        quiet: bool = QUIET,
        verbose: bool = VERBOSE,
    ) -> None:
        """Analyse a grasp: which internal forces the hand can control, and which not."""
        run(hand, contacts, json_out=json_out, tol=tol, full=full)

    return analyze_cmd


_cmd: Any = None


def __getattr__(name: str) -> Any:
    """``analyze_cmd``, the typer command function, built on first use (typer is imported then)."""
    global _cmd
    if name == "analyze_cmd":
        if _cmd is None:
            _cmd = _command()
        return _cmd
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def register(app: typer.Typer) -> None:
    app.command("analyze")(__getattr__("analyze_cmd"))


def run(hand: str, contacts: str, *, json_out: bool, tol: float, full: bool) -> None:
    """Analyse the grasp and print the result (tables, or ``--json``); the work of ``powergrasp analyze``."""
    from powergrasp.errors import InputError

    if not (0 < tol < 1):
        raise InputError(f"must lie in (0, 1), got {tol:g}", field="--tol")
    loaded = load(hand, contacts)
    with timed("analysis"):
        a = analyze(loaded.grasp, tol=tol)
    note(f"tolerances: rank decisions relative {a.tol:g}; E check sin angle {a.E_angle_sin:.1e}")
    if json_out:
        d = a.to_dict()
        d["warnings"] = list(loaded.warnings)
        d["degenerate"] = degenerate_notes(a)
        print_json(d)
    else:
        render_analysis(a, full=full)
        for line in degenerate_notes(a):
            out.print(styled(("Note:", "bold"), f" {line}"))
    eq = None if a.grasp.load is None else a.equilibrium(a.grasp.load)
    if eq is not None and not eq.ok:
        from powergrasp.errors import InfeasibleError

        dirs = "; ".join(fmt_vec(w, 3) for w in a.wrench_null.T)
        raise InfeasibleError(
            f"the load {fmt_vec(a.grasp.load)} is not in R(G): no contact forces balance it ({eq.describe()}); "
            f"unresistible wrench directions (f; m): {dirs}",
            file=contacts,
            field="load",
            hint="add contacts that resist these directions or change the load",
            load=a.grasp.load,
            residual=eq.residual,
            tolerance=eq.tolerance,
        )


def degenerate_notes(a: Analysis) -> list[str]:
    """Plain-language notes on degenerate grasps (no controllable internal force, rank G < 6, ...)."""
    gr = a.grasp
    notes = []
    if gr.n == 1:
        notes.append("a single contact: no internal force exists (g = 0); the contact force is fixed by the load")
    if gr.m == 0 or not np.any(np.abs(gr.D) > 0):
        notes.append(
            "no contact is on a link moved by an actuated joint (all on the palm or on unactuated links): D = 0,"
            " so no internal force is controllable (h = 0)"
        )
    elif a.h == 0 and a.g > 0:
        notes.append("the joints cannot change any internal force (h = 0): every internal force is uncontrollable")
    if a.rank_G < 6:
        notes.append(
            f"rank G = {a.rank_G} < 6 (contacts collinear, coplanar or too few): {6 - a.rank_G} wrench direction(s)"
            " no contact force can resist: " + "; ".join(fmt_vec(w, 3) for w in a.wrench_null.T)
        )
    return notes


def _num(x: float) -> str:
    return "0" if abs(x) < 1e-12 else f"{x:.4g}"


_MIN_WIDTH = {"model": len("frictionless"), "mu_torsion": len("mu_torsion")}
"""The Contacts table's columns that are never cut short (the other columns wrap)."""


def render_analysis(a: Analysis, full: bool = False) -> None:
    """Readable tables of an analysis on stdout."""
    gr = a.grasp
    t = Table(title="Contacts", title_justify="left")
    models = ("model",) if gr.models else ()  # (other contact models than point: each contact's, its mu_torsion)
    mu_t = gr.mu_torsion
    torsion = ("mu_torsion",) if mu_t is not None else ()
    for col in ("contact", "link", *models, "point", "normal", "mu", *torsion, "f_min", "f_max"):
        t.add_column(col, **({"min_width": _MIN_WIDTH[col]} if col in _MIN_WIDTH else {}))
    for i in range(gr.n):
        t.add_row(
            gr.contact_names[i],
            gr.links[i],
            *[gr.models[i] for _ in models],
            fmt_vec(gr.points[i]),
            fmt_vec(gr.normals[i], 3),
            _num(gr.mu[i]),
            *[_num(mu_t[i]) if mu_t is not None and gr.models[i] == "soft" else "-" for _ in torsion],
            _num(gr.f_min[i]),
            _num(gr.f_max[i]),
        )
    out.print(t)
    if gr.models:
        out.print("  The rows of t per contact: point (f_x, f_y, f_z); soft (f_x, f_y, f_z, m_n), m_n the moment about"
                  " the normal; frictionless (f_n), the force along the normal.")

    s = Table(title="Structure", title_justify="left")
    s.add_column("quantity")
    s.add_column("value", justify="right")
    s.add_column("meaning")
    s.add_row("n", str(gr.n), "contacts")
    s.add_row("m", str(gr.m), "actuated joints: " + ", ".join(gr.joint_names))
    s.add_row("rank G", str(a.rank_G), "independent wrenches the contacts can resist (6 = any)")
    s.add_row("g", str(a.g), "internal forces, dim N(G)")
    s.add_row("q", str(a.q), "dim N(Q), Q = [A  -KD  KG^T]")
    s.add_row("h", str(a.h), "controllable internal forces, columns of E")
    s.add_row("g - h", str(a.g - a.h), "internal forces the hand cannot control")
    s.add_row("tolerance", f"{a.tol:g}", "relative, for every rank decision")
    s.add_row(
        "E check",
        "agrees" if a.E_agrees else "DISAGREES",
        f"R(A B1) vs R((I - G_K^R G) K D), sin angle {a.E_angle_sin:.1e}",
    )
    out.print(s)

    if a.h:
        render_basis(a, full)

    if a.g - a.h:
        u = Table(title="Internal forces that are NOT controllable", title_justify="left")
        u.add_column("contact")
        u.add_column("share", justify="right")
        u.add_column("main direction")
        u.add_column("along normal", justify="right")
        for sh in a.uncontrollable_by_contact():
            if sh.share < 1e-9:
                u.add_row(sh.contact, "0", "-", "-")
                continue
            u.add_row(sh.contact, f"{100 * sh.share:.0f}%", fmt_vec(sh.directions[0], 3), f"{100 * sh.normal_fraction:.0f}%")
        out.print(u)
        out.print(
            "  share: part of the uncontrollable squeezing carried by the contact; along normal: its part along the"
            " contact normal (the rest is tangential)."
        )
    else:
        out.print("Every internal force is controllable (h = g).")
    if a.rank_G < 6:
        out.print(styled((f"rank G = {a.rank_G} < 6", "bold"), ": wrenches (f; m) no contact force can resist:"))
        for w in a.wrench_null.T:
            out.print("  " + fmt_vec(w, 3))

    if gr.load is not None:
        p = Table(title=f"Load w = {fmt_vec(gr.load)}: particular solution t = -G_K^R w", title_justify="left")
        p.add_column("contact")
        p.add_column("force" if not gr.models else "components of t_i")
        pf = np.asarray(a.particular_forces)
        for i in range(gr.n):
            p.add_row(gr.contact_names[i], fmt_vec(pf[gr.layout.rows(i)]))
        out.print(p)
        tq = ", ".join(f"{j} = {_num(v)}" for j, v in zip(gr.joint_names, np.asarray(a.particular_torques)))
        out.print(f"Torques D^T t: {tq or '(no actuated joint)'}")
        eq = a.equilibrium(gr.load)
        if not eq.ok:
            out.print(styled(("The load is not in R(G)", "bold red"), f": {eq.describe()}"))


def _basis_table(names: list[str], layout: Layout, Er: np.ndarray, cols: range, title: str) -> Table:
    e = Table(title=title, title_justify="left")
    e.add_column("contact", no_wrap=True)
    for k in cols:
        e.add_column(f"e{k + 1}", no_wrap=True)
    for i, name in enumerate(names):
        e.add_row(name, *[fmt_vec(Er[layout.rows(i), k], 3) for k in cols])
    return e


def _fits(table: Table) -> bool:
    """The table's natural width (unconstrained: rich would otherwise shrink the cells to "(0.…") fits the terminal."""
    width = table.natural_width()
    if width is None:  # not plain text: rich measures it
        width = out.measure(table, options=out.options.update_width(1 << 20)).maximum
    return width <= out.width


def render_basis(a: Analysis, full: bool = False) -> None:
    """The basis of R(E): one column per mode when it fits the terminal (or with ``--full``, split into blocks of
    columns that fit); otherwise one row per mode: the contacts it squeezes and how much of it is along the normals."""
    gr = a.grasp
    names = list(gr.contact_names)
    Er = readable_basis(a.E)
    title = "Controllable internal forces: a basis of R(E), one column per mode"
    lay = gr.layout
    whole = _basis_table(names, lay, Er, range(a.h), title)
    if _fits(whole):
        out.print(whole)
        return
    if full:
        start = 0
        while start < a.h:
            stop = start + 1
            while stop < a.h and _fits(_basis_table(names, lay, Er, range(start, stop + 1), title)):
                stop += 1
            out.print(_basis_table(names, lay, Er, range(start, stop), f"{title} (e{start + 1}..e{stop} of {a.h})"))
            start = stop
        return
    s = Table(title=f"Controllable internal forces: {a.h} modes, a basis of R(E) (--full prints every column)",
              title_justify="left")
    s.add_column("mode", no_wrap=True)
    s.add_column("contacts it loads (share of |e|^2)")
    s.add_column("along normals", justify="right", no_wrap=True)
    for k in range(a.h):
        col = Er[:, k].reshape(gr.n, 3) if lay.uniform else None
        if col is None:  # other contact models: each contact's components, the force they exert (along n: its part)
            energy = np.add.reduceat(Er[:, k] ** 2, lay.offsets[:-1])
            col = force_part(lay, gr.normals, Er[:, k : k + 1])[0][:, :, 0]
        else:
            energy = np.einsum("ij,ij->i", col, col)
        total = float(energy.sum()) or 1.0
        share = energy / total
        order = [i for i in np.argsort(-share, kind="stable") if share[i] >= 0.005]
        shown = ", ".join(f"{names[i]} {100 * share[i]:.0f}%" for i in order[:4])
        if len(order) > 4:
            shown += f", +{len(order) - 4} more"
        normal = float(np.einsum("ij,ij->i", col, gr.normals) @ np.einsum("ij,ij->i", col, gr.normals)) / total
        s.add_row(f"e{k + 1}", shown, f"{100 * normal:.0f}%")
    out.print(s)
