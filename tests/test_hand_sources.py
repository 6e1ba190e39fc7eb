"""Hands from everywhere: MJCF files, URDF text (ROS's robot_description), package:// through ROS 1 and ROS 2 paths,
and the warning when a contacts file written for one hand is used on another (right vs left Allegro)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import DATA, FIG6, FIG6_D, FIG6_LOAD

from powergrasp import analyze, load_grasp
from powergrasp.errors import InputError
from powergrasp.hand import Hand, xml_root
from powergrasp.loading import hand_mismatch, load_hand
from powergrasp.resources import example_robot_data_dir, resolve_uri

FIG6_MJCF = DATA / "fig6_two_fingers.xml"


def _same_grasp(a, b) -> None:
    for name in ("G", "D", "K", "points", "normals"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), atol=1e-12, err_msg=name)
    assert a.joint_names == b.joint_names and a.links == b.links


def test_mjcf_hand_gives_the_urdf_grasp():
    """The MJCF of fig. 6's two fingers (written independently, tests/data) gives the URDF's G, D, h and E."""
    urdf = load_grasp(*FIG6)
    mjcf = load_grasp(FIG6_MJCF, FIG6[1])
    assert mjcf.hand.kind == "mjcf" and urdf.hand.kind == "urdf"
    _same_grasp(mjcf.grasp, urdf.grasp)
    np.testing.assert_allclose(mjcf.grasp.D, FIG6_D, atol=1e-12)  # the paper's printed D
    a, b = analyze(urdf.grasp), analyze(mjcf.grasp)
    assert (a.g, a.q, a.h) == (b.g, b.q, b.h) == (6, 6, 4)
    # the same controllable subspace R(E): the projectors agree
    Pa = a.E @ np.linalg.pinv(a.E)
    Pb = b.E @ np.linalg.pinv(b.E)
    np.testing.assert_allclose(Pa, Pb, atol=1e-9)
    np.testing.assert_allclose(mjcf.grasp.load, FIG6_LOAD)


def test_mjcf_at_another_configuration_matches_the_urdf():
    """Joint placements and axes, not only the neutral pose: D at a bent configuration is the URDF's."""
    conf = {"joint1": 0.3, "joint2": 0.4, "joint3": -0.7, "joint4": -0.2, "joint5": 1.1, "joint6": 0.25}
    u, m = Hand.from_file(FIG6[0]), Hand.from_file(FIG6_MJCF)
    qu, _ = u.configuration(conf)
    qm, _ = m.configuration(conf)
    links = ["f1_distal", "f2_middle", "f1_proximal"]
    pts = np.array([[0.3, -0.2, 1.7], [1.5, 2.8, 2.2], [0.0, 0.1, 0.9]])
    np.testing.assert_allclose(m.point_jacobians(qm, links, pts), u.point_jacobians(qu, links, pts), atol=1e-12)
    for lk in links:
        for x, y in zip(m.link_placement(qm, lk), u.link_placement(qu, lk)):
            np.testing.assert_allclose(x, y, atol=1e-12)
    assert [(j.lower, j.upper) for j in m.joints] == [(j.lower, j.upper) for j in u.joints]
    # root: works without a URDF tree (the frames' parent chain)
    assert m.links_below("f1_proximal") == u.links_below("f1_proximal") == ("f1_proximal", "f1_middle", "f1_distal")
    assert m.joints_below("f2_proximal") == u.joints_below("f2_proximal") == ("joint5", "joint6")


def test_mjcf_detected_by_root_element_whatever_the_extension(tmp_path):
    odd = tmp_path / "hand.model"
    odd.write_text(FIG6_MJCF.read_text())
    assert Hand.from_file(odd).kind == "mjcf"
    assert load_hand(str(odd)).joint_names == Hand.from_file(FIG6[0]).joint_names
    assert xml_root(FIG6_MJCF.read_text()) == ("mujoco", "fig6_two_fingers")
    assert xml_root(Path(FIG6[0]).read_text()) == ("robot", "fig6_two_fingers")


