"""A batch row's parse and grasp build on their cheap paths give the very objects of the step-by-step ones.

* a plain contact (``spec._plain_contact``: a contact search's, a batch row's) equals the full per-key parse
  (``spec._contact``) field by field, float bits and the stiffness object included; every contact it declines
  (duplicate or generated names that collide, a non-unit or zero normal, ints, NaN, another frame, other keys, soft
  defaults ...) goes through the full parse, its message and warnings unchanged;
* the normal's arithmetic on floats (``spec._unit``) and the load's cross product (``_Reader.wrench``) equal numpy's
  array arithmetic written here as the reader wrote it before, bit for bit;
* ``build_grasp`` with the worker's ``HandPart`` equals it without, the block diagonal of the stiffnesses equals
  one made block by block, the world points taken at once equal the per-contact loop's;
* on the DexGraspNet rows (contacts found on the mesh) and on bad rows, every output cell of ``evaluate_row`` is the
  same with the plain-contact path switched off.
"""

from __future__ import annotations

import copy
import math
import os
import struct
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT
from powergrasp import spec as S
from powergrasp.errors import InputError
from powergrasp.loading import _block_diag, _contact_points, build_grasp, hand_part, load_hand
from powergrasp.spec import parse_document, with_contacts

DATASET = Path(os.environ.get("POWERGRASP_DEXGRASPNET", ROOT.parent / "shared" / "datasets" / "dexgraspnet_shadow"))
HAND = DATASET / "hand" / "shadow_hand_dexgraspnet.urdf"
needs_dataset = pytest.mark.skipif(not (DATASET / "grasps.jsonl").is_file(), reason="shared dataset not present")
SETTINGS = {"root": "robot0:palm", "defaults": {"mu": 0.5, "f_min": 0.1, "f_max": 10.0}, "load": {"force": [0, 0, -1]}}


def _bits(x):
    """A value with every float as its 8 bytes (arrays: dtype, shape, bytes): equal means equal bit for bit."""
    if isinstance(x, float):
        return ("f", struct.pack("<d", x))
    if isinstance(x, np.ndarray):
        return ("a", x.dtype.str, x.shape, x.tobytes())
    if isinstance(x, (tuple, list)):
        return tuple(_bits(v) for v in x)
    if isinstance(x, dict):
        return tuple((k, _bits(v)) for k, v in x.items())
    return (type(x).__name__, x)


def _contact_bits(c: S.ContactSpec):
    return _bits(dict(vars(c)))  # every field, in the order of its __dict__


def _full(monkeypatch):
    """Switch the plain-contact path off: every contact by the step-by-step parse."""
    monkeypatch.setattr(S, "_plain_contact", lambda *a, **k: None)


def _parse(raw_contacts, defaults=None, full=False):
    """(contacts, warnings) or the InputError's line, of a contacts list under ``defaults``."""
    rd = S._Reader("f.yaml")
    dflt, k_default = S._defaults(rd, defaults)
    if full:
        seen: dict = {}
        try:
            return tuple(S._contact(rd, c, i, seen, dflt, k_default) for i, c in enumerate(raw_contacts)), rd.warnings
        except InputError as exc:
            return exc.one_line(), rd.warnings
    try:
        return S._contacts(rd, raw_contacts, dflt, k_default), rd.warnings
    except InputError as exc:
        return exc.one_line(), rd.warnings


def _old_direction(v):
    """The reader's normalisation as it was written on arrays (the reference for the float arithmetic)."""
    a = np.array(v, dtype=float)
    big = max(abs(x) for x in a.tolist())
    if not big > 0:
        return None, 0.0  # (refused: is zero)
    u = a / big
    length = math.sqrt(u.dot(u))
    return tuple((u / length).tolist()), big * length


def _plain(i, rng, scale=1.0):
    n = rng.standard_normal(3)
    n = n / np.linalg.norm(n)
    return {"name": f"link{i % 4}#{i}", "link": f"link{i % 4}", "frame": "world",
            "point": [float(x) for x in rng.standard_normal(3) * scale], "normal": [float(x) for x in n]}


