"""meshcat's wire format: three.js geometries, materials, transforms and arrows as plain dictionaries.

The vocabulary :mod:`powergrasp.view.meshcat_scene` and :mod:`powergrasp.view.animation` write with: a
:class:`Builder` collecting commands, three.js primitives (box, cylinder, sphere, indexed buffer geometry),
meshcat's typed-array packing (:func:`pack`, as ``meshcat.geometry.pack_numpy_array``), 4 x 4 transforms in
three.js' column-major order, arrows (a shaft and a head under one node, y along the arrow) and arcs (a tube along
a curve and a head at its end under one node).
"""

from __future__ import annotations

import uuid as _uuid
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["ArrowStyle", "Builder", "T", "arrow_parts", "colmajor", "frame_y", "pack", "quat_xyzw", "safe_name", "tube",
           "uid"]

Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])
"""Rx(+90 deg): three.js cylinders lie along their y axis, URDF cylinders (and the object's) along z."""


def uid() -> str:
    return str(_uuid.uuid4())


def colmajor(M: np.ndarray) -> list[float]:
    """A 4 x 4 matrix in three.js' (column-major) order."""
    return [float(x) for x in np.asarray(M, dtype=float).T.ravel()]


def T(R: np.ndarray | None = None, p: Any = None, s: float | None = None) -> np.ndarray:
    """The 4 x 4 transform of rotation ``R`` scaled by ``s``, then translated by ``p``."""
    M = np.eye(4)
    if R is not None:
        M[:3, :3] = R
    if s is not None:
        M[:3, :3] = M[:3, :3] * s
    if p is not None:
        M[:3, 3] = p
    return M


def frame_y(d: Any) -> np.ndarray:
    """Rotation whose second column (three.js' y axis) is the unit vector ``d``."""
    d = np.asarray(d, dtype=float)
    d = d / np.linalg.norm(d)
    a = np.array([1.0, 0, 0]) if abs(d[0]) < 0.9 else np.array([0, 0, 1.0])
    x = np.cross(d, a)
    x /= np.linalg.norm(x)
    z = np.cross(x, d)
    return np.column_stack([x, d, z])


def quat_xyzw(R: np.ndarray) -> list[float]:
    """three.js quaternion (x, y, z, w) of a rotation matrix."""
    from scipy.spatial.transform import Rotation

    return [float(v) for v in Rotation.from_matrix(R).as_quat()]


def safe_name(name: str) -> str:
    """A contact's name as one meshcat path element (no ``/``, not empty)."""
    return str(name).replace("/", "_") or "_"


_TYPED = {np.dtype(np.float32): ("Float32Array", 0x17), np.dtype(np.uint32): ("Uint32Array", 0x16)}


def pack(a: np.ndarray) -> dict[str, Any]:
    """A (k, N) array as meshcat's typed-array extension (as ``meshcat.geometry.pack_numpy_array``)."""
    import umsgpack

    a = np.asarray(a)
    name, code = _TYPED[a.dtype]
    return {"itemSize": int(a.shape[0]), "type": name, "array": umsgpack.Ext(code, a.tobytes("F")), "normalized": False}


# ----------------------------------------------------------------------------- geometries and materials


def phong(color: int, opacity: float = 1.0, *, shininess: int = 20, transparent: bool | None = None) -> dict[str, Any]:
    """A double-sided, flat-shaded ``MeshPhongMaterial`` (transparent when ``opacity < 1`` unless told)."""
    return {
        "uuid": uid(),
        "type": "MeshPhongMaterial",
        "color": int(color),
        "side": 2,
        "transparent": bool(opacity < 1 if transparent is None else transparent),
        "opacity": float(opacity),
        "flatShading": True,
        "shininess": shininess,
    }


def box(size: Any) -> dict[str, Any]:
    return {"uuid": uid(), "type": "BoxGeometry", "width": size[0], "height": size[1], "depth": size[2]}


def cylinder(r_top: float, r_bottom: float, height: float, segments: int = 24, open_ended: bool = False) -> dict[str, Any]:
    """three.js cylinder (axis y, centred at the origin)."""
    return {
        "uuid": uid(),
        "type": "CylinderGeometry",
        "radiusTop": float(r_top),
        "radiusBottom": float(r_bottom),
        "height": float(height),
        "radialSegments": int(segments),
        "heightSegments": 1,
        "openEnded": bool(open_ended),
    }


def sphere(r: float, segments: int = 16) -> dict[str, Any]:
    return {"uuid": uid(), "type": "SphereGeometry", "radius": float(r), "widthSegments": segments,
            "heightSegments": segments}


def solid(kind: str, size: Any, segments: int) -> tuple[dict[str, Any], np.ndarray]:
    """``(geometry, inner transform)`` of a centred box (full sizes), cylinder (radius, length along z) or sphere."""
    if kind == "box":
        return box(size), np.eye(4)
    if kind == "cylinder":
        return cylinder(size[0], size[0], size[1], segments), Y_TO_Z
    return sphere(size[0], segments), np.eye(4)


def buffer(vertices: np.ndarray, faces: np.ndarray) -> dict[str, Any]:
    """An indexed triangle mesh."""
    return {
        "uuid": uid(),
        "type": "BufferGeometry",
        "data": {
            "attributes": {"position": pack(np.asarray(vertices, dtype=np.float32).T)},
            "index": pack(np.asarray(faces, dtype=np.uint32).T),
        },
    }


