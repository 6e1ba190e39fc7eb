"""The bundled Allegro grasps: contacts really on the cylinder and on the link surfaces; what h says."""

import numpy as np
import pytest
import yaml

from powergrasp.analysis import analyze
from powergrasp.contact_search import Primitive, find_contacts, pose_matrix
from powergrasp.geometry import link_shapes, snap_point
from powergrasp.loading import load_grasp

from conftest import CONTACTS



def cylinder_of(path):
    """The cylinder recorded in the file's header (radius, length, pose)."""
    head = path.read_text().splitlines()[0]
    size = head.split("--size '")[1].split("'")[0].split()
    pose = head.split("--pose '")[1].split("'")[0].split()
    return Primitive("cylinder", tuple(float(s) for s in size), pose_matrix([float(p) for p in pose]))


@pytest.mark.parametrize("name", ["allegro_power", "allegro_fingertip"])
def test_contacts_lie_on_cylinder_and_links(name):
    path = CONTACTS / f"{name}.yaml"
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


def test_power_grasp_uses_palm_all_phalanges_and_the_opposing_thumb():
    path = CONTACTS / "allegro_power.yaml"
    lg = load_grasp("allegro_right_hand", path)
    g = lg.grasp
    links = set(g.links)
    assert g.n >= 8
    assert "palm_link" in links
    for f in (0, 1, 2):
        assert {f"link_{4 * f + 1}.0", f"link_{4 * f + 2}.0"} <= links  # proximal, middle
        assert links & {f"link_{4 * f + 3}.0", f"link_{4 * f + 3}.0_tip"}  # distal phalanx (or its tip)
    thumb = [i for i, lk in enumerate(g.links) if lk in ("link_13.0", "link_14.0", "link_15.0", "link_15.0_tip")]
    assert len(thumb) >= 2
    # the thumb opposes: the contacts surround the cylinder (no free arc of 180 deg or more, so the normal
    # forces alone can squeeze it), and the thumb pushes from below (+z) while the fingers push down (-z)
    c = cylinder_of(path).pose[:3, 3]
    phi = np.sort(np.degrees(np.arctan2(g.points[:, 2] - c[2], g.points[:, 0] - c[0])) % 360)
    assert np.diff(np.r_[phi, phi[0] + 360]).max() < 150
    assert all(g.normals[i, 2] > 0.5 for i in thumb)
    fingers = [i for i, lk in enumerate(g.links) if lk.startswith("link_") and int(lk.split("_")[1].split(".")[0]) < 12]
    assert all(g.normals[i, 2] < -0.5 for i in fingers)
    a = analyze(g)
    # every touching finger and the thumb: all 16 joints act; 3n - 6 internal forces, fewer of them controllable
    assert (a.rank_G, a.g, a.h) == (6, 3 * g.n - 6, 16)
    assert a.h < a.g and a.E_agrees
    U = a.uncontrollable
    assert U.shape == (3 * g.n, a.g - a.h)
    np.testing.assert_allclose(U.T @ U, np.eye(a.g - a.h), atol=1e-10)
    np.testing.assert_allclose(a.G @ U, 0, atol=1e-10, err_msg="G U (uncontrollable forces are internal)")
    np.testing.assert_allclose(a.E.T @ U, 0, atol=1e-10, err_msg="E^T U (uncontrollable forces are not controllable)")


def test_fingertip_grasp_controls_every_internal_force():
    lg = load_grasp("allegro_right_hand", CONTACTS / "allegro_fingertip.yaml")
    assert lg.grasp.n == 4 and all(l.endswith("_tip") for l in lg.grasp.links)
    a = analyze(lg.grasp)
    assert (a.rank_G, a.g, a.h) == (6, 6, 6)
    assert a.uncontrollable.shape == (12, 0)


def test_both_grasps_hold_the_same_cylinder_with_the_same_settings():
    docs = {k: yaml.safe_load((CONTACTS / f"allegro_{k}.yaml").read_text()) for k in ("power", "fingertip")}
    for key in ("defaults", "load", "history", "controller"):
        assert docs["power"][key] == docs["fingertip"][key], key
    assert docs["power"]["load"]["force"] == pytest.approx([0, -0.3 * 9.81, 0], abs=1e-9)  # 0.3 kg along -y (hand frame)
    assert set(docs["power"]["load"]) == {"force"}  # at the moment origin, the cylinder's centre
    sizes = {k: cylinder_of(CONTACTS / f"allegro_{k}.yaml").size for k in docs}
    assert sizes["power"] == sizes["fingertip"] == (0.04, 0.2)
    for k, d in docs.items():  # the load acts at the cylinder's axis
        c = cylinder_of(CONTACTS / f"allegro_{k}.yaml").pose[:3, 3]
        np.testing.assert_allclose(d["object"]["origin"], c, atol=1e-12)


def test_contacts_command_reproduces_the_power_grasp(cli, tmp_path):
    path = CONTACTS / "allegro_power.yaml"
    head = path.read_text().splitlines()[0]
    conf = yaml.safe_load(path.read_text())["configuration"]
    out = tmp_path / "p.yaml"
    size = head.split("--size '")[1].split("'")[0]
    pose = head.split("--pose '")[1].split("'")[0]
    args = ["contacts", "allegro_right_hand", "--object", "cylinder", "--size", size, "--pose", pose,
            "--configuration", ",".join(f"{k}={v}" for k, v in conf.items()), "--tol", "1e-5", "--one-point", "-o", out]
    r = cli(*args)
    assert r.code == 0, r.err
    mine = yaml.safe_load(out.read_text())["contacts"]
    ref = yaml.safe_load(path.read_text())["contacts"]
    assert [c["link"] for c in mine] == [c["link"] for c in ref]
    np.testing.assert_allclose([c["point"] for c in mine], [c["point"] for c in ref], atol=1e-6)
    # never overwrite without --force
    before = out.read_text()
    r = cli(*args)
    assert r.code == 2 and "-o" in r.err and "--overwrite" in r.err
    assert out.read_text() == before
    assert cli(*args, "--force").code == 0


@pytest.mark.parametrize("name", ["allegro_power", "allegro_fingertip"])
def test_fingers_thumb_and_palm_do_not_overlap(name):
    """Realistic posture: the collision shapes of different fingers, the thumb and the palm keep apart."""
    import itertools

    import coal

    from powergrasp.contact_search import _transform
    from powergrasp.geometry import coal_geometry

    lg = load_grasp("allegro_right_hand", CONTACTS / f"{name}.yaml")
    shapes, _ = link_shapes(lg.hand.urdf)
    groups = {f: [f"link_{4 * f + k}.0" for k in (1, 2, 3)] + [f"link_{4 * f + 3}.0_tip"] for f in range(3)}
    groups["thumb"] = ["link_14.0", "link_15.0", "link_15.0_tip"]
    groups["palm"] = ["palm_link"]  # (link_0.0, link_4.0, link_8.0, link_12.0, link_13.0 sit in the palm by design)

    def placed(s):
        R, p = lg.hand.link_placement(lg.q, s.link)
        O = s.geometry.origin
        return coal_geometry(s), _transform(R @ O[:3, :3], R @ O[:3, 3] + p)

    for (_, la), (_, lb) in itertools.combinations(groups.items(), 2):
        for a in [s for s in shapes if s.link in la]:
            for b in [s for s in shapes if s.link in lb]:
                d = coal.distance(*placed(a), *placed(b), coal.DistanceRequest(), coal.DistanceResult())
                assert d > 0, (a.link, b.link, d)
