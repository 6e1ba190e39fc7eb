"""Touching regions: the part of a link shape's surface within the tolerance of the object, and its points.

A link shape that touches the object touches it along a region: a small spot (a fingertip sphere on anything), a
line (a phalanx lying along a cylinder: the flat face of the phalanx is within the tolerance of the cylinder in a
thin band across the face) or a patch (a flat face pressed on a flat face). :func:`touching_region` finds that
region around the contact's witness point and represents it by the points a contacts file lists:

* point-like: one point (the witness, today's single contact);
* line-like: the two ends of the line;
* patch: the corners of its convex hull, at most :data:`MAX_PATCH_CORNERS`, chosen to keep the hull's area.

How the region is found (deterministic: fixed directions, fixed steps, no randomness). In the plane through the
witness point normal to the contact normal, :data:`REGION_RAYS` rays leave the witness point at equal angles. Along
each ray a point ``x(t)`` of the plane is moved onto the link surface (its closest point there) and kept while its
signed distance to the object is at most the tolerance; the last kept point (a scan of :data:`SCAN_STEPS` steps,
then :data:`BISECTIONS` bisections) is a point of the region's boundary. Between two neighbouring rays whose
middle ray's boundary point lies farther than :data:`REFINE_TOL` x the region's radius from their chord, the angle
is halved (at most :data:`REFINE_DEPTH` times): corners of a polygonal region and round ends are resolved (a
region whose first rays already show it point-like is not refined). The star polygon of a patch is then recomputed
once from its centroid (an interior point: a witness at the region's border, a box edge, sees half the region
edge-on). Every boundary point is a point of the link surface within the tolerance of the object.

Classification by the principal extents ``e1 >= e2`` of the region (its polygon's second moments give the axes,
the boundary's spread along them the extents), relative to the link shape's size ``L`` (the largest side of its
bounding box in its own frame), the tolerance ``tol`` and the curvature size ``Lc`` of the pair (the larger of
the two shapes' :func:`curvature_size`: a sphere's or a cylinder's diameter, 0 for a box, a mesh's size):

* point-like when ``e1 <= max(POINT_SIZE_FRACTION * L, POINT_TOL_FACTOR * sqrt(tol * Lc))`` (the second term is
  the spot a tolerance alone makes: a sphere of diameter ``Lc`` on a plane is within ``tol`` on a disc of diameter
  ``2 sqrt(Lc tol)``, and two curved surfaces on a smaller one);
* line-like when not point-like and ``e2 <= LINE_ASPECT * e1``;
* a patch otherwise.

The line's ends are where the principal axis through the region's centroid leaves the region (two more rays). The
patch's corners are vertices of the convex hull of the boundary points: the vertex whose removal loses the least
area is removed while more than :data:`MAX_PATCH_CORNERS` are left or while a removal loses less than
:data:`CORNER_AREA_LOSS` of the area (points on a straight edge).

The region is the one seen from the contact normal: the link surface over the tangent plane at the witness point.
A region that wraps around an edge of the link onto another face is represented by its part on the witness's side.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .geometry import tangent_basis

__all__ = [
    "Region",
    "touching_region",
    "shape_size",
    "box_sides",
    "curvature_size",
    "cone_normal",
    "REGION_RAYS",
    "SCAN_STEPS",
    "BISECTIONS",
    "REFINE_TOL",
    "REFINE_DEPTH",
    "POINT_SIZE_FRACTION",
    "POINT_TOL_FACTOR",
    "LINE_ASPECT",
    "MAX_PATCH_CORNERS",
    "CORNER_AREA_LOSS",
    "KINDS",
    "AXIS_MIN_PROJECTION",
    "LINE_END_SLACK",
]

REGION_RAYS = 32
"""Rays from the witness point at equal angles (before the refinement)."""

SCAN_STEPS = 16
"""Steps of the scan along a ray, up to the link shape's bounding-box diagonal, before the bisection."""

BISECTIONS = 14
"""Bisections of a ray's last scan step: the boundary is located to ``diagonal / SCAN_STEPS / 2**BISECTIONS``."""

REFINE_TOL = 2e-4
"""A gap between two rays is halved when the middle ray's boundary point is farther than this x the region's
radius from the chord of their boundary points."""

