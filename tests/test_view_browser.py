"""The exported HTML in a real browser: headless Chromium, network blocked.

Skipped when Debian's ``chromium`` is not installed (``.ci/run`` installs it).
Screenshots are kept under test-artifacts/ (git-ignored).
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess

import numpy as np
import pytest

from powergrasp.analysis import analyze
from powergrasp.view.html import static_html
from powergrasp.loading import load_grasp
from powergrasp.view import SceneOptions, build_scene

from view_helpers import ALLEGRO_CONTACTS, ARTIFACTS, FIG1, FIG6, allegro_urdf, standin_history, standin_solution

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="Debian package 'chromium' is not installed (apt-get install chromium)")

W, H = 1000, 700


def _run(page, profile, *extra):
    args = [
        CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--disable-quic",
        "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync",
        f"--user-data-dir={profile}", "--proxy-server=127.0.0.1:9", "--host-resolver-rules=MAP * ~NOTFOUND",
        "--enable-logging=stderr", "--v=0", f"--window-size={W},{H}", "--virtual-time-budget=5000", *extra,
        page.as_uri(),
    ]
    return subprocess.run(args, capture_output=True, text=True, timeout=120)


_ERR = re.compile(r"Uncaught|TypeError|ReferenceError|SyntaxError|RangeError|net::ERR|Failed to load|Not allowed to load", re.I)


def _console_errors(stderr: str) -> list[str]:
    return [ln for ln in stderr.splitlines() if ":CONSOLE" in ln and _ERR.search(ln)]


def _open(page, tmp_path, name):
    """Load the page once: the status JSON from the DOM, the screenshot (kept under test-artifacts/), stderr."""
    from PIL import Image

    ARTIFACTS.mkdir(exist_ok=True)
    shot = ARTIFACTS / f"{name}.png"
    if shot.exists():
        shot.unlink()
    r = _run(page, tmp_path / f"prof-{name}", "--dump-dom", f"--screenshot={shot}")
    m = re.search(r'<pre id="powergrasp-status">(.*?)</pre>', r.stdout, re.S)
    assert m, r.stderr[-2000:]
    status = json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&"))
    assert shot.exists(), r.stderr[-2000:]
    return status, np.asarray(Image.open(shot).convert("RGB"), dtype=float), r.stderr


@pytest.fixture(scope="module")
def empty_background(tmp_path_factory):
    """Screenshot of the viewer with no scene at all (the blank reference)."""
    d = tmp_path_factory.mktemp("empty")
    page = d / "empty.html"
    page.write_text(static_html([], {"title": "empty"}, {}), encoding="utf-8")
    status, img, _ = _open(page, d, "view-empty")
    assert status["ready"] and status["errors"] == []
    return img


CASES = {
    "fig1-solve-uncontrollable-animation": (FIG1, True, True, True),
    "fig6-solve-uncontrollable": (FIG6, True, True, False),
    "allegro": ((None, ALLEGRO_CONTACTS), True, False, False),
}


@pytest.mark.parametrize("name", list(CASES))
def test_scene_renders_without_errors(name, tmp_path, empty_background):
    (urdf, contacts), with_solution, unc, anim = CASES[name]
    if name == "allegro":
        urdf = allegro_urdf()
        if urdf is None:
            pytest.skip("example-robot-data's Allegro hand is not installed")
    lg = load_grasp(urdf, contacts)
    a = analyze(lg.grasp)
    sc = build_scene(
        lg,
        standin_solution(a) if with_solution else None,
        standin_history(a) if anim else None,
        a,
        options=SceneOptions(uncontrollable=unc),
    )
    page = tmp_path / f"{name}.html"
    sc.save_html(page)

    status, img, stderr = _open(page, tmp_path, f"view-{name}")
    assert status["ready"] is True, status
    assert status["commands"] == len(sc.commands)
    assert status["errors"] == [], status["errors"]
    assert status["frames"] > 0
    assert _console_errors(stderr) == []
    assert img.shape[:2] == (H, W)
    scene_part = img[:, int(0.42 * W) :]  # right of the legend
    assert scene_part.std() > 10, "screenshot is (nearly) uniform"
    differs = np.abs(scene_part - empty_background[:, int(0.42 * W) :]).sum(axis=2) > 30
    assert differs.mean() > 0.03, f"only {differs.mean():.1%} of the canvas differs from the empty viewer"


def test_error_check_catches_a_broken_page(tmp_path):
    """The status check is not blind: a command the viewer cannot decode shows up as an error."""
    import umsgpack

    bad = umsgpack.packb({"type": "set_object", "path": "/meshcat/x", "object": {"object": {"type": "NoSuchThing"}}})
    page = tmp_path / "broken.html"
    page.write_text(static_html([b"\xc1\xc1\xc1", bad], {"title": "broken"}, {}), encoding="utf-8")
    status, _, _ = _open(page, tmp_path, "view-broken")
    assert status["errors"], status


def test_fig6_object_is_drawn_and_leaves_the_forces_visible(tmp_path):
    """fig6.yaml describes its box: the page renders it without errors, the box tints the picture (compared with
    the same scene without it), and the force arrows inside it keep their colour (drawn after the translucent box)."""
    lg = load_grasp(*FIG6)
    a = analyze(lg.grasp)
    sol = standin_solution(a)
    imgs = {}
    for name, show in (("with", True), ("without", False)):
        sc = build_scene(lg, sol, None, a, options=SceneOptions(object=show))
        page = tmp_path / f"fig6-object-{name}.html"
        sc.save_html(page)
        status, img, stderr = _open(page, tmp_path, f"view-fig6-object-{name}")
        assert status["ready"] is True and status["errors"] == [], status
        assert _console_errors(stderr) == []
        imgs[name] = img
    right = slice(int(0.42 * W), None)
    diff = np.abs(imgs["with"][:, right] - imgs["without"][:, right]).sum(axis=2)
    assert (diff > 30).mean() > 0.01, "the object changes (almost) nothing on screen"
    # the force arrows' colour (the slip-margin colour of the legend) shows as much with the object as without
    col = np.array([int(sc.legend["contacts"][0]["color"][k:k + 2], 16) for k in (1, 3, 5)], dtype=float)

    def arrow_pixels(img):
        return int((np.abs(img[:, right] - col).sum(axis=2) < 40).sum())

    assert arrow_pixels(imgs["without"]) > 50
    assert arrow_pixels(imgs["with"]) > 0.8 * arrow_pixels(imgs["without"])
