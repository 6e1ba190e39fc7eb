"""The controller of Section 5: monotone V, convergence to optimize's optimum, load steps, unresistible loads."""

from __future__ import annotations

import numpy as np
import pytest

from powergrasp.analysis import analyze
from powergrasp.control import V_ROUNDOFF, TorquePlant, simulate
from powergrasp.cost import ForceCost
from powergrasp.errors import InfeasibleError, InputError
from powergrasp.optimize import optimize
from powergrasp.controller import Controller, LoadEvent, LoadHistory
from powergrasp.scenario import parse_controller, parse_history
from powergrasp.spec import parse_spec

from conftest import assert_norm_close


def _controller_V(grasp, H):
    """V of the controller's own iterates, recomputed independently of the History's bookkeeping."""
    cost = ForceCost(grasp)
    return np.array([cost.value(H.y[k], H.measured_loads[k]) for k in range(len(H.times))])


@pytest.mark.parametrize("method,zeta", [("newton", 20.0), ("gradient", 400.0)])
def test_constant_load_converges_to_optimum_and_V_never_grows(fig6, method, zeta):
    ctrl = Controller(method=method, zeta=zeta, dt=0.01, duration=3.0 if method == "gradient" else 1.5)
    H = simulate(fig6, controller=ctrl)
    opt = optimize(fig6)
    assert not H.stopped
    V = _controller_V(fig6, H)
    assert np.all(np.isfinite(V))
    assert np.all(np.diff(V) <= V[:-1] * V_ROUNDOFF)
    # servo: actual forces = the controller's forces
    np.testing.assert_allclose(H.V, V, rtol=1e-12, atol=1e-8, err_msg="recorded V vs the controller's V")
    assert_norm_close(H.y[-1], opt.y, rtol=1e-5, err_msg="final y vs the optimum")
    np.testing.assert_allclose(H.torques[-1], opt.torques, rtol=1e-5, atol=1e-4, err_msg="final torques vs the optimum")
    assert np.all(H.min_margin > 0)


def test_fig1_two_initial_conditions(fig1):
    opt = optimize(fig1)
    for y0 in (None, np.array([-11.9]), np.array([-8.0])):
        H = simulate(fig1, controller=Controller(method="gradient", zeta=0.3, duration=3.0, y0=y0))
        V = _controller_V(fig1, H)
        assert np.all(np.diff(V) <= V[:-1] * V_ROUNDOFF)
        assert H.y[-1][0] == pytest.approx(opt.y[0], rel=1e-6)
        assert H.torques[-1][0] == pytest.approx(opt.torques[0], rel=1e-6)


def test_after_a_load_step_converges_to_new_optimum(fig6):
    w = np.asarray(fig6.load)
    hist = LoadHistory(w, (LoadEvent("step", 0.8 * w, start=0.5),))
    H = simulate(fig6, history=hist, controller=Controller(duration=1.5))
    k = np.searchsorted(H.times, 0.5 - 1e-9)
    np.testing.assert_allclose(H.loads[k - 1], w, rtol=1e-5, atol=1e-8, err_msg="load before the step")
    np.testing.assert_allclose(H.loads[k + 1], 1.8 * w, rtol=1e-5, atol=1e-8, err_msg="load after the step")
    before = optimize(fig6, load=w)
    after = optimize(fig6, load=1.8 * w)
    assert_norm_close(H.y[k - 1], before.y, rtol=1e-4, err_msg="y before the step vs its optimum")
    assert_norm_close(H.y[-1], after.y, rtol=1e-5, err_msg="final y vs the optimum of the new load")
    # equilibrium holds at every step: G t + w = 0
    G = fig6.G
    for j in range(len(H.times)):
        assert_norm_close(G @ H.forces[j].ravel(), -H.loads[j], atol=1e-9 * 10, err_msg=f"equilibrium G t + w at step {j}")


def test_unresistible_load_stops_with_report(fig6):
    w = np.asarray(fig6.load)
    hist = LoadHistory(w, (LoadEvent("ramp", 60 * w, start=0.2, end=1.0),))  # s_max is about 23
    H = simulate(fig6, history=hist, controller=Controller(duration=1.5))
    assert H.stopped
    assert "cannot be resisted" in H.message and "friction" in H.message
    assert H.times[-1] < 1.0
    assert np.all(np.isfinite(H.y)) and np.all(np.isfinite(H.torques)) and np.all(np.isfinite(H.forces))
    assert any("stopped" in e for e in H.events)


def test_unresistible_at_start_raises(fig6):
    with pytest.raises(InfeasibleError):
        simulate(fig6, history=LoadHistory(100 * np.asarray(fig6.load)))


def test_infeasible_y0_is_reported(fig6):
    with pytest.raises(InputError, match="not strictly feasible"):
        simulate(fig6, controller=Controller(y0=np.zeros(4)))


