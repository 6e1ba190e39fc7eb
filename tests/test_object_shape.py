"""The grasped object's shape in the contacts file (``object: {shape, size, pose}``): validation, the files
that carry one (contacts really on that surface), and how ``powergrasp view`` draws it (HTML scene and PNG)."""

from __future__ import annotations

import re

import numpy as np
import pytest
import yaml

from powergrasp.analysis import analyze
from powergrasp.contact_search import FoundContact, Primitive, contacts_document, find_contacts, pose_matrix, pose_vector
from powergrasp.loading import load_grasp
from powergrasp.scene import OBJECT_COLOR, ROOT, SceneOptions, build_scene
from powergrasp.spec import parse_spec
from powergrasp.urdf_xml import origin_matrix

from conftest import ARTIFACTS, CONTACTS, DATA, FIG1, FIG6
from view_helpers import standin_solution

FIG6_TEXT = FIG6[1].read_text()
FIG6_OBJECT_LINE = next(ln for ln in FIG6_TEXT.splitlines() if ln.startswith("object:"))


def _with_object(tmp_path, obj_yaml: str):
    """fig6.yaml with its object: line replaced."""
    p = tmp_path / "fig6_obj.yaml"
    p.write_text(FIG6_TEXT.replace(FIG6_OBJECT_LINE, "object: " + obj_yaml))
    return p


# ----------------------------------------------------------------------------- validation (exit 2, field named)

BAD = {
    "unknown-shape": ("{shape: cone, size: [1, 2]}", "object.shape", "must be one of cylinder, sphere, box"),
    "shape-not-a-string": ("{shape: [box], size: [1, 2, 3]}", "object.shape", "must be one of"),
    "size-missing": ("{shape: cylinder}", "object.size", "missing: a cylinder needs 2 numbers (radius, length)"),
    "cylinder-size-3": ("{shape: cylinder, size: [1, 2, 3]}", "object.size", "a cylinder needs 2 numbers (radius, length), got 3"),
    "box-size-2": ("{shape: box, size: [1, 2]}", "object.size", "a box needs 3 numbers (x, y, z), got 2"),
    "sphere-size-2": ("{shape: sphere, size: [1, 2]}", "object.size", "a sphere needs 1 number (radius), got 2"),
    "size-a-string": ("{shape: cylinder, size: '0.04 0.2'}", "object.size", "a cylinder needs 2 numbers"),
    "size-zero": ("{shape: box, size: [1, 0, 1]}", "object.size[1]", "must be > 0"),
    "size-negative": ("{shape: sphere, size: [-1]}", "object.size[0]", "must be > 0"),
    "size-not-a-number": ("{shape: cylinder, size: [abc, 1]}", "object.size[0]", "must be a number"),
    "pose-4-numbers": ("{shape: sphere, size: [1], pose: [1, 2, 3, 4]}", "object.pose", "needs 3 (x, y, z) or 6"),
    "pose-not-a-list": ("{shape: sphere, size: [1], pose: 3}", "object.pose", "needs 3 (x, y, z) or 6"),
    "pose-infinite": ("{shape: sphere, size: [1], pose: [0, 0, .inf, 0, 0, 0]}", "object.pose[2]", "must be finite"),
    "size-without-shape": ("{origin: [0, 0, 0], size: [1, 2]}", "object.shape", "missing"),
    "pose-without-shape": ("{pose: [0, 0, 0]}", "object.shape", "missing"),
    "misspelt-key": ("{shape: box, size: [1, 1, 1], psoe: [0, 0, 0]}", "object.psoe", "unknown key"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_object_shape_is_exit_2_naming_the_field(case, cli, tmp_path):
    obj_yaml, fieldname, message = BAD[case]
    path = _with_object(tmp_path, obj_yaml)
    r = cli("analyze", FIG6[0], path)
    assert r.code == 2, (r.out, r.err)
    line = r.err.strip()
    assert len(line.splitlines()) == 1
    assert f"{path}: {fieldname}: " in line, line
    assert message in line, line


def test_misspelt_shape_gets_a_hint(cli, tmp_path):
    r = cli("analyze", FIG6[0], _with_object(tmp_path, "{shape: cylindre, size: [1, 2]}"))
    assert r.code == 2 and "did you mean 'cylinder'" in r.err


# ----------------------------------------------------------------------------- what the spec stores


def test_spec_stores_shape_size_pose_and_defaults_the_pose_to_the_origin():
    s = parse_spec("object: {origin: [1, 2, 3], shape: cylinder, size: [0.5, 2]}\ncontacts: [{link: a, point: [0,0,0], normal: [1,0,0]}]")
    assert s.object.shape == "cylinder" and s.object.size == (0.5, 2.0)
    assert s.object.pose == (1.0, 2.0, 3.0, 0.0, 0.0, 0.0)  # centred at object.origin, world axes
    np.testing.assert_allclose(s.object.matrix, origin_matrix((1, 2, 3)), rtol=1e-5, atol=1e-8,
                               err_msg="object matrix from origin (1, 2, 3)")
    s = parse_spec("object: {shape: sphere, size: 0.25, pose: [1, 0, 0]}\ncontacts: [{link: a, point: [0,0,0], normal: [1,0,0]}]")
    assert s.object.size == (0.25,) and s.object.pose == (1.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert s.origin == (0.0, 0.0, 0.0)  # the pose does not move the moment origin
    s = parse_spec("object: {origin: [1, 2, 3]}\ncontacts: [{link: a, point: [0,0,0], normal: [1,0,0]}]")
    assert s.object is None


def test_rpy_follows_the_urdf_convention():
    s = parse_spec("object: {shape: box, size: [1, 2, 3], pose: [0, 0, 0, 0.3, -0.4, 1.1]}\n"
                   "contacts: [{link: a, point: [0,0,0], normal: [1,0,0]}]")
    Rx = lambda a: np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])  # noqa: E731
    Ry = lambda a: np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])  # noqa: E731
    Rz = lambda a: np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])  # noqa: E731
    np.testing.assert_allclose(s.object.matrix[:3, :3], Rz(1.1) @ Ry(-0.4) @ Rx(0.3), rtol=1e-5, atol=1e-8,
                               err_msg="object rotation from rpy")


