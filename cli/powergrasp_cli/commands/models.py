"""``powergrasp models``: the hand models of example-robot-data usable as the HAND argument."""

from __future__ import annotations

import typer

from powergrasp.models import hand_models
from powergrasp.resources import example_robot_data_dir

from ..common import Table, out, print_json
from ._args import JSON, QUIET, VERBOSE


def register(app: typer.Typer) -> None:
    app.command("models")(models_cmd)


def models_cmd(json_out: bool = JSON, quiet: bool = QUIET, verbose: bool = VERBOSE) -> None:
    """List the hand models found in example-robot-data (names work as the HAND argument)."""
    models = hand_models()
    if json_out:
        print_json(
            {
                "models_dir": str(example_robot_data_dir() or ""),
                "models": [
                    {
                        "name": m.name,
                        "urdf": str(m.path),
                        "dof": m.dof,
                        "standalone": m.standalone,
                        "hand_roots": [{"link": lk, "joints": k} for lk, k in m.hand_roots],
                    }
                    for m in models
                ],
            }
        )
        return
    if not models:
        out.print("No hand models found (is example-robot-data installed?).")
        return
    t = Table(title=f"Hand models in {example_robot_data_dir()}", title_justify="left")
    for col in ("name", "kind", "joints", "hand root: joints below (use as root:)"):
        t.add_column(col)
    for m in models:
        kind = "hand" if m.standalone else "hand on a robot"
        t.add_row(m.name, kind, str(m.dof), ", ".join(f"{lk}: {k}" for lk, k in m.hand_roots))
    out.print(t)
    out.print("A hand: a link named like hand/gripper/palm with moving joints below it. Standalone: it is the URDF root.")
