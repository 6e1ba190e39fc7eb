"""Hostile input (issue 9): every class of defect found, for every command and every output option.

The contract checked for each case:

* exit 0 success, 2 invalid input, 3 nothing feasible, 130 Ctrl-C -- never 1 (a bug), never a traceback;
* an error is ONE stderr line ``powergrasp: error: ...`` naming the file and field, or the option (one-line
  ``powergrasp: warning: ...`` lines may precede it); control characters in the input never reach the
  terminal raw and never start a stderr line of their own (the inputs below try to forge a line ``FORGED``);
* no output file is replaced without ``--overwrite`` (not even one that appears while the command runs), a
  refused or interrupted command leaves no file behind (no partial output, no temporary file);
* bounded time, and bounded memory where the input used to explode (alias bombs, huge step counts: those run
  as a subprocess with a timeout and an address-space limit).

Most calls run in process (``conftest.cli``, i.e. ``powergrasp_cli.main.main(argv)``, here with a SIGALRM
time limit); the end-to-end cases (alias bombs, step counts, closed pipes, Ctrl-C, environment) run
``python -m powergrasp_cli``. The property test at the end mutates one value of each bundled contacts file.
"""

from __future__ import annotations

import csv
import importlib
import json
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import CONTACTS, FIG1, FIG6, FIG6_SIM, ROOT, CliResult, child_setup, cli_env, run_cli, run_python

FIG1_URDF, FIG1_YAML = FIG1
FIG6_URDF, FIG6_YAML = FIG6
FIG6_TEXT = FIG6_YAML.read_text()
FIG6_SIM_TEXT = FIG6_SIM.read_text()
FIG6_URDF_TEXT = FIG6_URDF.read_text()
HUGE = str(10**400)
MAX_LINE = 2000  # characters of one error line (a bounded excerpt of a value is ~60)
BOX = ["--object", "box", "--size", "2 4 1.2", "--pose", "1 1.5 1"]  # touches the four fig. 6 links


# ----------------------------------------------------------------------------------------------- runners


class Hang(BaseException):
    """Raised by the time limit (a BaseException: the CLI's ``except Exception`` must not turn it into exit 1)."""


@pytest.fixture
def pg(cli: Callable[..., Any]) -> Callable[..., CliResult]:
    """In-process ``powergrasp ARGS`` with a time limit (seconds)."""

    def run(*args: object, limit: float = 90.0) -> CliResult:
        def alarm(signum: int, frame: object) -> None:
            raise Hang

        old = signal.signal(signal.SIGALRM, alarm)
        signal.setitimer(signal.ITIMER_REAL, limit)
        try:
            r = cli(*args)
        except Hang:
            pytest.fail(f"powergrasp {' '.join(map(str, args))} took more than {limit:g} s")
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)
        return r

    return run


def run_sub(*args: object, timeout: float = 120.0, env: dict[str, str] | None = None, cwd: Path | None = None,
            memory_mb: int = 4096) -> CliResult:
    """``python -m powergrasp_cli ARGS`` (:func:`conftest.run_cli`) with this file's limits: 2 minutes, 4 GB."""
    return run_cli(*args, timeout=timeout, env=env, cwd=cwd, memory_mb=memory_mb)


# ----------------------------------------------------------------------------------------------- checks


def stderr_lines(r: CliResult) -> list[str]:
    return [line for line in r.err.splitlines() if line.strip()]


def check_terminal(r: CliResult) -> None:
    """Nothing the input says reaches the terminal raw; no forged line; no traceback."""
    assert "Traceback" not in r.err
    for stream in (r.out, r.err):
        assert "\x1b" not in stream, f"raw ESC on the terminal: {stream[-500:]!r}"
        for line in stream.splitlines():
            assert not line.lstrip().startswith("FORGED"), f"a forged line: {line!r}"


def assert_error(r: CliResult, code: int, *needles: str) -> str:
    """Exit ``code`` with exactly one error line containing every needle; returns it."""
    check_terminal(r)
    assert r.code == code, f"exit {r.code}, expected {code}: {r.err[-1500:]}"
    lines = stderr_lines(r)
    for line in lines:
        assert line.startswith("powergrasp: "), f"stray stderr line: {line!r}"
    errors = [line for line in lines if not line.startswith("powergrasp: warning: ")]
    assert len(errors) == 1, f"expected one error line, got {errors!r}"
    line = errors[0]
    assert line.startswith("powergrasp: error: ") or (code == 130 and "interrupted" in line), line
    assert len(line) <= MAX_LINE, f"error line of {len(line)} characters"
    for n in needles:
        assert n in line, f"{n!r} not in {line!r}"
    return line


def assert_ok(r: CliResult) -> None:
    check_terminal(r)
    assert r.code == 0, r.err[-1500:]
    assert "error" not in r.err, r.err[-1500:]


def assert_valid_exit(r: CliResult, allowed: tuple[int, ...] = (0, 2, 3), *needles: str) -> None:
    """One of the allowed codes; an error (2, 3) is one line naming what it is about."""
    check_terminal(r)
    assert r.code in allowed, f"exit {r.code}: {r.err[-1500:]}"
    if r.code in (2, 3):
        line = assert_error(r, r.code)
        if r.code == 2 and needles:
            assert any(n in line for n in needles), (needles, line)


def snapshot(folder: Path) -> dict[str, bytes | str]:
    """Every entry below ``folder``: file bytes, link targets, folders."""
    snap: dict[str, bytes | str] = {}
    for p in sorted(folder.rglob("*")):
        key = str(p.relative_to(folder))
        if p.is_symlink():
            snap[key] = "-> " + os.readlink(p)
        elif p.is_dir():
            snap[key] = "<dir>"
        else:
            snap[key] = p.read_bytes()
    return snap


def write(folder: Path, name: str, text: str) -> Path:
    p = folder / name
    p.write_text(text, encoding="utf-8")
    return p


