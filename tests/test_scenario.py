"""The ``history:`` and ``controller:`` sections of a contacts file (powergrasp.scenario) and the types they are read
into (powergrasp.controller): each event kind, every controller key, the defaults, and errors naming the file and field.

Size caps, number rules shared with the rest of the file, did-you-mean hints and late-event warnings are in
tests/test_hardening_input.py; the controller's dynamics in tests/test_control.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import powergrasp
from powergrasp import controller as controller_module
from powergrasp import scenario
from powergrasp.controller import Controller, LoadEvent, LoadHistory
from powergrasp.cost import Weights
from powergrasp.errors import InputError
from powergrasp.scenario import parse_controller, parse_history, scenario_from_spec
from powergrasp.spec import parse_spec

ONE = "contacts: [{link: l, point: [0, 0, 0], normal: [1, 0, 0]}]\n"
SRC = "s.yaml"


def read(text: str, h: int | None = 2) -> tuple[LoadHistory, Controller]:
    """The scenario of a one-contact file with the sections ``text`` (read as the command line reads it)."""
    return scenario_from_spec(parse_spec(ONE + text, SRC), h)


def refusal(text: str, h: int | None = 2) -> InputError:
    """The InputError that reading the sections ``text`` raises (fails the test if they are accepted)."""
    with pytest.raises(InputError) as exc:
        read(text, h)
    assert exc.value.file == SRC, f"the error does not name the file: {exc.value.one_line()}"
    return exc.value


# ----------------------------------------------------------------------------------------------- where things live
def test_the_types_live_with_the_controller_and_the_reader_only_reads():
    assert powergrasp.Controller is controller_module.Controller
    assert powergrasp.LoadEvent is controller_module.LoadEvent and powergrasp.LoadHistory is controller_module.LoadHistory
    assert Controller.__module__ == "powergrasp.controller"
    assert set(scenario.__all__) == {"parse_history", "parse_controller", "scenario_from_spec", "scenario_warnings"}


# ----------------------------------------------------------------------------------------------- history: events
def test_no_history_is_the_constant_load_of_the_file():
    hist, _ = read("object: {origin: [0, 0, 1]}\nload: {force: [0, 0, -2], at: [1, 0, 1]}\n")
    assert hist.events == ()
    for t in (0.0, 0.5, 10.0):
        np.testing.assert_allclose(hist.wrench(t), [0, 0, -2, 0, 2, 0], atol=1e-15, err_msg=f"w_d({t})")
    assert parse_history(None, SRC).events == () and not np.any(parse_history(None, SRC).wrench(1.0))


def test_step_event():
    hist, _ = read("history: [{kind: step, time: 0.5, force: [0, 0, 2]}]\n")
    (ev,) = hist.events
    assert (ev.kind, ev.start, ev.end) == ("step", 0.5, math.inf)
    np.testing.assert_array_equal(hist.wrench(0.49), np.zeros(6), err_msg="before the step")
    np.testing.assert_array_equal(hist.wrench(0.5), [0, 0, 2, 0, 0, 0], err_msg="at the step")
    np.testing.assert_array_equal(hist.wrench(100.0), [0, 0, 2, 0, 0, 0], err_msg="long after the step")


def test_ramp_event():
    hist, _ = read("history: [{kind: ramp, start: 1, end: 3, wrench: [0, 0, 4, 0, 0, 2]}]\n")
    (ev,) = hist.events
    assert (ev.kind, ev.start, ev.end) == ("ramp", 1.0, 3.0)
    for t, frac in ((0.0, 0.0), (1.0, 0.0), (1.5, 0.25), (2.0, 0.5), (3.0, 1.0), (9.0, 1.0)):
        np.testing.assert_allclose(hist.wrench(t), frac * np.array([0, 0, 4, 0, 0, 2]), rtol=1e-15, atol=1e-15,
                                   err_msg=f"ramp at t = {t}")


def test_sine_event_and_its_defaults():
    hist, _ = read("history: [{kind: sine, start: 1, end: 2, period: 0.5, phase: 0.25, moment: [0, 0, 3]}]\n")
    (ev,) = hist.events
    assert (ev.kind, ev.start, ev.end, ev.period, ev.phase) == ("sine", 1.0, 2.0, 0.5, 0.25)
    for t in (1.0, 1.1, 1.7):
        np.testing.assert_allclose(hist.wrench(t), [0, 0, 0, 0, 0, 3 * math.sin(2 * math.pi * (t - 1) / 0.5 + 0.25)],
                                   rtol=1e-14, atol=1e-15, err_msg=f"sine at t = {t}")
    for t in (0.9, 2.0, 5.0):  # before start, at end (end excluded), after end
        np.testing.assert_array_equal(hist.wrench(t), np.zeros(6), err_msg=f"sine outside its window, t = {t}")
    (ev,) = read("history: [{kind: sine, period: 2, force: [1, 0, 0]}]\n")[0].events
    assert (ev.start, ev.end, ev.phase) == (0.0, math.inf, 0.0)  # the defaults


def test_events_add_to_the_base_load():
    hist, _ = read("load: {force: [0, 0, -1]}\n"
                   "history: [{kind: step, time: 0, force: [0, 0, -1]}, {kind: step, time: 1, force: [1, 0, 0]}]\n")
    np.testing.assert_array_equal(hist.base, [0, 0, -1, 0, 0, 0])
    np.testing.assert_array_equal(hist.wrench(0.5), [0, 0, -2, 0, 0, 0])
    np.testing.assert_array_equal(hist.wrench(1.5), [1, 0, -2, 0, 0, 0])


@pytest.mark.parametrize("load", [
    "{force: [0, 0, 2], at: [1, 2, 3]}",
    "{force: [1, -1, 0], moment: [0, 0.5, 0]}",
    "{moment: [1, 2, 3]}",
    "{wrench: [1, 2, 3, 4, 5, 6]}",
    "{force: [0, 0, 1]}",  # at defaults to the object's origin: no moment
])
def test_an_event_wrench_follows_the_load_rule(load):
    """An event's force/at/moment/wrench is read by the same rule as ``load:`` (moments about object.origin)."""
    origin = "object: {origin: [0.5, -1, 2]}\n"
    spec = parse_spec(ONE + origin + f"load: {load}\n" + f"history: [{{kind: step, time: 0, {load[1:-1]}}}]\n", SRC)
    hist, _ = scenario_from_spec(spec)
    np.testing.assert_allclose(hist.events[0].wrench, spec.load, rtol=0, atol=0, err_msg=f"event vs load for {load}")


