"""The batch's fast paths give the numbers of the plain ones: a row parsed with its settings' spec equals a full
parse (messages too), the reader's plain-number shortcuts equal the general rule, the mesh search's broad phases
(bounding balls of all shapes at once, a link mesh's ball against each body) never drop a shape the exact box test
keeps, and a chunk shared by the workers is written as the chunk."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT
from powergrasp.errors import InputError
from powergrasp.spec import _Reader, parse_document

DATASET = Path(os.environ.get("POWERGRASP_DEXGRASPNET", ROOT.parent / "shared" / "datasets" / "dexgraspnet_shadow"))
HAND = DATASET / "hand" / "shadow_hand_dexgraspnet.urdf"
needs_dataset = pytest.mark.skipif(not (DATASET / "grasps.jsonl").is_file(), reason="shared dataset not present")

SETTINGS = {"root": "palm_link", "actuated": ["joint_1.0", "joint_2.0"], "transmission": [[1.0], [0.5]],
            "defaults": {"mu": 0.4, "f_min": 0.2, "stiffness": [1.0, 2.0, 3.0]},
            "torque_limits": {"s1": 2.0}, "hand": {"name": "allegro"}, "load": {"force": [0, 0, -1]},
            "configuration": {"joint_0.0": 0.1}}
ROW = {"configuration": {"joint_1.0": 0.3, "joint_0.0": 0.2}, "object": {"origin": [0.01, 0.0, 0.02]},
       "hand_pose": [0.0, 0.1, 0.0, 0.0, 0.2, 0.0],
       "contacts": [{"name": "tip", "link": "link_3.0", "point": [0.01, 0.0, 0.02], "normal": [0.0, 3.0, 4.0], "mu": 0.3},
                    {"link": "link_2.0", "point": [0, 1, 2], "normal": [1, 0, 0], "frame": "link",
                     "stiffness": [[2, 0, 0], [0, 2, 0], [0, 0, 2]]}]}


def _merged(row: dict) -> dict:
    """The worker's merge of a row over the settings (:func:`powergrasp.batch.worker._document`)."""
    doc = json.loads(json.dumps(SETTINGS))
    doc["configuration"] = {**doc["configuration"], **row.get("configuration", {})}
    for k in ("hand_pose", "object", "contacts", "load"):
        if row.get(k) is not None:
            doc[k] = row[k]
    return doc


def _same_spec(a, b) -> None:
    assert a.warnings == b.warnings and a.configuration == b.configuration and a.origin == b.origin
    assert (a.actuated, a.root, a.torque_limits, a.hand, a.hand_pose, a.object) == \
        (b.actuated, b.root, b.torque_limits, b.hand, b.hand_pose, b.object)
    assert np.array_equal(a.transmission.matrix, b.transmission.matrix) and a.transmission.actuators == b.transmission.actuators
    assert np.array_equal(a.load, b.load)
    assert len(a.contacts) == len(b.contacts)
    for x, y in zip(a.contacts, b.contacts):
        assert (x.name, x.link, x.frame, x.mu, x.f_min, x.f_max, x.index, x.snap) == \
            (y.name, y.link, y.frame, y.mu, y.f_min, y.f_max, y.index, y.snap)
        assert x.point == y.point and x.normal == y.normal and np.array_equal(x.stiffness, y.stiffness)


