"""One module per subcommand; :func:`register` adds them all to the app."""

from __future__ import annotations

import typer

from . import analyze, contacts, models, optimize, simulate


def register(app: typer.Typer) -> None:
    """Add every subcommand to ``app``."""
    analyze.register(app)
    contacts.register(app)
    models.register(app)
    optimize.register(app)
    simulate.register(app)
