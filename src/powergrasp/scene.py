"""A meshcat scene of a grasp: the hand, the contacts, their normals and friction cones, the forces.

:func:`build_scene` turns a :class:`~powergrasp.loading.LoadedGrasp` (plus,
optionally, a :class:`~powergrasp.optimize.ForceSolution`, a
:class:`~powergrasp.control.History` and an
:class:`~powergrasp.analysis.Analysis`) into a :class:`Scene`: the list of
meshcat commands (``set_object``, ``set_transform``, ``set_property``,
``set_animation``) as plain dictionaries, plus a legend. A scene can be

* written as one self-contained HTML file (:meth:`Scene.save_html`; three.js
  and every command inlined, no server, no network),
* shown in a notebook (``display(scene)``: the same HTML in an iframe),
* sent to a live meshcat viewer (:meth:`Scene.send`).

What is drawn (world frame of the URDF, lengths in the model's units):

* the hand's visual geometry at the grasp's configuration (link placements
  from Pinocchio's frames);
* the grasped object, when the contacts file describes it (``object: {shape,
  size, pose}``): translucent, sand-coloured, drawn before the glyphs so the
  force arrows inside it stay visible;
* each contact point c_i (white sphere) and its normal n_i (blue arrow, into
  the object);
* its friction cone: apex at c_i, axis n_i, half-angle atan(mu_i),
  translucent, of height ``cone_height``;
* with a solution, each force p_i the hand applies to the object as an arrow
  from c_i, of length ``|p_i| * force_scale``, coloured by the margin to
  slipping ``1 - angle(p_i, n_i) / atan(mu_i)`` (1 = along the normal, green;
  0 = on the cone, red; below 0 = slipping, magenta);
* the external load's force at the moment origin (grey arrow);
* optionally the uncontrollable internal-force modes (one colour per column
  of ``Analysis.uncontrollable``; sign arbitrary);
* with a history, the forces (length, direction, colour) and load as an
  animation over time.

Scenes far from unit size are shown magnified or reduced by a power of ten
(``Scene.info["display_scale"]``) so that meshcat's camera frames them.
"""

from __future__ import annotations

import math
import uuid as _uuid
from typing import Any
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .visual import DEFAULT_MAX_FACES, HandVisuals, load_visuals

__all__ = ["Scene", "SceneOptions", "build_scene", "slip_margin", "margin_color", "object_corners", "MODE_COLORS", "OBJECT_COLOR"]

ROOT = "/meshcat/powergrasp"

MODE_COLORS = (0x8E44AD, 0xE67E22, 0x16A085, 0xC0392B, 0x2C3E50, 0xD35400)
"""Colours of the uncontrollable modes u1, u2, ..."""

SERIES_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")
"""Line colours of the contacts in the legend's margin-over-time chart."""

NORMAL_COLOR = 0x1F4FBF
CONE_COLOR = 0x3FA9F5
POINT_COLOR = 0xFFFFFF
LOAD_COLOR = 0x555555
SLIP_COLOR = (0.85, 0.0, 0.85)
OBJECT_COLOR = 0xD2B48C
"""The grasped object: a light sand colour, neutral against the hand's greys and the glyphs' colours."""
OBJECT_OPACITY = 0.4
OBJECT_EDGE_COLOR = 0x6B5A3E


@dataclass(frozen=True)
class SceneOptions:
    """What to draw and at which scale.

    Attributes:
        force_scale: Arrow length per unit of force [length/force]; ``None``
            picks a round number making the largest force about 30 % of the
            scene size.
        cone_height: Height of the friction cones [length]; ``None``: 18 % of
            the scene size.
        uncontrollable: Draw the uncontrollable internal-force modes.
        hand: Draw the hand's visual geometry.
        max_faces: Face budget of one mesh (larger meshes are decimated).
        animation_seconds: Playing time of a history; ``None``: 1 s per 30
            samples, between 4 and 20 s.
        max_frames: Largest number of key frames of an animation (the history
            is subsampled evenly, keeping its last sample).
        view_dir: Direction from the scene's centre to the initial camera
            position (world axes).
        object: Draw the grasped object when the contacts file describes
            its shape (``object: {shape, size, pose}``).
    """

    force_scale: float | None = None
    cone_height: float | None = None
    uncontrollable: bool = False
    hand: bool = True
    max_faces: int = DEFAULT_MAX_FACES
    animation_seconds: float | None = None
    max_frames: int = 300
    view_dir: tuple = (1.0, -0.7, 0.8)
    object: bool = True


