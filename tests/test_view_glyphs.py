"""One glyph model for every picture: the PNG draws what the meshcat scene draws, at the same scales and colours."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from powergrasp.analysis import analyze
from powergrasp.loading import load_grasp
from powergrasp.view import ROOT, SceneOptions, build_scene, plot_grasp
from powergrasp.view.glyphs import LOAD_COLOR, NORMAL_COLOR, grasp_glyphs, hex_color, nice_scale

from view_helpers import FIG1, FIG6, standin_history, standin_solution


def _M(colmajor: list[float]) -> np.ndarray:
    return np.asarray(colmajor, dtype=float).reshape(4, 4).T


def _last(scene: Any, kind: str, path: str) -> dict[str, Any]:
    hits = [c for c in scene.commands if c["type"] == kind and c["path"] == path]
    assert hits, (kind, path)
    return hits[-1]


def _scene_arrow(scene: Any, path: str) -> tuple[np.ndarray, int]:
    """(world vector, colour) of an arrow of the scene: direction from its node, length from its head."""
    direction = _M(_last(scene, "set_transform", path)["matrix"])[:3, 1]
    head = _M(_last(scene, "set_transform", path + "/head")["matrix"])
    head_length = _last(scene, "set_object", path + "/head")["object"]["geometries"][0]["height"]
    length = head[1, 3] + head[0, 0] * head_length  # h_off + h_scale * H, in both regimes of arrow_parts
    color = _last(scene, "set_object", path + "/shaft")["object"]["materials"][0]["color"]
    return direction * length, color


@pytest.fixture()
def quivers(monkeypatch: pytest.MonkeyPatch) -> list[dict[str, Any]]:
    """Every arrow the PNG draws: start, vector, colour, line width."""
    from mpl_toolkits.mplot3d import Axes3D

    seen: list[dict[str, Any]] = []
    real = Axes3D.quiver

    def spy(self: Any, *args: Any, **kwargs: Any) -> Any:
        seen.append({"start": np.array(args[:3], dtype=float), "vector": np.array(args[3:6], dtype=float),
                     "color": kwargs.get("color"), "lw": kwargs.get("lw")})
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Axes3D, "quiver", spy)
    return seen


def _rgb_hex(color: Any) -> int:
    from matplotlib.colors import to_rgb

    return hex_color(to_rgb(color))


@pytest.mark.parametrize("files", [FIG1, FIG6], ids=["fig1", "fig6"])
def test_png_and_scene_share_scales_colours_and_vectors(files, tmp_path, quivers):
    lg = load_grasp(*files)
    a = analyze(lg.grasp)
    sol, hist = standin_solution(a), standin_history(a, T=7)
    opts = SceneOptions(uncontrollable=True)
    sc = build_scene(lg, sol, hist, a, options=opts)
    r = plot_grasp(lg, tmp_path / "g.png", sol, a, history=hist, options=opts)
    assert (r["force_scale"], r["cone_height"], r["size"]) == (
        sc.info["force_scale"], sc.info["cone_height"], sc.info["scene_size"]), "the PNG's scales are the scene's"
    forces = [q for q in quivers if q["lw"] == 2.5]
    assert len(forces) == lg.grasp.n
    for i, q in enumerate(forces):
        name = lg.grasp.contact_names[i]
        vec, color = _scene_arrow(sc, f"{ROOT}/forces/{name}")
        np.testing.assert_allclose(q["vector"], vec, rtol=1e-9, atol=1e-12, err_msg=f"force arrow of {name}")
        np.testing.assert_allclose(q["start"], lg.grasp.points[i], err_msg=f"force arrow start of {name}")
        assert _rgb_hex(q["color"]) == color, f"slip-margin colour of {name}"
        assert sc.legend["contacts"][i]["color"] == "#%06x" % color
    normals = [q for q in quivers if q["lw"] == 1.5]
    for i, q in enumerate(normals):
        vec, color = _scene_arrow(sc, f"{ROOT}/normals/{lg.grasp.contact_names[i]}")
        np.testing.assert_allclose(q["vector"], vec, rtol=1e-9, atol=1e-12, err_msg=f"normal {i}")
        assert _rgb_hex(q["color"]) == color == NORMAL_COLOR
    modes = [q for q in quivers if q["lw"] == 1.2]
    scene_modes = [(m["mode"], c) for m in sc.legend["modes"] for c in m["contacts"]]
    assert len(modes) == len(scene_modes) > 0
    for q, (mode, contact) in zip(modes, scene_modes):
        vec, color = _scene_arrow(sc, f"{ROOT}/uncontrollable/{mode}/{contact}")
        np.testing.assert_allclose(q["vector"], vec, rtol=1e-9, atol=1e-12, err_msg=f"mode {mode} at {contact}")
        assert _rgb_hex(q["color"]) == color
    loads = [q for q in quivers if q["lw"] == 2.0]
    if lg.grasp.load is not None and np.linalg.norm(lg.grasp.load[:3]) > 0:
        (q,) = loads
        vec, color = _scene_arrow(sc, f"{ROOT}/load")
        np.testing.assert_allclose(q["vector"], vec, rtol=1e-9, atol=1e-12, err_msg="load arrow")
        assert _rgb_hex(q["color"]) == color == LOAD_COLOR


def test_force_scale_counts_the_history_and_its_loads_in_the_png_too(tmp_path):
    """The largest force over the history, or the largest load, sets the round scale, in both pictures
    (the PNG used to look at the solution's forces only)."""
    lg = load_grasp(*FIG6)
    a = analyze(lg.grasp)
    hist = standin_history(a, T=5)
    big = 40.0 * float(np.max(np.linalg.norm(hist.forces, axis=-1)))
    hist = replace(hist, loads=np.tile([0.0, 0.0, -big, 0.0, 0.0, 0.0], (5, 1)))
    model = grasp_glyphs(lg, None, hist, a)
    assert model.force_scale == nice_scale(0.3 * model.layout.size / big)
    sc = build_scene(lg, None, hist, a)
    r = plot_grasp(lg, tmp_path / "h.png", None, a, history=hist)
    assert r["force_scale"] == sc.info["force_scale"] == model.force_scale
    # the PNG draws the history's last forces, as the scene's still arrows do
    assert [f.vector.tolist() for f in model.forces] == [(hist.forces[-1, i] * model.force_scale).tolist()
                                                         for i in range(lg.grasp.n)]


def test_png_without_links_measures_the_scene_without_the_hand(tmp_path):
    lg = load_grasp(*FIG6)
    a = analyze(lg.grasp)
    r = plot_grasp(lg, tmp_path / "n.png", None, a, links=False)
    sc = build_scene(lg, analysis=a, options=SceneOptions(hand=False))
    assert (r["size"], r["cone_height"]) == (sc.info["scene_size"], sc.info["cone_height"])