REFINE_DEPTH = 8
"""The most times a gap between two of the first rays is halved (smallest angle ``2 pi / REGION_RAYS / 2**8``)."""

POINT_SIZE_FRACTION = 0.1
"""A region whose largest extent is at most this x the link shape's size is point-like ..."""

POINT_TOL_FACTOR = 3.0
"""... or at most this x ``sqrt(tol * size)`` (the spot a tolerance alone makes on a curved surface)."""

LINE_ASPECT = 0.25
"""A region that is not point-like is line-like when its width is at most this x its length."""

MAX_PATCH_CORNERS = 6
"""The most points (convex hull corners) that represent a patch."""

CORNER_AREA_LOSS = 1e-3
"""Hull vertices whose removal loses less than this fraction of the hull's area are dropped (straight edges)."""

AXIS_MIN_PROJECTION = 0.05
"""A given direction (a shape's axis) is also a ray direction when its projection on the tangent plane is at
least this fraction of it."""

LINE_END_SLACK = 1e-3
"""A line's end is where its axis through the centroid leaves the region, unless the boundary reaches farther
along the axis than this x the length (a thin line whose axis is slightly off): then the farthest boundary point."""

KINDS = ("point", "line", "patch")


@dataclass(frozen=True)
class Region:
    """The touching region of a link shape and the points that represent it (world frame).

    Attributes:
        kind: ``point``, ``line`` or ``patch``.
        points: (r, 3) the representing points, on the link surface: the witness (point), the two ends (line),
            the hull corners in counter-clockwise order about the contact normal (patch).
        boundary: (k, 3) the boundary points found (on the link surface, within the tolerance of the object).
        centroid: (3,) the centroid of the region's polygon (in the tangent plane at the witness point).
        axes: (2, 3) the principal directions (unit, in the tangent plane), largest extent first.
        extents: ``(e1, e2)`` the region's extents along ``axes`` [length].
        area: The area of the region's polygon [length^2].
        size: The link shape's size ``L`` the thresholds use [length].
        hull_area: The area of the polygon of the patch's corners (patches; else 0) [length^2].
    """

    kind: str
    points: np.ndarray = field(repr=False)
    boundary: np.ndarray = field(repr=False)
    centroid: np.ndarray = field(repr=False)
    axes: np.ndarray = field(repr=False)
    extents: tuple[float, float]
    area: float
    size: float
    hull_area: float = 0.0

    @property
    def length(self) -> float:
        """The distance between the line's two ends (line), else the largest extent."""
        if self.kind == "line":
            return float(np.linalg.norm(self.points[1] - self.points[0]))
        return float(self.extents[0])


def box_sides(kind: str, size, vertices: np.ndarray | None = None) -> np.ndarray:
    """The sides (3,) of a shape's bounding box in its own frame (box full sizes, cylinder (radius, length) along
    z, sphere (radius,), a mesh's ``vertices``)."""
    if kind == "box":
        return np.asarray(size, dtype=float)
    if kind == "cylinder":
        return np.array([2.0 * size[0], 2.0 * size[0], size[1]], dtype=float)
    if kind == "sphere":
        return np.full(3, 2.0 * float(size[0]))
    if vertices is not None and len(vertices):
        v = np.asarray(vertices, dtype=float)
        return v.max(axis=0) - v.min(axis=0)
    raise ValueError(f"no size for a {kind} without vertices")


def shape_size(kind: str, size, vertices: np.ndarray | None = None) -> float:
    """The size ``L`` of a shape the thresholds use: the largest side of :func:`box_sides`."""
    return float(box_sides(kind, size, vertices).max())


def curvature_size(kind: str, size, vertices: np.ndarray | None = None) -> float:
    """The diameter of a shape's most curved round surface: a sphere's or a cylinder's diameter, 0 for a box
    (flat faces), a mesh's :func:`shape_size` (its curvature is not known: the largest a spot can be)."""
    if kind in ("sphere", "cylinder"):
        return 2.0 * float(size[0])
    if kind == "box":
        return 0.0
    return shape_size(kind, size, vertices)


