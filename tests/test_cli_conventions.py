"""CLI conventions: '-' for stdin/stdout, --json everywhere, -q/-v, tables that fit the terminal, shell completion,
the examples command, a missing optional dependency."""

from __future__ import annotations

import io
import json
import sys

import numpy as np
import pytest

from conftest import FIG1, FIG6, FIG6_SIM, run_cli

from powergrasp import analyze, load_grasp
from powergrasp.resources import example_robot_data_dir


@pytest.fixture
def stdin_from(monkeypatch):
    """Replace standard input by the bytes given (what `cat FILE | powergrasp ... -` gives the process)."""

    def put(data: bytes) -> None:
        stream = io.TextIOWrapper(io.BytesIO(data), encoding="utf-8")
        monkeypatch.setattr(sys, "stdin", stream)

    return put


@pytest.mark.parametrize("command", ["analyze", "optimize"])
def test_dash_reads_the_contacts_file_from_stdin(cli, stdin_from, command):
    want = cli(command, *FIG6, "--json")
    assert want.code == 0, want.err
    stdin_from(FIG6[1].read_bytes())
    got = cli(command, FIG6[0], "-", "--json")
    assert got.code == 0, got.err
    a, b = json.loads(want.out), json.loads(got.out)
    for key in ("g", "h", "q"):
        assert a[key] == b[key]
    if command == "analyze":
        np.testing.assert_allclose(np.array(b["G"], dtype=float), np.array(a["G"], dtype=float), atol=0)
    else:
        np.testing.assert_allclose(b["y"], a["y"], rtol=1e-10, atol=1e-12)


def test_dash_for_simulate_and_view(cli, stdin_from, tmp_path):
    stdin_from(FIG6_SIM.read_bytes())
    r = cli("simulate", FIG6[0], "-", "--json", "--duration", "0.2")
    assert r.code == 0, r.err
    assert json.loads(r.out)["h"] == 4
    stdin_from(FIG6[1].read_bytes())
    png = tmp_path / "v.png"
    r = cli("view", FIG6[0], "-", "--png", png, "--json")
    assert r.code == 0, r.err
    d = json.loads(r.out)
    assert d["written"][0]["path"] == str(png) and d["written"][0]["bytes"] == png.stat().st_size > 0
    assert d["warnings"] == []


@pytest.mark.parametrize(("data", "message"), [
    (b"contacts: [\n", "<stdin>: line"),
    (b"\x00\x01", "<stdin>: is a binary file"),
    (b"\xff\xfe contacts", "<stdin>: is not UTF-8"),
    (b"x" * ((1 << 20) + 10), "<stdin>: is larger than"),
])
def test_bad_stdin_is_one_line_exit_2(cli, stdin_from, data, message):
    stdin_from(data)
    r = cli("analyze", FIG6[0], "-")
    assert r.code == 2 and message in r.err and len(r.err.strip().splitlines()) == 1, r.err


def test_dash_from_a_terminal_is_refused(cli, monkeypatch):
    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    monkeypatch.setattr(sys, "stdin", Tty())
    r = cli("analyze", FIG6[0], "-")
    assert r.code == 2 and "standard input" in r.err and "terminal" in r.err


def test_dash_reads_stdin_in_a_real_pipe():
    import subprocess

    from conftest import ROOT, cli_env

    p = subprocess.run([sys.executable, "-m", "powergrasp_cli", "analyze", str(FIG1[0]), "-", "--json"],
                       input=FIG1[1].read_bytes(), capture_output=True, env=cli_env(), cwd=ROOT, timeout=120)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["h"] == analyze(load_grasp(*FIG1).grasp).h == 1


def _allegro_contacts_args(out: object) -> list[object]:
    return ["contacts", "allegro_right_hand", "--object", "cylinder", "--size", "0.04 0.2",
            "--pose", "0.0511 0 -0.005 -1.57079633 0 0", "--tol", "1e-05",
            "--configuration", FIG6[1].parent / "allegro_power.yaml", "-o", out]


