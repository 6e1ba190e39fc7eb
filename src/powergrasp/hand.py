"""The hand: a Pinocchio model from a URDF, configurations by joint name, contact Jacobians.

This is the only module of the library that talks to Pinocchio for kinematics.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from .errors import InputError
from .spec import suggest
from .urdf_xml import UrdfInfo, read_urdf_xml

__all__ = ["Hand", "JointInfo"]


@dataclass(frozen=True)
class JointInfo:
    """A one-degree-of-freedom joint of the hand.

    Attributes:
        name: URDF joint name.
        kind: ``revolute``, ``continuous`` or ``prismatic``.
        idx_q: Index in the configuration vector.
        idx_v: Index in the velocity vector (column of the full Jacobian).
        lower, upper: Position limits (``-inf``/``inf`` when absent).
    """

    name: str
    kind: str
    idx_q: int
    idx_v: int
    lower: float
    upper: float


def _joint_kind(jmodel) -> str | None:
    short = jmodel.shortname()
    if short.startswith("JointModelRUB"):
        return "continuous"
    if short.startswith("JointModelR"):
        return "revolute"
    if short.startswith("JointModelP") and not short.startswith("JointModelPlanar"):
        return "prismatic"
    return None


class Hand:
    """A hand model built from a URDF file with Pinocchio.

    Args:
        model: A ``pinocchio.Model``.
        source: Where it came from (for messages).
    """

    def __init__(self, model, source: str = "<model>", urdf: UrdfInfo | None = None):
        import pinocchio as pin

        self._pin = pin
        self.model = model
        self.data = model.createData()
        self.source = source
        joints = []
        unsupported = []
        for jid in range(1, model.njoints):
            jm = model.joints[jid]
            kind = _joint_kind(jm)
            name = model.names[jid]
            if kind is None:
                unsupported.append((name, jm.shortname()))
                continue
            lo = float(model.lowerPositionLimit[jm.idx_q]) if kind != "continuous" else -math.inf
            hi = float(model.upperPositionLimit[jm.idx_q]) if kind != "continuous" else math.inf
            joints.append(JointInfo(name, kind, jm.idx_q, jm.idx_v, lo, hi))
        if unsupported:
            name, short = unsupported[0]
            raise InputError(
                f"joint type {short} is not supported (only revolute, continuous and prismatic)",
                file=source,
                field=f"joint {name}",
            )
        self.joints: tuple[JointInfo, ...] = tuple(joints)
        self._joint_by_name = {j.name: j for j in joints}
        self.links: tuple[str, ...] = tuple(
            f.name for f in model.frames if f.type == pin.FrameType.BODY
        )
        self.urdf = urdf
        # URDF <mimic> tags: follower joint -> (leader joint, multiplier, offset)
        self.mimic: dict[str, tuple[str, float, float]] = {}
        if urdf is not None:
            for uj in urdf.joints:
                if uj.mimic and uj.name in self._joint_by_name and uj.mimic[0] in self._joint_by_name:
                    self.mimic[uj.name] = uj.mimic

    @classmethod
    def from_urdf(cls, path: str | os.PathLike, package_dirs: Sequence[str] = ()) -> "Hand":
        """Build the kinematic model of a URDF file (meshes are not needed)."""
        import pinocchio as pin

        p = Path(path)
        src = str(path)
        if not p.exists():
            raise InputError("file not found", file=src)
        if not p.is_file():
            raise InputError("not a regular file", file=src)
        info = read_urdf_xml(p)  # clear messages for XML errors; mimic tags and geometry
        if not info.links:
            raise InputError("URDF does not parse: no <link> element", file=src, field="urdf")
        try:
            model = pin.buildModelFromUrdf(str(p))
        except Exception as exc:  # Pinocchio raises ValueError/RuntimeError on bad URDF
            msg = " ".join(str(exc).split()) or type(exc).__name__
            raise InputError(f"URDF does not parse: {msg}", file=src, field="urdf") from None
        return cls(model, source=src, urdf=info)

    def joints_below(self, link: str) -> tuple[str, ...]:
        """Names of the 1-DOF joints below ``link`` (those that move it relative to ``link``), model order."""
        self.check_link(link, field="root")
        if self.urdf is not None and link in self.urdf.links:
            below = {j.name for j in self.urdf.subtree_joints(link)}
            return tuple(j.name for j in self.joints if j.name in below)
        # link created by Pinocchio only: joints whose support contains the link's parent joint
        fid = self._frame_id(link)
        parent = self.model.frames[fid].parentJoint
        out = []
        for j in self.joints:
            jid = self.model.getJointId(j.name)
            if parent in list(self.model.supports[jid]) and jid != parent:
                out.append(j.name)
        return tuple(out)

    def links_below(self, link: str) -> tuple[str, ...]:
        """``link`` and every link below it (its subtree)."""
        self.check_link(link, field="root")
        if self.urdf is not None and link in self.urdf.links:
            return tuple(self.urdf.subtree_links(link))
        return tuple(self.links)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the 1-DOF joints, in Pinocchio's (depth-first) order."""
        return tuple(j.name for j in self.joints)

    def joint(self, name: str, field: str = "joint") -> JointInfo:
        """The joint called ``name``; raises :class:`InputError` with suggestions."""
        try:
            return self._joint_by_name[name]
        except KeyError:
            raise InputError(
                f"unknown joint {name!r} in {Path(self.source).name}", field=field, hint=suggest(name, self.joint_names)
            ) from None

    def check_link(self, name: str, field: str = "link") -> None:
        """Raise :class:`InputError` with suggestions when ``name`` is not a link."""
        if name not in self.links:
            raise InputError(
                f"unknown link {name!r} in {Path(self.source).name}", field=field, hint=suggest(name, self.links)
            )

    def configuration(self, values: Mapping[str, float], source: str | None = None) -> tuple[np.ndarray, list[str]]:
        """Configuration vector from joint positions by name (others at neutral).

        Joints that follow another by a URDF ``<mimic>`` tag are set from
        their leader unless given (a given value that differs is warned about).

        Returns:
            ``(q, warnings)``; a warning is issued for a value outside the
            joint's limits.
        """
        q = self._pin.neutral(self.model)
        warnings = []
        where = f"{source}: " if source else ""
        values = dict(values)
        for follower, (leader, mult, off) in self.mimic.items():  # URDF <mimic>: follow the leader
            want = mult * float(values.get(leader, 0.0)) + off
            if follower not in values:
                values[follower] = want
            elif abs(values[follower] - want) > 1e-9 * max(1.0, abs(want)):
                warnings.append(
                    f"{where}configuration.{follower}: {values[follower]:g} differs from its URDF <mimic> value"
                    f" {mult:g} * {leader} + {off:g} = {want:g}"
                )
        for name, value in values.items():
            j = self.joint(name, field=f"configuration.{name}")
            if j.kind == "continuous":
                q[j.idx_q] = math.cos(value)
                q[j.idx_q + 1] = math.sin(value)
            else:
                q[j.idx_q] = value
                if value < j.lower - 1e-12 or value > j.upper + 1e-12:
                    warnings.append(
                        f"{where}configuration.{name}: {value:g} is outside the joint limits [{j.lower:g}, {j.upper:g}]"
                    )
        return q, warnings

    def positions(self, q: np.ndarray) -> dict[str, float]:
        """Joint positions by name from a configuration vector."""
        out = {}
        for j in self.joints:
            if j.kind == "continuous":
                out[j.name] = math.atan2(q[j.idx_q + 1], q[j.idx_q])
            else:
                out[j.name] = float(q[j.idx_q])
        return out

    def _frame_id(self, link: str) -> int:
        fid = self.model.getFrameId(link, self._pin.FrameType.BODY)
        if fid >= self.model.nframes:  # Pinocchio returns nframes for unknown names
            self.check_link(link)
        return fid

    def link_placement(self, q: np.ndarray, link: str) -> tuple[np.ndarray, np.ndarray]:
        """World rotation (3x3) and position (3,) of a link frame at configuration ``q``."""
        pin = self._pin
        fid = self._frame_id(link)
        pin.forwardKinematics(self.model, self.data, q)
        M = pin.updateFramePlacement(self.model, self.data, fid)
        return np.array(M.rotation), np.array(M.translation)

    def point_jacobians(self, q: np.ndarray, links: Sequence[str], points: np.ndarray) -> np.ndarray:
        """Translational Jacobians of world points fixed on links.

        Args:
            q: Configuration vector.
            links: Link carrying each point.
            points: World points, shape (n, 3).

        Returns:
            Array (3n, nv): rows ``3i..3i+2`` give the velocity of point i in
            world axes (``LOCAL_WORLD_ALIGNED``) per unit joint velocity.
        """
        pin = self._pin
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        nv = model.nv
        out = np.zeros((3 * len(links), nv))
        for i, (link, c) in enumerate(zip(links, np.asarray(points, dtype=float))):
            fid = self._frame_id(link)
            J = np.asarray(pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)).reshape(6, nv)
            r = c - np.asarray(data.oMf[fid].translation)
            # v_c = v_f + omega x r = J_v - S(r) J_w
            out[3 * i : 3 * i + 3] = J[:3] - np.cross(r, J[3:].T).T
        return out

    def frame_positions(self, q: np.ndarray) -> None:
        """Update forward kinematics and frame placements for ``q`` (helper for drawing)."""
        self._pin.forwardKinematics(self.model, self.data, q)
        self._pin.updateFramePlacements(self.model, self.data)
