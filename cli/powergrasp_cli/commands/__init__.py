"""One module per subcommand; :func:`register` adds them to the app, importing only the modules asked for.

A one-shot command is dominated by start-up, so ``powergrasp analyze ...`` imports the ``analyze`` module only
(not the simulator, the viewer's web server, the contact search); ``powergrasp --help`` and anything that is not
a known command name register every command, in the order of :data:`COMMANDS`.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import typer

COMMANDS = ("analyze", "optimize", "quality", "simulate", "view", "contacts", "models", "examples", "batch")
"""The subcommands, in the order of ``powergrasp --help`` (each is the module ``commands/<name>.py``)."""

FAST = ("analyze",)
"""The subcommands whose module reads a command line without typer (``FAST``, a :class:`powergrasp_cli.fast.Spec`,
and ``run_fast(params)``): a one-shot command whose run time is mostly start-up."""


def register(app: typer.Typer, names: tuple[str, ...] | list[str] = COMMANDS) -> None:
    """Add the subcommands ``names`` (default: all) to ``app``; each at most once, listed in the order of COMMANDS.

    Each module's own ``register(app)`` declares its command(s); a name already registered is skipped, so
    :func:`powergrasp_cli.main.main` can be called repeatedly in one process (tests) with different commands.
    """
    done = {getattr(c, "name", None) for c in app.registered_commands}
    for name in COMMANDS:
        if name in names and name not in done:
            import_module(f"{__name__}.{name}").register(app)
    order = {name: k for k, name in enumerate(COMMANDS)}
    app.registered_commands.sort(key=lambda c: order.get(getattr(c, "name", None) or "", len(order)))


def command_of(args: list[str]) -> tuple[str, ...]:
    """The subcommand(s) a command line needs: its first argument if it names one, else every command (help, typos)."""
    return (args[0],) if args and args[0] in COMMANDS else COMMANDS


def fast_command(args: list[str]) -> Callable[[], Any] | None:
    """The command line ``args`` as a call that needs no typer (:mod:`powergrasp_cli.fast`), or None: typer reads it
    (another command, help, an error to report, a shell-completion request)."""
    if not args or args[0] not in FAST or os.environ.get("_POWERGRASP_COMPLETE"):
        return None
    from ..fast import parse

    module = import_module(f"{__name__}.{args[0]}")
    params = parse(module.FAST, args[1:])
    if params is None:
        return None
    return lambda: module.run_fast(params)
