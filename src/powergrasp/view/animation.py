"""A controller history as a meshcat animation: key-frame tracks of the force arrows (and the load's).

The key frames, their playing times and the slip margins come from the glyph model's
:class:`~powergrasp.view.glyphs.Timeline`; this module writes them as three.js ``AnimationClip`` tracks (one
``set_animation`` command): per arrow its node's position and orientation, its shaft's length, its head's
position and size, and (forces only) the colour by slip margin; per torsion arc (a soft contact's m_n over time,
``History.torsion``) its node's position, orientation (the turning's sign), scale (the radius) and colour.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .glyphs import ArcGlyph, GraspGlyphs, arc_rotation, arc_scale, margin_color
from .three import ArrowStyle, Builder, arrow_parts, frame_y, quat_xyzw, safe_name

__all__ = ["add_history"]


def _clip(tracks: list[dict[str, Any]]) -> dict[str, Any]:
    return {"fps": 1.0, "name": "default", "tracks": tracks}


def _keys(times: list[float], values: list[list[float]]) -> list[dict[str, Any]]:
    return [{"time": t, "value": v} for t, v in zip(times, values)]


def arrow_tracks(path: str, start: Any, vecs: list[np.ndarray], colors: list[tuple[float, float, float]] | None,
                 times: list[float], st: ArrowStyle) -> list[dict[str, Any]]:
    """The animations of one arrow (as drawn by :meth:`Builder.arrow`) taking the vectors ``vecs`` at ``times``."""
    pos, quat, shaft, head_pos, head_scale = [], [], [], [], []
    for v in vecs:
        L = float(np.linalg.norm(v))
        s_len, h_off, h_s = arrow_parts(L, st)
        pos.append([float(x) for x in start])
        quat.append(quat_xyzw(frame_y(v) if L > 0 else np.eye(3)))
        shaft.append([1.0, s_len, 1.0])
        head_pos.append([0.0, h_off, 0.0])
        head_scale.append([h_s, h_s, h_s])
    anims = [
        {"path": path, "clip": _clip([
            {"name": ".position", "type": "vector3", "keys": _keys(times, pos)},
            {"name": ".quaternion", "type": "quaternion", "keys": _keys(times, quat)},
        ])},
        {"path": path + "/shaft", "clip": _clip([{"name": ".scale", "type": "vector3", "keys": _keys(times, shaft)}])},
        {"path": path + "/head", "clip": _clip([
            {"name": ".position", "type": "vector3", "keys": _keys(times, head_pos)},
            {"name": ".scale", "type": "vector3", "keys": _keys(times, head_scale)},
        ])},
    ]
    if colors:
        col = _keys(times, [[float(x) for x in c] for c in colors])
        for part in ("shaft", "head"):
            anims.append({"path": f"{path}/{part}/<object>",
                          "clip": _clip([{"name": ".material.color", "type": "color", "keys": col}])})
    return anims


def arc_tracks(path: str, arc: ArcGlyph, moments: list[float], colors: list[tuple[float, float, float]],
               times: list[float]) -> list[dict[str, Any]]:
    """The animations of one arc (as drawn by :meth:`Builder.arc` at its reference radius) taking the moments
    ``moments`` at ``times``: node position, orientation (the sign of the moment), uniform scale (its radius)."""
    pos = [[float(x) for x in arc.point]] * len(moments)
    quat = [quat_xyzw(arc_rotation(arc.normal, m)) for m in moments]
    sc = [[arc_scale(arc.radius_of(m), arc.reference_radius)] * 3 for m in moments]
    col = _keys(times, [[float(x) for x in c] for c in colors])
    anims = [{"path": path, "clip": _clip([
        {"name": ".position", "type": "vector3", "keys": _keys(times, pos)},
        {"name": ".quaternion", "type": "quaternion", "keys": _keys(times, quat)},
        {"name": ".scale", "type": "vector3", "keys": _keys(times, sc)},
    ])}]
    for part in ("arc", "head"):
        anims.append({"path": f"{path}/{part}/<object>", "clip": _clip([{"name": ".material.color", "type": "color",
                                                                          "keys": col}])})
    return anims


def add_history(b: Builder, model: GraspGlyphs, st: ArrowStyle, root: str) -> dict[str, Any]:
    """Append the ``set_animation`` command of the model's timeline; returns ``Scene.info["animation"]``."""
    tl = model.timeline
    F = model.history_forces
    assert tl is not None and F is not None and model.force_scale is not None
    fscale = model.force_scale
    anims: list[dict[str, Any]] = []
    for i, c in enumerate(model.contacts):
        vecs = [F[j, i] * fscale for j in tl.frames]
        colors = [margin_color(m) for m in tl.margins[i]]
        anims += arrow_tracks(f"{root}/forces/{safe_name(c.name)}", c.point, vecs, colors, tl.key_times, st)
    if model.history_torsion is not None:
        index = {c.name: i for i, c in enumerate(model.contacts)}
        for a in model.torsions:
            i = index[a.contact]
            anims += arc_tracks(f"{root}/torsion/{safe_name(a.contact)}", a,
                                [float(model.history_torsion[j, i]) for j in tl.frames],
                                [margin_color(m) for m in tl.margins[i]], tl.key_times)
    if model.load is not None and model.history_loads is not None:
        Ld = model.history_loads
        anims += arrow_tracks(f"{root}/load", model.load.origin, [Ld[j, :3] * fscale for j in tl.frames], None,
                              tl.key_times, st)
    b.commands.append({"type": "set_animation", "animations": anims, "options": {"play": True, "repetitions": 1000},
                       "path": ""})
    return {"samples": tl.samples, "key_frames": len(tl.frames), "seconds": tl.seconds, "t0": tl.t0, "t1": tl.t1,
            "tracks_paths": len(anims)}
