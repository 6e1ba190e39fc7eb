"""`root:` picks the hand inside a larger robot; the joints above stay fixed at the configuration."""

import numpy as np
import pytest

from powergrasp.analysis import analyze
from powergrasp.errors import InputError
from powergrasp.hand import Hand
from powergrasp.loading import build_grasp
from powergrasp.spec import parse_spec

from conftest import DATA

CONTACTS = (DATA / "pushers.yaml").read_text()
ARM = Hand.from_urdf(DATA / "arm_pushers.urdf")


def load(extra):
    return build_grasp(ARM, parse_spec(extra + CONTACTS, "t.yaml"))


@pytest.mark.parametrize("shoulder, elbow", [(0.0, 0.0), (0.7, -0.4), (-2.0, 1.3)])
def test_root_fixes_the_arm(shoulder, elbow):
    lg = load(f"root: palm\nconfiguration: {{shoulder: {shoulder}, elbow: {elbow}}}\n")
    g = lg.grasp
    assert set(g.joint_names) == {"a1_joint", "b1_joint", "a2_joint", "b2_joint"}
    a = analyze(g)
    assert (a.g, a.h) == (6, 3)  # the hand alone, wherever the arm holds it
    # each pusher column moves only its own contact, along the pusher's axis (world axes)
    R, _ = ARM.link_placement(lg.q, "palm")
    for k, name in enumerate(g.joint_names):
        col = g.D[:, k].reshape(4, 3)
        i = g.contact_names.index(name[:2])
        axis = R @ (np.array([1.0, 0, 0]) if name.startswith("a") else np.array([-1.0, 0, 0]))
        np.testing.assert_allclose(col[i], axis, atol=1e-12)
        assert np.allclose(np.delete(col, i, axis=0), 0)


def test_without_root_the_arm_joints_are_columns():
    lg = load("")
    assert lg.grasp.m == 6 and "shoulder" in lg.grasp.joint_names
    # the arm joints move the contacts rigidly (columns in R(G^T)): they add no internal force
    a = analyze(lg.grasp)
    assert (a.g, a.h) == (6, 3) and a.E_agrees and a.E_check.shape[1] == 3


def test_contact_above_root_is_an_error():
    extra = "root: palm\n"
    text = extra + CONTACTS + "  - {name: arm, link: upper, point: [0, 0, 0.5], normal: [1, 0, 0]}\n"
    with pytest.raises(InputError) as e:
        build_grasp(ARM, parse_spec(text, "t.yaml"))
    assert e.value.field == "contacts[4].link"


def test_actuated_joint_above_root_is_an_error():
    with pytest.raises(InputError) as e:
        load("root: palm\nactuated: [shoulder, a1_joint]\n")
    assert e.value.field == "actuated[0]"


def test_unknown_root_suggests():
    with pytest.raises(InputError) as e:
        load("root: plam\n")
    assert e.value.field == "root" and "palm" in str(e.value)