DEFAULTS = [None, {"mu": 0.3, "f_min": 0.0, "f_max": 4.0}, {"stiffness": [1.0, 2.0, 3.0]}, {"stiffness": 2.5},
            {"model": "frictionless"}, {"model": "soft", "mu_torsion": 0.01}, {"model": "soft", "mu_torsion": 0.01,
             "stiffness": [1.0, 2.0, 3.0, 0.1]}, {"model": "soft", "mu_torsion": 0.02, "stiffness": 3.0},
            {"model": "soft"}, {"model": "soft", "mu_torsion": 0.01, "stiffness": [1.0, 2.0, 3.0]},
            {"model": "frictionless", "stiffness": [1.0, 2.0, 3.0]}, {"stiffness": [1.0, 2.0, 3.0, 4.0]}]


@pytest.mark.parametrize("defaults", DEFAULTS)
def test_plain_contacts_are_the_full_parse_bit_for_bit(defaults):
    rng = np.random.default_rng(11)
    raw = [_plain(i, rng, 10.0 ** rng.integers(-6, 3)) for i in range(40)]
    fast, w_fast = _parse(copy.deepcopy(raw), defaults)
    full, w_full = _parse(copy.deepcopy(raw), defaults, full=True)
    assert w_fast == w_full
    if isinstance(full, str):  # a defaults section that does not fit the contacts: the same first error
        assert fast == full and "contacts[0]" in full
        return
    assert len(fast) == len(full) == 40
    for a, b in zip(fast, full):
        assert _contact_bits(a) == _contact_bits(b)
    # the stiffnesses shared as the full parse shares them: the default's own array, or one made per contact
    assert [a.stiffness is fast[0].stiffness for a in fast] == [b.stiffness is full[0].stiffness for b in full]
    for a, c in zip(fast, raw):  # and the normal is the arithmetic written on arrays
        assert _bits(a.normal) == _bits(_old_direction(c["normal"])[0])
        assert _bits(a.point) == _bits(tuple(np.array(c["point"], dtype=float).tolist()))


BAD = [
    ("generated names collide", lambda r: r[1].update(name="link0#0")),
    ("default name collides", lambda r: (r[0].pop("name"), r[3].update(name="c1"))),
    ("no name", lambda r: r[2].pop("name")),
    ("int name", lambda r: r[2].update(name=7)),
    ("bool name", lambda r: r[2].update(name=False)),
    ("non-unit normal", lambda r: r[2].update(normal=[0.0, 0.0, 2.0])),
    ("nearly unit normal", lambda r: r[2].update(normal=[0.0, 0.0, 1.0 + 2e-6])),
    ("unit to 1e-7", lambda r: r[2].update(normal=[0.0, 0.6, 0.8 + 1e-7])),
    ("zero normal", lambda r: r[2].update(normal=[0.0, 0.0, 0.0])),
    ("tiny normal", lambda r: r[2].update(normal=[1e-12, 0.0, 0.0])),
    ("int normal", lambda r: r[2].update(normal=[0, 1, 0])),
    ("nan point", lambda r: r[2].update(point=[0.0, math.nan, 0.0])),
    ("inf normal", lambda r: r[2].update(normal=[0.0, math.inf, 0.0])),
    ("huge point", lambda r: r[2].update(point=[0.0, 1e16, 0.0])),
    ("short point", lambda r: r[2].update(point=[0.0, 1.0])),
    ("tuple point", lambda r: r[2].update(point=(0.0, 1.0, 2.0))),
    ("string point", lambda r: r[2].update(point="0 0 0")),
    ("no point", lambda r: r[2].pop("point")),
    ("no link", lambda r: r[2].pop("link")),
    ("empty link", lambda r: r[2].update(link="")),
    ("frame link", lambda r: r[2].update(frame="link")),
    ("no frame", lambda r: r[2].pop("frame")),
    ("frame typo", lambda r: r[2].update(frame="wrld")),
    ("other key", lambda r: r[2].update(mu=0.2)),
    ("unknown key", lambda r: r[2].update(colour="red")),
    ("snap", lambda r: r[2].update(snap=True, frame="link")),
    ("not a mapping", lambda r: r.__setitem__(2, [1, 2])),
    ("soft one", lambda r: r[2].update(model="soft", mu_torsion=0.01)),
]


@pytest.mark.parametrize("case", BAD, ids=[b[0] for b in BAD])
@pytest.mark.parametrize("defaults", [None, {"model": "soft", "mu_torsion": 0.01}, {"model": "soft"}])
def test_contacts_the_plain_path_declines_give_the_full_parse_messages(case, defaults):
    rng = np.random.default_rng(5)
    raw = [_plain(i, rng) for i in range(5)]
    case[1](raw)
    fast, w_fast = _parse(copy.deepcopy(raw), defaults)
    full, w_full = _parse(copy.deepcopy(raw), defaults, full=True)
    assert w_fast == w_full
    if isinstance(full, str):
        assert fast == full
    else:
        assert [_contact_bits(c) for c in fast] == [_contact_bits(c) for c in full]


