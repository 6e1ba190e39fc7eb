"""From files to a :class:`~powergrasp.grasp.Grasp`: a URDF hand plus a contacts YAML.

Besides points, normals, D and K this applies, in order:

* ``root:`` the hand's root link: only joints below it can be actuated and
  every contact must lie on it or below it; the joints above stay fixed at
  the configuration (a hand on an arm).
* URDF ``<mimic>`` tags: a follower joint moves as ``multiplier * leader +
  offset``; its Jacobian column is folded into the leader's
  (``D_leader += multiplier * D_follower``) and it is not a column of D. A
  follower of a follower is resolved to the joint that leads the chain, with
  the product of the multipliers (:class:`~powergrasp.urdf_xml.MimicChain`).
* ``transmission:`` a (joints x actuators) matrix S: D becomes D S, the
  columns of D are the actuators, the torques are actuator efforts.
* ``snap: true`` on a contact: its point moves onto the link's surface and
  its normal becomes the surface's outward normal (into the object).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from .errors import InputError, excerpt
from .grasp import Grasp
from .hand import Hand, JointInfo
from .resources import resolve_uri
from .spec import GraspSpec, read_spec

__all__ = ["LoadedGrasp", "build_grasp", "load_grasp", "load_hand", "missing_meshes"]


def _block_diag(blocks) -> np.ndarray:
    """Block-diagonal matrix of 3 x 3 blocks (numpy only: scipy.linalg costs ~0.2 s of CLI start-up)."""
    n = len(blocks)
    K = np.zeros((3 * n, 3 * n))
    for i, b in enumerate(blocks):
        K[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = np.asarray(b, dtype=float).reshape(3, 3)
    return K


@dataclass(frozen=True)
class LoadedGrasp:
    """A grasp together with the hand, configuration and file it came from.

    Attributes:
        S: The (joints x columns of D) coupling applied (mimic and
            transmission), ``None`` when D's columns are plain joints.
        joints: The joints S's rows refer to (``grasp.joint_names`` are the columns).
    """

    grasp: Grasp
    hand: Hand
    spec: GraspSpec
    q: np.ndarray
    warnings: tuple[str, ...]
    S: np.ndarray | None = None
    joints: tuple[str, ...] = ()


def _joint(hand: Hand, spec: GraspSpec, name: str, fieldname: str) -> JointInfo:
    try:
        return hand.joint(name)
    except InputError as exc:
        raise spec.error(fieldname, exc.message, exc.hint) from None


def build_grasp(hand: Hand, spec: GraspSpec) -> LoadedGrasp:
    """Evaluate a contacts spec on a hand: world points and normals, D, K.

    In named steps: the configuration, the hand proper below ``root:`` (:func:`_hand_part`), the
    actuated joints (:func:`_actuated_joints`), the contact points and normals (:func:`_contact_points`),
    the columns of D with mimic followers folded in (:func:`_joint_columns`) and the transmission
    (:func:`_transmission`).
    """
    q, warnings = _configuration(hand, spec)
    warnings = list(hand.warnings) + list(spec.warnings) + warnings
    below, links_ok = _hand_part(hand, spec)
    mimic = {f: v for f, v in hand.mimic.items() if f in below}
    actuated = _actuated_joints(hand, spec, below, mimic)
    points, normals = _contact_points(hand, spec, q, links_ok, warnings)
    links = [c.link for c in spec.contacts]
    J = hand.point_jacobians(q, links, points)
    D = _joint_columns(hand, J, actuated, mimic)
    D, S, joint_names = _transmission(spec, D, [j.name for j in actuated])
    K = _block_diag([c.stiffness for c in spec.contacts])
    grasp = Grasp.from_arrays(
        points,
        normals,
        D,
        K,
        mu=[c.mu for c in spec.contacts],
        f_min=[c.f_min for c in spec.contacts],
        f_max=[c.f_max for c in spec.contacts],
        origin=spec.origin,
        load=spec.load,
        contact_names=[c.name for c in spec.contacts],
        links=links,
        joint_names=joint_names,
        meta={"urdf": hand.source, "contacts": spec.source, "root": spec.root},
    )
    return LoadedGrasp(grasp, hand, spec, q, tuple(warnings), S, tuple(j.name for j in actuated))


def _hand_part(hand: Hand, spec: GraspSpec) -> tuple[set[str], set[str]]:
    """The joints and the links of the hand proper: below ``root:``, or the whole model."""
    if spec.root is None:
        return {j.name for j in hand.joints}, set(hand.links)
    try:
        return set(hand.joints_below(spec.root)), set(hand.links_below(spec.root))
    except InputError as exc:
        raise spec.error("root", exc.message, exc.hint) from None


def _actuated_joints(
    hand: Hand, spec: GraspSpec, below: set[str], mimic: dict[str, tuple[str, float, float]]
) -> list[JointInfo]:
    """The joints that are columns of D: ``actuated:``, ``transmission.joints`` or every leader below root."""
    tr = spec.transmission
    src: str | None
    if spec.actuated is not None:
        names, src = list(spec.actuated), "actuated"
    elif tr is not None and tr.joints is not None:
        names, src = list(tr.joints), "transmission.joints"
    else:
        names = [j.name for j in hand.joints if j.name in below and j.name not in mimic]
        src = None
    actuated = []
    for i, name in enumerate(names):
        j = _joint(hand, spec, name, f"{src}[{i}]")
        if name not in below:
            raise spec.error(
                f"{src}[{i}]", f"joint {excerpt(name)} is not below root {excerpt(spec.root)}: it is fixed"
            )
        if name in mimic:
            lead = excerpt(mimic[name][0])
            raise spec.error(f"{src}[{i}]", f"joint {excerpt(name)} mimics {lead} (URDF <mimic>): list {lead} instead")
        actuated.append(j)
    return actuated


def _contact_points(
    hand: Hand, spec: GraspSpec, q: np.ndarray, links_ok: set[str], warnings: list[str]
) -> tuple[np.ndarray, np.ndarray]:
    """World points and normals of the contacts (``frame: link`` moved with the link, ``snap:`` applied).

    Warnings met while snapping (a mesh that cannot be read) are appended to ``warnings``.
    """
    n = len(spec.contacts)
    points = np.zeros((n, 3))
    normals = np.zeros((n, 3))
    shapes_cache: dict[str, list] = {}
    for i, c in enumerate(spec.contacts):
        try:
            hand.check_link(c.link)
        except InputError as exc:
            raise spec.error(f"contacts[{i}].link", exc.message, exc.hint) from None
        if c.link not in links_ok:
            raise spec.error(
                f"contacts[{i}].link", f"link {excerpt(c.link)} is not part of the hand below root {excerpt(spec.root)}"
            )
        R, p = hand.link_placement(q, c.link)
        if c.frame == "link":
            points[i] = R @ np.asarray(c.point) + p
            normals[i] = R @ np.asarray(c.normal)
        else:
            points[i] = c.point
            normals[i] = c.normal
        if c.snap:
            points[i], normals[i], _moved, w = _snap(hand, spec, i, (R, p), points[i], shapes_cache)
            warnings.extend(w)
    return points, normals


def _joint_columns(
    hand: Hand, J: np.ndarray, actuated: list[JointInfo], mimic: dict[str, tuple[str, float, float]]
) -> np.ndarray:
    """The actuated joints' columns of the point Jacobians, each mimic follower folded into its leader
    (``hand.mimic``: chains resolved to the leading joint, ``D_leader += multiplier * J_follower``)."""
    D = J[:, [j.idx_v for j in actuated]].copy()
    col = {j.name: k for k, j in enumerate(actuated)}
    for follower, (leader, mult, _off) in mimic.items():
        if leader in col:
            D[:, col[leader]] += mult * J[:, hand.joint(follower).idx_v]
    return D


def _transmission(
    spec: GraspSpec, D: np.ndarray, joint_names: list[str]
) -> tuple[np.ndarray, np.ndarray | None, list[str]]:
    """``(D S, S, actuator names)`` with the ``transmission:`` matrix S, or D and its joints unchanged."""
    tr = spec.transmission
    if tr is None:
        return D, None, joint_names
    if tr.matrix.shape[0] != len(joint_names):
        raise spec.error(
            "transmission.matrix",
            f"has {tr.matrix.shape[0]} rows but there are {len(joint_names)} joints ({', '.join(joint_names) or 'none'});"
            " it must be joints x actuators",
            "list the joints with 'actuated:' or 'transmission.joints' to choose the rows",
        )
    S = np.asarray(tr.matrix, dtype=float)
    return D @ S, S, list(tr.actuators)


def _snap(hand: Hand, spec: GraspSpec, i: int, pose, point, cache):
    from .geometry import link_shapes, snap_point

    link = spec.contacts[i].link
    warnings: list[str] = []
    if link not in cache:
        if hand.urdf is None:
            cache[link] = []
        else:
            cache[link], warnings = link_shapes(hand.urdf, [link])
    if not cache[link]:
        raise spec.error(f"contacts[{i}].snap", f"link {excerpt(link)} has no collision or visual geometry to snap to")
    pt, n, moved = snap_point(cache[link], pose, point)
    return pt, n, moved, warnings


def _configuration(hand: Hand, spec: GraspSpec):
    try:
        return hand.configuration(spec.configuration, source=spec.source)
    except InputError as exc:
        raise spec.error(exc.field or "configuration", exc.message, exc.hint) from None


def missing_meshes(hand: Hand) -> list[str]:
    """Warnings for mesh files the URDF names but that cannot be found (the analysis does not need them)."""
    if hand.urdf is None:
        return []
    missing = sorted(
        {
            g.filename
            for g in hand.urdf.geometries
            if g.kind == "mesh" and g.filename is not None and resolve_uri(g.filename, hand.source) is None
        }
    )
    if not missing:
        return []
    more = f" and {len(missing) - 1} more" if len(missing) > 1 else ""
    return [f"{hand.source}: mesh {missing[0]}{more} not found (drawing skips it; the analysis does not need meshes)"]


def load_hand(hand: str | os.PathLike) -> Hand:
    """A :class:`Hand` from a URDF path or an example-robot-data model name."""
    from .models import resolve_hand

    return Hand.from_urdf(resolve_hand(hand))


def load_grasp(urdf: str | os.PathLike, contacts: str | os.PathLike, mesh_warnings: bool = True) -> LoadedGrasp:
    """Load a hand (URDF path or model name) and a contacts YAML into a :class:`LoadedGrasp`.

    ``mesh_warnings=False`` leaves out the warning about mesh files that cannot be
    found (for callers that draw the hand and report each missing mesh themselves).
    """
    spec = read_spec(contacts)
    hand = load_hand(urdf)
    loaded = build_grasp(hand, spec)
    mw = missing_meshes(hand) if mesh_warnings else []
    if mw:
        from dataclasses import replace

        loaded = replace(loaded, warnings=tuple(mw) + loaded.warnings)
    return loaded
