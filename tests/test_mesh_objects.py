"""Mesh objects and a placed hand: a triangulated cylinder gives the primitive's contacts to the mesh's resolution,
normals point into the object, ``hand_pose`` equals transforming everything by its inverse."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from conftest import CONTACTS
from powergrasp import analyze, build_grasp, optimize, parse_spec
from powergrasp.contact_search import Primitive, find_contacts, pose_matrix
from powergrasp.errors import InputError
from powergrasp.loading import load_hand
from powergrasp.spec import parse_document
from powergrasp.mesh import MeshObject, MeshShape, mesh_shape, read_mesh

trimesh = pytest.importorskip("trimesh")

SECTIONS = 720
"""Sides of the triangulated cylinder: its faces are within r (1 - cos(pi / k)) of the true surface."""
GJK_TOL = 2e-6
"""coal's distances (GJK) resolve a touching pair to about 1e-6 (the primitive search reports 0 there)."""


@pytest.fixture(scope="module")
def allegro():
    doc = yaml.safe_load((CONTACTS / "allegro_power.yaml").read_text())
    hand = load_hand("allegro_right_hand")
    q, _ = hand.configuration(doc["configuration"])
    o = doc["object"]
    return hand, q, doc, o


def _cylinder_mesh(tmp_path, radius, length, suffix=".stl"):
    m = trimesh.creation.cylinder(radius=radius, height=length, sections=SECTIONS)
    path = tmp_path / f"cyl{suffix}"
    m.export(path)
    return path


def test_triangulated_cylinder_matches_primitive(allegro, tmp_path):
    hand, q, _doc, o = allegro
    r, length = o["size"]
    T = pose_matrix(o["pose"])
    sag = r * (1 - np.cos(np.pi / SECTIONS))  # largest gap between the facets and the circle
    tol = 1e-5 + 2 * sag
    prim, _, _ = find_contacts(hand, q, Primitive("cylinder", (r, length), T), tol)
    shape = mesh_shape(_cylinder_mesh(tmp_path, r, length), 1.0)
    assert shape.watertight and len(shape.bodies) == 1 and shape.bodies[0].convex
    mesh, _, _ = find_contacts(hand, q, MeshObject(shape, T), tol)
    assert sorted(c.link for c in mesh) == sorted(c.link for c in prim) and len(prim) >= 10
    chord = 2 * np.pi * r / SECTIONS
    axis = T[:3, 2]

    def across(v):  # a link lying along the cylinder touches it along a line: its witness point is anywhere on it
        return v - (v @ axis) * axis

    for p in prim:
        cands = [c for c in mesh if c.link == p.link]
        best = min(cands, key=lambda c: np.linalg.norm(across(c.point - p.point)))
        assert np.linalg.norm(across(best.point - p.point)) <= chord + 1e-6, p.link
        assert abs((best.point - T[:3, 3]) @ axis) <= length / 2 + 1e-9
        angle = np.arccos(np.clip(best.normal @ p.normal, -1, 1))
        assert angle <= np.pi / SECTIONS + 1e-6, (p.link, angle)
        assert abs(best.distance - p.distance) <= 2 * sag + GJK_TOL


def test_mesh_normals_point_into_the_object(allegro, tmp_path):
    hand, q, _doc, o = allegro
    r, length = o["size"]
    T = pose_matrix(o["pose"])
    obj = MeshObject(mesh_shape(_cylinder_mesh(tmp_path, r, length, ".obj"), 1.0), T)
    found, _, _ = find_contacts(hand, q, obj, 1e-4)
    axis, centre = T[:3, 2], T[:3, 3]
    for c in found:
        # independent: the inward direction of a cylinder side is towards the axis
        rel = c.point - centre
        radial = rel - (rel @ axis) * axis
        assert c.normal @ (-radial / np.linalg.norm(radial)) > np.cos(2 * np.pi / SECTIONS)
        # a point a little along the normal is inside the mesh, a little against it outside
        local = np.linalg.inv(T) @ np.append(c.point + 1e-3 * c.normal, 1.0)
        outside = np.linalg.inv(T) @ np.append(c.point - 1e-3 * c.normal, 1.0)
        assert obj.shape.mesh.contains([local[:3]])[0] and not obj.shape.mesh.contains([outside[:3]])[0]
        _pt, n_out, d = obj.surface(c.point - 1e-3 * c.normal)
        assert d > 0 and n_out @ c.normal < -0.99