@pytest.fixture
def allegro():
    if example_robot_data_dir() is None:
        pytest.skip("example-robot-data is not installed (pip install 'powergrasp[models]')")


def test_contacts_to_stdout_is_the_file(cli, tmp_path, allegro):
    f = tmp_path / "c.yaml"
    r = cli(*_allegro_contacts_args(f))
    assert r.code == 0, r.err
    r = cli(*_allegro_contacts_args("-"))
    assert r.code == 0, r.err
    assert r.out == f.read_text()  # byte for byte what -o FILE writes, and nothing else on stdout
    assert "standard output" in r.err
    r2 = cli(*_allegro_contacts_args("-"), "--json")
    assert r2.code == 2 and "--json" in r2.err


def test_contacts_json_reports_what_was_written(cli, tmp_path, allegro):
    f = tmp_path / "c.yaml"
    r = cli(*_allegro_contacts_args(f), "--json")
    assert r.code == 0, r.err
    d = json.loads(r.out)
    assert d["written"] == str(f) and isinstance(d["warnings"], list)
    spec_links = [c.link for c in load_grasp("allegro_right_hand", f).spec.contacts]
    assert [c["link"] for c in d["contacts"]] == spec_links and len(spec_links) > 3


def test_examples_json_and_copy(cli, tmp_path):
    r = cli("examples", "--json")
    assert r.code == 0
    names = [e["name"] for e in json.loads(r.out)["examples"]]
    assert {"fig1", "fig6"} <= set(names)
    r = cli("examples", "fig6", "--copy", tmp_path / "new" / "dir", "--json")
    assert r.code == 0, r.err
    d = json.loads(r.out)
    assert sorted(p.split("/")[-1] for p in d["written"]) == ["fig6.yaml", "fig6_simulate.yaml", "fig6_two_fingers.urdf"]
    assert d["commands"][0].startswith("powergrasp analyze ")
    assert cli("examples", "nope").code == 2
    assert cli("examples", "--copy", tmp_path).code == 2
    (tmp_path / "file").write_text("x")
    r = cli("examples", "fig1", "--copy", tmp_path / "file")
    assert r.code == 2 and "not a folder" in r.err


def test_quiet_prints_only_errors(cli, tmp_path):
    assert tuple(cli("analyze", *FIG6, "-q")) == (0, "", "")
    r = cli("optimize", *FIG6, "--quiet", "--json")  # --json is asked for explicitly: still printed
    assert r.code == 0 and json.loads(r.out)["feasible"] and r.err == ""
    r = cli("analyze", FIG6[0], tmp_path / "missing.yaml", "-q")
    assert r.code == 2 and "missing.yaml" in r.err  # errors are never silenced
    r = cli("-q", "models")
    assert r.code == 0 and r.out == ""
    r = cli("analyze", *FIG6, "-q", "-v")
    assert r.code == 2 and "-q/--quiet" in r.err


def test_quiet_silences_warnings(cli, tmp_path):
    f = tmp_path / "w.yaml"
    f.write_text(FIG6[1].read_text().replace("joint1: 0.0", "joint1: 5.0"))  # outside the limits: a warning
    r = cli("analyze", FIG6[0], f)
    assert r.code == 0 and "warning" in r.err and "joint1" in r.err
    assert tuple(cli("analyze", FIG6[0], f, "-q")) == (0, "", "")


@pytest.mark.parametrize("command", [["analyze", *FIG6], ["optimize", *FIG6], ["simulate", FIG6[0], FIG6_SIM]])
def test_verbose_reports_timings_backend_and_tolerances(cli, command):
    plain = cli(*command)
    r = cli(*command, "-v")
    assert r.code == 0, r.err
    assert r.out == plain.out  # the results are the same; the notes go to stderr
    notes = [ln for ln in r.err.splitlines() if ln.startswith("powergrasp: note: ")]
    text = "\n".join(notes)
    assert "load " in text and " s" in text and "total: " in text
    assert "kernel backend: " in text and "tolerances" in text or "rank decisions relative" in text
    assert "rank decisions relative 1e-09" in text


