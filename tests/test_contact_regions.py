"""Touching regions (``find_contacts(..., regions=True)``, ``powergrasp contacts`` by default): lines along a
cylinder in the Allegro hand, a sphere's single point, a box face's patch against the analytic overlap, the
one-point option unchanged, determinism, the file the command writes."""

from __future__ import annotations

import coal
import numpy as np
import pytest
import yaml

from conftest import CONTACTS, DATA
from powergrasp.contact_regions import MAX_PATCH_CORNERS, cone_normal
from powergrasp.contact_search import Primitive, _transform, find_contacts, pose_matrix
from powergrasp.geometry import coal_geometry, link_shapes
from powergrasp.hand import Hand
from powergrasp.loading import load_grasp, load_hand

TOL = 1e-5  # the bundled Allegro grasp's --tol
POWER = CONTACTS / "allegro_power.yaml"
PUSHERS = Hand.from_urdf(DATA / "pushers.urdf")


def _cylinder(doc) -> Primitive:
    o = doc["object"]
    return Primitive("cylinder", tuple(o["size"]), pose_matrix(o["pose"]))


@pytest.fixture(scope="module")
def allegro():
    doc = yaml.safe_load(POWER.read_text())
    hand = load_hand("allegro_right_hand")
    q, _ = hand.configuration(doc["configuration"])
    obj = _cylinder(doc)
    found = find_contacts(hand, q, obj, TOL, regions=True)[0]
    return hand, q, obj, found


def _placed(hand, q, shape):
    """The shape's rotation and translation in the world."""
    R, p = hand.link_placement(q, shape.link)
    O = shape.geometry.origin
    return R @ O[:3, :3], R @ O[:3, 3] + p


def _coal_gap(hand, q, shape, point) -> float:
    """coal distance from a world point (a sphere of radius 1e-9) to the link shape."""
    Rw, tw = _placed(hand, q, shape)
    r = 1e-9
    d = coal.distance(coal_geometry(shape), _transform(Rw, tw), coal.Sphere(r), _transform(np.eye(3), point),
                      coal.DistanceRequest(), coal.DistanceResult())
    return float(d) + r


def _lies_along(hand, q, shape, obj, normal) -> bool:
    """Independent test of a line contact: one axis of the link's box is parallel to the cylinder's axis and the
    contact normal is along another within the tolerance's band (a face of the box is tangent to the cylinder along
    a line; the one-point contact is anywhere in the band, sqrt(2 r tol) wide on either side: 0.02 rad here)."""
    Rw, _ = _placed(hand, q, shape)
    axis = obj.pose[:3, 2]
    return bool(np.abs(Rw.T @ axis).max() > 1 - 1e-9 and np.abs(Rw.T @ normal).max() > 1 - 1e-3)


def test_allegro_phalanges_along_the_cylinder_give_two_points_on_link_and_cylinder(allegro):
    hand, q, obj, found = allegro
    shapes = {s.link: s for s in link_shapes(hand.urdf)[0] if s.geometry.kind == "box"}
    r, length = obj.size
    axis, c0 = obj.pose[:3, 2], obj.pose[:3, 3]
    one = {c.link: c for c in find_contacts(hand, q, obj, TOL)[0]}
    by: dict[str, list] = {}
    for c in found:
        by.setdefault(c.link, []).append(c)
    assert set(by) == set(one)  # the same touching links
    lines = {lk for lk, cs in by.items() if cs[0].region.kind == "line"}
    # the phalanges of the middle finger (no splay) and the palm lie along the cylinder; the others touch at a spot
    assert lines == {lk for lk in one if lk in shapes and _lies_along(hand, q, shapes[lk], obj, one[lk].normal)}
    assert {"palm_link", "link_5.0", "link_6.0", "link_7.0"} <= lines
    for lk, cs in by.items():
        if lk not in lines:
            assert len(cs) == 1 and cs[0].region.kind == "point"
            np.testing.assert_array_equal(cs[0].point, one[lk].point)  # the one-point contact itself
            continue
        assert [c.index for c in cs] == [1, 2]
        for c in cs:
            d = c.point - c0
            radial = d - axis * (d @ axis)
            assert abs(np.linalg.norm(radial) - r) <= TOL  # on the cylinder
            assert abs(d @ axis) <= length / 2 + 1e-12
            assert _coal_gap(hand, q, shapes[lk], c.point) <= TOL  # on the link surface (coal)
            assert np.linalg.norm(c.normal) == pytest.approx(1.0, abs=1e-12)
            np.testing.assert_allclose(c.normal, -radial / np.linalg.norm(radial), atol=1e-9)  # radial, inward
        p1, p2 = cs[0].point, cs[1].point
        assert np.linalg.norm(np.cross(p2 - p1, axis)) <= 2 * TOL  # the two ends lie along the cylinder's axis
        # the line spans the whole box face across the finger (the box's side along the cylinder's axis)
        Rw, _ = _placed(hand, q, shapes[lk])
        side = float(np.asarray(shapes[lk].geometry.size)[int(np.argmax(np.abs(Rw.T @ axis)))])
        assert abs(p2 - p1) @ np.abs(axis) == pytest.approx(side, abs=2 * TOL)
        assert cs[0].region.length == pytest.approx(side, abs=2 * TOL)