@pytest.mark.parametrize("pose", [[0.1, -0.2, 0.3, 0.3, -0.4, 1.1], [0, 0, 0, -1.57079633, 0, 0], [1, 2, 3, 2.9, 1.2, -3.0],
                                  [0, 0, 0, 0.5, np.pi / 2, 0]])
def test_pose_vector_inverts_pose_matrix(pose):
    T = pose_matrix(pose)
    np.testing.assert_allclose(pose_matrix(pose_vector(T)), T, atol=1e-12, rtol=1e-5, err_msg="pose_matrix(pose_vector(T))")


# ----------------------------------------------------------------------------- the files that describe their object


def _on_cylinder(obj, points, normals):
    """Radial distance error and inward-normal error of every point on a cylinder object (ObjectSpec)."""
    M = obj.matrix
    axis, c0 = M[:3, 2], M[:3, 3]
    r, half = obj.size
    out = []
    for p, n in zip(points, normals):
        d = p - c0
        along = d @ axis
        radial = d - axis * along
        out.append((abs(np.linalg.norm(radial) - r), np.linalg.norm(n + radial / np.linalg.norm(radial)), abs(along) <= half))
    return out


@pytest.mark.parametrize("name", ["allegro_power", "allegro_fingertip"])
def test_allegro_contacts_lie_on_the_described_cylinder(name):
    path = CONTACTS / f"{name}.yaml"
    lg = load_grasp("allegro_right_hand", path)
    obj = lg.spec.object
    assert obj.shape == "cylinder" and obj.size == (0.04, 0.2)
    # the same cylinder as the header's `powergrasp contacts` command, centred at object.origin
    head = path.read_text().splitlines()[0]
    pose = [float(x) for x in head.split("--pose '")[1].split("'")[0].split()]
    np.testing.assert_allclose(obj.matrix, pose_matrix(pose), atol=1e-12, rtol=1e-5, err_msg="object matrix vs its pose")
    np.testing.assert_allclose(obj.pose[:3], lg.spec.origin, rtol=1e-5, atol=1e-8, err_msg="object position vs the grasp origin")
    for radial_err, normal_err, within in _on_cylinder(obj, lg.grasp.points, lg.grasp.normals):
        assert radial_err < 2e-6 and normal_err < 1e-4 and within


