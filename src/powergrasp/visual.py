"""The visual geometry of a URDF hand: boxes, cylinders, spheres and meshes, per link.

Read by the one URDF reader (:func:`powergrasp.urdf_xml.read_urdf_xml`: shapes,
origins, mesh scales, colours with named materials resolved as urdfdom does); mesh
files (STL, DAE, OBJ, ...) are found with :func:`powergrasp.resources.resolve_uri` (``package://`` and
relative paths) and read with trimesh. Identical mesh files (same file, same
scale) are stored once in :attr:`HandVisuals.meshes` and shared by every
visual that uses them; meshes above a face budget are decimated by vertex
clustering. A mesh that cannot be found or read gives a warning and the link
is drawn without it.

Lengths are in the URDF's units; poses are 4 x 4 homogeneous matrices.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable

import numpy as np

from .resources import resolve_uri
from .urdf_xml import UrdfGeometry, UrdfInfo, read_urdf_xml

if TYPE_CHECKING:
    from .hand import Hand

__all__ = ["DEFAULT_MAX_FACES", "HandVisuals", "MeshData", "VisualShape", "decimate", "load_visuals", "link_placements"]

DEFAULT_MAX_FACES = 4000
"""Default face budget of one mesh; larger meshes are decimated."""

DEFAULT_RGBA = (0.7, 0.7, 0.72, 1.0)


@dataclass(frozen=True, eq=False)
class MeshData:
    """A triangle mesh in its own (scaled) frame.

    Attributes:
        key: Identifier shared by every visual using this mesh (file and scale).
        source: The mesh file.
        vertices: (V, 3) float32 [length].
        faces: (F, 3) uint32 vertex indices.
        original_faces: Face count before decimation.
    """

    key: str
    source: str
    vertices: np.ndarray = field(repr=False)
    faces: np.ndarray = field(repr=False)
    original_faces: int = 0


@dataclass(frozen=True)
class VisualShape:
    """One ``<visual>`` element of a link.

    Attributes:
        link: Link name.
        kind: ``box``, ``cylinder``, ``sphere`` or ``mesh``.
        size: Box edge lengths (3,), ``(radius, length)`` of a cylinder (axis
            z, as in URDF), ``(radius,)`` of a sphere, or ``()`` for a mesh.
        origin: Pose of the shape in the link frame (4 x 4).
        rgba: Colour (URDF material, or a default grey).
        mesh: Key into :attr:`HandVisuals.meshes` for a mesh, else ``None``.
    """

    link: str
    kind: str
    size: tuple[float, ...]
    origin: np.ndarray = field(repr=False)
    rgba: tuple[float, float, float, float] = DEFAULT_RGBA
    mesh: str | None = None


@dataclass(frozen=True)
class HandVisuals:
    """All visual shapes of a URDF, with the meshes they share and the warnings met."""

    source: str
    shapes: tuple[VisualShape, ...]
    meshes: dict[str, MeshData] = field(default_factory=dict, repr=False)
    warnings: tuple[str, ...] = ()

    @property
    def links(self) -> tuple[str, ...]:
        """Links that have at least one shape, in file order."""
        seen = []
        for s in self.shapes:
            if s.link not in seen:
                seen.append(s.link)
        return tuple(seen)


def decimate(vertices: np.ndarray, faces: np.ndarray, max_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Reduce a triangle mesh to at most ``max_faces`` faces by vertex clustering.

    Vertices falling in one cell of a regular grid are merged into their mean;
    faces that collapse or repeat are dropped. The grid is refined by bisection
    to keep as many faces as the budget allows. Meshes within budget are
    returned unchanged.
    """
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    if len(F) <= max_faces or len(V) == 0:
        return V, F
    lo_pt = V.min(axis=0)
    extent = float(np.max(V.max(axis=0) - lo_pt))
    if not extent > 0:
        return V[:1], F[:0]

    def cluster(cells: int):
        cell = extent / cells
        idx = np.floor((V - lo_pt) / cell).astype(np.int64)
        idx = np.minimum(idx, cells)
        _, inv = np.unique(idx, axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        nv = int(inv.max()) + 1
        counts = np.bincount(inv, minlength=nv).astype(float)
        newV = np.stack([np.bincount(inv, weights=V[:, k], minlength=nv) for k in range(3)], axis=1) / counts[:, None]
        newF = inv[F]
        ok = (newF[:, 0] != newF[:, 1]) & (newF[:, 1] != newF[:, 2]) & (newF[:, 0] != newF[:, 2])
        newF = newF[ok]
        if len(newF):
            _, first = np.unique(np.sort(newF, axis=1), axis=0, return_index=True)
            newF = newF[np.sort(first)]
        used = np.unique(newF)
        remap = np.full(nv, -1, dtype=np.int64)
        remap[used] = np.arange(len(used))
        return newV[used], remap[newF]

    lo, hi = 1, 1024
    best = cluster(lo)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        cand = cluster(mid)
        if len(cand[1]) <= max_faces:
            lo, best = mid, cand
        else:
            hi = mid
    return best


def _read_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    m: Any = trimesh.load(str(path), force="mesh", process=False)
    m.merge_vertices()  # STL stores three vertices per triangle: share them
    V = np.asarray(m.vertices, dtype=float)
    F = np.asarray(m.faces, dtype=np.int64)
    if V.size == 0 or F.size == 0:
        raise ValueError("no triangles")
    return V, F


def load_visuals(
    urdf_path: str | os.PathLike,
    *,
    max_faces: int = DEFAULT_MAX_FACES,
    package_dirs: Iterable[str | os.PathLike] = (),
    urdf: UrdfInfo | None = None,
) -> HandVisuals:
    """Read the visual geometry of a URDF file.

    Args:
        urdf_path: The URDF file.
        max_faces: Face budget of one mesh (larger meshes are decimated).
        package_dirs: Extra folders in which ``package://NAME`` is looked up.
        urdf: The file already read (``Hand.urdf``), so that it is not read again.

    Returns:
        A :class:`HandVisuals`. Missing or unreadable meshes are listed in its
        ``warnings`` and left out.

    Raises:
        InputError: the URDF cannot be read or is invalid (:func:`~powergrasp.urdf_xml.read_urdf_xml`).
    """
    src = str(urdf_path)
    info = read_urdf_xml(src) if urdf is None else urdf
    shapes: list[VisualShape] = []
    meshes: dict[str, MeshData] = {}
    failed: set[str] = set()
    warnings: list[str] = []
    for g in info.visuals():
        rgba = DEFAULT_RGBA if g.rgba is None else g.rgba
        T = g.origin.copy()
        if g.kind != "mesh":
            shapes.append(VisualShape(g.link, g.kind, g.size, T, rgba))
            continue
        key, warning = _mesh(g, src, package_dirs, max_faces, meshes, failed)
        if warning:
            warnings.append(warning)
        if key is not None:
            shapes.append(VisualShape(g.link, "mesh", (), T, rgba, key))
    for s in shapes:
        s.origin.setflags(write=False)
    return HandVisuals(src, tuple(shapes), meshes, tuple(warnings))


def _mesh(
    g: UrdfGeometry,
    src: str,
    package_dirs: Iterable[str | os.PathLike],
    max_faces: int,
    meshes: dict[str, MeshData],
    failed: set[str],
) -> tuple[str | None, str | None]:
    """The key of a visual's mesh in ``meshes`` (read and decimated once per file and scale), or a warning."""
    uri = str(g.filename)
    where = f"link {g.link}: visual {g.index}"
    path = resolve_uri(uri, src, package_dirs)
    if path is None:
        return None, f"{src}: {where}: mesh {uri!r} not found; drawn without it"
    sx, sy, sz = g.size
    key = f"{path.resolve()}|{sx:g},{sy:g},{sz:g}"
    if key in failed:
        return None, None
    if key not in meshes:
        try:
            V, F = _read_mesh(path)
        except Exception as exc:  # trimesh raises many kinds on unreadable files
            failed.add(key)
            msg = " ".join(str(exc).split()) or type(exc).__name__
            return None, f"{src}: {where}: mesh {uri!r} could not be read ({msg}); drawn without it"
        n0 = len(F)
        V, F = decimate(V * np.asarray(g.size), F, max_faces)
        meshes[key] = MeshData(key, str(path), V.astype(np.float32), F.astype(np.uint32), n0)
    return key, None


def link_placements(hand: "Hand", q: np.ndarray, links: Iterable[str]) -> dict[str, np.ndarray]:
    """World placement (4 x 4) of each link at configuration ``q``, from Pinocchio's frames.

    Args:
        hand: A :class:`powergrasp.hand.Hand`.
        q: Configuration vector.
        links: Link names.
    """
    out: dict[str, np.ndarray] = {}
    for name in links:
        R, p = hand.link_placement(q, name)
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = p
        out[name] = T
    return out
