"""Link surfaces of a hand: closest points, outward normals, coal collision objects.

Used by ``snap: true`` contacts (move a point onto the link surface, take the
surface normal) and by the contact search of ``powergrasp contacts``. Shapes
come from the URDF's ``<collision>`` elements (``<visual>`` when a link has no
collision geometry). Boxes, cylinders and spheres are exact; meshes are read
with trimesh (a missing mesh is skipped with a warning). Lengths are in the
URDF's unit.
"""

from __future__ import annotations

from typing import Any
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError
from .resources import resolve_uri
from .urdf_xml import UrdfGeometry, UrdfInfo

__all__ = ["LinkShape", "link_shapes", "closest_on_shape", "snap_point", "coal_geometry", "tangent_basis"]


@dataclass(frozen=True)
class LinkShape:
    """A shape fixed on a link.

    Attributes:
        link: Link name.
        geometry: The URDF geometry element.
        mesh: A ``trimesh.Trimesh`` (meshes only, already scaled), else ``None``.
    """

    link: str
    geometry: UrdfGeometry
    mesh: Any = field(default=None, repr=False)  # trimesh.Trimesh (trimesh is imported on first use)


def link_shapes(info: UrdfInfo, links=None) -> tuple[list[LinkShape], list[str]]:
    """Shapes of the given links (default all) and warnings (missing meshes)."""
    wanted = set(info.links if links is None else links)
    out, warnings = [], []
    for lk in info.links:
        if lk not in wanted:
            continue
        geoms = info.geometry_of(lk, "collision") or info.geometry_of(lk, "visual")
        for g in geoms:
            if g.kind != "mesh":
                out.append(LinkShape(lk, g))
                continue
            path = resolve_uri(g.filename, info.source) if g.filename else None
            if path is None:
                warnings.append(f"{info.source}: link {lk}: mesh {g.filename} not found; its surface is skipped")
                continue
            try:
                import trimesh

                mesh = trimesh.load(str(path), force="mesh")
                mesh = mesh.copy()
                mesh.apply_scale(np.asarray(g.size, dtype=float))
            except Exception as exc:  # trimesh raises many kinds on unreadable files
                warnings.append(f"{info.source}: link {lk}: mesh {g.filename} unreadable ({exc}); skipped")
                continue
            out.append(LinkShape(lk, g, mesh))
    return out, warnings


