"""Contact models in the contacts file (issue 12, file side): ``model:``, ``mu_torsion``, the stiffness forms, and the
grasp the reader builds (D's rows through the links' angular Jacobians, K's blocks in the layout's order).

The numbers are checked against computations written here: the torsion row of D against central differences of
Pinocchio's forward kinematics (the link's rotation about the contact normal per unit joint motion), G against its
columns written out, K against its blocks, a placed hand against the rigid motion of the unplaced one's rows.
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from powergrasp import analyze, build_grasp, parse_spec
from powergrasp.contact_models import wrench_basis
from powergrasp.errors import InputError
from powergrasp.hand import Hand
from powergrasp.loading import load_hand
from powergrasp.spec import parse_document
from powergrasp.urdf_xml import origin_matrix
from powergrasp.yamlio import read_yaml

from conftest import CONTACTS, FIG1, FIG1_DT, FIG1_K, FIG6
from powergrasp_cli.common import fmt_vec
from test_hardening_urdf import chain_urdf, write

FIG6_URDF, FIG6_YAML = FIG6
ALLEGRO_YAML = CONTACTS / "allegro_power.yaml"

# fig. 6's hand with contacts in link frames (they move with the links and with a hand_pose)
LINK_FRAME = """
configuration: {joint1: 0.31, joint2: -0.42, joint3: 0.77, joint4: -0.2, joint5: 0.5, joint6: -0.9}
defaults: {mu_torsion: 0.3}
contacts:
  - {name: a, link: f1_proximal, point: [0.1, 0.2, 1.3], normal: [1, 0, 0.5], model: soft, stiffness: [1, 2, 3, 0.5]}
  - {name: b, link: f1_middle, point: [1.0, -0.1, 0.4], normal: [0, 0.6, 0.8], model: frictionless, stiffness: 7}
  - {name: c, link: f1_distal, point: [0.3, 0.1, -0.8], normal: [-1, 0.5, 0], model: soft, mu_torsion: 0.05}
  - {name: d, link: f2_distal, point: [0.2, 0.0, -1.0], normal: [-1, 0.2, 0]}
  - {name: e, link: f2_middle, point: [0.1, 0.3, -0.2], normal: [0.3, -1, 0.2], model: soft}
"""


def _point_version(text: str) -> str:
    """The same file with every contact a point contact (model keys removed, stiffness back to the default)."""
    out = []
    for line in text.splitlines():
        for key in (", model: soft", ", model: frictionless", ", stiffness: [1, 2, 3, 0.5]", ", stiffness: 7",
                    ", mu_torsion: 0.05"):
            line = line.replace(key, "")
        out.append(line)
    return "\n".join(out) + "\n"


def _rotation(hand: Hand, q: np.ndarray, link: str) -> np.ndarray:
    """The link's world rotation at q (Pinocchio forward kinematics)."""
    return hand.link_placement(q, link)[0]


def _torsion_fd(hand: Hand, q0: np.ndarray, link: str, normal: np.ndarray, configs, eps: float) -> np.ndarray:
    """Central differences of the link's rotation about ``normal``: for each column, ``n . log(R(q+) R(q-)^T) / 2 eps``
    (``configs(k, +-eps)``: the configuration moved along column k)."""
    out = []
    for k in range(len(configs)):
        Rp = _rotation(hand, configs[k](+eps), link)
        Rm = _rotation(hand, configs[k](-eps), link)
        out.append(float(np.asarray(normal) @ pin.log3(Rp @ Rm.T)) / (2 * eps))
    return np.array(out)


def _joint_moves(hand: Hand, q0: np.ndarray, names) -> list:
    def move(name):
        idx = hand.joint(name).idx_q

        def at(d):
            q = q0.copy()
            q[idx] += d
            return q
        return at
    return [move(nm) for nm in names]


# ----------------------------------------------------------------------------------------------------------------
# D: the torsion row against forward kinematics, the force rows against the point contact's


