"""The bundled Allegro grasps: contacts really on the cylinder and on the link surfaces; what h says."""

import numpy as np
import pytest
import yaml

from powergrasp.analysis import analyze
from powergrasp.contact_search import Primitive, find_contacts, pose_matrix
from powergrasp.geometry import link_shapes, snap_point
from powergrasp.loading import load_grasp
from powergrasp.resources import example_robot_data_dir

from conftest import ROOT

pytestmark = pytest.mark.skipif(example_robot_data_dir() is None, reason="example-robot-data not installed")


def cylinder_of(path):
    """The cylinder recorded in the file's header (radius, length, pose)."""
    head = path.read_text().splitlines()[0]
    size = head.split("--size '")[1].split("'")[0].split()
    pose = head.split("--pose '")[1].split("'")[0].split()
    return Primitive("cylinder", tuple(float(s) for s in size), pose_matrix([float(p) for p in pose]))


@pytest.mark.parametrize("name", ["allegro_power", "allegro_fingertip"])
def test_contacts_lie_on_cylinder_and_links(name):
    path = ROOT / "contacts" / f"{name}.yaml"
    lg = load_grasp("allegro_right_hand", path)
    assert not [w for w in lg.warnings if "limits" in w]  # a real configuration, inside the joint limits
    obj = cylinder_of(path)
    r = obj.size[0]
    axis, c0 = obj.pose[:3, 2], obj.pose[:3, 3]
    shapes, _ = link_shapes(lg.hand.urdf)
    for i, p in enumerate(lg.grasp.points):
        d = p - c0
        radial = d - axis * (d @ axis)
        assert np.linalg.norm(radial) == pytest.approx(r, abs=2e-6)  # on the cylinder surface
        n = lg.grasp.normals[i]
        np.testing.assert_allclose(n, -radial / np.linalg.norm(radial), atol=1e-4)  # into the object
        link = lg.grasp.links[i]
        own = [s for s in shapes if s.link == link]
        _, _, gap = snap_point(own, lg.hand.link_placement(lg.q, link), p)
        assert gap < 2e-5  # on the link's collision surface
    # no link penetrates the cylinder
    _, _, nearest = find_contacts(lg.hand, lg.q, obj, np.inf)
    assert nearest[1] > -1e-6


def test_power_grasp_uses_palm_and_all_phalanges():
    lg = load_grasp("allegro_right_hand", ROOT / "contacts" / "allegro_power.yaml")
    links = set(lg.grasp.links)
    assert lg.grasp.n >= 8
    assert "palm_link" in links
    for f in (0, 1, 2):
        assert {f"link_{4 * f + 1}.0", f"link_{4 * f + 2}.0"} <= links  # proximal, middle
        assert f"link_{4 * f + 3}.0_tip" in links  # distal phalanx (its tip, fixed to link_{4f+3}.0)
    a = analyze(lg.grasp)
    assert (a.rank_G, a.g, a.h) == (6, 24, 12)
    assert a.E_agrees


def test_fingertip_grasp_controls_every_internal_force():
    lg = load_grasp("allegro_right_hand", ROOT / "contacts" / "allegro_fingertip.yaml")
    assert lg.grasp.n == 4 and all(l.endswith("_tip") for l in lg.grasp.links)
    a = analyze(lg.grasp)
    assert (a.rank_G, a.g, a.h) == (6, 6, 6)


def test_contacts_command_reproduces_the_power_grasp(cli, tmp_path):
    path = ROOT / "contacts" / "allegro_power.yaml"
    head = path.read_text().splitlines()[0]
    conf = yaml.safe_load(path.read_text())["configuration"]
    out = tmp_path / "p.yaml"
    size = head.split("--size '")[1].split("'")[0]
    pose = head.split("--pose '")[1].split("'")[0]
    args = ["contacts", "allegro_right_hand", "--object", "cylinder", "--size", size, "--pose", pose,
            "--configuration", ",".join(f"{k}={v}" for k, v in conf.items()), "--tol", "1e-5", "-o", out]
    r = cli(*args)
    assert r.code == 0, r.err
    mine = yaml.safe_load(out.read_text())["contacts"]
    ref = yaml.safe_load(path.read_text())["contacts"]
    assert [c["link"] for c in mine] == [c["link"] for c in ref]
    np.testing.assert_allclose([c["point"] for c in mine], [c["point"] for c in ref], atol=1e-6)
    # never overwrite without --force
    before = out.read_text()
    r = cli(*args)
    assert r.code == 2 and "-o" in r.err and "--force" in r.err
    assert out.read_text() == before
    assert cli(*args, "--force").code == 0
