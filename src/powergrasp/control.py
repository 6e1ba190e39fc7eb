"""The grasp-force controller of Section 5, run quasi-statically in discrete time.

Control law (eq. 29): ``tau = -D^T G_K^R w_c + D^T E y`` with, per time step dt,

* gradient law (eq. 31): ``y+ = y - dt zeta Z dV/dy``;
* Newton law (eq. 34): ``y+ = y - dt zeta (d2V/dy2)^-1 dV/dy``.

A step that would make V grow, or leave the strictly feasible set (V = +inf),
is halved until it does not (the paper's "reduce zeta"); the log says so.

Two implementations of the disturbance compensation (paper, figs. 2 and 3):

* ``servo`` (hybrid): the joint position servos produce the particular solution
  ``-G_K^R w_d`` by themselves, instantly: the contact forces are
  ``t = -G_K^R w_d + E y`` and the controller only adds ``D^T E y``.
* ``measured``: the load is measured (wrist sensor) and reaches the controller
  after ``delay`` seconds: ``w_c(t) = w_d(t - delay)`` is used in the feed-forward
  and in V. The hand is then modelled as an elastic structure under torque
  control: the contact forces are ``t = K M x`` with ``M = [D, G^T]`` and
  ``M^T K M x = [tau; -w_d]`` (joint and object equilibrium), which equals
  ``-G_K^R w_d + E y`` when ``w_c = w_d`` and otherwise shows what the delayed
  compensation does to the margins.

When the current y is infeasible for a new load, y is re-planned by phase 1 (the
planner of the paper) if the load is resistible; if it is not, the run stops
with a report naming the constraints that cannot be met.

:func:`controller_step` is one step of the controller (one kernel call, compiled or
numpy, see :mod:`powergrasp.backend`); :func:`simulate` runs it in a loop and records
torques, forces, margins and V of the whole run at once after the loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .analysis import Analysis, analyze
from .contact_models import kernel_blocks
from .cost import CONSTRAINTS, TORQUE, ForceCost, cost_for
from .errors import InfeasibleError, InputError
from .grasp import Grasp
from .kernels import V_ROUNDOFF, Method, StepReason
from .optimize import PHASE1_KAPPA, _eye, check_phase1, check_start, describe_constraints, feasible_start
from .controller import Controller, LoadHistory

__all__ = ["History", "simulate", "TorquePlant", "V_ROUNDOFF", "StepResult", "controller_step"]

@dataclass(frozen=True)
class StepResult:
    """One controller step.

    Attributes:
        y: New y (h,) [force].
        V: V at the old y (inf when the old y is not strictly feasible for the load).
        frac: Fraction of the step ``dt zeta d`` taken (1: full step, 0: y kept).
        reason: Why the step was reduced: ``""`` (not reduced), ``"rest"`` (the predicted decrease is
            below what V resolves: y kept), ``"the step would leave the feasible set"``,
            ``"V would grow"``, or ``"not moved"`` (V infinite at y, h = 0, or stationary to round-off).
        hess_fallback: The Newton law met a Hessian that is not positive definite and took ``-Z g``.
    """

    y: np.ndarray
    V: float
    frac: float
    reason: str
    hess_fallback: bool


_NEWTON, _GRADIENT = Method.NEWTON, Method.GRADIENT  # module globals: an Enum class attribute costs ~0.4 us to look up
_REASONS = {StepReason.ACCEPTED: "", StepReason.AT_REST: "rest",
            StepReason.LEAVES_FEASIBLE: "the step would leave the feasible set", StepReason.V_GROWS: "V would grow",
            StepReason.NOT_MOVED: "not moved"}


def controller_step(cost: ForceCost, y, w, *, method: str = "newton", zeta: float = 1.0, dt: float = 1.0,
                    Z=None, max_reductions: int = 40) -> StepResult:
    """One discrete step of the controller of Section 5 from y for the load w the controller knows.

    Newton law (eq. 34) ``y+ = y - dt zeta H^-1 g`` or gradient law (eq. 31) ``y+ = y - dt zeta Z g``
    (also taken by the Newton law when H is not positive definite); the step is halved while V
    would grow beyond ``V (1 + V_ROUNDOFF)`` or leave the strictly feasible set, at most
    ``max_reductions`` times (then y is kept). One call of the cost's kernel (gradient, Hessian,
    Newton solve, line search). ``Z``: metric (h, h), identity when ``None``.
    """
    P0, pn0 = cost.load_terms(w)
    h = cost.h
    Zm = _eye(h) if Z is None else np.ascontiguousarray(Z, dtype=float)
    y_new, V, frac, reason, fb = cost.kernels.controller_step(
        np.ascontiguousarray(y, dtype=float), P0, pn0, cost.K, cost.F,
        _NEWTON if method == "newton" else _GRADIENT, Zm,
        float(dt * zeta), int(max_reductions), V_ROUNDOFF)
    return StepResult(y_new, float(V), float(frac), _REASONS[reason], bool(fb))


@dataclass(frozen=True)
class History:
    """A simulated run; row k is time ``times[k]``.

    Attributes:
        times: (T,) [s].
        loads: True load w_d(t), (T, 6).
        y: Controller state, (T, h) [force].
        torques: Commanded joint torques (incl. compensation), (T, m).
        forces: Contact forces actually applied, (T, n, 3) [force].
        V: Cost of the actual forces, (T,) (inf when a constraint is violated).
        margins: sigma of the actual forces, (T, n, 3) [force].
        joint_margins: sigma of the torque-limited joints under the actual forces, (T, l) [force]:
            ``(F / tau_max,k) (|tau_k| - tau_max,k)`` (see :mod:`powergrasp.cost`); (T, 0) without limits.
        limited_joints: The names of the columns of ``joint_margins``.
        torque_limits: Their limits tau_max (l,) [force*length or force].
        events: Log: step reductions, re-plans, constraint violations, stop.
        stopped: The run stopped early (an unresistible load).
        message: One-line summary.
        measured_loads: Load seen by the controller, (T, 6).
        controller: The settings used.
        contact_names, joint_names: Labels.
        phase1: Which phase 1 found the start: ``"barrier"`` or ``"clarabel"``; ``""`` when
            ``controller.y0`` was given (see :func:`powergrasp.optimize.feasible_start`).
        stop_error: Why the run stopped early: the :class:`~powergrasp.errors.InfeasibleError` of the load
            no y could resist (its ``active`` constraints, ``best_margin``, ``load``), or ``None``.
        torsion: The torsional moments m_n actually applied, (T, n) [force*length] (0 for contacts that are not
            soft), or ``None`` when no contact is soft.
    """

    times: np.ndarray
    loads: np.ndarray
    y: np.ndarray
    torques: np.ndarray
    forces: np.ndarray
    V: np.ndarray
    margins: np.ndarray
    events: tuple[str, ...]
    stopped: bool = False
    message: str = ""
    measured_loads: np.ndarray | None = None
    controller: Controller | None = None
    contact_names: tuple[str, ...] = ()
    joint_names: tuple[str, ...] = ()
    phase1: str = ""
    stop_error: InfeasibleError | None = None
    joint_margins: np.ndarray | None = None
    limited_joints: tuple[str, ...] = ()
    torque_limits: tuple[float, ...] = ()
    torsion: np.ndarray | None = None

    @property
    def min_margin(self) -> np.ndarray:
        """Smallest margin ``min -sigma`` of the contacts' and the torque-limited joints' constraints at each time
        (T,) [force] (negative: a constraint is violated)."""
        return _smallest(self.margins, self.joint_margins)

    def to_dict(self) -> dict:
        """Plain-JSON form (arrays as nested lists)."""
        return {
            "times": self.times,
            "loads": self.loads,
            "measured_loads": self.measured_loads,
            "y": self.y,
            "torques": {j: self.torques[:, k] for k, j in enumerate(self.joint_names)},
            "forces": {c: self.forces[:, i] for i, c in enumerate(self.contact_names)},
            **({"torsional_moments": {c: self.torsion[:, i] for i, c in enumerate(self.contact_names)}}
               if self.torsion is not None else {}),
            "V": self.V,
            "min_margin": self.min_margin,
            "margins": {
                **{c: {k: self.margins[:, i, j] for j, k in enumerate(CONSTRAINTS)}
                   for i, c in enumerate(self.contact_names)},
                **{j: {TORQUE: self.joint_margins[:, k]} for k, j in enumerate(self.limited_joints)
                   if self.joint_margins is not None},
            },
            "events": list(self.events),
            "phase1": self.phase1,
            "stopped": self.stopped,
            "message": self.message,
            "final": {
                "time": float(self.times[-1]),
                "y": self.y[-1],
                "torques": {j: float(self.torques[-1, k]) for k, j in enumerate(self.joint_names)},
                "V": float(self.V[-1]),
                "min_margin": float(self.min_margin[-1]),
            },
            "worst_min_margin": float(self.min_margin.min()),
        }


class TorquePlant:
    """Contact forces of a torque-controlled elastic hand: ``t = K M x``, ``M^T K M x = [tau; -w]``, ``M = [D, G^T]``."""

    def __init__(self, grasp: Grasp, analysis: Analysis):
        K = grasp.K
        self.M = np.hstack([grasp.D, analysis.G.T])
        # unit-free pseudo-inverse: scale columns
        KM = K @ self.M
        self.KM = KM
        self.pinv = np.linalg.pinv(self.M.T @ KM, rcond=1e-12)
        self.m = grasp.m
        self.G = analysis.G
        self.G_KR = analysis.G_KR
        # components -> the kernels' contact blocks (the cost's map, with its torsion scale)
        self._models = (grasp.layout, grasp.normals, grasp.mu_torsion) if grasp.models else None

    def forces(self, tau, w) -> np.ndarray:
        """Contact forces (3n,) under joint torques tau (m,) and load w (6,) (as the kernels' contact blocks (b n,) when
        some contact is not a point contact: :meth:`powergrasp.cost.ForceCost.split`).

        Where joint motions equal rigid motions of the object (dependent columns
        of M), part of a torque error has no static equilibrium (hand and object
        would move together); that part is dropped (least squares) and the object
        equilibrium ``G t + w = 0`` is restored by the elastic response
        ``-G_K^R r`` to the residual wrench r.
        """
        w = np.asarray(w, dtype=float)
        b = np.concatenate([np.asarray(tau, dtype=float), -w])
        t = self.KM @ (self.pinv @ b)
        r = self.G @ t + w
        return self._as_blocks((t - self.G_KR @ r)[None])[0]

    def _as_blocks(self, T: np.ndarray) -> np.ndarray:
        """The contact blocks (k, b n) of k component vectors T (k, c) (the same array for point contacts)."""
        if self._models is None:
            return T
        lay, normals, mu_t = self._models
        F = kernel_blocks(lay, normals, T.T, mu_t)  # (n, b, k)
        return np.ascontiguousarray(F.transpose(2, 0, 1).reshape(T.shape[0], -1))

    def forces_many(self, taus, W) -> np.ndarray:
        """:meth:`forces` for T torque vectors (T, m) and loads (T, 6) at once -> (T, 3n)."""
        W = np.asarray(W, dtype=float)
        B = np.hstack([np.asarray(taus, dtype=float), -W])
        Tt = (B @ self.pinv.T) @ self.KM.T
        R = Tt @ self.G.T + W
        return self._as_blocks(Tt - R @ self.G_KR.T)


def _smallest(margins: np.ndarray, joint_margins: np.ndarray | None) -> np.ndarray:
    """The smallest margin ``min -sigma`` per step (T,) of the contacts' sigma (T, n, 3) and the joints' (T, l)."""
    m = -margins.reshape(len(margins), -1).max(axis=1)
    if joint_margins is not None and joint_margins.size:
        m = np.minimum(m, -joint_margins.max(axis=1))
    return m


def _violated(cost: ForceCost, sig, sig_j=None) -> str:
    """``c2.friction, joint_1.torque``: the violated constraints of the contacts' sigma (n, 3) and the joints' (l,)."""
    bad = [(int(i), CONSTRAINTS[int(j)]) for i, j in np.argwhere(sig >= 0)]
    if sig_j is not None:
        bad += [(int(cost.joints[k]), TORQUE) for k in np.flatnonzero(np.asarray(sig_j) >= 0)]
    return describe_constraints(cost.grasp, bad[:8])


def _joint_margins_at(cost: ForceCost, y, w) -> np.ndarray | None:
    """The joints' sigma (l,) at y for load w (``None`` without torque limits)."""
    return cost.joint_margins(cost.joint_sigma(y, w)) if cost.n_limited else None


