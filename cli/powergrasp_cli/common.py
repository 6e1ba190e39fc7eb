"""Helpers shared by the subcommands: loading with warnings, JSON output, consoles."""

from __future__ import annotations

import json
import math
import sys

import numpy as np
from rich.console import Console

from pathlib import Path

from powergrasp.errors import InputError
from powergrasp.loading import LoadedGrasp, load_grasp

__all__ = ["HAND_HELP", "out", "err", "load", "print_json", "jsonable", "fmt_vec", "check_output"]

HAND_HELP = "URDF file of the hand, or an example-robot-data model name (see 'powergrasp models')."

# Tables keep a readable width when piped (rich falls back to 80 columns without a terminal).
out = Console(highlight=False, soft_wrap=False, width=None if sys.stdout.isatty() else 120)
err = Console(stderr=True, highlight=False)


def load(hand: str, contacts: str, mesh_warnings: bool = True) -> LoadedGrasp:
    """Load the grasp and print its warnings on stderr."""
    loaded = load_grasp(hand, contacts, mesh_warnings=mesh_warnings)
    for w in loaded.warnings:
        print(f"powergrasp: warning: {w}", file=sys.stderr)
    return loaded


def jsonable(obj):
    """Convert numpy types and non-finite floats (to null) for JSON."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        x = float(obj)
        return x if math.isfinite(x) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def print_json(obj) -> None:
    """One JSON object on stdout."""
    sys.stdout.write(json.dumps(jsonable(obj), indent=1))
    sys.stdout.write("\n")


def fmt_vec(v, digits: int = 4) -> str:
    """Compact vector text: ``(0, -0.866, 0.5)``; entries below 1e-6 of the largest (invisible at 4 digits) print as 0."""
    v = [float(x) for x in v]
    big = max((abs(x) for x in v), default=0.0)
    zero = max(1e-12, 1e-6 * big)
    return "(" + ", ".join(f"{x:.{digits}g}" if abs(x) > zero else "0" for x in v) + ")"

def check_output(path: str | None, option: str, overwrite: bool, suffix: str | None = None) -> None:
    """Refuse an output path that would lose a user's file or cannot be written (exit 2)."""
    if path is None:
        return
    p = Path(path)
    if p.is_dir():
        raise InputError("is a folder; give a file name", file=path, field=option)
    if p.exists() and not overwrite:
        raise InputError("file exists; not overwritten", file=path, field=option, hint="pass --overwrite to replace it")
    if not p.resolve().parent.is_dir():
        raise InputError("folder does not exist", file=path, field=option)
    if suffix is not None and p.suffix.lower() != suffix:
        raise InputError(f"must be a {suffix} file", file=path, field=option)
