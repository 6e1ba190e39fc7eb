"""``powergrasp view`` with soft-finger and frictionless contacts: torsion arcs, margins by model, modes, animation.

Every expected number here is computed again in the test from its definition (the soft-finger limit surface
``sqrt(|f_t|^2 + (m_n/mu_torsion)^2) <= mu f_n``, a frictionless contact's normal-force bounds, the contacts'
rows of t read from the layout's offsets), not taken from the code under test.
"""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from powergrasp.analysis import analyze
from powergrasp.control import History
from powergrasp.loading import load_grasp
from powergrasp.optimize import optimize
from powergrasp.view import ROOT, SceneOptions, build_scene, margin_color, plot_grasp, slip_margin
from powergrasp.view.glyphs import (
    ARC_BASE_FRACTION, CONE_COLOR, TORSION_SWEEP, bound_margin, contact_margin, css, grasp_glyphs, hex_color,
)

from view_helpers import FIG6, standin_solution
from test_view_cli import ENV
from test_view_glyphs import _M, _last

MU_T = 0.3  # the soft contacts' mu_torsion in the test file [cm]
MODELS = ("soft", "soft", "frictionless", "point")  # c1..c4 of fig6


def _soft_file(tmp_path: Path, source: Path = FIG6[1]) -> Path:
    """fig6 (or fig6_simulate) with c1, c2 soft, c3 frictionless, c4 a point contact."""
    text = source.read_text()
    text = text.replace("stiffness: 1.0}", f"stiffness: 1.0, mu_torsion: {MU_T}}}", 1)
    lines = []
    for line in text.splitlines():
        for name, model in zip(("c1", "c2", "c3"), MODELS):
            if line.strip().startswith(f"- {{name: {name},"):
                line = line.rstrip()[:-1] + f", model: {model}}}"
        lines.append(line)
    p = tmp_path / source.name.replace(".yaml", "_models.yaml")
    p.write_text("\n".join(lines) + "\n")
    return p


@pytest.fixture()
def soft(tmp_path):
    lg = load_grasp(FIG6[0], _soft_file(tmp_path))
    assert lg.grasp.layout.models == MODELS
    a = analyze(lg.grasp)
    return lg, a, optimize(lg.grasp, a)


# ----------------------------------------------------------------------------- independent formulas and readers


def _soft_margin(p: np.ndarray, n: np.ndarray, mu: float, m: float, mu_t: float) -> float:
    """1 - (angle of (r, f_n)) / atan(mu), r = sqrt(|f_t|^2 + (m/mu_t)^2): 0 on the elliptic limit surface."""
    n = n / np.linalg.norm(n)
    fn = float(p @ n)
    r = math.sqrt(float(np.sum((p - fn * n) ** 2)) + (m / mu_t) ** 2)
    return 1.0 - math.atan2(r, fn) / math.atan(mu)


def _bounds_margin(fn: float, lo: float, hi: float) -> float:
    return (min(fn - lo, hi - fn)) / ((hi - lo) / 2)


def _positions(obj: dict[str, Any]) -> np.ndarray:
    data = obj["object"]["geometries"][0]["data"]["attributes"]["position"]["array"].data
    return np.frombuffer(data, dtype=np.float32).reshape(-1, 3).astype(float)


def _scene_arc(sc: Any, path: str, sides: int = 8) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """(centre line of the drawn tube in world points, head base, head direction, colour) of an arc of the scene."""
    M = _M(_last(sc, "set_transform", path)["matrix"])
    arc = _last(sc, "set_object", path + "/arc")
    local = _positions(arc).reshape(-1, sides, 3).mean(axis=1)  # ring j is centred on the curve's point j
    world = local @ M[:3, :3].T + M[:3, 3]
    head = _last(sc, "set_object", path + "/head")
    H = _M(head["object"]["object"]["matrix"])
    h = head["object"]["geometries"][0]["height"]
    base = M[:3, :3] @ (H[:3, 3] - H[:3, 1] * h / 2) + M[:3, 3]
    d = M[:3, :3] @ H[:3, 1]
    return world, base, d / np.linalg.norm(d), arc["object"]["materials"][0]["color"]


