"""Issue 9, "wrong results and misleading text": each test failed before its fix.

* the "smallest margin over the run" of ``simulate`` is the smallest per-step margin (it was the largest);
* ``simulate(phase1=...)`` runs the phase 1 it is asked for (a nested function shadowed the argument),
  through the same policy as ``optimize``;
* the equilibrium test (load in R(G)) allows for the 9 significant digits powergrasp writes, follows
  ``--tol`` and states its tolerance; one test for every command;
* ``view --simulate`` runs the file's ``history:`` and ``controller:`` as ``simulate`` does;
* an infeasible problem without a load does not blame the load; InfeasibleError carries its data;
* ``powergrasp contacts`` names the links just outside ``--tol``, with a ``--tol`` that includes them.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import DATA, FIG1, FIG1_SIM, FIG6, FIG6_SIM
from powergrasp import Grasp, load_grasp
from powergrasp.analysis import COORDINATE_PRECISION, analyze
from powergrasp.contact_search import FoundContact, Primitive, contacts_document, pose_matrix
from powergrasp.control import simulate
from powergrasp.errors import InfeasibleError, InputError
from powergrasp.optimize import optimize, robustness
from powergrasp.controller import Controller, LoadEvent, LoadHistory
from powergrasp.scenario import scenario_from_spec

PUSHERS = DATA / "pushers.urdf"


@pytest.fixture(autouse=True)
def _numpy_backend(monkeypatch):
    monkeypatch.setenv("POWERGRASP_BACKEND", "numpy")


# --- 1. the smallest margin over the run ---------------------------------------------------------------------------


def _run_margin(text: str) -> float:
    m = re.search(r"smallest margin over the run (\S+) \(at t = (\S+) s\)", text)
    assert m, text
    return float(m.group(1))


def test_history_message_is_the_smallest_margin_of_the_run():
    lg = load_grasp(FIG1[0], FIG1_SIM)
    hist, ctrl = scenario_from_spec(lg.spec, analyze(lg.grasp).h)
    H = simulate(lg.grasp, history=hist, controller=ctrl)
    worst = float(H.min_margin.min())
    assert H.min_margin.max() - worst > 0.05  # fig. 1: 0.1419 at best, 0.0881 at worst: the test can tell
    assert _run_margin(H.message) == pytest.approx(worst, rel=1e-3), H.message
    k = int(np.argmin(H.min_margin))
    assert f"(at t = {H.times[k]:.4g} s)" in H.message
    assert H.to_dict()["worst_min_margin"] == worst


def test_simulate_prints_the_worst_margin_as_json_does(cli):
    r = cli("simulate", FIG1[0], FIG1_SIM)
    assert r.code == 0, r.err
    j = cli("simulate", FIG1[0], FIG1_SIM, "--json")
    d = json.loads(j.out)
    assert _run_margin(r.out) == pytest.approx(d["worst_min_margin"], rel=1e-3)
    assert d["worst_min_margin"] == pytest.approx(min(d["min_margin"]))


# --- 2. phase 1 of simulate -----------------------------------------------------------------------------------------


@pytest.fixture
def barrier_calls(monkeypatch):
    """Count the calls of the barrier phase 1 (the one that the shadowed argument could never select)."""
    import importlib

    opt = importlib.import_module("powergrasp.optimize")  # the module (powergrasp.optimize is also the function)

    calls = []
    real = opt.barrier_start

    def counted(cost, w):
        calls.append(1)
        return real(cost, w)

    monkeypatch.setattr(opt, "barrier_start", counted)
    return calls


@pytest.mark.parametrize("phase1", ["barrier", "clarabel"])
def test_simulate_runs_the_phase1_asked_for(fig6, barrier_calls, phase1):
    H = simulate(fig6, controller=Controller(duration=0.05), phase1=phase1, backend="numpy")
    assert H.phase1 == phase1 and H.to_dict()["phase1"] == phase1
    assert f"phase-1 point ({phase1}:" in H.events[0]
    assert (len(barrier_calls) > 0) == (phase1 == "barrier")
    # the same policy as optimize: same start for the same choice
    sol = optimize(fig6, phase1=phase1, backend="numpy")
    assert sol.phase1 == phase1
    np.testing.assert_allclose(H.y[0], sol.start, rtol=1e-12, atol=1e-12, err_msg="start of simulate vs optimize")


@pytest.mark.parametrize("phase1", ["barrier", "clarabel"])
def test_replans_use_the_phase1_asked_for(fig6, barrier_calls, phase1):
    w = np.asarray(fig6.load)
    y_edge = 0.05 * optimize(fig6).y  # strictly feasible for w, not for 6 w: the step forces a re-plan
    ctrl = Controller(method="gradient", zeta=1e-6, duration=0.05, y0=y_edge)
    H = simulate(fig6, history=LoadHistory(w, (LoadEvent("step", 5 * w, start=0.02),)), controller=ctrl,
                 phase1=phase1, backend="numpy")
    assert H.phase1 == "" and not H.stopped
    replans = [e for e in H.events if "re-planned" in e]
    assert replans and all(e.endswith(f"re-planned by phase 1 ({phase1})") for e in replans), H.events
    assert (len(barrier_calls) > 0) == (phase1 == "barrier")


def test_simulate_refuses_an_unknown_phase1(fig6):
    with pytest.raises(InputError, match="phase 1"):
        simulate(fig6, controller=Controller(y0=optimize(fig6).y), phase1="simplex")


# --- 3. the equilibrium test -----------------------------------------------------------------------------------------

# A two-finger pinch of a sphere (rank G = 5): the line through the two contacts passes through the centre,
# where the weight acts. Written by the writer of `powergrasp contacts` (9 significant digits), the rounded
# line misses the rounded centre by ~1e-10 m: a relative residual of 3e-8 that the old 1e-9 test refused.
PINCH_C = np.array([0.010916860552871333, 0.5131535266745263, -0.36898840295006496])
PINCH_U = np.array([1.0, 0.05375435198183329, 0.0051259046324508145]) / np.linalg.norm(
    [1.0, 0.05375435198183329, 0.0051259046324508145])
PINCH_R = 0.015961920934828504


def _pinch(tmp_path: Path, load: str = "load: {force: [0, 0, -2.943]}", name: str = "pinch.yaml") -> Path:
    prim = Primitive("sphere", (PINCH_R,), pose_matrix(list(PINCH_C)))
    found = [FoundContact("a1", PINCH_C - PINCH_R * PINCH_U, PINCH_U, 0.0),
             FoundContact("b1", PINCH_C + PINCH_R * PINCH_U, -PINCH_U, 0.0)]
    text = contacts_document(found, prim, {}, header="a pinch")
    f = tmp_path / name
    f.write_text(text + "defaults: {mu: 0.8, f_min: 0.2, f_max: 10.0}\n" + load + "\n")
    return f


def test_rounded_pinch_is_resistible_everywhere(cli, tmp_path):
    f = _pinch(tmp_path)
    g = load_grasp(PUSHERS, f).grasp
    a = analyze(g)
    eq = a.equilibrium(g.load)
    assert a.rank_G == 5 and 1e-9 < eq.residual <= eq.tolerance  # refused by the old test, not by the new one
    assert eq.tolerance >= COORDINATE_PRECISION and a.load_residual == eq.residual
    sol = optimize(g, a)
    assert sol.converged and sol.min_margin > 0
    assert robustness(g, g.load, a).s_max > 1  # the same test decides --max-load
    for args in (("analyze",), ("optimize",), ("optimize", "--max-load", "load"),
                 ("simulate", "--duration", "0.05"), ("view", "--solve", "--html", tmp_path / "p.html")):
        r = cli(args[0], PUSHERS, f, *args[1:])
        assert r.code == 0, (args, r.err)


def test_a_load_really_outside_R_G_is_still_refused(cli, tmp_path):
    moment = ", ".join(f"{x:.9g}" for x in 0.01 * PINCH_U)  # a moment about the line through the contacts
    f = _pinch(tmp_path, f"load: {{force: [0, 0, -2.943], moment: [{moment}]}}")
    g = load_grasp(PUSHERS, f).grasp
    with pytest.raises(InfeasibleError) as exc:
        optimize(g)
    e = exc.value
    assert e.field == "load" and e.residual > e.tolerance and e.load == pytest.approx(tuple(g.load))
    assert f"tolerance {e.tolerance:.1e}" in e.message and "rank G = 5" in e.message
    for args in (("analyze",), ("optimize",), ("simulate",), ("view", "--solve", "--html", tmp_path / "p.html")):
        r = cli(args[0], PUSHERS, f, *args[1:])
        assert r.code == 3, (args, r.err)
        assert "no contact force" in r.err or "no contact forces balance" in r.err
        assert "tolerance" in r.err and len(r.err.strip().splitlines()) == 1, r.err
    assert not (tmp_path / "p.html").exists()


def test_the_equilibrium_tolerance_follows_tol(cli, tmp_path):
    # a small moment about the pinch line: relative residual ~1e-5, above the default tolerance
    moment = ", ".join(f"{x:.9g}" for x in 4.7e-7 * PINCH_U)
    f = _pinch(tmp_path, f"load: {{force: [0, 0, -2.943], moment: [{moment}]}}")
    g = load_grasp(PUSHERS, f).grasp
    eq = analyze(g).equilibrium(g.load)
    assert 1e-6 < eq.residual < 1e-4 and not eq.ok
    assert analyze(g, tol=1e-4).equilibrium(g.load).ok
    assert cli("analyze", PUSHERS, f).code == 3
    r = cli("analyze", PUSHERS, f, "--tol", "1e-4", "--json")
    assert r.code == 0, r.err
    assert json.loads(r.out)["equilibrium_tolerance"] == 1e-4


def test_exact_grasps_keep_their_tight_test():
    # fig. 6 (small integer coordinates): the tolerance stays at the coordinates' precision
    g = load_grasp(*FIG6).grasp
    a = analyze(g)
    assert a.equilibrium_tol == pytest.approx(COORDINATE_PRECISION * max(1.0, 3.0 / np.sqrt(3.25)))
    assert a.equilibrium(g.load).residual < 1e-14
    # a two-contact grasp: a moment of 1e-6 (relative) about the contact line is refused
    two = Grasp.from_arrays([[0, 0, 0], [1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], np.eye(6), mu=0.7, f_min=0.1,
                            f_max=10.0, load=[0, 0, -1, 1e-6, 0, 0])
    with pytest.raises(InfeasibleError, match="tolerance"):
        optimize(two)


# --- 4. view --simulate runs what simulate runs ----------------------------------------------------------------------


def test_view_simulate_animates_the_files_scenario(cli, tmp_path, monkeypatch):
    import powergrasp.view as scene  # the CLI builds the scene through powergrasp.view

    seen = []
    real = scene.build_scene

    def spy(loaded, solution, history, *args, **kwargs):
        seen.append(history)
        return real(loaded, solution, history, *args, **kwargs)

    monkeypatch.setattr(scene, "build_scene", spy)
    r = cli("view", FIG6[0], FIG6_SIM, "--simulate", "--html", tmp_path / "a.html")
    assert r.code == 0, r.err
    d = json.loads(cli("simulate", FIG6[0], FIG6_SIM, "--json").out)
    (H,) = seen
    assert len(H.times) == len(d["times"]) == 201  # controller: duration 2 s, dt 0.01 s (the default is 1 s)
    assert f"animation of {len(d['times'])} samples" in " ".join(r.out.split())
    np.testing.assert_allclose(H.times, d["times"], err_msg="times")
    np.testing.assert_allclose(H.loads, d["loads"], err_msg="loads (history: step and sine)")
    np.testing.assert_allclose(H.y, d["y"], rtol=1e-9, atol=1e-9, err_msg="y")


def test_view_simulate_refuses_bad_sections(cli, tmp_path):
    base = FIG6[1].read_text()
    for extra, name in (("controller: {zeta: -1}\n", "controller.zeta"),
                        ("history:\n  - {kind: jump, time: 0.5, force: [0, 0, 1]}\n", "history[0].kind")):
        f = tmp_path / "bad.yaml"
        f.write_text(base + extra)
        r = cli("view", FIG6[0], f, "--simulate", "--html", tmp_path / "b.html")
        assert r.code == 2 and name in r.err, r.err
        assert cli("simulate", FIG6[0], f).code == 2
    assert not (tmp_path / "b.html").exists()


def test_view_simulate_exit_3_when_the_run_stops(cli, tmp_path):
    f = tmp_path / "ramp.yaml"
    f.write_text(FIG6[1].read_text() + (
        "history:\n  - {kind: ramp, start: 0.1, end: 0.5, force: [0, 0, 60], at: [1, 1.5, 1]}\n"
        "controller: {duration: 0.6}\n"))
    r = cli("view", FIG6[0], f, "--simulate", "--html", tmp_path / "s.html")
    s = cli("simulate", FIG6[0], f)
    assert r.code == s.code == 3
    assert "cannot be resisted" in r.err and "history" in r.err


# --- 5. an infeasible problem without a load ---------------------------------------------------------------------------


def _palm_grasp(load=None) -> Grasp:
    # two opposite contacts, no actuated joint (h = 0): nothing can squeeze, so f_min > 0 cannot be met
    return Grasp.from_arrays([[0, 0, 0], [1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], np.zeros((6, 1)), mu=0.7,
                             f_min=0.2, f_max=10.0, load=load)


def test_no_load_is_not_blamed():
    with pytest.raises(InfeasibleError) as exc:
        optimize(_palm_grasp())
    e = exc.value
    assert e.field == "contacts" and "load" not in e.message and "load" not in (e.hint or "")
    assert "f_min" in (e.hint or "") and "min_normal" in e.message
    assert e.load is None and e.best_margin is not None and e.best_margin <= 0
    assert e.active and all(a.endswith(".min_normal") for a in e.active)
    assert e.exit_code == 3 and "load" not in e.one_line()


def test_infeasible_error_carries_its_data(fig6):
    w = 100 * np.asarray(fig6.load)
    with pytest.raises(InfeasibleError) as exc:
        optimize(fig6, load=w)
    e = exc.value
    assert e.field == "load" and e.load == tuple(w) and "reduce the load" in (e.hint or "")
    assert e.active and all(f"{a}" in e.message for a in e.active[:8])
    assert e.best_margin is not None and e.best_margin <= 0 and f"{e.best_margin:.4g}" in e.message
    with pytest.raises(InfeasibleError) as exc2:  # the same policy and data in simulate
        simulate(fig6, history=LoadHistory(w))
    assert exc2.value.active == e.active and exc2.value.load == e.load and "at t = 0" in exc2.value.message


def test_cli_no_load_infeasible_names_the_contacts(cli, tmp_path):
    f = tmp_path / "palm.yaml"
    f.write_text("defaults: {mu: 0.7, f_min: 0.2, f_max: 10.0}\ncontacts:\n"
                 "  - {name: p1, link: palm, point: [0, 0, -0.5], normal: [0, 0, -1]}\n"
                 "  - {name: p2, link: palm, point: [0, 0.5, -0.5], normal: [0, 0, -1]}\n"
                 "  - {name: p3, link: palm, point: [0.5, 0, -0.5], normal: [0, 0, -1]}\n")
    r = cli("optimize", PUSHERS, f)
    assert r.code == 3, r.err
    text = r.err.replace(str(f), "FILE")  # the temporary folder's name holds the test's name
    assert text.startswith("powergrasp: error: FILE: contacts: ") and "min_normal" in text, r.err
    assert "load" not in text, r.err


# --- 6. near misses of powergrasp contacts ----------------------------------------------------------------------------


def test_contacts_names_the_near_misses(cli, tmp_path):
    # a1 touches the box; b1 stops 0.5 mm short of it (within 10 x --tol); a2, b2 are far away
    args = ("contacts", PUSHERS, "--object", "box", "--size", "1.9 0.5 0.1", "--pose", "0 0 0",
            "--configuration", "a1_joint=0.05,b1_joint=0.0495", "--one-point", "--tol", "1e-4")
    r = cli(*args, "-o", tmp_path / "c.yaml")
    assert r.code == 0, r.err
    assert [c["link"] for c in yaml.safe_load((tmp_path / "c.yaml").read_text())["contacts"]] == ["a1"]
    near = [ln for ln in r.err.splitlines() if "just outside --tol" in ln]
    assert len(near) == 1 and "link b1 is 0.0005 from the object" in near[0], r.err
    m = re.search(r"with --tol (\S+) it would be one", near[0])
    assert m and float(m.group(1)) >= 5e-4
    r2 = cli(*args[:-1], m.group(1), "-o", tmp_path / "c2.yaml")  # the suggested --tol includes it
    assert r2.code == 0, r2.err
    assert sorted(c["link"] for c in yaml.safe_load((tmp_path / "c2.yaml").read_text())["contacts"]) == ["a1", "b1"]
    assert "just outside" not in r2.err
