"""The hand: a Pinocchio model from a URDF or an MJCF file, configurations by joint name, contact Jacobians.

This is the only module of the library that talks to Pinocchio for kinematics. A hand comes from

* a URDF file (:meth:`Hand.from_urdf`) or URDF text (:meth:`Hand.from_urdf_string`: ROS's ``robot_description``);
* an MJCF (MuJoCo) file (:meth:`Hand.from_mjcf`) or MJCF text: Pinocchio's MJCF reader builds the kinematics
  (bodies are the links, hinge and slide joints the joints); the drawing of link geometry and ``snap:`` need a
  URDF (MJCF geometry is not read);
* :meth:`Hand.from_file` / :meth:`Hand.from_xml` choose between the two by the root element (``<robot>`` or
  ``<mujoco>``) or, for a file, its extension (``.urdf``; ``.xml``/``.mjcf``).

:meth:`Hand.fingerprint` is a short digest of the kinematics (joint names, types, axes and the placement of
every link at the neutral configuration) that a contacts file can record (``hand:``) to be warned when it is
used on another hand, e.g. the left Allegro hand instead of the right (same names, mirrored geometry).
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Literal, Mapping, Sequence, overload

import numpy as np

from .errors import InputError, excerpt, suggest
from .urdf_xml import MAX_URDF_BYTES, UrdfInfo, parse_urdf_xml, read_urdf_xml

__all__ = ["Hand", "JointInfo", "MIMIC_TOL", "MJCF_SUFFIXES", "one_line_cpp", "xml_root"]

MJCF_SUFFIXES = (".xml", ".mjcf")
"""File extensions read as MJCF (MuJoCo) when the root element does not decide (``.urdf`` is read as URDF)."""

_XML_SKIP = re.compile(r"\s*(<\?.*?\?>|<!--.*?-->|<!DOCTYPE[^>]*>)", re.S)
_XML_TAG = re.compile(r"\s*<\s*([A-Za-z_][\w.:-]*)")
_NAME_ATTR = re.compile(r"""\b(?:name|model)\s*=\s*(?:"([^"]*)"|'([^']*)')""")


def xml_root(text: str) -> tuple[str | None, str]:
    """The root element's tag of XML text (``robot``, ``mujoco``; ``None`` when not XML) and its ``name``/``model``
    attribute (``""`` when absent); declarations and comments before it are skipped."""
    pos = 0
    while True:
        m = _XML_SKIP.match(text, pos)
        if not m or m.end() == pos:
            break
        pos = m.end()
    m = _XML_TAG.match(text, pos)
    if m is None:
        return None, ""
    end = text.find(">", m.end())
    attrs = _NAME_ATTR.search(text, m.end(), end if end >= 0 else len(text))
    return m.group(1), (attrs.group(1) or attrs.group(2) or "") if attrs else ""


@dataclass(frozen=True)
class JointInfo:
    """A one-degree-of-freedom joint of the hand.

    Attributes:
        name: URDF joint name.
        kind: ``revolute``, ``continuous`` or ``prismatic``.
        idx_q: Index in the configuration vector.
        idx_v: Index in the velocity vector (column of the full Jacobian).
        lower, upper: Position limits (``-inf``/``inf`` when absent).
        effort: The URDF's ``<limit effort>`` [force*length or force] (Pinocchio's ``effortLimit``; ``inf``
            without a ``<limit>`` element).
    """

    name: str
    kind: str
    idx_q: int
    idx_v: int
    lower: float
    upper: float
    effort: float = math.inf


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
    import tempfile

    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield out
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            out.append(tmp.read(65536).decode("utf-8", errors="replace"))