def test_plant_without_delay_equals_servo(fig6, fig1):
    for g in (fig6, fig1):
        a = analyze(g)
        cost = ForceCost(g, a)
        plant = TorquePlant(g, a)
        w = np.asarray(g.load)
        y = optimize(g).y
        tau = g.D.T @ (cost.E @ y - cost.G_KR @ w)
        np.testing.assert_allclose(plant.forces(tau, w), cost.forces(y, w), rtol=1e-5, atol=1e-9,
                                   err_msg="plant forces vs the servo's forces")


def test_sensor_delay_lowers_the_margins(fig6):
    w = np.asarray(fig6.load)
    hist = LoadHistory(w, (LoadEvent("step", 2.0 * w, start=0.3),))
    servo = simulate(fig6, history=hist, controller=Controller(duration=0.8))
    late = simulate(fig6, history=hist, controller=Controller(duration=0.8, compensation="measured", delay=0.1))
    zero = simulate(fig6, history=hist, controller=Controller(duration=0.8, compensation="measured", delay=0.0))
    np.testing.assert_allclose(zero.min_margin, servo.min_margin, rtol=1e-5, atol=1e-9, err_msg="margins: zero delay vs servo")
    assert late.min_margin.min() < servo.min_margin.min() - 1e-3
    # during the delay the controller still sees the old load
    k = np.searchsorted(late.times, 0.35)
    np.testing.assert_allclose(late.measured_loads[k], w, rtol=1e-5, atol=1e-8, err_msg="measured load during the delay")
    np.testing.assert_allclose(late.loads[k], 3 * w, rtol=1e-5, atol=1e-8, err_msg="actual load during the delay")
    G = fig6.G
    assert_norm_close(G @ late.forces[k].ravel(), -late.loads[k], atol=1e-8, err_msg="equilibrium G t + w during the delay")


def test_step_reduction_is_logged(fig1):
    H = simulate(fig1, controller=Controller(method="gradient", zeta=50.0, duration=0.5))
    assert any("step reduced" in e or "step rejected" in e for e in H.events)
    V = _controller_V(fig1, H)
    assert np.all(np.diff(V) <= V[:-1] * V_ROUNDOFF)


def test_history_and_controller_yaml():
    text = """
contacts: [{link: l, point: [0, 0, 0], normal: [1, 0, 0]}]
load: {force: [0, 0, 1]}
history:
  - {kind: step, time: 0.5, force: [0, 0, 2], at: [1, 0, 0]}
  - {kind: ramp, start: 1, end: 2, wrench: [1, 0, 0, 0, 0, 0]}
  - {kind: sine, start: 0, period: 2, phase: 0.5, moment: [0, 0, 1]}
controller: {method: gradient, zeta: 2, dt: 0.05, duration: 3, y0: [1, 2], Z: [1, 2], compensation: measured, delay: 0.1}
"""
    spec = parse_spec(text, "f.yaml")
    hist = parse_history(spec.raw["history"], "f.yaml", spec.origin, spec.load)
    w = hist.wrench(1.5)
    expected = np.array([0.5, 0, 3, 0, -2, np.sin(2 * np.pi * 1.5 / 2 + 0.5)])
    np.testing.assert_allclose(w, expected, rtol=1e-5, atol=1e-8, err_msg="wrench at t = 1.5")
    np.testing.assert_allclose(hist.wrench(0.1)[:3], [0, 0, 1], rtol=1e-5, atol=1e-8, err_msg="force at t = 0.1")
    c = parse_controller(spec.raw["controller"], "f.yaml", 2)
    assert c.method == "gradient" and c.steps == 60 and c.delay == 0.1
    np.testing.assert_allclose(c.metric(2), np.diag([1, 2]), rtol=1e-5, atol=1e-8, err_msg="controller metric Z")


@pytest.mark.parametrize(
    "fragment,field",
    [
        ("history: [{kind: jump, time: 1, force: [0, 0, 1]}]", "history[0].kind"),
        ("history: [{kind: step, force: [0, 0, 1]}]", "history[0].time"),
        ("history: [{kind: ramp, start: 2, end: 1, force: [0, 0, 1]}]", "history[0].end"),
        ("history: [{kind: sine, period: -1, force: [0, 0, 1]}]", "history[0].period"),
        ("history: [{kind: step, time: 1}]", "history[0]"),
        ("controller: {zeta: -1}", "controller.zeta"),
        ("controller: {methd: newton}", "controller.methd"),
        ("controller: {y0: [1]}", "controller.y0"),
        ("controller: {delay: 0.1}", "controller.delay"),
        ("controller: {Z: [[1, 2], [2, 1]]}", "controller.Z"),
    ],
)
def test_bad_yaml_names_file_and_field(fragment, field):
    text = "contacts: [{link: l, point: [0, 0, 0], normal: [1, 0, 0]}]\n" + fragment + "\n"
    spec = parse_spec(text, "bad.yaml")
    with pytest.raises(InputError) as exc:
        parse_history(spec.raw.get("history"), "bad.yaml")
        parse_controller(spec.raw.get("controller"), "bad.yaml", 2)
    assert exc.value.file == "bad.yaml" and exc.value.field == field