def test_fig6_contacts_lie_on_the_described_box_and_no_link_enters_it():
    lg = load_grasp(*FIG6)
    obj = lg.spec.object
    assert obj.shape == "box"
    M = obj.matrix
    h = np.asarray(obj.size) / 2
    for p, n in zip(lg.grasp.points, lg.grasp.normals):
        local = M[:3, :3].T @ (p - M[:3, 3])
        # inside or on the box
        assert np.all(np.abs(local) <= h + 1e-12), f"contact at {p} outside the box by {np.max(np.abs(local) - h):.3g}"
        face = int(np.argmax(np.abs(local) - h))
        # on a face ...
        np.testing.assert_allclose(abs(local[face]), h[face], rtol=0, atol=1e-12,
                                   err_msg=f"contact at {p}: distance from the face")
        inward = -np.sign(local[face]) * M[:3, face]
        # ... and n_i is that face's inward normal
        np.testing.assert_allclose(n, inward, rtol=1e-5, atol=1e-8, err_msg="normal vs the face's inward normal")
    # the URDF's links touch the box (gap 0) but none penetrates it; exactly the four contact links touch it
    prim = Primitive("box", obj.size, M)
    found, _, nearest = find_contacts(lg.hand, lg.q, prim, 1e-9)
    assert nearest[1] > -1e-9
    assert sorted(c.link for c in found) == sorted(lg.grasp.links)


def test_fig1_has_no_object_because_no_cylinder_fits_its_normals():
    """c1, c2, c3 lie on the circle (y - 1.25)^2 + (z - 2)^2 = 1.25^2 (a cylinder along x), but the printed normals
    of c2, c3 are not that cylinder's inward normals, so the file describes no object."""
    lg = load_grasp(*FIG1)
    assert lg.spec.object is None
    centre, r = np.array([1.25, 2.0]), 1.25
    P = lg.grasp.points[:, 1:]
    np.testing.assert_allclose(np.linalg.norm(P - centre, axis=1), r, rtol=1e-5, atol=1e-8,
                               err_msg="distance of the contacts from the cylinder axis")
    inward = (centre - P) / r
    np.testing.assert_allclose(lg.grasp.normals[0, 1:], inward[0], rtol=1e-5, atol=1e-8,
                               err_msg="normal of contact 0 vs the inward radial")
    assert not np.allclose(lg.grasp.normals[1:, 1:], inward[1:], atol=0.1)


def test_contacts_document_records_the_primitive_and_reads_back():
    prim = Primitive("cylinder", (0.04, 0.2), pose_matrix([0.05, 0.01, -0.02, -1.2, 0.3, 0.4]))

    found = [FoundContact("palm", np.array([0.01, 0.0, 0.0]), np.array([1.0, 0, 0]), 0.0)]
    text = contacts_document(found, prim, {})
    s = parse_spec(text)
    assert s.object.shape == "cylinder" and s.object.size == (0.04, 0.2)
    np.testing.assert_allclose(s.object.matrix, prim.pose, atol=1e-8, rtol=1e-5,
                               err_msg="scene object matrix vs the primitive's pose")
    np.testing.assert_allclose(s.origin, prim.center, rtol=1e-5, atol=1e-8, err_msg="scene origin vs the primitive's centre")