@dataclass
class Scene:
    """A grasp scene as meshcat commands.

    Attributes:
        commands: meshcat commands (dicts in meshcat's wire format, before msgpack).
        legend: Structured legend (title, notes, rows per contact, colour scale).
        info: Numbers about the scene (counts, scales) for reports and tests.
        warnings: Problems met while building it (missing meshes, ...).
    """

    commands: list
    legend: dict
    info: dict
    warnings: tuple = ()

    def packed(self) -> list[bytes]:
        """The commands as msgpack messages, in order."""
        import umsgpack

        return [umsgpack.packb(c) for c in self.commands]

    def to_html(self, title: str | None = None) -> str:
        """One self-contained HTML document (meshcat's viewer and the scene inlined)."""
        from .html_export import static_html

        return static_html(self.packed(), self.legend, self.info, title or self.legend.get("title", "powergrasp"))

    def save_html(self, path, *, overwrite: bool = False, option: str | None = None) -> int:
        """Write :meth:`to_html` to ``path`` (atomically, :mod:`powergrasp.output`); returns its size in bytes.

        Raises:
            FileExistsError: ``path`` exists (or appears while writing) and ``overwrite`` is false
                (an :class:`~powergrasp.output.OutputExistsError`, also an InputError).
            InputError: ``path`` cannot be written (a folder, a missing folder, a full disk, ...).
        """
        from .output import check_output, write_output

        check_output(path, option, overwrite)
        return write_output(path, self.to_html().encode("utf-8"), option=option, overwrite=overwrite)

    def send(self, vis) -> None:
        """Send every command to a live ``meshcat.Visualizer`` (or anything with ``window.send``)."""
        window = getattr(vis, "window", vis)
        for c in self.commands:
            window.send(_Lowered(c))

    def _repr_html_(self) -> str:  # notebooks
        doc = self.to_html().replace("&", "&amp;").replace('"', "&quot;")
        return (
            '<div style="height: 480px; width: 100%; overflow: hidden; resize: both">'
            f'<iframe srcdoc="{doc}" style="width: 100%; height: 100%; border: none"></iframe></div>'
        )


class _Lowered:
    """A ready command dict posing as a meshcat command object (``lower()``)."""

    def __init__(self, data: dict):
        self.data = data

    def lower(self) -> dict:
        return self.data


# ----------------------------------------------------------------------------- maths helpers


def slip_margin(force, normal, mu) -> float:
    """Margin to slipping of one contact force: ``1 - angle(p, n) / atan(mu)``.

    1 when p is along the normal, 0 on the friction cone, negative outside it
    (slipping); ``-inf`` for a zero force or ``mu = 0`` with a tangential part.
    """
    p = np.asarray(force, dtype=float)
    n = np.asarray(normal, dtype=float)
    pn = float(np.linalg.norm(p))
    if pn == 0:
        return -math.inf
    ang = math.acos(max(-1.0, min(1.0, float(p @ n) / (pn * np.linalg.norm(n)))))
    half = math.atan(mu)
    if half == 0:
        return 1.0 if ang < 1e-12 else -math.inf
    return 1.0 - ang / half


def margin_color(margin: float) -> tuple[float, float, float]:
    """RGB in [0, 1]: red (0) - yellow (0.5) - green (1); magenta below 0 (slipping)."""
    if not margin >= 0:
        return SLIP_COLOR
    m = min(1.0, float(margin))
    red, yellow, green = np.array([0.9, 0.1, 0.1]), np.array([0.95, 0.85, 0.1]), np.array([0.1, 0.75, 0.2])
    c = red + (yellow - red) * (m / 0.5) if m < 0.5 else yellow + (green - yellow) * ((m - 0.5) / 0.5)
    return (float(c[0]), float(c[1]), float(c[2]))


def _hex(rgb) -> int:
    r, g, b = (int(round(255 * max(0.0, min(1.0, x)))) for x in rgb[:3])
    return (r << 16) | (g << 8) | b


def _nice(x: float) -> float:
    """Largest 1, 2 or 5 times a power of ten not above ``x`` (x > 0)."""
    e = math.floor(math.log10(x))
    for m in (5.0, 2.0, 1.0):
        if m * 10**e <= x * (1 + 1e-12):
            return m * 10**e
    return 10 ** (e - 1) * 5


def _frame_y(d: np.ndarray) -> np.ndarray:
    """Rotation whose second column (three.js' y axis) is the unit vector ``d``."""
    d = np.asarray(d, dtype=float)
    d = d / np.linalg.norm(d)
    a = np.array([1.0, 0, 0]) if abs(d[0]) < 0.9 else np.array([0, 0, 1.0])
    x = np.cross(d, a)
    x /= np.linalg.norm(x)
    z = np.cross(x, d)
    return np.column_stack([x, d, z])


def _T(R=None, p=None, s=None) -> np.ndarray:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if s is not None:
        T[:3, :3] = T[:3, :3] * s
    if p is not None:
        T[:3, 3] = p
    return T


def _quat_xyzw(R: np.ndarray) -> list[float]:
    """three.js quaternion (x, y, z, w) of a rotation matrix."""
    from scipy.spatial.transform import Rotation

    return [float(v) for v in Rotation.from_matrix(R).as_quat()]


# ----------------------------------------------------------------------------- meshcat JSON


def _uid() -> str:
    return str(_uuid.uuid4())


def _colmajor(T: np.ndarray) -> list[float]:
    return [float(x) for x in np.asarray(T, dtype=float).T.ravel()]