@pytest.fixture(scope="module")
def allegro():
    hand = load_hand("allegro_right_hand")
    doc = read_yaml(ALLEGRO_YAML, str(ALLEGRO_YAML))
    base = str(ALLEGRO_YAML.parent)
    point = build_grasp(hand, parse_document(json.loads(json.dumps(doc)), str(ALLEGRO_YAML), base))
    mixed_doc = json.loads(json.dumps(doc))
    mixed_doc["defaults"]["mu_torsion"] = 0.004
    models = {}
    for i, c in enumerate(mixed_doc["contacts"]):
        if i % 3 == 1:
            c["model"] = models[i] = "soft"
        elif i % 3 == 2:
            c["model"] = models[i] = "frictionless"
    mixed = build_grasp(hand, parse_document(mixed_doc, str(ALLEGRO_YAML), base))
    return hand, point, mixed, models


def test_allegro_soft_torsion_row_is_the_rotation_about_the_normal(allegro):
    hand, point, mixed, models = allegro
    g = mixed.grasp
    lay = g.layout
    assert g.models == lay.models and sum(1 for m in g.models if m == "soft") >= 3
    moves = _joint_moves(hand, mixed.q, g.joint_names)
    checked = 0
    for i, model in enumerate(g.models):
        if model != "soft":
            continue
        row = g.D[lay.rows(i)][3]
        fd = _torsion_fd(hand, mixed.q, g.links[i], g.normals[i], moves, 1e-6)
        np.testing.assert_allclose(row, fd, atol=1e-7, err_msg=g.contact_names[i])
        checked += np.abs(fd).max() > 0.1  # the link turns about its normal: not a trivially zero row
    assert checked >= 2


def test_allegro_force_rows_are_the_point_contacts_rows(allegro):
    _hand, point, mixed, models = allegro
    g, gp = mixed.grasp, point.grasp
    lay = g.layout
    assert gp.models == () and gp.D.shape == (3 * gp.n, gp.m)
    assert g.D.shape == (lay.c, gp.m) and lay.c == 3 * g.n + lay.count("soft") - 2 * lay.count("frictionless")
    for i, model in enumerate(g.models):
        rows = g.D[lay.rows(i)]
        Dp = gp.D[3 * i : 3 * i + 3]
        if model == "frictionless":
            assert rows.shape == (1, gp.m)
            np.testing.assert_allclose(rows[0], g.normals[i] @ Dp, rtol=0, atol=1e-15)
        else:
            np.testing.assert_array_equal(rows[:3], Dp)
    # mu: a frictionless contact has none; mu_torsion: the soft contacts' (from defaults), 0 elsewhere
    for i, model in enumerate(g.models):
        assert g.mu[i] == (0.0 if model == "frictionless" else gp.mu[i])
        assert g.mu_torsion[i] == (0.004 if model == "soft" else 0.0)


def test_mimic_folds_the_torsion_row_like_the_force_rows(tmp_path):
    """A serial chain whose joints follow one leader (URDF <mimic>): the soft contact's torsion row is the derivative
    of the link's rotation about the normal as the leader moves its followers."""
    text, expect = chain_urdf(True, False)
    hand = Hand.from_urdf(write(tmp_path, text))
    leader, theta = "j1", 0.4
    contacts = ("defaults: {model: soft, mu_torsion: 0.1}\ncontacts:\n"
                "  - {name: c2, link: l2, point: [-0.2, 0.1, 0.4], normal: [0, 1, 0]}\n"
                "  - {name: c3, link: l3, point: [0.3, -0.1, 0.2], normal: [0.2, 0.3, 1]}\n")
    lg = build_grasp(hand, parse_spec(f"configuration: {{{leader}: {theta}}}\n" + contacts, "c.yaml"))
    g = lg.grasp
    assert g.joint_names == (leader,) and g.D.shape == (8, 1)

    def at(d):
        return hand.configuration({leader: theta + d})[0]
    for i in range(2):
        fd = _torsion_fd(hand, lg.q, g.links[i], g.normals[i], [at], 1e-6)
        np.testing.assert_allclose(g.D[g.layout.rows(i)][3], fd, atol=1e-7)
    assert abs(g.D[7, 0]) > 0.1


