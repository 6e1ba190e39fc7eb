"""D from Pinocchio against finite differences of forward kinematics."""

from __future__ import annotations

import numpy as np
import pytest

from powergrasp import Hand, build_grasp, parse_spec

from conftest import DATA, FIG1, FIG6

CONTACTS_LINK_FRAME = """
configuration: {joint1: 0.31, joint2: -0.42, joint3: 0.77, joint4: -0.2, joint5: 0.5, joint6: -0.9}
contacts:
  - {name: a, link: f1_proximal, point: [0.1, 0.2, 1.3], normal: [1, 0, 0]}
  - {name: b, link: f1_middle, point: [1.0, -0.1, 0.4], normal: [0, 0, 1]}
  - {name: c, link: f1_distal, point: [0.3, 0.1, -0.8], normal: [-1, 0, 0]}
  - {name: d, link: f2_distal, point: [0.2, 0.0, -1.0], normal: [-1, 0.2, 0]}
  - {name: e, link: palm, point: [1, 1.5, 0], normal: [0, 0, 1]}
"""


def _world_points(hand, q, spec):
    out = []
    for c in spec.contacts:
        R, p = hand.link_placement(q, c.link)
        out.append(R @ np.asarray(c.point) + p)
    return np.array(out)


@pytest.mark.parametrize("eps", [1e-6])
def test_D_matches_finite_differences_fig6(eps):
    hand = Hand.from_urdf(FIG6[0])
    spec = parse_spec(CONTACTS_LINK_FRAME)
    loaded = build_grasp(hand, spec)
    D = loaded.grasp.D
    q0 = loaded.q
    assert np.abs(D).max() > 0.5
    for k, j in enumerate(hand.joints):
        qp, qm = q0.copy(), q0.copy()
        qp[j.idx_q] += eps
        qm[j.idx_q] -= eps
        fd = (_world_points(hand, qp, spec) - _world_points(hand, qm, spec)).ravel() / (2 * eps)
        np.testing.assert_allclose(D[:, k], fd, atol=1e-7)
    # the palm contact has zero rows
    np.testing.assert_array_equal(D[12:15], 0)


def test_D_fig1_one_dof_not_flat():
    hand = Hand.from_urdf(FIG1[0])
    spec = parse_spec(
        "configuration: {finger_joint: 0.4}\n"
        "contacts:\n  - {link: finger, point: [0, 0.1, 1.5], normal: [0, 1, 0]}\n"
        "  - {link: palm, point: [0, 2, 1], normal: [0, -1, 0]}\n"
    )
    loaded = build_grasp(hand, spec)
    assert loaded.grasp.D.shape == (6, 1)
    eps = 1e-6
    q0 = loaded.q
    qp, qm = q0 + eps, q0 - eps
    fd = (_world_points(hand, qp, spec) - _world_points(hand, qm, spec)).ravel() / (2 * eps)
    np.testing.assert_allclose(loaded.grasp.D[:, 0], fd, atol=1e-7)


def test_configuration_is_keyed_by_name_not_order():
    hand = Hand.from_urdf(FIG6[0])
    a = hand.configuration({"joint2": 0.3, "joint5": -0.2})[0]
    b = hand.configuration({"joint5": -0.2, "joint2": 0.3})[0]
    np.testing.assert_array_equal(a, b)
    pos = hand.positions(a)
    assert pos["joint2"] == pytest.approx(0.3) and pos["joint5"] == pytest.approx(-0.2)
    assert pos["joint1"] == 0.0


def test_actuated_order_sets_columns():
    hand = Hand.from_urdf(FIG6[0])
    base = "contacts:\n  - {link: f1_distal, point: [0, 0, -1], normal: [-1, 0, 0]}\n"
    g1 = build_grasp(hand, parse_spec(base)).grasp
    g2 = build_grasp(hand, parse_spec("actuated: [joint3, joint1]\n" + base)).grasp
    assert g2.joint_names == ("joint3", "joint1")
    np.testing.assert_allclose(g2.D, g1.D[:, [2, 0]])


def test_continuous_prismatic_fixed_joints():
    hand = Hand.from_urdf(DATA / "core_chain.urdf")
    assert hand.joint_names == ("spin", "slide", "bend")
    assert [j.kind for j in hand.joints] == ["continuous", "prismatic", "revolute"]
    spec = parse_spec(
        "configuration: {spin: 2.5, slide: 0.3, bend: -0.6}\n"
        "contacts:\n"
        "  - {link: tip, point: [0.1, 0.2, 0.3], normal: [0, 0, 1]}\n"
        "  - {link: l3, point: [0.3, -0.2, 0.1], normal: [1, 0, 0]}\n"
        "  - {link: l1, point: [0.0, 0.2, 0.1], normal: [1, 0, 0]}\n"
    )
    loaded = build_grasp(hand, spec)
    D = loaded.grasp.D
    assert D.shape == (9, 3)
    pos0 = hand.positions(loaded.q)
    assert pos0["spin"] == pytest.approx(2.5)
    eps = 1e-6
    for k, name in enumerate(hand.joint_names):
        pts = []
        for sgn in (1, -1):
            conf = dict(pos0)
            conf[name] += sgn * eps
            q = hand.configuration(conf)[0]
            pts.append(_world_points(hand, q, spec))
        fd = (pts[0] - pts[1]).ravel() / (2 * eps)
        np.testing.assert_allclose(D[:, k], fd, atol=1e-7)
    # a point on l1 does not move with the joints after l1
    np.testing.assert_allclose(D[6:9, 1:], 0, atol=1e-15)
