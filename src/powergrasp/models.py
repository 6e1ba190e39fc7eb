"""Hand models by name: the URDFs shipped by ``example-robot-data``.

The hand argument of every command is a URDF path or a model name. A model
name is the stem of a URDF file of example-robot-data (``allegro_right_hand``,
``panda``, ``ur5_gripper``); when two packages ship the same stem, the name is
qualified by the package folder (``anymal_b_simple_description/anymal``).

What counts as a hand (``powergrasp models``): a model with a *hand root*, a
link whose name contains ``hand``, ``gripper`` or ``palm`` and below which at
least one joint moves (the shallowest such links of each branch: ``palm_link``
of the Allegro hand, ``panda_hand`` of the panda arm). A standalone hand has its hand root at the
root of the URDF; for a hand on an arm or a humanoid, write ``root: LINK`` in
the contacts file to analyse only the hand (joints above it stay fixed).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from .errors import InputError, suggest
from .resources import example_robot_data_dir
from .urdf_xml import MOVING_JOINT_TYPES, UrdfInfo, read_urdf_xml

__all__ = ["ModelInfo", "available_models", "hand_models", "resolve_hand", "describe_model"]

_HAND_WORDS = re.compile(r"hand|gripper|palm", re.IGNORECASE)


@dataclass(frozen=True)
class ModelInfo:
    """A URDF model of example-robot-data.

    Attributes:
        name: Name accepted as the hand argument.
        path: The URDF file.
        package: Its package folder (``allegro_hand_description``).
        dof: Movable (revolute, continuous, prismatic) joints, mimic joints included.
        hand_roots: Hand root links with the number of movable joints below each.
        standalone: The hand root is the root of the URDF (a hand alone).
    """

    name: str
    path: Path
    package: str
    dof: int = 0
    hand_roots: tuple[tuple[str, int], ...] = ()
    standalone: bool = False

    @property
    def is_hand(self) -> bool:
        return bool(self.hand_roots)


@lru_cache(maxsize=4)
def _urdf_files(base: str) -> tuple[tuple[str, Path, str], ...]:
    root = Path(base)
    files = sorted(root.rglob("*.urdf"))
    stems: dict[str, int] = {}
    for f in files:
        stems[f.stem] = stems.get(f.stem, 0) + 1
    out = []
    for f in files:
        pkg = f.relative_to(root).parts[0]
        name = f.stem if stems[f.stem] == 1 else f"{pkg}/{f.stem}"
        out.append((name, f, pkg))
    return tuple(out)


def available_models() -> dict[str, Path]:
    """Every model name of example-robot-data and its URDF path (empty when the package is missing)."""
    base = example_robot_data_dir()
    if base is None:
        return {}
    return {name: f for name, f, _ in _urdf_files(str(base))}


def describe_model(name: str, path: Path, package: str = "") -> ModelInfo:
    """Scan a URDF (XML only, fast) and decide whether it is a hand."""
    info = read_urdf_xml(path)
    dof = sum(1 for j in info.joints if j.kind in MOVING_JOINT_TYPES)
    roots = _hand_roots(info)
    standalone = bool(roots) and roots[0][0] == info.root
    return ModelInfo(name, Path(path), package, dof, tuple(roots), standalone)


def _hand_roots(info: UrdfInfo) -> list[tuple[str, int]]:
    """The hand roots of a checked tree with the movable joints below each, the URDF's root first."""
    # Movable joints below each link in one pass, children before parents (the reader checked the tree).
    parent_of = {j.child: j.parent for j in info.joints}
    below = {lk: 0 for lk in info.links}
    for j in info.joints:
        if j.kind in MOVING_JOINT_TYPES:
            below[j.parent] += 1
    for lk in reversed(info.subtree_links(info.root)):  # depth-first preorder: every parent before its children
        up = parent_of.get(lk)
        if up is not None:
            below[up] += below[lk]

    def movable_below(link: str) -> int:
        return below.get(link, 0)

    out = []
    for lk in info.links:
        if not _HAND_WORDS.search(lk):
            continue
        k = movable_below(lk)
        if k == 0:
            continue
        up, shadowed = parent_of.get(lk), False
        while up is not None:  # keep only the shallowest hand-named link of a branch
            if _HAND_WORDS.search(up) and movable_below(up):
                shadowed = True
                break
            up = parent_of.get(up)
        if not shadowed:
            out.append((lk, k))
    out.sort(key=lambda r: (r[0] != info.root,))
    return out


def hand_models() -> list[ModelInfo]:
    """The models of example-robot-data that count as hands (see the module docstring)."""
    base = example_robot_data_dir()
    if base is None:
        return []
    out = []
    for name, f, pkg in _urdf_files(str(base)):
        try:
            mi = describe_model(name, f, pkg)
        except InputError:
            continue
        if mi.is_hand:
            out.append(mi)
    return out


def resolve_hand(arg: str | os.PathLike, field: str = "HAND") -> Path:
    """The URDF file named by the hand argument: an existing path or a model name.

    Raises:
        InputError: neither an existing file nor a known model (closest names suggested).
    """
    s = str(arg)
    p = Path(s)
    if p.exists():
        if not p.is_file():
            raise InputError("not a regular file", file=s, field=field)
        return p
    models = available_models()
    key = s[:-5] if s.endswith(".urdf") else s
    if key in models:
        return models[key]
    base = example_robot_data_dir()
    if base is not None:  # package/stem also works for unambiguous stems
        for _, f, pkg in _urdf_files(str(base)):
            if key == f"{pkg}/{f.stem}":
                return f
    looks_like_path = os.sep in s or s.endswith(".urdf")
    if not models:
        raise InputError(
            "file not found (and example-robot-data is not installed, so no model names are known)", file=s, field=field,
            hint="pip install 'powergrasp[models]' for the hand models by name",
        )
    hint = suggest(key, list(models)) or "run 'powergrasp models' to list the hand models"
    what = "file not found" if looks_like_path else "neither a URDF file nor an example-robot-data model name"
    raise InputError(what, file=s, field=field, hint=hint)