@pytest.mark.parametrize("fragment,field,words", [
    ("history: {kind: step}", "history", "must be a list"),
    ("history: [3]", "history[0]", "must be a mapping"),
    ("history: [{time: 1, force: [0, 0, 1]}]", "history[0].kind", "missing"),
    ("history: [{kind: step, time: 1}]", "history[0]", "missing the load"),
    ("history: [{kind: step, time: 1, wrench: [0, 0, 1, 0, 0, 0], force: [0, 0, 1]}]", "history[0]", "not both"),
    ("history: [{kind: step, time: 1, force: [0, 1]}]", "history[0].force", "3 components"),
    ("history: [{kind: step, time: 1, wrench: [0, 0, 1]}]", "history[0].wrench", "6 components"),
    ("history: [{kind: step, force: [0, 0, 1]}]", "history[0].time", "missing"),
    ("history: [{kind: step, time: 1, start: 0, force: [0, 0, 1]}]", "history[0].start", "not a field of a step"),
    ("history: [{kind: ramp, end: 1, force: [0, 0, 1]}]", "history[0].start", "missing"),
    ("history: [{kind: ramp, start: 1, force: [0, 0, 1]}]", "history[0].end", "missing"),
    ("history: [{kind: ramp, start: 1, end: 1, force: [0, 0, 1]}]", "history[0].end", "after start"),
    ("history: [{kind: ramp, start: 0, end: 1, period: 1, force: [0, 0, 1]}]", "history[0].period", "not a field"),
    ("history: [{kind: sine, force: [0, 0, 1]}]", "history[0].period", "missing"),
    ("history: [{kind: sine, period: 0, force: [0, 0, 1]}]", "history[0].period", "> 0"),
    ("history: [{kind: sine, period: 1, start: 2, end: 1, force: [0, 0, 1]}]", "history[0].end", "after start"),
    ("history: [{kind: sine, period: 1, time: 2, force: [0, 0, 1]}]", "history[0].time", "not a field of a sine"),
    ("history: [{kind: sine, period: 1, phase: x, force: [0, 0, 1]}]", "history[0].phase", "must be a number"),
    ("history: [{kind: step, time: 1, force: [0, 0, 1]}, {kind: step, time: 1, when: 2, force: [0, 0, 1]}]",
     "history[1].when", "unknown key"),
])
def test_bad_events_name_the_field(fragment, field, words):
    err = refusal(fragment + "\n")
    assert err.field == field and words in err.message + (err.hint or ""), err.one_line()


