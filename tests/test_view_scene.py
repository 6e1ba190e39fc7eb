"""The meshcat scene: placements, cones, force arrows, uncontrollable modes, animation, offline HTML."""

from __future__ import annotations

import base64
import json
import math
import re

import numpy as np
import pytest

from powergrasp.analysis import analyze
from powergrasp.loading import load_grasp
from powergrasp.view import ROOT, SceneOptions, build_scene, margin_color, slip_margin

from view_helpers import ALLEGRO_CONTACTS, FIG1, FIG6, allegro_urdf, standin_history, standin_solution


def _M(colmajor):
    return np.asarray(colmajor, dtype=float).reshape(4, 4).T


def _cmd(scene, kind, path):
    hits = [c for c in scene.commands if c["type"] == kind and c["path"] == path]
    assert hits, (kind, path)
    return hits[-1]


def _world(scene, path):
    """World (model-units) transform of a node: product of the set_transform matrices along the path, root excluded."""
    T = np.eye(4)
    parts = path.split("/")
    root_len = len(ROOT.split("/"))
    for k in range(root_len + 1, len(parts) + 1):
        p = "/".join(parts[:k])
        hits = [c for c in scene.commands if c["type"] == "set_transform" and c["path"] == p]
        if hits:
            T = T @ _M(hits[-1]["matrix"])
    return T


@pytest.fixture(scope="module")
def fig6():
    lg = load_grasp(*FIG6)
    return lg, analyze(lg.grasp)


@pytest.fixture(scope="module")
def fig1():
    lg = load_grasp(*FIG1)
    return lg, analyze(lg.grasp)


def test_slip_margin_and_colours():
    n = np.array([0.0, 0, 1])
    assert slip_margin([0, 0, 2], n, 0.5) == pytest.approx(1.0)
    assert slip_margin([0.5, 0, 1], n, 0.5) == pytest.approx(0.0, abs=1e-12)  # on the cone
    assert slip_margin([0.25, 0, 1], n, 0.5) == pytest.approx(1 - math.atan(0.25) / math.atan(0.5))
    assert slip_margin([1, 0, 1], n, 0.5) < 0
    assert slip_margin([0, 0, -1], n, 0.5) < 0
    assert margin_color(1.0)[1] > 0.6 and margin_color(1.0)[0] < 0.3  # green
    assert margin_color(0.0)[0] > 0.8 and margin_color(0.0)[1] < 0.2  # red
    assert margin_color(-0.1) == margin_color(-5)  # slipping colour


def test_hand_link_matrices_are_pinocchio_placements(fig6):
    lg, _ = fig6
    vals = {"joint1": 0.3, "joint2": 0.4, "joint3": -0.7, "joint5": 0.2}
    q, _ = lg.hand.configuration(vals)
    from dataclasses import replace

    lg2 = replace(lg, q=q)
    sc = build_scene(lg2)
    hand = _cmd(sc, "set_object", ROOT + "/hand")["object"]["object"]
    assert {c["name"] for c in hand["children"]} == {"palm", "f1_proximal", "f1_middle", "f1_distal", "f2_proximal", "f2_middle", "f2_distal"}
    for child in hand["children"]:
        R, p = lg.hand.link_placement(q, child["name"])
        T = _M(child["matrix"])
        assert np.allclose(T[:3, :3], R) and np.allclose(T[:3, 3], p)


def test_cones_normals_points(fig1):
    lg, _ = fig1
    g = lg.grasp
    sc = build_scene(lg, options=SceneOptions(cone_height=0.8))
    for i, name in enumerate(g.contact_names):
        T = _world(sc, f"{ROOT}/cones/{name}")
        assert np.allclose(T[:3, 3], g.points[i])
        assert np.allclose(T[:3, 1], g.normals[i])  # three.js y axis = cone axis = normal (into the object)
        obj = _cmd(sc, "set_object", f"{ROOT}/cones/{name}")["object"]
        geo = obj["geometries"][0]
        assert geo["height"] == pytest.approx(0.8)
        assert geo["radiusTop"] == pytest.approx(0.8 * g.mu[i]) and geo["radiusBottom"] == 0
        assert obj["materials"][0]["transparent"] and obj["materials"][0]["opacity"] < 1
        # apex at the contact: the geometry (centred) is lifted by half its height
        assert np.allclose(_M(obj["object"]["matrix"])[:3, 3], [0, 0.4, 0])
        Tp = _world(sc, f"{ROOT}/contacts/{name}") @ _M(_cmd(sc, "set_object", f"{ROOT}/contacts/{name}")["object"]["object"]["matrix"])
        assert np.allclose(Tp[:3, 3], g.points[i])
    assert sc.info["cone_height"] == 0.8


def _arrow_vector(sc, path):
    """Tip minus start of an arrow drawn as path/{shaft,head} (in model units)."""
    T = _world(sc, path)
    head = _world(sc, path + "/head")
    obj = _cmd(sc, "set_object", path + "/head")["object"]
    Hl = obj["geometries"][0]["height"]
    tip_local = head @ np.array([0, Hl, 0, 1.0])
    return tip_local[:3] - T[:3, 3]