def test_mesh_scale_pose_and_watertight_warning(tmp_path):
    box = trimesh.creation.box((1.0, 2.0, 3.0))
    path = tmp_path / "box.ply"
    box.export(path)
    m = read_mesh(path, 0.5)
    assert np.allclose(m.extents, [0.5, 1.0, 1.5])
    open_box = box.copy()
    open_box.update_faces(np.arange(len(box.faces) - 2))  # two triangles gone: an open box
    shape = MeshShape.from_trimesh(open_box, "open.obj")
    assert not shape.watertight and "not watertight" in shape.warnings[0]
    obj = MeshObject(mesh_shape(path, 1.0), pose_matrix([1, 2, 3, 0, 0, np.pi / 2]))
    pt, n, d = obj.surface([1.0, 2.0, 3.0 + 2.0])  # 0.5 above the top face (z half-size 1.5)
    assert np.allclose(pt, [1, 2, 4.5]) and np.allclose(n, [0, 0, 1]) and np.isclose(d, 0.5)


@pytest.mark.parametrize("content, message", [(None, "file not found"), (b"", "empty"),
                                              (b"v 1 2\nf 1 2 3\n", "")])
def test_bad_mesh_files_are_input_errors(tmp_path, content, message):
    path = tmp_path / "bad.obj"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(InputError) as ei:
        read_mesh(path)
    assert ei.value.field == "object.mesh" and message in ei.value.message


def _moved_doc(doc: dict, T: np.ndarray) -> dict:
    """The contacts document with every world quantity moved by T (points, normals, origin, object pose, load)."""
    R, t = T[:3, :3], T[:3, 3]
    out = dict(doc)
    out["contacts"] = [dict(c, point=list(R @ c["point"] + t), normal=list(R @ c["normal"])) for c in doc["contacts"]]
    o = dict(doc["object"])
    o["origin"] = list(R @ np.asarray(o["origin"]) + t)
    o.pop("shape"), o.pop("size"), o.pop("pose")
    out["object"] = o
    f = np.array([0.0, 0.0, -3.0])
    out["load"] = {"force": list(R @ f), "at": list(R @ np.asarray(doc["object"]["origin"]) + t)}
    out["hand_pose"] = _pose_of(T)
    return out


def _pose_of(T):
    from powergrasp.contact_search import pose_vector

    return [float(x) for x in pose_vector(T)]


def test_hand_pose_equals_moving_everything(allegro):
    hand, q, doc, _o = allegro
    base = dict(doc)
    base["load"] = {"force": [0.0, 0.0, -3.0], "at": doc["object"]["origin"]}
    base["object"] = {"origin": doc["object"]["origin"]}
    T = pose_matrix([0.3, -0.2, 0.5, 0.4, -0.7, 1.1])
    g0 = build_grasp(hand, parse_document(base)).grasp
    g1 = build_grasp(hand, parse_document(_moved_doc(doc, T))).grasp
    R = T[:3, :3]
    n = g0.n
    assert np.allclose(g1.points, g0.points @ R.T + T[:3, 3], atol=1e-12)
    assert np.allclose(g1.D.reshape(n, 3, -1), np.einsum("ij,njv->niv", R, g0.D.reshape(n, 3, -1)), atol=1e-12)
    a0, a1 = analyze(g0), analyze(g1)
    assert (a0.rank_G, a0.g, a0.q, a0.h) == (a1.rank_G, a1.g, a1.q, a1.h)
    s0, s1 = optimize(g0, a0), optimize(g1, a1)
    assert np.isclose(s0.V, s1.V, rtol=1e-7)
    assert np.allclose(s0.torques, s1.torques, rtol=1e-6, atol=1e-9)
    assert np.allclose(s1.forces, s0.forces @ R.T, rtol=1e-6, atol=1e-9)


def test_hand_pose_moves_found_contacts(allegro):
    hand, q, _doc, o = allegro
    T_obj = pose_matrix(o["pose"])
    T = pose_matrix([0.1, 0.2, -0.3, -0.5, 0.3, 2.0])
    ref, _, _ = find_contacts(hand, q, Primitive("cylinder", tuple(o["size"]), T_obj), 1e-4)
    moved, _, _ = find_contacts(hand, q, Primitive("cylinder", tuple(o["size"]), T @ T_obj), 1e-4, hand_pose=T)
    assert [c.link for c in ref] == [c.link for c in moved]
    for a, b in zip(ref, moved):
        assert np.allclose(b.point, T[:3, :3] @ a.point + T[:3, 3], atol=1e-9)
        assert np.allclose(b.normal, T[:3, :3] @ a.normal, atol=1e-9)