_TYPED = {np.dtype(np.float32): ("Float32Array", 0x17), np.dtype(np.uint32): ("Uint32Array", 0x16)}


def _pack(a: np.ndarray) -> dict:
    """A (k, N) array as meshcat's typed-array extension (as ``meshcat.geometry.pack_numpy_array``)."""
    import umsgpack

    a = np.asarray(a)
    name, code = _TYPED[a.dtype]
    return {"itemSize": int(a.shape[0]), "type": name, "array": umsgpack.Ext(code, a.tobytes("F")), "normalized": False}


class _Builder:
    """Collects meshcat commands."""

    def __init__(self):
        self.commands: list[dict] = []
        self.glyphs_transparent = False  # True once a translucent object is drawn: glyphs join three.js' transparent pass

    def material(self, color: int, opacity: float = 1.0, **extra) -> dict:
        m = {
            "uuid": _uid(),
            "type": "MeshPhongMaterial",
            "color": int(color),
            "side": 2,
            "transparent": bool(opacity < 1 or self.glyphs_transparent),
            "opacity": float(opacity),
            "flatShading": True,
            "shininess": 20,
        }
        m.update(extra)
        return m

    def mesh_object(self, path: str, geometry: dict, material: dict, matrix=None, name: str = "", render_order=None) -> None:
        obj: dict[str, Any] = {
            "metadata": {"version": 4.5, "type": "Object"},
            "geometries": [geometry],
            "materials": [material],
            "object": {
                "uuid": _uid(),
                "type": "Mesh",
                "name": name,
                "geometry": geometry["uuid"],
                "material": material["uuid"],
                "matrix": _colmajor(np.eye(4) if matrix is None else matrix),
            },
        }
        if render_order is not None:
            obj["object"]["renderOrder"] = int(render_order)
        self.commands.append({"type": "set_object", "path": path, "object": obj})

    def set_object(self, path: str, obj: dict) -> None:
        self.commands.append({"type": "set_object", "path": path, "object": obj})

    def transform(self, path: str, T: np.ndarray) -> None:
        self.commands.append({"type": "set_transform", "path": path, "matrix": _colmajor(T)})

    def prop(self, path: str, key: str, value) -> None:
        self.commands.append({"type": "set_property", "path": path, "property": key, "value": value})


def _box(size) -> dict:
    return {"uuid": _uid(), "type": "BoxGeometry", "width": size[0], "height": size[1], "depth": size[2]}


def _cylinder(r_top, r_bottom, height, segments=24, open_ended=False) -> dict:
    """three.js cylinder (axis y, centred at the origin)."""
    return {
        "uuid": _uid(),
        "type": "CylinderGeometry",
        "radiusTop": float(r_top),
        "radiusBottom": float(r_bottom),
        "height": float(height),
        "radialSegments": int(segments),
        "heightSegments": 1,
        "openEnded": bool(open_ended),
    }


def _sphere(r, segments=16) -> dict:
    return {"uuid": _uid(), "type": "SphereGeometry", "radius": float(r), "widthSegments": segments, "heightSegments": segments}


def _buffer(vertices: np.ndarray, faces: np.ndarray) -> dict:
    return {
        "uuid": _uid(),
        "type": "BufferGeometry",
        "data": {
            "attributes": {"position": _pack(np.asarray(vertices, dtype=np.float32).T)},
            "index": _pack(np.asarray(faces, dtype=np.uint32).T),
        },
    }


_Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])  # Rx(+90 deg): three's y -> URDF z


