"""Contacts from an object: place a primitive in the hand, find the link surfaces touching it.

The object is a cylinder (``size = (radius, length)``, axis = its local z),
a sphere (``(radius,)``) or a box (``(x, y, z)`` full sizes), placed by a 4x4
pose in the world (the hand's root frame at the configuration). Every link
shape (URDF ``<collision>``, else ``<visual>``) whose signed distance to the
object is at most ``tol`` gives one contact: the point is the point of the
object's surface nearest to the link's witness point, the normal is the
object's inward surface normal there (pointing into the object, the
convention of the contacts file). Distances by coal (shipped with Pinocchio).
Lengths are in the URDF's unit.

The object can also be a mesh (:class:`~powergrasp.mesh.MeshObject`): exact distances to its triangles, the
contact point on the mesh surface and the surface normal there, into the object. ``hand_pose`` places the hand's
root link in the world (the object is then in that world).

With ``regions=True`` each touching shape gives the points of its whole touching region instead
(:mod:`powergrasp.contact_regions`): one point for a point-like region (the same contact as without), the two
ends of a line (a phalanx along a cylinder), the corners of a patch's convex hull; each point on the object's
surface nearest to its point of the link, with the object's inward normal there.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError, escape
from .contact_regions import Region, box_sides, cone_normal, curvature_size, touching_region
from .geometry import LinkShape, closest_on_shape, coal_geometry, link_shapes
from .hand import Hand
from .mesh import MeshObject, _Scratch
from .spec import OBJECT_SIZES
from .urdf_xml import UrdfGeometry, origin_matrix

__all__ = [
    "Primitive",
    "FoundContact",
    "find_contacts",
    "contacts_document",
    "contact_names",
    "pose_matrix",
    "pose_vector",
    "OBJECT_SIZES",
    "NEAR_MISS_FACTOR",
    "link_placements",
]

NEAR_MISS_FACTOR = 10.0
"""A link farther than the tolerance but within this many times it is reported as a near miss."""


def pose_matrix(values) -> np.ndarray:
    """4x4 pose from ``[x, y, z]`` or ``[x, y, z, roll, pitch, yaw]`` (URDF rpy convention, rad)."""
    v = [float(x) for x in values]
    if len(v) == 3:
        v += [0.0, 0.0, 0.0]
    if len(v) != 6:
        raise ValueError("a pose has 3 (x y z) or 6 (x y z roll pitch yaw) numbers")
    return origin_matrix(tuple(v[:3]), tuple(v[3:]))


def pose_vector(T) -> np.ndarray:
    """``[x, y, z, roll, pitch, yaw]`` of a 4x4 pose (inverse of :func:`pose_matrix`; pitch in [-pi/2, pi/2])."""
    T = np.asarray(T, dtype=float)
    R = T[:3, :3]
    pitch = float(np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0])))
    if np.hypot(R[0, 0], R[1, 0]) > 1e-9:
        roll = float(np.arctan2(R[2, 1], R[2, 2]))
        yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    else:  # gimbal lock: pitch = +-pi/2, only roll -+ yaw is defined; take yaw = 0
        roll = float(np.arctan2(-R[1, 2], R[1, 1]))
        yaw = 0.0
    return np.array([*T[:3, 3], roll, pitch, yaw])


@dataclass(frozen=True)
class Primitive:
    """An object primitive placed in the world.

    Attributes:
        kind: ``cylinder``, ``sphere`` or ``box``.
        size: See :data:`OBJECT_SIZES` [length].
        pose: 4x4 placement in the world.
    """

    kind: str
    size: tuple[float, ...]
    pose: np.ndarray = field(repr=False)

    def __post_init__(self):
        if self.kind not in OBJECT_SIZES:
            raise ValueError(f"object must be one of {', '.join(OBJECT_SIZES)}")
        if len(self.size) != len(OBJECT_SIZES[self.kind]):
            raise ValueError(f"a {self.kind} has size ({', '.join(OBJECT_SIZES[self.kind])})")
        if not all(np.isfinite(s) and s > 0 for s in self.size):
            raise ValueError("sizes must be finite and > 0")

    @property
    def shape(self) -> LinkShape:
        """The primitive as a shape in the world (link pose = identity)."""
        return LinkShape("object", UrdfGeometry("object", self.kind, tuple(self.size), np.asarray(self.pose)))

    @property
    def center(self) -> np.ndarray:
        return np.asarray(self.pose)[:3, 3].copy()

    def surface(self, point) -> tuple[np.ndarray, np.ndarray, float]:
        """Closest surface point, outward normal and signed distance of a world point."""
        return closest_on_shape(self.shape, (np.eye(3), np.zeros(3)), point)


@dataclass(frozen=True)
class FoundContact:
    """A link touching the object.

    Attributes:
        link: Link name.
        point: Contact point on the object's surface, world [length].
        normal: Unit normal into the object, world.
        distance: Signed distance link-object (< 0: the link penetrates) [length]; a region's point: the
            signed distance of its point of the link to the object.
        region: The touching region this point represents (``find_contacts(..., regions=True)``), else ``None``.
        index: Which of the region's points (1 to ``len(region.points)``; 0 without a region).
    """

    link: str
    point: np.ndarray
    normal: np.ndarray
    distance: float
    region: Region | None = field(default=None, repr=False)
    index: int = 0

    def describe(self) -> str:
        """Which region the point represents, e.g. ``link_3.0 line contact, end 1 of 2, length 0.0196``."""
        r = self.region
        if r is None:
            return f"{self.link} contact"
        if r.kind == "point":
            return f"{self.link} point contact (touching region {r.extents[0]:.3g} across)"
        if r.kind == "line":
            return f"{self.link} line contact, end {self.index} of 2, length {r.length:.3g}"
        return (f"{self.link} patch contact, corner {self.index} of {len(r.points)}, hull area {r.hull_area:.3g} "
                f"of {r.area:.3g}")


def link_placements(hand: Hand, q: np.ndarray, links, hand_pose: np.ndarray | None = None) -> dict:
    """``{link: (R, p)}`` world placements of ``links`` at ``q`` (one forward kinematics), the hand's root link
    placed by ``hand_pose`` (4x4, ``None``: the identity)."""
    links = list(links)
    R, p = _placement_arrays(hand, q, links, hand_pose)
    return {link: (R[k], p[k]) for k, link in enumerate(links)}


def _placement_arrays(hand: Hand, q: np.ndarray, links: list[str], hand_pose: np.ndarray | None) -> tuple:
    """:func:`link_placements` as arrays: ``R`` (links, 3, 3), ``p`` (links, 3), in the order of ``links``."""
    hand.frame_positions(q)
    oMf = hand.data.oMf
    H = np.array([oMf[hand._frame_id(link)].homogeneous for link in links], dtype=float).reshape(-1, 4, 4)  # names checked
    R = np.ascontiguousarray(H[:, :3, :3])  # the rotations' and translations' numbers, one conversion per frame
    p = np.ascontiguousarray(H[:, :3, 3])
    if hand_pose is not None:  # every link at once (the numbers of one link at a time: the same matrix products)
        Rh = np.asarray(hand_pose, dtype=float)
        R, p = Rh[:3, :3] @ R, (Rh[:3, :3] @ p[:, :, None])[:, :, 0] + Rh[:3, 3]
    return R, p


def _half(s: LinkShape):
    """``R -> half sizes`` of the shape's bounding box (:func:`powergrasp.mesh.half_extent`)."""
    from .mesh import half_extent

    g = s.geometry
    verts = None if s.mesh is None else np.asarray(s.mesh.vertices)
    return lambda R: half_extent(g.kind, g.size, R, verts)