def _check_arc(points: np.ndarray, c: np.ndarray, n: np.ndarray, radius: float, moment: float, tol: float = 1e-5):
    """Points on the circle of ``radius`` about c in the plane normal to n, turning by sign(moment) about n, 270 deg."""
    off = points - c
    np.testing.assert_allclose(np.linalg.norm(off, axis=1), radius, rtol=tol, err_msg="on the circle of the radius")
    np.testing.assert_allclose(off @ n, 0.0, atol=tol * radius, err_msg="in the plane normal to n")
    turn = np.einsum("ij,j->i", np.cross(off[:-1], np.diff(points, axis=0)), n)
    assert np.all(np.sign(turn) == np.sign(moment)), "turns by the right-hand rule about n for m > 0"
    cosang = np.einsum("ij,ij->i", off[:-1], off[1:]) / radius**2
    swept = float(np.sum(np.arccos(np.clip(cosang, -1, 1))))
    assert swept == pytest.approx(TORSION_SWEEP, rel=1e-3), "three quarters of a turn"


def _with_torsion(sol: Any, torsion: list[float]) -> Any:
    return replace(sol, torsion=np.asarray(torsion, dtype=float))


# ----------------------------------------------------------------------------- margins


def test_soft_slip_margin_is_the_limit_surface_and_frictionless_the_bounds(soft):
    lg, a, sol = soft
    g = lg.grasp
    rng = np.random.default_rng(3)
    n = g.normals[0]
    for _ in range(20):
        p = rng.normal(size=3) + 3 * n
        m = float(rng.normal())
        expect = _soft_margin(p, n, 0.7, m, MU_T)
        assert slip_margin(p, n, 0.7, m, MU_T) == pytest.approx(expect, abs=1e-12)
        assert contact_margin(g, 0, p, m) == pytest.approx(expect, abs=1e-12)
        assert contact_margin(g, 0, p, -m) == pytest.approx(expect, abs=1e-12)  # the sign of m_n does not matter
    # on the limit surface: 0; the torsion takes what the point contact's margin had
    fn, ft = 2.0, np.array([0.0, 0.6, 0.0])
    m_edge = MU_T * math.sqrt((0.7 * fn) ** 2 - 0.36)
    p = fn * n + ft
    assert slip_margin(p, n, 0.7, m_edge, MU_T) == pytest.approx(0.0, abs=1e-12)
    assert slip_margin(p, n, 0.7, 1.01 * m_edge, MU_T) < 0
    assert slip_margin(p, n, 0.7, 0.0, MU_T) == pytest.approx(slip_margin(p, n, 0.7), abs=1e-15)
    assert contact_margin(g, 0, p, 0.0) == pytest.approx(1 - math.atan(0.3) / math.atan(0.7))
    # frictionless c3: the margin of f_n to [f_min, f_max] = [0.1, 10]; a tangential part cannot exist
    n3 = g.normals[2]
    for fn in (0.1, 3.0, 5.05, 9.0, 10.0, 12.0, 0.0, -1.0):
        assert contact_margin(g, 2, fn * n3, 0.0) == pytest.approx(_bounds_margin(fn, 0.1, 10.0), abs=1e-12)
    assert contact_margin(g, 2, 5.05 * n3, 0.0) == pytest.approx(1.0)
    assert bound_margin(3.0, 0.1, math.inf) == 1.0 and bound_margin(0.05, 0.1, math.inf) == -math.inf
    assert bound_margin(2.0, 2.0, 2.0) == 0.0 and bound_margin(1.0, 2.0, 2.0) == -math.inf
    # the point contact c4 keeps the point formula
    p4 = np.array([-3.0, 0.5, 0.2])
    assert contact_margin(g, 3, p4) == slip_margin(p4, g.normals[3], 0.7)


def test_legend_rows_by_model(soft):
    lg, a, sol = soft
    g = lg.grasp
    sol = _with_torsion(sol, [0.4, -0.25, 0.0, 0.0])
    sc = build_scene(lg, sol, None, a)
    rows = sc.legend["contacts"]
    assert [r.get("model") for r in rows] == ["soft", "soft", "frictionless", None]
    assert [r.get("torsion") for r in rows] == [0.4, -0.25, None, None]
    assert rows[2]["margin_of"] == "normal-force bounds" and all("margin_of" not in r for r in (rows[0], rows[1], rows[3]))
    for i in (0, 1):
        m = _soft_margin(np.asarray(sol.forces[i]), g.normals[i], 0.7, sol.torsion[i], MU_T)
        assert rows[i]["slip_margin"] == pytest.approx(m, abs=1e-12)
        assert rows[i]["color"] == css(hex_color(margin_color(m)))
    fn3 = float(np.asarray(sol.forces[2]) @ g.normals[2])
    assert rows[2]["slip_margin"] == pytest.approx(_bounds_margin(fn3, 0.1, 10.0), abs=1e-12)
    assert rows[2]["sigma"][2] is None  # a frictionless contact has no friction constraint (sigma = -inf)
    html = sc.to_html()
    assert "<th>model</th>" in html and "<th>m<sub>n</sub></th>" in html and "(f<sub>n</sub> bounds)" in html
    assert any("Arcs about the normals" in s for s in sc.legend["notes"])
    assert any(s.startswith("torsion arcs: radius") for s in sc.legend["scales"])