def test_force_arrows_length_direction_colour(fig6):
    lg, a = fig6
    g = lg.grasp
    sol = standin_solution(a)
    sc = build_scene(lg, sol, analysis=a, options=SceneOptions(force_scale=0.7))
    assert sc.info["force_scale"] == 0.7
    for i, name in enumerate(g.contact_names):
        v = _arrow_vector(sc, f"{ROOT}/forces/{name}")
        assert np.allclose(v, 0.7 * sol.forces[i], atol=1e-9)
        col = _cmd(sc, "set_object", f"{ROOT}/forces/{name}/shaft")["object"]["materials"][0]["color"]
        m = slip_margin(sol.forces[i], g.normals[i], g.mu[i])
        expect = tuple(round(255 * x) for x in margin_color(m))
        assert ((col >> 16) & 255, (col >> 8) & 255, col & 255) == expect
        row = sc.legend["contacts"][i]
        assert row["magnitude"] == pytest.approx(np.linalg.norm(sol.forces[i]))
    assert "1 force unit = 0.7 length units" in sc.legend["scales"][0]
    # the load's force at the moment origin, same scale
    assert np.allclose(_arrow_vector(sc, f"{ROOT}/load"), 0.7 * g.load[:3])


def test_automatic_force_scale_is_round_and_fits(fig1):
    lg, a = fig1
    sol = standin_solution(a)
    sc = build_scene(lg, sol, analysis=a)
    s = sc.info["force_scale"]
    mant = s / 10 ** math.floor(math.log10(s))
    assert round(mant, 9) in (1.0, 2.0, 5.0)
    fmax = max(np.max(np.linalg.norm(sol.forces, axis=1)), np.linalg.norm(lg.grasp.load[:3]))
    assert 0.12 * sc.info["scene_size"] < s * fmax <= 0.3 * sc.info["scene_size"] + 1e-12


def test_uncontrollable_modes(fig6):
    lg, a = fig6
    sc = build_scene(lg, analysis=a, options=SceneOptions(uncontrollable=True))
    assert a.g - a.h == 2
    assert [m["mode"] for m in sc.legend["modes"]] == ["u1", "u2"]
    L = 0.3 * sc.info["scene_size"]
    for k in range(2):
        for i, name in enumerate(lg.grasp.contact_names):
            u = a.uncontrollable[3 * i : 3 * i + 3, k]
            path = f"{ROOT}/uncontrollable/u{k + 1}/{name}"
            drawn = any(c["path"] == path for c in sc.commands)
            assert drawn == (np.linalg.norm(u) > 1e-6)
            if drawn:
                assert np.allclose(_arrow_vector(sc, path), L * u, atol=1e-9)


def test_history_becomes_animation(fig1):
    lg, a = fig1
    hist = standin_history(a, T=25)
    sc = build_scene(lg, None, hist, a, options=SceneOptions(animation_seconds=5.0))
    anim = [c for c in sc.commands if c["type"] == "set_animation"]
    assert len(anim) == 1
    clips = {x["path"]: x["clip"] for x in anim[0]["animations"]}
    name = lg.grasp.contact_names[0]
    root = clips[f"{ROOT}/forces/{name}"]
    keys = root["tracks"][0]["keys"]
    assert len(keys) == 25 and keys[0]["time"] == 0 and keys[-1]["time"] == pytest.approx(5.0)
    assert all(k["value"] == pytest.approx(list(lg.grasp.points[0])) for k in keys)
    # arrow length over time = |p(t)| * scale: shaft + head
    s = sc.info["force_scale"]
    Hl = _cmd(sc, "set_object", f"{ROOT}/forces/{name}/head")["object"]["geometries"][0]["height"]
    shaft = clips[f"{ROOT}/forces/{name}/shaft"]["tracks"][0]["keys"]
    head = {t["name"]: t["keys"] for t in clips[f"{ROOT}/forces/{name}/head"]["tracks"]}
    for j in (0, 12, 24):
        length = head[".position"][j]["value"][1] + Hl * head[".scale"][j]["value"][1]
        assert length == pytest.approx(s * np.linalg.norm(hist.forces[j, 0]), rel=1e-6, abs=1e-8)
        if head[".scale"][j]["value"][1] == 1.0:
            assert shaft[j]["value"][1] == pytest.approx(head[".position"][j]["value"][1])
    colours = clips[f"{ROOT}/forces/{name}/shaft/<object>"]["tracks"][0]
    assert colours["name"] == ".material.color" and len(colours["keys"]) == 25
    assert sc.info["animation"]["samples"] == 25