_PRIMITIVES = ("sphere", "cylinder", "box")
"""Link geometries whose exact distance query is cheap (coal's own shapes)."""

_RADII: dict[int, tuple[LinkShape, float]] = {}
"""id(shape) -> (shape, its :func:`~powergrasp.mesh.bounding_radius`): the link shapes a caller keeps (a batch
worker's) are measured once."""


def _radius(s: LinkShape) -> float:
    got = _RADII.get(id(s))
    if got is not None and got[0] is s:
        return got[1]
    from .mesh import bounding_radius

    g = s.geometry
    r = bounding_radius(g.kind, g.size, None if s.mesh is None else np.asarray(s.mesh.vertices))
    if len(_RADII) > 4096:
        _RADII.clear()
    _RADII[id(s)] = (s, r)
    return r


class _Stacked:
    """A list of link shapes as arrays (made once per list a caller keeps: :func:`_stacked`): their origins on the
    links, ball radii, and the shapes grouped by kind for :func:`~powergrasp.mesh.half_extents`."""

    def __init__(self, shapes: list[LinkShape]):
        self.shapes = shapes
        self.R0 = np.array([s.geometry.origin[:3, :3] for s in shapes], dtype=float).reshape(-1, 3, 3)
        self.t0 = np.array([s.geometry.origin[:3, 3] for s in shapes], dtype=float).reshape(-1, 3, 1)
        self.o = np.ascontiguousarray(self.t0[:, :, 0])  # (shapes, 3) the origins, as _mesh_candidates stacks them
        self.links = [s.link for s in shapes]
        self.kinds = [s.geometry.kind for s in shapes]
        self.radii = np.array([_radius(s) for s in shapes], dtype=float)
        groups: dict[str, list[int]] = {}
        for k, s in enumerate(shapes):
            groups.setdefault(s.geometry.kind if s.geometry.kind in _PRIMITIVES else "mesh", []).append(k)
        self.groups = [(kind, np.array(idx), np.array([shapes[k].geometry.size for k in idx], dtype=float)
                        if kind != "mesh" else None,
                        [None if shapes[k].mesh is None else np.asarray(shapes[k].mesh.vertices) for k in idx])
                       for kind, idx in groups.items()]

    def halves(self, R: np.ndarray, wanted: list[bool] | None = None) -> np.ndarray:
        """(shapes, 3) half sizes of the shapes' boxes for their rotations ``R`` (shapes, 3, 3)
        (:func:`~powergrasp.mesh.half_extents`, the numbers of :func:`_half`). ``wanted``: per shape, whether its
        sizes are used; a link mesh not wanted is not measured (``inf``: an unknown extent)."""
        from .mesh import half_extents

        out = np.empty((len(self.shapes), 3))
        for kind, idx, sizes, verts in self.groups:
            if wanted is not None and kind == "mesh":  # the costly kind: each mesh's vertices rotated
                verts = [v if wanted[k] else None for k, v in zip(idx.tolist(), verts)]
            out[idx] = half_extents(kind, sizes, R[idx], verts)
        return out


