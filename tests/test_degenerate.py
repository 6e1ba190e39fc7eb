"""Degenerate grasps get a clear, specific report, never a crash."""

import json

import numpy as np

from powergrasp.analysis import analyze
from powergrasp.grasp import Grasp

from conftest import DATA, FIG1

FIG1_URDF = FIG1[0]
PUSHERS = DATA / "pushers.urdf"


def write(tmp_path, text):
    p = tmp_path / "c.yaml"
    p.write_text(text)
    return p


def test_all_contacts_on_the_palm_h0(cli, tmp_path):
    y = write(tmp_path, """contacts:
  - {link: palm, frame: world, point: [0, 2, 1], normal: [0, -0.866, 0.5]}
  - {link: palm, frame: world, point: [0, 2, 3], normal: [0, -0.866, -0.5]}
  - {link: palm, frame: world, point: [1, 2, 2], normal: [0, -1, 0]}
""")
    r = cli("analyze", FIG1_URDF, y, "--json")
    assert r.code == 0, r.err
    d = json.loads(r.out)
    assert d["h"] == 0 and d["g"] == 3
    assert any("h = 0" in note for note in d["degenerate"])
    r = cli("analyze", FIG1_URDF, y)
    assert r.code == 0 and "h = 0" in r.out


def test_single_contact(cli, tmp_path):
    y = write(tmp_path, "contacts:\n  - {link: finger, frame: world, point: [0, 0, 2], normal: [0, 1, 0]}\n")
    r = cli("analyze", FIG1_URDF, y, "--json")
    assert r.code == 0, r.err
    d = json.loads(r.out)
    assert (d["g"], d["h"], d["rank_G"]) == (0, 0, 3)
    assert any("single contact" in n for n in d["degenerate"])
    assert len(d["unresistible_wrenches"]) == 3


def test_collinear_contacts_report_the_unresistible_wrench(cli, tmp_path):
    # a1 and b1 only: both on the x axis, rank G = 5, the moment about x is not resistible
    y = write(tmp_path, """contacts:
  - {name: a1, link: a1, point: [0.1, 0, 0], normal: [1, 0, 0]}
  - {name: b1, link: b1, point: [-0.1, 0, 0], normal: [-1, 0, 0]}
""")
    r = cli("analyze", PUSHERS, y, "--json")
    d = json.loads(r.out)
    assert d["rank_G"] == 5
    (w,) = d["unresistible_wrenches"]
    np.testing.assert_allclose(np.abs(w), [0, 0, 0, 1, 0, 0], atol=1e-12)
    assert any("rank G = 5" in n for n in d["degenerate"])


def test_load_outside_range_of_G_exits_3(cli, tmp_path):
    y = write(tmp_path, """contacts:
  - {name: a1, link: a1, point: [0.1, 0, 0], normal: [1, 0, 0]}
  - {name: b1, link: b1, point: [-0.1, 0, 0], normal: [-1, 0, 0]}
load: {wrench: [0, 0, 0, 1, 0, 0]}
""")
    r = cli("analyze", PUSHERS, y)
    assert r.code == 3
    assert "load" in r.err and "not in R(G)" in r.err and "(0, 0, 0, 1, 0, 0)" in r.err
    # a load inside R(G) is fine
    y.write_text(y.read_text().replace("[0, 0, 0, 1, 0, 0]", "[1, 0, 0, 0, 0, 0]"))
    assert cli("analyze", PUSHERS, y).code == 0


def test_many_contacts_work():
    rng = np.random.default_rng(0)
    n, m = 150, 12
    P = rng.normal(size=(n, 3))
    N = rng.normal(size=(n, 3))
    D = rng.normal(size=(3 * n, m))
    a = analyze(Grasp.from_arrays(P, N, D, load=[1, 2, 3, 0.1, 0.2, 0.3]))
    assert (a.rank_G, a.g, a.h) == (6, 3 * n - 6, m)  # generic D: every joint gives an internal force
    np.testing.assert_allclose(a.G @ a.E, 0, rtol=1e-5, atol=1e-9, err_msg="G E")
    assert a.load_residual < 1e-9


def test_many_contacts_from_files(cli, tmp_path):
    lines = ["contacts:"]
    for i in range(120):
        link = ("a1", "b1", "a2", "b2")[i % 4]
        lines.append(f"  - {{name: c{i}, link: {link}, point: [0.1, {0.001 * i}, {0.0005 * i}], normal: [1, 0, 0]}}")
    y = write(tmp_path, "\n".join(lines) + "\n")
    r = cli("analyze", PUSHERS, y, "--json")
    assert r.code == 0, r.err
    assert json.loads(r.out)["n"] == 120