def test_html_is_offline_and_replays_every_command(fig1, tmp_path):
    import umsgpack

    lg, a = fig1
    sc = build_scene(lg, standin_solution(a), standin_history(a), a, options=SceneOptions(uncontrollable=True))
    out = tmp_path / "s.html"
    size = sc.save_html(out)
    text = out.read_text(encoding="utf-8")
    assert size == len(text.encode("utf-8"))
    with pytest.raises(FileExistsError):
        sc.save_html(out)
    # no external reference: no src/href/url()/import/fetch of http(s) or protocol-relative URLs ...
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:)?//""", text, re.I)
    assert not re.search(r"""(url\(|import\s*\(|import\s+[^;]*from\s*)["']?\s*(https?:)?//""", text, re.I)
    assert not re.search(r"""<(script|link|img|iframe)[^>]*\s(src|href)=""", text, re.I)
    # ... and the only absolute URLs in the file are XML namespace names and meshcat's unused websocket default
    urls = set(re.findall(r"(?:https?|wss?)://[^\s\"'`)]*", text))
    assert urls <= {"http://www.w3.org/1999/xhtml", "http://www.w3.org/2000/svg", "ws://${location.host}"}, urls
    # the commands in the page are exactly the scene's, in order
    m = re.search(r"var commands = (\[.*?\]);", text, re.S)
    cmds = [umsgpack.unpackb(base64.b64decode(s)) for s in json.loads(m.group(1))]
    assert [c["type"] for c in cmds] == [c["type"] for c in sc.commands]
    assert [c["path"] for c in cmds] == [c["path"] for c in sc.commands]
    assert "three" in text.lower() and "MeshCat.Viewer" in text


def test_html_sizes_and_mesh_sharing(tmp_path):
    sizes = {}
    for key, (u, c) in {"fig1": FIG1, "fig6": FIG6, "allegro": (allegro_urdf(), ALLEGRO_CONTACTS)}.items():
        if u is None:
            continue
        lg = load_grasp(u, c)
        sc = build_scene(lg)
        sizes[key] = sc.save_html(tmp_path / f"{key}.html")
        if key == "allegro":
            assert sc.info["meshes_stored"] == 11 and sc.info["mesh_instances"] == 21
            assert sc.info["display_scale"] == 10.0
            assert sc.warnings == ()
    # the viewer bundle (about 0.85 MB) dominates the small models; the Allegro meshes are stored once each
    assert sizes["fig1"] < 1.2e6 and sizes["fig6"] < 1.2e6
    if "allegro" in sizes:
        assert sizes["allegro"] < 2.0e6
    print("HTML sizes (bytes):", sizes)


def test_packed_arrays_match_meshcat_wire_format():
    from meshcat.geometry import pack_numpy_array

    from powergrasp.view.three import pack as _pack

    V = np.random.default_rng(0).normal(size=(3, 7)).astype(np.float32)
    F = np.arange(12, dtype=np.uint32).reshape(3, 4)
    for a in (V, F):
        assert _pack(a) == pack_numpy_array(a)


def test_margin_chart_and_notebook_display(fig1):
    lg, a = fig1
    hist = standin_history(a, T=9)
    sc = build_scene(lg, None, hist, a)
    ts = sc.legend["timeseries"]
    assert [s["contact"] for s in ts["series"]] == list(lg.grasp.contact_names)
    for i, s in enumerate(ts["series"]):
        expect = [slip_margin(hist.forces[j, i], lg.grasp.normals[i], lg.grasp.mu[i]) for j in range(9)]
        assert s["values"] == pytest.approx(expect)
    text = sc.to_html()
    assert text.count("<polyline") == lg.grasp.n and "pg-cursor" in text
    nb = sc._repr_html_()
    assert nb.startswith("<div") and "<iframe srcdoc=" in nb
    assert "<script" not in nb.split("srcdoc=")[1].split('"')[1][:2000]  # the document is escaped into the attribute


def test_decimation_budget_shrinks_the_allegro_file(tmp_path):
    urdf = allegro_urdf()
    if urdf is None:
        pytest.skip("example-robot-data's Allegro hand is not installed")
    lg = load_grasp(urdf, ALLEGRO_CONTACTS)
    full = build_scene(lg)
    small = build_scene(lg, options=SceneOptions(max_faces=300))
    from powergrasp.visual import load_visuals

    for md in load_visuals(urdf).meshes.values():  # default budget 4000: only larger meshes are decimated
        assert len(md.faces) == md.original_faces if md.original_faces <= 4000 else len(md.faces) <= 4000
    assert small.info["mesh_faces_stored"] <= 300 * small.info["meshes_stored"] < full.info["mesh_faces_stored"]
    hand = _cmd(small, "set_object", ROOT + "/hand")["object"]
    for geo in hand["geometries"]:
        if geo["type"] == "BufferGeometry":
            assert len(geo["data"]["index"]["array"].data) // 12 <= 300  # 3 uint32 per face
    s_full = full.save_html(tmp_path / "full.html")
    s_small = small.save_html(tmp_path / "small.html")
    assert s_small < s_full - 200_000