def _hand_object(visuals: HandVisuals, placements: dict) -> tuple[dict, dict]:
    """One three.js Group (children: one Group per link) sharing each mesh geometry once."""
    geometries: list[dict] = []
    materials: dict = {}
    mesh_geo: dict = {}
    children = []
    faces_total = 0
    by_link: dict = {}
    for s in visuals.shapes:
        by_link.setdefault(s.link, []).append(s)
    for link, shapes in by_link.items():
        kids = []
        for s in shapes:
            key = tuple(round(float(x), 4) for x in s.rgba)
            if key not in materials:
                materials[key] = {
                    "uuid": _uid(),
                    "type": "MeshPhongMaterial",
                    "color": _hex(s.rgba),
                    "side": 2,
                    "transparent": bool(s.rgba[3] < 1),
                    "opacity": float(s.rgba[3]),
                    "flatShading": True,
                    "shininess": 30,
                }
            M = np.asarray(s.origin, dtype=float)
            if s.kind == "box":
                g = _box(s.size)
                geometries.append(g)
            elif s.kind == "cylinder":
                g = _cylinder(s.size[0], s.size[0], s.size[1], 32)
                geometries.append(g)
                M = M @ _Y_TO_Z
            elif s.kind == "sphere":
                g = _sphere(s.size[0], 24)
                geometries.append(g)
            else:
                if s.mesh not in mesh_geo:
                    md = visuals.meshes[s.mesh]
                    mesh_geo[s.mesh] = _buffer(md.vertices, md.faces)
                    geometries.append(mesh_geo[s.mesh])
                g = mesh_geo[s.mesh]
                faces_total += len(visuals.meshes[s.mesh].faces)
            kids.append(
                {
                    "uuid": _uid(),
                    "type": "Mesh",
                    "name": f"{link}:{s.kind}",
                    "geometry": g["uuid"],
                    "material": materials[key]["uuid"],
                    "matrix": _colmajor(M),
                }
            )
        children.append(
            {"uuid": _uid(), "type": "Group", "name": link, "matrix": _colmajor(placements[link]), "children": kids}
        )
    obj = {
        "metadata": {"version": 4.5, "type": "Object"},
        "geometries": geometries,
        "materials": list(materials.values()),
        "object": {"uuid": _uid(), "type": "Group", "name": "hand", "matrix": _colmajor(np.eye(4)), "children": children},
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


def _shape_corners(s, T_link: np.ndarray, visuals: HandVisuals) -> np.ndarray:
    """World points bounding one shape (for the scene's extent)."""
    if s.kind == "mesh":
        P = visuals.meshes[s.mesh].vertices.astype(float)
        lo, hi = P.min(axis=0), P.max(axis=0)
    elif s.kind == "box":
        hi = np.asarray(s.size, dtype=float) / 2
        lo = -hi
    elif s.kind == "cylinder":
        hi = np.array([s.size[0], s.size[0], s.size[1] / 2])
        lo = -hi
    else:
        hi = np.full(3, s.size[0])
        lo = -hi
    C = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    M = T_link @ np.asarray(s.origin, dtype=float)
    return C @ M[:3, :3].T + M[:3, 3]


def object_corners(obj) -> np.ndarray:
    """The 8 world corners of the bounding box of an :class:`~powergrasp.spec.ObjectSpec` (for the extent)."""
    if obj.shape == "box":
        hi = np.asarray(obj.size, dtype=float) / 2
    elif obj.shape == "cylinder":
        hi = np.array([obj.size[0], obj.size[0], obj.size[1] / 2])
    else:
        hi = np.full(3, float(obj.size[0]))
    C = np.array([[x, y, z] for x in (-hi[0], hi[0]) for y in (-hi[1], hi[1]) for z in (-hi[2], hi[2])])
    M = obj.matrix
    return C @ M[:3, :3].T + M[:3, 3]


def object_description(obj) -> str:
    """``cylinder radius 0.04, length 0.2 (along its z), centre (..), rpy (..)``: the object in words."""
    if obj.shape == "cylinder":
        dims = f"radius {obj.size[0]:.4g}, length {obj.size[1]:.4g} (along its z axis)"
    elif obj.shape == "sphere":
        dims = f"radius {obj.size[0]:.4g}"
    else:
        dims = "size " + " x ".join(f"{x:.4g}" for x in obj.size)
    rpy = "" if not any(obj.pose[3:]) else ", rpy (" + ", ".join(f"{x:.4g}" for x in obj.pose[3:]) + ") rad"
    return f"{obj.shape} {dims}, centre ({', '.join(f'{x:.4g}' for x in obj.pose[:3])}){rpy}"


def object_edges(obj, segments: int = 48) -> np.ndarray:
    """Outline of the object in its own frame, as line segments (k, 2, 3): box edges; cylinder rims and four
    generatrices; sphere equator and two meridians."""
    th = np.linspace(0.0, 2 * np.pi, segments + 1)
    ring = np.column_stack([np.cos(th), np.sin(th), np.zeros_like(th)])

    def polyline(P):
        return np.stack([P[:-1], P[1:]], axis=1)

    if obj.shape == "box":
        h = np.asarray(obj.size, dtype=float) / 2
        C = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float) * h
        return np.array([[C[a], C[c]] for a in range(8) for c in range(a + 1, 8) if bin(a ^ c).count("1") == 1])
    if obj.shape == "cylinder":
        r, half = obj.size[0], obj.size[1] / 2
        segs = [polyline(r * ring + [0, 0, z]) for z in (-half, half)]
        segs.append(np.array([[[r * np.cos(a), r * np.sin(a), -half], [r * np.cos(a), r * np.sin(a), half]]
                              for a in np.arange(4) * np.pi / 2]))
        return np.concatenate(segs)
    r = obj.size[0]
    circles = [ring, ring[:, [0, 2, 1]], ring[:, [2, 0, 1]]]
    return np.concatenate([polyline(r * c) for c in circles])