def cone_normal(kind: str, size, point: np.ndarray, u: np.ndarray, eps: float) -> np.ndarray:
    """The outward unit normal of a primitive at a surface ``point`` nearest to the direction ``u`` (shape frame).

    Where the surface is smooth that is its normal; on an edge or a corner (a box's, a cylinder's rim) the normal
    is any direction of the normal cone there (the cone of the normals of the faces that meet at the point, those
    within ``eps``): the one nearest to ``u``, the projection of ``u`` on the cone (the faces' normals are
    orthogonal). A patch's corner on the edge of a box face pressed on a link face takes the face's normal, not the
    side's; ``u`` is then the link's inward normal there (minus its outward normal).
    """
    p = np.asarray(point, dtype=float)
    u = np.asarray(u, dtype=float)
    if kind == "sphere":
        return p / np.linalg.norm(p)
    gens = []
    if kind == "box":
        a = 0.5 * np.asarray(size, dtype=float)
        for k in range(3):
            if abs(p[k]) >= a[k] - eps:
                g = np.zeros(3)
                g[k] = 1.0 if p[k] >= 0 else -1.0
                gens.append(g)
    elif kind == "cylinder":
        r, hl = float(size[0]), 0.5 * float(size[1])
        rho = float(np.hypot(p[0], p[1]))
        if rho >= r - eps and rho > 0:
            gens.append(np.array([p[0] / rho, p[1] / rho, 0.0]))
        if abs(p[2]) >= hl - eps:
            gens.append(np.array([0.0, 0.0, 1.0 if p[2] >= 0 else -1.0]))
    else:
        raise ValueError(f"no normal cone for a {kind}")
    if not gens:
        raise ValueError("the point is not on the surface")
    G = np.array(gens)
    w = np.maximum(G @ u, 0.0)
    if not w.any():  # u points away from the whole cone: its nearest generator
        return G[int(np.argmax(G @ u))]
    n = w @ G
    return n / np.linalg.norm(n)


def _polygon_moments(xy: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Area, centroid (2,) and central second moments (2, 2) per unit area of a simple polygon (ordered)."""
    x, y = xy[:, 0], xy[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cr = x * yn - xn * y
    A = 0.5 * float(cr.sum())
    if abs(A) <= 1e-300:
        return 0.0, xy.mean(axis=0), np.cov(xy.T, bias=True) if len(xy) > 1 else np.zeros((2, 2))
    cx = float(((x + xn) * cr).sum()) / (6 * A)
    cy = float(((y + yn) * cr).sum()) / (6 * A)
    ixx = float(((x * x + x * xn + xn * xn) * cr).sum()) / 12
    iyy = float(((y * y + y * yn + yn * yn) * cr).sum()) / 12
    ixy = float(((x * yn + 2 * x * y + 2 * xn * yn + xn * y) * cr).sum()) / 24
    C = np.array([[ixx / A - cx * cx, ixy / A - cx * cy], [ixy / A - cx * cy, iyy / A - cy * cy]])
    return abs(A), np.array([cx, cy]), C


def _hull(xy: np.ndarray) -> np.ndarray:
    """Indices of the convex hull's vertices, counter-clockwise (monotone chain; collinear points dropped)."""
    order = sorted(range(len(xy)), key=lambda i: (xy[i, 0], xy[i, 1]))

    def cross(o, a, b):
        return (xy[a, 0] - xy[o, 0]) * (xy[b, 1] - xy[o, 1]) - (xy[a, 1] - xy[o, 1]) * (xy[b, 0] - xy[o, 0])

    lower: list[int] = []
    for i in order:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], i) <= 0:
            lower.pop()
        lower.append(i)
    upper: list[int] = []
    for i in reversed(order):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], i) <= 0:
            upper.pop()
        upper.append(i)
    return np.array(lower[:-1] + upper[:-1], dtype=int)