class _Log:
    """Event log that merges runs of the same repeated event."""

    def __init__(self, dt: float):
        self.dt = dt
        self.items: list[list] = []  # [kind, first_t, last_t, count, text]

    def add(self, kind: str, t: float, text: str, merge: bool = False):
        """Log an event; ``merge`` joins it to the previous one if same kind and text on the previous step."""
        last = self.items[-1] if self.items else None
        if merge and last and last[0] == kind and last[4] == text and t - last[2] <= 1.5 * self.dt:
            it = self.items[-1]
            it[2], it[3] = t, it[3] + 1
            return
        self.items.append([kind, t, t, 1, text])

    def lines(self) -> tuple[str, ...]:
        out = []
        for _kind, t0, t1, k, text in self.items:
            if k == 1:
                out.append(f"t = {t0:.4g} s: {text}")
            else:
                out.append(f"t = {t0:.4g} .. {t1:.4g} s ({k} steps): {text}")
        return tuple(out)


Event = tuple[int, int, str, float, str, bool]
"""An event of a run: (step, order, kind, time, text, merge). Replayed into the log after the loop in the order
the steps happened: order -1 the start, 0 a re-plan or the stop at step k, 1 the state of step k, 2 step k -> k+1."""


class _Run:
    """The state of one run of :func:`simulate`: the two loads w_d (true) and w_c (what the controller knows),
    the phase-1 policy of the start and of re-plans, and y, w_d, w_c recorded step by step (row k: t = k dt)."""

    def __init__(self, cost: ForceCost, ctrl: Controller, hist: LoadHistory, phase1: str, src: str | None):
        self.cost, self.ctrl, self.hist, self.phase1, self.src = cost, ctrl, hist, phase1, src
        self.measured = ctrl.compensation == "measured"
        T = ctrl.steps + 1
        self.times = np.zeros(T)
        self.loads = np.zeros((T, 6))
        self.mloads = np.zeros((T, 6))
        self.Ys = np.zeros((T, cost.h))
        self.events: list[Event] = []
        self.stopped = False
        self.message = ""
        self.stop_error: InfeasibleError | None = None
        self.k_last = 0

    def w_true(self, t: float) -> np.ndarray:
        """The load w_d(t) on the object."""
        return self.hist.wrench(t)

    def w_ctrl(self, t: float) -> np.ndarray:
        """The load w_c(t) the controller knows: w_d(t - delay) with measured compensation."""
        return self.hist.wrench(t - self.ctrl.delay) if self.measured else self.hist.wrench(t)

    def replan(self, w) -> tuple[np.ndarray | None, str, InfeasibleError | None]:
        """(y, phase 1 used, None) if a strictly feasible y exists for w, else (None, "", the error)."""
        try:
            y_new, res = feasible_start(self.cost, w, phase1=self.phase1)
        except InfeasibleError as exc:
            return None, "", exc
        return y_new, res.method, None

    def start(self) -> tuple[np.ndarray, str]:
        """(y0, which phase 1 found it or ``""``): the phase-1 point for w_c(0), or ``controller.y0`` checked."""
        w0 = self.w_ctrl(0.0)
        if self.ctrl.y0 is not None:
            given, _ = check_start(self.cost, self.ctrl.y0, w0, field="controller.y0", file=self.src, when=" at t = 0",
                                   hint="use y0: auto, or a y with every constraint satisfied")
            return given, ""
        y, how, exc = self.replan(w0)
        if exc is not None:
            raise InfeasibleError(
                exc.message + " at t = 0", file=exc.file or self.src, field=exc.field, hint=exc.hint, load=exc.load,
                active=exc.active, best_margin=exc.best_margin, residual=exc.residual, tolerance=exc.tolerance,
            ) from None
        assert y is not None
        text = (f"y0 = phase-1 point (barrier: smallest margin within a factor {1 + PHASE1_KAPPA:g} of its largest)"
                if how == "barrier" else "y0 = phase-1 point (clarabel: largest smallest margin)")
        self.events.append((0, -1, "start", 0.0, text, False))
        return y, how

    def store(self, k: int, y: np.ndarray, wt: np.ndarray, wc: np.ndarray) -> None:
        """Record step k: t = k dt, y, w_d, w_c."""
        self.times[k], self.loads[k], self.mloads[k], self.Ys[k] = k * self.ctrl.dt, wt, wc, y
        self.k_last = k

    def advance(self, k: int, y: np.ndarray, Z: np.ndarray) -> np.ndarray | None:
        """Step k-1 -> k: the controller's update with the load it knows at t_(k-1) (eq. 31/34), then the new
        load; y re-planned by phase 1 if the new load makes it infeasible. ``None``: the run stops at step k."""
        ctrl, dt = self.ctrl, self.ctrl.dt
        t_prev, t = (k - 1) * dt, k * dt
        st = controller_step(self.cost, y, self.w_ctrl(t_prev), method=ctrl.method, zeta=ctrl.zeta, dt=dt, Z=Z,
                             max_reductions=ctrl.max_reductions)
        if st.hess_fallback:
            self.events.append((k - 1, 2, "hess", t_prev, "Hessian not positive definite: gradient step", True))
        if st.frac < 1.0 and st.reason not in ("rest", "not moved"):
            self.events.append((k - 1, 2, "reduce", t_prev, f"step reduced ({st.reason})" if st.frac > 0
                                else f"step rejected ({st.reason}); y kept", True))
        y = st.y
        wt, wc = self.w_true(t), self.w_ctrl(t)
        why_stop: InfeasibleError | None = None
        if not np.isfinite(self.cost.value(y, wc)):
            y_new, used, exc = self.replan(wc)
            if exc is not None:
                why_stop = exc
            else:
                assert y_new is not None
                viol = _violated(self.cost, self.cost.sigma(y, wc), _joint_margins_at(self.cost, y, wc))
                self.events.append((k, 0, "replan", t, f"the new load makes y infeasible "
                                    f"({viol}): y re-planned by phase 1 ({used})", False))
                y = y_new
        # with measured compensation the true load must stay resistible, whatever the controller believes
        if why_stop is None and self.measured and not np.isfinite(self.cost.value(y, wt)):
            why_stop = self.replan(wt)[2]
        if why_stop is not None:
            self.stopped, self.stop_error = True, why_stop
            self.message = f"stopped at t = {t:.4g} s: {why_stop.message}"
            self.events.append((k, 0, "stop", t, why_stop.message + "; simulation stopped", False))
            return None
        self.store(k, y, wt, wc)
        return y


