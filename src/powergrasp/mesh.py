"""Mesh objects: a triangle mesh file (OBJ, STL, PLY, glTF/GLB, DAE through trimesh) placed in the world.

The reader module of object meshes: :func:`read_mesh` reads at most :data:`MAX_MESH_BYTES` bytes of the file
(like :func:`powergrasp.files.read_text`: a missing, special, huge or unreadable file is one
:class:`~powergrasp.errors.InputError` naming the file and field, exit code 2), parses it with trimesh and
multiplies it by ``scale`` about the mesh origin. :class:`MeshShape` is the scaled mesh split into its connected
bodies, each a coal collision geometry: a convex body (the pieces of a convex decomposition, a triangulated
primitive) is a ``coal.Convex`` (GJK/EPA: exact signed distances); any other body a BVH of its triangles (exact
distances; the penetration depth of a link that enters it is the distance to its nearest triangle).
:class:`MeshObject` is a shape placed by a 4x4 pose.

Distances are exact queries on the triangles: every link shape is tested against each body whose bounding box
lies within the tolerance of the shape's bounding sphere (the others cannot be nearer). The contact point is the
object's witness point (on the mesh surface); the normal is the surface normal there, pointing into the object:
on a face the face's normal, at an edge or a vertex the direction from the link's witness point (which lies in
the normal cone). A mesh that is not watertight has no inside: :attr:`MeshShape.warnings` says so (penetration
depths and normals then follow the faces' winding).

The bodies are tested separately: the surface of a union of overlapping bodies (a convex decomposition) is
approximated by the bodies' own surfaces, so a link touching two pieces where they overlap gives the nearer one.
"""

from __future__ import annotations

import io
import math
import os
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from . import files
from .errors import InputError

__all__ = ["MAX_MESH_BYTES", "MESH_SUFFIXES", "MeshShape", "MeshObject", "read_mesh", "mesh_shape", "half_extent",
           "half_extents", "bounding_radius"]

MAX_MESH_BYTES = 256 * 1024 * 1024
"""The largest object mesh file read [bytes]."""

MESH_SUFFIXES = {".obj": "obj", ".stl": "stl", ".ply": "ply", ".gltf": "gltf", ".glb": "glb", ".dae": "dae",
                 ".off": "off"}
"""The mesh file types read (by the name's extension, case-insensitive)."""

MAX_FACES = 2_000_000
"""The most triangles an object mesh may have."""


def _read_bytes(path: Path, shown: str, field: str | None) -> bytes:
    """At most :data:`MAX_MESH_BYTES` bytes of a regular file (:func:`powergrasp.files.read_bytes`), not empty."""
    data = files.read_bytes(path, kind="mesh file", max_bytes=MAX_MESH_BYTES, source=shown, field=field)
    if not data.strip():
        raise InputError("is empty: not a mesh", file=shown, field=field)
    return data


def read_mesh(path: str | os.PathLike[str], scale=1.0, *, field: str | None = "object.mesh",
              source: str | None = None) -> Any:
    """The ``trimesh.Trimesh`` of a mesh file (all its parts as one mesh), multiplied by ``scale``.

    Args:
        path: The file (its extension chooses the format: :data:`MESH_SUFFIXES`).
        scale: A number or 3 numbers (per axis), about the mesh origin.
        field: The field the messages name.
        source: The file's name in messages (default ``str(path)``).

    Raises:
        InputError: missing, unreadable, too large, not a mesh trimesh can read, no triangles, non-finite vertices.
    """
    import trimesh

    p = Path(path)
    shown = str(path) if source is None else source
    kind = MESH_SUFFIXES.get(p.suffix.lower())
    if kind is None:
        raise InputError(f"unknown mesh format '{p.suffix or '(no extension)'}'", file=shown, field=field,
                         hint="valid: " + ", ".join(MESH_SUFFIXES))
    data = _read_bytes(p, shown, field)
    try:
        resolver = trimesh.resolvers.FilePathResolver(str(p.parent))
        mesh = trimesh.load(io.BytesIO(data), file_type=kind, force="mesh", resolver=resolver)
    except Exception as exc:  # trimesh raises many kinds on unreadable files
        raise InputError(f"not a readable {kind.upper()} mesh ({type(exc).__name__}: {exc})", file=shown,
                         field=field) from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError("has no triangles", file=shown, field=field)
    if len(mesh.faces) > MAX_FACES:
        raise InputError(f"has {len(mesh.faces):,} triangles; at most {MAX_FACES:,} are supported", file=shown,
                         field=field)
    if not np.all(np.isfinite(mesh.vertices)):
        raise InputError("has vertices that are not finite numbers", file=shown, field=field)
    s = np.broadcast_to(np.asarray(scale, dtype=float), (3,))
    if not np.all(np.isfinite(s)) or np.any(s <= 0):
        raise InputError(f"must be > 0, got {scale}", file=shown, field="object.scale")
    mesh = mesh.copy()
    mesh.apply_transform(np.diag([s[0], s[1], s[2], 1.0]))
    return mesh