def test_transmission_maps_every_row_alike():
    base = parse_spec(LINK_FRAME, "t.yaml")
    S = np.array([[1, 0], [0.5, 0], [0, 1], [0, 0], [0.2, -1], [1, 1]])
    rows = ", ".join(f"[{a:g}, {b:g}]" for a, b in S)
    coupled = parse_spec(f"transmission: {{actuators: [s1, s2], matrix: [{rows}]}}\n" + LINK_FRAME, "t.yaml")
    hand = Hand.from_urdf(FIG6_URDF)
    g0, g1 = build_grasp(hand, base).grasp, build_grasp(hand, coupled).grasp
    assert g1.joint_names == ("s1", "s2") and g1.models == g0.models
    np.testing.assert_allclose(g1.D, g0.D @ S, rtol=0, atol=1e-14)


# ----------------------------------------------------------------------------------------------------------------
# K, G, the hand pose


def test_K_blocks_in_the_layout_order():
    g = build_grasp(Hand.from_urdf(FIG6_URDF), parse_spec(LINK_FRAME, "t.yaml")).grasp
    assert g.models == ("soft", "frictionless", "soft", "point", "soft")
    expect = np.zeros((16, 16))
    expect[0:4, 0:4] = np.diag([1, 2, 3, 0.5])  # a: 4 values
    expect[4, 4] = 7  # b: frictionless, one number
    expect[5:9, 5:9] = np.diag([1, 1, 1, 0.05**2])  # c: defaults' 1.0 on the linear axes, 1.0 mu_torsion^2 torsional
    expect[9:12, 9:12] = np.eye(3)  # d: a point contact
    expect[12:16, 12:16] = np.diag([1, 1, 1, 0.3**2])
    np.testing.assert_array_equal(g.K, expect)
    np.testing.assert_array_equal(g.mu_torsion, [0.3, 0, 0.05, 0, 0.3])


def test_K_from_a_4x4_matrix_and_a_4_vector_default():
    M = [[2, 0.1, 0, 0.01], [0.1, 3, 0, 0], [0, 0, 4, 0], [0.01, 0, 0, 0.002]]
    text = ("configuration: {joint1: 0.3}\ndefaults: {model: soft, mu_torsion: 0.1, stiffness: [5, 6, 7, 0.08]}\n"
            "contacts:\n"
            f"  - {{link: f1_distal, point: [0, 0, -1], normal: [-1, 0, 0], stiffness: {M}}}\n"
            "  - {link: f2_distal, point: [0, 0, -1], normal: [-1, 0, 0]}\n")
    g = build_grasp(Hand.from_urdf(FIG6_URDF), parse_spec(text, "t.yaml")).grasp
    np.testing.assert_array_equal(g.K[:4, :4], M)
    np.testing.assert_array_equal(g.K[4:, 4:], np.diag([5, 6, 7, 0.08]))
    np.testing.assert_array_equal(g.K[:4, 4:], 0)


