"""Finding files a URDF refers to: ``package://`` URIs, relative paths, example-robot-data.

No network, no environment setup needed: ``package://NAME/rest`` is looked up
in the URDF file's ancestor folders, in the models shipped by the
``example-robot-data`` package, in ``ROS_PACKAGE_PATH`` (ROS 1: folders that hold packages) and in
``AMENT_PREFIX_PATH`` (ROS 2: install prefixes; package NAME is ``PREFIX/share/NAME``).
A URDF given as text (``robot_description``, source ``<...>``) has no folder: only the last three apply.
"""

from __future__ import annotations

import os
import sys
from functools import lru_cache
from pathlib import Path
from typing import Iterable, Sequence
from urllib.parse import unquote, urlparse

__all__ = ["example_robot_data_dir", "package_dirs_for", "resolve_uri"]

_ERD_SUFFIX = Path("cmeel.prefix") / "share" / "example-robot-data" / "robots"


@lru_cache(maxsize=1)
def example_robot_data_dir() -> Path | None:
    """Folder of the robot models shipped by the ``example-robot-data`` wheel, or ``None``.

    ``EXAMPLE_ROBOT_DATA_MODEL_DIR`` overrides the search.
    """
    env = os.environ.get("EXAMPLE_ROBOT_DATA_MODEL_DIR")
    if env and Path(env).is_dir():
        return Path(env)
    candidates = [Path(p) for p in sys.path if p]
    candidates += [Path(sys.prefix) / "share" / "example-robot-data" / "robots"]
    for base in candidates:
        for d in (base / _ERD_SUFFIX, base):
            if d.name == "robots" and d.is_dir() and d.parent.name == "example-robot-data":
                return d
    return None


def package_dirs_for(urdf_path: str | os.PathLike | None, extra: Sequence[str | os.PathLike] = ()) -> list[Path]:
    """Folders in which ``package://NAME`` is looked up, most specific first."""
    dirs: list[Path] = [Path(d) for d in extra]
    if urdf_path is not None and os.fspath(urdf_path).startswith("<"):  # text, not a file: "<robot_description>"
        urdf_path = None
    if urdf_path is not None:
        p = Path(urdf_path).resolve().parent
        dirs += [p, *p.parents]
    erd = example_robot_data_dir()
    if erd is not None:  # package://example-robot-data/robots/... and package://NAME_description/...
        dirs += [erd, erd.parent, erd.parent.parent]
    for entry in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
        if entry:
            dirs.append(Path(entry))
    for entry in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):  # ROS 2: PREFIX/share/NAME
        if entry:
            dirs.append(Path(entry) / "share")
    seen: set[Path] = set()
    out: list[Path] = []
    for d in dirs:
        if d not in seen:
            seen.add(d)
            out.append(d)
    return out


def resolve_uri(
    uri: str, urdf_path: str | os.PathLike | None = None, extra_dirs: Iterable[str | os.PathLike] = ()
) -> Path | None:
    """Path of the file a URDF ``filename`` attribute names, or ``None`` when not found.

    Handles ``package://NAME/rest``, ``file://...``, absolute paths and paths
    relative to the URDF file.
    """
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        pkg, _, sub = rest.partition("/")
        for d in package_dirs_for(urdf_path, list(extra_dirs)):
            if d.name == pkg and (d / sub).is_file():
                return d / sub
            if (d / pkg / sub).is_file():
                return d / pkg / sub
        return None
    if uri.startswith("file://"):
        p = Path(unquote(urlparse(uri).path))
        return p if p.is_file() else None
    p = Path(uri)
    if not p.is_absolute() and urdf_path is not None and os.fspath(urdf_path).startswith("<"):
        return None  # a relative path in URDF text: there is no file to be relative to
    if not p.is_absolute() and urdf_path is not None:
        p = Path(urdf_path).resolve().parent / p
    return p if p.is_file() else None
