"""`powergrasp quality` and `view --quality` end to end: JSON keys and values, the table, the plot, exit codes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from powergrasp.quality import quality

from conftest import FIG1, FIG6

KEYS = ("force_closure", "epsilon_l1", "epsilon_linf", "cone_edges", "torque_length", "directions", "max_load_hand",
        "max_load_full", "epsilon_hand", "epsilon_full", "actuation_ratio", "worst_hand", "worst_full",
        "torque_limits")


def test_quality_json_has_the_issue_keys_and_the_python_values(cli, fig6):
    code, out, err = cli("quality", *FIG6, "--json", "--directions", "6", "--cone-edges", "6")
    assert code == 0, err
    d = json.loads(out)
    for k in KEYS:
        assert k in d, k
    assert d["cone_edges"] == 6 and len(d["directions"]) == 18 and len(d["max_load_hand"]) == 18
    q = quality(fig6, cone_edges=6, directions=6)
    assert d["epsilon_l1"] == pytest.approx(q.epsilon_l1, rel=1e-12)
    np.testing.assert_allclose(d["max_load_hand"], q.max_load_hand, rtol=1e-9, err_msg="JSON max_load_hand")
    assert d["worst_hand"]["value"] == pytest.approx(d["epsilon_hand"])
    assert set(d["worst_hand"]) == {"direction", "value", "limiting"} and d["worst_hand"]["limiting"]
    assert d["torque_limits"] == {}
    assert 0 < d["actuation_ratio"] <= 1


def test_quality_table_and_torque_length(cli):
    code, out, err = cli("quality", *FIG1, "--directions", "0", "--torque-length", "2")
    assert code == 0, err
    for needle in ("force closure: yes", "epsilon_l1", "epsilon_hand", "actuation_ratio", "+fx", "-mz",
                   "torque length L = 2"):
        assert needle in out, needle


def test_quality_plot_written_once(cli, tmp_path):
    png = tmp_path / "q.png"
    code, out, err = cli("quality", *FIG1, "--directions", "0", "--plot", png)
    assert code == 0, err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and "wrote" in err
    code, out, err = cli("quality", *FIG1, "--directions", "0", "--plot", png)
    assert code == 2 and "--plot" in err


@pytest.mark.parametrize("args,needle", [
    (["--cone-edges", "2"], "--cone-edges"),
    (["--directions", "-1"], "--directions"),
    (["--torque-length", "0"], "--torque-length"),
    (["--torque-length", "nan"], "--torque-length"),
    (["--plot", "q.txt"], "--plot"),
])
def test_quality_bad_options_exit_2(cli, args, needle):
    code, out, err = cli("quality", *FIG1, *args)
    assert code == 2 and needle in err
    assert len(err.strip().splitlines()) == 1


def test_quality_exit_3_only_when_the_files_load_cannot_be_resisted(cli, tmp_path):
    text = FIG1[1].read_text()
    assert "force: [4, 0, 0]" in text
    bad = tmp_path / "heavy.yaml"
    bad.write_text(text.replace("force: [4, 0, 0]", "force: [400, 0, 0]"))
    code, out, err = cli("quality", FIG1[0], bad, "--directions", "0")
    assert code == 3 and "load" in err


def test_view_quality_draws_both_force_sets(cli, tmp_path):
    html = tmp_path / "q.html"
    code, out, err = cli("view", *FIG1, "--quality", "--html", html)
    assert code == 0, err
    assert "blue surface: the pure forces at the object origin this hand can resist" in html.read_text()
    code, out, err = cli("view", *FIG1, "--quality", "--png", tmp_path / "q.png")
    assert code == 2 and "--quality" in err


def test_force_sets_in_the_scene_are_radial_surfaces_about_the_origin(fig1_loaded):
    """The hand's set inside the full set; the drawn vertices are origin + scale * s(u) u."""
    from powergrasp.quality import force_set, max_loads
    from powergrasp.view import ROOT, build_scene
    from powergrasp.view.quality import add_force_sets

    g = fig1_loaded.grasp
    fs = force_set(g, subdivisions=1)
    assert fs.directions.shape == (42, 3) and fs.faces.shape == (80, 3)
    assert np.all(fs.hand > 0) and np.all(fs.hand <= fs.full * (1 + 1e-9))
    u = np.hstack([fs.directions[:3], np.zeros((3, 3))])
    np.testing.assert_allclose(fs.hand[:3], max_loads(g, u, base=g.load)[0], rtol=1e-9, err_msg="radii")
    scene = build_scene(fig1_loaded)
    info = add_force_sets(scene, fs, g.origin)
    paths = [c["path"] for c in scene.commands if c["type"] == "set_object"]
    assert f"{ROOT}/quality/hand_force_set" in paths and f"{ROOT}/quality/full_force_set" in paths
    obj = next(c["object"] for c in scene.commands if c.get("path") == f"{ROOT}/quality/hand_force_set")
    V = np.frombuffer(obj["geometries"][0]["data"]["attributes"]["position"]["array"].data, dtype=np.float32)
    V = V.reshape(-1, 3)
    expect = g.origin + info["force_scale"] * fs.hand[:, None] * fs.directions
    np.testing.assert_allclose(V, expect, rtol=1e-5, atol=1e-6, err_msg="drawn vertices")
    assert obj["materials"][0]["opacity"] < 1
    full = next(c["object"] for c in scene.commands if c.get("path") == f"{ROOT}/quality/full_force_set")
    assert full["materials"][0]["wireframe"] is True
