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
* ``torque_limits:`` ``urdf`` (each actuated joint's ``<limit effort>``) or a mapping column of D -> limit: the
  grasp's ``tau_max`` (:func:`_torque_limits`).
* ``snap: true`` on a contact: its point moves onto the link's surface and
  its normal becomes the surface's outward normal (into the object).
* ``hand_pose:`` the root link placed in the world: links (and ``frame: link`` contacts) move with it, the
  rows of D are in world axes; ``frame: world`` points, the object and the load are in that world.
* ``model:`` of each contact (:mod:`powergrasp.contact_models`): the rows of D (a soft contact's torsion row from
  its link's angular Jacobian, a frictionless contact's single normal row) and the blocks of K follow the layout;
  mimic folding and the transmission act on every row alike.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .contact_models import SOFT, jacobian_rows, layout_of
from .errors import InputError, escape, excerpt, suggest
from .grasp import Grasp
from .hand import Hand, JointInfo
from .resources import resolve_uri
from .spec import GraspSpec, TransmissionSpec, read_spec

__all__ = ["LoadedGrasp", "build_grasp", "load_grasp", "load_hand", "hand_mismatch", "missing_meshes", "hand_pose_matrix",
           "column_names", "HandPart", "hand_part"]


def _block_diag(blocks) -> np.ndarray:
    """Block-diagonal matrix of square blocks in order (each contact's: 3 x 3 point, 4 x 4 soft, 1 x 1 frictionless;
    numpy only: scipy.linalg costs ~0.2 s of CLI start-up)."""
    bs = [np.asarray(b, dtype=float) for b in blocks]
    n = len(bs)
    if n and all(b.shape == (3, 3) for b in bs):  # point contacts: every block at once (the same copies)
        K3 = np.zeros((n, 3, n, 3))
        k = np.arange(n)
        K3[k, :, k, :] = np.array(bs)
        return K3.reshape(3 * n, 3 * n)
    c = sum(b.shape[0] for b in bs)
    K = np.zeros((c, c))
    a = 0
    for b in bs:
        k = b.shape[0]
        K[a : a + k, a : a + k] = b
        a += k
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


@dataclass(frozen=True, eq=False)
class HandPart:
    """What :func:`build_grasp` takes from a spec's ``root:``, ``actuated:`` and ``transmission:`` on a hand (the
    same for every row of a batch: :func:`hand_part` once, given to each row's :func:`build_grasp`).

    Attributes:
        links: The links of the hand proper (below ``root:``, or all).
        mimic: The mimic followers below ``root:`` (``hand.mimic``'s items).
        actuated: The joints that are the columns of D (before the transmission).
        sections: The spec's ``(root, actuated, transmission)`` objects it was made from (a spec whose own are not
            these very objects gets its own).
    """

    links: frozenset[str]
    mimic: dict[str, tuple[str, float, float]]
    actuated: tuple[JointInfo, ...]
    sections: tuple[str | None, tuple[str, ...] | None, TransmissionSpec | None]

    def fits(self, spec: GraspSpec) -> bool:
        """Whether ``spec``'s sections are those this part was made from."""
        r, a, t = self.sections
        return spec.root is r and spec.actuated is a and spec.transmission is t


def hand_part(hand: Hand, spec: GraspSpec) -> HandPart:
    """The :class:`HandPart` of ``spec`` on ``hand`` (raises as :func:`build_grasp` does, naming ``spec``'s fields)."""
    below, links_ok = _hand_part(hand, spec)
    mimic = {f: v for f, v in hand.mimic.items() if f in below}
    actuated = _actuated_joints(hand, spec, below, mimic)
    return HandPart(frozenset(links_ok), mimic, tuple(actuated), (spec.root, spec.actuated, spec.transmission))


def build_grasp(hand: Hand, spec: GraspSpec, part: HandPart | None = None) -> LoadedGrasp:
    """Evaluate a contacts spec on a hand: world points and normals, D, K.

    In named steps: the configuration, the hand proper below ``root:`` (:func:`_hand_part`), the
    actuated joints (:func:`_actuated_joints`), the contact points and normals (:func:`_contact_points`),
    the columns of D with mimic followers folded in (:func:`_joint_columns`) and the transmission
    (:func:`_transmission`).

    ``part``: :func:`hand_part` of a spec with the same ``root``, ``actuated`` and ``transmission`` objects (a batch's
    settings), not found again (else, or ``None``: found from ``spec``).
    """
    q, warnings = _configuration(hand, spec)
    warnings = list(hand.warnings) + list(spec.warnings) + hand_mismatch(hand, spec.hand,
                                                                         spec.source) + warnings
    if part is None or not part.fits(spec):
        part = hand_part(hand, spec)
    links_ok, mimic, actuated = part.links, part.mimic, list(part.actuated)
    T_hand = hand_pose_matrix(spec)
    points, normals = _contact_points(hand, spec, q, links_ok, warnings, T_hand)
    links = [c.link for c in spec.contacts]
    layout = layout_of([c.model for c in spec.contacts], len(links))
    soft = layout.count(SOFT) > 0
    Jv, Jw = _world_jacobians(hand, q, links, points, T_hand, angular=soft)
    J = jacobian_rows(layout, normals, Jv, Jw)  # (c, nv): Jv itself for point contacts
    D = _joint_columns(hand, J, actuated, mimic)
    D, S, joint_names = _transmission(spec, D, [j.name for j in actuated])
    tau_max = _torque_limits(spec, actuated, joint_names, warnings)
    K = _block_diag([c.stiffness for c in spec.contacts])
    grasp = Grasp._from_read(  # K: the reader's checked stiffnesses (not checked again)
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
        tau_max=tau_max,
        model=None if layout.uniform else layout.models,
        mu_torsion=[c.mu_torsion or 0.0 for c in spec.contacts] if soft else None,
    )
    return LoadedGrasp(grasp, hand, spec, q, tuple(warnings), S, tuple(j.name for j in actuated))


def _torque_limits(spec: GraspSpec, actuated: list[JointInfo], columns: list[str],
                   warnings: list[str]) -> np.ndarray | None:
    """The torque limit of each column of D from ``torque_limits:`` (``inf`` where none), or ``None`` without the key.

    ``urdf``: each actuated joint's ``<limit effort>`` (a joint without an effort > 0 is not limited, with a
    warning); not with a ``transmission:`` (its columns are actuators, not URDF joints). A mapping names columns
    of D: the actuated joints, or the transmission's actuators. A limited column may not share a contact's name
    (the margins report both by name).
    """
    tl = spec.torque_limits
    if tl is None:
        return None
    f = "torque_limits"
    if isinstance(tl, str):  # "urdf" (the reader accepts no other string)
        if spec.transmission is not None:
            raise spec.error(f, "'urdf' gives the joints' efforts, but with a transmission the columns of D are "
                             f"actuators ({', '.join(columns)})", "give a mapping actuator: limit")
        eff = np.array([j.effort for j in actuated], dtype=float)
        ok = np.isfinite(eff) & (eff > 0)
        if not ok.any():
            raise spec.error(f, "'urdf': no actuated joint has an effort limit > 0 in the URDF",
                             "give a mapping joint: limit")
        if not ok.all():
            bad = [j.name for j, o in zip(actuated, ok) if not o]
            warnings.append(escape(f"{spec.source}: {f}: urdf: no effort limit > 0 in the URDF for "
                                   f"{', '.join(bad)}: not limited"))
        tau = np.where(ok, eff, np.inf)
    else:
        col = {c: k for k, c in enumerate(columns)}
        what = "actuator" if spec.transmission is not None else "actuated joint"
        tau = np.full(len(columns), np.inf)
        for name, value in tl.items():
            if name not in col:
                raise spec.error(f"{f}.{name}", f"{excerpt(name)} is not an {what} (a column of D: "
                                 f"{', '.join(columns) or 'none'})", suggest(name, columns))
            tau[col[name]] = value
    contacts = {c.name for c in spec.contacts}
    for k in np.flatnonzero(np.isfinite(tau)):
        if columns[k] in contacts:
            raise spec.error(f, f"the limited joint {excerpt(columns[k])} has the name of a contact: rename the contact")
    return tau


def column_names(hand: Hand, spec: GraspSpec, part: HandPart | None = None) -> tuple[str, ...]:
    """The names of D's columns (``Grasp.joint_names``) for a spec on a hand, without its contacts: the actuated
    joints, or the transmission's actuators (``part``: :func:`hand_part` of the spec when already at hand)."""
    names = [j.name for j in (part if part is not None and part.fits(spec) else hand_part(hand, spec)).actuated]
    if spec.transmission is not None:
        return tuple(spec.transmission.actuators)
    return tuple(names)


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


def hand_pose_matrix(spec: GraspSpec) -> np.ndarray | None:
    """The 4x4 placement of the hand's root link in the world (``hand_pose:``), ``None`` for the identity."""
    if spec.hand_pose is None:
        return None
    from .urdf_xml import origin_matrix

    return origin_matrix(spec.hand_pose[:3], spec.hand_pose[3:])


def _world_jacobians(hand: Hand, q: np.ndarray, links: list[str], points: np.ndarray,
                     T_hand: np.ndarray | None, angular: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
    """``(Jv, Jw)``: the point Jacobians (3n, nv) in world axes and, with ``angular``, the links' angular Jacobians
    (3n, nv; else ``None``), from the same frame Jacobians; with ``hand_pose`` T: the points taken back to the root
    frame, each 3-row block of both rotated by T's rotation (the root link is fixed in the world)."""
    if T_hand is None:
        if angular:
            return hand.point_jacobians(q, links, points, angular=True)
        return hand.point_jacobians(q, links, points), None
    R, t = T_hand[:3, :3], T_hand[:3, 3]
    local = (np.asarray(points, dtype=float) - t) @ R
    n = len(links)

    def rotate(J: np.ndarray) -> np.ndarray:
        return np.einsum("ij,njv->niv", R, J.reshape(n, 3, -1)).reshape(3 * n, -1)

    if angular:
        Jv, Jw = hand.point_jacobians(q, links, local, angular=True)
        return rotate(Jv), rotate(Jw)
    return rotate(hand.point_jacobians(q, links, local)), None


def _contact_points(
    hand: Hand, spec: GraspSpec, q: np.ndarray, links_ok: set[str] | frozenset[str], warnings: list[str],
    T_hand: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """World points and normals of the contacts (``frame: link`` moved with the link, ``snap:`` applied).

    ``T_hand``: the placement of the root link in the world (``hand_pose:``; ``None``: the identity).
    Warnings met while snapping (a mesh that cannot be read) are appended to ``warnings``.
    """
    n = len(spec.contacts)
    if n and all(c.frame == "world" and not c.snap for c in spec.contacts):  # the file's points and normals as given
        for i in range(n):
            _check_link(hand, spec, i, links_ok)
        return (np.array([c.point for c in spec.contacts], dtype=float),
                np.array([c.normal for c in spec.contacts], dtype=float))
    points = np.zeros((n, 3))
    normals = np.zeros((n, 3))
    shapes_cache: dict[str, list] = {}
    for i, c in enumerate(spec.contacts):
        _check_link(hand, spec, i, links_ok)
        if c.frame != "link" and not c.snap:  # a world point: the link's placement is not needed
            points[i] = c.point
            normals[i] = c.normal
            continue
        R, p = hand.link_placement(q, c.link)
        if T_hand is not None:
            R, p = T_hand[:3, :3] @ R, T_hand[:3, :3] @ p + T_hand[:3, 3]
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


def _check_link(hand: Hand, spec: GraspSpec, i: int, links_ok: set[str] | frozenset[str]) -> None:
    """``contacts[i].link``: a link of the hand, below ``root:``."""
    link = spec.contacts[i].link
    try:
        hand.check_link(link)
    except InputError as exc:
        raise spec.error(f"contacts[{i}].link", exc.message, exc.hint) from None
    if link not in links_ok:
        raise spec.error(
            f"contacts[{i}].link", f"link {excerpt(link)} is not part of the hand below root {excerpt(spec.root)}"
        )


def _joint_columns(
    hand: Hand, J: np.ndarray, actuated: list[JointInfo], mimic: dict[str, tuple[str, float, float]]
) -> np.ndarray:
    """The actuated joints' columns of J (D's rows over every joint of the model: the contacts' point Jacobians,
    or the rows of their models), each mimic follower folded into its leader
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
    """A :class:`Hand` from a URDF or MJCF path, URDF or MJCF XML text (ROS's ``robot_description``: a string
    starting with ``<``), or an example-robot-data model name."""
    if isinstance(hand, str) and hand.lstrip().startswith("<"):
        return Hand.from_xml(hand)
    from .models import resolve_hand

    return Hand.from_file(resolve_hand(hand))


def hand_mismatch(hand: Hand, stamp: object, source: str) -> list[str]:
    """Warnings when a contacts file's ``hand:`` record (``{name, fingerprint}``, written by ``powergrasp contacts``)
    does not match the hand it is used on: another robot name, or the same names with other kinematics
    (:meth:`Hand.fingerprint`: e.g. the left Allegro hand for a file written on the right one)."""
    if not isinstance(stamp, Mapping):
        return []
    out = []
    name, fp = stamp.get("name"), stamp.get("fingerprint")
    if name is not None and str(name) != hand.name:
        out.append(f"{source}: hand: written for the hand {excerpt(name)} but used on {excerpt(hand.name)}")
    if fp is not None and str(fp) != hand.fingerprint():
        out.append(f"{source}: hand.fingerprint: the kinematics of {excerpt(hand.name)} ({hand.source}) differ from"
                   f" those the file was written for (another or mirrored hand?); check its contacts")
    return [escape(w) for w in out]


def load_grasp(
    urdf: str | os.PathLike | Hand, contacts: str | os.PathLike | GraspSpec, mesh_warnings: bool = True
) -> LoadedGrasp:
    """Load a hand and a contacts YAML into a :class:`LoadedGrasp`.

    ``urdf``: what :func:`load_hand` accepts (a URDF or MJCF path, URDF/MJCF XML text, a model name) or a
    :class:`Hand`; ``contacts``: a path or an already read :class:`~powergrasp.spec.GraspSpec`
    (:func:`~powergrasp.spec.parse_spec` of text from elsewhere, e.g. standard input).
    ``mesh_warnings=False`` leaves out the warning about mesh files that cannot be
    found (for callers that draw the hand and report each missing mesh themselves).
    """
    spec = contacts if isinstance(contacts, GraspSpec) else read_spec(contacts)
    hand = urdf if isinstance(urdf, Hand) else load_hand(urdf)
    loaded = build_grasp(hand, spec)
    mw = missing_meshes(hand) if mesh_warnings else []
    if mw:
        from dataclasses import replace

        loaded = replace(loaded, warnings=tuple(mw) + loaded.warnings)
    return loaded
