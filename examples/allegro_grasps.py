"""Compute the bundled Allegro right-hand grasps of a cylinder from the link geometry.

Each finger closes joint by joint (proximal, middle, distal): every joint turns
from its open position until its link's collision shape touches the cylinder
(bisection on the signed distance from coal), so the links really lie on the
cylinder surface. Then ``powergrasp contacts`` finds the touching links and
writes the contacts file. Run from the repository root:

    PYTHONPATH=src:cli python examples/allegro_grasps.py
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np

from powergrasp.contact_search import Primitive, pose_matrix
from powergrasp.geometry import link_shapes
from powergrasp.loading import load_hand

HAND = "allegro_right_hand"
RADIUS, LENGTH = 0.04, 0.2  # m
CENTER_Z = -0.015  # m, the cylinder's axis height (palm top at z = 0)
PALM_FRONT = 0.0111  # x of the palm's front face (collision box), m


def signed_distance(hand, q, links, obj):
    from powergrasp.contact_search import find_contacts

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


def power_configuration(hand, obj):
    values = {}
    for f in (0, 1, 2):  # index, middle, ring: joints 4f+1 .. 4f+3
        for k in (1, 2, 3):
            j = f"joint_{4 * f + k}.0"
            links = [f"link_{4 * f + k}.0"] + ([f"link_{4 * f + k}.0_tip"] if k == 3 else [])
            values[j] = close_joint(hand, values, j, links, obj, 0.0, hand.joint(j).upper)
    return values


def fingertip_configuration(hand, obj, bend):
    values = {}
    for f in (0, 1, 2):
        values[f"joint_{4 * f + 1}.0"] = bend
        values[f"joint_{4 * f + 2}.0"] = bend
        values[f"joint_{4 * f + 3}.0"] = close_joint(hand, values, f"joint_{4 * f + 3}.0", [f"link_{4 * f + 3}.0_tip"], obj, 0.0, 1.618)
    values["joint_12.0"] = 1.396
    values["joint_13.0"] = 0.6
    values["joint_14.0"] = 0.0
    values["joint_15.0"] = close_joint(hand, values, "joint_15.0", ["link_15.0_tip"], obj, -0.162, 1.719)
    return values


def write(values, obj_pose, out, links):
    conf = ",".join(f"{k}={v:.9g}" for k, v in values.items())
    pose = " ".join(f"{x:.9g}" for x in obj_pose)
    cmd = [sys.executable, "-m", "powergrasp_cli", "contacts", HAND, "--object", "cylinder", "--size",
           f"{RADIUS} {LENGTH}", "--pose", pose, "--configuration", conf, "--tol", "1e-5",
           "-o", out, "--force"]
    cmd += ["--links", ",".join(links)] if links else []
    print(" ".join(cmd[1:]))
    subprocess.run(cmd, check=True)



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


if __name__ == "__main__":
    hand = load_hand(HAND)
    # power grasp: the cylinder (axis along y) lies on the palm's front face
    pose = [PALM_FRONT + RADIUS, 0.0, CENTER_Z, -np.pi / 2, 0.0, 0.0]
    obj = Primitive("cylinder", (RADIUS, LENGTH), pose_matrix(pose))
    v = power_configuration(hand, obj)
    write(v, pose, "contacts/allegro_power.yaml", [])
    # fingertip grasp: the same cylinder further out, held by the four fingertips
    v, pose, _ = fingertip_grasp(hand, **FINGERTIP)
    write(v, pose, "contacts/allegro_fingertip.yaml", [])

