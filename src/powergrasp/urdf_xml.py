"""A light reading of a URDF's XML: links, joints, mimic tags, geometry elements.

Pinocchio builds the kinematics (:mod:`powergrasp.hand`); this module reads
what Pinocchio does not give back in a convenient form (``<mimic>`` tags, the
tree of links for ``powergrasp models``, the ``<collision>``/``<visual>``
geometry for contact search and snapping), without loading any mesh.

It is also the gate every URDF passes before Pinocchio sees it: a file that is
not a tree of links, a number that is not finite, a moving joint without a
direction, a ``<mimic>`` cycle, a DTD (entity expansion), a file or a tree too
large for the kinematics library is refused with an :class:`InputError` naming
the joint or link (exit code 2), never left to crash or hang later.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
import xml.parsers.expat as expat
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError, excerpt

__all__ = [
    "UrdfJoint",
    "UrdfGeometry",
    "UrdfInfo",
    "MimicChain",
    "read_urdf_xml",
    "parse_urdf_xml",
    "origin_matrix",
    "MAX_URDF_BYTES",
    "MAX_URDF_JOINTS",
    "JOINT_TYPES",
    "MOVING_JOINT_TYPES",
]

MAX_URDF_BYTES = 16 * 1024 * 1024
"""Largest URDF file read (the largest of example-robot-data is about 0.2 MB; meshes are separate files)."""

MAX_URDF_JOINTS = 1000
"""Most ``<joint>`` elements in a URDF (example-robot-data's largest has 129). Pinocchio's URDF reader
recurses along the tree and crashes (stack overflow) on chains a few thousand joints deep."""

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
"""The joint types of the URDF format."""

MOVING_JOINT_TYPES = ("revolute", "continuous", "prismatic")
"""The one-degree-of-freedom joint types powergrasp actuates (and that a ``<mimic>`` can couple)."""


@dataclass(frozen=True)
class UrdfJoint:
    """A ``<joint>`` element.

    Attributes:
        name, kind: Joint name and type (``revolute``, ``fixed``, ...).
        parent, child: Link names.
        mimic: ``(leader joint, multiplier, offset)`` from a ``<mimic>`` tag, or ``None``
            (the tag as written; :attr:`UrdfInfo.mimic` resolves chains of them).
        axis: The ``<axis xyz>`` as written (``(1, 0, 0)`` when absent).
        lower, upper: ``<limit>`` bounds, ``None`` without a ``<limit>`` element.
    """

    name: str
    kind: str
    parent: str
    child: str
    mimic: tuple[str, float, float] | None = None
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    lower: float | None = None
    upper: float | None = None


@dataclass(frozen=True)
class MimicChain:
    """A moving joint that follows another through URDF ``<mimic>`` tags, resolved to the joint that leads.

    ``position(follower) = multiplier * position(leader) + offset``, where ``leader`` is the root of the
    chain (a joint that follows nobody) and ``path`` the joints from the follower up to it: a follower of a
    follower ``c -> b -> a`` (``q_c = m_c q_b + o_c``, ``q_b = m_b q_a + o_b``) has ``multiplier = m_c m_b``
    and ``offset = m_c o_b + o_c``, whatever the order of the joints in the file.
    """

    follower: str
    leader: str
    multiplier: float
    offset: float
    path: tuple[str, ...]


@dataclass(frozen=True)
class UrdfGeometry:
    """One ``<collision>`` or ``<visual>`` geometry of a link.

    Attributes:
        link: The link carrying it.
        kind: ``box``, ``cylinder``, ``sphere`` or ``mesh``.
        size: Box full sizes (3,), cylinder (radius, length), sphere (radius,),
            mesh scale (3,) [URDF length unit].
        origin: 4x4 placement of the geometry in the link frame.
        filename: Mesh URI (``mesh`` only).
        role: ``collision`` or ``visual``.
    """

    link: str
    kind: str
    size: tuple[float, ...]
    origin: np.ndarray = field(repr=False)
    filename: str | None = None
    role: str = "collision"


@dataclass(frozen=True)
class UrdfInfo:
    """What :func:`parse_urdf_xml` found in a URDF file (a checked tree of links).

    Attributes:
        mimic: The moving joints that follow another (``<mimic>``), resolved to their leading joint.
        warnings: Doubtful but usable content (inverted limits, a ``<mimic>`` naming no moving joint).
    """

    source: str
    name: str
    links: tuple[str, ...]
    joints: tuple[UrdfJoint, ...]
    geometries: tuple[UrdfGeometry, ...]
    mimic: tuple[MimicChain, ...] = ()
    warnings: tuple[str, ...] = ()
    text: str = field(default="", repr=False)
    """The XML text that was checked (what Pinocchio is given to build the model)."""

    @property
    def root(self) -> str:
        """The root link (the one that is nobody's child)."""
        children = {j.child for j in self.joints}
        roots = [lk for lk in self.links if lk not in children]
        return roots[0] if roots else (self.links[0] if self.links else "")

    def children(self) -> dict[str, list[UrdfJoint]]:
        """Joints by parent link."""
        out: dict[str, list[UrdfJoint]] = {}
        for j in self.joints:
            out.setdefault(j.parent, []).append(j)
        return out

    def subtree_links(self, link: str) -> list[str]:
        """``link`` and every link below it."""
        ch = self.children()
        out, stack = [], [link]
        while stack:
            lk = stack.pop()
            out.append(lk)
            stack.extend(j.child for j in ch.get(lk, []))
        return out

    def subtree_joints(self, link: str) -> list[UrdfJoint]:
        """Every joint below ``link``."""
        ch = self.children()
        out: list[UrdfJoint] = []
        stack = [link]
        while stack:
            lk = stack.pop()
            for j in ch.get(lk, []):
                out.append(j)
                stack.append(j.child)
        return out

    def geometry_of(self, link: str, role: str = "collision") -> list[UrdfGeometry]:
        return [g for g in self.geometries if g.link == link and g.role == role]


def _floats(
    text: str | None, n: int, default: float, what: str, source: str, where: str = "urdf"
) -> tuple[float, ...]:
    """``n`` finite numbers of an attribute (``default`` each when absent); ``where`` is the joint/link field."""
    if text is None:
        return (default,) * n
    try:
        vals = tuple(float(x) for x in text.split())
    except ValueError:
        raise InputError(
            f"URDF does not parse: {what} is not {n} number{'s' if n > 1 else ''}: {excerpt(text)}",
            file=source, field=where,
        ) from None
    if len(vals) != n:
        raise InputError(
            f"URDF does not parse: {what} has {len(vals)} numbers, expected {n}: {excerpt(text)}", file=source, field=where
        )
    if not all(math.isfinite(v) for v in vals):
        raise InputError(f"{what} must be finite, got {excerpt(text)}", file=source, field=where)
    return vals


def origin_matrix(
    xyz: tuple[float, ...] | np.ndarray = (0.0, 0.0, 0.0), rpy: tuple[float, ...] | np.ndarray = (0.0, 0.0, 0.0)
) -> np.ndarray:
    """4x4 homogeneous transform of a URDF ``<origin xyz rpy>`` (R = Rz(y) Ry(p) Rx(r))."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    R = np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = xyz
    return T


def read_urdf_xml(path: str | os.PathLike[str]) -> UrdfInfo:
    """Read and check a URDF file (raises :class:`InputError`: unreadable, too large, not UTF-8, invalid)."""
    p = Path(path)
    src = str(path)
    try:
        if not p.exists():
            raise InputError("file not found", file=src)
        if not p.is_file():
            raise InputError("not a regular file", file=src)
        with p.open("rb") as fh:
            data = fh.read(MAX_URDF_BYTES + 1)
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror or exc}", file=src, field="urdf") from None
    if len(data) > MAX_URDF_BYTES:
        raise InputError(f"is larger than {MAX_URDF_BYTES:,} bytes: not a URDF file", file=src, field="urdf")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise InputError(
            f"is not UTF-8 text (byte 0x{data[exc.start]:02x} on line {line})", file=src, field="urdf",
            hint="save the file as UTF-8",
        ) from None
    return parse_urdf_xml(text, source=src)


class _Refused(Exception):
    """Raised from inside the expat handlers to stop at a construct that is refused."""


def _parse_xml(text: str, source: str) -> ET.Element:
    """The element tree of ``text`` with expat, refusing any DTD (no entity is ever declared or expanded)."""
    try:
        data = text.encode("utf-8")
    except UnicodeEncodeError:
        raise InputError("is not UTF-8 text (a lone surrogate character)", file=source, field="urdf") from None
    builder = ET.TreeBuilder()
    parser = expat.ParserCreate(encoding="UTF-8")  # what urdfdom reads, whatever the XML declaration says

    def refuse_dtd(*_args: object) -> None:
        raise _Refused("a <!DOCTYPE> declaration (a URDF needs no DTD; entities are not expanded)")

    def start(tag: str, attrs: dict[str, str]) -> None:
        builder.start(tag, attrs)

    def end(tag: str) -> None:
        builder.end(tag)

    parser.StartDoctypeDeclHandler = refuse_dtd
    parser.EntityDeclHandler = refuse_dtd
    parser.StartElementHandler = start
    parser.EndElementHandler = end
    try:
        parser.Parse(data, True)
    except _Refused as exc:
        raise InputError(
            f"URDF does not parse: {exc} on line {parser.CurrentLineNumber}", file=source, field="urdf",
            hint="remove the <!DOCTYPE ...> block",
        ) from None
    except expat.ExpatError as exc:
        reason = expat.ErrorString(exc.code) if exc.code is not None else str(exc)
        raise InputError(
            f"URDF does not parse: XML error: {reason}: line {exc.lineno}, column {exc.offset}", file=source, field="urdf"
        ) from None
    return builder.close()


def parse_urdf_xml(text: str, source: str = "<urdf>") -> UrdfInfo:
    """Parse and check the text of a URDF file.

    Raises:
        InputError: not XML, a DTD, not a ``<robot>``, not one tree of uniquely named links, more than
            :data:`MAX_URDF_JOINTS` joints, an unknown joint type, a number that does not parse or is not
            finite, a moving joint with a zero axis, a ``<mimic>`` that follows itself or a cycle.
    """
    root = _parse_xml(text, source)
    if root.tag != "robot":
        raise InputError(f"URDF does not parse: top element <{root.tag[:60]}> is not <robot>", file=source, field="urdf")
    joint_elements = root.findall("joint")
    if len(joint_elements) > MAX_URDF_JOINTS:
        raise InputError(
            f"has {len(joint_elements)} joints, more than the {MAX_URDF_JOINTS} powergrasp reads", file=source, field="urdf"
        )
    links: list[str] = []
    geoms: list[UrdfGeometry] = []
    for lk in root.findall("link"):
        name = lk.get("name")
        if not name:
            raise InputError("URDF does not parse: a <link> without a name", file=source, field="urdf")
        if name in links:
            raise InputError(f"URDF does not parse: link {excerpt(name)} is defined twice", file=source, field=f"link {name}")
        links.append(name)
        for role in ("collision", "visual"):
            for el in lk.findall(role):
                g = _geometry(el, name, role, source)
                if g is not None:
                    geoms.append(g)
    if not links:
        raise InputError("URDF does not parse: no <link> element", file=source, field="urdf")
    joints = [_joint(j, source) for j in joint_elements]
    _check_tree(links, joints, source)
    warnings = [
        f"{source}: joint {j.name}: limit lower {j.lower:.12g} > upper {j.upper:.12g}: the limits are inverted"
        " (every position is reported outside them)"
        for j in joints
        if j.kind in ("revolute", "prismatic") and j.lower is not None and j.upper is not None and j.lower > j.upper
    ]
    mimic, w = _resolve_mimic(joints, source)
    return UrdfInfo(
        source, root.get("name", ""), tuple(links), tuple(joints), tuple(geoms), mimic, tuple(warnings + w), text
    )


_OTHER_JOINT_NUMBERS = (
    ("dynamics", ("damping", "friction")),
    ("safety_controller", ("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity")),
)


def _joint(j: ET.Element, source: str) -> UrdfJoint:
    name, kind = j.get("name"), j.get("type")
    if not name:
        raise InputError("URDF does not parse: a <joint> without a name", file=source, field="urdf")
    where = f"joint {name}"
    if kind is None:
        raise InputError("URDF does not parse: the joint has no type", file=source, field=where)
    if kind not in JOINT_TYPES:
        raise InputError(
            f"URDF does not parse: type {excerpt(kind)} is not a URDF joint type ({', '.join(JOINT_TYPES)})",
            file=source, field=where,
        )
    par, chi = j.find("parent"), j.find("child")
    if par is None or chi is None or not par.get("link") or not chi.get("link"):
        raise InputError(
            "URDF does not parse: the joint needs <parent link=...> and <child link=...>", file=source, field=where
        )
    o = j.find("origin")
    _floats(o.get("xyz") if o is not None else None, 3, 0.0, "origin xyz", source, where)
    _floats(o.get("rpy") if o is not None else None, 3, 0.0, "origin rpy", source, where)
    ax = j.find("axis")
    axis_text = ax.get("xyz") if ax is not None else None
    x, y, z = _floats(axis_text, 3, 0.0, "axis xyz", source, where) if axis_text is not None else (1.0, 0.0, 0.0)
    if kind in MOVING_JOINT_TYPES or kind == "planar":
        sq = x * x + y * y + z * z  # what urdfdom normalises: it must neither vanish nor overflow
        if x == y == z == 0.0:
            raise InputError(
                f"axis xyz {excerpt(axis_text)} is zero: a {kind} joint needs a direction", file=source, field=where,
                hint="write a unit vector such as '0 0 1'",
            )
        if not (1e-300 < sq < 1e300):
            raise InputError(
                f"axis xyz {excerpt(axis_text)} is too {'small' if sq <= 1e-300 else 'large'} to normalise",
                file=source, field=where, hint="write a unit vector such as '0 0 1'",
            )
    lower = upper = None
    lim = j.find("limit")
    if lim is not None:
        lower = _floats(lim.get("lower"), 1, 0.0, "limit lower", source, where)[0]
        upper = _floats(lim.get("upper"), 1, 0.0, "limit upper", source, where)[0]
        for attr in ("effort", "velocity"):
            _floats(lim.get(attr), 1, 0.0, f"limit {attr}", source, where)
    for tag, attrs in _OTHER_JOINT_NUMBERS:
        el = j.find(tag)
        if el is not None:
            for attr in attrs:
                _floats(el.get(attr), 1, 0.0, f"{tag} {attr}", source, where)
    mim = j.find("mimic")
    mimic = None
    if mim is not None:
        leader = mim.get("joint")
        if not leader:
            raise InputError("URDF does not parse: <mimic> has no joint attribute", file=source, field=where)
        mult = _floats(mim.get("multiplier"), 1, 1.0, "mimic multiplier", source, where)[0]
        off = _floats(mim.get("offset"), 1, 0.0, "mimic offset", source, where)[0]
        mimic = (leader, mult, off)
    return UrdfJoint(name, kind, str(par.get("link")), str(chi.get("link")), mimic, (x, y, z), lower, upper)


def _check_tree(links: list[str], joints: list[UrdfJoint], source: str) -> None:
    """One tree: unique joint names, known links, one parent per link, one root, no cycle."""
    known = set(links)
    seen: set[str] = set()
    parent_joint: dict[str, str] = {}
    for j in joints:
        where = f"joint {j.name}"
        if j.name in seen:
            raise InputError(f"URDF does not parse: joint {excerpt(j.name)} is defined twice", file=source, field=where)
        seen.add(j.name)
        for role, lk in (("parent", j.parent), ("child", j.child)):
            if lk not in known:
                raise InputError(
                    f"URDF does not parse: {role} link {excerpt(lk)} is not a <link> of the file", file=source, field=where
                )
        if j.parent == j.child:
            raise InputError(f"URDF does not parse: link {excerpt(j.child)} is its own parent", file=source, field=where)
        if j.child in parent_joint:
            raise InputError(
                f"URDF does not parse: link {excerpt(j.child)} is the child of two joints,"
                f" {excerpt(parent_joint[j.child])} and {excerpt(j.name)}",
                file=source, field=where,
            )
        parent_joint[j.child] = j.name
    roots = [lk for lk in links if lk not in parent_joint]
    if len(roots) > 1:
        more = f" and {len(roots) - 2} more" if len(roots) > 2 else ""
        raise InputError(
            f"URDF does not parse: two root links, {excerpt(roots[0])} and {excerpt(roots[1])}{more}:"
            " every link but one must be the child of a joint",
            file=source, field="urdf",
        )
    children: dict[str, list[str]] = {}
    for j in joints:
        children.setdefault(j.parent, []).append(j.child)
    reached: set[str] = set()
    stack = roots[:1]
    while stack:
        lk = stack.pop()
        reached.add(lk)
        stack.extend(children.get(lk, []))
    lost = [lk for lk in links if lk not in reached]
    if lost:
        raise InputError(
            f"URDF does not parse: the joints form a cycle through link {excerpt(lost[0])}"
            f" (joint {excerpt(parent_joint[lost[0]])}); the links must form a tree",
            file=source, field=f"joint {parent_joint[lost[0]]}",
        )


def _resolve_mimic(joints: list[UrdfJoint], source: str) -> tuple[tuple[MimicChain, ...], list[str]]:
    """Every moving follower resolved to the joint that leads its chain; refuses a joint following itself."""
    import difflib

    moving = [j.name for j in joints if j.kind in MOVING_JOINT_TYPES]
    moving_set = set(moving)
    direct: dict[str, tuple[str, float, float]] = {}
    unknown: list[tuple[str, str]] = []
    for j in joints:
        if j.mimic is None or j.kind not in MOVING_JOINT_TYPES:
            continue  # a fixed joint has nothing to follow with
        leader = j.mimic[0]
        if leader == j.name:
            raise InputError(
                f"<mimic joint={excerpt(leader)}>: the joint mimics itself", file=source, field=f"joint {j.name}",
                hint="name the joint it follows, or remove the <mimic> tag",
            )
        if leader not in moving_set:
            unknown.append((j.name, leader))
            continue
        direct[j.name] = j.mimic
    out: list[MimicChain] = []
    for follower in direct:
        path = [follower]
        mult, off = 1.0, 0.0
        cur = follower
        while cur in direct:
            leader, m, o = direct[cur]
            off += mult * o  # q_follower = mult * q_cur + off and q_cur = m * q_leader + o
            mult *= m
            if leader in path:
                cycle = " -> ".join(path[path.index(leader):] + [leader])
                raise InputError(
                    f"<mimic> cycle {excerpt(cycle, 200)}: no joint of it leads", file=source, field=f"joint {leader}",
                    hint="one joint of the chain must have no <mimic> tag",
                )
            path.append(leader)
            cur = leader
        out.append(MimicChain(follower, cur, mult, off, tuple(path)))
    warnings = []
    if unknown:  # one warning for the file (a model can have many such tags)
        name, leader = unknown[0]
        close = difflib.get_close_matches(leader[:200], moving, n=1, cutoff=0.5)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        names = ", ".join(n for n, _ in unknown[1:4]) + (", ..." if len(unknown) > 4 else "")
        more = f"; so do {len(unknown) - 1} more joints ({names})"
        warnings.append(
            f"{source}: joint {name}: its <mimic> names {excerpt(leader)}, which is not a moving joint of this URDF{hint}:"
            f" {name} moves on its own{more if len(unknown) > 1 else ''}"
        )
    return tuple(out), warnings


def _geometry(el: ET.Element, link: str, role: str, source: str) -> UrdfGeometry | None:
    where = f"link {link}"
    o = el.find("origin")
    xyz = _floats(o.get("xyz") if o is not None else None, 3, 0.0, f"{role} origin xyz", source, where)
    rpy = _floats(o.get("rpy") if o is not None else None, 3, 0.0, f"{role} origin rpy", source, where)
    T = origin_matrix(xyz, rpy)
    geo = el.find("geometry")
    if geo is None or len(geo) == 0:
        return None
    shape = geo[0]
    what = f"{role} {shape.tag}"
    if shape.tag == "box":
        return UrdfGeometry(link, "box", _floats(shape.get("size"), 3, 0.0, what + " size", source, where), T, role=role)
    if shape.tag == "cylinder":
        r = _floats(shape.get("radius"), 1, 0.0, what + " radius", source, where)[0]
        ln = _floats(shape.get("length"), 1, 0.0, what + " length", source, where)[0]
        return UrdfGeometry(link, "cylinder", (r, ln), T, role=role)
    if shape.tag == "sphere":
        return UrdfGeometry(
            link, "sphere", _floats(shape.get("radius"), 1, 0.0, what + " radius", source, where), T, role=role
        )
    if shape.tag == "mesh":
        fn = shape.get("filename")
        if not fn:
            return None
        sc = shape.get("scale")
        if sc and len(sc.split()) == 1:
            scale = _floats(sc, 1, 1.0, what + " scale", source, where) * 3
        else:
            scale = _floats(sc, 3, 1.0, what + " scale", source, where)
        return UrdfGeometry(link, "mesh", scale, T, filename=fn, role=role)
    return None