def test_a_row_parsed_with_its_settings_spec_equals_a_full_parse():
    settings = parse_document(json.loads(json.dumps(SETTINGS)), "settings.yaml", "/", contacts_required=False)
    full = parse_document(_merged(ROW), "t.jsonl: row 3", "/")
    fast = parse_document(_merged(ROW), "t.jsonl: row 3", "/", settings=settings)
    _same_spec(full, fast)
    assert any("not a unit vector" in w for w in fast.warnings)  # normal [0, 3, 4]: warned, as before
    # the same first error, with the same message, for faults of the row's own fields
    bad = [{"configuration": {"joint_1.0": float("nan")}}, {"object": {"origin": [0, 0]}},
           {"hand_pose": [0, 0, 0, 0, 0, "x"]}, {"load": {"force": [1, 2]}},
           {"contacts": [{**ROW["contacts"][0], "normal": [0, 0, 0]}]},
           {"contacts": [{**ROW["contacts"][0], "point": [1e16, 0, 0]}]},
           {"contacts": [{**ROW["contacts"][0], "point": [10**16, 0, 0]}]},
           {"contacts": [{**ROW["contacts"][0], "point": [True, 0, 0]}]},
           {"contacts": [ROW["contacts"][0], ROW["contacts"][0]]}, {"contacts": []}]
    for patch in bad:
        row = {**ROW, **patch}
        with pytest.raises(InputError) as e_full:
            parse_document(_merged(row), "t.jsonl: row 3", "/")
        with pytest.raises(InputError) as e_fast:
            parse_document(_merged(row), "t.jsonl: row 3", "/", settings=settings)
        assert e_full.value.one_line() == e_fast.value.one_line(), patch


def test_plain_numbers_shortcut_equals_the_number_rule_bit_for_bit():
    rd = _Reader("x")
    rng = np.random.default_rng(3)
    for _ in range(2000):
        v = [float(x) for x in rng.standard_normal(3) * 10.0 ** rng.integers(-12, 12)]
        if rng.random() < 0.2:
            v[int(rng.integers(3))] = int(rng.integers(-5, 5))
        general = np.array([rd.number(x, "f") for x in v])
        assert np.array_equal(rd.vector(v, "f", 3), general)
        if np.abs(general).max() == 0:
            continue
        # the normalisation written as before (np.linalg.norm twice): the same bits, the same refusal
        big = float(np.abs(general).max())
        u = general / big
        assert big * float(np.linalg.norm(general / big)) == big * math.sqrt(u.dot(u))
        if big * float(np.linalg.norm(general / big)) < 1e-9:
            with pytest.raises(InputError, match="is zero"):
                rd.direction(v, "f")
        else:
            assert np.array_equal(rd.direction(v, "f"), u / np.linalg.norm(u))