def _record(grasp: Grasp, analysis: Analysis, run: _Run) -> tuple[np.ndarray, ...]:
    """(torques, actual contact blocks (K, n, b), their sigma, their V, the joints' sigma (K, l)) of the recorded steps, all at
    once (V and the joints' sigma: the torque-limited joints under the actual forces, ``tau = D^T t``).

    Torques (eq. 29): ``tau = D^T E y - D^T G_K^R w_c``. Actual forces: ``t = -G_K^R w_d + E y`` (servo), or the
    torque-controlled elastic hand's ``t = K M x`` (measured: :class:`TorquePlant`).
    """
    cost, K = run.cost, run.k_last + 1
    DtE = cost.DT @ cost.E  # (the contacts' blocks: cost.E and cost.G_KR are b n x ...)
    DtG = cost.DT @ cost.G_KR
    taus = run.Ys[:K] @ DtE.T - run.mloads[:K] @ DtG.T
    if run.measured:
        tt = TorquePlant(grasp, analysis).forces_many(taus, run.loads[:K])
    else:
        tt = run.Ys[:K] @ cost.E.T - run.loads[:K] @ cost.G_KR.T
    blocks = tt.reshape(K, grasp.n, cost.b)
    margins, Vs = cost.forces_state(blocks)  # the kernels' sigma and V of the actual forces
    joint = cost.joint_margins(cost.joint_state(blocks))  # (K, l)
    return taus, blocks, margins, Vs, joint