def _add_object(b: _Builder, obj) -> None:
    """The grasped object at ``ROOT/object``: node transform = its pose, geometry centred in its own frame,
    a translucent surface (``ROOT/object/<object>``) and its outline (``ROOT/object/edges``)."""
    inner = np.eye(4)
    if obj.shape == "box":
        g = _box(obj.size)
    elif obj.shape == "cylinder":
        g = _cylinder(obj.size[0], obj.size[0], obj.size[1], 48)
        inner = _Y_TO_Z  # three.js cylinders lie along y; the object's axis is its z
    else:
        g = _sphere(obj.size[0], 32)
    mat = b.material(OBJECT_COLOR, OBJECT_OPACITY, depthWrite=False, flatShading=False)
    # renderOrder -1: first of three.js' transparent pass, so the glyphs (made transparent too, opacity 1) are drawn
    # over it and the force arrows inside the object are not dimmed by it.
    b.mesh_object(f"{ROOT}/object", g, mat, inner, name=f"object:{obj.shape}", render_order=-1)
    E = object_edges(obj).reshape(-1, 3)
    geo = {"uuid": _uid(), "type": "BufferGeometry", "data": {"attributes": {"position": _pack(E.astype(np.float32).T)}}}
    lmat = {"uuid": _uid(), "type": "LineBasicMaterial", "color": OBJECT_EDGE_COLOR, "transparent": True, "opacity": 1.0,
            "depthWrite": False}
    b.set_object(f"{ROOT}/object/edges", {
        "metadata": {"version": 4.5, "type": "Object"},
        "geometries": [geo],
        "materials": [lmat],
        "object": {"uuid": _uid(), "type": "LineSegments", "name": "object:edges", "geometry": geo["uuid"],
                   "material": lmat["uuid"], "matrix": _colmajor(np.eye(4)), "renderOrder": -1},
    })
    b.transform(f"{ROOT}/object", obj.matrix)
    b.glyphs_transparent = True


# ----------------------------------------------------------------------------- arrows


@dataclass
class _ArrowStyle:
    shaft_radius: float
    head_radius: float
    head_length: float


def _arrow_parts(length: float, st: _ArrowStyle):
    """(shaft scale along y, head offset, head uniform scale) of an arrow of total ``length``."""
    H = st.head_length
    if length >= H:
        return max(length - H, 1e-9), length - H, 1.0
    return 1e-9, 0.0, max(length / H, 1e-9)


def _add_arrow(b: _Builder, path: str, start, vec, color: int, st: _ArrowStyle, opacity: float = 1.0) -> None:
    """An arrow from ``start`` along ``vec`` (its full length), as nodes path/{shaft,head}."""
    L = float(np.linalg.norm(vec))
    R = _frame_y(vec) if L > 0 else np.eye(3)
    b.transform(path, _T(R, start))
    s_len, h_off, h_scale = _arrow_parts(L, st)
    mat = b.material(color, opacity)
    b.mesh_object(path + "/shaft", _cylinder(st.shaft_radius, st.shaft_radius, 1.0, 12), mat, _T(p=[0, 0.5, 0]))
    b.transform(path + "/shaft", np.diag([1.0, s_len, 1.0, 1.0]))
    head = _cylinder(0.0, st.head_radius, st.head_length, 16)
    b.mesh_object(path + "/head", head, dict(mat, uuid=_uid()), _T(p=[0, st.head_length / 2, 0]))
    b.transform(path + "/head", _T(p=[0, h_off, 0], s=h_scale))


def _safe(name: str) -> str:
    return str(name).replace("/", "_") or "_"


# ----------------------------------------------------------------------------- the scene


