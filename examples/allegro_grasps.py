"""Compute the bundled Allegro right-hand grasps of a cylinder from the link geometry.

Each finger closes joint by joint (proximal, middle, distal): every joint turns
from its open position until its link's collision shape touches the cylinder
(bisection on the signed distance from coal), so the links really lie on the
cylinder surface. Then ``powergrasp contacts`` finds the touching links and
writes the contacts file, and the settings shared by both grasps (friction,
force limits, the cylinder's weight, a load history and the controller) are
appended. Run from the repository root:

    PYTHONPATH=src:cli python examples/allegro_grasps.py

Power grasp: the cylinder (axis along the hand's y axis) lies against the
palm's front face; index, middle and ring curl over it from above (proximal,
middle and distal links touch) and the thumb, fully opposed (joint_12.0 near
its upper limit), wraps it from below with its two last links. Without the
thumb every contact lies on one half of the cylinder and the grasp has no
strictly feasible forces (see the README, "The bundled Allegro grasps").

Fingertip grasp: the same cylinder further out, held by the fingertips of
index, middle and ring from above and the thumb tip from below.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np

from powergrasp.contact_search import Primitive, find_contacts, pose_matrix
from powergrasp.loading import load_hand

HAND = "allegro_right_hand"
RADIUS, LENGTH = 0.04, 0.2  # m
CENTER_Z = -0.005  # m, the cylinder's axis height in the power grasp (palm top at z = 0)
PALM_FRONT = 0.0111  # x of the palm's front face (collision box), m
POWER_THUMB = (1.39, 0.9)  # joint_12.0 (opposition, upper limit 1.396), joint_13.0 (rotation)

MASS, GRAVITY = 0.3, 9.81  # kg, m/s^2: the cylinder's weight 2.943 N
SETTINGS = f"""\
# --- settings appended by examples/allegro_grasps.py (identical in allegro_power.yaml and
# allegro_fingertip.yaml, so the two grasps are comparable) ---
# mu 0.8: rubber-padded links; f_min 0.2 N (keep every contact loaded); f_max 10 N (a moderate force
# for the Allegro's links). K uniform: a scalar K changes nothing (it scales K D and K G^T alike).
defaults: {{mu: 0.8, f_min: 0.2, f_max: 10.0, stiffness: 1.0}}
load:            # the cylinder's weight: {MASS} kg x {GRAVITY} m/s^2 = {MASS * GRAVITY:.3f} N along -y of the hand
  force: [0, {-MASS * GRAVITY:.4g}, 0]   # (palm vertical, index finger up: a bottle held upright)
history:         # `powergrasp simulate`: 50 % more weight at t = 0.5 s (it is being filled), then shaken
  - {{kind: step, time: 0.5, force: [0, {-0.5 * MASS * GRAVITY:.4g}, 0]}}
  - {{kind: sine, start: 1.0, end: 2.0, period: 0.5, force: [0, 0, 1.5]}}   # 1.5 N up and down at 2 Hz
controller:
  method: newton
  zeta: 20         # [1/s]
  dt: 0.01
  duration: 2.0
  y0: auto
  compensation: servo
