"""The one URDF reader (powergrasp.urdf_xml) against independent readers: yourdfpy and Pinocchio (urdfdom).

* Visual geometry (kind, size or mesh scale, mesh file, origin) equals yourdfpy's for the bundled URDFs, the
  Allegro hand and every model of example-robot-data.
* Colours equal yourdfpy's wherever yourdfpy resolves one, and urdfdom's (Pinocchio's geometry model)
  everywhere: a material named after an earlier visual defined it (the Allegro hand's ``black``) is
  coloured as urdfdom does, where yourdfpy leaves it without a colour.
* The ``powergrasp models`` scan gives the same hands as before this reader became the only one, and the
  same joint counts and hand roots as a scan of yourdfpy's reading.
* The shared bounded file reader refuses the same things for URDF and YAML files, each with its own words.
"""

from __future__ import annotations

import logging
import re
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from powergrasp.errors import InputError
from powergrasp.files import read_text
from powergrasp.models import available_models, describe_model, hand_models
from powergrasp.resources import example_robot_data_dir, package_dirs_for
from powergrasp.urdf_xml import MOVING_JOINT_TYPES, UrdfGeometry, parse_urdf_xml, read_urdf_xml
from powergrasp.visual import DEFAULT_RGBA, load_visuals
from powergrasp.yamlio import MAX_FILE_BYTES

from conftest import DATA, ROOT

yourdfpy = pytest.importorskip("yourdfpy")

BUNDLED = sorted((ROOT / "urdf").glob("*.urdf")) + sorted(DATA.glob("*.urdf"))
ERD = available_models()
needs_erd = pytest.mark.skipif(example_robot_data_dir() is None, reason="example-robot-data not installed")


def allegro() -> Path:
    if "allegro_right_hand" not in ERD:
        pytest.skip("example-robot-data's Allegro hand is not installed")
    return ERD["allegro_right_hand"]


def yourdfpy_robot(path: Path) -> Any:
    logging.getLogger("yourdfpy").setLevel(logging.CRITICAL)
    return yourdfpy.URDF.load(
        str(path), build_scene_graph=False, build_collision_scene_graph=False, load_meshes=False,
        load_collision_meshes=False,
    ).robot


def yourdfpy_visuals(path: Path) -> list[dict[str, Any]]:
    """Every visual as yourdfpy reads it: link, kind, size/scale, mesh file, origin, colour (its rule)."""
    robot = yourdfpy_robot(path)
    named = {m.name: tuple(m.color.rgba) for m in robot.materials if m.name and m.color is not None}
    out = []
    for link in robot.links:
        for vis in link.visuals:
            g = vis.geometry
            if g.box is not None:
                kind, size, filename = "box", tuple(g.box.size), None
            elif g.cylinder is not None:
                kind, size, filename = "cylinder", (g.cylinder.radius, g.cylinder.length), None
            elif g.sphere is not None:
                kind, size, filename = "sphere", (g.sphere.radius,), None
            else:
                s = np.ones(3) if g.mesh.scale is None else np.broadcast_to(np.asarray(g.mesh.scale, dtype=float), (3,))
                kind, size, filename = "mesh", tuple(s), g.mesh.filename
            rgba = None
            if vis.material is not None:
                if vis.material.color is not None:
                    rgba = tuple(vis.material.color.rgba)
                else:
                    rgba = named.get(vis.material.name)
            origin = np.eye(4) if vis.origin is None else np.asarray(vis.origin, dtype=float)
            out.append(dict(link=link.name, kind=kind, size=size, filename=filename, origin=origin, rgba=rgba))
    return out


def assert_geometry_equal(path: Path, ours: list[UrdfGeometry], ref: list[dict[str, Any]]) -> None:
    assert [(g.link, g.kind) for g in ours] == [(r["link"], r["kind"]) for r in ref], path
    for g, r in zip(ours, ref):
        what = f"{path.name}: link {g.link}: visual {g.index}"
        np.testing.assert_allclose(g.size, r["size"], rtol=0, atol=0, err_msg=f"{what}: size/scale")
        np.testing.assert_allclose(g.origin, r["origin"], rtol=0, atol=1e-12, err_msg=f"{what}: origin")
        assert g.filename == r["filename"], what


