"""The rules of a URDF's kinematic tree, on joints already read (no XML here).

:func:`check_tree`: the links form one tree (unique names, known links, one parent per link, one
root, no cycle). :func:`resolve_mimic`: every ``<mimic>`` follower resolved to the joint that leads
its chain, a joint that follows itself or a cycle refused. :mod:`powergrasp.urdf_xml` reads the
elements and calls both; ``powergrasp models`` and :class:`~powergrasp.hand.Hand` rely on their result.
"""

from __future__ import annotations

from dataclasses import dataclass

from .errors import InputError, excerpt, suggest

__all__ = ["UrdfJoint", "MimicChain", "JOINT_TYPES", "MOVING_JOINT_TYPES", "check_tree", "resolve_mimic"]

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
"""The joint types of the URDF format."""

MOVING_JOINT_TYPES = ("revolute", "continuous", "prismatic")
"""The one-degree-of-freedom joint types powergrasp actuates (and that a ``<mimic>`` can couple)."""


@dataclass(frozen=True)
class UrdfJoint:
    """A ``<joint>`` element.

    Attributes:
        name, kind: Joint name and type (``revolute``, ``fixed``, ...).
        parent, child: Link names.
        mimic: ``(leader joint, multiplier, offset)`` from a ``<mimic>`` tag, or ``None``
            (the tag as written; :attr:`UrdfInfo.mimic` resolves chains of them).
        axis: The ``<axis xyz>`` as written (``(1, 0, 0)`` when absent).
        lower, upper: ``<limit>`` bounds, ``None`` without a ``<limit>`` element.
    """

    name: str
    kind: str
    parent: str
    child: str
    mimic: tuple[str, float, float] | None = None
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    lower: float | None = None
    upper: float | None = None


@dataclass(frozen=True)
class MimicChain:
    """A moving joint that follows another through URDF ``<mimic>`` tags, resolved to the joint that leads.

    ``position(follower) = multiplier * position(leader) + offset``, where ``leader`` is the root of the
    chain (a joint that follows nobody) and ``path`` the joints from the follower up to it: a follower of a
    follower ``c -> b -> a`` (``q_c = m_c q_b + o_c``, ``q_b = m_b q_a + o_b``) has ``multiplier = m_c m_b``
    and ``offset = m_c o_b + o_c``, whatever the order of the joints in the file.
    """

    follower: str
    leader: str
    multiplier: float
    offset: float
    path: tuple[str, ...]


def check_tree(links: list[str], joints: list[UrdfJoint], source: str) -> None:
    """One tree: unique joint names, known links, one parent per link, one root, no cycle.

    Raises:
        InputError: naming the joint (or the file, for two roots) and the link at fault.
    """
    parent_joint = _parent_joints(links, joints, source)
    roots = [lk for lk in links if lk not in parent_joint]
    if len(roots) > 1:
        more = f" and {len(roots) - 2} more" if len(roots) > 2 else ""
        raise InputError(
            f"URDF does not parse: two root links, {excerpt(roots[0])} and {excerpt(roots[1])}{more}:"
            " every link but one must be the child of a joint",
            file=source, field="urdf",
        )
    children: dict[str, list[str]] = {}
    for j in joints:
        children.setdefault(j.parent, []).append(j.child)
    reached: set[str] = set()
    stack = roots[:1]
    while stack:
        lk = stack.pop()
        reached.add(lk)
        stack.extend(children.get(lk, []))
    lost = [lk for lk in links if lk not in reached]
    if lost:
        raise InputError(
            f"URDF does not parse: the joints form a cycle through link {excerpt(lost[0])}"
            f" (joint {excerpt(parent_joint[lost[0]])}); the links must form a tree",
            file=source, field=f"joint {parent_joint[lost[0]]}",
        )


