"""The contact search's cheap paths give the plain path's bits (issue 13).

``MeshObject.nearest_many`` lends one set of coal objects (placements, results) to every shape's query
(``mesh._Scratch``), ``find_contacts`` takes the link placements as arrays and measures only the link meshes near a
body: each answer must be the bits of the plain search written out here (new coal objects per query, every body in
reach of the shape's box queried, one link at a time), on meshes (convex bodies and a non-convex one: a BVH) and on a
primitive.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from powergrasp.contact_search import Primitive, _stacked, find_contacts, link_placements, pose_matrix
from powergrasp.geometry import LinkShape, coal_geometry, link_shapes
from powergrasp.loading import load_hand
from powergrasp.mesh import MeshObject, MeshShape, _Scratch, half_extent
from powergrasp.urdf_xml import UrdfGeometry

from conftest import CONTACTS

coal = pytest.importorskip("coal")
trimesh = pytest.importorskip("trimesh")
yaml = pytest.importorskip("yaml")


@pytest.fixture(scope="module")
def allegro():
    doc = yaml.safe_load((CONTACTS / "allegro_power.yaml").read_text())
    hand = load_hand("allegro_right_hand")
    q, _ = hand.configuration(doc["configuration"])
    shapes, _ = link_shapes(hand.urdf)
    # and link meshes (BVHs, tested against their balls first): a ball of triangles at the last links' origins,
    # a box of triangles 1 cm off
    for k, link in enumerate(dict.fromkeys(s.link for s in reversed(shapes))):
        if k == 4:
            break
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.012) if k % 2 else \
            trimesh.creation.box((0.02, 0.015, 0.03))
        shapes.append(LinkShape(link, UrdfGeometry(link, "mesh", (1.0, 1.0, 1.0), pose_matrix([0.0, 0.0, 0.01 * k])),
                                mesh))
    return hand, q, doc["object"], shapes, [coal_geometry(s) for s in shapes]


def _objects(o) -> dict:
    """The power grasp's cylinder as a primitive, a triangulated cylinder (one convex body), two boxes side by side
    (two convex bodies) and a ring (non-convex: a BVH)."""
    r, length = o["size"]
    T = pose_matrix(o["pose"])
    two = trimesh.util.concatenate([trimesh.creation.box((r, 2 * r, length)),
                                    trimesh.creation.box((r, 2 * r, length)).apply_translation((1.1 * r, 0, 0))])
    ring = trimesh.creation.annulus(r_min=0.6 * r, r_max=r, height=length, sections=32)
    return {"primitive": Primitive("cylinder", (r, length), T),
            "cylinder": MeshObject(MeshShape.from_trimesh(trimesh.creation.cylinder(radius=r, height=length,
                                                                                    sections=48), "cyl"), T),
            "two boxes": MeshObject(MeshShape.from_trimesh(two, "two"), T),
            "ring": MeshObject(MeshShape.from_trimesh(ring, "ring"), T)}


def _plain_placements(hand, q, shapes, hand_pose):
    """Each shape's world placement, one link at a time (Pinocchio's rotation and translation of its frame)."""
    hand.frame_positions(q)
    out = []
    for s in shapes:
        M = hand.data.oMf[hand._frame_id(s.link)]
        R, p = np.array(M.rotation), np.array(M.translation)
        if hand_pose is not None:
            R, p = hand_pose[:3, :3] @ R, hand_pose[:3, :3] @ p + hand_pose[:3, 3]
        out.append((R @ s.geometry.origin[:3, :3], R @ s.geometry.origin[:3, 3] + p))
    return out


def _plain_nearest(obj: MeshObject, s, geom, Rw, tw, reach, ball):
    """``(d, w_link, w_obj, n_in)`` of one shape: new coal objects per query, the bodies within reach of its box."""
    T = obj.pose
    c = T[:3, :3].T @ (tw - T[:3, 3])
    verts = None if s.mesh is None else np.asarray(s.mesh.vertices)
    a = half_extent(s.geometry.kind, s.geometry.size, T[:3, :3].T @ Rw, verts)
    T_obj, req = coal.Transform3s(T[:3, :3], T[:3, 3]), coal.DistanceRequest()
    best = None
    for body, lo, hi in zip(obj.shape.bodies, obj.shape.lo, obj.shape.hi):
        gap = np.sqrt((np.maximum(0.0, np.maximum(lo - (c + a), (c - a) - hi)) ** 2).sum())
        if gap > reach:
            continue
        if ball is not None:
            d0 = coal.distance(coal.Sphere(0.0), coal.Transform3s(np.eye(3), tw), body.geometry, T_obj, req,
                               coal.DistanceResult())
            if d0 - ball > reach + 1e-3 * (ball + reach):
                continue
        res = coal.DistanceResult()
        d = coal.distance(geom, coal.Transform3s(Rw, tw), body.geometry, T_obj, req, res)
        if best is None or d < best[0]:
            best = (d, res, body)
    if best is None:
        return None
    d, res, body = best
    w_link, w_obj = np.array(res.getNearestPoint1()), np.array(res.getNearestPoint2())
    if body.convex:
        n = np.array(res.normal)
    elif d > 0:
        n = (w_obj - w_link) / max(float(np.linalg.norm(w_obj - w_link)), 1e-300)
    else:
        n = -obj.face_normal(w_obj, body)
    return d, w_link, w_obj, n / math.sqrt(n.dot(n))


def _plain_search(hand, q, obj, tol, shapes, geoms, hand_pose):
    """find_contacts(..., near_misses=False) written out: (link, point, normal, distance) per contact, nearest."""
    found, nearest = [], None
    for s, geom, (Rw, tw) in zip(shapes, geoms, _plain_placements(hand, q, shapes, hand_pose)):
        if isinstance(obj, MeshObject):
            hit = _plain_nearest(obj, s, geom, Rw, tw, tol, None)
            if hit is None:
                continue
            d, _w, pt, n = hit
        else:
            res = coal.DistanceResult()
            d = coal.distance(geom, coal.Transform3s(Rw, tw), coal_geometry(obj.shape),
                              coal.Transform3s(obj.pose[:3, :3], obj.pose[:3, 3]), coal.DistanceRequest(), res)
            w = 0.5 * (np.array(res.getNearestPoint1()) + np.array(res.getNearestPoint2()))
            pt, n_out, _ = obj.surface(w)
            n = -n_out
        if nearest is None or d < nearest[1]:
            nearest = (s.link, d)
        if d <= tol:
            found.append((s.link, pt.tolist(), n.tolist(), d))
    return found, nearest


def _bits(hit):
    return None if hit is None else (hit[0], *[None if v is None else v.tolist() for v in hit[1:]])


def test_link_placements_are_each_frames_numbers(allegro):
    hand, q, _o, shapes, _g = allegro
    T = pose_matrix([0.1, -0.2, 0.3, 0.4, -0.5, 0.6])
    for hp in (None, T):
        got = link_placements(hand, q, [s.link for s in shapes], hp)
        for s, (Rw, tw) in zip(shapes, _plain_placements(hand, q, shapes, hp)):
            R, p = got[s.link]
            assert (R @ s.geometry.origin[:3, :3]).tolist() == Rw.tolist()
            assert (R @ s.geometry.origin[:3, 3] + p).tolist() == tw.tolist()


@pytest.mark.parametrize("name", ["cylinder", "two boxes", "ring"])
def test_nearest_many_sharing_coal_objects_is_the_plain_query(allegro, name):
    """Every shape's answer (distance, witness points, normal) with one set of coal objects reused shape after shape,
    after queries that left a nearer result in them, equals new objects per query; also with the balls of the link
    meshes and with the shapes in a shuffled order (a stale result would make a later query return the old one)."""
    hand, q, o, shapes, geoms = allegro
    obj = _objects(o)[name]
    rng = np.random.default_rng(7)
    for hp in (None, pose_matrix([0.004, 0.0, -0.003, 0.02, 0.01, -0.03]), pose_matrix([0.5, 0, 0])):
        placed = _plain_placements(hand, q, shapes, hp)
        for reach in (1e-3, 2e-2):
            order = rng.permutation(len(shapes))
            Rw = np.array([placed[k][0] for k in order])
            tw = np.array([placed[k][1] for k in order])
            sh = [shapes[k] for k in order]
            balls = [float(np.sqrt((np.asarray(s.mesh.vertices) ** 2).sum(axis=1).max())) if s.mesh is not None
                     else None for s in sh]
            many = obj.nearest_many([geoms[k] for k in order], Rw, tw, _stacked(sh).halves, reach, balls=balls)
            assert any(h is not None for h in many) or hp is not None
            for j, k in enumerate(order):
                plain = _plain_nearest(obj, shapes[k], geoms[k], Rw[j], tw[j], reach, balls[j])
                assert _bits(many[j]) == _bits(plain), (name, shapes[k].link)
                one = obj.nearest(geoms[k], Rw[j], tw[j], lambda R, s=shapes[k]: half_extent(
                    s.geometry.kind, s.geometry.size, R, None if s.mesh is None else s.mesh.vertices), reach,
                    ball=balls[j])
                assert _bits(one) == _bits(plain)


def test_a_shared_scratch_holds_no_answer_over():
    """A query right after a nearer one (its result object reused) gives the far distance, not the near one."""
    shape = MeshShape.from_trimesh(trimesh.creation.icosphere(subdivisions=1, radius=0.1), "ball")
    obj = MeshObject(shape, np.eye(4))
    link = trimesh.creation.box((0.02, 0.02, 0.02))
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(link.faces), len(link.vertices))
    bvh.addVertices(np.asarray(link.vertices, dtype=float))
    bvh.addTriangles(np.asarray(link.faces, dtype=np.int64))
    bvh.endModel()
    scratch = _Scratch()
    for geom in (coal.Sphere(0.01), bvh):
        near = obj._closest(geom, np.eye(3), np.array([0.0, 0.0, 0.1105]), [0], 1.0, None, None, scratch)
        far = obj._closest(geom, np.eye(3), np.array([0.0, 0.0, 0.3]), [0], 1.0, None, None, scratch)
        fresh = obj._closest(geom, np.eye(3), np.array([0.0, 0.0, 0.3]), [0], 1.0, None, None)
        assert near[0] < 0.01 < far[0] and _bits(far) == _bits(fresh)
    ring = MeshObject(MeshShape.from_trimesh(trimesh.creation.annulus(r_min=0.05, r_max=0.1, height=0.05), "ring"),
                      np.eye(4))
    assert not ring.shape.bodies[0].convex  # a BVH: coal's query of it stops at a result's distance so far
    at = np.array([0.0, 0.0, 0.3])
    for scratch in (_Scratch(), None):  # the ball's point query after a nearer one: still beyond reach, skipped
        ring._closest(bvh, np.eye(3), np.array([0.075, 0.0, 0.03]), [0], 0.05, 0.02, None, scratch)
        assert ring._closest(bvh, np.eye(3), at, [0], 0.05, 0.02, None, scratch) is None
        assert ring._closest(bvh, np.eye(3), at, [0], 0.3, 0.02, None, scratch)[0] > 0.2


def test_halves_measure_only_the_wanted_link_meshes(allegro):
    _hand, _q, _o, shapes, _g = allegro
    st = _stacked(shapes)
    rng = np.random.default_rng(3)
    R = np.linalg.qr(rng.normal(size=(len(shapes), 3, 3)))[0]
    full = st.halves(R)
    wanted = (rng.random(len(shapes)) < 0.5).tolist()
    part = st.halves(R, wanted)
    for k, s in enumerate(shapes):
        if wanted[k] or s.geometry.kind != "mesh":
            assert part[k].tolist() == full[k].tolist()
        else:
            assert np.all(np.isinf(part[k]))
    assert any(s.geometry.kind == "mesh" for s in shapes)


@pytest.mark.parametrize("name", ["primitive", "cylinder", "two boxes", "ring"])
def test_find_contacts_is_the_plain_search(allegro, name):
    """The contacts (links, points, normals, distances, in order) and the nearest link of find_contacts are the plain
    search's bits, with the hand placed where it touches, just off (near misses) and far away (nothing found)."""
    hand, q, o, shapes, geoms = allegro
    obj = _objects(o)[name]
    for hp in (None, pose_matrix([0.003, 0.001, 0.0, 0.0, 0.0, 0.02]), pose_matrix([0.4, 0.0, 0.0])):
        for tol in (1e-5, 1e-3, 5e-3):
            found, _w, nearest = find_contacts(hand, q, obj, tol, hand_pose=hp, shapes=shapes, geometries=geoms,
                                               near_misses=False)
            plain, plain_nearest = _plain_search(hand, q, obj, tol, shapes, geoms, hp)
            assert [(c.link, c.point.tolist(), c.normal.tolist(), c.distance) for c in found] == plain
            assert nearest == plain_nearest  # a mesh: among the shapes whose box is within tol of a body's
            if hp is not None and hp[0, 3] > 0.1:
                assert not found and (nearest is None) == (name != "primitive")
