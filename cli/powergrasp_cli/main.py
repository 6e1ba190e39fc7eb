"""The ``powergrasp`` command: registers the subcommands and maps errors to exit codes.

Exit codes (every command): 0 success; 2 invalid input; 3 infeasible problem
(valid input, no solution); 1 an internal error (a bug). Errors are one line on
stderr; set ``POWERGRASP_DEBUG=1`` to see the traceback of an internal error.
"""

from __future__ import annotations

import errno
import os
import sys
import time
from typing import Any

from powergrasp.errors import PowerGraspError, escape

from .commands import command_of, fast_command, register
from .common import OPTIONAL, StdoutClosed, note, set_verbosity, verbosity


def _missing_extra(exc: ImportError) -> str | None:
    """The one-line message for an optional dependency that is not installed, or ``None`` (a real bug)."""
    top = (getattr(exc, "name", None) or "").split(".")[0]
    extra = OPTIONAL.get(top)
    if extra is None:
        return None
    return (f"this needs the optional dependency {top!r}, which is not installed; "
            f"install it with: pip install 'powergrasp[{extra}]'")


class _Aborted(Exception):
    """End of input while a command read from the terminal (what typer reports as ``Abort``)."""


class _Never(Exception):
    """Stands for typer's exceptions while typer is not imported (nothing raises them then)."""


def _typer_exception(name: str) -> Any:
    """typer's exception class ``name`` (``Exit``, ``Abort``, ``UsageError``), or :class:`_Never` while typer is not
    imported (a command line read by :mod:`powergrasp_cli.fast`); evaluated only when an exception is handled."""
    if "typer" not in sys.modules:
        return _Never
    try:  # typer >= 0.22 vendors click
        from typer.exceptions import Abort, Exit
        from typer.exceptions import TyperException as UsageError
    except ImportError:  # older typer on top of click
        from click.exceptions import Abort, Exit  # type: ignore[assignment, unused-ignore]
        from click.exceptions import ClickException as UsageError  # type: ignore[assignment, unused-ignore]
    return {"Exit": Exit, "Abort": Abort, "UsageError": UsageError}[name]


_app: Any = None


def _the_app() -> Any:
    """The typer application (typer imported here, on first use): the root options and every command's help."""
    global _app
    if _app is not None:
        return _app
    import typer

    from .commands._args import QUIET, VERBOSE

    app = typer.Typer(
        name="powergrasp",
        help="Analysis and control of power grasps (Bicchi): controllable internal forces, optimal forces, torques.",
        no_args_is_help=True,
        add_completion=True,  # --install-completion / --show-completion (bash, zsh, fish, PowerShell)
        pretty_exceptions_enable=False,
        context_settings={"help_option_names": ["-h", "--help"]},
    )

    def _print_version(value: bool) -> None:
        if value:
            from powergrasp import __version__

            print(f"powergrasp {__version__}")
            raise typer.Exit(0)

    @app.callback()
    def _root(
        version: bool = typer.Option(False, "--version", help="Print the version and exit.", is_eager=True,
                                     callback=_print_version),
        quiet: bool = QUIET,
        verbose: bool = VERBOSE,
    ) -> None:
        """Analysis and control of power grasps (Bicchi): controllable internal forces, optimal forces, torques.

        Exit codes: 0 success, 2 invalid input, 3 infeasible grasp problem, 1 internal error.
        """

    _app = app
    return app


def __getattr__(name: str) -> Any:
    """``app``: the typer application, built on first use."""
    if name == "app":
        return _the_app()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _run_fast(call: Any) -> Any:
    """Run a command line read without typer as typer's ``main(standalone_mode=False)`` runs its command: end of
    input is an abort, Ctrl-C the return value 130, a broken pipe exit 1 (typer's own handling, kept)."""
    try:
        return call()
    except EOFError as exc:
        print(file=sys.stderr)
        raise _Aborted from exc
    except KeyboardInterrupt:
        return 130
    except OSError as exc:
        if exc.errno != errno.EPIPE:
            raise
        try:
            from typer._click.utils import PacifyFlushWrapper
        except ImportError:  # older typer on top of click
            from click.utils import PacifyFlushWrapper  # type: ignore[no-redef, unused-ignore]
        sys.stdout = PacifyFlushWrapper(sys.stdout)
        sys.stderr = PacifyFlushWrapper(sys.stderr)
        sys.exit(1)