def build_scene(
    loaded,
    solution=None,
    history=None,
    analysis=None,
    *,
    options: SceneOptions = SceneOptions(),
    visuals: HandVisuals | None = None,
) -> Scene:
    """Build the meshcat scene of a grasp.

    Args:
        loaded: A :class:`~powergrasp.loading.LoadedGrasp` (grasp, hand, configuration).
        solution: Optional force solution: any object with ``forces`` (n, 3)
            (a :class:`~powergrasp.optimize.ForceSolution`); ``margins``
            (n, 3), ``V``, ``torques``, ``feasible`` are shown when present.
        history: Optional controller history (a
            :class:`~powergrasp.control.History`: ``times`` (T,), ``forces``
            (T, n, 3), optionally ``loads`` (T, 6)), drawn as an animation.
        analysis: The grasp's :class:`~powergrasp.analysis.Analysis` (computed
            when needed and not given).
        options: :class:`SceneOptions`.
        visuals: Pre-loaded visual geometry (default: read from the URDF).

    Returns:
        A :class:`Scene`.
    """
    grasp = loaded.grasp
    n = grasp.n
    warnings: list[str] = []
    b = _Builder()

    # --- hand geometry and extent
    pts = [np.asarray(grasp.points, dtype=float)]
    hand_stats = {"links_drawn": 0, "shapes": 0, "mesh_instances": 0, "meshes_stored": 0, "mesh_faces_drawn": 0,
                  "mesh_faces_stored": 0, "mesh_faces_original": 0}
    hand_obj = None
    if options.hand:
        if visuals is None:
            visuals = load_visuals(loaded.hand.source, max_faces=options.max_faces)
        warnings += list(visuals.warnings)
        links = [lk for lk in visuals.links]
        known = set(loaded.hand.links)
        missing = [lk for lk in links if lk not in known]
        if missing:
            warnings.append(f"{visuals.source}: links {missing} have no Pinocchio frame; not drawn")
        from .visual import link_placements

        placements = link_placements(loaded.hand, loaded.q, [lk for lk in links if lk in known])
        shapes = [s for s in visuals.shapes if s.link in placements]
        vis2 = HandVisuals(visuals.source, tuple(shapes), visuals.meshes, visuals.warnings)
        if shapes:
            hand_obj, hand_stats = _hand_object(vis2, placements)
            for s in shapes:
                pts.append(_shape_corners(s, placements[s.link], vis2))
    obj = getattr(getattr(loaded, "spec", None), "object", None) if options.object else None
    if obj is not None:
        pts.append(object_corners(obj))
    P = np.vstack(pts) if pts else np.zeros((1, 3))
    lo, hi = P.min(axis=0), P.max(axis=0)
    center = (lo + hi) / 2
    size = float(np.linalg.norm(hi - lo))
    if not size > 0:
        size = 1.0
    # Display scale: a power of ten bringing the scene to a few units across.
    k = 1.0 if 0.5 <= size <= 20 else 10.0 ** (-round(math.log10(size / 3.0)))
    b.transform(ROOT, _T(p=-k * center, s=k))
    b.transform("/Grid", _T(p=[0, 0, k * (lo[2] - center[2])]))
    eye = np.asarray(options.view_dir, dtype=float)
    if eye.shape != (3,) or not np.linalg.norm(eye) > 0:
        raise ValueError(f"view_dir must be a nonzero 3-vector, got {options.view_dir!r}")
    eye = eye / np.linalg.norm(eye) * 1.05 * k * size
    b.prop("/Cameras/default/rotated/<object>", "position", [float(eye[0]), float(eye[2]), float(-eye[1])])
    if hand_obj is not None:
        b.set_object(ROOT + "/hand", hand_obj)
    if obj is not None:
        _add_object(b, obj)

    # --- contacts, normals, cones
    L = size
    st = _ArrowStyle(shaft_radius=0.006 * L, head_radius=0.016 * L, head_length=0.045 * L)
    cone_h = float(options.cone_height) if options.cone_height is not None else 0.18 * L
    normal_len = 0.12 * L
    for i in range(n):
        name = _safe(grasp.contact_names[i])
        c = np.asarray(grasp.points[i], dtype=float)
        nv = np.asarray(grasp.normals[i], dtype=float)
        b.mesh_object(f"{ROOT}/contacts/{name}", _sphere(0.014 * L), b.material(POINT_COLOR), _T(p=c))
        _add_arrow(b, f"{ROOT}/normals/{name}", c, nv * normal_len, NORMAL_COLOR, st)
        r = cone_h * float(grasp.mu[i])
        b.mesh_object(
            f"{ROOT}/cones/{name}",
            _cylinder(r, 0.0, cone_h, 32, open_ended=True),
            b.material(CONE_COLOR, 0.28, depthWrite=False),
            _T(p=[0, cone_h / 2, 0]),
        )
        b.transform(f"{ROOT}/cones/{name}", _T(_frame_y(nv), c))

    legend: dict[str, Any] = {
        "title": f"powergrasp: {Path(str(grasp.meta.get('urdf', loaded.hand.source))).name} + "
        f"{Path(str(grasp.meta.get('contacts', loaded.spec.source))).name}",
        "notes": [],
        "contacts": [],
        "color_scale": None,
        "modes": [],
        "scales": [],
        "object": None,
    }
    notes = legend["notes"]
    notes.append("Lengths in the model's units (the URDF's), forces in the contacts file's units.")
    notes.append(
        f"White spheres: contact points; blue arrows: normals n_i (into the object); translucent cones: friction cones "
        f"(half-angle atan(mu)), drawn {cone_h:.3g} long."
    )
    legend["scales"].append(f"friction cones drawn {cone_h:.3g} long (length units)")
    if obj is not None:
        legend["object"] = {"shape": obj.shape, "size": list(obj.size), "pose": list(obj.pose), "color": "#%06x" % OBJECT_COLOR,
                            "text": object_description(obj)}
        notes.append(
            f"Translucent sand-coloured shape: the grasped object as the contacts file's object: describes it, "
            f"{object_description(obj)} (drawing only: the analysis uses the contacts, not this shape)."
        )
    if k != 1:
        notes.append(f"Shown magnified x{k:g} (display only).")
        legend["scales"].append(f"display magnified x{k:g}")

    # --- forces
    forces = None
    if solution is not None:
        forces = np.asarray(solution.forces, dtype=float).reshape(n, 3)
    hist_forces = None
    if history is not None:
        hist_forces = np.asarray(history.forces, dtype=float).reshape(-1, n, 3)
        if forces is None:
            forces = hist_forces[-1]
    fscale = None
    if forces is not None:
        all_f = forces if hist_forces is None else np.concatenate([forces[None], hist_forces])
        fmax = float(np.max(np.linalg.norm(all_f, axis=-1))) if all_f.size else 0.0
        loads_seen = [grasp.load] if grasp.load is not None else []
        if solution is not None and getattr(solution, "load", None) is not None:
            loads_seen.append(solution.load)
        if history is not None and getattr(history, "loads", None) is not None:
            loads_seen.append(history.loads)
        for w in loads_seen:
            w = np.asarray(w, dtype=float).reshape(-1, 6)
            fmax = max(fmax, float(np.max(np.linalg.norm(w[:, :3], axis=1))))
        if options.force_scale is not None:
            fscale = float(options.force_scale)
        else:
            fscale = _nice(0.3 * L / fmax) if fmax > 0 else 1.0
        margins_sig = getattr(solution, "margins", None) if solution is not None else None
        for i in range(n):
            name = _safe(grasp.contact_names[i])
            p = forces[i]
            m = slip_margin(p, grasp.normals[i], float(grasp.mu[i]))
            _add_arrow(b, f"{ROOT}/forces/{name}", grasp.points[i], p * fscale, _hex(margin_color(m)), st)
            row = {
                "contact": grasp.contact_names[i],
                "force": [float(x) for x in p],
                "magnitude": float(np.linalg.norm(p)),
                "normal_force": float(p @ grasp.normals[i]),
                "slip_margin": None if not math.isfinite(m) else float(m),
                "color": "#%06x" % _hex(margin_color(m)),
            }
            if margins_sig is not None:
                row["sigma"] = [float(x) for x in np.asarray(margins_sig, dtype=float).reshape(n, 3)[i]]
            legend["contacts"].append(row)
        legend["scales"].insert(0, f"force arrows: 1 force unit = {fscale:g} length units")
        legend["color_scale"] = {
            "stops": ["#%06x" % _hex(margin_color(x)) for x in (0.0, 0.25, 0.5, 0.75, 1.0)],
            "slip": "#%06x" % _hex(SLIP_COLOR),
        }
        notes.append(
            f"Arrows from each contact: the force p_i the hand applies to the object; length = |p_i| x {fscale:g} "
            f"(length units per force unit: 1 force unit is drawn {fscale:g} long). Colour: margin to slipping "
            "1 - angle(p_i, n_i)/atan(mu_i): green 1 (along the normal), yellow 0.5, red 0 (on the cone), magenta < 0 "
            "(outside the cone: slipping)."
        )
        if solution is not None:
            extra = []
            for attr in ("feasible", "converged", "V", "iterations"):
                if hasattr(solution, attr):
                    v = getattr(solution, attr)
                    extra.append(f"{attr} = {v:.6g}" if isinstance(v, float) else f"{attr} = {v}")
            if hasattr(solution, "torques"):
                tq = np.asarray(solution.torques, dtype=float).ravel()
                extra.append("torques: " + ", ".join(f"{j} = {v:.4g}" for j, v in zip(grasp.joint_names, tq)))
            if extra:
                notes.append("Solution: " + "; ".join(extra) + ".")
    load = None
    if solution is not None and getattr(solution, "load", None) is not None:
        load = np.asarray(solution.load, dtype=float)
    elif grasp.load is not None:
        load = np.asarray(grasp.load, dtype=float)
    if load is not None and fscale is not None and np.linalg.norm(load[:3]) > 0:
        _add_arrow(b, f"{ROOT}/load", grasp.origin, load[:3] * fscale, LOAD_COLOR, st)
        notes.append(
            f"Grey arrow: the load's force ({', '.join(f'{x:.3g}' for x in load[:3])}) at the moment origin, same scale "
            "(its moment is not drawn)."
        )

    # --- uncontrollable internal forces
    if options.uncontrollable:
        if analysis is None:
            from .analysis import analyze

            analysis = analyze(grasp)
        U = np.asarray(analysis.uncontrollable, dtype=float)
        if U.shape[1] == 0:
            notes.append("Every internal force is controllable (g = h): no uncontrollable mode to draw.")
        for kk in range(U.shape[1]):
            color = MODE_COLORS[kk % len(MODE_COLORS)]
            drawn = []
            for i in range(n):
                v = U[3 * i : 3 * i + 3, kk]
                if np.linalg.norm(v) < 1e-6:
                    continue
                _add_arrow(b, f"{ROOT}/uncontrollable/u{kk + 1}/{_safe(grasp.contact_names[i])}", grasp.points[i],
                           v * 0.3 * L, color, st, opacity=0.9)
                drawn.append(grasp.contact_names[i])
            legend["modes"].append({"mode": f"u{kk + 1}", "color": "#%06x" % color, "contacts": drawn})
        if U.shape[1]:
            notes.append(
                f"Uncontrollable internal-force modes u1..u{U.shape[1]} (g - h = {U.shape[1]}; columns of an orthonormal "
                f"basis, sign arbitrary): arrow = the mode's force at the contact x {0.3 * L:.3g}."
            )

    info = {
        "contacts": n,
        "scene_size": size,
        "center": [float(x) for x in center],
        "display_scale": k,
        "cone_height": cone_h,
        "force_scale": fscale,
        "animation": None,
        "object": None if obj is None else obj.shape,
        **hand_stats,
    }

    # --- animation of a history
    if history is not None:
        assert hist_forces is not None and fscale is not None
        info["animation"] = _add_history(b, grasp, history, hist_forces, fscale, st, options, legend, solution is not None)

    b.commands.append({"type": "set_property", "path": "/Axes", "property": "visible", "value": True})
    return Scene(b.commands, legend, info, tuple(warnings))