@pytest.mark.parametrize("path", BUNDLED + ["allegro"], ids=lambda p: getattr(p, "name", p))
def test_visuals_equal_yourdfpy(path):
    path = allegro() if path == "allegro" else path
    ours = read_urdf_xml(path).visuals()
    ref = yourdfpy_visuals(path)
    assert_geometry_equal(path, ours, ref)
    coloured = 0
    for g, r in zip(ours, ref):
        if r["rgba"] is not None:  # yourdfpy resolves a colour: the same one
            coloured += 1
            np.testing.assert_allclose(g.rgba, r["rgba"], rtol=0, atol=0, err_msg=f"{path.name}: link {g.link}: colour")
    assert coloured or not ref or all(g.rgba is None for g in ours), path
    # what is drawn: the same shapes, the colour or the default grey
    shapes = load_visuals(path).shapes
    assert [(s.link, s.kind) for s in shapes] == [(g.link, g.kind) for g in ours]
    for s, g in zip(shapes, ours):
        assert s.rgba == (DEFAULT_RGBA if g.rgba is None else g.rgba)
        np.testing.assert_array_equal(s.origin, g.origin)
        if s.kind != "mesh":
            assert s.size == g.size


def test_fig1_colours_come_from_named_top_level_materials():
    v = read_urdf_xml(ROOT / "urdf" / "fig1_gripper.urdf").visuals()
    assert {g.link: g.rgba for g in v} == {"palm": (0.55, 0.57, 0.6, 1.0), "finger": (0.25, 0.45, 0.8, 1.0)}


def pinocchio_colours(path: Path) -> dict[str, tuple[float, ...]]:
    """urdfdom's colour of each visual, by Pinocchio's geometry name (``LINK_INDEX``)."""
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromUrdf(str(path))
    dirs = [str(d) for d in package_dirs_for(path)]
    geom = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.VISUAL, package_dirs=dirs)
    return {go.name: tuple(float(x) for x in go.meshColor) for go in geom.geometryObjects}


@pytest.mark.parametrize("name", ["allegro_right_hand", "hyq_no_sensors"])
def test_colours_equal_urdfdom(name):
    """allegro: ``<material name="black"/>`` after a visual defined black; hyq: a top-level ``black`` wins over a
    visual's own ``<color>`` of that name. Both as urdfdom (Pinocchio's geometry model) reads them."""
    if name not in ERD:
        pytest.skip(f"example-robot-data's {name} is not installed")
    path = ERD[name]
    ref = pinocchio_colours(path)
    ours = [g for g in read_urdf_xml(path).visuals() if g.rgba is not None]
    assert ours and len(ref) == len(read_urdf_xml(path).visuals())
    for g in ours:
        np.testing.assert_allclose(g.rgba, ref[f"{g.link}_{g.index}"], rtol=0, atol=1e-6, err_msg=f"{name}: link {g.link}")


def test_allegro_black_parts_where_yourdfpy_has_no_colour():
    """The divergence from yourdfpy, pinned: 14 visuals name ``black`` defined inside an earlier visual."""
    path = allegro()
    ref = yourdfpy_visuals(path)
    ours = read_urdf_xml(path).visuals()
    differ = [g.link for g, r in zip(ours, ref) if r["rgba"] is None]
    assert len(differ) == 14 and all(g.rgba == (0.2, 0.2, 0.2, 1.0) for g in ours if g.link in differ)


@needs_erd
def test_visual_geometry_equals_yourdfpy_over_example_robot_data():
    refused = []
    for name, path in sorted(ERD.items()):
        try:
            ours = read_urdf_xml(path).visuals()
        except InputError as exc:
            refused.append((name, exc.one_line()))
            continue
        assert_geometry_equal(path, ours, yourdfpy_visuals(path))
    assert len(refused) <= 2, refused  # ur3 has an empty <mesh filename> that urdfdom refuses too


# ------------------------------------------------------------------------------------------------- materials