def test_G_columns_written_out():
    g = build_grasp(Hand.from_urdf(FIG6_URDF), parse_spec("object: {origin: [0.3, -0.2, 0.5]}\n" + LINK_FRAME,
                                                          "t.yaml")).grasp
    o = np.array([0.3, -0.2, 0.5])
    cols = []
    for p, n, model in zip(g.points, g.normals, g.models):
        if model == "frictionless":
            cols.append(np.concatenate([n, np.cross(p - o, n)]))
            continue
        for e in np.eye(3):
            cols.append(np.concatenate([e, np.cross(p - o, e)]))
        if model == "soft":
            cols.append(np.concatenate([np.zeros(3), n]))
    G = np.array(cols).T
    np.testing.assert_allclose(g.G, G, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(g.G, wrench_basis(g.layout, g.points, g.normals, g.origin))


@pytest.mark.parametrize("pose", [[0.4, -1.0, 2.0, 0.3, -0.7, 1.1], [0, 0, 0, 1.2, 0.4, -0.3]])
def test_hand_pose_moves_the_rows_rigidly(pose):
    """A placed hand (frame: link contacts move with it): force rows R D, torsion and normal rows unchanged
    ((R n)^T (R J) = n^T J), the same K; the points and normals are the rigid motion of the unplaced ones."""
    hand = Hand.from_urdf(FIG6_URDF)
    g0 = build_grasp(hand, parse_spec(LINK_FRAME, "t.yaml")).grasp
    g1 = build_grasp(hand, parse_spec(f"hand_pose: {pose}\n" + LINK_FRAME, "t.yaml")).grasp
    T = origin_matrix(pose[:3], pose[3:])
    R, t = T[:3, :3], T[:3, 3]
    np.testing.assert_allclose(g1.points, g0.points @ R.T + t, atol=1e-12)
    np.testing.assert_allclose(g1.normals, g0.normals @ R.T, atol=1e-12)
    lay = g0.layout
    turning = 0
    for i, model in enumerate(g0.models):
        r0, r1 = g0.D[lay.rows(i)], g1.D[lay.rows(i)]
        if model == "frictionless":
            np.testing.assert_allclose(r1, r0, atol=1e-12)
            continue
        np.testing.assert_allclose(r1[:3], R @ r0[:3], atol=1e-12)
        if model == "soft":
            np.testing.assert_allclose(r1[3], r0[3], atol=1e-12)
            turning += np.abs(r0[3]).max() > 0.1  # (a: on the prismatic joint's link, which does not turn)
    assert turning == 2
    np.testing.assert_array_equal(g1.K, g0.K)


def test_hand_pose_torsion_row_against_forward_kinematics():
    pose = [0.4, -1.0, 2.0, 0.3, -0.7, 1.1]
    hand = Hand.from_urdf(FIG6_URDF)
    lg = build_grasp(hand, parse_spec(f"hand_pose: {pose}\n" + LINK_FRAME, "t.yaml"))
    g = lg.grasp
    Rh = origin_matrix(pose[:3], pose[3:])[:3, :3]
    moves = _joint_moves(hand, lg.q, g.joint_names)
    for i, model in enumerate(g.models):
        if model != "soft":
            continue
        # the link's world rotation is Rh R(q): the world rotation increments Rh (R+ R-^T) Rh^T
        fd = [float(g.normals[i] @ (Rh @ pin.log3(_rotation(hand, mv(1e-6), g.links[i])
                                               @ _rotation(hand, mv(-1e-6), g.links[i]).T))) / 2e-6 for mv in moves]
        np.testing.assert_allclose(g.D[g.layout.rows(i)][3], fd, atol=1e-7)


# ----------------------------------------------------------------------------------------------------------------
# The pinch: soft pads resist the torque about the pinch axis


PINCH = """configuration: {{joint1: 0.2, joint2: 0.3, joint4: 0.2, joint5: 0.3}}
object: {{origin: [0, 2, 1]}}
defaults: {{model: {model}, mu_torsion: 0.2}}
contacts:
  - {{name: left, link: f1_distal, frame: world, point: [0, 1.5, 1], normal: [0, 1, 0]}}
  - {{name: right, link: f2_distal, frame: world, point: [0, 3, 1], normal: [0, -1, 0]}}
"""


def test_pinch_rank_G_grows_with_soft_pads():
    hand = Hand.from_urdf(FIG6_URDF)
    gp = build_grasp(hand, parse_spec(PINCH.format(model="point"), "p.yaml")).grasp
    gs = build_grasp(hand, parse_spec(PINCH.format(model="soft"), "p.yaml")).grasp
    ap, as_ = analyze(gp), analyze(gs)
    assert np.linalg.matrix_rank(gp.G) == ap.rank_G == 5
    assert np.linalg.matrix_rank(gs.G) == as_.rank_G == 6
    # the wrench points cannot resist is the moment about the pinch axis (y through the two points)
    w = ap.wrench_null[:, 0]
    np.testing.assert_allclose(abs(w @ [0, 0, 0, 0, 1, 0]), 1, atol=1e-12)
    assert as_.g == gs.c - 6 == 2 and ap.g == gp.c - 5 == 1


# ----------------------------------------------------------------------------------------------------------------
# Point-only files: the grasp of before


def test_point_only_files_give_the_same_grasp_as_before():
    hand = Hand.from_urdf(FIG6_URDF)
    text = FIG6_YAML.read_text()
    explicit = text.replace("stiffness: 1.0}", "stiffness: 1.0, model: point}").replace(
        "normal: [1, 0, 0]}", "normal: [1, 0, 0], model: point}")
    assert explicit.count("model: point") == 3
    g0 = build_grasp(hand, parse_spec(text, str(FIG6_YAML))).grasp
    g1 = build_grasp(hand, parse_spec(explicit, str(FIG6_YAML))).grasp
    for g in (g0, g1):
        assert g.models == () and g.mu_torsion is None and g.layout.uniform
        np.testing.assert_array_equal(g.D, g0.D)
        np.testing.assert_array_equal(g.K, g0.K)
        np.testing.assert_array_equal(g.G, g0.G)
    # the route of before: the point Jacobians' columns and the 3 x 3 blocks
    lg = build_grasp(hand, parse_spec(LINK_FRAME, "t.yaml"))
    pts = build_grasp(hand, parse_spec(_point_version(LINK_FRAME), "t.yaml"))
    cols = [hand.joint(j).idx_v for j in pts.grasp.joint_names]
    J = hand.point_jacobians(pts.q, list(pts.grasp.links), pts.grasp.points)
    np.testing.assert_array_equal(pts.grasp.D, J[:, cols])
    np.testing.assert_array_equal(pts.grasp.K, np.eye(15))
    Jv, Jw = hand.point_jacobians(lg.q, list(lg.grasp.links), lg.grasp.points, angular=True)
    np.testing.assert_array_equal(Jv, J)  # the angular rows come from the same frame Jacobians
    assert Jw.shape == J.shape


def test_bundled_fig1_still_gives_the_printed_D_and_K():
    lg = build_grasp(Hand.from_urdf(FIG1[0]), parse_spec(FIG1[1].read_text(), str(FIG1[1])))
    assert lg.grasp.models == ()
    np.testing.assert_allclose(lg.grasp.D[:, 0], FIG1_DT, atol=1e-12)
    np.testing.assert_array_equal(lg.grasp.K, FIG1_K)


def test_point_jacobians_angular_rows_are_pinocchios():
    hand = Hand.from_urdf(FIG6_URDF)
    q = hand.configuration({"joint2": 0.4, "joint3": -0.3, "joint5": 0.7})[0]
    links = ["f1_distal", "f2_middle", "f1_distal"]
    Jv, Jw = hand.point_jacobians(q, links, np.array([[0.1, 0, 1], [0, 2, 1], [1, 1, 1.0]]), angular=True)
    pin.computeJointJacobians(hand.model, hand.data, q)
    pin.updateFramePlacements(hand.model, hand.data)
    for i, link in enumerate(links):
        fid = hand.model.getFrameId(link)
        J6 = pin.getFrameJacobian(hand.model, hand.data, fid, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_array_equal(Jw[3 * i : 3 * i + 3], J6[3:])


# ----------------------------------------------------------------------------------------------------------------
# The reader: values, defaults, warnings


def _spec(text: str):
    return parse_spec(text, "m.yaml")


C0 = "contacts:\n  - {link: f1_distal, point: [0, 0, 1], normal: [1, 0, 0]"


def test_reader_values_and_defaults():
    s = _spec("defaults: {model: soft, mu_torsion: 0.02, stiffness: 3}\n" + C0 + "}\n"
              "  - {link: f1_distal, point: [0, 0, 1], normal: [1, 0, 0], model: frictionless}\n"
              "  - {link: f1_distal, point: [0, 0, 1], normal: [1, 0, 0], model: point}\n")
    a, b, c = s.contacts
    assert (a.model, a.mu_torsion, b.model, b.mu_torsion, c.model, c.mu_torsion) == (
        "soft", 0.02, "frictionless", None, "point", None)
    np.testing.assert_array_equal(a.stiffness, np.diag([3, 3, 3, 3 * 0.02**2]))  # (torsion: s mu_torsion^2)
    np.testing.assert_array_equal(b.stiffness, [[3.0]])
    np.testing.assert_array_equal(c.stiffness, 3 * np.eye(3))
    assert b.mu == 0.0 and s.warnings == ()


def test_reader_warns_about_ignored_friction():
    s = _spec(C0 + ", model: frictionless, mu: 0.5}\n  - {link: f1_distal, point: [0, 0, 1], normal: [1, 0, 0], "
              "mu_torsion: 0.1}\n")
    assert len(s.warnings) == 2
    assert "contacts[0].mu" in s.warnings[0] and "frictionless" in s.warnings[0]
    assert "contacts[1].mu_torsion" in s.warnings[1] and "soft" in s.warnings[1]


ERRORS = {
    # name: (text, field, words in the message)
    "unknown_model": (C0 + "}\n  - {link: f1_distal, point: [0, 0, 1], normal: [1, 0, 0], model: " + "x" * 90 + "}\n",
                      "contacts[1].model", ("point", "soft", "frictionless")),
    "model_not_text": (C0 + ", model: [soft]}\n", "contacts[0].model", ()),
    "defaults_model": ("defaults: {model: sfot}\n" + C0 + "}\n", "defaults.model", ("soft",)),
    "soft_no_mu_torsion": (C0 + ", model: soft}\n", "contacts[0].mu_torsion", ("missing", "defaults.mu_torsion")),
    "mu_torsion_zero": (C0 + ", model: soft, mu_torsion: 0}\n", "contacts[0].mu_torsion", ("> 0",)),
    "mu_torsion_text": (C0 + ", model: soft, mu_torsion: wide}\n", "contacts[0].mu_torsion", ("number",)),
    "defaults_mu_torsion_negative": ("defaults: {mu_torsion: -1}\n" + C0 + "}\n", "defaults.mu_torsion", ("> 0",)),
    "soft_4x4_not_spd": (C0 + ", model: soft, mu_torsion: 0.1, stiffness: [[1,0,0,0],[0,1,0,0],[0,0,1,2],[0,0,2,1]]}\n",
                         "contacts[0].stiffness", ("positive definite",)),
    "soft_4x4_not_symmetric": (C0 + ", model: soft, mu_torsion: 0.1, stiffness: [[1,0,0,0],[0,1,0,0],[0,0,1,0.5],"
                               "[0,0,0,1]]}\n", "contacts[0].stiffness", ("symmetric",)),
    "soft_4x4_zero_torsion": (C0 + ", model: soft, mu_torsion: 0.1, stiffness: [[1,0,0,0],[0,1,0,0],[0,0,1,0],"
                              "[0,0,0,0]]}\n", "contacts[0].stiffness", ("positive definite",)),
    "soft_3_values": (C0 + ", model: soft, mu_torsion: 0.1, stiffness: [1, 2, 3]}\n", "contacts[0].stiffness",
                      ("4-vector", "torsion")),
    "soft_4_values_negative": (C0 + ", model: soft, mu_torsion: 0.1, stiffness: [1, 2, 3, -1]}\n",
                               "contacts[0].stiffness", ("> 0",)),
    "point_4_values": (C0 + ", stiffness: [1, 2, 3, 4]}\n", "contacts[0].stiffness", ("3-vector", "model: soft")),
    "frictionless_3_values": (C0 + ", model: frictionless, stiffness: [1, 2, 3]}\n", "contacts[0].stiffness",
                              ("one number",)),
    "soft_default_stiffness_3": ("defaults: {stiffness: [1, 2, 3], mu_torsion: 0.1}\n" + C0 + ", model: soft}\n",
                                 "contacts[0].stiffness", ("defaults.stiffness", "4 values")),
    "point_default_stiffness_4": ("defaults: {stiffness: [1, 2, 3, 4]}\n" + C0 + "}\n", "contacts[0].stiffness",
                                  ("defaults.stiffness", "3 values")),
    "frictionless_default_3x3": ("defaults: {stiffness: [[1,0,0],[0,1,0],[0,0,1]]}\n" + C0 + ", model: frictionless}\n",
                                 "contacts[0].stiffness", ("one number",)),
    "defaults_stiffness_5": ("defaults: {stiffness: [1, 2, 3, 4, 5]}\n" + C0 + "}\n", "defaults.stiffness",
                             ("3 or 4 numbers",)),
    "defaults_stiffness_text": ("defaults: {stiffness: stiff}\n" + C0 + "}\n", "defaults.stiffness", ("3x3 or 4x4",)),
    "defaults_4x4_not_spd": ("defaults: {stiffness: [[1,0,0,0],[0,1,0,0],[0,0,1,2],[0,0,2,1]]}\n" + C0 + "}\n",
                             "defaults.stiffness", ("positive definite",)),
}


@pytest.mark.parametrize("case", sorted(ERRORS))
def test_mistakes_are_exit_2_naming_the_file_and_field(cli, tmp_path, case):
    text, field, words = ERRORS[case]
    y = tmp_path / "bad.yaml"
    y.write_text(text)
    r = cli("analyze", FIG6_URDF, y)
    assert r.code == 2, (case, r.err)
    lines = r.err.strip().splitlines()
    assert len(lines) == 1, r.err
    assert str(y) in lines[0] and field in lines[0], (case, r.err)
    for w in words:
        assert w in lines[0], (case, w, r.err)
    with pytest.raises(InputError) as exc:  # the library raises the same, naming the field
        parse_spec(text, "m.yaml")
    assert exc.value.field == field


def test_unknown_model_quotes_at_most_40_characters(cli, tmp_path):
    y = tmp_path / "bad.yaml"
    y.write_text(ERRORS["unknown_model"][0])
    err = cli("analyze", FIG6_URDF, y).err
    assert "contacts[1].model" in err and "x" * 30 in err and "x" * 41 not in err


# ----------------------------------------------------------------------------------------------------------------
# End to end: powergrasp analyze, the schema


MIXED = FIG6_YAML.read_text().replace("stiffness: 1.0}", "stiffness: 1.0, mu_torsion: 0.2}").replace(
    "point: [2, 0, 1], normal: [-1, 0, 0]}", "point: [2, 0, 1], normal: [-1, 0, 0], model: soft}").replace(
    "point: [2, 3, 1], normal: [-1, 0, 0]}", "point: [2, 3, 1], normal: [-1, 0, 0], model: frictionless, stiffness: 2}")


def test_analyze_cli_with_soft_and_frictionless_contacts(cli, tmp_path):
    assert MIXED.count("model:") == 2
    y = tmp_path / "mixed.yaml"
    y.write_text(MIXED)
    r = cli("analyze", FIG6_URDF, y, "--json")
    assert r.code == 0, r.err
    d = json.loads(r.out)
    assert d["models"] == ["point", "soft", "point", "frictionless"] and d["c"] == 11
    assert [c["rows"] for c in d["layout"]] == [[0, 3], [3, 7], [7, 10], [10, 11]]
    assert np.array(d["D"]).shape == (11, 6) and np.array(d["K"]).shape == (11, 11)
    assert np.array(d["K"])[10, 10] == 2
    # the tables: each contact's components (4 for the soft contact, 1 for the frictionless one)
    r = cli("analyze", FIG6_URDF, y)
    assert r.code == 0, r.err
    pf, Er = np.array(d["particular_forces"]), np.array(d["E_readable"])
    for rows in (slice(3, 7), slice(10, 11)):
        assert fmt_vec(pf[rows]) in r.out, (fmt_vec(pf[rows]), r.out)
        assert fmt_vec(Er[rows, 0], 3) in r.out, (fmt_vec(Er[rows, 0], 3), r.out)
    assert "frictionless" in r.out and "m_n" in r.out


def test_schema_accepts_the_models_and_refuses_unknown_ones():
    jsonschema = pytest.importorskip("jsonschema")
    from powergrasp.schema import contacts_schema
    from powergrasp.yamlio import load_yaml

    v = jsonschema.Draft202012Validator(contacts_schema())
    doc = load_yaml(MIXED, "m.yaml")
    doc["contacts"][0]["stiffness"] = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 0.1]]
    doc["contacts"][0]["model"] = "soft"
    doc["defaults"]["model"] = "point"
    assert not list(v.iter_errors(doc))
    parse_document(doc, "m.yaml")  # the reader accepts it too
    doc["contacts"][2]["model"] = "sticky"
    assert list(v.iter_errors(doc))


