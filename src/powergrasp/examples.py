"""The bundled examples: the paper's hands (URDF) and contacts files, shipped inside the package.

They live in ``powergrasp/examples_data/{urdf,contacts}`` (package data of the wheel; the checkout's
top-level ``urdf/`` and ``contacts/`` are links to them), so they work after ``pip install powergrasp``
outside any checkout::

    from powergrasp.examples import example, copy_example
    ex = example("fig6")
    written = copy_example("fig6", "my_folder")      # my_folder/fig6_two_fingers.urdf, my_folder/fig6.yaml, ...

From the command line: ``powergrasp examples`` lists them, ``powergrasp examples fig6 --copy DIR`` writes them.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from .errors import InputError, excerpt, suggest

__all__ = ["Example", "EXAMPLES", "data_dir", "example", "example_files", "copy_example"]


@dataclass(frozen=True)
class Example:
    """One bundled example.

    Attributes:
        name: Its name (``powergrasp examples NAME``).
        description: What it shows, one line.
        hand: The hand: a bundled URDF file name (in ``urdf/``) or an example-robot-data model name.
        contacts: Its contacts files (in ``contacts/``); the first is the one of the first analysis.
        commands: Command lines that use it, with ``{dir}`` where the files are.
    """

    name: str
    description: str
    hand: str
    contacts: tuple[str, ...]
    commands: tuple[str, ...] = ()

    @property
    def hand_is_file(self) -> bool:
        """The hand is a bundled URDF (not an example-robot-data model name)."""
        return self.hand.endswith(".urdf")

    def files(self) -> tuple[Path, ...]:
        """The bundled files of the example: the URDF (when bundled) and the contacts files."""
        base = data_dir()
        hand = (base / "urdf" / self.hand,) if self.hand_is_file else ()
        return hand + tuple(base / "contacts" / c for c in self.contacts)

    def hand_argument(self, folder: str | os.PathLike[str]) -> str:
        """The HAND argument of a command run on a copy in ``folder``."""
        return os.path.join(os.fspath(folder), self.hand) if self.hand_is_file else self.hand


EXAMPLES: dict[str, Example] = {
    e.name: e
    for e in (
        Example(
            "fig1", "Fig. 1 of the paper: a one-joint gripper, three contacts; one controllable internal force (h = 1)",
            "fig1_gripper.urdf", ("fig1.yaml", "fig1_simulate.yaml"),
            ("powergrasp analyze {hand} {dir}/fig1.yaml", "powergrasp simulate {hand} {dir}/fig1_simulate.yaml"),
        ),
        Example(
            "fig6", "Fig. 6 of the paper: two three-joint fingers, four contacts (g = 6, h = 4)",
            "fig6_two_fingers.urdf", ("fig6.yaml", "fig6_simulate.yaml"),
            ("powergrasp analyze {hand} {dir}/fig6.yaml", "powergrasp optimize {hand} {dir}/fig6.yaml",
             "powergrasp simulate {hand} {dir}/fig6_simulate.yaml"),
        ),
        Example(
            "allegro", "The Allegro right hand (example-robot-data): a power grasp of a cylinder and a fingertip grasp",
            "allegro_right_hand", ("allegro_power.yaml", "allegro_fingertip.yaml", "allegro_power_lines.yaml"),
            ("powergrasp analyze {hand} {dir}/allegro_power.yaml", "powergrasp optimize {hand} {dir}/allegro_fingertip.yaml"),
        ),
    )
}
"""The bundled examples by name; every file of ``examples_data`` belongs to one (checked by the tests)."""


def data_dir() -> Path:
    """The folder of the bundled files (``urdf/`` and ``contacts/``), inside the installed package."""
    return Path(str(resources.files("powergrasp"))) / "examples_data"


def example(name: str, field: str = "NAME") -> Example:
    """The example called ``name``; InputError (exit 2) with the closest names otherwise."""
    try:
        return EXAMPLES[name]
    except KeyError:
        raise InputError(f"no bundled example {excerpt(name)}", field=field,
                         hint=suggest(name, list(EXAMPLES)) or "valid: " + ", ".join(EXAMPLES)) from None


def example_files(name: str) -> tuple[Path, ...]:
    """The bundled files of the example ``name`` (see :meth:`Example.files`)."""
    return example(name).files()


def copy_example(name: str, folder: str | os.PathLike[str], *, overwrite: bool = False,
                 option: str = "--copy") -> list[Path]:
    """Write the files of the example ``name`` into ``folder`` (created if missing); the paths written.

    Every target is checked before anything is written (:func:`powergrasp.output.check_outputs`): an existing
    file is never replaced unless ``overwrite``, and then nothing is written at all. Each file is created
    exclusively and atomically (:func:`powergrasp.output.write_output`).
    """
    from .output import check_outputs, write_output

    ex = example(name)
    target = Path(os.fspath(folder))
    text = os.fspath(folder)
    if not text.strip():
        raise InputError("is empty; give a folder", field=option)
    try:
        if target.exists() and not target.is_dir():
            raise InputError("exists and is not a folder", file=text, field=option)
        target.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the folder: {exc.strerror or exc}", file=text, field=option) from None
    sources = ex.files()
    outputs = [target / src.name for src in sources]
    check_outputs([(p, option, None) for p in outputs], overwrite)
    for src, dst in zip(sources, outputs):
        write_output(dst, src.read_bytes(), option=option, overwrite=overwrite)
    return outputs
