"""``powergrasp examples``: list the bundled examples, or copy one's files into a folder."""

from __future__ import annotations

import typer

from powergrasp.examples import EXAMPLES, data_dir, example

from ..common import Table, err, out, print_json
from ._args import JSON, QUIET, VERBOSE


def register(app: typer.Typer) -> None:
    app.command("examples")(examples_cmd)


def _commands(name: str, folder: str) -> list[str]:
    ex = EXAMPLES[name]
    return [c.format(hand=ex.hand_argument(folder), dir=folder) for c in ex.commands]


def examples_cmd(
    name: str = typer.Argument(None, help="An example to show or copy (default: list them all)."),
    copy: str = typer.Option(None, "--copy", help="Write the example's files into this folder (created if missing)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="With --copy: replace files that exist."),
    json_out: bool = JSON,
    quiet: bool = QUIET,
    verbose: bool = VERBOSE,
) -> None:
    """The bundled examples (the paper's hands and grasps, the Allegro hand): list them, or copy one with --copy."""
    from powergrasp.errors import InputError

    if name is None:
        if copy is not None:
            raise InputError("needs an example name", field="--copy", hint="e.g. powergrasp examples fig6 --copy DIR")
        _list(json_out)
        return
    ex = example(name)
    if copy is None:
        files = [str(p) for p in ex.files()]
        if json_out:
            print_json({"name": ex.name, "description": ex.description, "hand": ex.hand, "files": files,
                        "commands": _commands(name, str(data_dir() / "contacts"))})
            return
        out.print(f"{ex.name}: {ex.description}")
        for f in files:
            out.print(f"  {f}")
        out.print(f"Copy them with: powergrasp examples {ex.name} --copy DIR")
        return
    from powergrasp.examples import copy_example

    written = copy_example(name, copy, overwrite=overwrite)
    cmds = _commands(name, copy)
    if json_out:
        print_json({"name": ex.name, "written": [str(p) for p in written], "commands": cmds, "warnings": []})
        return
    err.print(f"{len(written)} files written to {copy}: " + ", ".join(p.name for p in written))
    if not ex.hand_is_file:
        err.print(f"The hand is the example-robot-data model {ex.hand} (pip install 'powergrasp[models]').")
    for c in cmds:
        out.print(c)


def _list(json_out: bool) -> None:
    if json_out:
        print_json({"data_dir": str(data_dir()), "examples": [
            {"name": e.name, "description": e.description, "hand": e.hand, "files": [p.name for p in e.files()]}
            for e in EXAMPLES.values()
        ]})
        return
    t = Table(title=f"Bundled examples (in {data_dir()})", title_justify="left")
    for col in ("name", "hand", "contacts files", "what it shows"):
        t.add_column(col)
    for e in EXAMPLES.values():
        t.add_row(e.name, e.hand, ", ".join(e.contacts), e.description)
    out.print(t)
    out.print("Copy one: powergrasp examples fig6 --copy DIR")
