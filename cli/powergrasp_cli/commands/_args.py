"""Parsing of the small option values shared by ``optimize`` and ``simulate`` (vectors, weights)."""

from __future__ import annotations

import math

from powergrasp.cost import CONSTRAINTS, Weights
from powergrasp.errors import InputError

__all__ = ["parse_vector", "parse_weights"]


def parse_vector(text: str, option: str, length: int | None = None) -> list[float]:
    """``"1, 2.5,-3"`` -> [1.0, 2.5, -3.0]; InputError naming ``option`` otherwise."""
    parts = [p for p in text.replace(";", ",").replace(" ", ",").split(",") if p]
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise InputError(f"must be comma-separated numbers, got {text!r}", field=option) from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise InputError(f"must be finite numbers, got {text!r}", field=option)
    if length is not None and len(vals) != length:
        raise InputError(f"must have {length} components, got {len(vals)}", field=option)
    return vals


def parse_weights(text: str | None) -> Weights:
    """``"1,2,1"`` (max_force, min_normal, friction) or ``"friction=2,max_force=0.5"``."""
    if text is None:
        return Weights()
    try:
        if "=" in text:
            kw = {}
            for item in text.split(","):
                k, _, v = item.partition("=")
                k = k.strip()
                if k not in CONSTRAINTS:
                    raise InputError(f"unknown weight {k!r}", field="--weights", hint="valid: " + ", ".join(CONSTRAINTS))
                kw[k] = float(v)
            return Weights(**kw)
        vals = parse_vector(text, "--weights", 3)
        return Weights(*vals)
    except ValueError as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(str(exc), field="--weights", hint="e.g. --weights 1,1,1 or --weights friction=2") from None
