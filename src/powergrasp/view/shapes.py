"""The solid things a picture of a grasp shows: the object's outline and extent, the hand's placed visual shapes.

Pure geometry shared by the meshcat scene and the PNG (through :mod:`powergrasp.view.glyphs`): the object of the
contacts file (``object: {shape, size, pose}``) as corners, edges and words; each visual shape's bounding corners;
the hand's visuals placed at the grasp's configuration (:func:`hand_geometry`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..visual import DEFAULT_MAX_FACES

if TYPE_CHECKING:
    from ..loading import LoadedGrasp
    from ..spec import ObjectSpec
    from ..visual import HandVisuals, VisualShape

__all__ = ["HandGeometry", "hand_geometry", "object_corners", "object_description", "object_edges", "object_mesh",
           "shape_corners"]


def _corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The 8 corners of the box [lo, hi], corner k having bit 2 (x), 1 (y), 0 (z) for hi."""
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def _half_extent(shape: str, size: Any) -> np.ndarray:
    """Half sizes of the box around a centred box, cylinder (radius, length along z) or sphere (radius)."""
    if shape == "box":
        return np.asarray(size, dtype=float) / 2
    if shape == "cylinder":
        return np.array([size[0], size[0], size[1] / 2], dtype=float)
    return np.full(3, float(size[0]))


@functools.lru_cache(maxsize=8)
def _read_object_mesh(path: str, scale: tuple[float, float, float]) -> Any:
    from ..mesh import read_mesh

    return read_mesh(path, scale)


def object_mesh(obj: ObjectSpec) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices, faces)`` of a mesh object (``object.mesh``, scaled) in its own frame (read once)."""
    assert obj.mesh is not None
    m = _read_object_mesh(obj.mesh, tuple(obj.scale))
    return np.asarray(m.vertices, dtype=float), np.asarray(m.faces, dtype=np.int64)


def object_corners(obj: ObjectSpec) -> np.ndarray:
    """The 8 world corners of the bounding box of an :class:`~powergrasp.spec.ObjectSpec` (for the extent)."""
    M = obj.matrix
    if obj.shape == "mesh":
        V, _ = object_mesh(obj)
        return _corners(V.min(axis=0), V.max(axis=0)) @ M[:3, :3].T + M[:3, 3]
    hi = _half_extent(obj.shape, obj.size)
    return _corners(-hi, hi) @ M[:3, :3].T + M[:3, 3]


def object_description(obj: ObjectSpec) -> str:
    """``cylinder radius 0.04, length 0.2 (along its z), centre (..), rpy (..)``: the object in words."""
    if obj.shape == "mesh":
        sc = obj.scale[0] if len(set(obj.scale)) == 1 else obj.scale
        dims = f"{Path(obj.mesh or '').name} x {sc}"
    elif obj.shape == "cylinder":
        dims = f"radius {obj.size[0]:.4g}, length {obj.size[1]:.4g} (along its z axis)"
    elif obj.shape == "sphere":
        dims = f"radius {obj.size[0]:.4g}"
    else:
        dims = "size " + " x ".join(f"{x:.4g}" for x in obj.size)
    rpy = "" if not any(obj.pose[3:]) else ", rpy (" + ", ".join(f"{x:.4g}" for x in obj.pose[3:]) + ") rad"
    return f"{obj.shape} {dims}, centre ({', '.join(f'{x:.4g}' for x in obj.pose[:3])}){rpy}"


def object_edges(obj: ObjectSpec, segments: int = 48) -> np.ndarray:
    """Outline of the object in its own frame, as line segments (k, 2, 3): box edges; cylinder rims and four
    generatrices; sphere equator and two meridians."""
    th = np.linspace(0.0, 2 * np.pi, segments + 1)
    ring = np.column_stack([np.cos(th), np.sin(th), np.zeros_like(th)])

    def polyline(P: np.ndarray) -> np.ndarray:
        return np.stack([P[:-1], P[1:]], axis=1)

    if obj.shape == "mesh":  # its surface is drawn, not an outline
        return np.zeros((0, 2, 3))

    if obj.shape == "box":
        C = _corners(-_half_extent("box", obj.size), _half_extent("box", obj.size))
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


def shape_corners(s: VisualShape, T_link: np.ndarray, visuals: HandVisuals) -> np.ndarray:
    """World points bounding one visual shape placed by its link's ``T_link`` (for the scene's extent)."""
    if s.kind == "mesh" and s.mesh is not None:
        P = visuals.meshes[s.mesh].vertices.astype(float)
        lo, hi = P.min(axis=0), P.max(axis=0)
    else:
        hi = _half_extent(s.kind, s.size)
        lo = -hi
    M = T_link @ np.asarray(s.origin, dtype=float)
    return _corners(lo, hi) @ M[:3, :3].T + M[:3, 3]


@dataclass(frozen=True)
class HandGeometry:
    """The hand's visual shapes that can be placed, and where.

    Attributes:
        visuals: The URDF's visuals, keeping only the shapes of links that have a Pinocchio frame.
        placements: World placement (4 x 4) of each such link at the grasp's configuration.
        warnings: Problems met (missing meshes, links without a frame).
    """

    visuals: HandVisuals
    placements: dict[str, np.ndarray]
    warnings: tuple[str, ...]

    def corners(self) -> np.ndarray:
        """World corners of every shape's box, (8 k, 3)."""
        pts = [shape_corners(s, self.placements[s.link], self.visuals) for s in self.visuals.shapes]
        return np.vstack(pts) if pts else np.zeros((0, 3))

    def link_boxes(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """``(lo, hi, T)`` per link: the box around its shapes in the link frame, and the link's placement."""
        boxes = []
        for link, T in self.placements.items():
            pts = [shape_corners(s, np.eye(4), self.visuals) for s in self.visuals.shapes if s.link == link]
            if pts:
                P = np.vstack(pts)
                boxes.append((P.min(axis=0), P.max(axis=0), T))
        return boxes


def hand_geometry(loaded: LoadedGrasp, max_faces: int = DEFAULT_MAX_FACES,
                  visuals: HandVisuals | None = None) -> HandGeometry:
    """Read the hand's visuals (unless given) and place them at the grasp's configuration."""
    from ..visual import HandVisuals, link_placements, load_visuals

    if visuals is None:
        if loaded.hand.urdf is None:  # an MJCF hand: kinematics only, no link geometry is drawn
            visuals = HandVisuals(loaded.hand.source, (), warnings=(
                f"{loaded.hand.source}: a {loaded.hand.kind.upper()} hand: its link geometry is not drawn",))
        else:
            visuals = load_visuals(loaded.hand.source, max_faces=max_faces, urdf=loaded.hand.urdf)
    warnings = list(visuals.warnings)
    known = set(loaded.hand.links)
    missing = [lk for lk in visuals.links if lk not in known]
    if missing:
        warnings.append(f"{visuals.source}: links {missing} have no Pinocchio frame; not drawn")
    placements = link_placements(loaded.hand, loaded.q, [lk for lk in visuals.links if lk in known])
    from ..loading import hand_pose_matrix

    T_hand = hand_pose_matrix(loaded.spec)  # hand_pose: the root link placed in the world
    if T_hand is not None:
        placements = {lk: T_hand @ T for lk, T in placements.items()}
    shapes = tuple(s for s in visuals.shapes if s.link in placements)
    return HandGeometry(replace(visuals, shapes=shapes), placements, tuple(warnings))