_STACKED: list = [None]  # the last list of shapes stacked (a batch worker's, every row)


def _stacked(shapes: list[LinkShape]) -> _Stacked:
    got = _STACKED[0]
    if got is not None and got.shapes is shapes:
        return got
    st = _STACKED[0] = _Stacked(shapes)
    return st


def _mesh_candidates(obj: MeshObject, shapes: list[LinkShape], placements: dict, reach: float) -> np.ndarray:
    """(shapes, bodies) mask of the mesh bodies each link shape may come within ``reach`` of
    (:meth:`MeshObject.candidates`: the shapes' bounding balls, all at once)."""
    if not shapes:
        return np.zeros((0, len(obj.shape.bodies)), dtype=bool)
    R = np.stack([placements[s.link][0] for s in shapes])
    p = np.stack([placements[s.link][1] for s in shapes])
    return _candidates(obj, _stacked(shapes), R, p, reach)


def _candidates(obj: MeshObject, st: _Stacked, R: np.ndarray, p: np.ndarray, reach: float) -> np.ndarray:
    """:func:`_mesh_candidates` of the shapes ``st`` whose links are placed at ``R`` (shapes, 3, 3), ``p`` (shapes,
    3) (C-ordered arrays)."""
    centres = np.einsum("sij,sj->si", R, st.o) + p
    return obj.candidates(centres, st.radii, reach)


def _transform(R, t):
    import coal

    return coal.Transform3s(np.asarray(R, dtype=float), np.asarray(t, dtype=float))


def _round_up(d: float) -> float:
    """The smallest number of 2 significant digits >= d > 0 (a tolerance to suggest)."""
    step = 10.0 ** (np.floor(np.log10(d)) - 1)
    v = float(np.ceil(d / step) * step)
    return v if v >= d else v + step


