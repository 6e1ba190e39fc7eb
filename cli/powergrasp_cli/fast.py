"""A command line read without typer and click, for the commands where start-up is most of the run time.

Importing typer (and the click it vendors) and building the command costs ``powergrasp analyze`` about a tenth of
a second. :func:`parse` reads a command line only when it is one click would accept with every value valid:
the positional arguments (exactly as many as the command has), flags and ``--name VALUE`` / ``--name=VALUE``
options, each at most once, anywhere between the arguments. Anything else (``--help``, ``--``, combined
short flags, an unknown, repeated or conflicting option, a missing or extra argument, a value the option refuses)
returns ``None`` and the command line goes to typer, which prints its own help or error message. So a command
line read here means what typer would make of it; tests/test_cli_fast.py checks the options against the typer
declaration of the command.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

__all__ = ["Spec", "parse"]


class Spec(NamedTuple):
    """A command's command line: positional parameter names, flags (option -> parameter), options with a value
    (option -> parameter and a converter that raises ValueError on a value click or the option's callback refuses),
    and the parameters that exclude each other (given together, typer reports the conflict). Immutable (a
    NamedTuple: a frozen dataclass costs a one-shot command ~2 ms to create)."""

    positional: tuple[str, ...]
    flags: Mapping[str, str]
    values: Mapping[str, tuple[str, Callable[[str], Any]]]
    exclusive: tuple[frozenset[str], ...] = ()


def parse(spec: Spec, args: list[str]) -> dict[str, Any] | None:
    """The parameters the command line ``args`` (after the command name) gives, or None (typer decides)."""
    params: dict[str, Any] = {}
    positional: list[str] = []
    it = iter(args)
    for arg in it:
        if arg == "-" or not arg.startswith("-"):
            positional.append(arg)
            continue
        name, eq, value = arg.partition("=") if arg.startswith("--") else (arg, "", "")
        if name in spec.flags and not eq:
            dest, given = spec.flags[name], True
        elif name in spec.values:
            dest, convert = spec.values[name]
            if not eq:
                following = next(it, None)
                if following is None:
                    return None
                value = following
            try:
                given = convert(value)
            except ValueError:
                return None
        else:
            return None
        if dest in params:
            return None
        params[dest] = given
    if len(positional) != len(spec.positional):
        return None
    if any(len(group & params.keys()) > 1 for group in spec.exclusive):
        return None
    params.update(zip(spec.positional, positional))
    return params