def _reduce_hull(xy: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Drop hull vertices, least area lost first, down to :data:`MAX_PATCH_CORNERS` and while a removal loses
    less than :data:`CORNER_AREA_LOSS` of the area (at least 3 kept)."""
    keep = [int(i) for i in idx]
    total = _polygon_moments(xy[keep])[0] if len(keep) >= 3 else 0.0
    while len(keep) > 3:
        m = len(keep)
        loss = []
        for j in range(m):
            a, b, c = xy[keep[j - 1]], xy[keep[j]], xy[keep[(j + 1) % m]]
            loss.append(0.5 * abs((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])))
        j = int(np.argmin(loss))  # first of equal losses: deterministic
        if m > MAX_PATCH_CORNERS or loss[j] < CORNER_AREA_LOSS * total:
            del keep[j]
        else:
            break
    return np.array(keep, dtype=int)


def touching_region(
    witness: np.ndarray, normal: np.ndarray, tol: float, size: float, diagonal: float,
    on_link: Callable[[np.ndarray], np.ndarray], gap: Callable[[np.ndarray], float],
    directions: np.ndarray | None = None, curvature: float | None = None,
) -> Region:
    """The region of a link's surface within ``tol`` of the object around a contact, and its points.

    Args:
        witness: (3,) the link's witness point (on the link surface, the nearest to the object), world.
        normal: (3,) the contact normal (into the object), world.
        tol: Largest gap counted as contact [length].
        size: The link shape's size (:func:`shape_size`) [length].
        diagonal: The diagonal of the link shape's bounding box (how far a ray goes) [length].
        on_link: ``x -> the closest point of the link surface to x`` (world).
        gap: ``x -> the signed distance of x to the object`` (< 0 inside), world.
        directions: (k, 3) more ray directions, world: the axes of the link shape's and the object's frames (a
            thin line along a box edge or a cylinder's axis falls between the equal-angle rays).
        curvature: The curvature size ``Lc`` of the pair (the larger :func:`curvature_size` of the link shape and
            the object) [length]; ``None``: ``size``.

    Returns:
        The region (see the module's description of how it is found and classified).
    """
    w = np.asarray(witness, dtype=float)
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    (t1,), (t2,) = tangent_basis(n)
    e1, e2 = t2, -t1  # the tangent plane's axes, the first ray along n x (the world axis least aligned with n)
    step = diagonal / SCAN_STEPS

    def inside(x: np.ndarray) -> bool:
        return bool(gap(x) <= tol)

    def ray(o: np.ndarray, d: np.ndarray) -> np.ndarray:
        """The last point of the region along o + t d (on the link surface)."""
        lo = 0.0
        hi = None
        for k in range(1, SCAN_STEPS + 1):
            t = k * step
            if inside(on_link(o + t * d)):
                lo = t
            else:
                hi = t
                break
        if hi is not None:
            for _ in range(BISECTIONS):
                mid = 0.5 * (lo + hi)
                if inside(on_link(o + mid * d)):
                    lo = mid
                else:
                    hi = mid
        return on_link(o + lo * d)

    def flat(x: np.ndarray) -> np.ndarray:
        return np.array([(x - w) @ e1, (x - w) @ e2])

    def direction(th: float) -> np.ndarray:
        return np.cos(th) * e1 + np.sin(th) * e2

    Lc = size if curvature is None else float(curvature)
    point_limit = max(POINT_SIZE_FRACTION * size, POINT_TOL_FACTOR * np.sqrt(max(tol, 0.0) * Lc))

    angles = {2 * np.pi * k / REGION_RAYS for k in range(REGION_RAYS)}
    for u in np.zeros((0, 3)) if directions is None else np.asarray(directions, dtype=float).reshape(-1, 3):
        u2 = np.array([u @ e1, u @ e2])
        if np.linalg.norm(u2) > AXIS_MIN_PROJECTION * np.linalg.norm(u):  # the shapes' axes, both senses
            th = float(np.arctan2(u2[1], u2[0])) % (2 * np.pi)
            angles |= {th, (th + np.pi) % (2 * np.pi)}
    ray_angles = sorted(angles)

    def star(o: np.ndarray) -> list[np.ndarray]:
        """Boundary points of the region seen from o, refined where the boundary turns (not a point-like one)."""
        pts = [ray(o, direction(th)) for th in ray_angles]
        xy = np.array([flat(p) for p in pts])
        o2 = flat(o)
        radius = max(float(np.linalg.norm(p - o2)) for p in xy)
        if float(np.ptp(xy, axis=0).max()) <= 0.5 * point_limit:  # far below the point limit: point-like, the
            return pts                                             # refinement would not change the kind
        out: list[np.ndarray] = []

        def refine(ta, pa, tb, pb, depth):
            if depth >= REFINE_DEPTH or radius <= 0:
                return
            tm = 0.5 * (ta + tb)
            pm = ray(o, direction(tm))
            a, b, m = flat(pa), flat(pb), flat(pm)
            ab = b - a
            L2 = float(ab @ ab)
            s = 0.0 if L2 == 0 else float(np.clip((m - a) @ ab / L2, 0.0, 1.0))
            if float(np.linalg.norm(m - (a + s * ab))) > REFINE_TOL * radius:
                refine(ta, pa, tm, pm, depth + 1)
                out.append(pm)
                refine(tm, pm, tb, pb, depth + 1)

        m = len(ray_angles)
        for k in range(m):
            out.append(pts[k])
            nxt = ray_angles[k + 1] if k + 1 < m else ray_angles[0] + 2 * np.pi
            refine(ray_angles[k], pts[k], nxt, pts[(k + 1) % m], 0)
        return out

    def polygon(o: np.ndarray, pts: list[np.ndarray]) -> np.ndarray:
        """The boundary points ordered by their angle about o (a star-shaped polygon)."""
        P = np.array(pts)
        xy = np.array([flat(p) for p in P]) - flat(o)
        ang = np.arctan2(xy[:, 1], xy[:, 0])
        return P[np.lexsort((np.hypot(xy[:, 0], xy[:, 1]), ang))]

    def shape_of(boundary: np.ndarray):
        """Area, centroid (2,), principal axes (2, 2) and extents of a boundary polygon; its kind."""
        xy = np.array([flat(p) for p in boundary])
        A, c2, C = _polygon_moments(xy)
        a1 = np.linalg.eigh(C)[1][:, 1]
        a1 = a1 * (1.0 if a1[int(np.argmax(np.abs(a1)))] > 0 else -1.0)  # a fixed sign: deterministic end order
        a2 = np.array([-a1[1], a1[0]])
        s1, s2 = (xy - c2) @ a1, (xy - c2) @ a2
        ext = (float(s1.max() - s1.min()), float(s2.max() - s2.min()))
        kind = "point" if ext[0] <= point_limit else "line" if ext[1] <= LINE_ASPECT * ext[0] else "patch"
        return xy, A, c2, (a1, a2), ext, kind

    origin = on_link(w)
    if not inside(origin):  # the gap computed there exceeds tol (a contact exactly at tol): a point
        return Region("point", w[None, :], w[None, :], w.copy(), np.array([e1, e2]), (0.0, 0.0), 0.0, size)
    boundary = polygon(origin, star(origin))
    xy, A, c2, (a1, a2), ext, kind = shape_of(boundary)
    if kind == "patch":  # again from the centroid: every direction sees the region from inside
        center = on_link(w + c2[0] * e1 + c2[1] * e2)
        if inside(center):
            origin = center
            boundary = polygon(origin, star(origin))
            xy, A, c2, (a1, a2), ext, kind = shape_of(boundary)
    axes = np.array([a1[0] * e1 + a1[1] * e2, a2[0] * e1 + a2[1] * e2])
    centroid = w + c2[0] * e1 + c2[1] * e2
    if kind == "point":
        points = w[None, :]
    elif kind == "line":
        o = on_link(centroid)
        if not inside(o):
            o = origin
        s1 = np.array([flat(p) for p in boundary]) @ a1
        ends = []
        for sign, far in ((-1.0, int(np.argmin(s1))), (1.0, int(np.argmax(s1)))):
            p = ray(o, sign * axes[0])
            reach = sign * (flat(p) @ a1)
            ends.append(p if reach >= sign * s1[far] - LINE_END_SLACK * ext[0] else boundary[far])
        points = np.array(ends)
    else:
        idx = _reduce_hull(xy, _hull(xy))
        points = boundary[idx]
        hull_area = _polygon_moments(xy[idx])[0]
        return Region(kind, points, boundary, centroid, axes, ext, A, size, hull_area)
    return Region(kind, points, boundary, centroid, axes, ext, A, size)