def test_a_misplaced_time_field_lists_the_valid_ones():
    err = refusal("history: [{kind: ramp, start: 0, end: 1, phase: 1, force: [0, 0, 1]}]\n")
    assert err.hint == "valid: start, end"


# ----------------------------------------------------------------------------------------------- controller:
def test_controller_defaults():
    _, c = read("")
    assert c == parse_controller(None, SRC) == Controller()
    assert (c.method, c.zeta, c.Z, c.dt, c.duration, c.y0, c.compensation, c.delay) == (
        "newton", 20.0, None, 0.01, 1.0, None, "servo", 0.0)
    assert c.weights == Weights() and c.steps == 100
    np.testing.assert_array_equal(c.metric(3), np.eye(3))


def test_every_controller_key():
    _, c = read("controller: {method: gradient, zeta: 5, Z: [[2, 1], [1, 2]], dt: 0.02, duration: 0.5, y0: [1, -1],"
                " compensation: measured, delay: 0.04, weights: {max_force: 2, min_normal: 3, friction: 4}}\n")
    assert (c.method, c.zeta, c.dt, c.duration, c.compensation, c.delay) == ("gradient", 5.0, 0.02, 0.5, "measured", 0.04)
    assert c.steps == 25 and c.weights == Weights(2.0, 3.0, 4.0)
    np.testing.assert_array_equal(c.y0, [1, -1])
    np.testing.assert_array_equal(c.metric(2), [[2, 1], [1, 2]])


@pytest.mark.parametrize("Z,expected", [("3", 3 * np.eye(2)), ("[1, 4]", np.diag([1.0, 4.0])),
                                        ("[[1, 0], [0, 4]]", np.diag([1.0, 4.0]))])
def test_the_metric_Z_forms(Z, expected):
    _, c = read(f"controller: {{method: gradient, Z: {Z}}}\n")
    np.testing.assert_array_equal(c.metric(2), expected, err_msg=f"Z: {Z}")


def test_y0_auto_and_y0_without_h():
    assert read("controller: {y0: auto}\n")[1].y0 is None
    c = read("controller: {y0: [1, 2, 3]}\n", h=None)[1]  # h unknown: any length, checked by simulate
    np.testing.assert_array_equal(c.y0, [1, 2, 3])


