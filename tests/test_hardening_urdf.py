"""Hostile and malformed URDFs (issue 9): mimic chains and cycles, zero or non-finite numbers, inverted
limits, urdfdom's reasons on one line, DTDs, encodings, huge files and deep trees.

Each case through the library and through the CLI (``powergrasp analyze URDF CONTACTS``: exit code and one
stderr line naming the file and the joint or link).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

from powergrasp.errors import InputError
from powergrasp.hand import MIMIC_TOL, Hand, one_line_cpp
from powergrasp.loading import build_grasp
from powergrasp.models import describe_model
from powergrasp.spec import parse_spec
from powergrasp.urdf_xml import MAX_URDF_BYTES, MAX_URDF_JOINTS, parse_urdf_xml

from conftest import DATA, ROOT, run_cli

LIMIT = '<limit lower="-3" upper="3" effort="1" velocity="1"/>'
CONTACT_B = "contacts:\n  - {link: b, point: [0, 0, 0], normal: [1, 0, 0]}\n"


def robot(*parts: str, name: str = "x") -> str:
    return f'<?xml version="1.0"?>\n<robot name="{name}">\n' + "\n".join(parts) + "\n</robot>\n"


def link(name: str) -> str:
    return f'<link name="{name}"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>'


def joint(name: str, parent: str, child: str, kind: str = "revolute", axis: str = "0 0 1", extra: str = "",
          limit: str = LIMIT, origin: str = '<origin xyz="0 0 1" rpy="0.1 0.2 0.3"/>') -> str:
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>{origin}'
            f'<axis xyz="{axis}"/>{limit}{extra}</joint>')


def mimic(leader: str, mult: float = 1.0, off: float = 0.0) -> str:
    return f'<mimic joint="{leader}" multiplier="{mult!r}" offset="{off!r}"/>'


def two_links(**kw: str) -> str:
    """A root link a and a link b moved by joint j."""
    return robot(link("a"), link("b"), joint("j", "a", "b", **kw))


def write(tmp_path: Path, text: str | bytes, name: str = "hand.urdf") -> Path:
    p = tmp_path / name
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text, encoding="utf-8")
    return p


def refused(tmp_path: Path, text: str | bytes) -> InputError:
    """The InputError the library raises for this URDF."""
    with pytest.raises(InputError) as e:
        Hand.from_urdf(write(tmp_path, text))
    return e.value


def analyze_cli(cli, tmp_path: Path, text: str | bytes, contacts: str = CONTACT_B):
    u = write(tmp_path, text)
    y = tmp_path / "c.yaml"
    y.write_text(contacts)
    return cli("analyze", u, y)


def assert_one_line_exit2(r, *words: str) -> None:
    assert r.code == 2, r.err
    lines = r.err.strip().splitlines()
    assert len(lines) == 1, r.err
    assert "hand.urdf" in lines[0], r.err
    for w in words:
        assert w in lines[0], (w, r.err)


# --------------------------------------------------------------------------------------------------
# <mimic>: chains resolved fully, self-mimic and cycles refused


def chain_urdf(leader_at_top: bool, reverse_file: bool) -> tuple[str, dict[str, tuple[str, float, float]]]:
    """Serial chain l0 - j1 - l1 - j2 - l2 - j3 - l3 with two followers in a chain: c -> b -> a.

    Unaligned axes and rotated origins, so that every column of the Jacobian differs.
    """
    names = ["j1", "j2", "j3"] if leader_at_top else ["j3", "j2", "j1"]
    a, b, c = names  # a leads, b follows a, c follows b
    tags = {a: "", b: mimic(a, 2.0, 0.1), c: mimic(b, -0.5, 0.3)}
    axes = {"j1": "0 1 0", "j2": "1 0 0", "j3": "0.3 0 1"}
    joints = [
        joint(j, f"l{i}", f"l{i + 1}", axis=axes[j], extra=tags[j], limit='<limit lower="-9" upper="9" effort="1" velocity="1"/>')
        for i, j in enumerate(["j1", "j2", "j3"])
    ]
    if reverse_file:
        joints = joints[::-1]
    return robot(*[link(f"l{i}") for i in range(4)], *joints), {b: (a, 2.0, 0.1), c: (a, -1.0, 0.25)}


CHAIN_CONTACTS = """contacts:
  - {name: c1, link: l1, point: [0.1, 0.2, 0.3], normal: [1, 0, 0]}
  - {name: c2, link: l2, point: [-0.2, 0.1, 0.4], normal: [0, 1, 0]}
  - {name: c3, link: l3, point: [0.3, -0.1, 0.2], normal: [0, 0, 1]}