def find_contacts(
    hand: Hand, q: np.ndarray, obj: Primitive | MeshObject, tol: float, links=None, *, tol_name: str = "the tolerance",
    hand_pose: np.ndarray | None = None, shapes: list[LinkShape] | None = None, geometries: list | None = None,
    near_misses: bool = True, regions: bool = False, _balls: bool = True,
) -> tuple[list[FoundContact], list[str], tuple[str, float] | None]:
    """Link shapes within ``tol`` of the object.

    Args:
        hand: The hand (built from a URDF file).
        q: Configuration vector.
        obj: The object: a primitive or a mesh (:class:`~powergrasp.mesh.MeshObject`: exact distances to its
            triangles, the contact on the mesh surface, the normal of the surface there, into the object).
        tol: Largest gap counted as contact [length].
        links: Links to consider (default all).
        tol_name: How the warnings name the tolerance (the CLI: ``--tol``).
        hand_pose: 4x4 placement of the hand's root link in the world (``None``: the identity); the object,
            the points and the normals are in the world.
        shapes: The link shapes (:func:`~powergrasp.geometry.link_shapes` of ``links``), when the caller keeps
            them from grasp to grasp; ``geometries``: their coal geometries (:func:`~powergrasp.geometry.coal_geometry`).
        near_misses: Warn about the links just outside ``tol`` (a mesh is then searched up to
            :data:`NEAR_MISS_FACTOR` times farther).
        regions: Each touching shape gives the points of its touching region
            (:func:`powergrasp.contact_regions.touching_region`: 1 for a point-like region, the 2 ends of a line,
            the corners of a patch), each with its :attr:`FoundContact.region`; ``False``: one point per shape.

    Returns:
        ``(contacts, warnings, nearest)`` where ``nearest`` is ``(link,
        distance)`` of the closest shape overall (to explain an empty result).
        The warnings name every near miss: a link with no contact whose gap is within
        :data:`NEAR_MISS_FACTOR` times the tolerance, with the tolerance that would include it.

    On a mesh, the shapes whose bounding balls are beyond reach of every body's box are skipped at once, and a
    link mesh is tested against a body only when its bounding ball may come within reach (a point query first:
    ``_balls``); a shape so skipped is farther than any contact or near miss, and when nothing touches the search
    is made again without the balls, so ``nearest`` is the same.
    """
    import coal

    if hand.urdf is None:
        raise InputError("contact search needs the hand's URDF geometry", file=hand.source)
    warnings: list[str] = []
    if shapes is None:
        shapes, warnings = link_shapes(hand.urdf, links)
    if not shapes:
        raise InputError("the URDF has no collision or visual geometry to touch the object", file=hand.source, field="urdf")
    mesh_obj = obj if isinstance(obj, MeshObject) else None
    prim = obj if isinstance(obj, Primitive) else None
    if prim is not None:
        obj_geom = coal_geometry(prim.shape)
        T_obj = _transform(prim.pose[:3, :3], prim.pose[:3, 3])
    req = coal.DistanceRequest()
    found, nearest = [], None
    near: dict[str, float] = {}  # link -> smallest gap, for the links just outside tol
    links = list({s.link for s in shapes})
    R_links, p_links = _placement_arrays(hand, q, links, hand_pose)
    placements = {link: (R_links[k], p_links[k]) for k, link in enumerate(links)}  # link_placements
    if geometries is None:
        geometries = [coal_geometry(s) for s in shapes]
    reach = NEAR_MISS_FACTOR * tol if near_misses else tol
    balls = False  # a link mesh was tested against its bounding ball first
    hits: list = []
    if mesh_obj is not None:  # every shape placed and its box tested against the bodies' at once
        st = _stacked(shapes)
        row = {link: k for k, link in enumerate(links)}
        at = [row[link] for link in st.links]
        Rl, pl = R_links[at], p_links[at]  # each shape's link placement (the arrays of placements[s.link])
        keep = _candidates(mesh_obj, st, Rl, pl, reach)
        Rw_all = Rl @ st.R0
        tw_all = (Rl @ st.t0)[:, :, 0] + pl
        wanted: list[bool] = np.asarray(keep.any(axis=1)).tolist()  # the shapes near a body (the others: no query)
        ball_r = [float(r) if _balls and kind not in _PRIMITIVES else None  # a link mesh: costly
                  for kind, r in zip(st.kinds, st.radii.tolist())]
        balls = any(b is not None and w for b, w in zip(ball_r, wanted))
        hits = mesh_obj.nearest_many(geometries, Rw_all, tw_all, lambda R: st.halves(R, wanted), reach, keep=keep,
                                     balls=ball_r, points_within=tol)
    for k, (s, geom) in enumerate(zip(shapes, geometries)):
        if mesh_obj is not None:
            hit = hits[k]
            if hit is None:  # every body's box beyond reach
                continue
            d, w_link, pt, n_in = hit
        else:
            R, p = placements[s.link]
            T = s.geometry.origin
            Rw, tw = R @ T[:3, :3], R @ T[:3, 3] + p
            res = coal.DistanceResult()
            d = float(coal.distance(geom, _transform(Rw, tw), obj_geom, T_obj, req, res))
        if nearest is None or d < nearest[1]:
            nearest = (s.link, d)
        if d > tol:
            if near_misses and d <= NEAR_MISS_FACTOR * tol:
                near[s.link] = min(d, near.get(s.link, d))
            continue
        if prim is not None:
            w_link = np.asarray(res.getNearestPoint1(), dtype=float)
            w_obj = np.asarray(res.getNearestPoint2(), dtype=float)
            pt, n_out, _ = prim.surface(0.5 * (w_link + w_obj))
            n_in = -n_out
        if regions:
            found.extend(_region_contacts(s, placements[s.link], FoundContact(s.link, pt, n_in, d), w_link, obj, tol))
        else:
            found.append(FoundContact(s.link, pt, n_in, d))
        if d < -tol:
            warnings.append(f"link {s.link} penetrates the object by {-d:.3g} (more than the tolerance {tol:g})")
    if balls and not found:  # the nearest shape may be one the balls skipped: search exactly
        more, again, nearest = find_contacts(hand, q, obj, tol, links, tol_name=tol_name, hand_pose=hand_pose,
                                             shapes=shapes, geometries=geometries, near_misses=near_misses,
                                             regions=regions, _balls=False)
        return more, warnings + again, nearest  # (no contact: no warning of this search yet but link_shapes')
    touching = {c.link for c in found}
    for link, d in sorted(near.items(), key=lambda kv: kv[1]):
        if link not in touching:
            warnings.append(escape(f"link {link} is {d:.3g} from the object, just outside {tol_name} {tol:g}: no "
                                   f"contact (with {tol_name} {_round_up(d):.2g} it would be one)"))
    return found, warnings, nearest