def test_sphere_touching_a_link_gives_one_point():
    q, _ = PUSHERS.configuration({})
    obj = Primitive("sphere", (0.4,), pose_matrix([-0.6 + 1e-3, 0, 0]))  # 1 mm from a1's face at x = -1
    one = find_contacts(PUSHERS, q, obj, 2e-3)[0]
    found = find_contacts(PUSHERS, q, obj, 2e-3, regions=True)[0]
    assert [c.link for c in found] == ["a1"] and found[0].region.kind == "point"
    np.testing.assert_array_equal(found[0].point, one[0].point)
    np.testing.assert_array_equal(found[0].normal, one[0].normal)
    # the region within the tolerance is the disc on the face whose rim is R + tol from the centre (R + gap away)
    R, gap, tol = 0.4, 1e-3, 2e-3
    rho = np.sqrt((R + tol) ** 2 - (R + gap) ** 2)
    assert found[0].region.extents[0] == pytest.approx(2 * rho, rel=1e-3)


def _clip(poly: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman: a convex polygon (k, 2) clipped by the box lo <= x <= hi."""
    for axis in (0, 1):
        for bound, keep in ((lo[axis], lambda v, b, a=axis: v[a] >= b), (hi[axis], lambda v, b, a=axis: v[a] <= b)):
            out = []
            for i in range(len(poly)):
                a, b = poly[i - 1], poly[i]
                if keep(b, bound):
                    if not keep(a, bound):
                        out.append(a + (b - a) * (bound - a[axis]) / (b[axis] - a[axis]))
                    out.append(b)
                elif keep(a, bound):
                    out.append(a + (b - a) * (bound - a[axis]) / (b[axis] - a[axis]))
            poly = np.array(out)
    return poly


def _area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * abs(float(x @ np.roll(y, -1) - y @ np.roll(x, -1)))


@pytest.mark.parametrize("roll", [0.0, 0.6])
def test_box_face_pressed_on_a_flat_link_gives_the_overlap_patch(roll):
    """A box (0.4 x 0.1 x 0.06) whose -x face lies on a1's +x face (the 0.2 m cube's face at x = -1), turned by
    ``roll`` about x: the patch is the overlap of the two rectangles in the plane x = -1 (clipped here)."""
    q, _ = PUSHERS.configuration({})
    c = np.array([-0.8, 0.06, 0.03])
    obj = Primitive("box", (0.4, 0.1, 0.06), pose_matrix([*c, roll, 0, 0]))
    tol = 1e-7
    found = find_contacts(PUSHERS, q, obj, tol, links=["a1"], regions=True)[0]
    assert {x.link for x in found} == {"a1"}
    region = found[0].region
    assert region.kind == "patch" and 3 <= len(found) <= MAX_PATCH_CORNERS
    assert [x.index for x in found] == list(range(1, len(found) + 1))
    # the object's face rectangle in (y, z), turned by roll, clipped by the pusher's face [-0.1, 0.1]^2
    Rr = np.array([[np.cos(roll), -np.sin(roll)], [np.sin(roll), np.cos(roll)]])
    face = np.array([[-0.05, -0.03], [0.05, -0.03], [0.05, 0.03], [-0.05, 0.03]]) @ Rr.T + c[1:]
    overlap = _clip(face, np.array([-0.1, -0.1]), np.array([0.1, 0.1]))
    A = _area(overlap)
    corners = np.array([x.point for x in found])
    np.testing.assert_allclose(corners[:, 0], -1.0, atol=1e-12)  # on the face plane (both surfaces)
    assert _area(corners[:, 1:]) == pytest.approx(A, rel=2e-3)  # the hull of the corners keeps the overlap's area
    assert region.area == pytest.approx(A, rel=1e-3)
    for p in corners[:, 1:]:  # every corner is a corner of the overlap
        assert np.linalg.norm(overlap - p, axis=1).min() < 2e-4
    for x in found:  # the face's normal, into the object, also at the corners on the object's edges
        np.testing.assert_allclose(x.normal, [1, 0, 0], atol=1e-12)
        assert abs(x.distance) <= tol


def test_box_edge_on_a_cylinder_is_a_line_along_the_edge(tmp_path):
    """A cube turned 45 deg about its z touches a cylinder (axis along the same z) with its edge, the whole link
    tilted by 0.3 rad about x (so the edge falls between the equal-angle rays): a line of the edge's length, found
    although its width (about tol) is far below the angular steps of the rays."""
    (tmp_path / "e.urdf").write_text(
        "<robot name='e'><link name='base'/><link name='f'><collision><origin rpy='0 0 0.785398163397448'/>"
        "<geometry><box size='0.02 0.02 0.05'/></geometry></collision></link>"
        "<joint name='j' type='prismatic'><parent link='base'/><child link='f'/><origin rpy='0.3 0 0'/>"
        "<axis xyz='1 0 0'/><limit lower='-1' upper='1' effort='1' velocity='1'/></joint></robot>")
    hand = Hand.from_urdf(tmp_path / "e.urdf")
    q, _ = hand.configuration({})
    r = 0.03
    edge_x = 0.01 * np.sqrt(2)
    obj = Primitive("cylinder", (r, 0.2), pose_matrix([edge_x + r, 0, 0, 0.3, 0, 0]))
    found = find_contacts(hand, q, obj, 1e-6, regions=True)[0]
    assert len(found) == 2 and found[0].region.kind == "line"
    edge = np.array([0.0, -np.sin(0.3), np.cos(0.3)])  # the edge's direction (and the cylinder's axis)
    ends = sorted([found[0].point, found[1].point], key=lambda p: p @ edge)
    np.testing.assert_allclose(ends[0], [edge_x, 0, 0] - 0.025 * edge, atol=1e-7)  # the edge's two ends (to tol / 10)
    np.testing.assert_allclose(ends[1], [edge_x, 0, 0] + 0.025 * edge, atol=1e-7)
    for x in found:
        np.testing.assert_allclose(x.normal, [1, 0, 0], atol=1e-6)  # the cylinder's inward radial normal


def test_cone_normal_on_edges_and_faces():
    u = np.array([-1.0, -0.2, 0.0])  # outside the edge's cone (-x, +y): its projection on the -x face's normal
    np.testing.assert_allclose(cone_normal("box", (2, 2, 2), [-1, 1, 0.3], u, 1e-9), [-1, 0, 0])  # on an edge
    np.testing.assert_allclose(cone_normal("box", (2, 2, 2), [-1, 0.5, 0.3], [0, 1, 0], 1e-9), [-1, 0, 0])  # a face
    n = cone_normal("box", (2, 2, 2), [-1, 1, 0.3], [-1, 1, 0], 1e-9)
    np.testing.assert_allclose(n, [-2 ** -0.5, 2 ** -0.5, 0])  # inside the cone: u itself
    np.testing.assert_allclose(cone_normal("cylinder", (1, 2), [0.6, 0.8, 1], [0, 0, 1], 1e-9), [0, 0, 1])  # rim
    np.testing.assert_allclose(cone_normal("cylinder", (1, 2), [0.6, 0.8, 0.2], [0, 0, 1], 1e-9), [0.6, 0.8, 0])


def test_one_point_is_todays_contacts_and_regions_are_deterministic(allegro):
    hand, q, obj, found = allegro
    again = find_contacts(hand, q, obj, TOL, regions=True)[0]
    assert [(c.link, c.index) for c in again] == [(c.link, c.index) for c in found]
    for a, b in zip(again, found):
        np.testing.assert_array_equal(a.point, b.point)
        np.testing.assert_array_equal(a.normal, b.normal)
    assert all(c.region is None and c.index == 0 for c in find_contacts(hand, q, obj, TOL)[0])


def _cmd(out, *extra):
    doc = yaml.safe_load(POWER.read_text())
    o = doc["object"]
    return ["contacts", "allegro_right_hand", "--object", "cylinder", "--size", " ".join(map(str, o["size"])),
            "--pose", "0.0511 0 -0.005 -1.57079633 0 0", "--tol", "1e-05", "--configuration", POWER, "-o", out, *extra]


def _contacts_block(text: str) -> str:
    """The text of the contacts list (from 'contacts:' to the end of its entries)."""
    out = []
    for ln in text.split("\ncontacts:\n", 1)[1].splitlines():
        if not ln.startswith("  "):
            break
        out.append(ln)
    return "\n".join(out)


def test_cli_one_point_writes_the_bundled_one_point_contacts(cli, tmp_path):
    out = tmp_path / "one.yaml"
    r = cli(*_cmd(out, "--one-point"))
    assert r.code == 0, r.err
    text = out.read_text()
    assert "--one-point" in text.splitlines()[1]
    assert _contacts_block(text) == _contacts_block(POWER.read_text())  # byte for byte what the bundled file has
    assert "line contact" not in text and "point contact" not in text


def test_cli_writes_region_points_with_comments_and_never_overwrites(cli, tmp_path):
    out = tmp_path / "lines.yaml"
    r = cli(*_cmd(out))
    assert r.code == 0, r.err
    text = out.read_text()
    assert "link_5.0#1" in r.err and "palm_link#2" in r.err
    lg = load_grasp("allegro_right_hand", out)
    names = [c.name for c in lg.spec.contacts]
    assert {"palm_link#1", "palm_link#2", "link_5.0#1", "link_5.0#2", "link_1.0"} <= set(names)
    assert len(names) == len(set(names)) and "palm_link" not in names
    # each point says which region it represents, right after its normal
    lines = text.splitlines()
    i = lines.index("  - name: link_6.0#2")
    assert lines[i + 5].startswith("    # link_6.0 line contact, end 2 of 2, length 0.0275")
    assert lines[lines.index("  - name: link_1.0") + 5].startswith("    # link_1.0 point contact")
    # the bundled line grasp is this command's output (after its comment lines and before its settings)
    assert _contacts_block(text) == _contacts_block((CONTACTS / "allegro_power_lines.yaml").read_text())
    # two runs: the same bytes; an existing output is kept without --overwrite
    before = text
    r = cli(*_cmd(out))
    assert r.code == 2 and "-o" in r.err and "--overwrite" in r.err
    assert out.read_text() == before
    assert cli(*_cmd(out, "--overwrite")).code == 0
    assert out.read_text() == before


def test_cli_json_names_the_regions(cli, tmp_path):
    import json

    r = cli(*_cmd(tmp_path / "j.yaml", "--json"))
    assert r.code == 0, r.err
    d = json.loads(r.out)
    by = {c["name"]: c for c in d["contacts"]}
    assert by["link_7.0#1"]["region"] == {**by["link_7.0#1"]["region"], "kind": "line", "index": 1, "of": 2}
    assert by["link_1.0"]["region"]["kind"] == "point"


def test_bundled_line_grasp_keeps_the_settings_and_the_links():
    lines = yaml.safe_load((CONTACTS / "allegro_power_lines.yaml").read_text())
    one = yaml.safe_load(POWER.read_text())
    for key in ("configuration", "object", "defaults", "load", "history", "controller"):
        assert lines[key] == one[key], key
    assert {c["link"] for c in lines["contacts"]} == {c["link"] for c in one["contacts"]}


def test_triangulated_cylinder_gives_the_primitives_lines(allegro, tmp_path):
    """The same cylinder as a mesh (720 sides): the same line contacts, to the facets' distance from the circle."""
    trimesh = pytest.importorskip("trimesh")
    from powergrasp.mesh import MeshObject, mesh_shape

    hand, q, obj, found = allegro
    r, length = obj.size
    sections = 720
    sag = r * (1 - np.cos(np.pi / sections))
    trimesh.creation.cylinder(radius=r, height=length, sections=sections).export(tmp_path / "c.stl")
    mesh = MeshObject(mesh_shape(tmp_path / "c.stl"), obj.pose)
    links = ["palm_link", "link_5.0"]
    got = find_contacts(hand, q, mesh, TOL + 2 * sag, links=links, regions=True)[0]
    want = [c for c in found if c.link in links]
    assert [(c.link, c.index, c.region.kind) for c in got] == [(c.link, c.index, c.region.kind) for c in want]
    for a, b in zip(got, want):
        assert a.region.kind == "line"
        np.testing.assert_allclose(a.point, b.point, atol=1e-4)  # the ends: on the same line, at the same face edges
        assert a.region.length == pytest.approx(b.region.length, abs=1e-6)
        np.testing.assert_allclose(a.normal, b.normal, atol=5e-3)  # a facet's normal: within pi / 720 + the band