"""


def world_points(hand: Hand, q: np.ndarray) -> np.ndarray:
    spec = parse_spec(CHAIN_CONTACTS, "c.yaml")
    out = []
    for c in spec.contacts:
        R, p = hand.link_placement(q, c.link)
        out.append(R @ np.asarray(c.point) + p)
    return np.concatenate(out)


@pytest.mark.parametrize("leader_at_top", [True, False], ids=["leader_top", "leader_bottom"])
@pytest.mark.parametrize("reverse_file", [False, True], ids=["file_order", "followers_first_in_file"])
def test_chained_mimic_D_is_the_derivative_of_forward_kinematics(tmp_path, leader_at_top, reverse_file):
    text, expect = chain_urdf(leader_at_top, reverse_file)
    hand = Hand.from_urdf(write(tmp_path, text))
    assert set(hand.mimic) == set(expect)
    for follower, (lead, m, o) in expect.items():
        assert hand.mimic[follower][0] == lead and hand.mimic[follower][1:] == pytest.approx((m, o)), follower
    leader = next(iter(expect.values()))[0]
    theta = 0.4
    lg = build_grasp(hand, parse_spec(f"configuration: {{{leader}: {theta}}}\n" + CHAIN_CONTACTS, "c.yaml"))
    assert lg.grasp.joint_names == (leader,)
    # positions: the follower of the follower gets -1 * leader + 0.25, whatever the order in the file
    pos = hand.positions(lg.q)
    for follower, (_lead, m, o) in expect.items():
        assert pos[follower] == pytest.approx(m * theta + o, abs=1e-12), follower
    # D = d(contact points)/d(leader), by central differences of Pinocchio's forward kinematics
    h = 1e-6
    qp, _ = hand.configuration({leader: theta + h})
    qm, _ = hand.configuration({leader: theta - h})
    fd = (world_points(hand, qp) - world_points(hand, qm)) / (2 * h)
    np.testing.assert_allclose(lg.grasp.D[:, 0], fd, atol=1e-7)
    assert np.linalg.norm(fd) > 0.1


def test_chained_mimic_through_the_cli(cli, tmp_path):
    text, _ = chain_urdf(True, True)
    r = analyze_cli(cli, tmp_path, text, "configuration: {j1: 0.4}\n" + CHAIN_CONTACTS)
    assert r.code == 0, r.err
    assert "warning" not in r.err


@pytest.mark.parametrize(
    "tags, bad",
    [
        ({"j1": mimic("j1")}, "mimics itself"),
        ({"j1": mimic("j2"), "j2": mimic("j1")}, "cycle"),
        ({"j1": mimic("j2"), "j2": mimic("j3"), "j3": mimic("j1")}, "cycle"),
        ({"j1": mimic("j2"), "j2": mimic("j3", 2.0), "j3": mimic("j2")}, "cycle"),  # j1 follows into a cycle
    ],
    ids=["self", "two_cycle", "three_cycle", "into_cycle"],
)
def test_mimic_self_and_cycles_are_refused(cli, tmp_path, tags, bad):
    joints = [joint(j, f"l{i}", f"l{i + 1}", extra=tags.get(j, "")) for i, j in enumerate(["j1", "j2", "j3"])]
    text = robot(*[link(f"l{i}") for i in range(4)], *joints)
    e = refused(tmp_path, text)
    assert bad in e.message and e.field is not None and e.field.startswith("joint j") and e.file is not None
    assert "hand.urdf" in e.file
    r = analyze_cli(cli, tmp_path, text, "contacts:\n  - {link: l3, point: [0, 0, 0], normal: [1, 0, 0]}\n")
    assert_one_line_exit2(r, bad, "joint j")


def test_mimic_of_an_unknown_joint_warns(cli, tmp_path):
    text = robot(link("a"), link("b"), link("c"), joint("finger_1", "a", "b"),
                 joint("finger_2", "a", "c", extra=mimic("finger1")))
    hand = Hand.from_urdf(write(tmp_path, text))
    assert hand.mimic == {}
    assert any("finger_2" in w and "finger1" in w and "moves on its own" in w and "finger_1" in w for w in hand.warnings)
    r = analyze_cli(cli, tmp_path, text)
    assert r.code == 0 and "warning" in r.err and "finger_2" in r.err


def test_mimic_consistency_message_shows_the_difference_and_the_tolerance(tmp_path):
    text, _ = chain_urdf(True, False)
    hand = Hand.from_urdf(write(tmp_path, text))
    want = -0.5 * (2.0 * 0.4 + 0.1) + 0.3  # j3 = -1 * j1 + 0.25 = -0.15
    # within the tolerance: silent
    _, w = hand.configuration({"j1": 0.4, "j3": want + 0.1 * MIMIC_TOL})
    assert not w
    # a difference hidden by 6 digits must be visible, with the tolerance
    _, w = hand.configuration({"j1": 0.4, "j3": want + 1e-7})
    assert len(w) == 1, w
    msg = w[0]
    assert "configuration.j3" in msg and "j3 -> j2 -> j1" in msg and "tolerance" in msg
    assert f"{want + 1e-7:.12g}" in msg and f"{want:.12g}" in msg and "1e-07" in msg
    assert f"{want + 1e-7:.12g}" != f"{want:.12g}"


# --------------------------------------------------------------------------------------------------
# Axes and numbers


@pytest.mark.parametrize(
    "kw, words",
    [
        ({"axis": "0 0 0"}, ("joint j", "axis", "zero")),
        ({"axis": "0 0 0", "kind": "prismatic"}, ("joint j", "axis", "zero")),
        ({"axis": "0 0 0", "kind": "continuous", "limit": ""}, ("joint j", "axis", "zero")),
        ({"axis": "1e-200 0 0"}, ("joint j", "axis", "small")),
        ({"axis": "1e200 1e200 0"}, ("joint j", "axis", "large")),
        ({"axis": "0 nan 1"}, ("joint j", "axis xyz", "finite")),
        ({"axis": "0 0 inf"}, ("joint j", "axis xyz", "finite")),
        ({"origin": '<origin xyz="0 0 inf"/>'}, ("joint j", "origin xyz", "finite")),
        ({"origin": '<origin rpy="nan 0 0"/>'}, ("joint j", "origin rpy", "finite")),
        ({"limit": '<limit lower="-inf" upper="1" effort="1" velocity="1"/>'}, ("joint j", "limit lower", "finite")),
        ({"limit": '<limit lower="-1" upper="nan" effort="1" velocity="1"/>'}, ("joint j", "limit upper", "finite")),
        ({"limit": '<limit lower="-1" upper="1" effort="inf" velocity="1"/>'}, ("joint j", "limit effort", "finite")),
        ({"extra": '<mimic joint="j" multiplier="nan"/>'}, ("joint j", "mimic multiplier", "finite")),
        ({"axis": "0 0 x"}, ("joint j", "axis xyz", "does not parse")),
        ({"axis": "0 1"}, ("joint j", "axis xyz", "2 numbers")),
    ],
    ids=["zero", "zero_prismatic", "zero_continuous", "tiny", "huge", "nan_axis", "inf_axis", "inf_origin",
         "nan_rpy", "inf_lower", "nan_upper", "inf_effort", "nan_multiplier", "text_axis", "short_axis"],
)
def test_bad_axis_and_numbers_are_refused(cli, tmp_path, kw, words):
    text = two_links(**kw)
    e = refused(tmp_path, text)
    assert all(w in e.one_line() for w in words), e.one_line()
    assert_one_line_exit2(analyze_cli(cli, tmp_path, text), *words)


def test_zero_axis_on_a_fixed_joint_is_fine(tmp_path):
    hand = Hand.from_urdf(write(tmp_path, two_links(kind="fixed", axis="0 0 0", limit="")))
    assert hand.joints == ()


def test_non_finite_geometry_is_refused(cli, tmp_path):
    text = robot('<link name="a"><collision><geometry><box size="1 inf 1"/></geometry></collision></link>', link("b"),
                 joint("j", "a", "b"))
    e = refused(tmp_path, text)
    assert e.field == "link a" and "collision box size" in e.message and "finite" in e.message
    assert_one_line_exit2(analyze_cli(cli, tmp_path, text), "link a", "box size", "finite")


def test_inverted_limits_warn(cli, tmp_path):
    text = two_links(limit='<limit lower="1" upper="-1" effort="1" velocity="1"/>')
    hand = Hand.from_urdf(write(tmp_path, text))
    assert any("joint j" in w and "inverted" in w for w in hand.warnings), hand.warnings
    lg = build_grasp(hand, parse_spec(CONTACT_B, "c.yaml"))
    assert any("joint j" in w and "inverted" in w for w in lg.warnings)
    r = analyze_cli(cli, tmp_path, text)
    assert r.code == 0
    lines = [ln for ln in r.err.splitlines() if "inverted" in ln]
    assert len(lines) == 1 and "joint j" in lines[0] and "hand.urdf" in lines[0]


def test_continuous_joint_with_an_unaligned_axis_is_continuous(tmp_path):
    """Pinocchio makes it a RevoluteUnboundedUnaligned joint (cos, sin), which must not be read as revolute."""
    text = two_links(kind="continuous", axis="0 0 -1", limit="", origin="")
    hand = Hand.from_urdf(write(tmp_path, text))
    assert hand.joint("j").kind == "continuous"
    q, w = hand.configuration({"j": 0.3})
    assert not w
    assert hand.positions(q)["j"] == pytest.approx(0.3)
    R, _ = hand.link_placement(q, "b")
    c, s = np.cos(-0.3), np.sin(-0.3)
    np.testing.assert_allclose(R, [[c, -s, 0], [s, c, 0], [0, 0, 1]], atol=1e-12)


# --------------------------------------------------------------------------------------------------
# Malformed URDFs: one line that carries the reason


MALFORMED = {
    "unclosed_tag": ('<robot name="x"><link name="a"></robot>', ("XML error", "mismatched tag", "line 1")),
    "missing_parent_link": (robot(link("a"), link("b"), joint("j", "zz", "b")), ("joint j", "parent link 'zz'")),
    "two_roots": (robot(link("a"), link("b"), link("c"), joint("j", "a", "b")), ("two root links", "'a'", "'c'")),
    "duplicate_links": (robot(link("a"), link("a"), link("b"), joint("j", "a", "b")), ("link 'a'", "twice")),
    "duplicate_joints": (robot(link("a"), link("b"), link("c"), joint("j", "a", "b"), joint("j", "a", "c")),
                         ("joint 'j'", "twice")),
    "unknown_type": (two_links(kind="hinge"), ("joint j", "'hinge'", "not a URDF joint type")),
    "two_parents": (robot(link("a"), link("b"), link("c"), joint("j1", "a", "c"), joint("j2", "b", "c"),
                          joint("j3", "a", "b")), ("link 'c'", "child of two joints")),
    "cycle": (robot(link("r"), link("a"), link("b"), joint("j0", "r", "a"), joint("j1", "a", "b"), joint("j2", "b", "a")),
              ("child of two joints",)),
    "pure_cycle": (robot(link("a"), link("b"), joint("j1", "a", "b"), joint("j2", "b", "a")), ("cycle",)),
    "own_parent": (robot(link("a"), joint("j", "a", "a")), ("its own parent",)),
    "no_links": (robot(), ("no <link>",)),
    "not_robot": ("<robat/>", ("<robat>",)),
    # passes powergrasp's checks, refused by urdfdom: its reason is captured from its console output
    "revolute_without_limit": (two_links(limit=""), ("does not specify limits",)),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_urdf_one_line_with_the_reason(cli, tmp_path, case):
    text, words = MALFORMED[case]
    e = refused(tmp_path, text)
    line = e.one_line()
    assert "\n" not in line and "does not contain a valid URDF model" not in line
    assert "From file" not in line and "at line" not in line, line
    for w in words:
        assert w in line, (w, line)
    assert_one_line_exit2(analyze_cli(cli, tmp_path, text), *words)


def test_cpp_message_collapsed_to_one_line():
    pin = pytest.importorskip("pinocchio")
    text, _ = chain_urdf(True, False)
    with pytest.raises(Exception) as e:  # Pinocchio's own mimic support refuses a follower of a follower
        pin.buildModelFromXML(text, mimic=True)
    raw = str(e.value)
    assert "\n" in raw and "From file" in raw
    line = one_line_cpp(raw)
    assert "\n" not in line and "From file" not in line and "in function" not in line
    assert "wrong argument size" in line
    console = "Error:   Joint [j] has no known type [hinge]\n         at line 566 in /x/joint.cpp\n"
    assert one_line_cpp(console) == "Joint [j] has no known type [hinge]"


# --------------------------------------------------------------------------------------------------
# Hostile files: entities, encodings, size, depth


BOMB = (
    '<?xml version="1.0"?>\n<!DOCTYPE robot [\n <!ENTITY a "aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa">\n'
    + "".join(f' <!ENTITY {chr(98 + i)} "{("&" + chr(97 + i) + ";") * 10}">\n' for i in range(9))
    + ']>\n<robot name="&j;"><link name="a"/></robot>\n'
)


def test_xml_entity_bomb_is_refused_quickly(cli, tmp_path):
    t0 = time.perf_counter()
    e = refused(tmp_path, BOMB)
    assert "DOCTYPE" in e.message and time.perf_counter() - t0 < 2
    assert_one_line_exit2(analyze_cli(cli, tmp_path, BOMB), "DOCTYPE")


def test_external_entity_is_refused(tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("top secret")
    text = (f'<?xml version="1.0"?><!DOCTYPE r [<!ENTITY s SYSTEM "file://{secret}">]>'
            '<robot name="x"><link name="&s;"/></robot>')
    e = refused(tmp_path, text)
    assert "DOCTYPE" in e.message and "secret" not in e.message.replace("secret.txt", "")


def test_not_utf8_is_refused(cli, tmp_path):
    data = two_links().replace('name="b"', 'name="b\xe9"').encode("latin-1")
    e = refused(tmp_path, data)
    assert "UTF-8" in e.message and "line" in e.message
    assert_one_line_exit2(analyze_cli(cli, tmp_path, data), "UTF-8")


@pytest.mark.parametrize("decl", ['encoding="utf-16"', 'encoding="latin-1"', 'encoding="bogus"'])
def test_encoding_declaration_is_not_followed(tmp_path, decl):
    """The file is read as UTF-8 (as urdfdom does), whatever its XML declaration says."""
    text = two_links().replace('<?xml version="1.0"?>', f'<?xml version="1.0" {decl}?>').replace('"b"', '"bé"')
    hand = Hand.from_urdf(write(tmp_path, text))
    assert "bé" in hand.links


def test_bom_is_fine(tmp_path):
    hand = Hand.from_urdf(write(tmp_path, b"\xef\xbb\xbf" + two_links().encode()))
    assert "b" in hand.links


def test_binary_garbage_is_refused(cli, tmp_path):
    data = bytes(range(256)) * 4
    e = refused(tmp_path, data)
    assert "UTF-8" in e.message or "XML" in e.message
    assert analyze_cli(cli, tmp_path, data).code == 2


def test_huge_file_is_refused(cli, tmp_path):
    p = tmp_path / "hand.urdf"
    with p.open("wb") as fh:
        fh.write(two_links().encode())
        fh.seek(MAX_URDF_BYTES + 10)
        fh.write(b" ")
    e = refused(tmp_path, p.read_bytes())
    assert "larger than" in e.message
    y = tmp_path / "c.yaml"
    y.write_text(CONTACT_B)
    r = cli("analyze", p, y)
    assert r.code == 2 and "larger than" in r.err and len(r.err.strip().splitlines()) == 1


def chain(n: int) -> str:
    return robot(*[f'<link name="l{i}"/>' for i in range(n + 1)],
                 *[joint(f"j{i}", f"l{i}", f"l{i + 1}", origin='<origin xyz="0 0 0.01"/>') for i in range(n)])


def test_too_many_joints_is_refused_before_pinocchio(tmp_path):
    """A chain a few thousand joints deep makes Pinocchio's URDF reader crash (stack overflow): refused first.

    Run in a subprocess: if the refusal were missing, the crash must not take the test session down.
    """
    u = write(tmp_path, chain(MAX_URDF_JOINTS * 5))
    y = tmp_path / "c.yaml"
    y.write_text("contacts:\n  - {link: l1, point: [0, 0, 0], normal: [1, 0, 0]}\n")
    p = run_cli("analyze", u, y, timeout=300)
    assert p.code == 2, (p.code, p.err[-500:])
    assert len(p.err.strip().splitlines()) == 1 and "joints" in p.err and str(MAX_URDF_JOINTS) in p.err


def test_link_cycle_does_not_hang_models_scan(tmp_path):
    """The XML-only reader (`powergrasp models`) walks the tree: a cycle must be refused, not loop forever."""
    text = robot(link("palm"), link("hand"), joint("j1", "palm", "hand"), joint("j2", "hand", "palm"))
    with pytest.raises(InputError) as e:
        describe_model("x", write(tmp_path, text))
    assert "cycle" in e.value.message


def test_parse_urdf_xml_checks_the_same(tmp_path):
    with pytest.raises(InputError):
        parse_urdf_xml(BOMB, "t.urdf")
    info = parse_urdf_xml(chain_urdf(True, True)[0], "t.urdf")
    assert {m.follower: m.path for m in info.mimic} == {"j2": ("j2", "j1"), "j3": ("j3", "j2", "j1")}


def test_bundled_and_model_urdfs_still_load():
    for p in sorted((ROOT / "urdf").glob("*.urdf")):
        hand = Hand.from_urdf(p)
        assert hand.joints and not hand.warnings, (p, hand.warnings)


def test_mimic_consistency_warning_through_the_cli(cli, tmp_path):
    y = tmp_path / "c.yaml"
    y.write_text("configuration: {a1_joint: 0.2, b1_joint: 0.2000001}\n" + (DATA / "pushers.yaml").read_text())
    r = cli("analyze", DATA / "pushers_mimic.urdf", y)
    assert r.code == 0
    lines = [ln for ln in r.err.splitlines() if "b1_joint" in ln]
    assert len(lines) == 1 and "0.2000001" in lines[0] and "= 0.2 " in lines[0] and "1e-07" in lines[0]
    assert "tolerance" in lines[0]


def test_urdfdom_console_output_is_captured_and_stderr_restored(tmp_path, capfd):
    """urdfdom writes its reasons on file descriptor 2: they go into the message, not raw onto the terminal."""
    with pytest.raises(InputError) as e:
        Hand.from_urdf(write(tmp_path, MALFORMED["revolute_without_limit"][0]))
    assert "does not specify limits" in e.value.message
    os.write(2, b"still here\n")
    err = capfd.readouterr().err
    assert "still here" in err and "Error:" not in err and "does not specify limits" not in err