# ----------------------------------------------------------------------------- the arcs in the three renderers


def test_torsion_arcs_geometry_and_colour_in_the_scene(soft):
    lg, a, sol = soft
    g = lg.grasp
    sol = _with_torsion(sol, [0.4, -0.25, 0.0, 0.0])
    model = grasp_glyphs(lg, sol, None, a)
    sc = build_scene(lg, sol, None, a)
    fs, L = model.force_scale, model.layout.size
    assert sc.info["torsion_arcs"] == 2 and [t.contact for t in model.torsions] == ["c1", "c2"]
    for i, arc in enumerate(model.torsions):
        c, n, m = g.points[i], g.normals[i], sol.torsion[i]
        radius = ARC_BASE_FRACTION * L + abs(m) / MU_T * fs  # the documented scale
        assert arc.radius == pytest.approx(radius, rel=1e-12)
        _check_arc(arc.points(), c, n, radius, m, tol=1e-12)
        base, d = arc.head()
        assert float(np.cross(base - c, d) @ n) * m > 0, "the head points the way m_n turns"
        world, hbase, hd, color = _scene_arc(sc, f"{ROOT}/torsion/{g.contact_names[i]}")
        _check_arc(world, c, n, radius, m)
        np.testing.assert_allclose(hbase, world[-1], atol=1e-5 * L)
        assert float(np.cross(hbase - c, hd) @ n) * m > 0
        shaft = _last(sc, "set_object", f"{ROOT}/forces/{g.contact_names[i]}/shaft")["object"]["materials"][0]["color"]
        assert color == shaft, "coloured like the force arrow"
        assert color == hex_color(margin_color(_soft_margin(np.asarray(sol.forces[i]), n, 0.7, m, MU_T)))
    # no arc for a zero moment, a frictionless or a point contact
    assert not [c for c in sc.commands if c["path"].startswith(f"{ROOT}/torsion/c3") or
                c["path"].startswith(f"{ROOT}/torsion/c4")]
    # the frictionless contact has no cone, the others have theirs
    cones = {c["path"] for c in sc.commands if c["type"] == "set_object" and c["path"].startswith(f"{ROOT}/cones/")}
    assert cones == {f"{ROOT}/cones/{x}" for x in ("c1", "c2", "c4")}
    html = sc.to_html()
    assert html.count("MeshCat.Viewer") >= 1  # the HTML replays these same commands


def test_png_draws_the_same_arcs(soft, tmp_path, monkeypatch):
    from matplotlib.colors import to_rgb
    from mpl_toolkits.mplot3d import Axes3D

    from powergrasp.view.pictures import ARC_LW

    lg, a, sol = soft
    g = lg.grasp
    sol = _with_torsion(sol, [0.4, -0.25, 0.0, 0.0])
    lines: list[tuple[np.ndarray, Any, Any]] = []
    real = Axes3D.plot

    def spy(self: Any, *args: Any, **kw: Any) -> Any:
        if len(args) >= 3:
            lines.append((np.column_stack([np.atleast_1d(x) for x in args[:3]]), kw.get("color"), kw.get("lw")))
        return real(self, *args, **kw)

    monkeypatch.setattr(Axes3D, "plot", spy)
    model = grasp_glyphs(lg, sol, None, a, SceneOptions(hand=True))
    plot_grasp(lg, tmp_path / "m.png", sol, a)
    arcs = [x for x in lines if x[2] == ARC_LW and len(x[0]) > 3]
    assert len(arcs) == 2
    for i, (pts, color, _) in enumerate(arcs):
        glyph = model.torsions[i]
        _check_arc(pts, g.points[i], g.normals[i], glyph.radius, sol.torsion[i], tol=1e-12)
        assert hex_color(to_rgb(color)) == hex_color(model.forces[i].color)
    rims = [x for x in lines if x[1] == css(CONE_COLOR) and x[2] == 0.7]
    assert len(rims) == 3  # no friction cone for the frictionless contact
    assert (tmp_path / "m.png").stat().st_size > 10_000


