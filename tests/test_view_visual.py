"""URDF visual geometry: shapes, mesh resolution and sharing, decimation, link placements."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from powergrasp.hand import Hand
from powergrasp.visual import decimate, link_placements, load_visuals

from view_helpers import FIG1, FIG6, allegro_urdf


def test_fig1_shapes_and_colours():
    v = load_visuals(FIG1[0])
    kinds = [s.kind for s in v.shapes]
    assert kinds == ["box", "box", "box", "box", "cylinder", "box"]
    assert v.links == ("palm", "finger")
    assert v.shapes[0].size == (1.0, 3.0, 0.3)
    assert np.allclose(v.shapes[0].origin[:3, 3], [0, 1.1, -0.15])
    assert v.shapes[4].size == (0.15, 1.1)
    assert v.shapes[-1].rgba == (0.25, 0.45, 0.8, 1.0)  # named material defined at the top of the file
    assert v.warnings == ()


def test_allegro_meshes_are_shared_not_duplicated():
    urdf = allegro_urdf()
    if urdf is None:
        pytest.skip("example-robot-data's Allegro hand is not installed")
    v = load_visuals(urdf)
    uses = [s.mesh for s in v.shapes if s.kind == "mesh"]
    assert len(uses) == 21 and len(v.meshes) == len(set(uses)) == 11
    assert v.warnings == ()
    for md in v.meshes.values():
        assert md.faces.max() < len(md.vertices)
        # STL triangles share vertices after loading (about half as many vertices as faces, not three times)
        assert len(md.vertices) < 1.5 * len(md.faces)


def _random_q(hand, rng):
    vals = {}
    for j in hand.joints:
        lo = j.lower if np.isfinite(j.lower) else -np.pi
        hi = j.upper if np.isfinite(j.upper) else np.pi
        vals[j.name] = float(rng.uniform(lo, hi))
    return vals


@pytest.mark.parametrize("which", ["fig6", "allegro"])
def test_pinocchio_placements_match_yourdfpy_fk(which):
    """Link placements drawn (Pinocchio frames) equal yourdfpy's forward kinematics keyed by joint name."""
    import yourdfpy

    urdf = FIG6[0] if which == "fig6" else allegro_urdf()
    if urdf is None:
        pytest.skip("example-robot-data's Allegro hand is not installed")
    hand = Hand.from_urdf(urdf)
    ref = yourdfpy.URDF.load(str(urdf), build_scene_graph=True, load_meshes=False)
    rng = np.random.default_rng(7)
    links = load_visuals(urdf).links
    for _ in range(3):
        vals = _random_q(hand, rng)
        q, _ = hand.configuration(vals)
        ours = link_placements(hand, q, links)
        ref.update_cfg({k: vals[k] for k in ref.actuated_joint_names})
        for lk in links:
            T = ref.get_transform(frame_to=lk, frame_from=ref.base_link)
            assert np.allclose(ours[lk], T, atol=1e-9), lk


def test_decimate_sphere_keeps_shape():
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=4, radius=2.0)
    V, F = decimate(s.vertices, s.faces, 400)
    assert 50 < len(F) <= 400 < len(s.faces)
    r = np.linalg.norm(V, axis=1)
    assert np.all(np.abs(r - 2.0) < 0.35)
    assert np.allclose(V.min(axis=0), -2.0, atol=0.4) and np.allclose(V.max(axis=0), 2.0, atol=0.4)
    assert F.max() < len(V) and len(np.unique(np.sort(F, axis=1), axis=0)) == len(F)
    # within budget: unchanged
    V2, F2 = decimate(s.vertices, s.faces, 10**6)
    assert len(F2) == len(s.faces)


def _write_urdf(tmp_path, body: str):
    p = tmp_path / "hand.urdf"
    p.write_text(textwrap.dedent(f"""\
        <?xml version="1.0"?>
        <robot name="t">
          <link name="base">{body}</link>
        </robot>
        """))
    return p


def test_meshes_relative_obj_dae_stl_and_missing_mesh_warns(tmp_path):
    import trimesh

    (tmp_path / "m").mkdir()
    box = trimesh.creation.box(extents=(1, 2, 3))
    box.export(tmp_path / "m" / "b.stl")
    box.export(tmp_path / "m" / "b.obj")
    try:
        box.export(tmp_path / "m" / "b.dae")
        dae = '<visual><geometry><mesh filename="m/b.dae"/></geometry></visual>'
    except Exception:  # pycollada missing
        dae = ""
    p = _write_urdf(tmp_path, f"""
        <visual><geometry><mesh filename="m/b.stl" scale="2 2 2"/></geometry></visual>
        <visual><geometry><mesh filename="m/b.stl" scale="2 2 2"/></geometry></visual>
        <visual><geometry><mesh filename="m/b.obj"/></geometry></visual>
        {dae}
        <visual><geometry><mesh filename="package://nowhere_pkg/missing.stl"/></geometry></visual>
        <visual><geometry><sphere radius="0.5"/></geometry></visual>""")
    v = load_visuals(p)
    kinds = [s.kind for s in v.shapes]
    assert kinds == ["mesh"] * (4 if dae else 3) + ["sphere"]
    assert len(v.warnings) == 1 and "missing.stl" in v.warnings[0] and "not found" in v.warnings[0]
    stl = v.meshes[v.shapes[0].mesh]
    assert v.shapes[0].mesh == v.shapes[1].mesh  # same file and scale: stored once
    assert np.allclose(stl.vertices.max(axis=0) - stl.vertices.min(axis=0), [2, 4, 6])  # scale applied
    for s in v.shapes[2 : len(kinds) - 1]:
        md = v.meshes[s.mesh]
        assert len(md.faces) == 12
        assert np.allclose(md.vertices.max(axis=0) - md.vertices.min(axis=0), [1, 2, 3], atol=1e-6)


def test_unreadable_mesh_warns(tmp_path):
    (tmp_path / "bad.stl").write_text("this is not an stl file")
    p = _write_urdf(tmp_path, '<visual><geometry><mesh filename="bad.stl"/></geometry></visual>'
                              '<visual><geometry><box size="1 1 1"/></geometry></visual>')
    v = load_visuals(p)
    assert [s.kind for s in v.shapes] == ["box"]
    assert len(v.warnings) == 1 and "could not be read" in v.warnings[0]
