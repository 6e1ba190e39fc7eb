"""From files to a :class:`~powergrasp.grasp.Grasp`: a URDF hand plus a contacts YAML."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
from scipy.linalg import block_diag

from .errors import InputError
from .grasp import Grasp
from .hand import Hand
from .spec import GraspSpec, read_spec

__all__ = ["LoadedGrasp", "build_grasp", "load_grasp"]


@dataclass(frozen=True)
class LoadedGrasp:
    """A grasp together with the hand, configuration and file it came from."""

    grasp: Grasp
    hand: Hand
    spec: GraspSpec
    q: np.ndarray
    warnings: tuple[str, ...]


def build_grasp(hand: Hand, spec: GraspSpec) -> LoadedGrasp:
    """Evaluate a contacts spec on a hand: world points and normals, D, K."""
    q, warnings = _configuration(hand, spec)
    warnings = list(spec.warnings) + warnings
    if spec.actuated is None:
        actuated = hand.joints
    else:
        actuated = []
        for i, name in enumerate(spec.actuated):
            try:
                actuated.append(hand.joint(name))
            except InputError as exc:
                raise spec.error(f"actuated[{i}]", exc.message, exc.hint) from None
    links = [c.link for c in spec.contacts]
    points = np.zeros((len(links), 3))
    normals = np.zeros((len(links), 3))
    for i, c in enumerate(spec.contacts):
        try:
            hand.check_link(c.link)
        except InputError as exc:
            raise spec.error(f"contacts[{i}].link", exc.message, exc.hint) from None
        if c.frame == "link":
            R, p = hand.link_placement(q, c.link)
            points[i] = R @ np.asarray(c.point) + p
            normals[i] = R @ np.asarray(c.normal)
        else:
            points[i] = c.point
            normals[i] = c.normal
    J = hand.point_jacobians(q, links, points)
    D = J[:, [j.idx_v for j in actuated]]
    K = block_diag(*[c.stiffness for c in spec.contacts])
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
        joint_names=[j.name for j in actuated],
        meta={"urdf": hand.source, "contacts": spec.source},
    )
    return LoadedGrasp(grasp, hand, spec, q, tuple(warnings))


def _configuration(hand: Hand, spec: GraspSpec):
    try:
        return hand.configuration(spec.configuration, source=spec.source)
    except InputError as exc:
        raise spec.error(exc.field or "configuration", exc.message, exc.hint) from None


def load_grasp(urdf: str | os.PathLike, contacts: str | os.PathLike) -> LoadedGrasp:
    """Load a hand URDF and a contacts YAML into a :class:`LoadedGrasp`."""
    spec = read_spec(contacts)
    hand = Hand.from_urdf(urdf)
    return build_grasp(hand, spec)