def robot(body: str, materials: str = "") -> str:
    return textwrap.dedent(f"""\
        <?xml version="1.0"?>
        <robot name="t">{materials}
          <link name="a">{body}</link>
        </robot>
        """)


BOX = '<geometry><box size="1 1 1"/></geometry>'


def test_material_rules_of_urdfdom():
    text = robot(
        f'<visual>{BOX}<material name="top"><color rgba="0 0 1 1"/></material></visual>'  # top-level wins
        f'<visual>{BOX}<material name="mine"><color rgba="1 0 0 1"/></material></visual>'  # defines "mine"
        f'<visual>{BOX}<material name="mine"/></visual>'  # uses it
        f'<visual>{BOX}<material name="tex"/></visual>'  # a texture only: no colour
        f'<visual>{BOX}</visual>',
        '<material name="top"><color rgba="0 1 0 1"/></material><material name="tex"><texture filename="t.png"/></material>',
    )
    rgba = [g.rgba for g in parse_urdf_xml(text, "t.urdf").visuals()]
    assert rgba == [(0, 1, 0, 1), (1, 0, 0, 1), (1, 0, 0, 1), None, None]
    assert [g.index for g in parse_urdf_xml(text, "t.urdf").visuals()] == [0, 1, 2, 3, 4]


@pytest.mark.parametrize("rgba, words", [("1 0 nan 1", "finite"), ("1 0 0", "3 numbers"), ("red", "not 4 numbers")])
def test_bad_colour_is_refused_with_the_link(rgba, words):
    with pytest.raises(InputError) as e:
        parse_urdf_xml(robot(f'<visual>{BOX}<material name="m"><color rgba="{rgba}"/></material></visual>'), "t.urdf")
    assert e.value.field == "link a" and "color rgba" in e.value.message and words in e.value.message


def test_load_visuals_uses_the_file_already_read(tmp_path):
    info = parse_urdf_xml(robot(f'<visual>{BOX}</visual><visual><geometry><sphere radius="2"/></geometry></visual>'),
                          str(tmp_path / "gone.urdf"))
    v = load_visuals(tmp_path / "gone.urdf", urdf=info)  # the file does not exist: it is not read again
    assert [(s.kind, s.size) for s in v.shapes] == [("box", (1.0, 1.0, 1.0)), ("sphere", (2.0,))]


def test_mesh_warning_names_the_visual_index(tmp_path):
    p = tmp_path / "h.urdf"
    p.write_text(robot(f'<visual>{BOX}</visual><visual><geometry><mesh filename="nope.stl"/></geometry></visual>'))
    (w,) = load_visuals(p).warnings
    assert "link a: visual 1: mesh 'nope.stl' not found" in w


# ------------------------------------------------------------------------------------------------ models scan

# `powergrasp models` before the reader became the only one (example-robot-data 4.x): name -> (dof, hand roots)
MODELS_BEFORE = {
    "alex_psyonic_hands": (39, (("LeftGripperYawLink", 10), ("RightGripperYawLink", 10))),
    "alex_sake_hands": (23, (("LeftGripperYawLink", 2), ("RightGripperYawLink", 2))),
    "allegro_left_hand": (16, (("palm_link", 16),)),
    "allegro_right_hand": (16, (("palm_link", 16),)),
    "b1-z1": (19, (("gripperStator", 1),)),
    "baxter": (19, (("right_hand_link", 2), ("left_hand_link", 2))),
    "g1_29dof_with_hand_rev_1_0": (43, (("left_hand_palm_link", 7), ("right_hand_palm_link", 7))),
    "human": (36, (("left_hand_virtual", 1), ("right_hand_virtual", 1))),
    "panda": (9, (("panda_hand", 2),)),
    "panda_collision": (9, (("panda_hand", 2),)),
    "pr2": (30, (("r_gripper_palm_link", 6), ("l_gripper_palm_link", 6))),
    "so100": (6, (("gripper", 1),)),
    "so101": (6, (("gripper_link", 1),)),
    "talos_full_v2": (44, (("gripper_left_base_link", 7), ("gripper_right_base_link", 7))),
    "talos_full_v2_box": (44, (("gripper_left_base_link", 7), ("gripper_right_base_link", 7))),
    "talos_left_arm": (7, (("gripper_left_base_link", 1),)),
    "talos_reduced": (32, (("gripper_left_base_link", 1), ("gripper_right_base_link", 1))),
    "talos_reduced_box": (32, (("gripper_left_base_link", 1), ("gripper_right_base_link", 1))),
    "talos_reduced_corrected": (32, (("gripper_left_base_link", 1), ("gripper_right_base_link", 1))),
    "tiago": (48, (("hand_palm_link", 36),)),
    "tiago_dual": (101, (("hand_left_palm_link", 36), ("hand_right_palm_link", 36))),
    "tiago_pro": (33, (("gripper_left_base_link", 6), ("gripper_right_base_link", 6))),
    "z1": (7, (("gripperStator", 1),)),
}