def test_modes_read_each_contacts_rows(soft):
    """The uncontrollable modes' parts follow the layout: a soft contact's force and m_n, a frictionless one's f_n n."""
    lg, a, sol = soft
    g = lg.grasp
    model = grasp_glyphs(lg, None, None, a, SceneOptions(uncontrollable=True, hand=False))
    U = np.asarray(a.uncontrollable)
    off = g.layout.offsets
    unit = model.layout.mode_length
    assert U.shape[0] == 4 + 4 + 1 + 3 and len(model.modes) == U.shape[1]
    pure_torsion = 0
    for k, mode in enumerate(model.modes):
        arrows = {c: v for c, _, v in mode.arrows}
        for i, name in enumerate(g.contact_names):
            rows = U[off[i]:off[i + 1], k]
            force = rows[0] * g.normals[i] if MODELS[i] == "frictionless" else rows[:3]
            if np.linalg.norm(force) >= 1e-6:
                np.testing.assert_allclose(arrows[name], force * unit, atol=1e-12)
            else:
                assert name not in arrows
        arcs = {x.contact: x for x in mode.arcs}
        for i in (0, 1):
            m = U[off[i] + 3, k]
            if abs(m) >= 1e-6:
                x = arcs[g.contact_names[i]]
                assert x.moment == pytest.approx(m) and x.color == pytest.approx(
                    tuple(((mode.color >> s) & 255) / 255 for s in (16, 8, 0)))
                _check_arc(x.points(), g.points[i], g.normals[i], ARC_BASE_FRACTION * model.layout.size + abs(m) * unit,
                           m, tol=1e-12)
        pure_torsion += not mode.arrows and bool(mode.arcs)
    assert pure_torsion == 1  # the pads' opposed torsional moments: drawn as arcs only
    sc = build_scene(lg, None, None, a, options=SceneOptions(uncontrollable=True, hand=False))
    assert any(c["path"].startswith(f"{ROOT}/uncontrollable_torsion/") for c in sc.commands)


# ----------------------------------------------------------------------------- animation


def _soft_history(lg: Any, sol: Any, T: int = 13) -> History:
    """A made-up history: the optimum's forces, the pads' torsional moments swinging through zero."""
    g = lg.grasp
    times = np.linspace(0.0, 1.2, T)
    forces = np.tile(np.asarray(sol.forces), (T, 1, 1))
    torsion = np.zeros((T, g.n))
    torsion[:, 0] = 0.5 * np.sin(2 * np.pi * times / 1.2 + 0.3)
    torsion[:, 1] = -0.3 * np.cos(2 * np.pi * times / 1.2)
    return History(times=times, loads=np.tile(g.load, (T, 1)), y=np.zeros((T, 4)), torques=np.zeros((T, g.m)),
                   forces=forces, V=np.ones(T), margins=-np.ones((T, g.n, 3)), events=("start",),
                   contact_names=g.contact_names, joint_names=g.joint_names, torsion=torsion)


def test_arcs_follow_the_history(soft):
    from scipy.spatial.transform import Rotation

    lg, a, sol = soft
    g = lg.grasp
    hist = _soft_history(lg, sol)
    sc = build_scene(lg, None, hist, a, options=SceneOptions(hand=False))
    model = grasp_glyphs(lg, None, hist, a, SceneOptions(hand=False))
    fs, L = model.force_scale, model.layout.size
    clips = {x["path"]: x["clip"] for c in sc.commands if c["type"] == "set_animation" for x in c["animations"]}
    for i in (0, 1):
        path = f"{ROOT}/torsion/{g.contact_names[i]}"
        tracks = {t["name"]: t["keys"] for t in clips[path]["tracks"]}
        world, _, _, _ = _scene_arc(sc, path)
        M0 = _M(_last(sc, "set_transform", path)["matrix"])
        local = (world - M0[:3, 3]) @ np.linalg.inv(M0[:3, :3]).T  # the tube's curve in the node's axes
        colours = clips[path + "/arc/<object>"]["tracks"][0]["keys"]
        assert colours == clips[path + "/head/<object>"]["tracks"][0]["keys"]
        for j in range(len(hist.times)):
            m = float(hist.torsion[j, i])
            R = Rotation.from_quat(tracks[".quaternion"][j]["value"]).as_matrix()
            s = tracks[".scale"][j]["value"]
            assert s[0] == s[1] == s[2]
            pts = (local * s[0]) @ R.T + np.asarray(tracks[".position"][j]["value"])
            _check_arc(pts, g.points[i], g.normals[i], ARC_BASE_FRACTION * L + abs(m) / MU_T * fs, m, tol=1e-5)
            margin = _soft_margin(hist.forces[j, i], g.normals[i], 0.7, m, MU_T)
            assert colours[j]["value"] == pytest.approx(list(margin_color(margin)))
        series = next(x for x in sc.legend["timeseries"]["series"] if x["contact"] == g.contact_names[i])
        expect = [_soft_margin(hist.forces[j, i], g.normals[i], 0.7, hist.torsion[j, i], MU_T)
                  for j in range(len(hist.times))]
        assert series["values"] == pytest.approx(expect, abs=1e-12)
    # the still arcs show the last sample
    assert [t.moment for t in model.torsions] == pytest.approx(list(hist.torsion[-1, :2]))