def _violations(run: _Run, margins: np.ndarray, joint: np.ndarray) -> list[Event]:
    """The steps where the actual contact forces start or stop violating a constraint (a joint's torque limit too)."""
    K = len(margins)
    bad: np.ndarray = np.asarray((margins >= 0).reshape(K, -1).any(axis=1))
    if joint.size:
        bad = bad | (joint >= 0).any(axis=1)
    out: list[Event] = []
    for kb in np.flatnonzero(bad != np.r_[False, bad[:-1]]).tolist():
        t = float(run.times[kb])
        if bad[kb]:
            out.append((kb, 1, "violate", t, f"the actual contact forces violate "
                        f"{_violated(run.cost, margins[kb], joint[kb] if joint.size else None)}"
                        + (" (the measured load is late)" if run.measured else ""), False))
        else:
            out.append((kb, 1, "recover", t, "the actual contact forces are feasible again", False))
    return out


def _log_lines(events: list[Event], dt: float) -> tuple[str, ...]:
    """The run's log: the events in the order the steps happened (stable within a step), repeats merged."""
    log = _Log(dt)
    for _, _, kind, t_ev, text, merge in sorted(events, key=lambda e: (e[0], e[1])):
        log.add(kind, t_ev, text, merge=merge)
    return log.lines()


