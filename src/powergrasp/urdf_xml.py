"""The one reader of a URDF's XML besides Pinocchio: links, joints, mimic tags, geometry, materials.

Pinocchio builds the kinematics (:mod:`powergrasp.hand`) from the text this module has checked; this
module reads everything else powergrasp needs from a URDF, without loading any mesh: the ``<mimic>``
tags (resolved to chains), the tree of links (``powergrasp models``, ``root:``), the ``<collision>``
geometry (contact search, ``snap:``) and the ``<visual>`` geometry with its colours (the viewer,
:mod:`powergrasp.visual`).

It is also the gate every URDF passes before Pinocchio sees it: a file that is not a tree of links, a
number that is not finite, a moving joint without a direction, a ``<mimic>`` cycle, a DTD (entity
expansion), a file or a tree too large for the kinematics library is refused with an
:class:`InputError` naming the joint or link (exit code 2), never left to crash or hang later. The
tree and ``<mimic>`` rules are in :mod:`powergrasp.urdf_tree`; the file is read by the shared bounded
reader :func:`powergrasp.files.read_text`.

Why this reader and not yourdfpy (the design card's choice), measured on yourdfpy 0.0.60:

* yourdfpy accepts what must be refused. Of the hostile cases of ``tests/test_hardening_urdf.py`` it
  accepts an unclosed tag (its parser falls back to lxml's *recover* mode and repairs the XML
  silently), a missing parent link, two roots, a link or joint defined twice, two parents, a cycle of
  links, a link that is its own parent, no link at all, an unknown joint type, a latin-1 file (read
  with a replacement character), a DTD with an external entity (``<!ENTITY s SYSTEM "file://...">``),
  a zero, NaN or two-number axis, infinite origins, limits and box sizes, a NaN mimic multiplier and
  a ``<mimic>`` cycle; ``URDF.validate()`` flags only the unknown type and the missing limit. Where it
  refuses (``<robat/>``, an entity bomb, binary bytes, ``axis="0 0 x"``) the exception is a
  ``KeyError``/``TypeError``/``ValueError`` without a line number, joint or link. Every check would
  have to be written again on top of it, on a second walk of the XML, and lxml's error positions are
  lost behind its recover fallback.
* It is slower for the ``models`` scan: reading the 69 URDFs of example-robot-data takes about
  0.6 s here against 1.3-1.5 s with yourdfpy (without its scene graph; 2.2 s with it), and
  ``import yourdfpy`` takes 3-5 s here (it imports trimesh and lxml) against 0.2-0.9 s for this
  module, most of it numpy.
* Materials: this reader resolves colours as urdfdom (what Pinocchio and ROS read) does: a named
  top-level ``<material>`` is used by every visual naming it, and a material defined with a colour
  inside one visual is available by name to the visuals after it. yourdfpy leaves the latter
  uncoloured (the black parts of the Allegro hand, which names ``black`` after defining it once).

yourdfpy stays an independent check in the tests (visual geometry and forward kinematics of the
bundled URDFs, the Allegro hand and example-robot-data), not a runtime dependency.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
import xml.parsers.expat as expat
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError, excerpt
from .files import read_text
from .urdf_tree import JOINT_TYPES, MOVING_JOINT_TYPES, MimicChain, UrdfJoint, check_tree, resolve_mimic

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

Rgba = tuple[float, float, float, float]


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
        rgba: The colour of a visual's material (its own ``<color>``, or the named material's as urdfdom
            resolves it), ``None`` without one.
        index: Position of the element among the link's elements of its role (0 for the first).
    """

    link: str
    kind: str
    size: tuple[float, ...]
    origin: np.ndarray = field(repr=False)
    filename: str | None = None
    role: str = "collision"
    rgba: Rgba | None = None
    index: int = 0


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
        """The link's geometries of one role (``collision`` or ``visual``), in file order."""
        return [g for g in self.geometries if g.link == link and g.role == role]

    def visuals(self) -> list[UrdfGeometry]:
        """Every ``<visual>`` geometry, links in file order."""
        return [g for g in self.geometries if g.role == "visual"]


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
    """Read and check a URDF file (raises :class:`InputError`: unreadable, too large, binary, not UTF-8, invalid)."""
    text = read_text(path, kind="URDF XML file", max_bytes=MAX_URDF_BYTES, field="urdf")
    return parse_urdf_xml(text, source=str(path))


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
    links, geoms = _links(root, source)
    joints = [_joint(j, source) for j in joint_elements]
    check_tree(links, joints, source)
    warnings = [
        f"{source}: joint {j.name}: limit lower {j.lower:.12g} > upper {j.upper:.12g}: the limits are inverted"
        " (every position is reported outside them)"
        for j in joints
        if j.kind in ("revolute", "prismatic") and j.lower is not None and j.upper is not None and j.lower > j.upper
    ]
    mimic, w = resolve_mimic(joints, source)
    return UrdfInfo(
        source, root.get("name", ""), tuple(links), tuple(joints), tuple(geoms), mimic, tuple(warnings + w), text
    )