def test_wide_basis_summary_and_full_with_mixed_models(cli, tmp_path, allegro, monkeypatch):
    """The Allegro grasp with soft and frictionless contacts on a 100-column terminal: the summary's shares are each
    contact's part of |e_k|^2 over all its components, its 'along normals' the force's normal part (computed here),
    and --full prints each contact's own components."""
    from powergrasp.linalg import readable_basis
    from powergrasp_cli.common import out

    _hand, _point, mixed, models = allegro
    doc = read_yaml(ALLEGRO_YAML, str(ALLEGRO_YAML))
    doc["defaults"]["mu_torsion"] = 0.004
    for i, m in models.items():
        doc["contacts"][i]["model"] = m
    y = tmp_path / "mixed.yaml"
    y.write_text(json.dumps(doc))  # (JSON is YAML)
    monkeypatch.setattr(out, "_width", 100)
    g = mixed.grasp
    a = analyze(g)
    lay = g.layout
    Er = readable_basis(a.E)
    assert a.h >= 10
    r = cli("analyze", "allegro_right_hand", y)
    assert r.code == 0, r.err
    assert f"{a.h} modes" in r.out and "…" not in r.out
    col = Er[:, 0]
    energy = np.array([np.sum(col[lay.rows(i)] ** 2) for i in range(g.n)])
    share = energy / energy.sum()
    top = int(np.argmax(share))
    normal = 0.0
    for i, model in enumerate(g.models):
        ti = col[lay.rows(i)]
        normal += ti[0] ** 2 if model == "frictionless" else float(g.normals[i] @ ti[:3]) ** 2
    row = next(line for line in r.out.splitlines() if line.strip("│ ").startswith("e1 "))
    assert f"{g.contact_names[top]} {100 * share[top]:.0f}%" in row, row
    assert row.rstrip(" │").endswith(f"{100 * normal / energy.sum():.0f}%"), row
    full = cli("analyze", "allegro_right_hand", y, "--full")
    assert full.code == 0 and "…" not in full.out
    for k in range(a.h):
        for i in range(g.n):
            assert fmt_vec(Er[lay.rows(i), k], 3) in full.out