# ----------------------------------------------------------------------------- point contacts unchanged


def test_point_grasp_has_no_arcs():
    lg = load_grasp(*FIG6)
    a = analyze(lg.grasp)
    sol = standin_solution(a)
    model = grasp_glyphs(lg, sol, None, a, SceneOptions(uncontrollable=True, hand=False))
    assert model.torsions == () and model.history_torsion is None and all(not m.arcs for m in model.modes)
    assert all(c.cone for c in model.contacts)
    sc = build_scene(lg, sol, None, a, options=SceneOptions(uncontrollable=True))
    assert sc.info["torsion_arcs"] == 0
    assert not [c for c in sc.commands if "torsion" in c.get("path", "")]
    assert all(set(r) == {"contact", "force", "magnitude", "normal_force", "slip_margin", "color", "sigma"}
               for r in sc.legend["contacts"])
    for i, r in enumerate(sc.legend["contacts"]):
        assert r["slip_margin"] == slip_margin(sol.forces[i], lg.grasp.normals[i], float(lg.grasp.mu[i]))
    assert not any("Arcs" in s or "Soft" in s or "Frictionless" in s or "Contact models" in s
                   for s in sc.legend["notes"])
    html = sc.to_html()
    assert "<th>model</th>" not in html and "m<sub>n</sub>" not in html


# ----------------------------------------------------------------------------- the command


def test_view_command_on_a_soft_contacts_file(tmp_path):
    from PIL import Image

    from conftest import FIG6_SIM

    f = _soft_file(tmp_path)
    png, html = tmp_path / "x.png", tmp_path / "x.html"
    r = subprocess.run([sys.executable, "-m", "powergrasp_cli", "view", str(FIG6[0]), str(f), "--solve",
                        "--uncontrollable", "--png", str(png), "--html", str(html)],
                       capture_output=True, text=True, env=ENV, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "torsion arcs: radius" in r.stdout
    assert np.asarray(Image.open(png).convert("L"), dtype=float).std() > 5
    assert "m<sub>n</sub>" in html.read_text()
    sim = _soft_file(tmp_path, FIG6_SIM)
    r = subprocess.run([sys.executable, "-m", "powergrasp_cli", "view", str(FIG6[0]), str(sim), "--simulate",
                        "--html", str(tmp_path / "a.html")], capture_output=True, text=True, env=ENV, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "animation of" in r.stdout


# ----------------------------------------------------------------------------- the HTML in a browser


def test_html_with_arcs_renders_in_a_browser(soft, tmp_path):
    """The arcs' tube geometry and their animation tracks load in meshcat's viewer without an error, and the arcs
    show on screen: the same scene with the moments' signs flipped (same radii, margins and colours: only the
    arcs' turning differs) gives another picture."""
    from test_view_browser import CHROMIUM, _console_errors, _open

    if CHROMIUM is None:
        pytest.skip("Debian package 'chromium' is not installed (apt-get install chromium)")
    lg, a, sol = soft
    imgs = {}
    opts = SceneOptions(object=False, hand=False, view_dir=(1.0, 0.25, 0.35))
    for name, torsion, history in (("plus", [1.5, -1.0, 0, 0], False), ("minus", [-1.5, 1.0, 0, 0], False),
                                   ("animation", [1.5, -1.0, 0, 0], True)):
        s = _with_torsion(sol, torsion)
        sc = build_scene(lg, None if history else s, _soft_history(lg, s) if history else None, a, options=opts)
        assert sc.info["torsion_arcs"] == 2
        page = tmp_path / f"models-{name}.html"
        sc.save_html(page)
        status, img, stderr = _open(page, tmp_path, f"view-models-{name}")
        assert status["ready"] is True and status["errors"] == [], status
        assert status["commands"] == len(sc.commands)
        assert _console_errors(stderr) == []
        imgs[name] = img
    diff = np.abs(imgs["plus"] - imgs["minus"]).sum(axis=2) > 30
    assert diff.mean() > 0.002, f"the arcs' turning changes only {diff.mean():.2%} of the picture"