@dataclass(frozen=True)
class _Body:
    """One connected body of a mesh: its coal geometry, bounding box (object frame) and whether it is convex."""

    geometry: Any = field(repr=False)
    lo: np.ndarray = field(repr=False)
    hi: np.ndarray = field(repr=False)
    convex: bool
    mesh: Any = field(repr=False)


def _coal_body(body: Any) -> Any:
    """A coal geometry of one body: its convex hull when the body is convex, else a BVH of its triangles."""
    import coal

    if body.is_convex:
        pts = coal.StdVec_Vec3s()
        pts.extend([v for v in np.asarray(body.vertices, dtype=float)])
        return coal.Convex.convexHull(pts, False, None), True
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(body.faces), len(body.vertices))
    bvh.addVertices(np.asarray(body.vertices, dtype=float))
    bvh.addTriangles(np.asarray(body.faces, dtype=np.int64))
    bvh.endModel()
    return bvh, False


@dataclass(frozen=True)
class MeshShape:
    """A scaled mesh in its own frame, split into bodies for exact distance queries.

    Attributes:
        source: The file (for messages).
        mesh: The whole ``trimesh.Trimesh`` (scaled; drawing, watertightness).
        bodies: Its connected bodies as coal geometries.
        watertight: Every edge is shared by exactly two faces (the mesh has an inside).
        warnings: Doubtful but usable content (not watertight).
    """

    source: str
    mesh: Any = field(repr=False)
    bodies: tuple[_Body, ...] = field(repr=False)
    watertight: bool
    warnings: tuple[str, ...] = ()
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    lo: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)), repr=False)  # (k, 3) the bodies' boxes
    hi: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)), repr=False)

    @classmethod
    def from_trimesh(cls, mesh: Any, source: str = "<mesh>", scale=(1.0, 1.0, 1.0)) -> "MeshShape":
        """Split ``mesh`` into bodies (outward normals made consistent where the mesh is closed)."""
        mesh = mesh.copy()
        watertight = bool(mesh.is_watertight)
        warnings: list[str] = []
        if watertight:
            mesh.fix_normals()  # consistent winding, outward faces
        else:
            warnings.append(f"{source}: the mesh is not watertight (open edges): it has no inside, so penetration "
                            "depths and the side the normals point to follow the faces' winding")
        parts = mesh.split(only_watertight=False) if len(mesh.faces) else [mesh]
        bodies = []
        for part in parts or [mesh]:
            geom, convex = _coal_body(part)
            lo, hi = np.asarray(part.bounds, dtype=float)
            bodies.append(_Body(geom, lo, hi, convex, part))
        lo = np.array([b.lo for b in bodies]).reshape(-1, 3)
        hi = np.array([b.hi for b in bodies]).reshape(-1, 3)
        sc = tuple(float(x) for x in np.broadcast_to(np.asarray(scale, dtype=float), (3,)))
        return cls(source, mesh, tuple(bodies), watertight, tuple(warnings), sc, lo, hi)  # type: ignore[arg-type]

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) bounding box of the mesh in its own frame."""
        return np.asarray(self.mesh.bounds, dtype=float)


def mesh_shape(path: str | os.PathLike[str], scale=1.0, *, field: str | None = "object.mesh",
               source: str | None = None) -> MeshShape:
    """:func:`read_mesh` then :meth:`MeshShape.from_trimesh`."""
    shown = str(path) if source is None else source
    return MeshShape.from_trimesh(read_mesh(path, scale, field=field, source=shown), shown, scale)


def half_extent(kind: str, size, R: np.ndarray, vertices: np.ndarray | None = None) -> np.ndarray:
    """Half sizes (3,) of the axis-aligned box around a shape centred at its origin and rotated by ``R``.

    ``kind``/``size``: a URDF geometry (box full sizes, cylinder (radius, length) along its z, sphere (radius,));
    a mesh gives its ``vertices`` (shape frame). (:func:`half_extents` of one shape.)
    """
    return half_extents(kind, np.asarray(size, dtype=float).reshape(1, -1), np.asarray(R, dtype=float)[None],
                        None if vertices is None else [vertices])[0]


def half_extents(kind: str, sizes: np.ndarray | None, R: np.ndarray, vertices=None) -> np.ndarray:
    """:func:`half_extent` (k, 3) of k shapes of one ``kind`` at once: ``sizes`` (k, len(size)), rotations ``R``
    (k, 3, 3); a mesh (``sizes`` unused) gives the vertices of each (a list of k arrays, or ``None``: unknown extent,
    ``inf``)."""
    R = np.asarray(R, dtype=float)
    k = R.shape[0]
    if kind == "sphere":
        return np.repeat(np.asarray(sizes, dtype=float)[:, :1], 3, axis=1)
    if kind == "box":
        return (np.abs(R) @ (0.5 * np.asarray(sizes, dtype=float))[:, :, None])[:, :, 0]
    if kind == "cylinder":
        u = R[:, :, 2]
        sz = np.asarray(sizes, dtype=float)
        # np.clip(1 - u u, 0, 1) as minimum(maximum(.)): the same numbers, a tenth of the time
        return 0.5 * sz[:, 1:2] * np.abs(u) + sz[:, 0:1] * np.sqrt(np.minimum(np.maximum(1.0 - u * u, 0.0), 1.0))
    out = np.full((k, 3), np.inf)
    for i, v in enumerate(vertices or ()):
        if v is not None and len(v):
            out[i] = np.abs(np.asarray(v, dtype=float) @ R[i].T).max(axis=0)
    return out


def bounding_radius(kind: str, size, vertices: np.ndarray | None = None) -> float:
    """The radius of a ball about a shape's origin that holds the shape (``inf`` when unknown): every half size of
    :func:`half_extent` is at most this, whatever the rotation."""
    if kind == "sphere":
        return float(size[0])
    if kind == "box":
        return 0.5 * float(np.linalg.norm(np.asarray(size, dtype=float)))
    if kind == "cylinder":
        return float(np.hypot(float(size[0]), 0.5 * float(size[1])))
    if vertices is not None and len(vertices):
        return float(np.sqrt((np.asarray(vertices, dtype=float) ** 2).sum(axis=1).max()))
    return math.inf


def _box_gap(c: list, a: list, lo: list, hi: list) -> float:
    """The distance between the box ``c +- a`` and the box ``[lo, hi]`` (3 floats each), computed as the array
    expression of :meth:`MeshObject.nearest` computes it: ``sqrt(sum(max(0, max(lo - (c + a), (c - a) - hi))^2))``
    left to right, each operation correctly rounded: the same number."""
    s = 0.0
    for k in range(3):
        g = max(0.0, max(lo[k] - (c[k] + a[k]), (c[k] - a[k]) - hi[k]))
        s += g * g
    return math.sqrt(s)


@lru_cache(maxsize=1)
def _point() -> Any:
    """A coal sphere of radius 0 (point queries)."""
    import coal

    return coal.Sphere(0.0)


def _transform(R, t):
    import coal

    return coal.Transform3s(np.asarray(R, dtype=float), np.asarray(t, dtype=float))


class _Scratch:
    """The coal objects a distance query fills: the shape's placement, its centre's (identity rotation, for the
    point query of a ball), and the results (the best one so far, the one filled next, the point query's).

    Made once per search and reused shape after shape: a placement set from ``(R, t)`` holds the numbers
    ``Transform3s(R, t)`` holds, and a cleared ``DistanceResult`` is a new one (coal's ``clear`` and constructor
    set the same fields), so the answers are the same bits as with new objects per query, minus their cost."""

    __slots__ = ("shape", "centre", "first", "second", "probe")

    def __init__(self) -> None:
        import coal

        self.shape = coal.Transform3s()
        self.centre = coal.Transform3s()  # the identity rotation (np.eye(3)'s numbers); its translation set per use
        self.first, self.second, self.probe = coal.DistanceResult(), coal.DistanceResult(), coal.DistanceResult()


@dataclass(frozen=True)
class MeshObject:
    """A mesh placed in the world.

    Attributes:
        shape: The scaled mesh.
        pose: 4x4 placement of the mesh frame in the world.
    """

    shape: MeshShape
    pose: np.ndarray = field(repr=False)

    kind = "mesh"

    @property
    def center(self) -> np.ndarray:
        """The mesh frame's origin in the world."""
        return np.asarray(self.pose, dtype=float)[:3, 3].copy()

    def _local(self, point) -> np.ndarray:
        T = np.asarray(self.pose, dtype=float)
        return T[:3, :3].T @ (np.asarray(point, dtype=float) - T[:3, 3])

    @cached_property
    def _placed(self) -> tuple[np.ndarray, Any, Any, tuple[float, float, float]]:
        """The pose as an array, as a coal transform, a distance request, and the sizes :meth:`candidates` takes of
        the pose's translation and of the bodies' boxes (made once per placed mesh)."""
        import coal

        T = np.asarray(self.pose, dtype=float)
        sh = self.shape
        sizes = (float(np.abs(T[:3, 3]).max()), float(np.abs(sh.lo).max(initial=0.0)),
                 float(np.abs(sh.hi).max(initial=0.0)))
        return T, _transform(T[:3, :3], T[:3, 3]), coal.DistanceRequest(), sizes

    def candidates(self, centres: np.ndarray, radii: np.ndarray, reach: float) -> np.ndarray:
        """(shapes, bodies) mask of the bodies whose bounding box may lie within ``reach`` of a shape held in the ball
        of radius ``radii[s]`` about the world point ``centres[s]`` (:func:`bounding_radius`); the others are beyond
        ``reach`` of the shape's bounding box, so :meth:`nearest` skips them anyway (every shape tested at once; a
        margin of 1e-9 of the coordinates' size covers the rounding)."""
        T, _T, _req, (t_size, lo_size, hi_size) = self._placed
        X = np.asarray(centres, dtype=float).reshape(-1, 3)
        C = (X - T[:3, 3]) @ T[:3, :3]  # the centres in the mesh frame
        r = np.asarray(radii, dtype=float).reshape(-1, 1, 1)
        sh = self.shape
        lo, hi = sh.lo[None], sh.hi[None]
        d = np.maximum(0.0, np.maximum(lo - (C[:, None] + r), (C[:, None] - r) - hi))
        gaps = np.sqrt((d * d).sum(axis=2))
        finite = r[np.isfinite(r)]
        size = max(float(np.abs(X).max(initial=0.0)), t_size, float(np.abs(C).max(initial=0.0)), lo_size, hi_size,
                   float(finite.max(initial=0.0)), abs(float(reach)))
        return gaps <= reach + 1e-9 * size

    def nearest(self, geometry: Any, R: np.ndarray, t: np.ndarray, half: Any, reach: float,
                bodies: np.ndarray | None = None, ball: float | None = None, points_within: float | None = None,
                scratch: _Scratch | None = None):
        """Exact distance from a shape (coal geometry placed at ``(R, t)`` in the world) to the mesh.

        Args:
            half: ``half(R_local)``: the half sizes (3,) of the shape's bounding box about ``t`` along the axes of
                a frame in which the shape's rotation is ``R_local`` (:func:`half_extent`).
            reach: Bodies whose bounding box is farther than this from the shape's are skipped (their distance
                exceeds it).
            bodies: The indices of the bodies to consider (default all): those :meth:`candidates` keeps (the
                others are beyond ``reach``: the same result).
            ball: The radius of a ball about ``t`` holding the shape (:func:`bounding_radius`), for a shape whose
                exact query is costly (a link mesh): a body farther than ``reach + ball`` from ``t`` (a point query,
                with a margin of 1e-3 of ``ball + reach`` for the solver's tolerance) is beyond ``reach`` and skipped.
            points_within: Only a distance at most this gets its points and normal (the others: ``None``, for a
                caller that needs them only then; default: always).
            scratch: Coal objects to fill (:class:`_Scratch`, kept by a caller querying many times; default new ones).

        Returns:
            ``(distance, witness point on the shape, point on the mesh, unit normal into the object)`` in the
            world (distance < 0: penetration), or ``None`` when every body is beyond ``reach`` (its bounding box, or
            with ``ball`` its distance).
        """
        T = self._placed[0]
        c = T[:3, :3].T @ (np.asarray(t, dtype=float) - T[:3, 3])  # the shape's centre in the mesh frame
        a = np.asarray(half(T[:3, :3].T @ np.asarray(R, dtype=float)), dtype=float)
        sh = self.shape
        index = range(len(sh.bodies)) if bodies is None else [int(i) for i in bodies]
        if len(index) <= 8:  # a few boxes: the same operations on Python floats (the same bits), no array overhead
            near = [i for i in index if _box_gap(c.tolist(), a.tolist(), sh.lo[i].tolist(), sh.hi[i].tolist()) <= reach]
        else:
            lo, hi = (sh.lo, sh.hi) if bodies is None else (sh.lo[bodies], sh.hi[bodies])
            gaps = np.sqrt((np.maximum(0.0, np.maximum(lo - (c + a), (c - a) - hi)) ** 2).sum(axis=1))
            near = [index[k] for k in np.flatnonzero(gaps <= reach)]
        return self._closest(geometry, np.asarray(R, dtype=float), np.asarray(t, dtype=float), near, reach, ball,
                             points_within, scratch)

    def nearest_many(self, geometries, R: np.ndarray, t: np.ndarray, halves: Any, reach: float,
                     keep: np.ndarray | None = None, balls=None, points_within: float | None = None) -> list:
        """:meth:`nearest` of k shapes at once (the same answers): ``geometries`` (k coal geometries) placed at ``R``
        (k, 3, 3), ``t`` (k, 3); ``halves(R_local)`` (k, 3, 3) -> (k, 3) their half sizes (:func:`half_extents`);
        ``keep`` (k, bodies): the bodies each may consider (:meth:`candidates`; default all); ``balls``: each shape's
        ball radius or ``None`` (see :meth:`nearest`). The boxes of every shape are tested against every body's in a
        few array operations; only the shapes near a body are queried exactly. Returns one :meth:`nearest` answer
        (or ``None``) per shape."""
        T = self._placed[0]
        R = np.asarray(R, dtype=float)
        t = np.asarray(t, dtype=float)
        if not len(R):
            return []
        c = (T[:3, :3].T @ (t - T[:3, 3])[:, :, None])[:, :, 0]  # the centres in the mesh frame
        a = np.asarray(halves(T[:3, :3].T @ R), dtype=float)
        sh = self.shape
        gaps = np.sqrt((np.maximum(0.0, np.maximum(sh.lo[None] - (c + a)[:, None], (c - a)[:, None] - sh.hi[None]))
                        ** 2).sum(axis=2))
        near = gaps <= reach
        if keep is not None:
            near &= keep
        out: list = [None] * len(R)
        shapes, bodies = np.nonzero(near)  # row by row, each row's bodies in order
        shapes, bodies = shapes.tolist(), bodies.tolist()
        scratch = _Scratch()  # one set of coal objects lent to every shape's query
        start = 0
        while start < len(shapes):
            k = shapes[start]
            stop = start + 1
            while stop < len(shapes) and shapes[stop] == k:
                stop += 1
            out[k] = self._closest(geometries[k], R[k], t[k], bodies[start:stop], reach,
                                   None if balls is None else balls[k], points_within, scratch)
            start = stop
        return out

    def _closest(self, geometry: Any, R: np.ndarray, t: np.ndarray, near: list[int], reach: float,
                 ball: float | None, points_within: float | None, scratch: _Scratch | None = None):
        """The exact part of :meth:`nearest`: the bodies ``near`` (indices, their boxes within reach) queried.

        ``scratch``: the coal transforms and results to fill (:class:`_Scratch`; a search of many shapes makes one
        and lends it to each: the same numbers as new ones, which this makes when none is given)."""
        import coal

        _T, T_obj, req = self._placed[:3]
        q = _Scratch() if scratch is None else scratch
        T_shape = q.shape
        T_shape.setRotation(R)
        T_shape.setTranslation(t)
        best = None
        bodies = self.shape.bodies
        res, spare = q.first, q.second
        centred = False
        for i in near:
            body = bodies[i]
            if ball is not None:  # a lower bound first: dist(shape, body) >= dist(t, body) - ball
                if not centred:
                    q.centre.setTranslation(t)
                    point, centred = _point(), True
                q.probe.clear()
                d0 = float(coal.distance(point, q.centre, body.geometry, T_obj, req, q.probe))
                if d0 - ball > reach + 1e-3 * (ball + reach):
                    continue
            res.clear()
            d = float(coal.distance(geometry, T_shape, body.geometry, T_obj, req, res))
            if best is None or d < best[0]:
                best = (d, res, body)
                res, spare = spare, res  # the best result kept, the other one filled next
        if best is None:
            return None
        d, res, body = best
        if points_within is not None and d > points_within:
            return d, None, None, None
        w_link = np.asarray(res.getNearestPoint1(), dtype=float)
        w_obj = np.asarray(res.getNearestPoint2(), dtype=float)
        if body.convex:
            n_in = np.asarray(res.normal, dtype=float)  # coal: from the shape to the body, on both sides of contact
        elif d > 0:
            n_in = (w_obj - w_link) / max(float(np.linalg.norm(w_obj - w_link)), 1e-300)
        else:  # a BVH in contact: the normal of the nearest triangle (coal's sign is not reliable there)
            n_in = -self.face_normal(w_obj, body)
        flat = n_in.ravel(order="K")
        return d, w_link, w_obj, n_in / math.sqrt(flat.dot(flat))  # n_in / np.linalg.norm(n_in), its steps

    def face_normal(self, point, body: _Body | None = None) -> np.ndarray:
        """The outward normal (world) of the triangle nearest to a world ``point``."""
        import trimesh

        mesh = self.shape.mesh if body is None else body.mesh
        _, _, tri = trimesh.proximity.closest_point(mesh, self._local(point)[None, :])
        n = np.asarray(mesh.face_normals[int(tri[0])], dtype=float)
        return np.asarray(self.pose, dtype=float)[:3, :3] @ n

    def surface(self, point) -> tuple[np.ndarray, np.ndarray, float]:
        """Closest surface point, outward unit normal and signed distance (< 0 inside) of a world point.

        Exact over all triangles (trimesh); the sign from the mesh's inside when it is watertight.
        """
        import trimesh

        mesh = self.shape.mesh
        p = self._local(point)
        pts, dist, tri = trimesh.proximity.closest_point(mesh, p[None, :])
        q = np.asarray(pts[0], dtype=float)
        fn = np.asarray(mesh.face_normals[int(tri[0])], dtype=float)
        d = float(dist[0])
        if self.shape.watertight:
            inside = bool(mesh.contains(p[None, :])[0])
        else:
            inside = float(np.dot(p - q, fn)) < 0
        n = (p - q) / d * (-1.0 if inside else 1.0) if d > 1e-9 * max(1.0, float(mesh.scale)) else fn
        T = np.asarray(self.pose, dtype=float)
        return T[:3, :3] @ q + T[:3, 3], T[:3, :3] @ (n / np.linalg.norm(n)), -d if inside else d
