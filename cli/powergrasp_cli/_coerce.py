"""Option values without pydantic: typer (>= 0.2x) converts every option and argument through a pydantic
``TypeAdapter``; importing pydantic and building the adapters costs a one-shot command ~0.1-0.2 s of its start-up.

:func:`install` makes typer convert the plain ``str``, ``int`` and ``float`` parameters (no min/max, parser,
choices, file or path handling: all the CLI's own) with the same rules and the same messages as pydantic's lax
mode; any other parameter, and any value that is not a string or of the exact type, still goes through
typer's own adapter (built on first use). When typer's internals differ (another version), nothing is changed.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

__all__ = ["install", "parse_int", "parse_float", "INT_MESSAGE", "FLOAT_MESSAGE"]

INT_MESSAGE = "Input should be a valid integer, unable to parse string as an integer"
FLOAT_MESSAGE = "Input should be a valid number, unable to parse string as a number"
# pydantic's lax int from a string: optional sign, digits with single underscores between, an all-zero fraction
_INT = re.compile(r"[+-]?[0-9]+(?:_[0-9]+)*(?:\.0+)?")


def parse_int(text: str) -> int:
    """``text`` as pydantic reads an int from a string (``" 5 "``, ``"+5"``, ``"1_000"``, ``"5.0"``); ValueError else."""
    s = text.strip()
    if not s.isascii() or not _INT.fullmatch(s):
        raise ValueError(INT_MESSAGE)
    return int(s.split(".")[0])


def parse_float(text: str) -> float:
    """``text`` as pydantic reads a float from a string (``"1e-3"``, ``"1_0.5"``, ``"inf"``, ``"nan"``); ValueError else."""
    s = text.strip()
    if not s.isascii():
        raise ValueError(FLOAT_MESSAGE)
    try:
        return float(s)
    except ValueError:
        raise ValueError(FLOAT_MESSAGE) from None


_PARSERS: dict[type, Callable[[str], Any]] = {int: parse_int, float: parse_float, str: str}


def _plain(descriptor: Any) -> bool:
    """A parameter this module converts: str/int/float (and bool flags: their bool values) without typer's extras."""
    info = descriptor.parameter_info
    extras = ("min", "max", "parser")
    return (
        descriptor.annotation in (*_PARSERS, bool)
        and descriptor.file_annotation is None
        and not any(getattr(info, k, None) is not None for k in extras)
        and not descriptor.is_path
        and not descriptor.is_choice
    )


def install() -> bool:
    """Make typer convert plain str/int/float parameters without pydantic; True if installed (idempotent)."""
    try:
        from typer import core
        from typer._click.exceptions import BadParameter
        from typer._coercion import RuntimeParam
    except ImportError:  # another typer: its own conversion stays
        return False
    cls = getattr(core, "_TyperParameter", None)
    original = getattr(cls, "get_runtime_param", None)
    if cls is None or original is None:
        return False
    if getattr(original, "_powergrasp", False):
        return True

    class PlainParam(RuntimeParam):
        """str/int/float from a command-line string, values of the exact type as they are; else typer's adapter."""

        def _coerce_value(self, value: Any, param: Any, ctx: Any) -> Any:
            kind = self.annotation
            if isinstance(value, str) and kind in _PARSERS:
                try:
                    return _PARSERS[kind](value)
                except ValueError as exc:
                    raise BadParameter(str(exc), ctx=ctx, param=param) from None
            if type(value) is kind:
                return value
            if kind is float and type(value) is int:
                return float(value)
            from typer._coercion import build_runtime_param

            return build_runtime_param(param.type_descriptor)._coerce_value(value, param=param, ctx=ctx)

    def get_runtime_param(self: Any) -> Any:
        if self._runtime_param is None:
            try:
                plain = _plain(self.type_descriptor)
            except AttributeError:  # a descriptor of another shape: typer decides
                plain = False
            if plain:
                d = self.type_descriptor
                self._runtime_param = PlainParam(parameter_info=d.parameter_info, annotation=d.annotation)
        return original(self)

    get_runtime_param._powergrasp = True  # type: ignore[attr-defined]
    cls.get_runtime_param = get_runtime_param
    return True