def _setup_backend() -> None:
    """The CLI's kernel backend: POWERGRASP_BACKEND if set (validated up front), else numpy.

    A one-shot command is dominated by start-up: importing numba and loading (or, on the first run,
    compiling) its kernels costs more than the compiled kernels save, so the CLI uses the numpy kernels
    (same numbers) unless POWERGRASP_BACKEND says otherwise; an empty value counts as unset. The
    library's default stays ``auto``.
    """
    from powergrasp.backend import ENV, env_backend

    if env_backend() is None:
        os.environ[ENV] = "numpy"


def _silence_stdout() -> None:
    """After a closed pipe: send what is left of stdout to /dev/null, so the final flush cannot fail."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # no real stdout (captured in tests)
        pass


def _verbose_summary(elapsed: float) -> None:
    """With -v: the kernel backend the command used (the module loaded, not a guess) and the total time."""
    from powergrasp.backend import ENV

    used = [name for name in ("numba", "numpy") if f"powergrasp.kernels._{name}" in sys.modules]
    chosen = os.environ.get(ENV, "") or "unset"
    note(f"kernel backend: {', '.join(used) or 'none needed'} ({ENV}={chosen})")
    note(f"total: {elapsed:.3f} s")


def main(argv: list[str] | None = None) -> None:
    """Entry point of the console script."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args:  # `powergrasp` alone: the help, exit 0
        args = ["--help"]
    set_verbosity(0)  # -q/-v are per call (main() runs many times in one test process)
    started = time.perf_counter()
    try:
        _setup_backend()
        call = fast_command(args)  # a command line read without typer, or None
        if call is not None:
            rv = _run_fast(call)
        else:
            app = _the_app()
            register(app, command_of(args))  # only the chosen command's module is imported
            from ._coerce import install

            install()  # str/int/float options without importing pydantic
            rv = app(args=args, prog_name="powergrasp", standalone_mode=False)
    except PowerGraspError as exc:
        print(f"powergrasp: error: {exc.one_line()}", file=sys.stderr)
        sys.exit(exc.exit_code)
    except _typer_exception("Exit") as exc:
        sys.exit(exc.exit_code)
    except (_Aborted, _typer_exception("Abort")):
        print("powergrasp: aborted", file=sys.stderr)
        sys.exit(1)
    except _typer_exception("UsageError") as exc:
        msg = escape(" ".join(exc.format_message().split())) or "invalid command line"
        print(f"powergrasp: error: {msg} (see 'powergrasp --help')", file=sys.stderr)
        sys.exit(getattr(exc, "exit_code", 2))
    except KeyboardInterrupt:
        print("powergrasp: interrupted", file=sys.stderr)
        sys.exit(130)
    except (StdoutClosed, BrokenPipeError):  # the reader of stdout went away (`| head`): not an error
        _silence_stdout()
        sys.exit(0)
    except Exception as exc:  # a bug: one line, traceback only on request
        missing = _missing_extra(exc) if isinstance(exc, ImportError) else None
        if missing is not None:  # an optional dependency (an extra) that is not installed: a user's setup, exit 2
            print(f"powergrasp: error: {missing}", file=sys.stderr)
            sys.exit(2)
        if os.environ.get("POWERGRASP_DEBUG"):
            import traceback

            traceback.print_exc()
        msg = escape(" ".join(str(exc).split()))
        print(
            f"powergrasp: internal error (a bug, please report it): {type(exc).__name__}: {msg}"
            " (set POWERGRASP_DEBUG=1 for the traceback)",
            file=sys.stderr,
        )
        sys.exit(1)
    if verbosity() > 0:
        _verbose_summary(time.perf_counter() - started)
    if rv == 130:  # typer turns Ctrl-C in a command into a return value of 130, silently
        print("powergrasp: interrupted", file=sys.stderr)
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        _silence_stdout()
    sys.exit(rv if isinstance(rv, int) else 0)


if __name__ == "__main__":
    main()