def test_some_messages_of_declined_contacts():
    rng = np.random.default_rng(5)
    raw = [_plain(i, rng) for i in range(3)]
    raw[1]["name"] = "link0#0"
    assert _parse(raw)[0] == "f.yaml: contacts[1].name: duplicate contact name 'link0#0' (also contacts[0])"
    raw = [_plain(i, rng) for i in range(3)]
    raw[2]["normal"] = [0.0, 0.0, 0.0]
    assert _parse(raw)[0] == "f.yaml: contacts[2].normal: is zero: a normal must point into the object"
    raw = [_plain(i, rng) for i in range(3)]
    raw[1]["normal"] = [0.0, 3.0, 4.0]
    got, warnings = _parse(raw)
    assert warnings == ["f.yaml: contacts[1].normal: not a unit vector (norm 5); normalised"]
    assert got[1].normal == (0.0, 0.6, 0.8)
    assert _parse([_plain(0, rng)], {"model": "soft"})[0].startswith(
        "f.yaml: contacts[0].mu_torsion: missing: a soft contact needs its torsional friction coefficient")


def test_unit_is_the_array_arithmetic_bit_for_bit():
    rng = np.random.default_rng(7)
    for k in range(20000):
        v = rng.standard_normal(3) * 10.0 ** rng.integers(-300, 15)
        if k % 7 == 0:
            v[rng.integers(3)] = 0.0
        if k % 11 == 0:
            v = np.round(v * 4) / 4 + 1.0  # ties and exact values
        if k % 13 == 0:
            v = -v
        v = [float(x) for x in v]
        unit, norm = S._unit(v)
        want, want_norm = _old_direction(v)
        assert struct.pack("<d", norm) == struct.pack("<d", want_norm)
        if want_norm > 0:
            assert _bits(unit) == _bits(want)
    assert S._unit([0.0, -0.0, 0.0]) == (None, 0.0)
    rd = S._Reader("f")
    assert rd.direction([0.0, 3.0, 4.0], "n") == (0.0, 0.6, 0.8) and rd.warnings


def test_load_wrench_is_numpys_cross_bit_for_bit():
    rd = S._Reader("f")
    rng = np.random.default_rng(9)
    for k in range(3000):
        f, at, m, o = (rng.standard_normal(3) * 10.0 ** rng.integers(-8, 4) for _ in range(4))
        if k % 5 == 0:
            f[rng.integers(3)] = -0.0
        if k % 3 == 0:
            o = np.zeros(3)
        keys = {"force": [float(x) for x in f], "at": [float(x) for x in at], "moment": [float(x) for x in m]}
        for drop in ((), ("at",), ("moment",), ("at", "moment"), ("force",), ("force", "at")):
            mm = {key: v for key, v in keys.items() if key not in drop}
            F = np.array(mm["force"]) if "force" in mm else np.zeros(3)
            A = np.array(mm["at"]) if "at" in mm else o
            M = np.array(mm["moment"]) if "moment" in mm else np.zeros(3)
            want = np.concatenate([F, np.cross(A - o, F) + M])
            got = rd.wrench(mm, "load", o)
            assert got.dtype == np.float64 and got.tobytes() == want.tobytes(), (mm, o)
    assert rd.wrench({"force": [0, 0, -1]}, "load", np.zeros(3)).tobytes() == np.array([0, 0, -1.0, 0, 0, 0]).tobytes()


def test_reader_numbers_keep_the_rule():
    rd = S._Reader("f")
    x = 0.1 + 0.2
    assert rd.number(x, "a") is x
    assert rd.numbers({"a": 1, "b": np.float32(0.5), "c": x}, "configuration") == {"a": 1.0, "b": 0.5, "c": x}
    for bad, msg in ((math.nan, "must be finite, got nan"), (True, "must be a number, got True"), ("1", "got '1'"),
                     (1e16, "magnitude at most 1e15"), (10**16, "magnitude at most 1e15"), (-math.inf, "finite")):
        with pytest.raises(InputError, match=msg) as e:
            rd.numbers({"j1": 0.0, "j2": bad}, "configuration")
        assert e.value.field == "configuration.j2"
    assert rd.pose([0.0, 1, 2.5], "p") == (0.0, 1.0, 2.5, 0.0, 0.0, 0.0)
    with pytest.raises(InputError, match=r"must be finite") as e:
        rd.pose([0.0, 1.0, 2.0, math.nan, 0.0, 0.0], "hand_pose")
    assert e.value.field == "hand_pose[3]"
    with pytest.raises(InputError, match="must be > 0") as e:
        rd.number(-0.0, "k", positive=True)