def test_bad_mjcf_is_an_input_error(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body name='a'><joint type='hinge' axis='0 0 0'/>\n")  # not closed
    with pytest.raises(InputError) as e:
        Hand.from_file(bad)
    assert e.value.exit_code == 2 and "bad.xml" in e.value.one_line() and "\n" not in e.value.one_line()
    other = tmp_path / "other.xml"
    other.write_text("<scene/>")
    with pytest.raises(InputError, match="not <mujoco>"):
        Hand.from_mjcf(other)


def test_urdf_text_as_robot_description():
    text = Path(FIG6[0]).read_text()
    h = Hand.from_urdf_string(text)
    assert h.source == "<robot_description>" and h.kind == "urdf"
    from_text = load_grasp(text, FIG6[1])  # load_grasp / load_hand accept the XML text itself
    _same_grasp(from_text.grasp, load_grasp(*FIG6).grasp)
    mj = load_hand(FIG6_MJCF.read_text())  # MJCF text too
    assert mj.kind == "mjcf" and mj.joint_names == h.joint_names
    with pytest.raises(InputError, match="robot_description"):
        Hand.from_urdf_string("<robot name='x'><link name='a'/><link name='a'/></robot>")


def test_package_uri_through_ros1_and_ros2_paths(tmp_path, monkeypatch):
    ros2 = tmp_path / "install"
    mesh2 = ros2 / "share" / "my_hand_description" / "meshes" / "palm.stl"
    mesh2.parent.mkdir(parents=True)
    mesh2.write_bytes(b"solid x\nendsolid x\n")
    ros1 = tmp_path / "ws" / "src"
    mesh1 = ros1 / "other_description" / "meshes" / "f.stl"
    mesh1.parent.mkdir(parents=True)
    mesh1.write_bytes(b"solid y\nendsolid y\n")
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    assert resolve_uri("package://my_hand_description/meshes/palm.stl", "<robot_description>") is None
    monkeypatch.setenv("AMENT_PREFIX_PATH", f"{tmp_path / 'nothing'}:{ros2}")
    assert resolve_uri("package://my_hand_description/meshes/palm.stl", "<robot_description>") == mesh2
    assert resolve_uri("package://other_description/meshes/f.stl", None) is None
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(ros1))
    assert resolve_uri("package://other_description/meshes/f.stl", None) == mesh1
    # a relative path in URDF text has no folder to be relative to
    assert resolve_uri("meshes/palm.stl", "<robot_description>") is None


def test_fingerprint_tells_mirrored_hands_apart():
    if example_robot_data_dir() is None:
        pytest.skip("example-robot-data is not installed (pip install 'powergrasp[models]')")
    right, left = load_hand("allegro_right_hand"), load_hand("allegro_left_hand")
    assert right.joint_names == left.joint_names and set(right.links) == set(left.links)  # same names
    assert right.fingerprint() != left.fingerprint()  # mirrored geometry
    assert right.fingerprint() == load_hand("allegro_right_hand").fingerprint()  # deterministic
    # the same kinematics from URDF and MJCF: the same fingerprint
    assert Hand.from_file(FIG6[0]).fingerprint() == Hand.from_file(FIG6_MJCF).fingerprint()
    stamp = right.stamp()
    assert hand_mismatch(right, stamp, "f.yaml") == []
    w = hand_mismatch(left, stamp, "f.yaml")
    assert len(w) == 2 and "allegro_hand_right" in w[0] and "fingerprint" in w[1]
    # same name, other kinematics (a file edited by hand, or a modified URDF): only the fingerprint warns
    w = hand_mismatch(left, {"name": left.name, "fingerprint": right.fingerprint()}, "f.yaml")
    assert len(w) == 1 and "fingerprint" in w[0]


def test_fingerprint_changes_with_a_moved_joint(tmp_path):
    text = Path(FIG6[0]).read_text()
    moved = tmp_path / "moved.urdf"
    moved.write_text(text.replace('<origin xyz="0 3.0 0"/>', '<origin xyz="0 3.5 0"/>', 1))
    assert Hand.from_file(moved).fingerprint() != Hand.from_file(FIG6[0]).fingerprint()
    flipped = tmp_path / "flipped.urdf"
    flipped.write_text(text.replace('<axis xyz="0 1 0"/>', '<axis xyz="0 -1 0"/>', 1))
    assert Hand.from_file(flipped).fingerprint() != Hand.from_file(FIG6[0]).fingerprint()


def test_contacts_file_for_another_hand_warns(tmp_path, cli):
    """End to end: a contacts file recording the right Allegro hand, used on the left one, warns (exit 0)."""
    if example_robot_data_dir() is None:
        pytest.skip("example-robot-data is not installed (pip install 'powergrasp[models]')")
    from powergrasp.spec import TOP_KEYS

    if "hand" not in TOP_KEYS:
        pytest.skip("the contacts reader (powergrasp.spec) does not accept the 'hand:' key yet")
    out = tmp_path / "right.yaml"
    r = cli("contacts", "allegro_right_hand", "--object", "sphere", "--size", "0.04", "--pose", "0.06 0 0.06",
            "--tol", "0.05", "-o", out)
    assert r.code == 0, r.err
    assert "hand:" in out.read_text()
    r = cli("analyze", "allegro_right_hand", out, "--json")
    assert r.code == 0 and "hand" not in r.err, r.err
    r = cli("analyze", "allegro_left_hand", out, "--json")
    assert r.code == 0 and "written for the hand" in r.err and "fingerprint" in r.err, r.err
