"""Contact search on the pusher hand (boxes): a box object between the pushers, snapping."""

import numpy as np
import pytest
import yaml

from powergrasp.contact_search import Primitive, find_contacts, pose_matrix
from powergrasp.hand import Hand
from powergrasp.loading import build_grasp
from powergrasp.spec import parse_spec

from conftest import DATA

HAND = Hand.from_urdf(DATA / "pushers.urdf")


def test_box_between_the_pushers():
    q, _ = HAND.configuration({})
    obj = Primitive("box", (2.0, 1.5, 0.1), pose_matrix([0, 0.5, 0]))
    found, warnings, _ = find_contacts(HAND, q, obj, 1e-6)
    by = {c.link: c for c in found}
    assert set(by) == {"a1", "b1", "a2", "b2"}
    np.testing.assert_allclose(by["a1"].normal, [1, 0, 0], atol=1e-9)
    np.testing.assert_allclose(by["b2"].normal, [-1, 0, 0], atol=1e-9)
    assert by["a1"].point[0] == pytest.approx(-1.0) and by["b1"].point[0] == pytest.approx(1.0)


def test_sphere_touching_one_pusher_and_tolerance():
    q, _ = HAND.configuration({})
    obj = Primitive("sphere", (0.4,), pose_matrix([-0.6 + 1e-3, 0, 0]))  # gap 1 mm to a1 face
    assert find_contacts(HAND, q, obj, 1e-4)[0] == []
    found = find_contacts(HAND, q, obj, 2e-3)[0]
    assert [c.link for c in found] == ["a1"]
    np.testing.assert_allclose(found[0].point, [-1 + 1e-3, 0, 0], atol=1e-9)


def test_contacts_cli_roundtrip(cli, tmp_path):
    out = tmp_path / "c.yaml"
    r = cli("contacts", DATA / "pushers.urdf", "--object", "box", "--size", "2 1.5 0.1", "--pose", "0 0.5 0",
            "--tol", "1e-6", "--one-point", "-o", out)
    assert r.code == 0, r.err
    doc = yaml.safe_load(out.read_text())
    assert len(doc["contacts"]) == 4
    r = cli("analyze", DATA / "pushers.urdf", out, "--json")
    assert r.code == 0 and '"h": 3' in r.out


@pytest.mark.parametrize(
    "args, field",
    [
        (["--object", "cone", "--size", "1"], "--object"),
        (["--object", "sphere", "--size", "1 2"], "--size"),
        (["--object", "sphere", "--size", "-1"], "--size"),
        (["--object", "sphere", "--size", "0.5", "--pose", "1 2"], "--pose"),
        (["--object", "sphere", "--size", "0.5", "--pose", "9 9 9"], "--pose"),  # touches nothing
        (["--object", "sphere", "--size", "0.5", "--configuration", "a1_joint"], "--configuration"),
        (["--object", "sphere", "--size", "0.5", "--configuration", "a9_joint=0.1"], "configuration.a9_joint"),
        (["--object", "sphere", "--size", "0.5", "--links", "a7"], "--links"),
    ],
)
def test_contacts_cli_bad_input(cli, tmp_path, args, field):
    r = cli("contacts", DATA / "pushers.urdf", *args, "-o", tmp_path / "x.yaml")
    assert r.code == 2, r.err
    assert field in r.err
    assert not (tmp_path / "x.yaml").exists()