def test_contacts_cli_writes_an_object_that_view_draws(cli, tmp_path):
    out = tmp_path / "c.yaml"
    r = cli("contacts", DATA / "pushers.urdf", "--object", "box", "--size", "2 1.5 0.1", "--pose", "0 0.5 0",
            "--tol", "1e-6", "-o", out)
    assert r.code == 0, r.err
    obj = yaml.safe_load(out.read_text())["object"]
    assert obj["shape"] == "box" and obj["size"] == [2, 1.5, 0.1] and obj["pose"] == [0, 0.5, 0, 0, 0, 0]
    lg = load_grasp(DATA / "pushers.urdf", out)
    sc = build_scene(lg)
    assert sc.info["object"] == "box"


# ----------------------------------------------------------------------------- drawing


def _M(colmajor):
    return np.asarray(colmajor, dtype=float).reshape(4, 4).T


def _cmds(scene, kind, path):
    return [c for c in scene.commands if c["type"] == kind and c["path"] == path]


def _object_world(scene):
    """World matrix of the object's geometry: node transform (set_transform) times the mesh's own matrix."""
    (node,) = _cmds(scene, "set_transform", f"{ROOT}/object")
    (mesh,) = _cmds(scene, "set_object", f"{ROOT}/object")
    return _M(node["matrix"]), mesh["object"]


def test_scene_draws_the_fig6_box_in_place():
    lg = load_grasp(*FIG6)
    sc = build_scene(lg)
    T, obj = _object_world(sc)
    np.testing.assert_allclose(T, origin_matrix((1, 1.5, 1)), rtol=1e-5, atol=1e-8, err_msg="object transform in the scene")
    geo = obj["geometries"][0]
    assert geo["type"] == "BoxGeometry" and (geo["width"], geo["height"], geo["depth"]) == (2, 4, 1.2)
    np.testing.assert_allclose(_M(obj["object"]["matrix"]), np.eye(4), rtol=1e-5, atol=1e-8,
                               err_msg="object matrix inside its node")
    mat = obj["materials"][0]
    assert mat["color"] == OBJECT_COLOR and mat["transparent"] and 0 < mat["opacity"] < 1 and mat["depthWrite"] is False
    assert obj["object"]["renderOrder"] < 0  # drawn first in three.js' transparent pass ...
    solved = build_scene(lg, standin_solution(analyze(lg.grasp)))
    forces_mat = _cmds(solved, "set_object", f"{ROOT}/forces/c1/shaft")[0]["object"]["materials"][0]
    assert forces_mat["transparent"] and forces_mat["opacity"] == 1.0  # ... so the opaque-looking arrows come after it
    # the outline: the 12 edges of a 2 x 4 x 1.2 box in the object's frame
    (edges,) = _cmds(sc, "set_object", f"{ROOT}/object/edges")
    ext = edges["object"]["geometries"][0]["data"]["attributes"]["position"]
    E = np.frombuffer(ext["array"].data, dtype=np.float32).reshape(-1, 3)
    assert len(E) == 24
    np.testing.assert_allclose(np.abs(E), np.broadcast_to([1, 2, 0.6], E.shape), rtol=1e-5, atol=1e-8,
                               err_msg="box outline corners")
    assert sc.legend["object"]["shape"] == "box"
    assert any("box size 2 x 4 x 1.2, centre (1, 1.5, 1)" in n for n in sc.legend["notes"])
    assert "object: box size 2 x 4 x 1.2" in sc.to_html()


