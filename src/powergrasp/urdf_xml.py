"""A light reading of a URDF's XML: links, joints, mimic tags, geometry elements.

Pinocchio builds the kinematics (:mod:`powergrasp.hand`); this module reads
what Pinocchio does not give back in a convenient form (``<mimic>`` tags, the
tree of links for ``powergrasp models``, the ``<collision>``/``<visual>``
geometry for contact search and snapping), without loading any mesh.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError

__all__ = ["UrdfJoint", "UrdfGeometry", "UrdfInfo", "read_urdf_xml", "parse_urdf_xml", "origin_matrix"]


@dataclass(frozen=True)
class UrdfJoint:
    """A ``<joint>`` element.

    Attributes:
        name, kind: Joint name and type (``revolute``, ``fixed``, ...).
        parent, child: Link names.
        mimic: ``(leader joint, multiplier, offset)`` from a ``<mimic>`` tag, or ``None``.
    """

    name: str
    kind: str
    parent: str
    child: str
    mimic: tuple[str, float, float] | None = None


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
    """What :func:`parse_urdf_xml` found in a URDF file."""

    source: str
    name: str
    links: tuple[str, ...]
    joints: tuple[UrdfJoint, ...]
    geometries: tuple[UrdfGeometry, ...]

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
        out, stack = [], [link]
        while stack:
            lk = stack.pop()
            for j in ch.get(lk, []):
                out.append(j)
                stack.append(j.child)
        return out

    def geometry_of(self, link: str, role: str = "collision") -> list[UrdfGeometry]:
        return [g for g in self.geometries if g.link == link and g.role == role]


def _floats(text: str | None, n: int, default: float, what: str, source: str) -> tuple[float, ...]:
    if text is None:
        return (default,) * n
    try:
        vals = tuple(float(x) for x in text.split())
    except ValueError:
        raise InputError(f"{what}: not numbers: {text!r}", file=source, field="urdf") from None
    if len(vals) != n:
        raise InputError(f"{what}: expected {n} numbers, got {text!r}", file=source, field="urdf")
    return vals


def origin_matrix(xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> np.ndarray:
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


def read_urdf_xml(path: str | Path) -> UrdfInfo:
    """Read a URDF file's XML (raises :class:`InputError` when it does not parse)."""
    p = Path(path)
    if not p.is_file():
        raise InputError("file not found", file=str(path))
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {exc}", file=str(path), field="urdf") from None
    return parse_urdf_xml(text, source=str(path))


def parse_urdf_xml(text: str, source: str = "<urdf>") -> UrdfInfo:
    """Parse the text of a URDF file."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise InputError(f"URDF does not parse: XML error: {exc}", file=source, field="urdf") from None
    if root.tag != "robot":
        raise InputError(f"URDF does not parse: top element is <{root.tag}>, not <robot>", file=source, field="urdf")
    links, geoms, joints = [], [], []
    for lk in root.findall("link"):
        name = lk.get("name")
        if not name:
            raise InputError("URDF does not parse: a <link> without a name", file=source, field="urdf")
        links.append(name)
        for role in ("collision", "visual"):
            for el in lk.findall(role):
                g = _geometry(el, name, role, source)
                if g is not None:
                    geoms.append(g)
    for j in root.findall("joint"):
        name, kind = j.get("name"), j.get("type")
        par, chi = j.find("parent"), j.find("child")
        if not name or kind is None or par is None or chi is None:
            raise InputError(
                f"URDF does not parse: joint {name!r} lacks a name, type, parent or child", file=source, field="urdf"
            )
        mim = j.find("mimic")
        mimic = None
        if mim is not None and mim.get("joint"):
            mult = _floats(mim.get("multiplier"), 1, 1.0, f"joint {name} mimic multiplier", source)[0]
            off = _floats(mim.get("offset"), 1, 0.0, f"joint {name} mimic offset", source)[0]
            mimic = (mim.get("joint"), mult, off)
        joints.append(UrdfJoint(name, kind, par.get("link", ""), chi.get("link", ""), mimic))
    return UrdfInfo(source, root.get("name", ""), tuple(links), tuple(joints), tuple(geoms))


def _geometry(el, link: str, role: str, source: str) -> UrdfGeometry | None:
    o = el.find("origin")
    xyz = _floats(o.get("xyz") if o is not None else None, 3, 0.0, f"link {link} {role} origin xyz", source)
    rpy = _floats(o.get("rpy") if o is not None else None, 3, 0.0, f"link {link} {role} origin rpy", source)
    T = origin_matrix(xyz, rpy)
    geo = el.find("geometry")
    if geo is None or len(geo) == 0:
        return None
    shape = geo[0]
    what = f"link {link} {role} {shape.tag}"
    if shape.tag == "box":
        return UrdfGeometry(link, "box", _floats(shape.get("size"), 3, 0.0, what + " size", source), T, role=role)
    if shape.tag == "cylinder":
        r = _floats(shape.get("radius"), 1, 0.0, what + " radius", source)[0]
        ln = _floats(shape.get("length"), 1, 0.0, what + " length", source)[0]
        return UrdfGeometry(link, "cylinder", (r, ln), T, role=role)
    if shape.tag == "sphere":
        return UrdfGeometry(link, "sphere", _floats(shape.get("radius"), 1, 0.0, what + " radius", source), T, role=role)
    if shape.tag == "mesh":
        fn = shape.get("filename")
        if not fn:
            return None
        sc = shape.get("scale")
        if sc and len(sc.split()) == 1:
            scale = _floats(sc, 1, 1.0, what + " scale", source) * 3
        else:
            scale = _floats(sc, 3, 1.0, what + " scale", source)
        return UrdfGeometry(link, "mesh", scale, T, filename=fn, role=role)
    return None
