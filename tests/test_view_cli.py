"""``powergrasp view`` on the command line: outputs, refusals, exit codes; --solve/--simulate after the merge."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from view_helpers import ARTIFACTS, FIG1, FIG6, ROOT

ENV = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "src"), str(ROOT / "cli")]))


def run(*args):
    return subprocess.run([sys.executable, "-m", "powergrasp_cli", *map(str, args)], capture_output=True, text=True, env=ENV, timeout=120)


def test_html_and_png(tmp_path):
    from PIL import Image

    html, png = tmp_path / "g.html", tmp_path / "g.png"
    r = run("view", *FIG6, "--html", html, "--png", png, "--uncontrollable")
    assert r.returncode == 0, r.stderr
    assert html.stat().st_size > 500_000 and "MeshCat.Viewer" in html.read_text()
    assert f"wrote {html}" in r.stdout and "friction cones drawn" in r.stdout
    img = np.asarray(Image.open(png).convert("L"), dtype=float)
    assert img.std() > 5  # something drawn
    ARTIFACTS.mkdir(exist_ok=True)
    (ARTIFACTS / "view-fig6.png").write_bytes(png.read_bytes())


def test_refuses_to_overwrite_and_needs_an_output(tmp_path):
    html = tmp_path / "g.html"
    html.write_text("mine")
    r = run("view", *FIG1, "--html", html)
    assert r.returncode == 2 and "--overwrite" in r.stderr and "Traceback" not in r.stderr
    assert html.read_text() == "mine"
    assert run("view", *FIG1, "--html", html, "--overwrite").returncode == 0
    assert html.read_text() != "mine"
    r = run("view", *FIG1)
    assert r.returncode == 2 and "nothing to do" in r.stderr
    r = run("view", *FIG1, "--html", tmp_path / "x.html", "--view-dir", "0,0,0")
    assert r.returncode == 2 and "--view-dir" in r.stderr
    r = run("view", *FIG1, "--html", tmp_path / "x.html", "--force-scale", "-1")
    assert r.returncode == 2 and "--force-scale" in r.stderr
    r = run("view", ROOT / "urdf" / "nope.urdf", FIG1[1], "--html", tmp_path / "y.html")
    assert r.returncode == 2 and "nope.urdf" in r.stderr


needs_optimize = pytest.mark.skipif(
    importlib.util.find_spec("powergrasp.optimize") is None, reason="needs powergrasp.optimize (the optimize branch, after the merge)"
)
needs_control = pytest.mark.skipif(
    importlib.util.find_spec("powergrasp.control") is None, reason="needs powergrasp.control (the optimize branch, after the merge)"
)


@needs_optimize
def test_solve_draws_the_optimal_forces(tmp_path):
    """After the merge: the arrows are the optimiser's forces (every margin to slipping positive at the optimum)."""
    from powergrasp.analysis import analyze
    from powergrasp.loading import load_grasp
    from powergrasp.optimize import optimize
    from powergrasp.view import build_scene

    lg = load_grasp(*FIG6)
    a = analyze(lg.grasp)
    sol = optimize(lg.grasp, a)
    sc = build_scene(lg, sol, analysis=a)
    for row, p in zip(sc.legend["contacts"], np.asarray(sol.forces)):
        assert np.allclose(row["force"], p)
        assert row["slip_margin"] is not None and row["slip_margin"] > 0  # strictly inside the friction cone
    r = run("view", *FIG6, "--solve", "--html", tmp_path / "s.html", "--png", tmp_path / "s.png")
    assert r.returncode == 0, r.stderr
    assert "1 force unit =" in r.stdout


@needs_control
def test_simulate_adds_an_animation(tmp_path):
    r = run("view", *FIG6, "--simulate", "--html", tmp_path / "a.html")
    assert r.returncode == 0, r.stderr
    assert "animation of" in r.stdout
    from powergrasp.analysis import analyze
    from powergrasp.control import simulate
    from powergrasp.loading import load_grasp
    from powergrasp.view import build_scene

    lg = load_grasp(*FIG6)
    a = analyze(lg.grasp)
    h = simulate(lg.grasp, a)
    sc = build_scene(lg, None, h, a)
    assert sc.info["animation"]["samples"] == len(h.times)
    assert any(c["type"] == "set_animation" for c in sc.commands)


@pytest.mark.skipif(os.environ.get("CI") is not None or os.environ.get("POWERGRASP_TEST_SERVE") is None,
                    reason="live meshcat server: run with POWERGRASP_TEST_SERVE=1 (never in CI)")
def test_serve_says_where_it_listens():
    p = subprocess.Popen([sys.executable, "-m", "powergrasp_cli", "view", *map(str, FIG1), "--serve"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    try:
        seen = ""
        for _ in range(50):
            line = p.stdout.readline()
            seen += line
            if "listening at" in line:
                break
        assert "meshcat viewer listening at http://127.0.0.1:" in seen
    finally:
        p.terminate()
        p.wait(timeout=30)


def test_missing_mesh_is_a_warning_not_an_error(tmp_path):
    """Also a hand without any joint (Hand.point_jacobians used to segfault on nv = 0)."""
    urdf = tmp_path / "h.urdf"
    urdf.write_text("""<?xml version="1.0"?>
<robot name="h">
  <link name="base">
    <visual><geometry><mesh filename="package://no_such_pkg/meshes/gone.stl"/></geometry></visual>
    <visual><geometry><box size="1 1 0.2"/></geometry></visual>
  </link>
</robot>
""")
    yml = tmp_path / "c.yaml"
    yml.write_text("contacts:\n  - {name: a, link: base, point: [0, 0, 0.1], normal: [0, 0, 1]}\n")
    r = run("view", urdf, yml, "--html", tmp_path / "h.html", "--png", tmp_path / "h.png")
    assert r.returncode == 0, r.stderr
    assert r.stderr.count("gone.stl") == 1 and "warning" in r.stderr and "drawn without it" in r.stderr
    assert (tmp_path / "h.html").stat().st_size > 0 and (tmp_path / "h.png").stat().st_size > 0