def test_scene_draws_a_rotated_cylinder_along_its_z_axis(tmp_path):
    pose = [0.3, -0.2, 1.1, 0.4, -0.7, 1.3]
    lg = load_grasp(FIG6[0], _with_object(tmp_path, f"{{origin: [0, 0, 0], shape: cylinder, size: [0.7, 2.5], pose: {pose}}}"))
    sc = build_scene(lg)
    T, obj = _object_world(sc)
    geo = obj["geometries"][0]
    assert geo["type"] == "CylinderGeometry"
    assert geo["radiusTop"] == geo["radiusBottom"] == 0.7 and geo["height"] == 2.5
    W = T @ _M(obj["object"]["matrix"])  # world matrix of the three.js cylinder (its axis is its local y)
    M = pose_matrix(pose)
    np.testing.assert_allclose(W[:3, 3], M[:3, 3], rtol=1e-5, atol=1e-8, err_msg="three.js position vs the object's")
    # three.js y axis = the object's z axis
    np.testing.assert_allclose(W[:3, 1], M[:3, 2], rtol=1e-5, atol=1e-8, err_msg="three.js y axis vs the object's z axis")
    # no scaling
    np.testing.assert_allclose(W[:3, :3] @ W[:3, :3].T, np.eye(3), rtol=1e-5, atol=1e-8,
                               err_msg="three.js rotation is orthonormal (no scaling)")


def test_scene_draws_a_sphere_and_can_leave_the_object_out(tmp_path):
    lg = load_grasp(FIG6[0], _with_object(tmp_path, "{shape: sphere, size: [0.8], pose: [1, 1.5, 1]}"))
    sc = build_scene(lg)
    T, obj = _object_world(sc)
    assert obj["geometries"][0]["type"] == "SphereGeometry" and obj["geometries"][0]["radius"] == 0.8
    np.testing.assert_allclose(T, origin_matrix((1, 1.5, 1)), rtol=1e-5, atol=1e-8, err_msg="object transform in the scene")
    sc2 = build_scene(lg, options=SceneOptions(object=False))
    assert not [c for c in sc2.commands if c["path"].startswith(f"{ROOT}/object")]
    assert sc2.info["object"] is None and sc2.legend["object"] is None
    # without an object the glyphs stay in three.js' opaque pass
    assert _cmds(sc2, "set_object", f"{ROOT}/contacts/c1")[0]["object"]["materials"][0]["transparent"] is False


def test_scene_extent_covers_a_large_object(tmp_path):
    lg = load_grasp(FIG6[0], _with_object(tmp_path, "{shape: box, size: [30, 4, 1.2], pose: [1, 1.5, 1]}"))
    sc = build_scene(lg)
    assert sc.info["scene_size"] >= 30


def test_png_draws_the_object(tmp_path):
    from PIL import Image

    from powergrasp.plot import plot_grasp

    lg = load_grasp(*FIG6)
    with_obj, without = tmp_path / "with.png", tmp_path / "without.png"
    r = plot_grasp(lg, with_obj, links=True)
    assert r["object"] == "box"
    r2 = plot_grasp(lg, without, links=True, options=SceneOptions(object=False))
    assert r2["object"] is None
    a = np.asarray(Image.open(with_obj).convert("RGB"), dtype=float)
    b = np.asarray(Image.open(without).convert("RGB"), dtype=float)
    assert a.shape == b.shape and a.std() > 5
    # the sand-coloured surface tints a visible part of the picture (warm: red > blue)
    warm = (a[..., 0] - a[..., 2] > 12) & (np.abs(a - b).sum(axis=2) > 15)
    assert warm.mean() > 0.01, warm.mean()
    ARTIFACTS.mkdir(exist_ok=True)
    (ARTIFACTS / "view-fig6-object.png").write_bytes(with_obj.read_bytes())


def test_view_cli_png_and_no_object(cli, tmp_path):
    png = tmp_path / "g.png"
    r = cli("view", *FIG6, "--png", png)
    assert r.code == 0, r.err
    html = tmp_path / "g.html"
    r = cli("view", *FIG6, "--html", html, "--no-object")
    assert r.code == 0, r.err
    assert "object: box" not in html.read_text()
    r = cli("view", *FIG6, "--html", tmp_path / "h.html")
    assert r.code == 0 and re.search(r"object: box size 2 x 4 x 1\.2", (tmp_path / "h.html").read_text())