def _allegro_doc():
    import yaml

    doc = yaml.safe_load((ROOT / "contacts" / "allegro_power.yaml").read_text())
    return doc


def _grasp_bits(loaded):
    g = loaded.grasp
    return (_bits([g.points, g.normals, g.D, g.K, g.mu, g.f_min, g.f_max, g.origin, g.load]), g.contact_names, g.links,
            g.joint_names, None if g.tau_max is None else g.tau_max.tobytes(), loaded.warnings, _bits(loaded.q))


def test_build_grasp_with_the_hand_part_is_without_it():
    hand = load_hand("allegro_right_hand")
    doc = _allegro_doc()
    settings = parse_document({"actuated": ["joint_1.0", "joint_2.0", "joint_5.0"], "root": "palm_link"}, "s.yaml",
                              contacts_required=False)
    part = hand_part(hand, settings)
    row = copy.deepcopy(doc)  # (its root, actuated, transmission: the settings')
    spec = parse_document(copy.deepcopy(row), "r.yaml", settings=settings)
    assert part.fits(spec)
    assert _grasp_bits(build_grasp(hand, spec, part)) == _grasp_bits(build_grasp(hand, spec))
    other = parse_document(copy.deepcopy(doc), "r.yaml")  # its own sections: the part does not fit, found again
    assert not part.fits(other)
    assert _grasp_bits(build_grasp(hand, other, part)) == _grasp_bits(build_grasp(hand, other))
    assert build_grasp(hand, other, part).grasp.m == 16 and build_grasp(hand, spec, part).grasp.m == 3
    bad = copy.deepcopy(row)
    bad["contacts"][2]["link"] = "nope"
    with pytest.raises(InputError) as e:
        build_grasp(hand, parse_document(bad, "r.yaml", settings=settings), part)
    assert e.value.one_line().startswith("r.yaml: contacts[2].link: unknown link 'nope'")


def test_block_diagonal_and_world_points_are_the_per_block_ones():
    rng = np.random.default_rng(1)
    for blocks in ([rng.standard_normal((3, 3)) for _ in range(7)], [np.eye(3)] * 5,
                   [rng.standard_normal((k, k)) for k in (3, 4, 1, 3)], [np.eye(3)]):
        c = sum(b.shape[0] for b in blocks)
        want = np.zeros((c, c))
        a = 0
        for b in blocks:
            want[a:a + b.shape[0], a:a + b.shape[0]] = b
            a += b.shape[0]
        got = _block_diag(blocks)
        assert got.shape == want.shape and got.tobytes() == want.tobytes() and got.flags.c_contiguous
    hand = load_hand("allegro_right_hand")
    doc = _allegro_doc()
    spec = parse_document(copy.deepcopy(doc), "r.yaml")
    part = hand_part(hand, spec)
    q, _ = hand.configuration(spec.configuration)
    P, N = _contact_points(hand, spec, q, part.links, [])
    assert P.tobytes() == np.array([list(c.point) for c in spec.contacts]).tobytes()
    assert N.tobytes() == np.array([list(c.normal) for c in spec.contacts]).tobytes()
    mixed = copy.deepcopy(doc)  # one contact in its link's frame: the loop
    mixed["contacts"][3]["frame"] = "link"
    spec2 = parse_document(mixed, "r.yaml")
    P2, _N2 = _contact_points(hand, spec2, q, part.links, [])
    assert P2[:3].tobytes() == P[:3].tobytes() and not np.allclose(P2[3], P[3])
    bad = copy.deepcopy(doc)
    bad["contacts"][5]["link"] = "nope"
    with pytest.raises(InputError) as e:
        _contact_points(hand, parse_document(bad, "r.yaml"), q, part.links, [])
    assert e.value.field == "contacts[5].link"