def _closest_local(shape: LinkShape, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Closest surface point, outward unit normal and signed distance (< 0 inside), shape frame."""
    g = shape.geometry
    eps = 1e-12
    if g.kind == "sphere":
        r = g.size[0]
        nrm = float(np.linalg.norm(p))
        n = p / nrm if nrm > eps else np.array([0.0, 0.0, 1.0])
        return r * n, n, nrm - r
    if g.kind == "box":
        a = 0.5 * np.asarray(g.size, dtype=float)
        q = np.clip(p, -a, a)
        d = p - q
        dist = float(np.linalg.norm(d))
        if dist > eps * max(1.0, float(a.max())):
            return q, d / dist, dist
        gaps = a - np.abs(p)
        k = int(np.argmin(gaps))
        s = 1.0 if p[k] >= 0 else -1.0
        q = p.copy()
        q[k] = s * a[k]
        n = np.zeros(3)
        n[k] = s
        return q, n, -float(gaps[k])
    if g.kind == "cylinder":
        r, hl = g.size[0], 0.5 * g.size[1]
        rho = float(np.hypot(p[0], p[1]))
        radial = np.array([p[0], p[1], 0.0]) / rho if rho > eps else np.array([1.0, 0.0, 0.0])
        side_gap, cap_gap = r - rho, hl - abs(p[2])
        if side_gap >= 0 and cap_gap >= 0:  # inside or on the surface
            if side_gap <= cap_gap:
                q = np.array([r * radial[0], r * radial[1], p[2]])
                return q, radial, -side_gap
            s = 1.0 if p[2] >= 0 else -1.0
            return np.array([p[0], p[1], s * hl]), np.array([0.0, 0.0, s]), -cap_gap
        rq = min(rho, r)
        q = np.array([rq * radial[0], rq * radial[1], np.clip(p[2], -hl, hl)])
        d = p - q
        dist = float(np.linalg.norm(d))
        return q, d / dist, dist
    if g.kind == "mesh":
        import trimesh

        mesh = shape.mesh
        pts, dist, tri = trimesh.proximity.closest_point(mesh, p[None, :])
        fn = np.asarray(mesh.face_normals[int(tri[0])], dtype=float)
        q = np.asarray(pts[0], dtype=float)
        d = float(dist[0])
        if mesh.is_watertight:
            inside = float(trimesh.proximity.signed_distance(mesh, p[None, :])[0]) > 0  # trimesh: > 0 inside
        else:
            inside = float(np.dot(p - q, fn)) < 0
        if d > 1e-9 * max(1.0, float(mesh.scale)):
            # p - q lies in the normal cone at q (a face's normal is wrong at an edge or a vertex)
            n = (p - q) / d * (-1.0 if inside else 1.0)
        else:
            n = fn
        return q, n, -d if inside else d
    raise ValueError(f"unknown shape kind {g.kind}")


def closest_on_shape(shape: LinkShape, link_pose: tuple[np.ndarray, np.ndarray], point: np.ndarray):
    """Closest point on a shape to a world ``point``.

    Args:
        link_pose: ``(R, p)`` of the link frame in the world.

    Returns:
        ``(surface point, outward unit normal, signed distance)`` in world coordinates.
    """
    R, t = link_pose
    T = shape.geometry.origin
    Rw = R @ T[:3, :3]
    tw = R @ T[:3, 3] + t
    q, n, d = _closest_local(shape, Rw.T @ (np.asarray(point, dtype=float) - tw))
    return Rw @ q + tw, Rw @ n, d


def snap_point(shapes: list[LinkShape], link_pose, point) -> tuple[np.ndarray, np.ndarray, float]:
    """Move a world point onto the nearest surface of a link's shapes.

    Returns:
        ``(point on the surface, outward normal of the link = normal into the
        object, distance moved)``.

    Raises:
        ValueError: the link has no shape.
    """
    if not shapes:
        raise ValueError("no shape")
    best: tuple[np.ndarray, np.ndarray, float] | None = None
    for s in shapes:
        q, n, d = closest_on_shape(s, link_pose, point)
        if best is None or abs(d) < abs(best[2]):
            best = (q, n, d)
    assert best is not None
    return best[0], best[1] / np.linalg.norm(best[1]), abs(best[2])


def coal_geometry(shape: LinkShape):
    """A coal collision geometry for the shape (in the shape's own frame)."""
    import coal

    g = shape.geometry
    if g.kind == "box":
        return coal.Box(*[float(x) for x in g.size])
    if g.kind == "cylinder":
        return coal.Cylinder(float(g.size[0]), float(g.size[1]))
    if g.kind == "sphere":
        return coal.Sphere(float(g.size[0]))
    if g.kind == "mesh":
        mesh = shape.mesh
        bvh = coal.BVHModelOBBRSS()
        bvh.beginModel(len(mesh.faces), len(mesh.vertices))
        bvh.addVertices(np.asarray(mesh.vertices, dtype=float))
        bvh.addTriangles(np.asarray(mesh.faces, dtype=np.int64))
        bvh.endModel()
        return bvh
    raise InputError(f"unknown shape kind {g.kind}")


def tangent_basis(normals) -> tuple[np.ndarray, np.ndarray]:
    """``(t1, t2)`` (n, 3): t1 = the world axis least aligned with n (first on ties) projected on the tangent
    plane, normalised; ``t2 = n x t1`` (the first friction-cone edge of :mod:`powergrasp.quality` leans towards t1;
    the rays of :mod:`powergrasp.contact_regions` start along it)."""
    N = np.asarray(normals, dtype=float).reshape(-1, 3)
    j = np.argmin(np.abs(N), axis=1)
    e = np.eye(3)[j]
    t1 = e - np.einsum("ni,ni->n", e, N)[:, None] * N
    t1 /= np.linalg.norm(t1, axis=1)[:, None]
    return t1, np.cross(N, t1)