@needs_dataset
def test_mesh_broad_phases_keep_every_shape_the_exact_test_keeps():
    """MeshObject.candidates never drops a (shape, body) pair whose exact box gap is within reach; the balls of the
    link meshes change no contact, and when nothing touches, the same nearest link is named. MeshObject.nearest_many
    (every shape's box against every body's at once, find_contacts' query) answers, shape by shape, what
    MeshObject.nearest answers (the same distance, witness points and normal)."""
    from powergrasp.contact_search import _half, _mesh_candidates, _radius, _stacked, find_contacts, link_placements
    from powergrasp.contact_search import pose_matrix
    from powergrasp.geometry import coal_geometry, link_shapes
    from powergrasp.loading import load_hand
    from powergrasp.mesh import MeshObject, mesh_shape
    from powergrasp.urdf_xml import origin_matrix

    hand = load_hand(HAND)
    shapes, _ = link_shapes(hand.urdf)
    geoms = [coal_geometry(s) for s in shapes]
    rows = [json.loads(x) for x in (DATASET / "grasps.jsonl").read_text().splitlines()[::9]]
    meshes: dict = {}
    for row in rows:
        o = row["object"]
        key = (o["mesh"], o["scale"])
        if key not in meshes:
            meshes[key] = mesh_shape(DATASET / o["mesh"], o["scale"])
        obj = MeshObject(meshes[key], pose_matrix(o["pose"]))
        q, _ = hand.configuration(row["configuration"])
        hp = row["hand_pose"]
        T = origin_matrix(hp[:3], hp[3:])
        for reach in (2e-3, 2e-2):
            pl = link_placements(hand, q, {s.link for s in shapes}, T)
            keep = _mesh_candidates(obj, shapes, pl, reach)
            P = obj.pose
            for k, s in enumerate(shapes):  # the exact test of MeshObject.nearest, written out
                R, p = pl[s.link]
                Rw, tw = R @ s.geometry.origin[:3, :3], R @ s.geometry.origin[:3, 3] + p
                c = P[:3, :3].T @ (tw - P[:3, 3])
                a = _half(s)(P[:3, :3].T @ Rw)
                sh = obj.shape
                gaps = np.sqrt((np.maximum(0.0, np.maximum(sh.lo - (c + a), (c - a) - sh.hi)) ** 2).sum(axis=1))
                assert np.all(keep[k][gaps <= reach]), (s.link, gaps, keep[k])
            Rw = np.array([pl[s.link][0] @ s.geometry.origin[:3, :3] for s in shapes])
            tw = np.array([pl[s.link][0] @ s.geometry.origin[:3, 3] + pl[s.link][1] for s in shapes])
            balls = [_radius(s) if s.geometry.kind == "mesh" else None for s in shapes]
            many = obj.nearest_many(geoms, Rw, tw, _stacked(shapes).halves, reach, keep=keep, balls=balls,
                                    points_within=reach)
            for k, s in enumerate(shapes):
                one = obj.nearest(geoms[k], Rw[k], tw[k], _half(s), reach, bodies=np.flatnonzero(keep[k]),
                                  ball=balls[k], points_within=reach) if keep[k].any() else None
                if one is None or many[k] is None:
                    assert one is None and many[k] is None, s.link
                    continue
                assert many[k][0] == one[0] and all((a is None and b is None) or np.array_equal(a, b)
                                                    for a, b in zip(many[k][1:], one[1:])), s.link
        fast = find_contacts(hand, q, obj, 2e-3, hand_pose=T, shapes=shapes, geometries=geoms, near_misses=False)
        slow = find_contacts(hand, q, obj, 2e-3, hand_pose=T, shapes=shapes, geometries=geoms, near_misses=False,
                             _balls=False)
        assert [(c.link, c.point.tolist(), c.normal.tolist(), c.distance) for c in fast[0]] == \
            [(c.link, c.point.tolist(), c.normal.tolist(), c.distance) for c in slow[0]]
        assert fast[1:] == slow[1:]
        far = T.copy()
        far[0, 3] += 0.5  # nothing touches: the nearest link comes from the exact search
        nf = find_contacts(hand, q, obj, 2e-3, hand_pose=far, shapes=shapes, geometries=geoms, near_misses=False)
        ns = find_contacts(hand, q, obj, 2e-3, hand_pose=far, shapes=shapes, geometries=geoms, near_misses=False,
                           _balls=False)
        assert nf[0] == ns[0] == [] and nf[2] == ns[2]


def test_a_chunk_shared_by_the_workers_is_its_rows_in_order():
    from powergrasp.batch.engines import pieces

    rows = list(range(17))
    for workers in (1, 2, 3, 5, 40):
        parts = pieces(100, rows, workers)
        assert len(parts) <= workers and all(len(r) >= 1 for _, r in parts)
        assert [x for _, r in parts for x in r] == rows
        assert [s for s, _ in parts] == [100 + sum(len(r) for _, r in parts[:i]) for i in range(len(parts))]
    assert pieces(0, [], 2) == [(0, [])]


def test_auto_is_decided_once_for_the_whole_batch(monkeypatch):
    """Every worker of a batch gets the same named backend: ``auto`` (or unset) becomes numba when it can be imported,
    else numpy, in the job itself; a named backend stays; a bad environment value is exit 2 naming the variable."""
    from powergrasp.backend import ENV, numba_available
    from powergrasp.batch import make_job

    settings = {"load": {"force": [0, 0, -1]}}
    fig6 = str(ROOT / "urdf" / "fig6_two_fingers.urdf")
    expected = "numba" if numba_available() else "numpy"
    monkeypatch.delenv(ENV, raising=False)
    for asked in (None, "auto", " AUTO "):
        assert make_job(fig6, settings, backend=asked).backend == expected, asked
    assert make_job(fig6, settings, backend="numpy").backend == "numpy"
    monkeypatch.setenv(ENV, "numpy")
    assert make_job(fig6, settings).backend == "numpy"  # the environment's choice, decided here too
    monkeypatch.setenv(ENV, "fortran")
    with pytest.raises(InputError) as e:
        make_job(fig6, settings)
    assert ENV in str(e.value.field)
    with pytest.raises(InputError):
        make_job(fig6, settings, backend="fortran")
