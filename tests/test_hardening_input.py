"""Hostile and broken input files (issue 9, "Input files"): one YAML reader, one number rule, bounded everything.

Every case is a user's mistake: exit code 2, one stderr line naming the file and the field (or line),
never a traceback, a hang or an unbounded message.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import FIG1, FIG6

from powergrasp.errors import InputError, suggest as errors_suggest
from powergrasp.controller import MAX_STEPS, Controller, LoadEvent, LoadHistory
from powergrasp.scenario import (
    parse_controller,
    parse_history,
    scenario_from_spec,
    scenario_warnings,
)
from powergrasp.spec import MAX_CONTACTS, parse_spec, read_configuration, read_spec, suggest as spec_suggest
from powergrasp.yamlio import MAX_DEPTH, MAX_FILE_BYTES, MAX_NODES, load_yaml, yaml_str

URDF = FIG6[0]
GOOD = FIG6[1].read_text()
ONE = "contacts: [{link: l, point: [0, 0, 0], normal: [1, 0, 0]}]\n"


@pytest.fixture(autouse=True)
def _numpy_backend(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("POWERGRASP_BACKEND", "numpy")


def write(tmp_path: Path, text: str, name: str = "c.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def refused(text: str, source: str = "f.yaml") -> InputError:
    """The InputError ``parse_spec`` raises on ``text`` (fails the test if it accepts it)."""
    with pytest.raises(InputError) as exc:
        parse_spec(text, source)
    assert exc.value.exit_code == 2
    return exc.value


def one_clear_line(r) -> str:
    """The single stderr line of a refused command (exit 2), checked to be short and free of raw controls."""
    assert r.code == 2, (r.code, r.out, r.err)
    lines = r.err.strip("\n").split("\n")
    errors = [ln for ln in lines if ln.startswith("powergrasp: error:")]
    assert len(errors) == 1 and errors[0] == lines[-1], r.err
    assert "\x1b" not in r.err and "\r" not in r.err
    assert len(errors[0]) < 600, errors[0][:200]
    return errors[0]


def bomb(levels: int, width: int = 9, leaf: str = '"lol"') -> str:
    """A billion-laughs chain of anchors: ``&l<levels>`` expands to width**levels leaves."""
    lines = [f"b0: &l0 [{', '.join([leaf] * width)}]"]
    for k in range(1, levels + 1):
        lines.append(f"b{k}: &l{k} [{', '.join([f'*l{k - 1}'] * width)}]")
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------------------------- aliases


def test_alias_bomb_is_refused_quickly_through_the_cli(cli, tmp_path):
    text = bomb(9) + GOOD  # 9**10 leaves: the "billion laughs"
    assert len(text) < 2000
    p = write(tmp_path, text, "bomb.yaml")
    t0 = time.perf_counter()
    r = cli("analyze", URDF, p)
    assert time.perf_counter() - t0 < 2.0
    line = one_clear_line(r)
    assert "bomb.yaml" in line and "alias" in line and f"{MAX_NODES:,}" in line


def bomb_value(levels: int = 5, width: int = 9) -> str:
    """A flow list whose items define and use a chain of anchors: about width**(levels + 1) values expanded."""
    items = [f"&l0 [{', '.join(['lol'] * width)}]"]
    items += [f"&l{k} [{', '.join([f'*l{k - 1}'] * width)}]" for k in range(1, levels + 1)]
    return "[" + ", ".join(items) + "]"


BOMB_SITES = {
    "contacts[0].name": ("name: c1", "name: {}"),
    "contacts[0].link": ("link: f1_proximal", "link: {}"),
    "contacts[0].frame": ("frame: world", "frame: {}"),
    "contacts[0].point": ("point: [0, 0, 1]", "point: {}"),
    "contacts[0].mu": ("name: c1,", "name: c1, mu: {},"),
    "contacts[0].snap": ("name: c1,", "name: c1, snap: {},"),
    "root": ("actuated:", "root: {}\nactuated:"),
    "object.shape": ("shape: box", "shape: {}"),
    "configuration.joint1": ("joint1: 0.0", "joint1: {}"),
    "defaults.stiffness": ("stiffness: 1.0", "stiffness: {}"),
    "history[0].kind": ("load:", "history: [{{kind: {}, time: 0.1, force: [0, 0, 1]}}]\nload:"),
    "controller.method": ("load:", "controller: {{method: {}}}\nload:"),
    "controller.y0": ("load:", "controller: {{y0: {}}}\nload:"),
}


@pytest.mark.parametrize("where", list(BOMB_SITES))
def test_alias_bomb_where_a_value_goes_costs_nothing(where, tmp_path, cli):
    """A bomb below the expansion cap (about 590,000 values) in a field: refused at once, with a short excerpt."""
    old, new = BOMB_SITES[where]
    assert old in GOOD
    doc = GOOD.replace(old, new.format(bomb_value()), 1)
    assert len(doc) < 2000
    t0 = time.perf_counter()
    r = cli("simulate" if where.startswith(("history", "controller")) else "analyze", URDF, write(tmp_path, doc))
    assert time.perf_counter() - t0 < 5.0
    assert f"c.yaml: {where}" in one_clear_line(r)


def test_recursive_alias_is_refused():
    exc = refused("x: &a [1, *a]\n" + ONE)
    assert "alias" in exc.message and exc.field == "x[1]"


def test_deep_nesting_is_refused(cli, tmp_path):
    for text in ("contacts: " + "[" * 5000 + "]" * 5000 + "\n",
                 "contacts: " + "[" * (MAX_DEPTH + 5) + "]" * (MAX_DEPTH + 5) + "\n",
                 "contacts:\n" + "".join("  " * k + "- \n" for k in range(200))):
        line = one_clear_line(cli("analyze", URDF, write(tmp_path, text)))
        assert "nested" in line and str(MAX_DEPTH) in line and "line " in line


def test_deep_nesting_through_aliases_is_refused():
    """Each anchor is shallow, but expanded the document is 40 x 40 levels deep."""
    lines = ["a0: &a0 " + "[" * 40 + "1" + "]" * 40]
    lines += [f"a{k}: &a{k} " + "[" * 40 + f"*a{k - 1}" + "]" * 40 for k in range(1, 40)]
    exc = refused("\n".join(lines) + "\n" + ONE)
    assert "nested" in exc.message and "aliases" in exc.message


def test_merge_keys_may_still_be_overridden():
    text = "base: &b {mu: 0.3, f_max: 5}\ndefaults: {<<: *b, mu: 0.5}\n" + ONE
    with pytest.raises(InputError) as exc:  # 'base' is no key of the file, but the YAML itself is fine
        parse_spec(text)
    assert exc.value.field == "base"
    doc = load_yaml("base: &b {mu: 0.3, f_max: 5}\nd: {<<: *b, mu: 0.5}\n")
    assert doc["d"] == {"mu": 0.5, "f_max": 5}


# ----------------------------------------------------------------------------------------------- duplicate keys


@pytest.mark.parametrize(
    "text,field,lines",
    [
        (GOOD + "contacts:\n  - {link: f1_proximal, point: [0, 0, 1], normal: [1, 0, 0]}\n", "contacts", (7, 15)),
        (GOOD.replace("point: [0, 0, 1], normal: [1, 0, 0]}", "point: [0, 0, 1],\n     normal: [1, 0, 0], point: [9, 9, 9]}", 1),
         "contacts[0].point", (8, 9)),
        (GOOD + "load: {wrench: [0, 0, 1, 0, 0, 0]}\n", "load", (12, 15)),
        (GOOD.replace("  at: [1, 1.5, 1]", "  at: [1, 1.5, 1]\n  force: [0, 0, 2]"), "load.force", (13, 15)),
        (GOOD.replace("joint2: 0.0,", "joint2: 0.0, joint1: 0.3,"), "configuration.joint1", (3, 3)),
        (GOOD + "controller: {zeta: 1}\ncontroller: {zeta: 2}\n", "controller", (15, 16)),
    ],
)
def test_duplicate_keys_name_the_key_and_both_lines(text, field, lines, cli, tmp_path):
    line = one_clear_line(cli("analyze", URDF, write(tmp_path, text)))
    assert f"c.yaml: {field}: key given twice, on lines {lines[0]} and {lines[1]}" in line


# ----------------------------------------------------------------------------------------------- control characters


@pytest.mark.parametrize(
    "fragment",
    [
        '"bad\\nkey\\x1b[31m": 1',  # an unknown key with a newline and an ANSI escape
        '"\\u2028x\\r": 1',
    ],
)
def test_control_characters_in_keys_give_one_line(fragment, cli, tmp_path):
    text = GOOD.replace("{name: c1, link: f1_proximal,", "{name: c1, " + fragment + ", link: f1_proximal,")
    line = one_clear_line(cli("analyze", URDF, write(tmp_path, text)))
    assert "unknown key" in line and ("\\n" in line or "\\u2028" in line)


def test_control_characters_in_names_give_one_line(cli, tmp_path):
    forged = 'name: "c1\\n\\x1b[2Jpowergrasp: error: forged"'
    text = GOOD.replace("name: c2", forged).replace("name: c1", forged)
    line = one_clear_line(cli("analyze", URDF, write(tmp_path, text)))
    assert "duplicate contact name" in line and "\\x1b" in line
    # as a link name (an unknown link)
    text = GOOD.replace("link: f1_proximal", 'link: "f1\\nproximal\\x07"')
    line = one_clear_line(cli("analyze", URDF, write(tmp_path, text)))
    assert "\\n" in line and "\x07" not in line


def test_warnings_are_escaped(cli, tmp_path):
    spec = parse_spec(GOOD.replace("normal: [1, 0, 0]}", "normal: [2, 0, 0]}", 1), "evil\n\x1b[31m.yaml")
    assert spec.warnings and all("\n" not in w and "\x1b" not in w for w in spec.warnings)
    p = write(tmp_path, GOOD.replace("normal: [1, 0, 0]}", "normal: [2, 0, 0]}", 1), "evil\nname.yaml")
    r = cli("analyze", URDF, p)
    assert r.code == 0
    warn = [ln for ln in r.err.splitlines() if "warning" in ln]
    assert len(warn) == 1 and "evil\\nname.yaml" in warn[0] and "not a unit vector" in warn[0]


# ----------------------------------------------------------------------------------------------- numbers


@pytest.mark.parametrize(
    "old,new,field",
    [
        ("point: [0, 0, 1]", "point: [1" + "0" * 400 + ", 0, 1]", "contacts[0].point[0]"),
        ("point: [0, 0, 1]", "point: [-1" + "0" * 400 + ", 0, 1]", "contacts[0].point[0]"),
        ("point: [0, 0, 1]", "point: [1e308, 0, 1]", "contacts[0].point[0]"),
        ("point: [0, 0, 1]", "point: [0, 0, 1e16]", "contacts[0].point[2]"),
        ("point: [0, 0, 1]", "point: [0, 0, 1e400]", "contacts[0].point[2]"),
        ("normal: [1, 0, 0]}", "normal: [1e200, 1e200, 0]}", "contacts[0].normal[0]"),
        ("f_max: 10.0", "f_max: 1" + "0" * 400, "defaults.f_max"),
        ("joint1: 0.0", "joint1: 1" + "0" * 400, "configuration.joint1"),
        ("at: [1, 1.5, 1]", "at: [1, 1.5, 1e300]", "load.at[2]"),
        ("mu: 0.7", "mu: .nan", "defaults.mu"),
    ],
)
def test_unusable_numbers_are_refused_naming_the_field(old, new, field, cli, tmp_path):
    assert old in GOOD
    line = one_clear_line(cli("analyze", URDF, write(tmp_path, GOOD.replace(old, new, 1))))
    assert f"c.yaml: {field}: must be" in line
    assert "0" * 80 not in line  # a huge integer is quoted by its size, not its digits


def test_integer_beyond_pythons_digit_limit_names_its_line(cli, tmp_path):
    text = GOOD.replace("point: [0, 0, 1]", "point: [1" + "0" * 6000 + ", 0, 1]", 1)
    line = one_clear_line(cli("analyze", URDF, write(tmp_path, text)))
    assert "line 8" in line and "integer" in line and "0" * 80 not in line


@pytest.mark.parametrize("section", ["controller: {zeta: 1%s}", "history: [{kind: step, time: 1%s, force: [0, 0, 1]}]"])
def test_huge_integers_in_the_scenario_are_refused(section, tmp_path):
    spec = parse_spec(ONE + section % ("0" * 400) + "\n", "s.yaml")
    with pytest.raises(InputError) as exc:
        scenario_from_spec(spec)
    assert exc.value.field in ("controller.zeta", "history[0].time") and "magnitude" in exc.value.message


def test_large_normal_is_normalised_exactly():
    spec = parse_spec(ONE.replace("normal: [1, 0, 0]", "normal: [1e10, 1e10, 0]"))
    np.testing.assert_allclose(spec.contacts[0].normal, [math.sqrt(0.5), math.sqrt(0.5), 0], rtol=0, atol=1e-15)
    assert any("not a unit vector" in w for w in spec.warnings)
    spec = parse_spec(ONE.replace("normal: [1, 0, 0]", "normal: [1e15, -1e15, 1e15]"))
    np.testing.assert_allclose(spec.contacts[0].normal, np.array([1, -1, 1]) / math.sqrt(3), rtol=0, atol=1e-15)
    spec = parse_spec(ONE.replace("normal: [1, 0, 0]", "normal: [3e-9, 4e-9, 0]"))
    np.testing.assert_allclose(spec.contacts[0].normal, [0.6, 0.8, 0], rtol=0, atol=1e-15)
    assert refused(ONE.replace("normal: [1, 0, 0]", "normal: [1e-300, 0, 0]")).field == "contacts[0].normal"


def test_yaml_12_floats_are_numbers_everywhere():
    """One reader: 1e1 is ten in defaults:, in controller: and in history: alike."""
    text = ONE.replace("point: [0, 0, 0]", "point: [1e0, .5, +1.5e-3]") + (
        "defaults: {f_max: 1e1, mu: 5E-1}\n"
        "controller: {zeta: 2e1, dt: 1e-2, duration: 2.5e-1, weights: {friction: 2e0}}\n"
        "history: [{kind: ramp, start: 1e-1, end: 2e-1, force: [0, 0, 1e1]}]\n"
    )
    spec = parse_spec(text)
    c = spec.contacts[0]
    assert c.f_max == 10.0 and c.mu == 0.5 and c.point == (1.0, 0.5, 0.0015)
    hist, ctrl = scenario_from_spec(spec)
    assert ctrl.zeta == 20.0 and ctrl.dt == 0.01 and ctrl.duration == 0.25 and ctrl.steps == 25
    assert ctrl.weights.friction == 2.0
    assert hist.events[0].start == 0.1 and hist.events[0].end == 0.2
    np.testing.assert_allclose(hist.wrench(1.0)[:3], [0, 0, 10])
    # a quoted number is a string, in every section alike
    for bad in ('defaults: {f_max: "1e1"}\n', 'controller: {zeta: "2e1"}\n'):
        with pytest.raises(InputError) as exc:
            scenario_from_spec(parse_spec(ONE + bad))
        assert "must be a number" in exc.value.message


def test_controller_zeta_2e1_through_the_cli(cli, tmp_path):
    p = write(tmp_path, GOOD + "controller: {zeta: 2e1, dt: 1e-2, duration: 1e-1}\n")
    r = cli("simulate", URDF, p, "--json")
    assert r.code == 0, r.err
    assert '"zeta": 20.0' in r.out


def test_scenario_sections_share_the_readers_messages():
    spec = parse_spec(ONE + "controller: {methd: newton}\nhistory: [{kind: stpe, time: 1, force: [0, 0, 1]}]\n", "s.yaml")
    with pytest.raises(InputError) as exc:
        parse_controller(spec.raw["controller"], "s.yaml")
    assert exc.value.field == "controller.methd" and "did you mean 'method'" in (exc.value.hint or "")
    with pytest.raises(InputError) as exc:
        parse_history(spec.raw["history"], "s.yaml")
    assert exc.value.field == "history[0].kind" and "did you mean 'step'" in (exc.value.hint or "")
    assert spec_suggest is errors_suggest


# ----------------------------------------------------------------------------------------------- time steps


def test_step_count_cap_refuses_a_huge_run_at_once(cli, tmp_path):
    p = write(tmp_path, GOOD + "controller: {dt: 1e-9, duration: 1000}\n")
    t0 = time.perf_counter()
    line = one_clear_line(cli("simulate", URDF, p))
    assert time.perf_counter() - t0 < 10
    assert "c.yaml: controller.dt:" in line and "1,000,000,000,000 time steps" in line and f"{MAX_STEPS:,}" in line
    assert "--max-steps" in line


def test_step_count_cap_and_its_override(cli, tmp_path):
    p = write(tmp_path, GOOD + "controller: {dt: 0.01, duration: 0.2}\n")
    line = one_clear_line(cli("simulate", URDF, p, "--max-steps", "10"))
    assert "controller.dt" in line and "20 time steps" in line and "cap of 10" in line
    r = cli("simulate", URDF, p, "--max-steps", "20", "--json")
    assert r.code == 0, r.err
    line = one_clear_line(cli("simulate", URDF, p, "--max-steps", "20", "--dt", "0.001"))
    assert "--dt:" in line and "200 time steps" in line
    line = one_clear_line(cli("simulate", URDF, p, "--max-steps", "20", "--duration", "5"))
    assert "--duration:" in line and "500 time steps" in line
    assert "--max-steps" in one_clear_line(cli("simulate", URDF, p, "--max-steps", "0"))
    # view --simulate runs the same simulation, under the same cap
    line = one_clear_line(cli("view", URDF, p, "--simulate", "--html", tmp_path / "v.html", "--max-steps", "10"))
    assert "controller.dt" in line and not (tmp_path / "v.html").exists()


def test_step_count_cap_in_the_library():
    with pytest.raises(InputError) as exc:
        Controller(dt=1e-9, duration=1000.0)
    assert exc.value.field == "controller.dt"
    with pytest.raises(InputError):
        Controller(dt=1e-300, duration=1e300)  # the ratio overflows: still a clear refusal
    assert Controller(dt=1e-3, duration=10.0, max_steps=10_000).steps == 10_000
    with pytest.raises(InputError) as exc:
        parse_controller({"dt": 1e-3, "duration": 10.0}, "f.yaml", max_steps=9_999)
    assert exc.value.file == "f.yaml" and exc.value.field == "controller.dt"
    assert parse_controller({"dt": 1e-3, "duration": 10.0}, "f.yaml", max_steps=10_000).steps == 10_000
    with pytest.raises(InputError) as exc:
        Controller(zeta=math.inf)
    assert exc.value.field == "controller.zeta"


def test_events_after_the_duration_are_warned(cli, tmp_path):
    ctrl = Controller(dt=0.01, duration=0.5)
    w = np.zeros(6)
    hist = LoadHistory(events=(LoadEvent("step", w, start=0.2), LoadEvent("ramp", w, start=0.7, end=1.0),
                               LoadEvent("step", w, start=0.5)))
    msgs = scenario_warnings(hist, ctrl, "f.yaml")
    assert len(msgs) == 1 and msgs[0].startswith("f.yaml: history[1].start:") and "never acts" in msgs[0]
    p = write(tmp_path, GOOD + "controller: {dt: 0.01, duration: 0.2}\n"
              "history: [{kind: step, time: 0.1, force: [0, 0, 0.1]}, {kind: step, time: 2, force: [0, 0, 0.1]}]\n")
    r = cli("simulate", URDF, p)
    assert r.code == 0, r.err
    warn = [ln for ln in r.err.splitlines() if "warning" in ln]
    assert len(warn) == 1 and "history[1].time" in warn[0] and "t = 2 s" in warn[0]
    r = cli("simulate", URDF, p, "--duration", "3")  # the event acts now
    assert r.code == 0 and "warning" not in r.err


def test_too_many_events_and_contacts_are_refused():
    events = ", ".join(["{kind: step, time: 0, force: [0, 0, 1]}"] * 1001)
    with pytest.raises(InputError) as exc:
        scenario_from_spec(parse_spec(ONE + f"history: [{events}]\n"))
    assert exc.value.field == "history"
    many = "contacts:\n" + "".join(f"  - {{link: l, point: [{i}, 0, 0], normal: [1, 0, 0]}}\n" for i in range(MAX_CONTACTS + 1))
    assert refused(many).field == "contacts"


# ----------------------------------------------------------------------------------------------- the file itself


def test_file_size_cap(cli, tmp_path):
    p = tmp_path / "big.yaml"
    p.write_text(GOOD + "#" * MAX_FILE_BYTES)
    line = one_clear_line(cli("analyze", URDF, p))
    assert "big.yaml" in line and f"{MAX_FILE_BYTES:,} bytes" in line


@pytest.mark.parametrize(
    "data,words",
    [
        (b"contacts: [\x00\x01\x02]\n", "binary"),
        (("# caf\xe9\n" + GOOD).encode("latin-1"), "not UTF-8 text (byte 0xe9 on line 1)"),
        (GOOD.replace("name: c2", "name: c\x012").encode(), "line 9, column 13: YAML syntax error: unacceptable character #x01"),
        (b"contacts: [\n  - {link: a", "YAML syntax error"),
        (b"\x89PNG\r\n\x1a\n", "not UTF-8"),
    ],
)
def test_unreadable_files(data, words, cli, tmp_path):
    p = tmp_path / "c.yaml"
    p.write_bytes(data)
    line = one_clear_line(cli("analyze", URDF, p))
    assert words in line
    with pytest.raises(InputError):
        read_spec(p)


def test_syntax_error_keeps_line_and_column(tmp_path):
    exc = refused("contacts: [\n  - {link: a")
    assert exc.field and exc.field.startswith("line ") and ", column " in exc.field
    assert exc.message.startswith("YAML syntax error: ")


def test_configuration_files_use_the_same_reader(cli, tmp_path):
    p = write(tmp_path, "joint1: 0.1\njoint2: 2e-1\n", "q.yaml")
    assert read_configuration(p) == {"joint1": 0.1, "joint2": 0.2}
    p = write(tmp_path, "joint1: 0.1\njoint1: 0.2\n", "q.yaml")
    with pytest.raises(InputError) as exc:
        read_configuration(p)
    assert exc.value.field == "joint1" and "lines 1 and 2" in exc.value.message
    p = write(tmp_path, "configuration: {joint1: 1" + "0" * 400 + "}\n", "q.yaml")
    out = tmp_path / "out.yaml"
    line = one_clear_line(cli("contacts", URDF, "--object", "sphere", "--size", "1", "--configuration", p, "-o", out))
    assert "configuration.joint1" in line and not out.exists()


def test_bundled_files_still_read(cli):
    for path in (FIG1[1], FIG6[1]):
        spec = read_spec(path)
        scenario_from_spec(spec)


HOSTILE_NAMES = ["palm", "1e3", "2E-1", ".5e3", "yes", "null", "a: b", "#x", "x\ny", "\x1b[31mred", "c$$1", "'", 'q"\\',
                 "a\u2028b", "  lead", "", "[x]", "café"]


@pytest.mark.parametrize("name", HOSTILE_NAMES)
def test_yaml_str_reads_back_the_same_string(name):
    text = yaml_str(name)
    assert "\n" not in text and load_yaml(f"k: {text}\n") == {"k": name} and load_yaml(f"{text}: 1\n") == {name: 1}


def test_written_contacts_files_read_back_their_names():
    """`powergrasp contacts` writes link and joint names so that the reader (YAML 1.2 floats) reads them back."""
    from powergrasp.contact_search import FoundContact, Primitive, contacts_document

    names = ["1e3", "x\ny", "yes", "c$$1"]
    found = [FoundContact(n, np.array([0.0, 0.0, float(i)]), np.array([1.0, 0.0, 0.0]), 0.0) for i, n in enumerate(names)]
    text = contacts_document(found, Primitive("sphere", (1.0,), np.eye(4)), {"2e1": 0.5, "j\x1b": 0.1}, root="1e3")
    spec = parse_spec(text)
    assert [c.link for c in spec.contacts] == names and [c.name for c in spec.contacts] == names
    assert dict(spec.configuration) == {"2e1": 0.5, "j\x1b": 0.1} and spec.root == "1e3"
