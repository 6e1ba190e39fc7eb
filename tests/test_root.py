"""`root:` picks the hand inside a larger robot; the joints above stay fixed at the configuration."""

import numpy as np
import pytest

from powergrasp.analysis import analyze
from powergrasp.errors import InputError
from powergrasp.hand import Hand
from powergrasp.loading import build_grasp
from powergrasp.models import resolve_hand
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
        np.testing.assert_allclose(np.delete(col, i, axis=0), 0, rtol=1e-5, atol=1e-8,
                                   err_msg=f"column {name} at the other contacts")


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


def test_panda_gripper_on_its_arm(cli, tmp_path):
    """panda: root panda_hand fixes the 7 arm joints; the URDF <mimic> couples the two fingers into one actuator."""
    import json

    conf = "panda_joint4=-1.5,panda_joint6=1.5,panda_finger_joint1=0.02"
    hand = Hand.from_urdf(resolve_hand("panda"))
    q, _ = hand.configuration({"panda_joint4": -1.5, "panda_joint6": 1.5, "panda_finger_joint1": 0.02,
                               "panda_finger_joint2": 0.02})
    tcp = hand.link_placement(q, "panda_hand_tcp")[1]
    out = tmp_path / "panda.yaml"
    r = cli("contacts", "panda", "--object", "sphere", "--size", "0.01998", "--pose", " ".join(map(str, tcp)),
            "--configuration", conf, "--root", "panda_hand", "--tol", "1e-4", "-o", out)
    assert r.code == 0, r.err
    r = cli("analyze", "panda", out, "--json")
    assert r.code == 0, r.err
    d = json.loads(r.out)
    assert sorted(d["links"]) == ["panda_leftfinger", "panda_rightfinger"]
    assert d["joints"] == ["panda_finger_joint1"]  # arm fixed by root, finger 2 folded in by <mimic>
    assert (d["rank_G"], d["g"], d["h"]) == (5, 1, 1)  # the one squeeze, controlled by the one actuator
    D = np.array(d["D"]).reshape(2, 3)
    np.testing.assert_allclose(D[0], -D[1], atol=1e-12)  # the fingers close symmetrically
    assert np.linalg.norm(D[0]) == pytest.approx(1.0)