def _build_mjcf(path: str, source: str):
    """Pinocchio's model of an MJCF file, its refusal as one InputError line; ``(model, warnings)``."""
    import pinocchio as pin

    err: Exception | None = None
    with _stderr_captured() as captured:
        try:
            model = pin.buildModelFromMJCF(path)
        except Exception as exc:  # Pinocchio raises ValueError/RuntimeError on a bad MJCF
            err = exc
    logged = captured[0] if captured else ""
    if err is not None:
        raise InputError(f"MJCF does not parse: {one_line_cpp(str(err)) or type(err).__name__}", file=source,
                         field="mjcf")
    warns = [f"{source}: MJCF: {one_line_cpp(ln)}" for ln in logged.splitlines() if ln.strip()]
    return model, warns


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

    def __init__(self, model, source: str = "<model>", urdf: UrdfInfo | None = None, warnings: Sequence[str] = (),
                 robot_name: str | None = None, source_format: str = "urdf"):
        import pinocchio as pin

        self._pin = pin
        self.model = model
        self.name: str = robot_name if robot_name is not None else (urdf.name if urdf is not None else str(model.name))
        """The robot's name (URDF ``<robot name>``, MJCF ``<mujoco model>``)."""
        self.kind = source_format
        """``urdf`` or ``mjcf``: the format the hand was read from."""
        self.data = model.createData()
        self._frame_ids: dict[str, int] = {}  # link -> Pinocchio frame id (_frame_id)
        self._below_cache: dict[tuple[str, str], tuple[str, ...]] = {}  # (joints|links, link) -> names (_below)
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
            joints.append(JointInfo(name, kind, jm.idx_q, jm.idx_v, lo, hi, float(model.effortLimit[jm.idx_v])))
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

    @classmethod
    def from_urdf_string(cls, text: str, source: str = "<robot_description>") -> "Hand":
        """The hand of URDF text, e.g. ROS's ``robot_description`` parameter (same checks as a file).

        ``package://`` meshes are found through ``ROS_PACKAGE_PATH``/``AMENT_PREFIX_PATH``
        (:func:`powergrasp.resources.resolve_uri`); relative mesh paths cannot be (there is no file).
        """
        if len(text.encode("utf-8", errors="replace")) > MAX_URDF_BYTES:
            raise InputError(f"is larger than {MAX_URDF_BYTES:,} bytes: not a URDF", file=source, field="urdf")
        info = parse_urdf_xml(text, source=source)
        model, warnings = _build_model(info)
        return cls(model, source=source, urdf=info, warnings=warnings)

    @classmethod
    def from_mjcf(cls, path: str | os.PathLike) -> "Hand":
        """The hand of an MJCF (MuJoCo) file: Pinocchio's ``buildModelFromMJCF`` (kinematics only).

        The file is first checked as the URDF files are (size, binary, UTF-8) and must have a ``<mujoco>`` root.
        """
        from .files import read_text

        src = str(path)
        text = read_text(path, kind="MJCF XML file", max_bytes=MAX_URDF_BYTES, field="mjcf")
        tag, name = xml_root(text)
        if tag != "mujoco":
            raise InputError(f"MJCF does not parse: top element <{str(tag)[:60]}> is not <mujoco>", file=src,
                             field="mjcf")
        model, warnings = _build_mjcf(os.fspath(path), src)
        return cls(model, source=src, warnings=warnings, robot_name=name or Path(src).stem, source_format="mjcf")

    @classmethod
    def from_file(cls, path: str | os.PathLike) -> "Hand":
        """A URDF or an MJCF file, told apart by the root element (``<robot>``/``<mujoco>``), else the extension."""
        from .files import read_text

        text = read_text(path, kind="URDF or MJCF XML file", max_bytes=MAX_URDF_BYTES, field="urdf")
        tag, _name = xml_root(text)
        if tag == "mujoco" or (tag != "robot" and Path(path).suffix.lower() in MJCF_SUFFIXES):
            return cls.from_mjcf(path)
        info = parse_urdf_xml(text, source=str(path))  # the text just read: what from_urdf would read again
        model, warnings = _build_model(info)
        return cls(model, source=str(path), urdf=info, warnings=warnings)

    @classmethod
    def from_xml(cls, text: str, source: str = "<robot_description>") -> "Hand":
        """The hand of URDF or MJCF *text* (by its root element; an MJCF is handed to Pinocchio as a temporary file,
        so it may not include other files by relative path)."""
        tag, name = xml_root(text)
        if tag != "mujoco":
            return cls.from_urdf_string(text, source=source)
        import tempfile

        with tempfile.TemporaryDirectory(prefix="powergrasp-mjcf-") as tmp:
            f = Path(tmp) / "model.xml"
            f.write_text(text, encoding="utf-8")
            model, warnings = _build_mjcf(str(f), source)
        return cls(model, source=source, warnings=warnings, robot_name=name or source, source_format="mjcf")

    def stamp(self) -> dict[str, str]:
        """What ``powergrasp contacts`` records as a contacts file's ``hand:``: the name and the :meth:`fingerprint`."""
        return {"name": self.name, "fingerprint": self.fingerprint()}

    def fingerprint(self) -> str:
        """A digest of the kinematics: joint names, types and axes in model order, every link's name and placement
        at the neutral configuration (6 significant digits of the hand's size). Equal for the same hand in URDF or
        MJCF, different for a mirrored hand with the same names (left vs right); meshes and limits do not count."""
        import hashlib

        pin = self._pin
        q = pin.neutral(self.model)
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        frames = [(f.name, self.data.oMf[k]) for k, f in enumerate(self.model.frames) if f.type == pin.FrameType.BODY]
        scale = max([float(np.abs(M.translation).max()) for _, M in frames] + [1e-12])

        def num(x: float, unit: float) -> str:
            v = round(float(x) / unit, 5)
            return "0" if v == 0 else f"{v:.5f}"

        parts = []
        for j in self.joints:  # the motion subspace S (linear; angular) in world axes: the joint's axis and kind
            jid = self.model.getJointId(j.name)
            S = np.asarray(self.data.joints[jid].S, dtype=float).reshape(6)
            R = np.asarray(self.data.oMi[jid].rotation)
            parts.append(f"J {j.name} {j.kind} " + " ".join(num(a, 1.0) for a in (*(R @ S[:3]), *(R @ S[3:]))))
        for name, M in sorted(frames, key=lambda t: t[0]):
            parts.append(f"L {name} " + " ".join(num(t, scale) for t in M.translation)
                         + " " + " ".join(num(r, 1.0) for r in np.asarray(M.rotation).ravel()))
        return "sha256:" + hashlib.sha256("\n".join(parts).encode("utf-8")).hexdigest()[:16]

    def _frames_below(self, link: str) -> set[int]:
        """Ids of the frames whose chain of parent frames reaches the link's frame (the frame itself included)."""
        top = self._frame_id(link)
        frames = self.model.frames
        below: set[int] = set()
        for k in range(len(frames)):
            f, seen = k, 0
            while seen <= len(frames):
                if f == top:
                    below.add(k)
                    break
                parent = int(frames[f].parentFrame)
                if parent == f:
                    break
                f, seen = parent, seen + 1
        return below

    def _below(self, what: str, link: str, find) -> tuple[str, ...]:
        """``find(link)`` (the joints or links below ``link``), found once per link (the model does not change)."""
        got = self._below_cache.get((what, link))
        if got is None:
            got = self._below_cache[(what, link)] = find(link)
        return got

    def joints_below(self, link: str) -> tuple[str, ...]:
        """Names of the 1-DOF joints below ``link`` (those that move it relative to ``link``), model order."""
        return self._below("joints", link, self._joints_below)

    def _joints_below(self, link: str) -> tuple[str, ...]:
        self.check_link(link, field="root")
        if self.urdf is not None and link in self.urdf.links:
            below = {j.name for j in self.urdf.subtree_joints(link)}
            return tuple(j.name for j in self.joints if j.name in below)
        # no URDF tree (MJCF) or a link created by Pinocchio only: the joint frames below the link's frame
        pin = self._pin
        names = {self.model.frames[k].name for k in self._frames_below(link)
                 if self.model.frames[k].type == pin.FrameType.JOINT}
        return tuple(j.name for j in self.joints if j.name in names)

    def links_below(self, link: str) -> tuple[str, ...]:
        """``link`` and every link below it (its subtree)."""
        return self._below("links", link, self._links_below)

    def _links_below(self, link: str) -> tuple[str, ...]:
        self.check_link(link, field="root")
        if self.urdf is not None and link in self.urdf.links:
            return tuple(self.urdf.subtree_links(link))
        pin = self._pin
        below = self._frames_below(link)
        return tuple(f.name for k, f in enumerate(self.model.frames) if k in below and f.type == pin.FrameType.BODY)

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
            j = self._joint_by_name.get(name)
            if j is None:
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
        """The Pinocchio frame of a link (InputError with suggestions for an unknown one), looked up once per link
        name: a frame's id never changes (frames added to the model come after it), and an unknown name, for which
        Pinocchio returns ``nframes``, is refused, not kept."""
        fid = self._frame_ids.get(link)
        if fid is None:
            fid = self.model.getFrameId(link, self._pin.FrameType.BODY)
            if fid >= self.model.nframes:  # Pinocchio returns nframes for unknown names
                self.check_link(link)
            self._frame_ids[link] = fid
        return fid

    def link_placement(self, q: np.ndarray, link: str) -> tuple[np.ndarray, np.ndarray]:
        """World rotation (3x3) and position (3,) of a link frame at configuration ``q``."""
        pin = self._pin
        fid = self._frame_id(link)
        pin.forwardKinematics(self.model, self.data, q)
        M = pin.updateFramePlacement(self.model, self.data, fid)
        return np.array(M.rotation), np.array(M.translation)

    @overload
    def point_jacobians(self, q: np.ndarray, links: Sequence[str], points: np.ndarray,
                        angular: Literal[False] = False) -> np.ndarray: ...

    @overload
    def point_jacobians(self, q: np.ndarray, links: Sequence[str], points: np.ndarray,
                        angular: Literal[True]) -> tuple[np.ndarray, np.ndarray]: ...

    def point_jacobians(self, q: np.ndarray, links: Sequence[str], points: np.ndarray,
                        angular: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Translational Jacobians of world points fixed on links (and, with ``angular``, the links' angular ones).

        Args:
            q: Configuration vector.
            links: Link carrying each point.
            points: World points, shape (n, 3).
            angular: Also return the angular Jacobians of the links (from the same frame Jacobians).

        Returns:
            Array (3n, nv): rows ``3i..3i+2`` give the velocity of point i in
            world axes (``LOCAL_WORLD_ALIGNED``) per unit joint velocity. With ``angular``: ``(Jv, Jw)``, Jw (3n, nv)
            whose rows ``3i..3i+2`` are the angular velocity of point i's link in world axes (the rows 3:6 of its
            ``LOCAL_WORLD_ALIGNED`` frame Jacobian; a soft contact's torsion row is ``n_i^T Jw_i``).
        """
        pin = self._pin
        model, data = self.model, self.data
        fids = [self._frame_id(link) for link in links]  # (checks the names)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        nv, n = model.nv, len(fids)
        if nv == 0 or n == 0:  # (no joint: getFrameJacobian would crash (segfault) on 6 x 0)
            return (np.zeros((3 * n, nv)), np.zeros((3 * n, nv))) if angular else np.zeros((3 * n, nv))
        uniq = list(dict.fromkeys(fids))  # one Jacobian and one placement per frame
        lwa, oMf = pin.LOCAL_WORLD_ALIGNED, data.oMf
        J1 = np.array([pin.getFrameJacobian(model, data, f, lwa) for f in uniq]).reshape(len(uniq), 6, nv)
        O1 = np.array([oMf[f].translation for f in uniq]).reshape(len(uniq), 3)
        if len(uniq) == n:
            J, org = J1, O1
        else:
            at = {f: k for k, f in enumerate(uniq)}
            pick = [at[f] for f in fids]
            J, org = J1[pick], O1[pick]
        r = np.asarray(points, dtype=float).reshape(-1, 3) - org
        w = J[:, 3:]
        # v_c = v_f + omega x r = J_v - r x J_w, the cross product written out in np.cross's order (the same bits)
        rx, ry, rz = r[:, 0, None], r[:, 1, None], r[:, 2, None]
        cross = np.stack([ry * w[:, 2] - rz * w[:, 1], rz * w[:, 0] - rx * w[:, 2], rx * w[:, 1] - ry * w[:, 0]], axis=1)
        Jv = (J[:, :3] - cross).reshape(3 * n, nv)
        return (Jv, w.reshape(3 * n, nv)) if angular else Jv

    def frame_positions(self, q: np.ndarray) -> None:
        """Update forward kinematics and frame placements for ``q`` (helper for drawing)."""
        self._pin.forwardKinematics(self.model, self.data, q)
        self._pin.updateFramePlacements(self.model, self.data)