@pytest.mark.parametrize("fragment,field,words", [
    ("controller: [1]", "controller", "must be a mapping"),
    ("controller: {method: newtn}", "controller.method", "newton or gradient"),
    ("controller: {compensation: servoo}", "controller.compensation", "servo or measured"),
    ("controller: {zeta: 0}", "controller.zeta", "> 0"),
    ("controller: {dt: -1}", "controller.dt", "> 0"),
    ("controller: {duration: .nan}", "controller.duration", "finite"),
    ("controller: {dt: 2, duration: 1}", "controller.dt", "must not exceed controller.duration"),
    ("controller: {delay: -0.1, compensation: measured}", "controller.delay", ">= 0"),
    ("controller: {delay: 0.1}", "controller.delay", "compensation: measured"),
    ("controller: {y0: [1, 2, 3]}", "controller.y0", "2 components"),
    ("controller: {y0: [1, x]}", "controller.y0[1]", "must be a number"),
    ("controller: {Z: 0}", "controller.Z", "> 0"),
    ("controller: {Z: [1, 2, 3]}", "controller.Z", "h = 2 rows"),
    ("controller: {Z: [[1, 2], [2, 1]]}", "controller.Z", "positive definite"),
    ("controller: {Z: [[1, 0], [1, 1]]}", "controller.Z", "symmetric"),
    ("controller: {Z: [1, -1]}", "controller.Z[1]", "> 0"),
    ("controller: {Z: yes}", "controller.Z", "a number, a list or a matrix"),
    ("controller: {weights: {friction: 0}}", "controller.weights.friction", "> 0"),
    ("controller: {weights: {fricton: 1}}", "controller.weights.fricton", "unknown key"),
    ("controller: {weights: 1}", "controller.weights", "must be a mapping"),
])
def test_bad_controller_settings_name_the_field(fragment, field, words):
    err = refusal(fragment + "\n")
    assert err.field == field and words in err.message + (err.hint or ""), err.one_line()


def test_y0_must_be_auto_or_a_list_when_h_is_unknown():
    err = refusal("controller: {y0: automatic}\n", h=None)
    assert err.field == "controller.y0" and "'auto' or a list" in err.message


# ----------------------------------------------------------------------------------------------- the library types
@pytest.mark.parametrize("kw,field", [
    ({"method": "newtn"}, "controller.method"),
    ({"compensation": "x"}, "controller.compensation"),
    ({"zeta": float("nan")}, "controller.zeta"),
    ({"dt": 0}, "controller.dt"),
    ({"duration": True}, "controller.duration"),
    ({"delay": -1.0}, "controller.delay"),
    ({"max_steps": 0}, "max_steps"),
    ({"dt": 1e-9, "duration": 1.0}, "controller.dt"),
])
def test_a_controller_checks_its_own_settings(kw, field):
    """Built in a program (no file), the refusal names the field and no file; read from a file, the same refusal
    names the file too."""
    with pytest.raises(InputError) as exc:
        Controller(**kw)
    assert exc.value.field == field and exc.value.file is None
    assert isinstance(exc.value, ValueError)


def test_a_file_refusal_of_the_controller_type_names_the_file():
    err = refusal("controller: {dt: 1e-7, duration: 1}\n")
    assert err.field == "controller.dt" and "time steps" in err.message and "--max-steps" in (err.hint or "")


def test_load_event_and_history_in_a_program():
    w = np.array([0, 0, 1.0, 0, 0, 0])
    hist = LoadHistory(np.zeros(6), (LoadEvent("step", w, start=1.0), LoadEvent("ramp", w, start=0.0, end=2.0)))
    np.testing.assert_allclose(hist.wrench(1.0), 1.5 * w, rtol=1e-15, err_msg="step (on) + half ramp")
    np.testing.assert_array_equal(LoadHistory.constant(None).wrench(3.0), np.zeros(6))
    np.testing.assert_array_equal(LoadHistory.constant([1, 2, 3, 4, 5, 6]).wrench(0.0), [1, 2, 3, 4, 5, 6])


def test_a_run_stopped_by_its_history_carries_the_error_data(fig6):
    """A history whose load grows beyond what the grasp resists stops the run; the History keeps the
    InfeasibleError (active constraints, best margin, load), so a program need not parse the message."""
    from powergrasp.control import simulate
    from powergrasp.errors import InfeasibleError

    w = np.asarray(fig6.load)
    H = simulate(fig6, history=LoadHistory(w, (LoadEvent("step", 60 * w, start=0.05),)),
                 controller=Controller(duration=0.1), backend="numpy")
    assert H.stopped and isinstance(H.stop_error, InfeasibleError)
    assert H.stop_error.message in H.message and H.stop_error.active and H.stop_error.best_margin <= 0
    np.testing.assert_allclose(H.stop_error.load, 61 * w, rtol=1e-12, err_msg="the load that stopped the run")
    assert simulate(fig6, controller=Controller(duration=0.05), backend="numpy").stop_error is None