"""


def signed_distance(hand, q, links, obj):
    _, _, nearest = find_contacts(hand, q, obj, -np.inf, links=links)
    return nearest[1]


def close_joint(hand, values, joint, links, obj, lo, hi, tol=1e-7):
    """Turn ``joint`` from ``lo`` toward ``hi`` until one of ``links`` touches ``obj`` (bisection)."""
    def d(theta):
        v = dict(values, **{joint: theta})
        q, _ = hand.configuration(v)
        return signed_distance(hand, q, links, obj)

    grid = np.linspace(lo, hi, 60)
    prev = grid[0]
    if d(prev) <= 0:
        raise RuntimeError(f"{links} already touch at {joint} = {lo}")
    for th in grid[1:]:
        if d(th) <= 0:
            a, b = prev, th
            while b - a > tol:
                mid = 0.5 * (a + b)
                a, b = (mid, b) if d(mid) > 0 else (a, mid)
            return b
        prev = th
    raise RuntimeError(f"{links} never touch the object for {joint} in [{lo}, {hi}]")


def finger_links(f, k):
    """Links of joint 4f+k (k = 3: the distal link and its tip sphere)."""
    return [f"link_{4 * f + k}.0"] + ([f"link_{4 * f + 3}.0_tip"] if k == 3 else [])


def power_configuration(hand, obj, thumb=POWER_THUMB):
    """Index, middle, ring close joint by joint; the thumb opposes, then closes joints 14 and 15."""
    values = {}
    for f in (0, 1, 2):  # index, middle, ring: joints 4f+1 .. 4f+3
        for k in (1, 2, 3):
            j = f"joint_{4 * f + k}.0"
            values[j] = close_joint(hand, values, j, finger_links(f, k), obj, 0.0, hand.joint(j).upper)
    if thumb is None:  # the thumb stays open (the previously bundled, infeasible grasp)
        return values
    values["joint_12.0"], values["joint_13.0"] = thumb
    for j, links in (("joint_14.0", ["link_14.0"]), ("joint_15.0", ["link_15.0", "link_15.0_tip"])):
        values[j] = close_joint(hand, values, j, links, obj, hand.joint(j).lower, hand.joint(j).upper)
    return values


def write(values, obj_pose, out, links):
    conf = ",".join(f"{k}={v:.9g}" for k, v in values.items())
    pose = " ".join(f"{x:.9g}" for x in obj_pose)
    cmd = [sys.executable, "-m", "powergrasp_cli", "contacts", HAND, "--object", "cylinder", "--size",
           f"{RADIUS} {LENGTH}", "--pose", pose, "--configuration", conf, "--tol", "1e-5",
           "--one-point", "-o", out, "--force"]
    cmd += ["--links", ",".join(links)] if links else []
    print(" ".join(cmd[1:]))
    subprocess.run(cmd, check=True)
    with open(out, "a", encoding="utf-8") as fh:
        fh.write(SETTINGS)


def fingertip_grasp(hand, center, bend, thumb):
    """Fingertips of index, middle, ring from above, thumb tip from below (cylinder axis along y)."""
    pose = [center[0], 0.0, center[1], -np.pi / 2, 0.0, 0.0]
    obj = Primitive("cylinder", (RADIUS, LENGTH), pose_matrix(pose))
    values = {}
    for f in (0, 1, 2):
        values[f"joint_{4 * f + 1}.0"] = bend[0]
        values[f"joint_{4 * f + 2}.0"] = bend[1]
        j = f"joint_{4 * f + 3}.0"
        values[j] = close_joint(hand, values, j, [f"link_{4 * f + 3}.0_tip"], obj, -0.2, hand.joint(j).upper)
    values["joint_12.0"], values["joint_13.0"], values["joint_15.0"] = thumb
    values["joint_14.0"] = close_joint(hand, values, "joint_14.0", ["link_15.0_tip"], obj, -0.189, 1.644)
    return values, pose, obj


FINGERTIP = dict(center=(0.095, 0.025), bend=(0.5, 0.5), thumb=(1.396, 0.8, 0.9))


def power_pose():
    return [PALM_FRONT + RADIUS, 0.0, CENTER_Z, -np.pi / 2, 0.0, 0.0]


if __name__ == "__main__":
    hand = load_hand(HAND)
    pose = power_pose()
    obj = Primitive("cylinder", (RADIUS, LENGTH), pose_matrix(pose))
    v = power_configuration(hand, obj)
    write(v, pose, "contacts/allegro_power.yaml", [])
    v, pose, _ = fingertip_grasp(hand, **FINGERTIP)
    write(v, pose, "contacts/allegro_fingertip.yaml", [])
