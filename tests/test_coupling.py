"""Coupled joints: URDF <mimic> and the `transmission:` matrix (D becomes D S).

The pusher hand of tests/data/pushers.urdf: four prismatic pushers in opposed pairs along x. By hand
(K = I): g = 3n - 6 = 6 and h = rank D - dim(R(D) & R(G^T)) = 4 - 1 = 3 (the only rigid motion the
pushers can make is a translation along x). Closing each pair with one actuator leaves the two pair
squeezes: h = 2; one actuator closing everything: h = 1.
"""

import numpy as np
import pinocchio as pin
import pytest

from powergrasp.analysis import analyze
from powergrasp.errors import InputError
from powergrasp.loading import build_grasp
from powergrasp.hand import Hand
from powergrasp.spec import parse_spec

from conftest import DATA

CONTACTS = (DATA / "pushers.yaml").read_text()


def grasp(urdf="pushers.urdf", extra=""):
    return build_grasp(Hand.from_urdf(DATA / urdf), parse_spec(extra + CONTACTS, "t.yaml"))


def test_uncoupled_pushers_h3():
    a = analyze(grasp().grasp)
    assert (a.g, a.h) == (6, 3)


def test_pair_transmission_h2():
    extra = "actuated: [a1_joint, b1_joint, a2_joint, b2_joint]\ntransmission: {actuators: [pair1, pair2], matrix: [[1, 0], [1, 0], [0, 1], [0, 1]]}\n"
    lg = grasp(extra=extra)
    a = analyze(lg.grasp)
    assert (a.g, a.h) == (6, 2)
    assert lg.grasp.joint_names == ("pair1", "pair2")
    # D S column 1 is the pure squeeze of pair 1: +x at a1, -x at b1
    np.testing.assert_allclose(lg.grasp.D[:, 0], [1, 0, 0, -1, 0, 0, 0, 0, 0, 0, 0, 0], atol=1e-12)


def test_single_actuator_h1():
    extra = "actuated: [a1_joint, b1_joint, a2_joint, b2_joint]\ntransmission: [[1], [1], [1], [1]]\n"
    a = analyze(grasp(extra=extra).grasp)
    assert (a.g, a.h) == (6, 1)


def test_mimic_urdf_h2_and_matches_pinocchio_mimic():
    lg = grasp("pushers_mimic.urdf")
    assert lg.grasp.joint_names == ("a1_joint", "a2_joint")
    a = analyze(lg.grasp)
    assert (a.g, a.h) == (6, 2)
    # Pinocchio's own mimic model gives the same Jacobian columns
    model = pin.buildModelFromUrdf(str(DATA / "pushers_mimic.urdf"), mimic=True)
    data = model.createData()
    q = pin.neutral(model)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    rows = []
    for link in ("a1", "b1", "a2", "b2"):
        J = pin.getFrameJacobian(model, data, model.getFrameId(link), pin.LOCAL_WORLD_ALIGNED)
        rows.append(J[:3])  # points are the pushers' faces; pure translation, so the frame origin is enough
    np.testing.assert_allclose(lg.grasp.D, np.vstack(rows), atol=1e-12)


def test_mimic_follower_position_follows_leader():
    lg = grasp("pushers_mimic.urdf", "configuration: {a1_joint: 0.2}\n")
    pos = lg.hand.positions(lg.q)
    assert pos["b1_joint"] == pytest.approx(0.2)
    assert lg.grasp.points[1][0] == pytest.approx(1.0 - 0.2)


@pytest.mark.parametrize(
    "extra, field",
    [
        ("transmission: [[1, 0], [1, 0], [0, 1]]\n", "transmission.matrix"),
        ("transmission: [[1, 0], [1]]\n", "transmission.matrix[1]"),
        ("transmission: {matrix: [[1], [1], [1], [1]], actuators: [a, b]}\n", "transmission.actuators"),
        ("transmission: [[1, .nan], [1, 0], [0, 1], [0, 1]]\n", "transmission.matrix[0][1]"),
        ("transmission: {joints: [a1_joint]}\n", "transmission.matrix"),
    ],
)
def test_transmission_wrong_shape(extra, field):
    with pytest.raises(InputError) as e:
        grasp(extra=extra)
    assert e.value.field == field


def test_transmission_wrong_shape_cli(cli, tmp_path):
    y = tmp_path / "t.yaml"
    y.write_text("transmission: [[1, 0], [1, 0], [0, 1]]\n" + CONTACTS)
    r = cli("analyze", DATA / "pushers.urdf", y)
    assert r.code == 2 and "transmission.matrix" in r.err and "4 joints" in r.err


def test_mimic_follower_given_inconsistently_warns():
    lg = grasp("pushers_mimic.urdf", "configuration: {a1_joint: 0.2, b1_joint: 0.1}\n")
    assert any("configuration.b1_joint" in w and "mimic" in w for w in lg.warnings)