def _region_contacts(s: LinkShape, link_pose, contact: FoundContact, w_link: np.ndarray, obj: Primitive | MeshObject,
                     tol: float) -> list[FoundContact]:
    """The contacts of the touching region of shape ``s`` around ``contact`` (its witness point ``w_link``)."""
    verts = None if s.mesh is None else np.asarray(s.mesh.vertices)
    sides = box_sides(s.geometry.kind, s.geometry.size, verts)
    if isinstance(obj, Primitive):
        body, eye = obj.shape, (np.eye(3), np.zeros(3))
        curved = curvature_size(obj.kind, obj.size)

        def gap(x):
            return closest_on_shape(body, eye, x)[2]  # Primitive.surface without rebuilding the shape
    else:
        import coal

        curved = curvature_size("mesh", (), np.asarray(obj.shape.mesh.vertices))
        probe, eye3, none, scratch = coal.Sphere(0.0), np.eye(3), np.zeros(3), _Scratch()

        def gap(x):  # coal's distance from the point to the mesh's bodies within tol (MeshObject.nearest)
            hit = obj.nearest(probe, eye3, x, lambda R: none, tol, scratch=scratch)  # one set of coal objects
            return np.inf if hit is None else hit[0]

    region = touching_region(w_link, contact.normal, tol, float(sides.max()), float(np.linalg.norm(sides)),
                             on_link=lambda x: closest_on_shape(s, link_pose, x)[0], gap=gap,
                             directions=np.vstack([(link_pose[0] @ s.geometry.origin[:3, :3]).T,
                                                   np.asarray(obj.pose, dtype=float)[:3, :3].T]),
                             curvature=max(curved, curvature_size(s.geometry.kind, s.geometry.size, verts)))
    if region.kind == "point":  # the single contact, as without regions
        return [FoundContact(s.link, contact.point, contact.normal, contact.distance, region, 1)]
    out = []
    for k, x in enumerate(region.points, start=1):
        pt, n_out, d = obj.surface(x)
        if isinstance(obj, Primitive):  # on an edge of the object: the normal of its cone nearest the link's
            _, n_link, _ = closest_on_shape(s, link_pose, x)
            Ro, to = obj.pose[:3, :3], obj.pose[:3, 3]
            eps = max(tol, 1e-12 * float(max(obj.size)))
            n_out = Ro @ cone_normal(obj.kind, obj.size, Ro.T @ (pt - to), -(Ro.T @ n_link), eps)
        out.append(FoundContact(s.link, pt, -n_out / np.linalg.norm(n_out), float(d), region, k))
    return out


