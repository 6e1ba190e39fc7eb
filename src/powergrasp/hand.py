"""The hand: a Pinocchio model from a URDF, configurations by joint name, contact Jacobians.

This is the only module of the library that talks to Pinocchio for kinematics.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Mapping, Sequence

import numpy as np

from .errors import InputError, excerpt, suggest
from .urdf_xml import UrdfInfo, read_urdf_xml

__all__ = ["Hand", "JointInfo", "MIMIC_TOL", "one_line_cpp"]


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
    if jmodel.nv != 1:
        return None
    if short.startswith("JointModelR") and jmodel.nq == 2:  # RUBX.. and RevoluteUnboundedUnaligned (cos, sin)
        return "continuous"
    if jmodel.nq != 1:
        return None
    if short.startswith("JointModelR"):
        return "revolute"
    if short.startswith("JointModelP") and not short.startswith("JointModelPlanar"):
        return "prismatic"
    return None


MIMIC_TOL = 1e-9
"""Relative tolerance of the check that a follower's configuration matches its URDF ``<mimic>``:
``|given - (multiplier * leader + offset)| <= MIMIC_TOL * max(1, |multiplier * leader + offset|)``."""

_CPP_NOISE = re.compile(r"^(from file:|in function:|at line:?\s*\d+|message:\s*$)", re.IGNORECASE)
_CONSOLE = re.compile(r"^(Error|Warning|Info|Debug):\s*(.*)$")


def one_line_cpp(text: str, limit: int = 400) -> str:
    """A C++ library's multi-line message (Pinocchio's ``From file: ... in function: ...``, urdfdom's
    console lines ``Error: ... at line N in file``) as one readable line that keeps only the reasons."""
    parts: list[str] = []
    for raw in str(text).splitlines():
        line = " ".join(raw.split())
        if not line or _CPP_NOISE.match(line) or line.startswith("at line "):
            continue
        m = _CONSOLE.match(line)
        if m:
            line = m.group(2)
        if line and line not in parts:
            parts.append(line)
    out = "; ".join(parts)
    return out if len(out) <= limit else out[: limit - 3] + "..."


@contextlib.contextmanager
def _stderr_captured() -> Iterator[list[str]]:
    """Capture what C++ code writes on file descriptor 2 (urdfdom logs its reasons there, not in the exception).

    Yields a list that holds the captured text once the block is left. When descriptor 2 cannot be
    duplicated, nothing is captured and the block runs as is.
    """
    out: list[str] = []
    try:
        sys.stderr.flush()
    except (OSError, ValueError, AttributeError):
        pass
    try:
        saved = os.dup(2)
    except OSError:
        yield out
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield out
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            out.append(tmp.read(65536).decode("utf-8", errors="replace"))


def _build_model(info: UrdfInfo):
    """Pinocchio's model of the checked URDF text, with urdfdom's reasons as one line when it refuses.

    Returns ``(model, warnings)``: urdfdom's warnings (logged on stderr) become powergrasp warnings.
    """
    import pinocchio as pin

    src = info.source
    err: Exception | None = None
    with _stderr_captured() as captured:
        try:
            model = pin.buildModelFromXML(info.text)
        except Exception as exc:  # Pinocchio raises ValueError/RuntimeError on a bad URDF
            err = exc
    logged = captured[0] if captured else ""
    if err is not None:
        errors = [ln for ln in logged.splitlines() if ln.lstrip().startswith("Error:")]
        reason = one_line_cpp("\n".join(errors)) if errors else one_line_cpp(str(err))
        raise InputError(f"URDF does not parse: {reason or type(err).__name__}", file=src, field="urdf")
    warns = [f"{src}: urdfdom: {one_line_cpp(ln)}" for ln in logged.splitlines() if ln.lstrip().startswith("Warning:")]
    return model, warns


class Hand:
    """A hand model built from a URDF file with Pinocchio.

    Args:
        model: A ``pinocchio.Model``.
        source: Where it came from (for messages).
    """

    def __init__(self, model, source: str = "<model>", urdf: UrdfInfo | None = None, warnings: Sequence[str] = ()):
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
        # URDF <mimic> tags, chains resolved: follower joint -> (leading joint, multiplier, offset), with
        # position(follower) = multiplier * position(leader) + offset, the leader following nobody.
        self.mimic: dict[str, tuple[str, float, float]] = {}
        self.mimic_path: dict[str, tuple[str, ...]] = {}
        if urdf is not None:
            for mc in urdf.mimic:
                if mc.follower in self._joint_by_name and mc.leader in self._joint_by_name:
                    self.mimic[mc.follower] = (mc.leader, mc.multiplier, mc.offset)
                    self.mimic_path[mc.follower] = mc.path
        self.warnings: tuple[str, ...] = tuple(urdf.warnings if urdf is not None else ()) + tuple(warnings)
        """Doubtful but usable content of the URDF (inverted limits, a <mimic> naming no joint, urdfdom's warnings)."""

    @classmethod
    def from_urdf(cls, path: str | os.PathLike, package_dirs: Sequence[str] = ()) -> "Hand":
        """Build the kinematic model of a URDF file (meshes are not needed).

        The file is read and checked once (:func:`~powergrasp.urdf_xml.read_urdf_xml`) and Pinocchio
        builds the model from that same text.
        """
        info = read_urdf_xml(path)  # the checked XML: clear messages, mimic chains, geometry
        model, warnings = _build_model(info)
        return cls(model, source=str(path), urdf=info, warnings=warnings)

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
                f"unknown joint {excerpt(name)} in {Path(self.source).name}", field=field,
                hint=suggest(name, self.joint_names),
            ) from None

    def check_link(self, name: str, field: str = "link") -> None:
        """Raise :class:`InputError` with suggestions when ``name`` is not a link."""
        if name not in self.links:
            raise InputError(
                f"unknown link {excerpt(name)} in {Path(self.source).name}", field=field, hint=suggest(name, self.links),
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
        for follower, (leader, mult, off) in self.mimic.items():  # URDF <mimic>: follow the leading joint
            want = mult * float(values.get(leader, 0.0)) + off
            if follower not in values:
                values[follower] = want
                continue
            given = float(values[follower])
            tol = MIMIC_TOL * max(1.0, abs(want))
            if not abs(given - want) <= tol:
                path = self.mimic_path.get(follower, (follower, leader))
                via = f" (through {' -> '.join(path)})" if len(path) > 2 else ""
                warnings.append(
                    f"{where}configuration.{follower}: {given:.12g} differs from its URDF <mimic> value"
                    f" {mult:.12g} * {leader} + {off:.12g} = {want:.12g}{via} by {given - want:.3g},"
                    f" more than the tolerance {tol:.3g} ({MIMIC_TOL:g} x max(1, |value|)); the given value is used"
                )
        for name, value in values.items():
            try:
                j = self.joint(name, field=f"configuration.{name}")
            except InputError as exc:  # name where the joint name was written: a file or an option
                raise InputError(exc.message, file=source, field=exc.field, hint=exc.hint) from None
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
        if nv == 0:  # a hand without joints: getFrameJacobian would crash (segfault) on 6 x 0
            for link in links:
                self._frame_id(link)
            return out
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
