"""The cheaper batch row (issue 13) gives the numbers of the general paths: the loader's grasp (its K not checked
again) equals Grasp.from_arrays' and the public path still refuses a bad K; the point Jacobians (frame ids kept per
hand) equal an independent computation and finite differences of the points' motion, and an unknown link is still
an InputError; the mesh search's all-shapes-at-once query answers as MeshObject.nearest does shape by shape; a
row's found contacts read alone give the spec of a full parse; the joints and links below a root are kept per hand."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT
from powergrasp.errors import InputError
from powergrasp.grasp import Grasp
from powergrasp.loading import build_grasp, load_hand
from powergrasp.spec import parse_document, with_contacts

DATASET = Path(os.environ.get("POWERGRASP_DEXGRASPNET", ROOT.parent / "shared" / "datasets" / "dexgraspnet_shadow"))
HAND = DATASET / "hand" / "shadow_hand_dexgraspnet.urdf"
needs_dataset = pytest.mark.skipif(not (DATASET / "grasps.jsonl").is_file(), reason="shared dataset not present")

DOC = {"configuration": {"joint_1.0": 0.4, "joint_2.0": 0.7, "joint_13.0": 0.9},
       "defaults": {"mu": 0.4, "stiffness": [1.0, 2.0, 3.0]}, "load": {"force": [0, 0, -1], "moment": [0, 0.01, 0]},
       "hand_pose": [0.01, -0.02, 0.03, 0.3, -0.2, 0.1], "object": {"origin": [0.05, 0, 0]},
       "contacts": [{"link": "link_3.0", "point": [0.06, 0.05, 0.03], "normal": [0.0, 3.0, 4.0]},
                    {"link": "link_2.0", "point": [0.0, 0.0, 0.02], "normal": [1, 0, 0], "frame": "link",
                     "stiffness": [[2.0, 0.3, 0.0], [0.3, 1.0, 0.1], [0.0, 0.1, 4.0]]},
                    {"link": "link_15.0", "point": [0.04, -0.03, 0.01], "normal": [0.2, 0.9, -0.1], "stiffness": 7.5},
                    {"link": "palm_link", "point": [0.01, 0.0, -0.005], "normal": [1, 0, 0.001]}]}


def test_the_loaders_grasp_equals_from_arrays_and_the_public_path_still_checks_k():
    hand = load_hand("allegro_right_hand")
    g = build_grasp(hand, parse_document(json.loads(json.dumps(DOC)), "t.yaml", "/")).grasp
    ref = Grasp.from_arrays(g.points, g.normals, g.D, g.K, mu=g.mu, f_min=g.f_min, f_max=g.f_max, origin=g.origin,
                            load=g.load, contact_names=g.contact_names, links=g.links, joint_names=g.joint_names)
    for name in ("points", "normals", "D", "K", "mu", "f_min", "f_max", "origin", "load"):
        assert np.array_equal(getattr(g, name), getattr(ref, name)), name  # the same bits: K was symmetric already
    assert np.array_equal(g.K, g.K.T) and np.linalg.eigvalsh(g.K).min() > 0
    assert np.array_equal(g.K[3:6, 3:6], [[2.0, 0.3, 0.0], [0.3, 1.0, 0.1], [0.0, 0.1, 4.0]])
    assert not g.K.flags.writeable
    n = g.n
    bad = np.array(g.K)
    bad[0, 1] += 0.5
    with pytest.raises(ValueError, match="symmetric"):
        Grasp.from_arrays(g.points, g.normals, g.D, bad)
    with pytest.raises(ValueError, match="positive definite"):
        Grasp.from_arrays(g.points, g.normals, g.D, -np.eye(3 * n))
    with pytest.raises(ValueError, match="shape"):
        Grasp._from_read(g.points, g.normals, g.D, np.eye(3 * n - 1), mu=0.5, f_min=0.1, f_max=1.0, origin=(0, 0, 0),
                         load=None, contact_names=None, links=None, joint_names=None, meta=None, tau_max=None)


def _jacobians_by_frames(hand, q, links, points):
    """Each point's Jacobian from Pinocchio's WORLD frame Jacobian of its link: v_p = v_O + omega x p (written
    independently of Hand.point_jacobians' LOCAL_WORLD_ALIGNED route)."""
    import pinocchio as pin

    model, data = hand.model, hand.model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    rows = []
    for link, p in zip(links, points):
        fid = [k for k, f in enumerate(model.frames) if f.name == link and f.type == pin.FrameType.BODY][0]
        J = np.asarray(pin.getFrameJacobian(model, data, fid, pin.WORLD))
        rows.append(J[:3] + np.cross(J[3:].T, p).T)
    return np.vstack(rows)


@pytest.mark.parametrize("name", ["allegro_right_hand", str(ROOT / "tests" / "data" / "arm_pushers.urdf"),
                                  str(ROOT / "tests" / "data" / "fig6_two_fingers.xml")])
def test_point_jacobians_equal_an_independent_computation_and_finite_differences(name):
    import pinocchio as pin

    hand = load_hand(name)
    rng = np.random.default_rng(5)
    links = list(rng.choice(hand.links, 9)) + [hand.links[-1]] * 2  # a link twice: one Jacobian, two points
    points = rng.standard_normal((len(links), 3)) * 0.05
    for _ in range(3):
        q = pin.randomConfiguration(hand.model, -np.ones(hand.model.nq), np.ones(hand.model.nq))
        J = hand.point_jacobians(q, links, points)
        ref = _jacobians_by_frames(hand, q, links, points)
        assert np.allclose(J, ref, rtol=0, atol=1e-12 * max(1.0, np.abs(ref).max()))
        # finite differences: each point moved with its link
        model, data = hand.model, hand.model.createData()
        pin.framesForwardKinematics(model, data, q)
        fids = [hand._frame_id(link) for link in links]
        local = [data.oMf[f].actInv(p) for f, p in zip(fids, points)]
        h = 1e-6
        for k in range(model.nv):
            dv = np.zeros(model.nv)
            dv[k] = h
            moved = []
            for s in (1.0, -1.0):
                pin.framesForwardKinematics(model, data, pin.integrate(model, q, s * dv))
                moved.append(np.concatenate([data.oMf[f].act(x) for f, x in zip(fids, local)]))
            assert np.allclose((moved[0] - moved[1]) / (2 * h), J[:, k], atol=1e-7)
    with pytest.raises(InputError, match="unknown link 'no_such_link'"):
        hand.point_jacobians(pin.neutral(hand.model), [links[0], "no_such_link"], np.zeros((2, 3)))
    assert hand._frame_id(links[0]) == hand.model.getFrameId(links[0], pin.FrameType.BODY)


def test_joints_and_links_below_a_root_are_kept_and_unknown_roots_still_refused():
    hand = load_hand("allegro_right_hand")
    links = hand.links_below("link_1.0")
    assert links is hand.links_below("link_1.0") and set(links) >= {"link_1.0", "link_2.0", "link_3.0"}
    assert "link_5.0" not in links and hand.joints_below("link_1.0") == ("joint_2.0", "joint_3.0")
    with pytest.raises(InputError, match="unknown link"):
        hand.joints_below("no_link")


def test_found_contacts_read_alone_give_the_spec_of_a_full_parse():
    doc = json.loads(json.dumps(DOC))
    contacts = doc.pop("contacts")
    first = parse_document(doc, "t.jsonl: row 2", "/", contacts_required=False)
    doc["contacts"] = contacts
    full, fast = parse_document(doc, "t.jsonl: row 2", "/"), with_contacts(first, doc)
    for f in ("source", "configuration", "actuated", "origin", "warnings", "root", "transmission", "object",
              "hand_pose", "hand", "torque_limits", "raw"):
        assert getattr(fast, f) == getattr(full, f), f
    assert np.array_equal(fast.load, full.load) and len(fast.contacts) == len(full.contacts) == 4
    for x, y in zip(fast.contacts, full.contacts):
        assert (x.name, x.link, x.point, x.normal, x.frame, x.mu, x.f_min, x.f_max, x.index, x.snap) == \
            (y.name, y.link, y.point, y.normal, y.frame, y.mu, y.f_min, y.f_max, y.index, y.snap)
        assert np.array_equal(x.stiffness, y.stiffness) and all(type(v) is float for v in x.point + x.normal)
    assert any("not a unit vector" in w for w in fast.warnings)
    import dataclasses

    from powergrasp.spec import ContactSpec

    c = fast.contacts[1]  # built without ContactSpec.__init__: every field set, equal to the constructor's
    assert sorted(vars(c)) == sorted(f.name for f in dataclasses.fields(ContactSpec))
    rebuilt = ContactSpec(**{f.name: getattr(c, f.name) for f in dataclasses.fields(ContactSpec)})
    assert repr(rebuilt) == repr(c) and hash(c.name) == hash(rebuilt.name)
    doc["contacts"] = contacts + [dict(contacts[0], name="c1")]  # c1 twice: the same refusal as a full parse
    with pytest.raises(InputError) as e_full:
        parse_document(doc, "t.jsonl: row 2", "/")
    with pytest.raises(InputError) as e_fast:
        with_contacts(first, doc)
    assert e_full.value.one_line() == e_fast.value.one_line()


def test_half_extents_of_many_shapes_equal_half_extent_one_by_one():
    from powergrasp.mesh import half_extent, half_extents
    from powergrasp.urdf_xml import origin_matrix

    rng = np.random.default_rng(2)
    R = np.array([origin_matrix((0, 0, 0), rng.uniform(-3, 3, 3))[:3, :3] for _ in range(6)])
    verts = [rng.standard_normal((int(rng.integers(4, 30)), 3)) for _ in range(6)]
    for kind, sizes in (("sphere", rng.uniform(0.1, 1, (6, 1))), ("box", rng.uniform(0.1, 1, (6, 3))),
                        ("cylinder", rng.uniform(0.1, 1, (6, 2))), ("mesh", None)):
        many = half_extents(kind, sizes, R, verts if kind == "mesh" else None)
        for k in range(6):
            one = half_extent(kind, () if sizes is None else sizes[k], R[k], verts[k] if kind == "mesh" else None)
            assert np.allclose(many[k], one, rtol=1e-15, atol=0)
        # an independent bound: the box holds the rotated shape's corners / vertices
        if kind == "box":
            corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
            for k in range(6):
                pts = (corners * (0.5 * sizes[k])) @ R[k].T
                assert np.allclose(np.abs(pts).max(axis=0), many[k])
        if kind == "mesh":
            for k in range(6):
                assert np.allclose(np.abs(verts[k] @ R[k].T).max(axis=0), many[k])
    assert np.all(np.isinf(half_extents("mesh", None, R, None)))


@needs_dataset
def test_the_worker_keeps_the_shapes_below_its_root():
    from powergrasp.batch import make_job
    from powergrasp.batch.worker import context

    job = make_job(HAND, {"root": "robot0:palm", "load": {"force": [0, 0, -1]}}, folder=str(DATASET), tol=2e-3)
    ctx = context(job)
    shapes, geoms = ctx.shapes_below("robot0:palm")
    assert ctx.shapes_below("robot0:palm")[0] is shapes and len(shapes) == len(geoms)
    below = set(ctx.hand.links_below("robot0:palm"))
    every, _ = ctx.shapes()
    assert [s for s in every if s.link in below] == shapes and ctx.shapes_below(None)[0] is every