def test_every_command_has_the_conventions(cli):
    from powergrasp_cli.commands import COMMANDS

    missing = []
    for name in COMMANDS:  # the option is `quiet: bool = QUIET, verbose: bool = VERBOSE, json_out: bool = JSON` (_args)
        r = cli(name, "--help")
        assert r.code == 0
        missing += [f"{name} {opt}" for opt in ("--quiet", "--verbose", "--json") if opt not in r.out]
    assert missing == [], f"commands without the shared options: {missing}"


def test_wide_basis_is_summarised_and_full_prints_every_entry(cli, allegro, monkeypatch):
    from powergrasp.linalg import readable_basis

    from powergrasp_cli.common import fmt_vec, out

    power = FIG6[1].parent / "allegro_power.yaml"
    monkeypatch.setattr(out, "_width", 100)
    a = analyze(load_grasp("allegro_right_hand", power).grasp)
    assert a.h >= 10
    r = cli("analyze", "allegro_right_hand", power)
    assert r.code == 0, r.err
    assert "…" not in r.out  # no cell cut short
    assert f"{a.h} modes" in r.out and "--full" in r.out
    assert all(len(line) <= 100 for line in r.out.splitlines())
    for k in range(a.h):
        assert f"e{k + 1} " in r.out
    full = cli("analyze", "allegro_right_hand", power, "--full")
    assert full.code == 0 and "…" not in full.out
    assert all(len(line) <= 100 for line in full.out.splitlines())
    Er = readable_basis(a.E)
    for k in range(a.h):  # every entry of the basis is printed
        for i in range(a.grasp.n):
            assert fmt_vec(Er[3 * i: 3 * i + 3, k], 3) in full.out


def test_summary_shares_are_the_modes_contact_shares(cli, allegro, monkeypatch):
    """The summary's percentages: each contact's part of |e_k|^2 (computed here independently)."""
    from powergrasp.linalg import readable_basis

    from powergrasp_cli.common import out

    power = FIG6[1].parent / "allegro_power.yaml"
    monkeypatch.setattr(out, "_width", 100)
    a = analyze(load_grasp("allegro_right_hand", power).grasp)
    Er = readable_basis(a.E)
    col = Er[:, 0].reshape(-1, 3)
    share = (col ** 2).sum(axis=1) / (col ** 2).sum()
    top = int(np.argmax(share))
    r = cli("analyze", "allegro_right_hand", power)
    row = next(line for line in r.out.splitlines() if line.strip("│ ").startswith("e1 "))
    assert f"{a.grasp.contact_names[top]} {100 * share[top]:.0f}%" in row


def test_narrow_basis_unchanged(cli):
    r = cli("analyze", *FIG6)
    assert "e1" in r.out and "e4" in r.out and "modes" not in r.out  # fig. 6 fits: one column per mode


def test_shell_completion_is_enabled():
    r = run_cli("--help")
    assert "--install-completion" in r.out and "--show-completion" in r.out
    r = run_cli("--show-completion", "bash", timeout=60)
    assert r.code == 0 and "complete" in r.out and "powergrasp" in r.out, r.err


@pytest.mark.parametrize(("module", "argv", "option"), [
    ("matplotlib", ["simulate", FIG6[0], FIG6_SIM, "--plot", "{out}.png"], "--plot"),
    ("matplotlib", ["view", *FIG6, "--png", "{out}.png"], "--png"),
    ("meshcat", ["view", *FIG6, "--html", "{out}.html"], "--html"),
])
def test_missing_optional_dependency_names_the_extra(cli, monkeypatch, tmp_path, module, argv, option):
    """Refused before any work, one line naming the option and the extra (the module hidden as if not installed)."""
    monkeypatch.setitem(sys.modules, module, None)
    args = [str(a).format(out=tmp_path / "out") for a in argv]
    r = cli(*args)
    assert r.code == 2, r.err
    lines = r.err.strip().splitlines()
    assert len(lines) == 1 and option in lines[0] and module in lines[0], r.err
    assert "pip install 'powergrasp[viewer]'" in lines[0]
    assert list(tmp_path.iterdir()) == []