@needs_erd
def test_models_scan_is_unchanged():
    now = {m.name: (m.dof, m.hand_roots) for m in hand_models()}
    for name, before in MODELS_BEFORE.items():
        if name in ERD:
            assert now.get(name) == before, name
    assert now["allegro_right_hand"] and {m.name for m in hand_models() if m.standalone} >= {"allegro_right_hand"}


def yourdfpy_hand_roots(path: Path) -> tuple[int, list[tuple[str, int]]]:
    """dof and hand roots from yourdfpy's reading, computed recursively (the rule of powergrasp.models)."""
    robot = yourdfpy_robot(path)
    words = re.compile(r"hand|gripper|palm", re.IGNORECASE)
    kids: dict[str, list[Any]] = {}
    for j in robot.joints:
        kids.setdefault(j.parent, []).append(j)

    def movable(link: str) -> int:
        return sum((j.type in MOVING_JOINT_TYPES) + movable(j.child) for j in kids.get(link, []))

    children = {j.child for j in robot.joints}
    root = next(lk.name for lk in robot.links if lk.name not in children)
    out: list[tuple[str, int]] = []

    def walk(link: str, shadowed: bool) -> None:
        here = bool(words.search(link)) and movable(link) > 0
        if here and not shadowed:
            out.append((link, movable(link)))
        for j in kids.get(link, []):
            walk(j.child, shadowed or here)

    walk(root, False)
    dof = sum(j.type in MOVING_JOINT_TYPES for j in robot.joints)
    order = {lk.name: i for i, lk in enumerate(robot.links)}
    out.sort(key=lambda r: (r[0] != root, order[r[0]]))
    return dof, out


@needs_erd
def test_models_scan_equals_a_scan_of_yourdfpys_reading():
    for name, path in sorted(ERD.items()):
        try:
            mi = describe_model(name, path)
        except InputError:
            continue
        dof, roots = yourdfpy_hand_roots(path)
        assert (mi.dof, list(mi.hand_roots)) == (dof, roots), name


# ------------------------------------------------------------------------------------------- the file reader


def test_one_bounded_reader_words_for_each_kind(tmp_path):
    p = tmp_path / "x"
    p.write_bytes(b"<robot>\x00</robot>")
    with pytest.raises(InputError) as e:
        read_urdf_xml(p)
    assert e.value.message == "is a binary file, not a URDF XML file" and e.value.field == "urdf"
    with pytest.raises(InputError) as e:
        read_text(p, kind="YAML text file", max_bytes=MAX_FILE_BYTES)
    assert e.value.message == "is a binary file, not a YAML text file" and e.value.field is None
    p.write_bytes(b"a\nb\n\xff")
    with pytest.raises(InputError) as e:
        read_urdf_xml(p)
    assert "byte 0xff on line 3" in e.value.message and e.value.hint == "save the file as UTF-8"
    p.write_bytes(b"12345")
    with pytest.raises(InputError) as e:
        read_text(p, kind="test file", max_bytes=4, source="shown.txt", field="f")
    assert (e.value.file, e.value.field, e.value.message) == ("shown.txt", "f", "is larger than 4 bytes: not a test file")
    assert read_text(p, kind="test file", max_bytes=5) == "12345"
    with pytest.raises(InputError) as e:
        read_text(tmp_path, kind="test file", max_bytes=5)
    assert e.value.message == "not a regular file"
