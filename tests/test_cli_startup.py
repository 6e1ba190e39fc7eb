"""CLI start-up (issue 15): a command imports only what it needs, option values are read without pydantic,
with pydantic's own rules and messages. No timing here (benchmarks/run.py measures the start-up)."""

from __future__ import annotations

import pytest

from conftest import FIG6, run_cli, run_python

from powergrasp_cli._coerce import FLOAT_MESSAGE, INT_MESSAGE, parse_float, parse_int

TEXTS = ["5", " 5 ", "+5", "-5", "5.0", "5.00", "0.0", "5.5", "5.", "1e3", "1_000", "1__0", "_1", "1_", "0x10", "05",
         "", " ", "abc", "inf", "-inf", "+inf", "nan", "NaN", "Infinity", "iNfInItY", "1e-3", ".5", "1_0.5", "1e1_0",
         "\t7\n", "\u0663", "1" * 30, "-0", "1.0e0", "1e400", "1,5", "5 5", "0b1", "1e", "e1", "--1", "+-1", "١٢"]


@pytest.mark.parametrize("text", TEXTS)
def test_numbers_are_read_as_pydantic_reads_them(text):
    """Same value or same refusal as typer's pydantic adapter for int and float."""
    pydantic = pytest.importorskip("pydantic")
    for kind, ours, message in ((int, parse_int, INT_MESSAGE), (float, parse_float, FLOAT_MESSAGE)):
        try:
            expected = pydantic.TypeAdapter(kind).validate_python(text)
        except pydantic.ValidationError as exc:
            assert exc.errors()[0]["msg"] == message
            with pytest.raises(ValueError, match=message):
                ours(text)
            continue
        got = ours(text)
        assert type(got) is kind
        assert repr(got) == repr(expected), (kind, text)


IMPORTS = ("import sys\nfrom powergrasp_cli.main import main\n"
           "try:\n    main(sys.argv[1:])\nexcept SystemExit as exc:\n    print('exit', exc.code, file=sys.stderr)\n"
           "mods = ('pydantic', 'asyncio', 'powergrasp_cli.commands.simulate', 'powergrasp_cli.commands.view',"
           " 'powergrasp_cli.commands.contacts', 'powergrasp_cli.commands.optimize', 'powergrasp_cli.live',"
           " 'powergrasp.control', 'numba')\n"
           "print(sorted(m for m in mods if m in sys.modules), file=sys.stderr)\n")


@pytest.mark.parametrize("args", [("analyze", *FIG6), ("analyze", *FIG6, "--json", "--tol", "1e-9")])
def test_analyze_imports_only_what_it_needs(args):
    """`powergrasp analyze` loads neither the other commands' modules nor pydantic (typer's option adapters)."""
    p = run_python(IMPORTS, *args, timeout=120)
    assert p.err.strip().splitlines()[-2:] == ["exit 0", "[]"], p.err


def test_optimize_imports_only_its_command():
    p = run_python(IMPORTS, "optimize", *FIG6, "--json", "--max-iter", "50", timeout=120)
    assert p.err.strip().splitlines()[-2:] == ["exit 0", "['powergrasp_cli.commands.optimize']"], p.err


def test_help_lists_every_command_in_order():
    p = run_cli("--help")
    assert p.code == 0
    names = ["analyze", "optimize", "simulate", "view", "contacts", "models"]
    pos = [p.out.find(f" {n} ") for n in names]
    assert all(k >= 0 for k in pos) and pos == sorted(pos), p.out


def test_commands_registered_on_demand_in_one_process(cli):
    """main() called repeatedly with different commands (as the tests do) registers each command once, in order."""
    from powergrasp_cli.commands import COMMANDS
    from powergrasp_cli.main import app

    assert cli("analyze", *FIG6, "--json").code == 0
    assert cli("models", "--json").code in (0, 2)
    assert cli("optimize", *FIG6, "--json", "--max-iter", "5.0").code == 0
    r = cli("--help")
    assert r.code == 0 and "simulate" in r.out
    names = [c.name for c in app.registered_commands]
    assert names == list(COMMANDS)


@pytest.mark.parametrize(("option", "value", "message"), [
    ("--max-iter", "abc", INT_MESSAGE), ("--max-iter", "1e3", INT_MESSAGE), ("--tol", "1e-3x", FLOAT_MESSAGE)])
def test_bad_numbers_keep_their_message(cli, option, value, message):
    r = cli("optimize", *FIG6, option, value)
    assert r.code == 2 and f"Invalid value for '{option}': {message}" in r.err
    assert len(r.err.strip().splitlines()) == 1


def test_unknown_command_is_exit_2(cli):
    r = cli("analyse", *FIG6)
    assert r.code == 2 and "analyse" in r.err and len(r.err.strip().splitlines()) == 1


def test_yaml_reader_check_is_seeded_and_refuses_the_same_characters():
    """powergrasp.yamlio gives PyYAML's reader the cheap-to-compile form of its character check: in a fresh process
    the reader holds it (the seed works with this Python), and it refuses exactly the characters PyYAML's own
    pattern refuses, over all of Unicode."""
    code = ("import re\nimport powergrasp.yamlio as y\nimport yaml.reader as r\n"
            "print(r.Reader.NON_PRINTABLE.pattern == y.NON_PRINTABLE_COMPLEMENT)\n")
    p = run_python(code, timeout=120)
    assert p.out.strip() == "True", p.err
    import inspect
    import re

    import yaml.reader

    from powergrasp.yamlio import NON_PRINTABLE_COMPLEMENT, PYYAML_NON_PRINTABLE

    assert f"re.compile('{PYYAML_NON_PRINTABLE}')" in inspect.getsource(yaml.reader).encode().decode("unicode_escape")
    theirs, ours = re.compile(PYYAML_NON_PRINTABLE + "|x"), re.compile(NON_PRINTABLE_COMPLEMENT)  # "|x": not cached
    every = "".join(map(chr, range(0x110000)))
    assert [m.start() for m in theirs.finditer(every) if m.group() != "x"] == [m.start() for m in ours.finditer(every)]
