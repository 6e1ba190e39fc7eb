"""Parsing of the small option values shared by the subcommands (finite numbers, vectors, weights)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import typer

from powergrasp.errors import InputError, excerpt

if TYPE_CHECKING:
    from powergrasp.cost import Weights

__all__ = ["JSON", "QUIET", "VERBOSE", "finite", "option_name", "parse_vector", "parse_weights"]


def option_name(param: typer.CallbackParam) -> str:
    """The long name of an option (``--zeta``) for messages."""
    opts = list(getattr(param, "opts", []) or [])
    longs = [o for o in opts if o.startswith("--")]
    return (longs or opts or [str(param.name)])[0]


def _quiet(param: typer.CallbackParam, value: bool) -> bool:
    if value:
        from ..common import set_verbosity, verbosity

        if verbosity() > 0:
            raise InputError("cannot be combined with -v/--verbose", field="-q/--quiet")
        set_verbosity(-1)
    return value


def _verbose(param: typer.CallbackParam, value: bool) -> bool:
    if value:
        from ..common import set_verbosity, verbosity

        if verbosity() < 0:
            raise InputError("cannot be combined with -q/--quiet", field="-v/--verbose")
        set_verbosity(1)
    return value


QUIET = typer.Option(False, "-q", "--quiet", callback=_quiet, help="Print only errors (no tables, no warnings).")
"""The ``-q/--quiet`` option of every command (``quiet: bool = QUIET``); ``--json`` still prints its object."""
VERBOSE = typer.Option(False, "-v", "--verbose", callback=_verbose,
                       help="Also print timings, the kernel backend and the tolerances (on stderr).")
"""The ``-v/--verbose`` option of every command (``verbose: bool = VERBOSE``)."""
JSON = typer.Option(False, "--json", help="Print one JSON object on stdout.")
"""The ``--json`` option of every command that reports results."""


def finite(param: typer.CallbackParam, value: float | None) -> float | None:
    """Callback of every float option: ``inf`` and ``nan`` are refused (InputError naming the option, exit 2).

    Use as ``typer.Option(..., callback=finite)``; it runs while the command line is parsed, before any work.
    """
    if value is not None and not math.isfinite(value):
        raise InputError(f"must be a finite number, got {value}", field=option_name(param))
    return value


def parse_vector(text: str, option: str, length: int | None = None) -> list[float]:
    """``"1, 2.5,-3"`` -> [1.0, 2.5, -3.0]; InputError naming ``option`` otherwise."""
    parts = [p for p in text.replace(";", ",").replace(" ", ",").split(",") if p]
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise InputError(f"must be comma-separated numbers, got {excerpt(text)}", field=option) from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise InputError(f"must be finite numbers, got {excerpt(text)}", field=option)
    if length is not None and len(vals) != length:
        raise InputError(f"must have {length} components, got {len(vals)}", field=option)
    return vals


def parse_weights(text: str | None) -> Weights:
    """``"1,2,1"`` (max_force, min_normal, friction), ``"1,2,1,1"`` (and torque) or ``"friction=2,torque=0.5"``."""
    from powergrasp.cost import WEIGHT_KINDS, Weights  # here: `analyze` needs none of the cost module

    if text is None:
        return Weights()
    try:
        if "=" in text:
            kw = {}
            for item in text.split(","):
                k, _, v = item.partition("=")
                k = k.strip()
                if k not in WEIGHT_KINDS:
                    raise InputError(f"unknown weight {excerpt(k)}", field="--weights", hint="valid: " + ", ".join(WEIGHT_KINDS))
                x = float(v)
                if not math.isfinite(x):
                    raise InputError(f"{k}: must be a finite number, got {excerpt(v)}", field="--weights")
                kw[k] = x
            return Weights(**kw)
        vals = parse_vector(text, "--weights", 4 if text.count(",") == 3 else 3)
        return Weights(*vals)
    except ValueError as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(str(exc), field="--weights", hint="e.g. --weights 1,1,1 or --weights friction=2") from None