def _rows_records(monkeypatch, job, rows, full):
    from powergrasp.batch.worker import Context, evaluate_row

    if full:
        _full(monkeypatch)
    ctx = Context(job)
    recs = [evaluate_row(ctx, r, i) for i, r in enumerate(rows)]
    monkeypatch.undo()
    return [{k: _bits(v) for k, v in r.items() if k != "time_s"} for r in recs]


def _bad_rows(r0: dict) -> list[dict]:
    def mk(**kw):
        return {**copy.deepcopy(r0), **kw}

    conf = dict(r0["configuration"])
    hp = list(r0["hand_pose"])
    hp[1] = math.nan
    given = [{"link": "robot0:ffdistal", "point": [0.0, 0.0, 0.01], "normal": [0.0, 1.0, 0.0], "frame": "world"},
             {"link": "robot0:thdistal", "point": [0.0, 0.0, 0.02], "normal": [0.0, -1.0, 0.0], "frame": "world"}]
    return [
        mk(configuration={**conf, "robot0:NOPE": 0.1}),
        mk(configuration={**conf, "robot0:FFJ3": math.nan}),
        mk(hand_pose=hp),
        mk(object={**r0["object"], "mesh": "objects/nope.obj"}),
        mk(object={**r0["object"], "pose": [0.5, 0.5, 0.5]}),
        mk(contacts=given),
        mk(contacts=[given[0], {**given[1], "link": "robot0:nope"}]),
        mk(contacts=[given[0], {**given[1], "normal": [0.0, 0.0, 2.0]}]),
        mk(contacts=[given[0], {**given[1], "frame": "body"}]),
        mk(contacts=[given[0], {**given[1], "name": "robot0:ffdistal", "link": "robot0:ffdistal"},
                     {**given[1], "name": "c1"}]),
        mk(contacts=[{**given[0], "name": "c2"}, given[1]]),
        mk(root="robot0:forearm"),
    ]


@needs_dataset
def test_dataset_and_bad_rows_every_cell_the_same_with_the_full_parse(monkeypatch):
    from powergrasp.batch import make_job
    from powergrasp.batch.rows import read_table

    tab = read_table(DATASET / "grasps.jsonl")
    rows = tab.rows[:12] + _bad_rows(tab.rows[0])
    for settings in (SETTINGS, {**SETTINGS, "defaults": {"model": "soft", "mu_torsion": 0.01}},
                     {**SETTINGS, "defaults": {"model": "soft"}}):
        job = make_job(HAND, settings, folder=tab.folder, source=tab.source, tol=2e-3, backend="numpy",
                       max_load=False)
        fast = _rows_records(monkeypatch, job, rows, full=False)
        full = _rows_records(monkeypatch, job, rows, full=True)
        assert fast == full
        statuses = [r["status"][1] for r in fast]
        assert statuses.count("input_error") >= 8
        if "mu_torsion" in settings["defaults"] or "model" not in settings["defaults"]:
            assert "ok" in statuses


@needs_dataset
def test_found_contacts_take_the_plain_path_and_equal_the_full_parse(monkeypatch):
    from powergrasp.batch import make_job
    from powergrasp.batch.rows import read_table
    from powergrasp.batch.worker import Context, _document, _found_contacts

    tab = read_table(DATASET / "grasps.jsonl")
    job = make_job(HAND, SETTINGS, folder=tab.folder, source=tab.source, tol=2e-3, backend="numpy")
    ctx = Context(job)
    calls = []
    plain = S._plain_contact

    def counted(*a, **k):
        out = plain(*a, **k)
        calls.append(out is not None)
        return out

    for i, row in enumerate(tab.rows[:10]):
        doc, source = _document(job, row, i)
        spec = parse_document(doc, source, job.folder, contacts_required=False, settings=ctx.settings_spec)
        doc["contacts"] = _found_contacts(ctx, spec, doc, source)
        monkeypatch.setattr(S, "_plain_contact", counted)
        fast = with_contacts(spec, copy.deepcopy(doc))
        _full(monkeypatch)
        full = with_contacts(spec, copy.deepcopy(doc))
        monkeypatch.undo()
        assert fast.warnings == full.warnings
        assert [_contact_bits(c) for c in fast.contacts] == [_contact_bits(c) for c in full.contacts]
        assert _grasp_bits(build_grasp(ctx.hand, fast, ctx.part)) == _grasp_bits(build_grasp(ctx.hand, full))
    assert calls and all(calls)  # every found contact is plain
