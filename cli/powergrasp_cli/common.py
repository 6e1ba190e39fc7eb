"""Helpers shared by the subcommands: loading with warnings, JSON output, consoles, output paths."""

from __future__ import annotations

import contextlib
import json
import math
import sys
import time
from collections.abc import Iterable, Iterator
from typing import Any

import numpy as np
from rich import table as _rich_table
from rich.console import Console
from rich.text import Text

from powergrasp.errors import escape
from powergrasp.loading import LoadedGrasp, load_grasp

__all__ = ["HAND_HELP", "CONTACTS_HELP", "StdoutClosed", "Table", "out", "err", "styled", "load", "warn", "warn_all",
           "print_json", "jsonable", "fmt_vec", "check_output", "check_outputs", "set_verbosity", "verbosity", "note",
           "timed", "read_contacts", "STDIN", "OPTIONAL", "require"]

HAND_HELP = "URDF or MJCF file of the hand, or an example-robot-data model name (see 'powergrasp models')."
CONTACTS_HELP = "Contacts YAML file ('-': read it from standard input)."
STDIN = "-"
"""The file name that means standard input (CONTACTS) or standard output (``contacts -o``)."""


OPTIONAL = {
    "numba": "numba", "llvmlite": "numba",
    "meshcat": "viewer", "umsgpack": "viewer", "matplotlib": "viewer", "mpl_toolkits": "viewer", "collada": "viewer",
    "tornado": "viewer", "zmq": "viewer",
    "pyarrow": "batch", "dask": "batch", "distributed": "batch",
    "example_robot_data": "models",
}
"""Modules of the optional dependencies -> the extra that installs them (pyproject.toml): a command that needs a
missing one stops with exit 2 and one line naming the extra."""


def require(module: str, option: str) -> None:
    """Before any work: the optional dependency ``module`` that ``option`` needs is installed, else an InputError
    (exit 2) naming the extra that installs it (:data:`OPTIONAL`)."""
    import importlib.util

    try:
        found = importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        found = False
    if not found:
        from powergrasp.errors import InputError

        raise InputError(f"needs the optional dependency {module!r}, which is not installed", field=option,
                         hint=f"pip install 'powergrasp[{OPTIONAL.get(module, module)}]'")


class StdoutClosed(Exception):
    """The reader of stdout went away (``powergrasp models | head -1``): not an error, exit 0 without a message.

    Deliberately not an OSError: typer turns a broken pipe (EPIPE) into exit 1 before
    :func:`powergrasp_cli.main.main` could see it.
    """


def _plain(obj: Any) -> Any:
    """A string as terminal-safe text: control characters escaped, never read as rich markup."""
    return Text(escape(obj)) if isinstance(obj, str) else obj


class _Console(Console):
    """The one place where the CLI's text reaches the terminal.

    Strings are printed with their control characters escaped and without rich markup, so a contact or
    joint name (free text from the user's files) can neither forge lines, move the cursor nor break the
    markup parser (``[/x]``). Styled text is built with :func:`styled`. A closed pipe is not an error
    (rich's own handler exits with 1).
    """

    def print(self, *objects: Any, **kwargs: Any) -> None:  # noqa: D102
        super().print(*(_plain(o) for o in objects), **kwargs)

    def on_broken_pipe(self) -> None:
        self.quiet = True
        raise StdoutClosed


class Table(_rich_table.Table):
    """A rich table whose title and cells are terminal-safe text (see :class:`_Console`)."""

    def __init__(self, *headers: Any, title: str | None = None, **kwargs: Any) -> None:
        super().__init__(*headers, title=None if title is None else _plain(title), **kwargs)

    def add_row(self, *renderables: Any, **kwargs: Any) -> None:  # noqa: D102
        super().add_row(*(_plain(r) for r in renderables), **kwargs)


def styled(*parts: str | tuple[str, str]) -> Text:
    """Text from plain strings and ``(text, style)`` pairs, each escaped (``styled(("Note:", "bold"), " ", note)``)."""
    text = Text()
    for part in parts:
        body, style = (part, "") if isinstance(part, str) else part
        text.append(escape(body), style=style)
    return text


# Tables keep a readable width when piped (rich falls back to 80 columns without a terminal).
out = _Console(highlight=False, markup=False, emoji=False, soft_wrap=False, width=None if sys.stdout.isatty() else 120)
err = _Console(stderr=True, highlight=False, markup=False, emoji=False)


