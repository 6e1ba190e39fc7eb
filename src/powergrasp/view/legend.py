"""The legend of a grasp picture: its title, notes, per-contact rows, colour scale, modes, scales and chart.

Built once from the glyph model (:func:`legend`), as a plain dictionary: the HTML overlay
(:mod:`powergrasp.view.html`) renders it, ``Scene.legend`` exposes it to programs, and the CLI prints its
``scales``. Keys: ``title``, ``notes`` (sentences), ``contacts`` (rows: contact, force, magnitude, normal_force,
slip_margin, color, and sigma with a solution (``None`` for a constraint a contact does not have: a frictionless
contact's friction); a contact that is not a point contact adds ``model``, a soft one ``torsion`` (m_n), a
frictionless one ``margin_of: "normal-force bounds"`` (what its slip_margin is)), ``color_scale``, ``modes``,
``scales``, ``object`` and, with a history, ``timeseries``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..contact_models import FRICTIONLESS, POINT, SOFT
from .glyphs import (
    ARC_BASE_FRACTION, ARC_HEAD_FRACTION, OBJECT_COLOR, SERIES_COLORS, SLIP_COLOR, TORSION_SWEEP, GraspGlyphs, css,
    hex_color, margin_color,
)
from .shapes import object_description

if TYPE_CHECKING:
    from ..control import History
    from ..loading import LoadedGrasp
    from ..optimize import ForceSolution
    from .glyphs import SceneOptions

__all__ = ["legend"]

MAX_EVENTS = 6
"""Events of a history listed in the notes (then "...")."""


def _title(loaded: LoadedGrasp) -> str:
    meta = loaded.grasp.meta
    urdf = Path(str(meta.get("urdf", loaded.hand.source))).name
    contacts = Path(str(meta.get("contacts", loaded.spec.source))).name
    return f"powergrasp: {urdf} + {contacts}"


def _force_rows(model: GraspGlyphs, loaded: LoadedGrasp, solution: ForceSolution | None) -> list[dict[str, Any]]:
    grasp = loaded.grasp
    sigma = None if solution is None else np.asarray(solution.margins, dtype=float).reshape(grasp.n, 3)
    rows = []
    for i, f in enumerate(model.forces):
        row: dict[str, Any] = {
            "contact": f.contact,
            "force": [float(x) for x in f.force],
            "magnitude": float(np.linalg.norm(f.force)),
            "normal_force": float(f.force @ grasp.normals[i]),
            "slip_margin": None if not math.isfinite(f.margin) else float(f.margin),
            "color": css(hex_color(f.color)),
        }
        if f.model != POINT:
            row["model"] = f.model
        if f.model == SOFT:
            row["torsion"] = float(f.torsion)
        if f.model == FRICTIONLESS:
            row["margin_of"] = "normal-force bounds"
        if sigma is not None:
            row["sigma"] = [float(x) if math.isfinite(x) else None for x in sigma[i]]
        rows.append(row)
    return rows


def _solution_note(loaded: LoadedGrasp, solution: ForceSolution) -> str:
    parts = [f"feasible = {solution.feasible}", f"converged = {solution.converged}", f"V = {float(solution.V):.6g}",
             f"iterations = {solution.iterations}"]
    tq = np.asarray(solution.torques, dtype=float).ravel()
    parts.append("torques: " + ", ".join(f"{j} = {v:.4g}" for j, v in zip(loaded.grasp.joint_names, tq)))
    return "Solution: " + "; ".join(parts) + "."


def _force_notes(model: GraspGlyphs, loaded: LoadedGrasp, solution: ForceSolution | None, out: dict[str, Any]) -> None:
    fscale = model.force_scale
    out["contacts"] = _force_rows(model, loaded, solution)
    out["scales"].insert(0, f"force arrows: 1 force unit = {fscale:g} length units")
    out["color_scale"] = {"stops": [css(hex_color(margin_color(x))) for x in (0.0, 0.25, 0.5, 0.75, 1.0)],
                          "slip": css(hex_color(SLIP_COLOR))}
    out["notes"].append(
        f"Arrows from each contact: the force p_i the hand applies to the object; length = |p_i| x {fscale:g} "
        f"(length units per force unit: 1 force unit is drawn {fscale:g} long). Colour: margin to slipping "
        "1 - angle(p_i, n_i)/atan(mu_i): green 1 (along the normal), yellow 0.5, red 0 (on the cone), magenta < 0 "
        "(outside the cone: slipping)."
    )
    models = loaded.grasp.layout.models
    if any(m == SOFT for m in models):
        out["notes"].append(
            "Soft contacts: the slip margin counts the torsional moment m_n about n_i, 1 - atan2(r, f_n)/atan(mu_i) with "
            "r = sqrt(|f_t|^2 + (m_n/mu_torsion_i)^2) (0 on the limit surface r = mu_i f_n)."
        )
    if model.torsions:
        base = ARC_BASE_FRACTION * model.layout.size
        out["notes"].append(
            f"Arcs about the normals: the soft contacts' torsional moments m_n, {math.degrees(TORSION_SWEEP):.0f} degrees "
            "around the contact point in the plane normal to n_i, turning as the right-hand rule about n_i gives for m_n "
            f"> 0 (the other way for m_n < 0), of radius {base:.3g} + |m_n|/mu_torsion_i x {fscale:g} (the second term: "
            "the length of the arrow of the tangential force using as much friction), coloured like the contact's "
            f"force arrow; arrow heads {ARC_HEAD_FRACTION:g} x the scene size long (at most 0.6 x the radius)."
        )
        out["scales"].append(f"torsion arcs: radius = {base:.3g} + |m_n| / mu_torsion x {fscale:g} (length units)")
    if any(m == FRICTIONLESS for m in models):
        out["notes"].append(
            "Frictionless contacts: no friction cone; they cannot slip, so their colour (and slip margin) is the "
            "margin of their normal force to its bounds, 2 min(f_n - f_min, f_max - f_n)/(f_max - f_min): 1 halfway, "
            "0 on a bound, magenta outside."
        )
    if solution is not None:
        out["notes"].append(_solution_note(loaded, solution))


def _mode_notes(model: GraspGlyphs, out: dict[str, Any]) -> None:
    out["modes"] = [{"mode": m.label, "color": css(m.color),
                     "contacts": list(dict.fromkeys([a[0] for a in m.arrows] + [c.contact for c in m.arcs]))}
                    for m in model.modes]
    if model.n_modes == 0:
        out["notes"].append("Every internal force is controllable (g = h): no uncontrollable mode to draw.")
    else:
        out["notes"].append(
            f"Uncontrollable internal-force modes u1..u{model.n_modes} (g - h = {model.n_modes}; columns of an "
            f"orthonormal basis, sign arbitrary): arrow = the mode's force at the contact x {model.layout.mode_length:.3g}."
            + (f" Arcs: a mode's torsional moment m_n at a soft contact, radius "
               f"{ARC_BASE_FRACTION * model.layout.size:.3g} + |m_n| x {model.layout.mode_length:.3g}."
               if any(m.arcs for m in model.modes) else "")
        )


def _history_notes(model: GraspGlyphs, history: History, solution_given: bool, out: dict[str, Any]) -> None:
    tl = model.timeline
    if tl is None:
        return
    series = [{"contact": c.name, "color": SERIES_COLORS[i % len(SERIES_COLORS)],
               "values": [float(m) if math.isfinite(m) else None for m in tl.margins[i]]}
              for i, c in enumerate(model.contacts)]
    out["timeseries"] = {"seconds": tl.seconds, "times": tl.key_times, "t0": tl.t0, "t1": tl.t1, "series": series}
    out["notes"].append(
        f"Animation: the controller history, {tl.samples} samples from t = {tl.t0:.4g} to {tl.t1:.4g} (time units of "
        f"the history) played in {tl.seconds:.3g} s, {len(tl.frames)} key frames (meshcat menu: Animations). The chart "
        f"shows each contact's slip margin over time"
        f"{'' if solution_given else '; the table and the still arrows show the last sample'}."
    )
    events = tuple(history.events or ())
    if events:
        out["notes"].append("Events: " + "; ".join(str(e) for e in events[:MAX_EVENTS])
                            + (" ..." if len(events) > MAX_EVENTS else ""))


def legend(model: GraspGlyphs, loaded: LoadedGrasp, solution: ForceSolution | None, history: History | None,
           options: SceneOptions) -> dict[str, Any]:
    """The legend of ``model`` (see the module docstring for its keys)."""
    lay = model.layout
    out: dict[str, Any] = {"title": _title(loaded), "notes": [], "contacts": [], "color_scale": None, "modes": [],
                           "scales": [], "object": None}
    notes = out["notes"]
    notes.append("Lengths in the model's units (the URDF's), forces in the contacts file's units.")
    notes.append(
        f"White spheres: contact points; blue arrows: normals n_i (into the object); translucent cones: friction cones "
        f"(half-angle atan(mu)), drawn {lay.cone_height:.3g} long."
    )
    kinds = [m for m in loaded.grasp.layout.models if m != POINT]
    if kinds:
        notes.append("Contact models: " + ", ".join(f"{c.name} {c.model}" for c in model.contacts if c.model != POINT)
                     + "; the others are point contacts (see contact models in the documentation).")
    out["scales"].append(f"friction cones drawn {lay.cone_height:.3g} long (length units)")
    obj = model.object
    if obj is not None:
        out["object"] = {"shape": obj.shape, "size": list(obj.size), "pose": list(obj.pose), "color": css(OBJECT_COLOR),
                         "text": object_description(obj)}
        notes.append(
            f"Translucent sand-coloured shape: the grasped object as the contacts file's object: describes it, "
            f"{object_description(obj)} (drawing only: the analysis uses the contacts, not this shape)."
        )
    if lay.display_scale != 1:
        notes.append(f"Shown magnified x{lay.display_scale:g} (display only).")
        out["scales"].append(f"display magnified x{lay.display_scale:g}")
    if model.force_scale is not None:
        _force_notes(model, loaded, solution, out)
    if model.load is not None and model.load.still:
        notes.append(
            f"Grey arrow: the load's force ({', '.join(f'{x:.3g}' for x in model.load.force)}) at the moment origin, same scale "
            "(its moment is not drawn)."
        )
    if options.uncontrollable:
        _mode_notes(model, out)
    if history is not None:
        _history_notes(model, history, solution is not None, out)
    return out