def test_spec_mesh_fields(tmp_path):
    spec = parse_spec("object: {mesh: m.obj, scale: [1, 2, 3], pose: [1, 0, 0]}\nhand_pose: [0, 0, 1]\n"
                      "contacts: [{link: a, point: [0, 0, 0], normal: [1, 0, 0]}]", base=str(tmp_path))
    assert spec.object.shape == "mesh" and spec.object.mesh == str(tmp_path / "m.obj")
    assert spec.object.scale == (1.0, 2.0, 3.0) and spec.hand_pose == (0, 0, 1, 0, 0, 0)
    for text, fieldname in [("object: {mesh: m.obj, size: [1]}", "object.size"),
                            ("object: {mesh: m.obj, scale: -1}", "object.scale"),
                            ("object: {shape: sphere, size: 1, scale: 2}", "object.scale"),
                            ("hand_pose: [0, 0, .nan]", "hand_pose[2]"),
                            ("hand_pose: [0, 0]", "hand_pose")]:
        with pytest.raises(InputError) as ei:
            parse_spec(text + "\ncontacts: [{link: a, point: [0, 0, 0], normal: [1, 0, 0]}]")
        assert ei.value.field == fieldname, text


def test_view_places_the_mesh_object(tmp_path):
    """The view's extent of a mesh object: the scaled mesh's box, placed by its pose; described by its file."""
    from powergrasp.view.shapes import object_corners, object_description, object_edges

    box = trimesh.creation.box((1.0, 2.0, 4.0))
    box.export(tmp_path / "b.obj")
    spec = parse_spec("object: {mesh: b.obj, scale: 0.5, pose: [1, 2, 3, 0, 0, 1.5707963267948966]}\n"
                      "contacts: [{link: a, point: [0, 0, 0], normal: [1, 0, 0]}]", base=str(tmp_path))
    C = object_corners(spec.object)
    assert np.allclose(C.min(axis=0), [1 - 0.5, 2 - 0.25, 3 - 1.0]) and np.allclose(C.max(axis=0), [1.5, 2.25, 4.0])
    assert "b.obj x 0.5" in object_description(spec.object) and object_edges(spec.object).shape == (0, 2, 3)


def test_view_draws_the_mesh_object_at_its_pose(tmp_path):
    """``view`` draws a mesh object: the HTML scene's object node holds the scaled mesh's own vertices and triangles
    (placed by the object's pose matrix), and the PNG's axes get its triangles at their world positions."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from powergrasp.view.meshcat_scene import _add_object
    from powergrasp.view.pictures import _draw_object
    from powergrasp.view.three import Builder

    box = trimesh.creation.box((1.0, 2.0, 4.0))
    box.export(tmp_path / "b.obj")
    spec = parse_spec("object: {mesh: b.obj, scale: 0.5, pose: [1, 2, 3, 0, 0, 1.5707963267948966]}\n"
                      "contacts: [{link: a, point: [0, 0, 0], normal: [1, 0, 0]}]", base=str(tmp_path))
    obj = spec.object
    b = Builder()
    _add_object(b, obj)
    node = next(c for c in b.commands if c["type"] == "set_object" and c["object"]["object"]["name"] == "object:mesh")
    geo = node["object"]["geometries"][0]["data"]
    pos = geo["attributes"]["position"]
    V = np.frombuffer(pos["array"].data, dtype=np.float32).reshape(-1, pos["itemSize"])
    F = np.frombuffer(geo["index"]["array"].data, dtype=np.uint32).reshape(-1, 3)
    assert len(F) == 12 and np.allclose(np.sort(np.abs(V), axis=0)[-1], [0.25, 0.5, 1.0])  # the box at scale 0.5
    placed = next(c for c in b.commands if c["type"] == "set_transform" and c["path"].endswith("/object"))
    assert np.allclose(np.array(placed["matrix"]).reshape(4, 4).T, obj.matrix)
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    drawn = []
    real = ax.plot_trisurf

    def record(x, y, z, *args, **kw):
        drawn.append((np.column_stack([x, y, z]), np.asarray(kw["triangles"])))
        return real(x, y, z, *args, **kw)

    ax.plot_trisurf = record
    _draw_object(ax, obj)
    assert len(drawn) == 1 and len(drawn[0][1]) == 12
    W = drawn[0][0]
    assert np.allclose(W.min(axis=0), [1 - 0.5, 2 - 0.25, 3 - 1.0]) and np.allclose(W.max(axis=0), [1.5, 2.25, 4.0])
    assert np.allclose(W, V.astype(float) @ obj.matrix[:3, :3].T + obj.matrix[:3, 3], atol=1e-6)  # the scene's vertices
    plt.close(fig)