def check_output(*args: Any, **kwargs: Any) -> Any:
    """:func:`powergrasp.output.check_output` (imported on first use: only the commands that write files need it)."""
    from powergrasp.output import check_output as check

    return check(*args, **kwargs)


def check_outputs(*args: Any, **kwargs: Any) -> Any:
    """:func:`powergrasp.output.check_outputs` (imported on first use)."""
    from powergrasp.output import check_outputs as check

    return check(*args, **kwargs)


_verbosity = 0


def set_verbosity(level: int) -> None:
    """-1 with ``-q/--quiet`` (only errors: no tables, no warnings, no notes; ``--json`` still prints its object),
    0 by default, 1 with ``-v/--verbose`` (timings, the kernel backend, the tolerances: :func:`note` lines)."""
    global _verbosity
    _verbosity = int(level)
    out.quiet = err.quiet = _verbosity < 0


def verbosity() -> int:
    """The level set by :func:`set_verbosity`."""
    return _verbosity


def note(message: object) -> None:
    """With ``-v/--verbose``: one line on stderr (``powergrasp: note: ...``); otherwise nothing."""
    if _verbosity > 0:
        print(f"powergrasp: note: {escape(message)}", file=sys.stderr)


@contextlib.contextmanager
def timed(what: str) -> Iterator[None]:
    """With ``-v/--verbose``: the wall-clock time of the block as a :func:`note` (``load: 0.12 s``)."""
    t0 = time.perf_counter()
    try:
        yield
    finally:
        if _verbosity > 0:
            note(f"{what}: {time.perf_counter() - t0:.3f} s")


def warn(message: object) -> None:
    """One warning line on stderr, control characters escaped (a name cannot forge extra lines); none with -q."""
    if _verbosity >= 0:
        print(f"powergrasp: warning: {escape(message)}", file=sys.stderr)


def warn_all(messages: Iterable[object]) -> None:
    """:func:`warn` each message."""
    for m in messages:
        warn(m)


def read_contacts(contacts: str) -> Any:
    """The contacts argument for :func:`powergrasp.loading.load_grasp`: the path, or for ``-`` the file read from
    standard input (parsed as ``<stdin>``, with the same size, binary and UTF-8 checks as a file)."""
    if contacts != STDIN:
        return contacts
    from powergrasp.errors import InputError
    from powergrasp.spec import parse_spec
    from powergrasp.yamlio import MAX_FILE_BYTES, decode_yaml_text

    stream = sys.stdin
    if stream is None or stream.isatty():
        raise InputError("'-' reads the contacts file from standard input, which is a terminal", field="CONTACTS",
                         hint="pipe the file in (cat grasp.yaml | powergrasp analyze HAND -) or give its path")
    data = stream.buffer.read(MAX_FILE_BYTES + 1) if hasattr(stream, "buffer") else stream.read().encode("utf-8")
    return parse_spec(decode_yaml_text(data, "<stdin>"), source="<stdin>")  # the one reader's checks


def load(hand: str, contacts: str, mesh_warnings: bool = True) -> LoadedGrasp:
    """Load the grasp (``-``: the contacts file from standard input) and print its warnings on stderr."""
    with timed(f"load {hand} and {'<stdin>' if contacts == STDIN else contacts}"):
        loaded = load_grasp(hand, read_contacts(contacts), mesh_warnings=mesh_warnings)
    gr = loaded.grasp
    note(f"grasp: n = {gr.n} contacts, m = {gr.m} actuated joints ({loaded.hand.source})")
    warn_all(loaded.warnings)
    return loaded


def jsonable(obj: Any) -> Any:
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


def print_json(obj: Any) -> None:
    """One JSON object on stdout."""
    try:
        sys.stdout.write(json.dumps(jsonable(obj), indent=1))
        sys.stdout.write("\n")
        sys.stdout.flush()
    except BrokenPipeError:
        raise StdoutClosed from None


def fmt_vec(v: Any, digits: int = 4) -> str:
    """Compact vector text: ``(0, -0.866, 0.5)``; entries below 1e-6 of the largest (invisible at 4 digits) print as 0."""
    v = [float(x) for x in v]
    big = max((abs(x) for x in v), default=0.0)
    zero = max(1e-12, 1e-6 * big)
    return "(" + ", ".join(f"{x:.{digits}g}" if abs(x) > zero else "0" for x in v) + ")"
