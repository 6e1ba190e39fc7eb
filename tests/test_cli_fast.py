"""Command lines read without typer (powergrasp_cli.fast, issue 15): the same options as the typer declaration, and
for every command line the same exit code, stdout and stderr as when typer reads it."""

from __future__ import annotations

import re

import pytest

from conftest import FIG1, FIG6, run_python

from powergrasp_cli import commands
from powergrasp_cli.commands import FAST
from powergrasp_cli.fast import parse


def _click_command(name: str):
    import typer

    from powergrasp_cli.commands import register

    app = typer.Typer()
    register(app, (name,))
    app.callback()(lambda: None)  # a group, so the command is built as in the real app
    return typer.main.get_command(app).commands[name]


@pytest.mark.parametrize("name", FAST)
def test_fast_spec_is_the_typer_declaration(name):
    """Every option of the command, flag or with a value, and its arguments, are the parser's; nothing more."""
    from importlib import import_module

    spec = import_module(f"powergrasp_cli.commands.{name}").FAST
    cmd = _click_command(name)
    flags, values, positional = {}, {}, []
    for p in cmd.params:
        if p.param_type_name == "argument":
            positional.append(p.name)
            continue
        if "--help" in p.opts:
            continue
        assert not p.secondary_opts, f"{p.name}: --no- forms are not read by the fast parser"
        for opt in p.opts:
            (flags if p.is_flag else values)[opt] = p.name
    assert tuple(positional) == spec.positional
    assert flags == dict(spec.flags)
    assert values == {k: v[0] for k, v in spec.values.items()}
    assert all(p.envvar is None for p in cmd.params)  # no environment variable sets an option behind the parser's back


@pytest.mark.parametrize(("args", "expected"), [
    (["h", "c"], {"hand": "h", "contacts": "c"}),
    (["--json", "h", "-", "--tol", "1e-6"], {"hand": "h", "contacts": "-", "json_out": True, "tol": 1e-6}),
    (["h", "--tol=0.5", "c", "-q", "--full"], {"hand": "h", "contacts": "c", "tol": 0.5, "quiet": True, "full": True}),
    (["h", "c", "--tol", "-1"], {"hand": "h", "contacts": "c", "tol": -1.0}),  # the command refuses it, as with typer
])
def test_fast_parse_reads(args, expected):
    from powergrasp_cli.commands import analyze

    assert parse(analyze.FAST, args) == expected


@pytest.mark.parametrize("args", [
    [], ["h"], ["h", "c", "d"], ["h", "c", "--help"], ["h", "c", "-h"], ["--", "h", "c"], ["h", "c", "-qv"],
    ["h", "c", "-q", "-v"], ["h", "c", "-q", "--quiet"], ["h", "c", "--json", "--json"], ["h", "c", "--tol"],
    ["h", "c", "--tol", "inf"], ["h", "c", "--tol", "nan"], ["h", "c", "--tol", "x"], ["h", "c", "--tol="],
    ["h", "c", "--json=1"], ["h", "c", "--tol", "--json"], ["-x", "h", "c"], ["h", "c", "--tol", "0.1", "--tol", "0.2"],
    ["h", "c", "--jso"], ["h", "c", "--no-json"], ["h", "c", "-j"], ["h", "c", "--tol", "١"],
])
def test_fast_parse_leaves_the_rest_to_typer(args):
    from powergrasp_cli.commands import analyze

    assert parse(analyze.FAST, args) is None


LINES = [
    ["analyze", *FIG6], ["analyze", *FIG1, "--json"], ["analyze", FIG6[1], FIG6[0]], ["analyze", *FIG6, "--tol", "2"],
    ["analyze", *FIG6, "--tol=1e-6", "-v"], ["analyze", *FIG6, "--tol", "inf"], ["analyze", *FIG6, "-q", "-v"],
    ["analyze", *FIG6, "-q"], ["analyze", FIG6[0]], ["analyze", *FIG6, "extra"], ["analyze", *FIG6, "--bogus"],
    ["analyze", "no_such_hand", FIG6[1]], ["analyze", FIG6[0], "missing.yaml"], ["analyze", *FIG6, "--full", "--json"],
    ["analyze", *FIG6, "--tol", "abc"], ["analyze", *FIG6, "--verbose", "--json"], ["analyze", *FIG6, "--tol", "-1"],
]


def _without_times(text: str) -> str:
    """stderr with the -v timings (``analysis: 0.012 s``, the only text that differs between runs) replaced."""
    return re.sub(r"\b\d+\.\d+ s\b", "T s", text)


@pytest.mark.parametrize("args", LINES, ids=[" ".join(str(a).split("/")[-1] for a in line) for line in LINES])
def test_same_result_with_and_without_typer(cli, monkeypatch, args):
    """Exit code, stdout and stderr of a command line are the same read by the fast parser or by typer."""
    fast = cli(*args)
    monkeypatch.setattr(commands, "FAST", ())
    slow = cli(*args)
    assert (fast.code, fast.out) == (slow.code, slow.out)
    assert _without_times(fast.err) == _without_times(slow.err)


PROBE = ("import sys\nfrom powergrasp_cli.main import main\n"
         "try:\n    main(sys.argv[1:])\nexcept SystemExit as exc:\n    print('exit', exc.code, file=sys.stderr)\n"
         "mods = ('typer', 'click', 'rich', 'pydantic', 'difflib', 'traceback', 'powergrasp_cli._coerce', 'scipy',"
         " 'numba', 'matplotlib')\n"
         "print(sorted(m for m in mods if m in sys.modules), file=sys.stderr)\n")


@pytest.mark.parametrize("args", [("analyze", *FIG6), ("analyze", *FIG6, "--tol", "1e-9", "-v"),
                                  ("analyze", *FIG1, "--json", "--full")])
def test_analyze_imports_neither_typer_nor_rich(args):
    """The analyze path: no typer/click (command line), no rich (plain tables), none of the lazily imported modules."""
    p = run_python(PROBE, *args, timeout=120)
    lines = p.err.strip().splitlines()
    expected = "['powergrasp_cli._coerce']" if "--tol" in args else "[]"  # --tol's value is read by _coerce
    assert lines[-2:] == ["exit 0", expected], p.err


def test_typer_path_still_used_for_help_and_errors():
    p = run_python(PROBE, "analyze", "--help", timeout=120)
    assert "exit 0" in p.err and "'typer'" in p.err and "--tol" in p.out
    p = run_python(PROBE, "analyze", str(FIG6[0]), timeout=120)
    assert "exit 2" in p.err and "Missing argument" in p.err
