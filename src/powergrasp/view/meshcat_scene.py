"""A meshcat scene of a grasp: the glyph model (:mod:`powergrasp.view.glyphs`) written as meshcat commands.

:func:`build_scene` turns a :class:`~powergrasp.loading.LoadedGrasp` (plus, optionally, a
:class:`~powergrasp.optimize.ForceSolution`, a :class:`~powergrasp.control.History` and an
:class:`~powergrasp.analysis.Analysis`) into a :class:`Scene`: the list of meshcat commands (``set_object``,
``set_transform``, ``set_property``, ``set_animation``) as plain dictionaries, plus a legend. A scene can be

* written as one self-contained HTML file (:meth:`Scene.save_html`; three.js and every command inlined, no
  server, no network; :mod:`powergrasp.view.html`),
* shown in a notebook (``display(scene)``: the same HTML in an iframe),
* sent to a live meshcat viewer (:meth:`Scene.send`).

What is drawn (world frame of the URDF, lengths in the model's units):

* the hand's visual geometry at the grasp's configuration (link placements from Pinocchio's frames);
* the grasped object, when the contacts file describes it (``object: {shape, size, pose}``): translucent,
  sand-coloured, drawn before the glyphs so the force arrows inside it stay visible;
* each contact point c_i (white sphere) and its normal n_i (blue arrow, into the object);
* its friction cone: apex at c_i, axis n_i, half-angle atan(mu_i), translucent, of height ``cone_height`` (none for
  a frictionless contact);
* with a solution, each force p_i the hand applies to the object as an arrow from c_i, of length
  ``|p_i| * force_scale``, coloured by the margin to slipping ``1 - angle(p_i, n_i) / atan(mu_i)`` (1 = along
  the normal, green; 0 = on the cone, red; below 0 = slipping, magenta);
* each soft contact's torsional moment m_n as an arc about n_i (``ROOT/torsion/<contact>``), coloured like its force
  arrow, turning by the right-hand rule about n_i for m_n > 0, of radius
  ``ARC_BASE_FRACTION * size + |m_n| / mu_torsion * force_scale`` (:mod:`powergrasp.view.glyphs`);
* the external load's force at the moment origin (grey arrow);
* optionally the uncontrollable internal-force modes (one colour per column of ``Analysis.uncontrollable``;
  sign arbitrary; a mode's torsional part at a soft contact as an arc);
* with a history, the forces (length, direction, colour), torsional moments and load as an animation over time
  (:mod:`powergrasp.view.animation`).

Scenes far from unit size are shown magnified or reduced by a power of ten (``Scene.info["display_scale"]``) so
that meshcat's camera frames them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import three
from .glyphs import (
    CONE_COLOR, DEFAULT_OPTIONS, LOAD_COLOR, NORMAL_COLOR, OBJECT_COLOR, OBJECT_EDGE_COLOR, OBJECT_OPACITY,
    ARC_END_TANGENT, POINT_COLOR, ArcGlyph, GraspGlyphs, SceneOptions, arc_local, grasp_glyphs, hex_color,
)
from .shapes import HandGeometry, hand_geometry, object_edges
from .three import ArrowStyle, Builder, T, colmajor, safe_name, uid

if TYPE_CHECKING:
    import meshcat

    from ..analysis import Analysis
    from ..control import History
    from ..loading import LoadedGrasp
    from ..optimize import ForceSolution
    from ..spec import ObjectSpec
    from ..visual import HandVisuals

__all__ = ["ROOT", "Scene", "build_scene"]

ROOT = "/meshcat/powergrasp"
"""meshcat path under which the scene is drawn."""

POINT_RADIUS = 0.014
"""Radius of the contact spheres, as a fraction of the scene size (the arrows' are in :func:`_arrow_style`)."""

CONE_OPACITY = 0.28


@dataclass
class Scene:
    """A grasp scene as meshcat commands.

    Attributes:
        commands: meshcat commands (dicts in meshcat's wire format, before msgpack).
        legend: Structured legend (title, notes, rows per contact, colour scale).
        info: Numbers about the scene (counts, scales) for reports and tests.
        warnings: Problems met while building it (missing meshes, ...).
    """

    commands: list[dict[str, Any]]
    legend: dict[str, Any]
    info: dict[str, Any]
    warnings: tuple[str, ...] = ()

    def packed(self) -> list[bytes]:
        """The commands as msgpack messages, in order."""
        import umsgpack

        return [umsgpack.packb(c) for c in self.commands]

    def to_html(self, title: str | None = None) -> str:
        """One self-contained HTML document (meshcat's viewer and the scene inlined)."""
        from .html import static_html

        return static_html(self.packed(), self.legend, self.info, title or self.legend.get("title", "powergrasp"))

    def save_html(self, path: str | Path, *, overwrite: bool = False, option: str | None = None) -> int:
        """Write :meth:`to_html` to ``path`` (atomically, :mod:`powergrasp.output`); returns its size in bytes.

        Raises:
            FileExistsError: ``path`` exists (or appears while writing) and ``overwrite`` is false
                (an :class:`~powergrasp.output.OutputExistsError`, also an InputError).
            InputError: ``path`` cannot be written (a folder, a missing folder, a full disk, ...).
        """
        from ..output import check_output, write_output

        check_output(path, option, overwrite)
        return write_output(path, self.to_html().encode("utf-8"), option=option, overwrite=overwrite)

    def send(self, vis: meshcat.Visualizer) -> None:
        """Send every command to a live ``meshcat.Visualizer`` (through its ``window``)."""
        for c in self.commands:
            vis.window.send(_Lowered(c))

    def _repr_html_(self) -> str:  # notebooks
        doc = self.to_html().replace("&", "&amp;").replace('"', "&quot;")
        return (
            '<div style="height: 480px; width: 100%; overflow: hidden; resize: both">'
            f'<iframe srcdoc="{doc}" style="width: 100%; height: 100%; border: none"></iframe></div>'
        )


class _Lowered:
    """A ready command dict posing as a meshcat command object (``lower()``)."""

    def __init__(self, data: dict[str, Any]):
        self.data = data

    def lower(self) -> dict[str, Any]:
        return self.data


# ----------------------------------------------------------------------------- the hand and the object


def _hand_object(hand: HandGeometry) -> tuple[dict[str, Any], dict[str, int]]:
    """One three.js Group (children: one Group per link) sharing each mesh geometry once."""
    visuals = hand.visuals
    geometries: list[dict[str, Any]] = []
    materials: dict[tuple[float, ...], dict[str, Any]] = {}
    mesh_geo: dict[str, dict[str, Any]] = {}
    children = []
    faces_total = 0
    by_link: dict[str, list[Any]] = {}
    for s in visuals.shapes:
        by_link.setdefault(s.link, []).append(s)
    for link, shapes in by_link.items():
        kids = []
        for s in shapes:
            key = tuple(round(float(x), 4) for x in s.rgba)
            if key not in materials:
                materials[key] = three.phong(hex_color(s.rgba), float(s.rgba[3]), shininess=30)
            M = np.asarray(s.origin, dtype=float)
            if s.kind == "mesh":
                if s.mesh not in mesh_geo:
                    md = visuals.meshes[s.mesh]
                    mesh_geo[s.mesh] = three.buffer(md.vertices, md.faces)
                    geometries.append(mesh_geo[s.mesh])
                g = mesh_geo[s.mesh]
                faces_total += len(visuals.meshes[s.mesh].faces)
            else:
                g, inner = three.solid(s.kind, s.size, {"box": 0, "cylinder": 32, "sphere": 24}[s.kind])
                geometries.append(g)
                M = M @ inner
            kids.append({"uuid": uid(), "type": "Mesh", "name": f"{link}:{s.kind}", "geometry": g["uuid"],
                         "material": materials[key]["uuid"], "matrix": colmajor(M)})
        children.append({"uuid": uid(), "type": "Group", "name": link, "matrix": colmajor(hand.placements[link]),
                         "children": kids})
    obj = {
        "metadata": {"version": 4.5, "type": "Object"},
        "geometries": geometries,
        "materials": list(materials.values()),
        "object": {"uuid": uid(), "type": "Group", "name": "hand", "matrix": colmajor(np.eye(4)), "children": children},
    }
    stats = {
        "links_drawn": len(children),
        "shapes": len(visuals.shapes),
        "mesh_instances": sum(1 for s in visuals.shapes if s.kind == "mesh"),
        "meshes_stored": len(mesh_geo),
        "mesh_faces_drawn": faces_total,
        "mesh_faces_stored": int(sum(len(visuals.meshes[k].faces) for k in mesh_geo)),
        "mesh_faces_original": int(sum(visuals.meshes[k].original_faces for k in mesh_geo)),
    }
    return obj, stats


def _add_object(b: Builder, obj: ObjectSpec) -> None:
    """The grasped object at ``ROOT/object``: node transform = its pose, geometry centred in its own frame,
    a translucent surface (``ROOT/object/<object>``) and its outline (``ROOT/object/edges``)."""
    if obj.shape == "mesh":
        from .shapes import object_mesh

        g, inner = three.buffer(*object_mesh(obj)), np.eye(4)
    else:
        g, inner = three.solid(obj.shape, obj.size, {"box": 0, "cylinder": 48, "sphere": 32}[obj.shape])
    mat = b.material(OBJECT_COLOR, OBJECT_OPACITY, depthWrite=False, flatShading=False)
    # renderOrder -1: first of three.js' transparent pass, so the glyphs (made transparent too, opacity 1) are drawn
    # over it and the force arrows inside the object are not dimmed by it.
    b.mesh_object(f"{ROOT}/object", g, mat, inner, name=f"object:{obj.shape}", render_order=-1)
    E = object_edges(obj).reshape(-1, 3)
    geo = {"uuid": uid(), "type": "BufferGeometry",
           "data": {"attributes": {"position": three.pack(E.astype(np.float32).T)}}}
    lmat = {"uuid": uid(), "type": "LineBasicMaterial", "color": OBJECT_EDGE_COLOR, "transparent": True,
            "opacity": 1.0, "depthWrite": False}
    b.set_object(f"{ROOT}/object/edges", {
        "metadata": {"version": 4.5, "type": "Object"},
        "geometries": [geo],
        "materials": [lmat],
        "object": {"uuid": uid(), "type": "LineSegments", "name": "object:edges", "geometry": geo["uuid"],
                   "material": lmat["uuid"], "matrix": colmajor(np.eye(4)), "renderOrder": -1},
    })
    b.transform(f"{ROOT}/object", obj.matrix)
    b.glyphs_transparent = True


# ----------------------------------------------------------------------------- the scene's steps


def _arrow_style(size: float) -> ArrowStyle:
    return ArrowStyle(shaft_radius=0.006 * size, head_radius=0.016 * size, head_length=0.045 * size)


def _add_view(b: Builder, model: GraspGlyphs, options: SceneOptions) -> None:
    """Display scale and centring, the grid under the scene, the initial camera."""
    lay = model.layout
    k = lay.display_scale
    eye = np.asarray(options.view_dir, dtype=float)
    if eye.shape != (3,) or not np.linalg.norm(eye) > 0:
        raise ValueError(f"view_dir must be a nonzero 3-vector, got {options.view_dir!r}")
    b.transform(ROOT, T(p=-k * lay.center, s=k))
    b.transform("/Grid", T(p=[0, 0, k * (lay.lo[2] - lay.center[2])]))
    eye = eye / np.linalg.norm(eye) * 1.05 * k * lay.size
    b.prop("/Cameras/default/rotated/<object>", "position", [float(eye[0]), float(eye[2]), float(-eye[1])])


def _add_contacts(b: Builder, model: GraspGlyphs, st: ArrowStyle) -> None:
    """Per contact: its point, its normal, its friction cone."""
    lay = model.layout
    for c in model.contacts:
        name = safe_name(c.name)
        b.mesh_object(f"{ROOT}/contacts/{name}", three.sphere(POINT_RADIUS * lay.size), b.material(POINT_COLOR),
                      T(p=c.point))
        b.arrow(f"{ROOT}/normals/{name}", c.point, c.normal * lay.normal_length, NORMAL_COLOR, st)
        if not c.cone:
            continue
        b.mesh_object(
            f"{ROOT}/cones/{name}",
            three.cylinder(c.cone_radius, 0.0, lay.cone_height, 32, open_ended=True),
            b.material(CONE_COLOR, CONE_OPACITY, depthWrite=False),
            T(p=[0, lay.cone_height / 2, 0]),
        )
        b.transform(f"{ROOT}/cones/{name}", T(three.frame_y(c.normal), c.point))


def arc_matrix(arc: ArcGlyph, radius: float | None = None, moment: float | None = None) -> np.ndarray:
    """The node transform of an arc drawn at its reference radius: its rotation (by the sign of ``moment``), its
    centre, the scale giving it ``radius`` (default: the glyph's own)."""
    from .glyphs import arc_rotation, arc_scale

    r = arc.radius if radius is None else radius
    R = arc.rotation if moment is None else arc_rotation(arc.normal, moment)
    return T(R, arc.point, arc_scale(r, arc.reference_radius))


def _add_arc(b: Builder, path: str, arc: ArcGlyph, st: ArrowStyle, opacity: float = 1.0) -> None:
    """An arc glyph at ``path`` (nodes path/{arc,head}), drawn at its reference radius and scaled to its radius."""
    ref = arc.reference_radius
    tube_r = min(st.shaft_radius, 0.15 * ref)
    head_r = arc.head_length * st.head_radius / st.head_length
    b.arc(path, arc_matrix(arc), arc_local(ref), ARC_END_TANGENT, hex_color(arc.color), tube_r, head_r,
          arc.head_length, opacity)


def _add_forces(b: Builder, model: GraspGlyphs, st: ArrowStyle) -> None:
    """The force arrows and torsion arcs, the still load's arrow, the uncontrollable modes, the history's load arrow
    (in this order)."""
    for f in model.forces:
        b.arrow(f"{ROOT}/forces/{safe_name(f.contact)}", f.point, f.vector, hex_color(f.color), st)
    for a in model.torsions:
        _add_arc(b, f"{ROOT}/torsion/{safe_name(a.contact)}", a, st)
    if model.load is not None and model.load.still:
        b.arrow(f"{ROOT}/load", model.load.origin, model.load.vector, LOAD_COLOR, st)
    for m in model.modes:
        for contact, point, vec in m.arrows:
            b.arrow(f"{ROOT}/uncontrollable/{m.label}/{safe_name(contact)}", point, vec, m.color, st, opacity=0.9)
        for a in m.arcs:
            _add_arc(b, f"{ROOT}/uncontrollable_torsion/{m.label}/{safe_name(a.contact)}", a, st, opacity=0.9)
    if model.load is not None and not model.load.still:
        b.arrow(f"{ROOT}/load", model.load.origin, model.load.vector, LOAD_COLOR, st)


def _info(model: GraspGlyphs, hand_stats: dict[str, int]) -> dict[str, Any]:
    lay = model.layout
    return {
        "contacts": len(model.contacts),
        "scene_size": lay.size,
        "center": [float(x) for x in lay.center],
        "display_scale": lay.display_scale,
        "cone_height": lay.cone_height,
        "force_scale": model.force_scale,
        "torsion_arcs": len(model.torsions),
        "animation": None,
        "object": None if model.object is None else model.object.shape,
        **hand_stats,
    }


_NO_HAND = {"links_drawn": 0, "shapes": 0, "mesh_instances": 0, "meshes_stored": 0, "mesh_faces_drawn": 0,
            "mesh_faces_stored": 0, "mesh_faces_original": 0}


def build_scene(
    loaded: LoadedGrasp,
    solution: ForceSolution | None = None,
    history: History | None = None,
    analysis: Analysis | None = None,
    *,
    options: SceneOptions = DEFAULT_OPTIONS,
    visuals: HandVisuals | None = None,
) -> Scene:
    """Build the meshcat scene of a grasp.

    Args:
        loaded: A :class:`~powergrasp.loading.LoadedGrasp` (grasp, hand, configuration).
        solution: Optional :class:`~powergrasp.optimize.ForceSolution`: its ``forces`` are drawn, its ``margins``
            (sigma), ``V``, ``torques``, ``feasible`` listed in the legend.
        history: Optional :class:`~powergrasp.control.History` (``times`` (T,), ``forces`` (T, n, 3),
            ``loads`` (T, 6), ``events``), drawn as an animation.
        analysis: The grasp's :class:`~powergrasp.analysis.Analysis` (computed when needed and not given).
        options: :class:`~powergrasp.view.glyphs.SceneOptions`.
        visuals: Pre-loaded visual geometry (default: read from the URDF).

    Returns:
        A :class:`Scene`.
    """
    from .animation import add_history

    hand = hand_geometry(loaded, options.max_faces, visuals) if options.hand else None
    model = grasp_glyphs(loaded, solution, history, analysis, options, hand=hand)
    b = Builder()
    _add_view(b, model, options)
    hand_stats = dict(_NO_HAND)
    if hand is not None and hand.visuals.shapes:
        hand_obj, hand_stats = _hand_object(hand)
        b.set_object(ROOT + "/hand", hand_obj)
    if model.object is not None:
        _add_object(b, model.object)
    st = _arrow_style(model.layout.size)
    _add_contacts(b, model, st)
    _add_forces(b, model, st)
    info = _info(model, hand_stats)
    if model.timeline is not None:
        info["animation"] = add_history(b, model, st, ROOT)
    b.commands.append({"type": "set_property", "path": "/Axes", "property": "visible", "value": True})
    return Scene(b.commands, model.legend, info, () if hand is None else hand.warnings)