def tube(curve: np.ndarray, radius: float, sides: int = 8) -> dict[str, Any]:
    """A tube of ``radius`` along the polyline ``curve`` (k, 3), open at its ends: an indexed mesh whose vertices
    are k rings of ``sides`` points, ring j centred on ``curve[j]`` in the plane normal to the curve there (vertex
    ``j * sides + s``)."""
    C = np.asarray(curve, dtype=float)
    k = C.shape[0]
    D = np.gradient(C, axis=0)
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    a = np.array([0.0, 1.0, 0.0]) if abs(D[0, 1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    ang = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    rings = []
    x = np.cross(D[0], a)
    for j in range(k):  # parallel transport of the ring's frame along the curve (no twist)
        x = x - (x @ D[j]) * D[j]
        x /= np.linalg.norm(x)
        y = np.cross(D[j], x)
        rings.append(C[j] + radius * (np.outer(np.cos(ang), x) + np.outer(np.sin(ang), y)))
    V = np.vstack(rings)
    F = []
    for j in range(k - 1):
        for q in range(sides):
            a0, a1 = j * sides + q, j * sides + (q + 1) % sides
            b0, b1 = a0 + sides, a1 + sides
            F += [(a0, a1, b1), (a0, b1, b0)]
    return buffer(V, np.asarray(F, dtype=np.uint32))


# ----------------------------------------------------------------------------- arrows and the command list


@dataclass(frozen=True)
class ArrowStyle:
    shaft_radius: float
    head_radius: float
    head_length: float


def arrow_parts(length: float, st: ArrowStyle) -> tuple[float, float, float]:
    """(shaft scale along y, head offset, head uniform scale) of an arrow of total ``length``."""
    H = st.head_length
    if length >= H:
        return max(length - H, 1e-9), length - H, 1.0
    return 1e-9, 0.0, max(length / H, 1e-9)


class Builder:
    """Collects meshcat commands."""

    def __init__(self) -> None:
        self.commands: list[dict[str, Any]] = []
        self.glyphs_transparent = False  # True once a translucent object is drawn: glyphs join three.js' transparent pass

    def material(self, color: int, opacity: float = 1.0, **extra: Any) -> dict[str, Any]:
        m = phong(color, opacity, transparent=opacity < 1 or self.glyphs_transparent)
        m.update(extra)
        return m

    def mesh_object(self, path: str, geometry: dict[str, Any], material: dict[str, Any], matrix: np.ndarray | None = None,
                    name: str = "", render_order: int | None = None) -> None:
        obj: dict[str, Any] = {
            "metadata": {"version": 4.5, "type": "Object"},
            "geometries": [geometry],
            "materials": [material],
            "object": {
                "uuid": uid(),
                "type": "Mesh",
                "name": name,
                "geometry": geometry["uuid"],
                "material": material["uuid"],
                "matrix": colmajor(np.eye(4) if matrix is None else matrix),
            },
        }
        if render_order is not None:
            obj["object"]["renderOrder"] = int(render_order)
        self.commands.append({"type": "set_object", "path": path, "object": obj})

    def set_object(self, path: str, obj: dict[str, Any]) -> None:
        self.commands.append({"type": "set_object", "path": path, "object": obj})

    def transform(self, path: str, M: np.ndarray) -> None:
        self.commands.append({"type": "set_transform", "path": path, "matrix": colmajor(M)})

    def prop(self, path: str, key: str, value: Any) -> None:
        self.commands.append({"type": "set_property", "path": path, "property": key, "value": value})

    def arrow(self, path: str, start: Any, vec: Any, color: int, st: ArrowStyle, opacity: float = 1.0) -> None:
        """An arrow from ``start`` along ``vec`` (its full length), as nodes path/{shaft,head}."""
        L = float(np.linalg.norm(vec))
        R = frame_y(vec) if L > 0 else np.eye(3)
        self.transform(path, T(R, start))
        s_len, h_off, h_scale = arrow_parts(L, st)
        mat = self.material(color, opacity)
        self.mesh_object(path + "/shaft", cylinder(st.shaft_radius, st.shaft_radius, 1.0, 12), mat, T(p=[0, 0.5, 0]))
        self.transform(path + "/shaft", np.diag([1.0, s_len, 1.0, 1.0]))
        head = cylinder(0.0, st.head_radius, st.head_length, 16)
        self.mesh_object(path + "/head", head, dict(mat, uuid=uid()), T(p=[0, st.head_length / 2, 0]))
        self.transform(path + "/head", T(p=[0, h_off, 0], s=h_scale))

    def arc(self, path: str, M: np.ndarray, curve: np.ndarray, tangent: Any, color: int, tube_radius: float,
            head_radius: float, head_length: float, opacity: float = 1.0) -> None:
        """A curve with an arrow head, as nodes path/{arc,head} under the node ``path`` of transform ``M``:
        ``curve`` (k, 3) and its direction ``tangent`` at its end are in the node's axes; the head (a cone
        ``head_length`` long) starts at the curve's end and points along ``tangent``."""
        self.transform(path, M)
        mat = self.material(color, opacity)
        self.mesh_object(path + "/arc", tube(curve, tube_radius), mat)
        t = np.asarray(tangent, dtype=float)
        t = t / np.linalg.norm(t)
        head = cylinder(0.0, head_radius, head_length, 16)
        end = np.asarray(curve, dtype=float)[-1]
        self.mesh_object(path + "/head", head, dict(mat, uuid=uid()), T(frame_y(t), end + t * head_length / 2))
