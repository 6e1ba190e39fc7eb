"""Why the thumb-less Allegro power grasp has no strictly feasible forces, and why the thumb fixes it.

Prints, for three grasps of the same cylinder (radius 4 cm, axis along the hand's y axis):

* ``old``: the previously bundled power grasp (cylinder axis at z = -0.015 m, palm + the
  proximal, middle and distal links of index, middle and ring; thumb not used), with its old
  settings (mu 0.7, f_min 0.1 N, f_max 10 N, no load);
* ``no thumb``: the bundled power grasp's finger posture without the thumb's two contacts;
* ``power``: the bundled power grasp (``contacts/allegro_power.yaml``),

the last two with the bundled settings (mu 0.8, f_min 0.2 N, f_max 10 N, 2.943 N of weight along -y).
For each: where the contacts sit around the cylinder (angle phi in the x-z plane, 0 = +x away
from the palm, 90 = +z towards the finger bases), g and h, the best smallest margin (phase 1 of
the optimiser: max over y of min -sigma) when only the controllable internal forces R(E) are
available and when every internal force N(G) were, the smallest friction coefficient for which a
strictly feasible internal force exists (no load, f_min -> 0), and per contact how much of its
normal direction the controllable forces reach (|E^T N_i| / |A^T N_i|, N_i = n_i at contact i).

Run from the repository root:  PYTHONPATH=src:cli python examples/allegro_why.py
"""

from __future__ import annotations

import dataclasses

import numpy as np

from allegro_grasps import HAND, LENGTH, PALM_FRONT, RADIUS, SETTINGS, power_configuration, power_pose
from powergrasp.analysis import analyze
from powergrasp.conic import max_min_margin
from powergrasp.contact_search import Primitive, contacts_document, find_contacts, pose_matrix
from powergrasp.cost import ForceCost
from powergrasp.loading import build_grasp, load_hand
from powergrasp.spec import parse_spec

OLD_SETTINGS = "defaults: {mu: 0.7, f_min: 0.1, f_max: 10.0}\n"
NEW_SETTINGS = SETTINGS.split("history:")[0]  # defaults and load only


def grasp_of(hand, values, pose, settings, drop=()):
    obj = Primitive("cylinder", (RADIUS, LENGTH), pose_matrix(pose))
    q, _ = hand.configuration(values)
    found, _, _ = find_contacts(hand, q, obj, 1e-5)
    found = [f for f in found if f.link not in drop]
    text = contacts_document(found, obj, values) + settings
    return build_grasp(hand, parse_spec(text, "<allegro_why>")).grasp


def with_all_internal(a):
    """The analysis as if every internal force were controllable (E := A, h := g)."""
    return dataclasses.replace(a, E=a.A, h=a.g)


def best_margin(grasp, a, w, **changes):
    g = dataclasses.replace(grasp, **{k: np.full(grasp.n, v) for k, v in changes.items()})
    return max_min_margin(ForceCost(g, dataclasses.replace(a, grasp=g)), w).s


def smallest_mu(grasp, a, hi=5.0):
    """Smallest mu with a strictly feasible internal force (no load, f_min = 1e-6 f_max), bisection."""
    lo = 0.0
    if best_margin(grasp, a, np.zeros(6), mu=hi, f_min=1e-6) <= 0:
        return float("inf")
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if best_margin(grasp, a, np.zeros(6), mu=mid, f_min=1e-6) > 0 else (mid, hi)
    return hi


def report(title, grasp):
    a = analyze(grasp)
    aA = with_all_internal(a)
    w = np.zeros(6) if grasp.load is None else np.asarray(grasp.load)
    fmax = float(grasp.f_max[0])
    c = np.asarray(grasp.origin)
    phi = np.degrees(np.arctan2(grasp.points[:, 2] - c[2], grasp.points[:, 0] - c[0])) % 360
    s = np.sort(phi)
    gaps = np.diff(np.r_[s, s[0] + 360])
    print(f"\n== {title}: n = {grasp.n}, rank G = {a.rank_G}, g = {a.g}, h = {a.h}, g - h = {a.g - a.h}; "
          f"mu = {grasp.mu[0]:g}, f_min = {grasp.f_min[0]:g} N, f_max = {fmax:g} N, load = {np.round(w, 4).tolist()}")
    print(f"   contacts cover phi = {s[(np.argmax(gaps) + 1) % len(s)]:.1f} .. {s[np.argmax(gaps)]:.1f} deg; "
          f"largest free arc {gaps.max():.1f} deg")
    sE, sA = best_margin(grasp, a, w), best_margin(grasp, aA, w)
    print(f"   best smallest margin: controllable R(E) {sE:+.4f} f_max = {sE * fmax:+.3f} N;"
          f"  all of N(G) {sA:+.4f} f_max = {sA * fmax:+.3f} N")
    print(f"   smallest mu with a strictly feasible internal force: R(E) {smallest_mu(grasp, a):.3f}, "
          f"N(G) {smallest_mu(grasp, aA):.3f}")
    print("   contact          phi   |E^T N_i|/|A^T N_i|")
    for i, name in enumerate(grasp.contact_names):
        N = np.zeros(3 * grasp.n)
        N[3 * i:3 * i + 3] = grasp.normals[i]
        ratio = np.linalg.norm(a.E.T @ N) / np.linalg.norm(a.A.T @ N)
        print(f"   {name:14s} {phi[i]:6.1f}   {ratio:.2f}")


if __name__ == "__main__":
    hand = load_hand(HAND)
    old_pose = [PALM_FRONT + RADIUS, 0.0, -0.015, -np.pi / 2, 0.0, 0.0]
    old = power_configuration(hand, Primitive("cylinder", (RADIUS, LENGTH), pose_matrix(old_pose)), thumb=None)
    report("old (thumb not used), old settings", grasp_of(hand, old, old_pose, OLD_SETTINGS))
    report("old (thumb not used), bundled settings", grasp_of(hand, old, old_pose, NEW_SETTINGS))
    pose = power_pose()
    new = power_configuration(hand, Primitive("cylinder", (RADIUS, LENGTH), pose_matrix(pose)))
    report("power posture without the thumb's contacts", grasp_of(hand, new, pose, NEW_SETTINGS, drop=("link_14.0", "link_15.0")))
    report("power (bundled)", grasp_of(hand, new, pose, NEW_SETTINGS))