def _summary(margins: np.ndarray, times: np.ndarray, joint: np.ndarray | None = None) -> str:
    """``ran K steps to t = ...; smallest margin over the run ... (at t = ...)``."""
    K = len(margins)
    per_step = _smallest(margins, joint)  # the smallest margin of each step (History.min_margin)
    kw = int(np.argmin(per_step))
    return (f"ran {K - 1} steps to t = {times[K - 1]:.4g} s; smallest margin over the run "
            f"{per_step[kw]:.4g} (at t = {times[kw]:.4g} s)")


def simulate(
    grasp: Grasp,
    analysis: Analysis | None = None,
    *,
    history: LoadHistory | None = None,
    controller: Controller | None = None,
    progress: Callable[[int, int], None] | None = None,
    backend: str | None = None,
    phase1: str = "auto",
) -> History:
    """Simulate the controller of Section 5 under the load history.

    The start (:meth:`_Run.start`), the loop of controller steps and re-plans (:meth:`_Run.advance`), then the
    record of the whole run at once (:func:`_record`, :func:`_violations`).

    Args:
        grasp: The grasp.
        analysis: Its analysis (computed when ``None``).
        history: Load history w_d(t); default: the grasp's constant load.
        controller: Settings; default :class:`~powergrasp.controller.Controller`.
        progress: Called as ``progress(k, steps)`` after each step.
        backend: Kernel backend ``"auto"``, ``"numba"`` or ``"numpy"`` (``None``: ``POWERGRASP_BACKEND``).
        phase1: Phase 1 of the start and of re-plans (see :func:`powergrasp.optimize.feasible_start`).

    Raises:
        InfeasibleError: The load at t = 0 cannot be resisted.
        InputError: ``controller.y0`` has the wrong length or is not strictly feasible.
    """
    check_phase1(phase1)
    if analysis is None:
        analysis = analyze(grasp)
    ctrl = controller or Controller()
    cost = cost_for(grasp, analysis, ctrl.weights, backend)
    h = cost.h
    Z = np.ascontiguousarray(ctrl.metric(h), dtype=float)
    if Z.shape != (h, h):
        raise InputError(f"must be (h, h) = ({h}, {h}), got {Z.shape}", field="controller.Z")
    run = _Run(cost, ctrl, history or LoadHistory.constant(grasp.load), phase1,
               grasp.meta.get("contacts") if grasp.meta else None)
    y, how = run.start()
    run.store(0, y, run.w_true(0.0), run.w_ctrl(0.0))
    for k in range(1, ctrl.steps + 1):
        y_next = run.advance(k, y, Z)
        if y_next is None:
            break
        y = y_next
        if progress is not None:
            progress(k, ctrl.steps)
    K = run.k_last + 1
    taus, blocks, margins, Vs, joint = _record(grasp, analysis, run)
    forces, torsion = cost.split(blocks)
    return History(
        torsion=torsion,
        times=run.times[:K],
        loads=run.loads[:K],
        y=run.Ys[:K],
        torques=taus,
        forces=forces,
        V=Vs,
        margins=margins,
        events=_log_lines(run.events + _violations(run, margins, joint), ctrl.dt),
        stopped=run.stopped,
        message=run.message or _summary(margins, run.times, joint),
        measured_loads=run.mloads[:K],
        controller=ctrl,
        contact_names=grasp.contact_names,
        joint_names=grasp.joint_names,
        phase1=how,
        stop_error=run.stop_error,
        joint_margins=joint,
        limited_joints=cost.joint_names,
        torque_limits=tuple(float(v) for v in cost.tau_max),
    )