def contacts_document(
    found: list[FoundContact], obj: Primitive | MeshObject, configuration: dict, *, root: str | None = None, header: str = "",
    hand: dict[str, str] | None = None, hand_pose=None,
) -> str:
    """The text of a contacts YAML file for the found contacts (world frame, origin at the object's centre).

    ``hand_pose``: ``[x, y, z, roll, pitch, yaw]`` of the hand's root link in the world the contacts were found in
    (:func:`find_contacts`' placement; written as ``hand_pose:``), or ``None`` for the identity.

    The ``object:`` line also records the primitive (``shape``, ``size``,
    ``pose`` as x y z roll pitch yaw) so that ``powergrasp view`` draws it. The first line names the
    file's JSON Schema for YAML editors (:func:`powergrasp.schema.schema_comment`). A contact of a touching region
    has a comment saying which (:meth:`FoundContact.describe`); a link with several points is named
    ``<link>#<k>`` (k from 1).
    """
    from .schema import schema_comment

    def vec(v):
        return "[" + ", ".join(f"{float(x):.9g}" if abs(float(x)) > 1e-15 else "0" for x in v) + "]"

    lines = [schema_comment()] + ([f"# {ln}" for ln in header.splitlines()] if header else [])
    if configuration:
        lines.append("configuration:")
        for k, v in configuration.items():
            lines.append(f"  {_yaml_str(k)}: {float(v):.9g}")
    if root:
        lines.append(f"root: {_yaml_str(root)}")
    if hand:  # which hand the file is for (name, fingerprint): compared on load, powergrasp.loading.hand_mismatch
        lines.append("hand: {" + ", ".join(f"{k}: {_yaml_str(v)}" for k, v in hand.items()) + "}")
    if hand_pose is not None:
        lines.append(f"hand_pose: {vec(hand_pose)}")
    if isinstance(obj, MeshObject):
        lines.append(f"object: {{origin: {vec(obj.center)}, mesh: {_yaml_str(os.path.abspath(obj.shape.source))}, "
                     f"scale: {vec(obj.shape.scale)}, pose: {vec(pose_vector(obj.pose))}}}")
    else:
        lines.append(f"object: {{origin: {vec(obj.center)}, shape: {obj.kind}, size: {vec(obj.size)}, "
                     f"pose: {vec(pose_vector(obj.pose))}}}")
    lines.append("contacts:")
    for c, name in zip(found, contact_names(found)):
        lines.append(f"  - name: {_yaml_str(name)}")
        lines.append(f"    link: {_yaml_str(c.link)}")
        lines.append("    frame: world")
        lines.append(f"    point: {vec(c.point)}")
        lines.append(f"    normal: {vec(c.normal)}")
        if c.region is not None:
            lines.append(f"    # {escape(c.describe())}")
        lines.append(f"    # gap to the object {c.distance:.3g}")
    return "\n".join(lines) + "\n"


def contact_names(found: list[FoundContact]) -> list[str]:
    """The contacts' names: the link's name, ``<link>#<k>`` (k from 1) for a link with several points."""
    count: dict[str, int] = {}
    for c in found:
        count[c.link] = count.get(c.link, 0) + 1
    seen: dict[str, int] = {}
    names = []
    for c in found:
        seen[c.link] = seen.get(c.link, 0) + 1
        names.append(c.link if count[c.link] == 1 else f"{c.link}#{seen[c.link]}")
    return names


def _yaml_str(s: str) -> str:
    """A name as a one-line YAML scalar that the contacts reader reads back unchanged."""
    from .yamlio import yaml_str

    return yaml_str(str(s))