def test_snap_moves_point_onto_surface_and_takes_normal():
    text = """contacts:
  - {name: a1, link: a1, point: [0.05, 0.02, 0.01], normal: [0, 1, 0], snap: true}
  - {name: b1, link: b1, frame: world, point: [0.7, 0.0, 0.0], normal: [1, 1, 1], snap: true}
"""
    lg = build_grasp(HAND, parse_spec(text, "s.yaml"))
    np.testing.assert_allclose(lg.grasp.points[0], [-1.0, 0.02, 0.01], atol=1e-12)  # a1's face at x = -1
    np.testing.assert_allclose(lg.grasp.normals[0], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(lg.grasp.points[1], [1.0, 0.0, 0.0], atol=1e-12)  # b1's face at x = +1
    np.testing.assert_allclose(lg.grasp.normals[1], [-1, 0, 0], atol=1e-12)


def test_snap_on_a_link_without_geometry(cli, tmp_path):
    y = tmp_path / "s.yaml"
    y.write_text("contacts:\n  - {link: base, point: [0, 0, 0], normal: [1, 0, 0], snap: true}\n")
    r = cli("analyze", DATA / "arm_pushers.urdf", y)
    assert r.code == 2 and "contacts[0].snap" in r.err


def test_configuration_from_a_yaml_file(cli, tmp_path):
    conf = tmp_path / "conf.yaml"
    conf.write_text("configuration: {a1_joint: 0.05, b1_joint: 0.05}\ncontacts: []\n")
    out = tmp_path / "c.yaml"
    # with both pushers of pair 1 moved 5 cm inwards, a box 1.9 wide touches a1 and b1, not a2 and b2
    r = cli("contacts", DATA / "pushers.urdf", "--object", "box", "--size", "1.9 0.5 0.1", "--pose", "0 0 0",
            "--configuration", conf, "--tol", "1e-6", "--one-point", "-o", out)
    assert r.code == 0, r.err
    doc = yaml.safe_load(out.read_text())
    assert sorted(c["link"] for c in doc["contacts"]) == ["a1", "b1"]
    assert doc["configuration"] == {"a1_joint": 0.05, "b1_joint": 0.05}


def test_long_configuration_string_is_not_taken_for_a_file(cli, tmp_path):
    # a joint=value list longer than a file name may be (255 bytes) used to crash with "File name too long"
    conf = ",".join(["a1_joint=0.0500000000000000000"] * 12 + ["b1_joint=0.05"])
    assert len(conf) > 300
    out = tmp_path / "c.yaml"
    r = cli("contacts", DATA / "pushers.urdf", "--object", "box", "--size", "1.9 0.5 0.1", "--pose", "0 0 0",
            "--configuration", conf, "--tol", "1e-6", "-o", out)
    assert r.code == 0, r.err
    assert yaml.safe_load(out.read_text())["configuration"] == {"a1_joint": 0.05, "b1_joint": 0.05}


def test_snap_on_a_mesh_link(tmp_path):
    import trimesh

    trimesh.creation.box(extents=(2.0, 2.0, 2.0)).export(tmp_path / "cube.stl")
    (tmp_path / "m.urdf").write_text(
        "<robot name='m'><link name='base'/><link name='f'><collision><origin xyz='0 0 1'/>"
        "<geometry><mesh filename='cube.stl' scale='0.5 0.5 0.5'/></geometry></collision></link>"
        "<joint name='j' type='prismatic'><parent link='base'/><child link='f'/><axis xyz='1 0 0'/>"
        "<limit lower='-1' upper='1' effort='1' velocity='1'/></joint></robot>"
    )
    text = """contacts:
  - {link: f, point: [0.2, 0.1, 2.0], normal: [1, 0, 0], snap: true}
  - {link: f, point: [0.1, -0.3, 1.2], normal: [1, 0, 0], snap: true}
  - {link: f, point: [0.7, 0.7, 1.0], normal: [1, 0, 0], snap: true}
"""
    lg = build_grasp(Hand.from_urdf(tmp_path / "m.urdf"), parse_spec(text, "m.yaml"))
    # the cube spans [-0.5, 0.5]^2 x [0.5, 1.5] in the link frame
    np.testing.assert_allclose(lg.grasp.points[0], [0.2, 0.1, 1.5], atol=1e-9)  # above: onto the top face
    np.testing.assert_allclose(lg.grasp.normals[0], [0, 0, 1], atol=1e-9)
    np.testing.assert_allclose(lg.grasp.points[1], [0.1, -0.5, 1.2], atol=1e-9)  # inside: nearest face
    np.testing.assert_allclose(lg.grasp.normals[1], [0, -1, 0], atol=1e-9)
    np.testing.assert_allclose(lg.grasp.points[2], [0.5, 0.5, 1.0], atol=1e-9)  # off an edge
    np.testing.assert_allclose(lg.grasp.normals[2], [2 ** -0.5, 2 ** -0.5, 0], atol=1e-9)