def _add_history(b: _Builder, grasp, history, F: np.ndarray, fscale: float, st: _ArrowStyle, options: SceneOptions, legend,
                 solution_given: bool = False):
    """Key frames of the forces (and the load's force) over time."""
    times = np.asarray(history.times, dtype=float).ravel()
    T = len(times)
    if T == 0:
        return None
    idx = np.unique(np.linspace(0, T - 1, min(T, options.max_frames)).round().astype(int))
    t0, t1 = float(times[0]), float(times[-1])
    span = t1 - t0
    dur = options.animation_seconds
    if dur is None:
        dur = min(max(T / 30.0, 4.0), 20.0)
    keyt = [float((times[j] - t0) / span * dur) if span > 0 else float(dur * q / max(len(idx) - 1, 1)) for q, j in enumerate(idx)]
    anims = []

    def arrow_tracks(path, start, vecs, colors):
        pos, quat, sscale, hpos, hscale, col = [], [], [], [], [], []
        for t, v, cval in zip(keyt, vecs, colors):
            Lv = float(np.linalg.norm(v))
            R = _frame_y(v) if Lv > 0 else np.eye(3)
            s_len, h_off, h_s = _arrow_parts(Lv, st)
            pos.append({"time": t, "value": [float(x) for x in start]})
            quat.append({"time": t, "value": _quat_xyzw(R)})
            sscale.append({"time": t, "value": [1.0, s_len, 1.0]})
            hpos.append({"time": t, "value": [0.0, h_off, 0.0]})
            hscale.append({"time": t, "value": [h_s, h_s, h_s]})
            if cval is not None:
                col.append({"time": t, "value": [float(x) for x in cval]})

        def clip(tracks):
            return {"fps": 1.0, "name": "default", "tracks": tracks}

        anims.append({"path": path, "clip": clip([
            {"name": ".position", "type": "vector3", "keys": pos},
            {"name": ".quaternion", "type": "quaternion", "keys": quat},
        ])})
        anims.append({"path": path + "/shaft", "clip": clip([{"name": ".scale", "type": "vector3", "keys": sscale}])})
        anims.append({"path": path + "/head", "clip": clip([
            {"name": ".position", "type": "vector3", "keys": hpos},
            {"name": ".scale", "type": "vector3", "keys": hscale},
        ])})
        if col:
            for part in ("shaft", "head"):
                anims.append({"path": f"{path}/{part}/<object>", "clip": clip([
                    {"name": ".material.color", "type": "color", "keys": col}])})

    series = []
    for i in range(grasp.n):
        name = _safe(grasp.contact_names[i])
        vecs = [F[j, i] * fscale for j in idx]
        margins = [slip_margin(F[j, i], grasp.normals[i], float(grasp.mu[i])) for j in idx]
        colors = [margin_color(m) for m in margins]
        arrow_tracks(f"{ROOT}/forces/{name}", grasp.points[i], vecs, colors)
        series.append({
            "contact": grasp.contact_names[i],
            "color": SERIES_COLORS[i % len(SERIES_COLORS)],
            "values": [float(m) if math.isfinite(m) else None for m in margins],
        })
    legend["timeseries"] = {"seconds": float(dur), "times": keyt, "t0": t0, "t1": t1, "series": series}
    loads = getattr(history, "loads", None)
    has_load_arrow = any(c.get("path") == f"{ROOT}/load" for c in b.commands)
    if loads is not None and np.asarray(loads).size:
        Ld = np.asarray(loads, dtype=float).reshape(T, 6)
        if not has_load_arrow and np.any(np.linalg.norm(Ld[:, :3], axis=1) > 0):
            _add_arrow(b, f"{ROOT}/load", grasp.origin, Ld[-1, :3] * fscale, LOAD_COLOR, st)
            has_load_arrow = True
        if has_load_arrow:
            arrow_tracks(f"{ROOT}/load", grasp.origin, [Ld[j, :3] * fscale for j in idx], [None] * len(idx))
    b.commands.append({
        "type": "set_animation",
        "animations": anims,
        "options": {"play": True, "repetitions": 1000},
        "path": "",
    })
    legend["notes"].append(
        f"Animation: the controller history, {T} samples from t = {t0:.4g} to {t1:.4g} (time units of the history) "
        f"played in {dur:.3g} s, {len(idx)} key frames (meshcat menu: Animations). The chart shows each contact's "
        f"slip margin over time{'' if solution_given else '; the table and the still arrows show the last sample'}."
    )
    events = tuple(getattr(history, "events", ()) or ())
    if events:
        legend["notes"].append("Events: " + "; ".join(str(e) for e in events[:6]) + (" ..." if len(events) > 6 else ""))
    return {"samples": T, "key_frames": len(idx), "seconds": dur, "t0": t0, "t1": t1, "tracks_paths": len(anims)}
