"""Helpers shared by the subcommands: loading with warnings, JSON output, consoles, output paths."""

from __future__ import annotations

import contextlib
import math
import sys
import time
from collections.abc import Iterable, Iterator
from typing import Any

import numpy as np

from powergrasp.errors import escape
from powergrasp.loading import LoadedGrasp, load_grasp

from .plain import Styled, Table, render

__all__ = ["HAND_HELP", "CONTACTS_HELP", "StdoutClosed", "Table", "out", "styled", "load", "warn", "warn_all",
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
    if isinstance(obj, str):
        from rich.text import Text

        return Text(escape(obj))
    return obj


def _rich_console(**kwargs: Any) -> Any:
    """The rich console the CLI prints through (rich imported here, on first need: see :class:`_Out`).

    Strings are printed with their control characters escaped and without rich markup, so a contact or
    joint name (free text from the user's files) can neither forge lines, move the cursor nor break the
    markup parser (``[/x]``). Styled text is built with :func:`styled`. A closed pipe is not an error
    (rich's own handler exits with 1).
    """
    global _console_class
    if _console_class is None:
        from rich.console import Console

        class _Console(Console):
            def print(self, *objects: Any, **kw: Any) -> None:  # noqa: D102
                super().print(*(_plain(o) for o in objects), **kw)

            def on_broken_pipe(self) -> None:
                self.quiet = True
                raise StdoutClosed

        _console_class = _Console
    return _console_class(highlight=False, markup=False, emoji=False, **kwargs)


_console_class: Any = None


def _terminal(stream: Any) -> bool:
    """Whether rich would take ``stream`` for a terminal (and so print colours): rich's own rules
    (``Console.is_terminal``: TTY_COMPATIBLE, FORCE_COLOR, ``isatty``), and True wherever rich has special cases
    (Jupyter, IDLE, Windows), so that the plain text of :func:`powergrasp_cli.plain.render` is only used where it is
    exactly rich's output."""
    import builtins
    import os

    if os.name == "nt" or hasattr(builtins, "get_ipython") or "idlelib" in sys.modules:
        return True
    tty_compatible = os.environ.get("TTY_COMPATIBLE", "")
    if tty_compatible in ("0", "1"):
        return tty_compatible == "1"
    if os.environ.get("FORCE_COLOR") is not None:
        return os.environ.get("FORCE_COLOR") != ""
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


class _Out:
    """Standard output: the one place where the CLI's text reaches the terminal.

    What rich would print as plain text (no colours: stdout is not a terminal; see :mod:`powergrasp_cli.plain`) is
    written directly, without importing rich; anything else goes through a rich console created on first need
    (colours on a terminal, other tables, progress). Any other attribute (``measure``, ``options``, ...) is the
    rich console's.
    """

    def __init__(self) -> None:
        colour = _terminal(sys.stdout)
        self._colour = colour
        # Tables keep a readable width when piped (rich falls back to 80 columns without a terminal).
        self._width: int | None = None if sys.stdout.isatty() else 120
        self.quiet = False
        self._console: Any = None

    def rich(self) -> Any:
        """The rich console (created on first use, with this object's width and quiet flag)."""
        if self._console is None:
            self._console = _rich_console(soft_wrap=False, width=self._width,
                                          **({} if self._colour else {"color_system": None}))
        self._console._width = self._width
        self._console.quiet = self.quiet
        return self._console

    @property
    def width(self) -> int:
        return self._width if self._width is not None else int(self.rich().width)

    def _plain_text(self, objects: tuple[Any, ...], kwargs: dict[str, Any]) -> str | None:
        if kwargs or len(objects) != 1 or self._colour or self._width is None:
            return None
        encoding = (getattr(sys.stdout, "encoding", "utf-8") or "utf-8").lower()
        if not encoding.startswith("utf"):  # rich: ASCII boxes
            return None
        return render(objects[0], self._width)

    def print(self, *objects: Any, **kwargs: Any) -> None:
        """rich's ``Console.print``; plain text written directly when that is all rich would write."""
        if self.quiet:
            return
        text = self._plain_text(objects, kwargs)
        if text is None:
            self.rich().print(*objects, **kwargs)
            return
        try:
            sys.stdout.write(text)
            sys.stdout.flush()
        except BrokenPipeError:
            raise StdoutClosed from None

    def __getattr__(self, name: str) -> Any:
        return getattr(self.rich(), name)


def styled(*parts: str | tuple[str, str]) -> Styled:
    """Text from plain strings and ``(text, style)`` pairs, each escaped (``styled(("Note:", "bold"), " ", note)``)."""
    return Styled(*parts)


out = _Out()
_err: Any = None


def __getattr__(name: str) -> Any:
    """``err``: the rich console on stderr (progress bars, notes of written files), created on first use."""
    global _err
    if name == "err":
        if _err is None:
            _err = _rich_console(stderr=True)
            _err.quiet = _verbosity < 0
        return _err
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
    out.quiet = _verbosity < 0
    if _err is not None:
        _err.quiet = out.quiet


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
    import json  # here: only --json needs it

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