def _links(root: ET.Element, source: str) -> tuple[list[str], list[UrdfGeometry]]:
    """The link names (unique, at least one) and their geometries, in file order."""
    materials = _named_materials(root, source)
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
            for k, el in enumerate(lk.findall(role)):
                rgba = _visual_rgba(el, materials, source, name) if role == "visual" else None
                g = _geometry(el, name, role, source, rgba, k)
                if g is not None:
                    geoms.append(g)
    if not links:
        raise InputError("URDF does not parse: no <link> element", file=source, field="urdf")
    return links, geoms


def _color(material: ET.Element, source: str, where: str) -> Rgba | None:
    """The ``<color rgba>`` of a ``<material>`` (four finite numbers), ``None`` without one."""
    c = material.find("color")
    if c is None or c.get("rgba") is None:
        return None
    r, g, b, a = _floats(c.get("rgba"), 4, 1.0, "material color rgba", source, where)
    return (r, g, b, a)


def _named_materials(root: ET.Element, source: str) -> dict[str, Rgba | None]:
    """The top-level ``<material name>`` elements: name -> colour (``None``: a texture only)."""
    out: dict[str, Rgba | None] = {}
    for m in root.findall("material"):
        name = m.get("name")
        if name and name not in out:
            out[name] = _color(m, source, f"material {name}")
    return out


def _visual_rgba(el: ET.Element, materials: dict[str, Rgba | None], source: str, link: str) -> Rgba | None:
    """A visual's colour as urdfdom resolves it, registering a material the visual defines by name.

    A name of ``materials`` (top-level, or met in an earlier visual) wins over the visual's own
    ``<color>``; an unknown name becomes a named material, with this visual's colour, for the visuals
    that follow.
    """
    m = el.find("material")
    if m is None:
        return None
    own = _color(m, source, f"link {link}")
    name = m.get("name")
    if not name:
        return own
    if name in materials:
        return materials[name]
    materials[name] = own  # urdfdom registers it, with or without a colour
    return own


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
    x, y, z = _axis(j, kind, source, where)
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


def _axis(j: ET.Element, kind: str, source: str, where: str) -> tuple[float, float, float]:
    """The ``<axis xyz>`` of a joint (``(1, 0, 0)`` when absent); a moving joint's must be normalisable."""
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
    return x, y, z


def _geometry(
    el: ET.Element, link: str, role: str, source: str, rgba: Rgba | None = None, index: int = 0
) -> UrdfGeometry | None:
    """The shape of a ``<collision>`` or ``<visual>`` element, ``None`` without one (or a mesh without a file)."""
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
    size: tuple[float, ...]
    filename = None
    if shape.tag == "box":
        size = _floats(shape.get("size"), 3, 0.0, what + " size", source, where)
    elif shape.tag == "cylinder":
        r = _floats(shape.get("radius"), 1, 0.0, what + " radius", source, where)[0]
        ln = _floats(shape.get("length"), 1, 0.0, what + " length", source, where)[0]
        size = (r, ln)
    elif shape.tag == "sphere":
        size = _floats(shape.get("radius"), 1, 0.0, what + " radius", source, where)
    elif shape.tag == "mesh" and shape.get("filename"):
        filename = shape.get("filename")
        sc = shape.get("scale")
        if sc and len(sc.split()) == 1:
            size = _floats(sc, 1, 1.0, what + " scale", source, where) * 3
        else:
            size = _floats(sc, 3, 1.0, what + " scale", source, where)
    else:
        return None
    return UrdfGeometry(link, shape.tag, size, T, filename=filename, role=role, rgba=rgba, index=index)
