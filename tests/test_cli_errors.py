"""Every invalid input: exit code 2, one line on stderr naming the file and the field, no traceback.

Run through the real CLI (in process through main(argv), and once as a subprocess).
"""

import pytest

from conftest import FIG6, run_cli

FIG6_URDF, FIG6_YAML = FIG6
GOOD = FIG6_YAML.read_text()
C1 = "  - {name: c1, link: f1_proximal, frame: world, point: [0, 0, 1], normal: [1, 0, 0]}\n"


def one(extra_contact=C1, top=""):
    return top + "contacts:\n" + extra_contact


CASES = {
    # name: (yaml text, expected field text in the message)
    "yaml_syntax": ("contacts: [\n  - {link: a", "line "),
    "top_not_mapping": ("- 1\n- 2\n", "top level"),
    "unknown_top_key": (one(top="contcts: []\n"), "contcts"),
    "unknown_contact_key": (one("  - {link: f1_proximal, point: [0,0,1], normal: [1,0,0], mu_: 1}\n"), "contacts[0].mu_"),
    "no_contacts": ("configuration: {}\n", "contacts"),
    "unknown_link": (one("  - {link: f1_proximl, point: [0,0,1], normal: [1,0,0]}\n"), "contacts[0].link"),
    "unknown_joint_configuration": (one(top="configuration: {joint7: 0.1}\n"), "configuration.joint7"),
    "unknown_joint_actuated": (one(top="actuated: [joint1, jont2]\n"), "actuated[1]"),
    "vector_length": (one("  - {link: f1_proximal, point: [0, 1], normal: [1,0,0]}\n"), "contacts[0].point"),
    "nan": (one("  - {link: f1_proximal, point: [0, .nan, 1], normal: [1,0,0]}\n"), "contacts[0].point[1]"),
    "mu_negative": (one("  - {link: f1_proximal, point: [0,0,1], normal: [1,0,0], mu: -0.1}\n"), "contacts[0].mu"),
    "fmin_gt_fmax": (one("  - {link: f1_proximal, point: [0,0,1], normal: [1,0,0], f_min: 5, f_max: 1}\n"), "contacts[0].f_min"),
    "zero_normal": (one("  - {link: f1_proximal, point: [0,0,1], normal: [0,0,0]}\n"), "contacts[0].normal"),
    "stiffness_not_symmetric": (
        one("  - {link: f1_proximal, point: [0,0,1], normal: [1,0,0], stiffness: [[1,2,0],[0,1,0],[0,0,1]]}\n"),
        "contacts[0].stiffness",
    ),
    "stiffness_not_positive": (
        one("  - {link: f1_proximal, point: [0,0,1], normal: [1,0,0], stiffness: [[1,0,0],[0,-1,0],[0,0,1]]}\n"),
        "contacts[0].stiffness",
    ),
    "duplicate_names": (C1.join(["contacts:\n", ""]) + C1, "contacts[1].name"),
    "transmission_wrong_shape": (one(top="transmission: [[1], [1]]\n"), "transmission.matrix"),
    "transmission_ragged": (one(top="transmission: [[1, 0], [1]]\n"), "transmission.matrix[1]"),
    "root_unknown": (one(top="root: plam\n"), "root"),
    "snap_not_bool": (one("  - {link: f1_proximal, point: [0,0,1], normal: [1,0,0], snap: yes please}\n"), "contacts[0].snap"),
    "load_wrench_length": (one(top="load: {wrench: [1, 2, 3]}\n"), "load.wrench"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_invalid_contacts_file(cli, tmp_path, case):
    text, field = CASES[case]
    y = tmp_path / "bad.yaml"
    y.write_text(text)
    r = cli("analyze", FIG6_URDF, y)
    assert r.code == 2, (case, r.err)
    assert field in r.err, (case, r.err)
    assert str(y) in r.err
    assert len(r.err.strip().splitlines()) == 1


def test_unknown_link_suggests_closest(cli, tmp_path):
    y = tmp_path / "bad.yaml"
    y.write_text(CASES["unknown_link"][0])
    assert "f1_proximal" in cli("analyze", FIG6_URDF, y).err


def test_missing_contacts_file(cli, tmp_path):
    r = cli("analyze", FIG6_URDF, tmp_path / "nope.yaml")
    assert r.code == 2 and "nope.yaml" in r.err and "not found" in r.err


def test_missing_urdf(cli, tmp_path):
    y = tmp_path / "c.yaml"
    y.write_text(GOOD)
    r = cli("analyze", tmp_path / "nope.urdf", y)
    assert r.code == 2 and "HAND" in r.err and "nope.urdf" in r.err


@pytest.mark.parametrize(
    "urdf_text",
    [
        "<robot name='x'><link name='a'></robot>",  # XML error
        "<robat name='x'><link name='a'/></robat>",  # not a robot
        "<robot name='x'><link name='a'/><link name='b'/><joint name='j' type='revolute'><parent link='a'/>"
        "<child link='b'/><axis xyz='0 0 1'/><origin xyz='0 0 nope'/></joint></robot>",  # bad number
        "<robot name='x'><link name='a'/><joint name='j' type='revolute'><parent link='a'/>"
        "<child link='zz'/></joint></robot>",  # child link missing: Pinocchio refuses
    ],
    ids=["xml", "not_robot", "bad_number", "missing_child"],
)
def test_urdf_that_does_not_parse(cli, tmp_path, urdf_text):
    u = tmp_path / "bad.urdf"
    u.write_text(urdf_text)
    y = tmp_path / "c.yaml"
    y.write_text("contacts:\n  - {link: a, point: [0,0,0], normal: [1,0,0]}\n")
    r = cli("analyze", u, y)
    assert r.code == 2, r.err
    assert "bad.urdf" in r.err and "urdf" in r.err and "does not parse" in r.err


def test_missing_mesh_warns_and_analyses(cli, tmp_path):
    text = FIG6_URDF.read_text()
    text = text.replace("<link name=\"f1_distal\">", "<link name=\"f1_distal\"><visual><geometry><mesh filename=\"package://nowhere/finger.stl\"/></geometry></visual>", 1)
    assert "nowhere" in text
    u = tmp_path / "meshy.urdf"
    u.write_text(text)
    y = tmp_path / "c.yaml"
    y.write_text(GOOD)
    r = cli("analyze", u, y, "--json")
    assert r.code == 0
    assert "warning" in r.err and "package://nowhere/finger.stl" in r.err and "not found" in r.err
    assert '"h": 4' in r.out


def test_configuration_outside_limits_warns(cli, tmp_path):
    y = tmp_path / "c.yaml"
    y.write_text("configuration: {joint_1.0: 2.5}\ncontacts:\n  - {link: link_3.0_tip, point: [0, 0, 0.012], normal: [0, 0, -1]}\n")
    r = cli("analyze", "allegro_right_hand", y)
    assert r.code == 0
    assert "warning" in r.err and "configuration.joint_1.0" in r.err and "limits" in r.err


def test_bad_tol(cli):
    r = cli("analyze", *FIG6, "--tol", "2")
    assert r.code == 2 and "--tol" in r.err


def test_subprocess_reports_one_line_no_traceback(tmp_path):
    y = tmp_path / "bad.yaml"
    y.write_text(CASES["zero_normal"][0])
    p = run_cli("analyze", FIG6_URDF, y, timeout=120)  # run_cli fails on a traceback
    assert p.code == 2
    assert "contacts[0].normal" in p.err


def test_exponent_without_dot_is_a_number(tmp_path):
    """YAML 1.1 (PyYAML) reads 1e3 as a string; the loader accepts it as the number users mean."""
    from powergrasp.spec import parse_spec

    spec = parse_spec("defaults: {f_max: 1e3}\n" + one(), "t.yaml")
    assert spec.contacts[0].f_max == 1000.0