def edit(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def patch_everywhere(monkeypatch: pytest.MonkeyPatch, module: str, name: str,
                     make: Callable[[Callable[..., Any]], Callable[..., Any]]) -> None:
    """Replace a library function in its module and wherever powergrasp modules imported it by name."""
    original = getattr(importlib.import_module(module), name)
    wrapper = make(original)
    for mod in list(sys.modules.values()):
        modname = getattr(mod, "__name__", "") or ""
        if not modname.startswith("powergrasp"):
            continue
        for attr, value in list(vars(mod).items()):
            if value is original:
                monkeypatch.setattr(mod, attr, wrapper)


@pytest.fixture
def inp(tmp_path: Path) -> Path:
    d = tmp_path / "in"
    d.mkdir()
    return d


@pytest.fixture
def outdir(tmp_path: Path) -> Path:
    d = tmp_path / "out"
    d.mkdir()
    return d


# ----------------------------------------------------------------------------------- input files: YAML


def bomb(levels: int = 12, width: int = 9) -> str:
    """A flow sequence whose last element, aliases expanded, has width**levels strings."""
    parts = [f"&a0 [{', '.join(['lol'] * width)}]"]
    for k in range(1, levels):
        parts.append(f"&a{k} [{', '.join([f'*a{k - 1}'] * width)}]")
    return "[" + ", ".join(parts) + "]"


C1_FLOW = "{name: c1, link: f1_proximal, frame: world, point: [0, 0, 1], normal: [1, 0, 0]}"
BOMB_CASES = {
    # id: (command and options, contacts text, field named)
    "contact_name": (["analyze"], edit(FIG6_TEXT, "name: c1,", f"name: {bomb()},"), "contacts[0].name"),
    "contact_link": (["optimize"], edit(FIG6_TEXT, "link: f1_proximal,", f"link: {bomb()},"), "contacts[0].link"),
    "configuration_value": (["view", "--png", "OUT/v.png"], edit(FIG6_TEXT, "joint1: 0.0", f"joint1: {bomb()}"),
                            "configuration"),
    "unknown_top_key": (["simulate"], FIG6_SIM_TEXT + f"extra: {bomb()}\n", "extra"),
    "history_kind": (["simulate", "--csv", "OUT/s.csv"], edit(FIG6_SIM_TEXT, "kind: step", f"kind: {bomb()}"),
                     "history"),
    "controller_method": (["simulate"], edit(FIG6_SIM_TEXT, "method: newton", f"method: {bomb()}"), "controller"),
}


@pytest.mark.parametrize("case", sorted(BOMB_CASES))
def test_alias_bomb_is_refused_fast_with_a_bounded_message(tmp_path: Path, case: str) -> None:
    args, text, field = BOMB_CASES[case]
    (tmp_path / "OUT").mkdir()
    f = write(tmp_path, "bomb.yaml", text)
    assert len(text) < len(FIG6_SIM_TEXT) + 2000  # a few hundred bytes of bomb
    t0 = time.monotonic()
    r = run_sub(args[0], FIG6_URDF, f, *args[1:], timeout=60, cwd=tmp_path, memory_mb=3072)
    line = assert_error(r, 2, "bomb.yaml")
    assert time.monotonic() - t0 < 60
    assert len(line) < 600, line
    assert field.split("[")[0] in line or "alias" in line, line
    assert not list((tmp_path / "OUT").iterdir())


def test_alias_bomb_in_configuration_file_of_contacts(tmp_path: Path) -> None:
    f = write(tmp_path, "q.yaml", f"joint1: {bomb()}\n")
    r = run_sub("contacts", FIG6_URDF, *BOX, "--configuration", f, "-o", tmp_path / "c.yaml", timeout=60,
                memory_mb=3072)
    line = assert_error(r, 2, "q.yaml")
    assert len(line) < 600
    assert not (tmp_path / "c.yaml").exists()


def test_moderate_alias_fanout_message_is_bounded(pg: Callable[..., CliResult], inp: Path) -> None:
    """Small enough to expand (9**5 values) but an error message must still quote a short excerpt."""
    f = write(inp, "c.yaml", edit(FIG6_TEXT, "link: f1_proximal,", f"link: {bomb(levels=5)},"))
    line = assert_error(pg("analyze", FIG6_URDF, f, limit=60), 2, "contacts[0].link")
    assert len(line) < 600, line


def _dup_lines(text: str, pattern: str) -> list[int]:
    return [i + 1 for i, line in enumerate(text.splitlines()) if re.search(pattern, line)]


DUP_CASES = {
    # id: (command and options, contacts text, key, regex of the two lines)
    "contacts_twice": (["analyze"], f"contacts:\n  - {C1_FLOW}\ncontacts:\n  - {C1_FLOW}\n", "contacts", r"^contacts:"),
    "point_twice": (
        ["analyze"],
        "contacts:\n  - name: c1\n    link: f1_proximal\n    frame: world\n    point: [0, 0, 1]\n"
        "    normal: [1, 0, 0]\n    point: [0, 0, 2]\n",
        "point", r"^\s+point:",
    ),
    "load_twice": (["optimize"], FIG6_TEXT + "load:\n  force: [0, 0, 2]\n", "load", r"^load:"),
    "force_twice": (["optimize"], edit(FIG6_TEXT, "  force: [0, 0, 1]\n", "  force: [0, 0, 1]\n  force: [0, 0, 9]\n"),
                    "force", r"^\s+force:"),
    "joint_twice": (["analyze"], "configuration:\n  joint1: 0.0\n  joint1: 0.5\ncontacts:\n  - " + C1_FLOW + "\n",
                    "joint1", r"^\s+joint1:"),
    "defaults_twice": (["optimize"], FIG6_TEXT + "defaults: {mu: 0.2}\n", "defaults", r"^defaults:"),
    "history_key_twice": (["simulate"], edit(FIG6_SIM_TEXT, "  - {kind: sine, start: 1.0,", "  - {kind: sine,\n"
                                             "     start: 1.0, start: 1.2,"), "start", r"start: 1\.0, start"),
    "controller_key_twice": (["simulate"], edit(FIG6_SIM_TEXT, "  dt: 0.01\n", "  dt: 0.01\n  dt: 0.02\n"), "dt",
                             r"^\s+dt:"),
    "history_twice": (["simulate"], FIG6_SIM_TEXT + "history: []\n", "history", r"^history:"),
    "object_key_twice": (["view", "--html", "OUT/v.html"],
                         edit(FIG6_TEXT, "object: {origin: [0, 0, 0], shape: box,",
                              "object: {origin: [0, 0, 0], shape: box,\n  shape: sphere,"), "shape", r"shape: "),
}


@pytest.mark.parametrize("case", sorted(DUP_CASES))
def test_duplicate_key_is_an_error_naming_the_key_and_both_lines(pg: Callable[..., CliResult], tmp_path: Path,
                                                                  case: str) -> None:
    args, text, key, pattern = DUP_CASES[case]
    (tmp_path / "OUT").mkdir()
    f = write(tmp_path, "dup.yaml", text)
    lines = _dup_lines(text, pattern)
    assert len(lines) in (1, 2), lines
    extra = [str(tmp_path / a) if a.startswith("OUT/") else a for a in args[1:]]
    line = assert_error(pg(args[0], FIG6_URDF, f, *extra), 2, "dup.yaml", key)
    for n in lines:
        assert re.search(rf"\b{n}\b", line), (n, line)
    assert not list((tmp_path / "OUT").iterdir())


def test_duplicate_joint_in_configuration_file_of_contacts(pg: Callable[..., CliResult], inp: Path,
                                                           outdir: Path) -> None:
    q = write(inp, "q.yaml", "joint1: 0.0\njoint1: 0.3\n")
    line = assert_error(pg("contacts", FIG6_URDF, *BOX, "--configuration", q, "-o", outdir / "c.yaml"), 2,
                        "q.yaml", "joint1")
    assert re.search(r"\b1\b", line) and re.search(r"\b2\b", line), line
    assert not list(outdir.iterdir())


# control characters: each input tries to start a terminal line "FORGED" or to send ESC sequences
def c1(old: str, new: str) -> str:
    """The fig. 6 contact c1 (flow mapping) with one edit."""
    return edit(C1_FLOW, old, new)


CTRL_FILE_CASES = {
    "unknown_top_key": ('"evil\\nFORGED: x": 1\n' + "contacts:\n  - " + C1_FLOW + "\n", 2),
    "unknown_link": ("contacts:\n  - " + c1("link: f1_proximal", 'link: "f1\\x1b[2J\\nFORGED"') + "\n", 2),
    "duplicate_names": ("contacts:\n" + 2 * ("  - " + c1("name: c1", 'name: "c\\r\\nFORGED"') + "\n"), 2),
    "unknown_joint": ('configuration: {"\\rFORGED\\u2028x": 0.1}\n' + "contacts:\n  - " + C1_FLOW + "\n", 2),
    "unknown_contact_key": ("contacts:\n  - " + c1("name: c1", 'name: c1, "\\x1b]0;t\\x07\\nFORGED": 1') + "\n", 2),
    "bad_frame_value": ("contacts:\n  - " + c1("frame: world", 'frame: "wor\\nFORGED\\x1b[0m"') + "\n", 2),
    # a normal that is not unit: the warning names the contact; exit 0
    "warning_with_name": ("contacts:\n  - " + edit(c1("name: c1", 'name: "c1\\nFORGED\\x1b[31m"'), "[1, 0, 0]",
                                                   "[2, 0, 0]") + "\n", 0),
}


@pytest.mark.parametrize("command", ["analyze", "optimize"])
@pytest.mark.parametrize("case", sorted(CTRL_FILE_CASES))
def test_control_characters_in_files_are_escaped(pg: Callable[..., CliResult], inp: Path, case: str,
                                                 command: str) -> None:
    text, code = CTRL_FILE_CASES[case]
    f = write(inp, "ctrl.yaml", text)
    r = pg(command, FIG6_URDF, f)
    check_terminal(r)
    if code == 0 and command == "optimize":
        assert r.code in (0, 3), r.err  # one contact: no strictly feasible forces is fine
        assert any("warning" in line for line in stderr_lines(r))
    elif code == 0:
        assert_ok(r)
        assert any(line.startswith("powergrasp: warning: ") for line in stderr_lines(r)), r.err
    else:
        assert_error(r, code, "ctrl.yaml")


def test_control_characters_in_names_never_reach_stdout_raw(pg: Callable[..., CliResult], inp: Path) -> None:
    """A contact name is free text; tables and JSON show it escaped, not as terminal commands."""
    text = FIG6_TEXT.replace("name: c1,", 'name: "c1\\x1b[2J\\nFORGED",')
    f = write(inp, "names.yaml", text)
    for args in (["analyze"], ["optimize"], ["analyze", "--json"]):
        r = pg(args[0], FIG6_URDF, f, *args[1:])
        check_terminal(r)
        assert r.code == 0, r.err


def test_control_characters_in_urdf_names_are_escaped(pg: Callable[..., CliResult], inp: Path) -> None:
    urdf = write(inp, "ctrl.urdf", FIG6_URDF_TEXT.replace('"f1_proximal"', '"f1_proximal&#10;FORGED"'))
    f = write(inp, "c.yaml", FIG6_TEXT)
    assert_error(pg("analyze", urdf, f), 2, "contacts[0].link")


CTRL_OPTION_CASES: dict[str, list[object]] = {
    "method": ["optimize", FIG6_URDF, FIG6_YAML, "--method", "new\nFORGED\x1b[2J"],
    "weights": ["optimize", FIG6_URDF, FIG6_YAML, "--weights", "friction\nFORGED=2"],
    "max_load": ["optimize", FIG6_URDF, FIG6_YAML, "--max-load", "lo\nFORGED"],
    "y0": ["simulate", FIG6_URDF, FIG6_SIM, "--y0", "1,\nFORGED"],
    "compensation": ["simulate", FIG6_URDF, FIG6_SIM, "--compensation", "\x1b[31m\nFORGED"],
    "view_dir": ["view", FIG6_URDF, FIG6_YAML, "--png", "x.png", "--view-dir", "1,\nFORGED,0"],
    "object": ["contacts", FIG6_URDF, "--object", "cyl\x1b[2J\nFORGED", "--size", "1", "-o", "c.yaml"],
    "links": ["contacts", FIG6_URDF, *BOX, "--links", "f1_proximal,\x1b[31mFORGED\nFORGED", "-o", "c.yaml"],
    "configuration": ["contacts", FIG6_URDF, *BOX, "--configuration", "joint1=\nFORGED", "-o", "c.yaml"],
    "hand_path": ["analyze", "no\x1b[2J\nFORGED.urdf", FIG6_YAML],
    "contacts_path": ["optimize", FIG6_URDF, "x\nFORGED\x1b[0m.yaml"],
    "subcommand": ["analyse\x1b[2J\nFORGED"],
}


@pytest.mark.parametrize("case", sorted(CTRL_OPTION_CASES))
def test_control_characters_in_options_are_escaped(pg: Callable[..., CliResult], outdir: Path,
                                                   monkeypatch: pytest.MonkeyPatch, case: str) -> None:
    monkeypatch.chdir(outdir)
    assert_error(pg(*CTRL_OPTION_CASES[case]), 2)
    assert not list(outdir.iterdir())


def test_control_characters_in_the_backend_variable(pg: Callable[..., CliResult], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("POWERGRASP_BACKEND", "numpy\nFORGED\x1b[2J")
    assert_error(pg("optimize", FIG6_URDF, FIG6_YAML), 2, "POWERGRASP_BACKEND")


# numbers that are valid YAML but not usable
C1_POINT = "point: [0, 0, 1], normal: [1, 0, 0]}"
NUMBER_CASES = {
    # id: (command, contacts text, field named)
    "point_huge_int": ("analyze", edit(FIG6_TEXT, C1_POINT, f"point: [0, 0, {HUGE}], normal: [1, 0, 0]}}"),
                       "contacts[0].point"),
    "point_int_beyond_str_limit": ("analyze", edit(FIG6_TEXT, C1_POINT, f"point: [0, 0, 1{'0' * 5000}], normal: [1, 0, 0]}}"),
                                   "line"),
    "point_1e308": ("analyze", edit(FIG6_TEXT, C1_POINT, "point: [0, 1e308, 1], normal: [1, 0, 0]}"),
                    "contacts[0].point"),
    "point_minus_inf": ("optimize", edit(FIG6_TEXT, C1_POINT, "point: [-.inf, 0, 1], normal: [1, 0, 0]}"),
                        "contacts[0].point"),
    "normal_nan": ("analyze", edit(FIG6_TEXT, C1_POINT, "point: [0, 0, 1], normal: [.nan, 0, 0]}"),
                   "contacts[0].normal"),
    "normal_huge_int": ("analyze", edit(FIG6_TEXT, C1_POINT, f"point: [0, 0, 1], normal: [{HUGE}, 0, 0]}}"),
                        "contacts[0].normal"),
    "mu_huge_int": ("optimize", edit(FIG6_TEXT, "defaults: {mu: 0.7", f"defaults: {{mu: {HUGE}"), "defaults.mu"),
    "f_max_inf": ("optimize", edit(FIG6_TEXT, "f_max: 10.0", "f_max: .inf"), "defaults.f_max"),
    "f_min_1e308": ("optimize", edit(FIG6_TEXT, "f_min: 0.1", "f_min: -1e308"), "defaults.f_min"),
    "stiffness_1e308": ("analyze", edit(FIG6_TEXT, "stiffness: 1.0}", "stiffness: 1e308}"), "defaults.stiffness"),
    "stiffness_matrix_nan": ("analyze", edit(FIG6_TEXT, C1_POINT,
                                             C1_POINT[:-1] + ", stiffness: [[1, 0, 0], [0, .nan, 0], [0, 0, 1]]}"),
                             "contacts[0].stiffness"),
    "load_force_huge_int": ("optimize", edit(FIG6_TEXT, "force: [0, 0, 1]", f"force: [{HUGE}, 0, 1]"), "load.force"),
    "load_at_nan": ("optimize", edit(FIG6_TEXT, "at: [1, 1.5, 1]", "at: [.nan, 1.5, 1]"), "load.at"),
    "load_wrench_1e308": ("optimize", edit(FIG6_TEXT, "  force: [0, 0, 1]\n  at: [1, 1.5, 1]",
                                           "  wrench: [0, 0, 1e308, 0, 0, 0]"), "load.wrench"),
    "origin_1e308": ("analyze", edit(FIG6_TEXT, "origin: [0, 0, 0]", "origin: [1e308, 0, 0]"), "object.origin"),
    "size_inf": ("analyze", edit(FIG6_TEXT, "size: [2, 4, 1.2]", "size: [.inf, 4, 1.2]"), "object.size"),
    "pose_nan": ("analyze", edit(FIG6_TEXT, "pose: [1, 1.5, 1, 0, 0, 0]", "pose: [1, 1.5, 1, .nan, 0, 0]"),
                 "object.pose"),
    "configuration_huge_int": ("analyze", edit(FIG6_TEXT, "joint1: 0.0", f"joint1: {HUGE}"), "configuration.joint1"),
    "configuration_inf": ("optimize", edit(FIG6_TEXT, "joint2: 0.0", "joint2: -.inf"), "configuration.joint2"),
    "transmission_huge_int": ("analyze", "transmission: [[1], [1], [1], [1], [1], [" + HUGE + "]]\n" + FIG6_TEXT,
                              "transmission"),
    "history_time_huge_int": ("simulate", edit(FIG6_SIM_TEXT, "time: 0.5", f"time: {HUGE}"), "history[0].time"),
    "history_force_inf": ("simulate", edit(FIG6_SIM_TEXT, "time: 0.5, force: [0, 0, 1]", "time: 0.5, force: [.inf, 0, 1]"),
                          "history[0].force"),
    "history_moment_1e308": ("simulate", edit(FIG6_SIM_TEXT, "moment: [0.5, 0, 0]", "moment: [1e308, 0, 0]"),
                             "history[1].moment"),
    "history_period_nan": ("simulate", edit(FIG6_SIM_TEXT, "period: 1.0", "period: .nan"), "history[1].period"),
    "controller_zeta_1e308": ("simulate", edit(FIG6_SIM_TEXT, "zeta: 20 ", "zeta: 1e308 "), "controller.zeta"),
    "controller_dt_nan": ("simulate", edit(FIG6_SIM_TEXT, "dt: 0.01", "dt: .nan"), "controller.dt"),
    "controller_duration_huge_int": ("simulate", edit(FIG6_SIM_TEXT, "duration: 2.0", f"duration: {HUGE}"),
                                     "controller.duration"),
    "controller_delay_inf": ("simulate", edit(FIG6_SIM_TEXT, "compensation: servo", "compensation: measured\n  delay: .inf"),
                             "controller.delay"),
}


@pytest.mark.parametrize("case", sorted(NUMBER_CASES))
def test_unusable_numbers_are_refused_naming_the_field(pg: Callable[..., CliResult], inp: Path, case: str) -> None:
    command, text, field = NUMBER_CASES[case]
    f = write(inp, "num.yaml", text)
    assert_error(pg(command, FIG6_URDF, f), 2, "num.yaml", field)


@pytest.mark.parametrize("normal", ["[1e200, 1e200, 0]", "[1e-200, 1e-200, 0]", "[1e-320, 0, 0]", "[1e15, -1e15, 1]"])
@pytest.mark.parametrize("command", ["analyze", "optimize"])
def test_extreme_but_finite_normals_are_scaled_or_refused(pg: Callable[..., CliResult], inp: Path, normal: str,
                                                           command: str) -> None:
    f = write(inp, "n.yaml", edit(FIG6_TEXT, C1_POINT, f"point: [0, 0, 1], normal: {normal}}}"))
    assert_valid_exit(pg(command, FIG6_URDF, f), (0, 2, 3), "contacts[0].normal")


def test_exponent_numbers_are_numbers_in_every_section(pg: Callable[..., CliResult], inp: Path) -> None:
    """One YAML reader: ``2e1`` is 20 in controller: as in defaults: (it was refused as 'not a number')."""
    text = edit(FIG6_SIM_TEXT, "zeta: 20 ", "zeta: 2e1 ")
    text = edit(text, "period: 1.0", "period: 1e0")
    text = edit(text, "f_max: 10.0", "f_max: 1e1")
    r = pg("simulate", FIG6_URDF, write(inp, "e.yaml", text), "--json")
    assert_ok(r)
    doc = json.loads(r.out)
    assert doc["controller"]["zeta"] == 20


def test_too_many_contacts_are_refused_up_front(pg: Callable[..., CliResult], inp: Path) -> None:
    """5000 aliased contacts (a short file): refused (or analysed) in bounded time, never exit 1."""
    text = ("base: &c {link: f1_proximal, frame: world, point: [0, 0, 1], normal: [1, 0, 0]}\n"
            "contacts: [" + ", ".join(["*c"] * 5000) + "]\n")
    assert_valid_exit(pg("analyze", FIG6_URDF, write(inp, "many.yaml", text), limit=60), (2,), "contacts", "base")


# --------------------------------------------------------------------------------- input files: URDF


def chain_urdf(j2: str = "", j3: str = "", axis2: str = "0 0 1", limits2: str = 'lower="-2" upper="2"',
               origin2: str = "1 0 0", reverse: bool = False, j2_type: str = "revolute") -> str:
    """palm -j1- l1 -j2- l2 -j3- l3, revolute joints about z, links 1 long along x; extra XML in j2/j3."""
    joints = [
        '<joint name="j1" type="revolute"><parent link="palm"/><child link="l1"/><origin xyz="0 0 0"/>'
        '<axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>',
        f'<joint name="j2" type="{j2_type}"><parent link="l1"/><child link="l2"/><origin xyz="{origin2}"/>'
        f'<axis xyz="{axis2}"/><limit {limits2} effort="1" velocity="1"/>{j2}</joint>',
        '<joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="1 0 0"/>'
        f'<axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="1"/>{j3}</joint>',
    ]
    if reverse:
        joints.reverse()
    links = "".join(f'<link name="{n}"/>' for n in ("palm", "l1", "l2", "l3"))
    return f'<?xml version="1.0"?><robot name="chain">{links}{"".join(joints)}</robot>'


CHAIN_YAML = ("contacts:\n  - {name: a, link: l3, point: [1, 0, 0], normal: [0, 1, 0]}\n"
              "  - {name: b, link: l2, point: [0.5, 0, 0], normal: [0, -1, 0]}\n"
              "  - {name: c, link: palm, frame: world, point: [0, -1, 0], normal: [0, 1, 0]}\n")

URDF_CASES = {
    # id: (urdf text, expected code, a word of the message)
    "mimic_self": (chain_urdf(j2='<mimic joint="j2" multiplier="1"/>'), 2, "j2"),
    "mimic_cycle": (chain_urdf(j2='<mimic joint="j3" multiplier="1"/>', j3='<mimic joint="j2" multiplier="1"/>'), 2,
                    "j"),
    "mimic_multiplier_nan": (chain_urdf(j2='<mimic joint="j1" multiplier="nan"/>'), 2, "j2"),
    "zero_axis": (chain_urdf(axis2="0 0 0"), 2, "j2"),
    "axis_two_numbers": (chain_urdf(axis2="0 1"), 2, "j2"),
    "axis_nan": (chain_urdf(axis2="nan 0 1"), 2, "j2"),
    "origin_nan": (chain_urdf(origin2="nan 0 0"), 2, "j2"),
    "origin_inf": (chain_urdf(origin2="inf 0 0"), 2, "j2"),
    "unknown_joint_type": (chain_urdf(j2_type="spinning"), 2, "urdf"),
    "entity_in_name": ('<?xml version="1.0"?><!DOCTYPE r [<!ENTITY e "x">]><robot name="&e;"><link name="a"/></robot>', 2,
                       "urdf"),
}


@pytest.mark.parametrize("case", sorted(URDF_CASES))
def test_broken_urdf_is_refused_naming_the_joint(pg: Callable[..., CliResult], inp: Path, case: str) -> None:
    text, code, word = URDF_CASES[case]
    u = write(inp, "hand.urdf", text)
    r = pg("analyze", u, write(inp, "c.yaml", CHAIN_YAML))
    line = assert_error(r, code, "hand.urdf", word)
    assert "does not contain a valid URDF model" not in line or len(line) > 120, line


@pytest.mark.parametrize("command", ["analyze", "optimize", "simulate", "view", "contacts"])
def test_every_command_refuses_a_broken_urdf(pg: Callable[..., CliResult], inp: Path, outdir: Path, command: str) -> None:
    u = write(inp, "hand.urdf", chain_urdf(j2='<mimic joint="j2" multiplier="1"/>'))
    c = write(inp, "c.yaml", CHAIN_YAML)
    extra = {
        "view": [c, "--png", outdir / "v.png", "--html", outdir / "v.html"],
        "simulate": [c, "--csv", outdir / "s.csv", "--plot", outdir / "s.png"],
        "contacts": ["--object", "sphere", "--size", "0.5", "-o", outdir / "c.yaml"],
    }.get(command, [c])
    assert_error(pg(command, u, *extra), 2, "hand.urdf", "j2")
    assert not list(outdir.iterdir())


def test_mimic_of_an_unknown_joint_is_warned_or_refused(pg: Callable[..., CliResult], inp: Path) -> None:
    u = write(inp, "hand.urdf", chain_urdf(j2='<mimic joint="nope" multiplier="1"/>'))
    r = pg("analyze", u, write(inp, "c.yaml", CHAIN_YAML))
    check_terminal(r)
    assert r.code in (0, 2), r.err
    if r.code == 0:
        assert any(line.startswith("powergrasp: warning: ") and "nope" in line for line in stderr_lines(r)), r.err
    else:
        assert_error(r, 2, "nope")


def test_inverted_limits_warn(pg: Callable[..., CliResult], inp: Path) -> None:
    u = write(inp, "hand.urdf", chain_urdf(limits2='lower="1" upper="-1"'))
    r = pg("analyze", u, write(inp, "c.yaml", CHAIN_YAML))
    check_terminal(r)
    assert r.code in (0, 2), r.err
    if r.code == 0:
        warnings = [line for line in stderr_lines(r) if line.startswith("powergrasp: warning: ")]
        assert any("j2" in w and "limit" in w for w in warnings), r.err
    else:
        assert_error(r, 2, "j2")


def _D(r: CliResult) -> np.ndarray:
    assert r.code == 0, r.err
    return np.array(json.loads(r.out)["D"], dtype=float)


@pytest.mark.parametrize("reverse", [False, True], ids=["leader_first", "follower_first"])
def test_chained_mimic_is_resolved_fully_or_refused(pg: Callable[..., CliResult], inp: Path, reverse: bool) -> None:
    """j3 follows j2 (x 2), j2 follows j1 (x 0.5): D_j1 must carry 0.5 D_j2 + 1.0 D_j3, positions 0.3, 0.15, 0.3."""
    m2, m3, q1 = 0.5, 2.0, 0.3
    chained = chain_urdf(j2=f'<mimic joint="j1" multiplier="{m2}"/>', j3=f'<mimic joint="j2" multiplier="{m3}"/>',
                         reverse=reverse)
    r = pg("analyze", write(inp, "chain.urdf", chained), write(inp, "c.yaml", f"configuration: {{j1: {q1}}}\n" + CHAIN_YAML),
           "--json")
    check_terminal(r)
    assert r.code in (0, 2), r.err
    if r.code == 2:
        assert_error(r, 2, "chain.urdf")
        return
    free_yaml = f"configuration: {{j1: {q1}, j2: {m2 * q1}, j3: {m3 * m2 * q1}}}\nactuated: [j1, j2, j3]\n" + CHAIN_YAML
    D_free = _D(pg("analyze", write(inp, "free.urdf", chain_urdf()), write(inp, "free.yaml", free_yaml), "--json"))
    np.testing.assert_allclose(_D(r), D_free @ np.array([[1.0], [m2], [m2 * m3]]), atol=1e-9)


def test_xml_entity_bomb_urdf_is_bounded(tmp_path: Path) -> None:
    ents = '<!ENTITY l0 "lol">' + "".join(f'<!ENTITY l{k} "{("&l" + str(k - 1) + ";") * 10}">' for k in range(1, 10))
    text = f'<?xml version="1.0"?><!DOCTYPE r [{ents}]><robot name="r"><link name="&l9;"/><link name="palm"/></robot>'
    u = write(tmp_path, "bomb.urdf", text)
    c = write(tmp_path, "c.yaml", "contacts:\n  - {link: palm, point: [0, 0, 0], normal: [1, 0, 0]}\n")
    r = run_sub("analyze", u, c, timeout=60, memory_mb=3072)
    assert_valid_exit(r, (0, 2), "bomb.urdf")


# ------------------------------------------------------------------------ bounded runs: the step cap


def test_huge_step_count_in_file_is_refused_before_allocating(tmp_path: Path) -> None:
    text = edit(edit(FIG6_SIM_TEXT, "dt: 0.01", "dt: 1e-9"), "duration: 2.0", "duration: 1000")
    f = write(tmp_path, "steps.yaml", text)
    (tmp_path / "OUT").mkdir()
    for args in (["simulate", "--csv", tmp_path / "OUT" / "s.csv"],
                 ["view", "--simulate", "--html", tmp_path / "OUT" / "v.html"]):
        r = run_sub(args[0], FIG6_URDF, f, *args[1:], timeout=60, memory_mb=3072)
        line = assert_error(r, 2, "steps.yaml", "controller.")
        assert "--max-steps" in line, line
    assert not list((tmp_path / "OUT").iterdir())


def test_huge_step_count_from_options_is_refused(tmp_path: Path) -> None:
    r = run_sub("simulate", FIG6_URDF, FIG6_SIM, "--dt", "1e-9", "--duration", "1000", timeout=60, memory_mb=3072)
    line = assert_error(r, 2)
    assert "--dt" in line or "--duration" in line or "--max-steps" in line, line


def test_max_steps_sets_the_cap(pg: Callable[..., CliResult]) -> None:
    """fig6_simulate.yaml has 200 steps: a cap of 100 refuses it, 500 runs it, nonsense is exit 2."""
    assert_error(pg("simulate", FIG6_URDF, FIG6_SIM, "--max-steps", "100"), 2, "--max-steps")
    assert_ok(pg("simulate", FIG6_URDF, FIG6_SIM, "--max-steps", "500"))
    for bad in ("0", "-5", "nan", "1.5", HUGE[:40] + "x"):
        assert_error(pg("simulate", FIG6_URDF, FIG6_SIM, "--max-steps", bad), 2, "--max-steps")


# --------------------------------------------------------------------------------- options and environment


OPTION_CASES: dict[str, tuple[list[object], str]] = {
    # id: (argv, the option named)
    "analyze_tol_nan": (["analyze", FIG6_URDF, FIG6_YAML, "--tol", "nan"], "--tol"),
    "analyze_tol_inf": (["analyze", FIG6_URDF, FIG6_YAML, "--tol", "inf"], "--tol"),
    "analyze_tol_negative": (["analyze", FIG6_URDF, FIG6_YAML, "--tol", "-1e-9"], "--tol"),
    "optimize_tol_nan": (["optimize", FIG6_URDF, FIG6_YAML, "--tol", "nan"], "--tol"),
    "optimize_tol_inf": (["optimize", FIG6_URDF, FIG6_YAML, "--tol", "inf"], "--tol"),
    "optimize_max_iter_negative": (["optimize", FIG6_URDF, FIG6_YAML, "--max-iter", "-3"], "--max-iter"),
    "optimize_max_iter_not_int": (["optimize", FIG6_URDF, FIG6_YAML, "--max-iter", "1e400"], "--max-iter"),
    "optimize_weights_nan": (["optimize", FIG6_URDF, FIG6_YAML, "--weights", "nan,1,1"], "--weights"),
    "optimize_weights_inf": (["optimize", FIG6_URDF, FIG6_YAML, "--weights", "friction=inf"], "--weights"),
    "optimize_weights_zero": (["optimize", FIG6_URDF, FIG6_YAML, "--weights", "0,1,1"], "--weights"),
    "optimize_y0_inf": (["optimize", FIG6_URDF, FIG6_YAML, "--y0", "inf,0,0,0"], "--y0"),
    "optimize_y0_nan": (["optimize", FIG6_URDF, FIG6_YAML, "--y0", "nan,0,0,0"], "--y0"),
    "optimize_y0_1e308": (["optimize", FIG6_URDF, FIG6_YAML, "--y0", "1e308,0,0,0"], "--y0"),
    "optimize_max_load_nan": (["optimize", FIG6_URDF, FIG6_YAML, "--max-load", "nan,0,0,0,0,0"], "--max-load"),
    "optimize_max_load_inf": (["optimize", FIG6_URDF, FIG6_YAML, "--max-load", "inf,0,0,0,0,0"], "--max-load"),
    "optimize_max_load_short": (["optimize", FIG6_URDF, FIG6_YAML, "--max-load", "1,2"], "--max-load"),
    "optimize_method": (["optimize", FIG6_URDF, FIG6_YAML, "--method", "simplex"], "--method"),
    "simulate_zeta_inf": (["simulate", FIG6_URDF, FIG6_SIM, "--zeta", "inf"], "--zeta"),
    "simulate_zeta_nan": (["simulate", FIG6_URDF, FIG6_SIM, "--zeta", "nan"], "--zeta"),
    "simulate_zeta_zero": (["simulate", FIG6_URDF, FIG6_SIM, "--zeta", "0"], "--zeta"),
    "simulate_dt_inf": (["simulate", FIG6_URDF, FIG6_SIM, "--dt", "inf"], "--dt"),
    "simulate_dt_nan": (["simulate", FIG6_URDF, FIG6_SIM, "--dt", "nan"], "--dt"),
    "simulate_duration_inf": (["simulate", FIG6_URDF, FIG6_SIM, "--duration", "inf"], "--duration"),
    "simulate_duration_nan": (["simulate", FIG6_URDF, FIG6_SIM, "--duration", "nan"], "--duration"),
    "simulate_delay_inf": (["simulate", FIG6_URDF, FIG6_SIM, "--delay", "inf"], "--delay"),
    "simulate_delay_nan": (["simulate", FIG6_URDF, FIG6_SIM, "--delay", "nan"], "--delay"),
    "simulate_delay_negative": (["simulate", FIG6_URDF, FIG6_SIM, "--delay", "-0.1"], "--delay"),
    "simulate_y0_inf": (["simulate", FIG6_URDF, FIG6_SIM, "--y0", "inf,0,0,0"], "--y0"),
    "simulate_y0_length": (["simulate", FIG6_URDF, FIG6_SIM, "--y0", "1,2"], "--y0"),
    "simulate_weights_nan": (["simulate", FIG6_URDF, FIG6_SIM, "--weights", "1,nan,1"], "--weights"),
    "view_view_dir_inf": (["view", FIG6_URDF, FIG6_YAML, "--png", "v.png", "--view-dir", "inf,0,0"], "--view-dir"),
    "view_view_dir_nan": (["view", FIG6_URDF, FIG6_YAML, "--html", "v.html", "--view-dir", "nan,1,1"], "--view-dir"),
    "view_view_dir_zero": (["view", FIG6_URDF, FIG6_YAML, "--html", "v.html", "--view-dir", "0,0,0"], "--view-dir"),
    "view_view_dir_count": (["view", FIG6_URDF, FIG6_YAML, "--html", "v.html", "--view-dir", "1,2"], "--view-dir"),
    "view_force_scale_inf": (["view", FIG6_URDF, FIG6_YAML, "--solve", "--png", "v.png", "--force-scale", "inf"],
                             "--force-scale"),
    "view_force_scale_nan": (["view", FIG6_URDF, FIG6_YAML, "--solve", "--html", "v.html", "--force-scale", "nan"],
                             "--force-scale"),
    "view_cone_height_inf": (["view", FIG6_URDF, FIG6_YAML, "--html", "v.html", "--cone-height", "inf"], "--cone-height"),
    "view_max_faces_negative": (["view", FIG6_URDF, FIG6_YAML, "--html", "v.html", "--max-faces", "-1"], "--max-faces"),
    "view_nothing_to_do": (["view", FIG6_URDF, FIG6_YAML], "--html"),
    "contacts_tol_nan": (["contacts", FIG6_URDF, *BOX, "--tol", "nan", "-o", "c.yaml"], "--tol"),
    "contacts_tol_inf": (["contacts", FIG6_URDF, *BOX, "--tol", "inf", "-o", "c.yaml"], "--tol"),
    "contacts_size_nan": (["contacts", FIG6_URDF, "--object", "sphere", "--size", "nan", "-o", "c.yaml"], "--size"),
    "contacts_size_inf": (["contacts", FIG6_URDF, "--object", "sphere", "--size", "inf", "-o", "c.yaml"], "--size"),
    "contacts_size_zero": (["contacts", FIG6_URDF, "--object", "box", "--size", "0 1 1", "-o", "c.yaml"], "--size"),
    "contacts_size_count": (["contacts", FIG6_URDF, "--object", "cylinder", "--size", "1", "-o", "c.yaml"], "--size"),
    "contacts_pose_nan": (["contacts", FIG6_URDF, "--object", "sphere", "--size", "1", "--pose", "nan 0 0", "-o",
                           "c.yaml"], "--pose"),
    "contacts_pose_count": (["contacts", FIG6_URDF, "--object", "sphere", "--size", "1", "--pose", "1 2 3 4", "-o",
                             "c.yaml"], "--pose"),
    "contacts_object": (["contacts", FIG6_URDF, "--object", "torus", "--size", "1", "-o", "c.yaml"], "--object"),
    "contacts_configuration_nan": (["contacts", FIG6_URDF, *BOX, "--configuration", "joint1=nan", "-o", "c.yaml"],
                                   "--configuration"),
    "contacts_configuration_huge": (["contacts", FIG6_URDF, *BOX, "--configuration", f"joint1={HUGE}", "-o", "c.yaml"],
                                    "--configuration"),
    "contacts_configuration_joint": (["contacts", FIG6_URDF, *BOX, "--configuration", "jointX=0.1", "-o", "c.yaml"],
                                     "--configuration"),
    "contacts_configuration_syntax": (["contacts", FIG6_URDF, *BOX, "--configuration", "=1", "-o", "c.yaml"],
                                      "--configuration"),
    "contacts_links": (["contacts", FIG6_URDF, *BOX, "--links", "f1_proximl", "-o", "c.yaml"], "--links"),
    "contacts_root": (["contacts", FIG6_URDF, *BOX, "--root", "plam", "-o", "c.yaml"], "--root"),
    "contacts_nothing_within_tol": (["contacts", FIG6_URDF, "--object", "sphere", "--size", "0.1", "--pose", "50 50 50",
                                     "-o", "c.yaml"], "--tol"),
    "models_extra_argument": (["models", "allegro"], "allegro"),
    "models_unknown_option": (["models", "--jsno"], "--jsno"),
    "unknown_command": (["analyse", FIG6_URDF, FIG6_YAML], "analyse"),
    "missing_argument": (["analyze", FIG6_URDF], "CONTACTS"),
    "unknown_hand_name": (["analyze", "alegro_right_hand", FIG6_YAML], "allegro_right_hand"),
}


@pytest.mark.parametrize("case", sorted(OPTION_CASES))
def test_bad_option_is_exit_2_naming_it(pg: Callable[..., CliResult], outdir: Path, monkeypatch: pytest.MonkeyPatch,
                                        case: str) -> None:
    argv, option = OPTION_CASES[case]
    monkeypatch.chdir(outdir)
    line = assert_error(pg(*argv), 2)
    assert option.lower() in line.lower(), (option, line)
    assert not list(outdir.iterdir()), "a refused command wrote a file"


def test_no_arguments_prints_the_help(pg: Callable[..., CliResult]) -> None:
    r = pg()
    check_terminal(r)
    assert r.code in (0, 2), r.err
    assert "Usage" in r.out + r.err
    assert "error" not in r.err


def test_backend_variable(pg: Callable[..., CliResult], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("POWERGRASP_BACKEND", "cuda")
    assert_error(pg("optimize", FIG6_URDF, FIG6_YAML), 2, "POWERGRASP_BACKEND")
    for value in ("NumPy", " numpy "):
        monkeypatch.setenv("POWERGRASP_BACKEND", value)
        assert_valid_exit(pg("optimize", FIG6_URDF, FIG6_YAML), (0, 2), "POWERGRASP_BACKEND")


def test_empty_backend_variable_means_unset(tmp_path: Path) -> None:
    """POWERGRASP_BACKEND='' is the CLI's default (numpy): numba is not imported, no cache in the package."""
    package = ROOT / "src" / "powergrasp"
    before = {p for p in package.rglob("*") if p.suffix in (".nbi", ".nbc")}
    code = (
        "import sys\n"
        "from powergrasp_cli.main import main\n"
        "try:\n"
        f"    main(['optimize', {str(FIG6_URDF)!r}, {str(FIG6_YAML)!r}, '--json'])\n"
        "except SystemExit as exc:\n"
        "    print('EXIT', exc.code, file=sys.stderr)\n"
        "print('NUMBA', 'numba' in sys.modules, file=sys.stderr)\n"
    )
    env = cli_env(POWERGRASP_BACKEND="", HOME=str(tmp_path), NUMBA_CACHE_DIR=None, XDG_CACHE_HOME=None)
    p = run_python(code, env=env, timeout=60)
    assert "EXIT 0" in p.err, p.err[-2000:]
    assert "NUMBA False" in p.err, p.err[-2000:]
    after = {p for p in package.rglob("*") if p.suffix in (".nbi", ".nbc")}
    assert after <= before, sorted(map(str, after - before))


def test_numba_cache_goes_to_the_user_cache_folder(tmp_path: Path) -> None:
    """README: the compiled kernels are cached in ~/.cache/powergrasp/numba unless NUMBA_CACHE_DIR is set."""
    code = ("from powergrasp.backend import numba_available\n"
            "assert numba_available()\n"
            "import numba.core.config as c\n"
            "print(c.CACHE_DIR)\n")
    env = cli_env(HOME=str(tmp_path), NUMBA_CACHE_DIR=None, XDG_CACHE_HOME=None, POWERGRASP_BACKEND="numba")
    p = run_python(code, env=env, timeout=120)
    assert p.code == 0, p.err[-2000:]
    assert Path(p.out.strip()) == tmp_path / ".cache" / "powergrasp" / "numba"
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "mine")
    p = run_python(code, env=env, timeout=120)
    assert Path(p.out.strip()) == tmp_path / "mine", p.err[-2000:]


@pytest.mark.parametrize("argv", [
    ["models"], ["models", "--json"], ["analyze", FIG6_URDF, FIG6_YAML], ["optimize", FIG6_URDF, FIG6_YAML],
    ["simulate", FIG6_URDF, FIG6_SIM], ["analyze", FIG6_URDF, FIG6_YAML, "--json"],
], ids=["models", "models_json", "analyze", "optimize", "simulate", "analyze_json"])
def test_closed_pipe_is_not_an_error(argv: list[object]) -> None:
    """``powergrasp ... | head -c1``: the reader is gone before anything is written. Exit 0, no message."""
    r, w = os.pipe()
    os.close(r)
    try:
        p = subprocess.run([sys.executable, "-m", "powergrasp_cli", *map(str, argv)], stdout=w,
                           stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True, env=cli_env(), timeout=120)
    finally:
        os.close(w)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "error" not in p.stderr.lower() and "Exception" not in p.stderr, p.stderr[-2000:]


def test_serve_refuses_a_bad_host(tmp_path: Path) -> None:
    r = run_sub("view", FIG1_URDF, FIG1_YAML, "--serve", "--host", "not a host\nFORGED", timeout=90)
    assert_error(r, 2, "--host")


# ------------------------------------------------------------------------------------------ output files


@dataclass(frozen=True)
class Out:
    """One output option of one command: the argv around it and a valid file name."""

    command: str
    option: str
    name: str

    def argv(self, path: object, *more: object) -> list[object]:
        if self.command == "view":
            head: list[object] = ["view", FIG6_URDF, FIG6_YAML]
        elif self.command == "simulate":
            head = ["simulate", FIG6_URDF, FIG6_SIM]
        else:
            head = ["contacts", FIG6_URDF, *BOX]
        return head + [self.option, path, *more]


OUTPUTS = [Out("view", "--html", "scene.html"), Out("view", "--png", "scene.png"), Out("simulate", "--csv", "run.csv"),
           Out("simulate", "--plot", "run.png"), Out("contacts", "-o", "grasp.yaml")]
OUT_IDS = [f"{o.command}{o.option}" for o in OUTPUTS]
WORK = {"view": ("powergrasp.analysis", "analyze"), "simulate": ("powergrasp.control", "simulate"),
        "contacts": ("powergrasp.contact_search", "find_contacts")}



def track_work(monkeypatch: pytest.MonkeyPatch, command: str) -> list[str]:
    """Record calls of the command's expensive step (to check that outputs are validated before it)."""
    calls: list[str] = []
    module, name = WORK[command]

    def make(original: Callable[..., Any]) -> Callable[..., Any]:
        def wrapped(*a: Any, **k: Any) -> Any:
            calls.append(name)
            return original(*a, **k)

        return wrapped

    patch_everywhere(monkeypatch, module, name, make)
    return calls


@pytest.mark.parametrize("out", OUTPUTS, ids=OUT_IDS)
def test_existing_output_is_never_replaced(pg: Callable[..., CliResult], outdir: Path, monkeypatch: pytest.MonkeyPatch,
                                           out: Out) -> None:
    target = outdir / out.name
    target.write_bytes(b"precious")
    before = snapshot(outdir)
    calls = track_work(monkeypatch, out.command)
    assert_error(pg(*out.argv(target)), 2, out.option)
    assert snapshot(outdir) == before
    assert calls == [], "the existing file was found only after the work"


@pytest.mark.parametrize("out", OUTPUTS, ids=OUT_IDS)
def test_overwrite_replaces_and_leaves_nothing_else(pg: Callable[..., CliResult], outdir: Path, out: Out) -> None:
    target = outdir / out.name
    target.write_bytes(b"old")
    assert_ok(pg(*out.argv(target, "--overwrite")))
    assert target.read_bytes() != b"old" and target.stat().st_size > 50
    assert sorted(p.name for p in outdir.iterdir()) == [out.name], "a temporary file was left behind"


def _bad_path(kind: str, outdir: Path, out: Out) -> Path | str:
    ext = Path(out.name).suffix
    if kind == "dangling_symlink":
        (outdir / out.name).symlink_to(outdir / ("target" + ext))
        return outdir / out.name
    if kind == "symlink_to_file":
        (outdir / ("real" + ext)).write_bytes(b"precious")
        (outdir / out.name).symlink_to(outdir / ("real" + ext))
        return outdir / out.name
    if kind == "directory":
        (outdir / out.name).mkdir()
        return outdir / out.name
    if kind == "trailing_slash":
        return f"{outdir}/newdir/"
    if kind == "missing_folder":
        return outdir / "nodir" / out.name
    if kind == "proc":
        return "/proc/powergrasp" + ext
    if kind == "dev_full":
        return "/dev/full"
    if kind == "wrong_extension":
        return outdir / "picture.txt"
    if kind == "no_extension":
        (outdir / ("NAME" + ext)).write_bytes(b"precious")
        return outdir / "NAME"
    raise AssertionError(kind)


BAD_KINDS = ["dangling_symlink", "symlink_to_file", "directory", "trailing_slash", "missing_folder", "proc", "dev_full",
             "wrong_extension", "no_extension"]
# a CSV may have any name; the picture, the page and the contacts file need their extension
FORMAT_KINDS = {"wrong_extension", "no_extension"}


@pytest.mark.parametrize("kind", BAD_KINDS)
@pytest.mark.parametrize("out", OUTPUTS, ids=OUT_IDS)
def test_unusable_output_path_is_exit_2_before_any_work(pg: Callable[..., CliResult], outdir: Path,
                                                        monkeypatch: pytest.MonkeyPatch, out: Out, kind: str) -> None:
    if kind in FORMAT_KINDS and out.option == "--csv":
        pytest.skip("any file name is a valid CSV output")
    path = _bad_path(kind, outdir, out)
    before = snapshot(outdir)
    calls = track_work(monkeypatch, out.command)
    assert_error(pg(*out.argv(path)), 2, out.option)
    assert snapshot(outdir) == before, "a refused command changed the output folder"
    assert calls == [], "the output path was checked only after the work"


@pytest.mark.parametrize("out", OUTPUTS, ids=OUT_IDS)
def test_file_appearing_during_the_run_is_not_replaced(pg: Callable[..., CliResult], outdir: Path,
                                                       monkeypatch: pytest.MonkeyPatch, out: Out) -> None:
    """Another program creates the output file while the command computes: it is kept, the command says so."""
    target = outdir / out.name
    module, name = WORK[out.command]

    def make(original: Callable[..., Any]) -> Callable[..., Any]:
        def wrapped(*a: Any, **k: Any) -> Any:
            result = original(*a, **k)
            if not target.exists():
                target.write_bytes(b"written by someone else")
            return result

        return wrapped

    patch_everywhere(monkeypatch, module, name, make)
    assert_error(pg(*out.argv(target)), 2, out.option)
    assert target.read_bytes() == b"written by someone else"
    assert sorted(p.name for p in outdir.iterdir()) == [out.name], "a temporary file was left behind"


SAME_FILE = {
    "view_html_png": ["view", FIG6_URDF, FIG6_YAML, "--html", "{d}/same.png", "--png", "{d}/same.png"],
    "view_spelled_twice": ["view", FIG6_URDF, FIG6_YAML, "--html", "{d}/a.html", "--png", "{d}/sub/../a.html"],
    "simulate_csv_plot": ["simulate", FIG6_URDF, FIG6_SIM, "--csv", "{d}/run.png", "--plot", "{d}/run.png"],
    "simulate_spelled_twice": ["simulate", FIG6_URDF, FIG6_SIM, "--csv", "{d}/./run.png", "--plot", "{d}/run.png",
                               "--overwrite"],
}


@pytest.mark.parametrize("case", sorted(SAME_FILE))
def test_one_file_for_two_options_is_refused_up_front(pg: Callable[..., CliResult], outdir: Path,
                                                      monkeypatch: pytest.MonkeyPatch, case: str) -> None:
    (outdir / "sub").mkdir()
    argv = [a.format(d=outdir) if isinstance(a, str) else a for a in SAME_FILE[case]]
    calls = track_work(monkeypatch, str(argv[0]))
    before = snapshot(outdir)
    line = assert_error(pg(*argv), 2)
    assert any(o in line for o in ("--csv", "--plot", "--html", "--png")), line
    assert snapshot(outdir) == before
    assert calls == []


def _interrupt_while_writing(monkeypatch: pytest.MonkeyPatch, out: Out) -> None:
    """Ctrl-C in the middle of producing the output (after part of it was written where possible)."""
    if out.option in ("--png", "--plot"):
        import matplotlib.figure

        def savefig(self: Any, fname: Any, *a: Any, **k: Any) -> None:
            if hasattr(fname, "write"):
                fname.write(b"\x89PNG half a picture")
            else:
                Path(fname).write_bytes(b"\x89PNG half a picture")
            raise KeyboardInterrupt

        monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    elif out.option == "--csv":
        real = csv.writer

        def writer(f: Any, *a: Any, **k: Any) -> Any:
            w = real(f, *a, **k)

            class Interrupting:
                def writerow(self, row: Any) -> Any:
                    w.writerow(row)
                    raise KeyboardInterrupt

                def writerows(self, rows: Any) -> Any:
                    for row in rows:
                        self.writerow(row)

            return Interrupting()

        monkeypatch.setattr(csv, "writer", writer)
    elif out.option == "--html":
        import powergrasp.scene

        def to_html(self: Any, *a: Any, **k: Any) -> str:
            raise KeyboardInterrupt

        monkeypatch.setattr(powergrasp.scene.Scene, "to_html", to_html)
    else:
        def make(original: Callable[..., Any]) -> Callable[..., Any]:
            def wrapped(*a: Any, **k: Any) -> Any:
                raise KeyboardInterrupt

            return wrapped

        patch_everywhere(monkeypatch, "powergrasp.contact_search", "contacts_document", make)


@pytest.mark.parametrize("out", OUTPUTS, ids=OUT_IDS)
def test_ctrl_c_leaves_no_partial_file(pg: Callable[..., CliResult], outdir: Path, monkeypatch: pytest.MonkeyPatch,
                                       out: Out) -> None:
    _interrupt_while_writing(monkeypatch, out)
    assert_error(pg(*out.argv(outdir / out.name)), 130, "interrupted")
    assert list(outdir.iterdir()) == [], "an interrupted command left a file"


def test_ctrl_c_end_to_end(tmp_path: Path) -> None:
    """SIGINT to a long simulate: exit 130, one line, no CSV (nor temporary file) in the folder."""
    p = subprocess.Popen([sys.executable, "-m", "powergrasp_cli", "simulate", str(FIG6_URDF), str(FIG6_SIM),
                          "--duration", "3000", "--csv", str(tmp_path / "run.csv")], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True, env=cli_env(),
                         preexec_fn=child_setup(4096))
    try:
        time.sleep(6.0)
        assert p.poll() is None, "the run ended before it could be interrupted"
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.communicate()
    assert_error(CliResult(p.returncode, out, err), 130, "interrupted")
    assert list(tmp_path.iterdir()) == []


def test_dollar_signs_in_names_do_not_break_pictures(pg: Callable[..., CliResult], inp: Path, outdir: Path) -> None:
    """Names are free text: matplotlib must not read them as mathtext."""
    names = {"c1": "c$$1", "c2": "$x^2$", "c3": "a_{b}$", "c4": "\\$100"}
    text = FIG6_TEXT
    for old, new in names.items():
        text = edit(text, f"name: {old},", f"name: '{new}',")
    assert_ok(pg("view", FIG6_URDF, write(inp, "d.yaml", text), "--solve", "--uncontrollable", "--png", outdir / "v.png"))
    urdf = write(inp, "d.urdf", FIG6_URDF_TEXT.replace('"joint', '"j$'))
    sim = write(inp, "ds.yaml", FIG6_SIM_TEXT.replace("joint", "j$"))
    assert_ok(pg("simulate", urdf, sim, "--plot", outdir / "s.png"))
    for name in ("v.png", "s.png"):
        assert (outdir / name).read_bytes()[:4] == b"\x89PNG"


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root writes into read-only folders")
@pytest.mark.parametrize("out", OUTPUTS, ids=OUT_IDS)
def test_read_only_folder(pg: Callable[..., CliResult], outdir: Path, out: Out) -> None:
    ro = outdir / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert_error(pg(*out.argv(ro / out.name)), 2, out.option)
    finally:
        ro.chmod(0o700)
    assert list(ro.iterdir()) == []


# ------------------------------------------------------------------ property: mutate any value of a bundled file


BUNDLED = {p.name: p.read_text() for p in sorted(CONTACTS.glob("*.yaml"))}
WITH_CONTROLLER = sorted(n for n, t in BUNDLED.items() if "\ncontroller:" in t)
SENTINEL = "__powergrasp_mutant__"
MUTATIONS = ["huge_int", "huge_int_text", "inf", "-inf", "nan", "1e308", "string", "list", "mapping", "deep",
             "deep_text", "alias", "alias_of_ancestor"]


def hand_of(name: str) -> str:
    if name.startswith("fig1"):
        return str(FIG1_URDF)
    if name.startswith("fig6"):
        return str(FIG6_URDF)
    assert name.startswith("allegro"), name
    return "allegro_right_hand"


def value_paths(node: Any, path: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    yield path
    if isinstance(node, dict):
        for k, v in node.items():
            yield from value_paths(v, path + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from value_paths(v, path + (i,))


def get_at(doc: Any, path: tuple[Any, ...]) -> Any:
    for k in path:
        doc = doc[k]
    return doc


def mutated(text: str, at: int, kind: str, other: int) -> str:
    """The bundled document with the value at one path replaced by a hostile one (YAML text)."""
    doc = yaml.safe_load(text)
    paths = list(value_paths(doc))
    path = paths[1 + at % (len(paths) - 1)] if len(paths) > 1 else ()
    value: Any
    if kind in ("alias", "alias_of_ancestor"):
        containers = [p for p in paths if isinstance(get_at(doc, p), (dict, list)) and p != path]
        if kind == "alias_of_ancestor":  # the node refers to a node that contains it
            containers = [p for p in containers if path[:len(p)] == p] or containers
        value = get_at(doc, containers[other % len(containers)])  # shared: safe_dump writes an anchor and an alias
    else:
        value = {
            "huge_int": 10**400, "huge_int_text": SENTINEL, "inf": float("inf"), "-inf": float("-inf"),
            "nan": float("nan"), "1e308": 1e308, "string": "palm\x1b[2J\nFORGED", "list": [1, [2, "x"], None],
            "mapping": {"link": "palm", "point": [0, 0]}, "deep_text": SENTINEL,
        }.get(kind)
        if kind == "deep":
            value = 1
            for _ in range(200):
                value = [value]
    parent = get_at(doc, path[:-1])
    parent[path[-1]] = value
    out = yaml.safe_dump(doc, sort_keys=False)
    raw = {"huge_int_text": "1" + "0" * 5000, "deep_text": "[" * 3000 + "]" * 3000}.get(kind)
    return out.replace(SENTINEL, raw) if raw else out


PROPERTY = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


def _check_mutant(pg: Callable[..., CliResult], folder: Path, command: str, name: str, at: int, kind: str,
                  other: int) -> None:
    f = folder / "mutant.yaml"
    f.write_text(mutated(BUNDLED[name], at, kind, other), encoding="utf-8")
    r = pg(command, hand_of(name), f, limit=60)
    check_terminal(r)
    assert r.code in (0, 2, 3), f"{name} {kind}: exit {r.code}: {r.err[-1500:]}"
    if r.code in (2, 3):
        assert_error(r, r.code)


@PROPERTY
@given(st.sampled_from(sorted(BUNDLED)), st.integers(0, 10**6), st.sampled_from(MUTATIONS), st.integers(0, 10**6))
def test_mutated_bundled_file_analyze(pg: Callable[..., CliResult], tmp_path: Path, name: str, at: int, kind: str,
                                      other: int) -> None:
    _check_mutant(pg, tmp_path, "analyze", name, at, kind, other)


@PROPERTY
@given(st.sampled_from(sorted(BUNDLED)), st.integers(0, 10**6), st.sampled_from(MUTATIONS), st.integers(0, 10**6))
def test_mutated_bundled_file_optimize(pg: Callable[..., CliResult], tmp_path: Path, name: str, at: int, kind: str,
                                       other: int) -> None:
    _check_mutant(pg, tmp_path, "optimize", name, at, kind, other)


@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.sampled_from(WITH_CONTROLLER), st.integers(0, 10**6), st.sampled_from(MUTATIONS), st.integers(0, 10**6))
def test_mutated_bundled_file_simulate(pg: Callable[..., CliResult], tmp_path: Path, name: str, at: int, kind: str,
                                       other: int) -> None:
    _check_mutant(pg, tmp_path, "simulate", name, at, kind, other)


def test_mutations_produce_what_they_say() -> None:
    """The generator itself: aliases are written as aliases, the raw texts are in place."""
    text = BUNDLED["fig6.yaml"]
    assert "*id" in mutated(text, 3, "alias", 5)
    assert "[[[[" in mutated(text, 3, "deep_text", 0)
    assert "1" + "0" * 5000 in mutated(text, 3, "huge_int_text", 0)
    assert ".inf" in mutated(text, 3, "inf", 0) and ".nan" in mutated(text, 3, "nan", 0)


def test_rich_markup_in_names_is_plain_text(pg: Callable[..., CliResult], inp: Path) -> None:
    """A name that looks like rich markup (``[/bold]``, ``[red]``) prints as itself: no markup error, no styling."""
    text = FIG6_TEXT.replace("name: c1,", 'name: "[/bold]c1[red]",')
    f = write(inp, "markup.yaml", text)
    for args in (["analyze"], ["optimize"]):
        r = pg(args[0], FIG6_URDF, f, *args[1:])
        assert r.code == 0, r.err
        assert "[/bold]c1[red]" in r.out