def _parent_joints(links: list[str], joints: list[UrdfJoint], source: str) -> dict[str, str]:
    """The joint above each link that has one; refuses a joint named twice, an unknown link, two parents."""
    known = set(links)
    seen: set[str] = set()
    parent_joint: dict[str, str] = {}
    for j in joints:
        where = f"joint {j.name}"
        if j.name in seen:
            raise InputError(f"URDF does not parse: joint {excerpt(j.name)} is defined twice", file=source, field=where)
        seen.add(j.name)
        for role, lk in (("parent", j.parent), ("child", j.child)):
            if lk not in known:
                raise InputError(
                    f"URDF does not parse: {role} link {excerpt(lk)} is not a <link> of the file", file=source, field=where
                )
        if j.parent == j.child:
            raise InputError(f"URDF does not parse: link {excerpt(j.child)} is its own parent", file=source, field=where)
        if j.child in parent_joint:
            raise InputError(
                f"URDF does not parse: link {excerpt(j.child)} is the child of two joints,"
                f" {excerpt(parent_joint[j.child])} and {excerpt(j.name)}",
                file=source, field=where,
            )
        parent_joint[j.child] = j.name
    return parent_joint


def resolve_mimic(joints: list[UrdfJoint], source: str) -> tuple[tuple[MimicChain, ...], list[str]]:
    """Every moving follower resolved to the joint that leads its chain, and the warnings met.

    A ``<mimic>`` naming no moving joint is a warning (the joint then moves on its own).

    Raises:
        InputError: a joint that mimics itself, or a cycle of ``<mimic>`` tags.
    """
    moving = [j.name for j in joints if j.kind in MOVING_JOINT_TYPES]
    moving_set = set(moving)
    direct: dict[str, tuple[str, float, float]] = {}
    unknown: list[tuple[str, str]] = []
    for j in joints:
        if j.mimic is None or j.kind not in MOVING_JOINT_TYPES:
            continue  # a fixed joint has nothing to follow with
        leader = j.mimic[0]
        if leader == j.name:
            raise InputError(
                f"<mimic joint={excerpt(leader)}>: the joint mimics itself", file=source, field=f"joint {j.name}",
                hint="name the joint it follows, or remove the <mimic> tag",
            )
        if leader not in moving_set:
            unknown.append((j.name, leader))
            continue
        direct[j.name] = j.mimic
    chains = tuple(_chain(follower, direct, source) for follower in direct)
    return chains, _unknown_leader_warnings(unknown, moving, source)


def _chain(follower: str, direct: dict[str, tuple[str, float, float]], source: str) -> MimicChain:
    """Follow ``direct`` (joint -> the joint its tag names) from ``follower`` up to a joint that leads."""
    path = [follower]
    mult, off = 1.0, 0.0
    cur = follower
    while cur in direct:
        leader, m, o = direct[cur]
        off += mult * o  # q_follower = mult * q_cur + off and q_cur = m * q_leader + o
        mult *= m
        if leader in path:
            cycle = " -> ".join(path[path.index(leader):] + [leader])
            raise InputError(
                f"<mimic> cycle {excerpt(cycle, 200)}: no joint of it leads", file=source, field=f"joint {leader}",
                hint="one joint of the chain must have no <mimic> tag",
            )
        path.append(leader)
        cur = leader
    return MimicChain(follower, cur, mult, off, tuple(path))


def _unknown_leader_warnings(unknown: list[tuple[str, str]], moving: list[str], source: str) -> list[str]:
    """One warning for the file about ``<mimic>`` tags naming no moving joint (a model can have many)."""
    if not unknown:
        return []
    name, leader = unknown[0]
    close = suggest(leader, moving)
    hint = f" ({close})" if close else ""
    names = ", ".join(n for n, _ in unknown[1:4]) + (", ..." if len(unknown) > 4 else "")
    more = f"; so do {len(unknown) - 1} more joints ({names})" if len(unknown) > 1 else ""
    return [
        f"{source}: joint {name}: its <mimic> names {excerpt(leader)}, which is not a moving joint of this URDF{hint}:"
        f" {name} moves on its own{more}"
    ]
