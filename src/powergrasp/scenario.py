"""Load histories w_d(t) and controller settings: the ``history:`` and ``controller:`` sections of a contacts file.

YAML (all times in seconds, forces and moments in the file's units)::

    history:                       # added to the constant `load`
      - {kind: step, time: 0.5, force: [0, 0, 2], at: [1, 1.5, 1]}
      - {kind: ramp, start: 1.0, end: 2.0, wrench: [0, 0, 1, 0, 0, 0]}   # 0 at start -> full at end, then held
      - {kind: sine, start: 0, end: 5, period: 1.0, phase: 0.0, moment: [0, 0, 0.5]}  # phase in rad
    controller:
      method: newton               # or gradient
      zeta: 20                     # gain [1/s]
      Z: 1                         # gradient metric: scalar, h diagonal values, or h x h (gradient law only)
      dt: 0.01                     # time step [s]
      duration: 1.0                # [s]
      y0: auto                     # or [h numbers]; auto = largest smallest margin (phase 1)
      compensation: servo          # servo (hybrid, fig. 3) or measured (fig. 2)
      delay: 0.0                   # sensor delay of the measured load [s] (measured only)
      weights: {max_force: 1, min_normal: 1, friction: 1}

Both sections are read with the contacts file's reader (:class:`powergrasp.spec._Reader`): the
same number rule (YAML 1.2 floats such as ``2e1``, finite, magnitude at most 1e15), the same
did-you-mean hints, the same message format. Every problem raises
:class:`~powergrasp.errors.InputError` naming the file and field.

Bounds: a run has at most :data:`MAX_STEPS` time steps (``duration / dt``; refused naming
``controller.dt`` unless the cap is raised: ``max_steps=`` here, ``--max-steps N`` on the command
line) and a history at most :data:`MAX_EVENTS` events. :func:`scenario_warnings` names the events
that start after the end of the run (they would never act).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from .cost import CONSTRAINTS, Weights
from .errors import InputError, escape
from .spec import GraspSpec, _got, _Reader

__all__ = [
    "LoadEvent",
    "LoadHistory",
    "Controller",
    "parse_history",
    "parse_controller",
    "scenario_from_spec",
    "scenario_warnings",
    "EVENT_KINDS",
    "METHODS",
    "COMPENSATIONS",
    "MAX_STEPS",
    "MAX_EVENTS",
]

EVENT_KINDS = ("step", "ramp", "sine")
METHODS = ("newton", "gradient")
COMPENSATIONS = ("servo", "measured")
_EVENT_KEYS = ("kind", "time", "start", "end", "period", "phase", "force", "at", "moment", "wrench")
_CONTROLLER_KEYS = ("method", "zeta", "Z", "dt", "duration", "y0", "compensation", "delay", "weights")

MAX_STEPS = 1_000_000
"""The most time steps (``duration / dt``) of a run unless the caller raises the cap (``max_steps``)."""

MAX_EVENTS = 1000
"""The most events of a ``history:`` list."""


@dataclass(frozen=True)
class LoadEvent:
    """One term of the load history (wrench (6,), force; moment about the grasp origin).

    * ``step``: ``wrench`` for ``t >= start``.
    * ``ramp``: ``wrench * clip((t - start) / (end - start), 0, 1)``.
    * ``sine``: ``wrench * sin(2 pi (t - start) / period + phase)`` for ``start <= t < end``.
    """

    kind: str
    wrench: np.ndarray
    start: float = 0.0
    end: float = math.inf
    period: float = 1.0
    phase: float = 0.0

    def value(self, t: float) -> np.ndarray:
        """Contribution at time t (6,)."""
        if self.kind == "step":
            return self.wrench if t >= self.start else np.zeros(6)
        if self.kind == "ramp":
            if t <= self.start:
                return np.zeros(6)
            span = self.end - self.start
            return self.wrench * (1.0 if t >= self.end else (t - self.start) / span)
        if self.start <= t < self.end:
            return self.wrench * math.sin(2 * math.pi * (t - self.start) / self.period + self.phase)
        return np.zeros(6)


@dataclass(frozen=True)
class LoadHistory:
    """w_d(t) = base + sum of the events [force; force*length]."""

    base: np.ndarray = field(default_factory=lambda: np.zeros(6))
    events: tuple[LoadEvent, ...] = ()

    def wrench(self, t: float) -> np.ndarray:
        """The load at time t (6,)."""
        w = np.array(self.base, dtype=float)
        for e in self.events:
            w = w + e.value(t)
        return w

    @classmethod
    def constant(cls, load: Any) -> "LoadHistory":
        return cls(np.zeros(6) if load is None else np.asarray(load, dtype=float).reshape(6))


@dataclass(frozen=True)
class Controller:
    """Settings of the grasp-force controller (Section 5), discrete time.

    Attributes:
        method: ``"newton"`` (eq. 34) or ``"gradient"`` (eq. 31).
        zeta: Gain zeta [1/s].
        Z: Metric of the gradient law: ``None`` (identity), a scalar, (h,) diagonal or (h, h).
        dt: Time step [s].
        duration: Simulated time [s].
        y0: Start (h,), or ``None`` for the phase-1 point (largest smallest margin).
        compensation: ``"servo"`` (hybrid, fig. 3: the position servo supplies the particular
            solution -G_K^R w_d instantly) or ``"measured"`` (fig. 2: the load is measured and fed
            forward in the torques after ``delay``).
        delay: Sensor delay of the measured load [s].
        weights: Constraint weights of V.
        max_reductions: How often a step may be halved before it is given up (y kept).
        max_steps: The most time steps ``round(duration / dt)`` accepted (default :data:`MAX_STEPS`);
            more is refused with an :class:`~powergrasp.errors.InputError` naming ``controller.dt``.

    Raises:
        InputError: a setting out of range (a subclass of ``ValueError``).
    """

    method: str = "newton"
    zeta: float = 20.0
    Z: Any = None
    dt: float = 0.01
    duration: float = 1.0
    y0: np.ndarray | None = None
    compensation: str = "servo"
    delay: float = 0.0
    weights: Weights = Weights()
    max_reductions: int = 40
    max_steps: int = MAX_STEPS

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InputError(f"must be one of {', '.join(METHODS)}, got {_got(self.method)}", field="controller.method")
        if self.compensation not in COMPENSATIONS:
            raise InputError(
                f"must be one of {', '.join(COMPENSATIONS)}, got {_got(self.compensation)}", field="controller.compensation"
            )
        for k in ("zeta", "dt", "duration"):
            v = getattr(self, k)
            if not (_real(v) and math.isfinite(v) and v > 0):
                raise InputError(f"must be a finite number > 0, got {_got(v)}", field=f"controller.{k}")
        if not (_real(self.delay) and math.isfinite(self.delay) and self.delay >= 0):
            raise InputError(f"must be a finite number >= 0, got {_got(self.delay)}", field="controller.delay")
        if isinstance(self.max_steps, bool) or not isinstance(self.max_steps, numbers.Integral) or self.max_steps < 1:
            raise InputError(f"must be a whole number >= 1, got {_got(self.max_steps)}", field="max_steps")
        problem = _too_many_steps(self.dt, self.duration, self.max_steps)
        if problem:
            raise InputError(problem, field="controller.dt", hint=_STEPS_HINT)

    @property
    def steps(self) -> int:
        """Number of time steps."""
        return max(1, int(round(self.duration / self.dt)))

    def metric(self, h: int) -> np.ndarray:
        """Z as an (h, h) matrix."""
        if self.Z is None:
            return np.eye(h)
        Z = np.asarray(self.Z, dtype=float)
        if Z.ndim == 0:
            return float(Z) * np.eye(h)
        if Z.ndim == 1:
            return np.diag(Z)
        return Z


def _real(v: object) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


_STEPS_HINT = "use a larger dt or a shorter duration, or raise the cap: --max-steps N; library: max_steps=N"


def _too_many_steps(dt: float, duration: float, max_steps: int) -> str | None:
    """Why ``duration / dt`` steps exceed ``max_steps``, or ``None``."""
    ratio = duration / dt
    if ratio <= max_steps + 0.5:  # steps = round(duration / dt)
        return None
    count = f"{ratio:,.0f}" if ratio < 1e18 else f"{ratio:.3g}"
    return f"duration {duration:g} s / dt {dt:g} s = {count} time steps, more than the cap of {max_steps:,}"


def _wrench(rd: _Reader, ev: dict, f: str, origin: np.ndarray) -> np.ndarray:
    if "wrench" in ev:
        if any(k in ev for k in ("force", "at", "moment")):
            raise rd.err(f, "give either 'wrench' or 'force' (+ 'at', 'moment'), not both")
        return rd.vector(ev["wrench"], f"{f}.wrench", 6)
    if not any(k in ev for k in ("force", "moment")):
        raise rd.err(f, "missing the load: give 'force' (+ 'at'), 'moment' or 'wrench'")
    force = rd.vector(ev["force"], f"{f}.force", 3) if "force" in ev else np.zeros(3)
    at = rd.vector(ev["at"], f"{f}.at", 3) if "at" in ev else origin
    moment = rd.vector(ev["moment"], f"{f}.moment", 3) if "moment" in ev else np.zeros(3)
    return np.concatenate([force, np.cross(at - origin, force) + moment])


def parse_history(raw: Any, source: str, origin: Sequence[float] = (0.0, 0.0, 0.0), base: Any = None) -> LoadHistory:
    """Parse the ``history:`` list (``None`` -> constant load ``base``)."""
    rd = _Reader(source)
    origin_v = np.asarray(origin, dtype=float)
    base_v = np.zeros(6) if base is None else np.asarray(base, dtype=float).reshape(6)
    if raw is None:
        return LoadHistory(base_v)
    if not isinstance(raw, list):
        raise rd.err("history", f"must be a list of load events (step, ramp, sine), got {_got(raw)}")
    if len(raw) > MAX_EVENTS:
        raise rd.err("history", f"lists {len(raw)} events; at most {MAX_EVENTS} are supported")
    events = []
    for i, item in enumerate(raw):
        f = f"history[{i}]"
        ev = rd.mapping(item, f, _EVENT_KEYS, required=True)
        if "kind" not in ev:
            raise rd.err(f"{f}.kind", "missing: step, ramp or sine")
        kind = rd.choice(ev["kind"], f"{f}.kind", EVENT_KINDS)
        w = _wrench(rd, ev, f, origin_v)
        allowed = {"step": ("time",), "ramp": ("start", "end"), "sine": ("start", "end", "period", "phase")}[kind]
        for k in ("time", "start", "end", "period", "phase"):
            if k in ev and k not in allowed:
                raise rd.err(f"{f}.{k}", f"not a field of a {kind}", "valid: " + ", ".join(allowed))
        if kind == "step":
            if "time" not in ev:
                raise rd.err(f"{f}.time", "missing: the time of the step [s]")
            events.append(LoadEvent("step", w, start=rd.number(ev["time"], f"{f}.time")))
        elif kind == "ramp":
            for k in ("start", "end"):
                if k not in ev:
                    raise rd.err(f"{f}.{k}", "missing")
            s = rd.number(ev["start"], f"{f}.start")
            e = rd.number(ev["end"], f"{f}.end")
            if not e > s:
                raise rd.err(f"{f}.end", f"must be after start ({s:g}), got {e:g}")
            events.append(LoadEvent("ramp", w, start=s, end=e))
        else:
            if "period" not in ev:
                raise rd.err(f"{f}.period", "missing: the period of the sinusoid [s]")
            s = rd.number(ev.get("start", 0.0), f"{f}.start")
            e = rd.number(ev["end"], f"{f}.end") if "end" in ev else math.inf
            if not e > s:
                raise rd.err(f"{f}.end", f"must be after start ({s:g}), got {e:g}")
            events.append(
                LoadEvent(
                    "sine",
                    w,
                    start=s,
                    end=e,
                    period=rd.number(ev["period"], f"{f}.period", positive=True),
                    phase=rd.number(ev.get("phase", 0.0), f"{f}.phase"),
                )
            )
    return LoadHistory(base_v, tuple(events))


def parse_controller(raw: Any, source: str, h: int | None = None, *, max_steps: int = MAX_STEPS) -> Controller:
    """Parse the ``controller:`` mapping (``None`` -> defaults). ``h`` validates y0 and Z when known.

    ``max_steps`` caps ``duration / dt`` (a larger count is refused naming ``controller.dt``).
    """
    rd = _Reader(source)
    if raw is None:
        return _controller(rd, {"max_steps": max_steps})
    raw = rd.mapping(raw, "controller", _CONTROLLER_KEYS, required=True)
    kw: dict[str, Any] = {"max_steps": max_steps}
    if "method" in raw:
        kw["method"] = rd.choice(raw["method"], "controller.method", METHODS)
    if "compensation" in raw:
        kw["compensation"] = rd.choice(raw["compensation"], "controller.compensation", COMPENSATIONS)
    for k in ("zeta", "dt", "duration"):
        if k in raw:
            kw[k] = rd.number(raw[k], f"controller.{k}", positive=True)
    if "delay" in raw:
        kw["delay"] = rd.number(raw["delay"], "controller.delay", nonneg=True)
        if kw["delay"] > 0 and kw.get("compensation", "servo") != "measured":
            raise rd.err("controller.delay", "a sensor delay needs compensation: measured")
    if kw.get("dt", 0.01) > kw.get("duration", 1.0):
        raise rd.err("controller.dt", "must not exceed controller.duration")
    if "weights" in raw:
        wr = rd.mapping(raw["weights"], "controller.weights", CONSTRAINTS, required=True)
        kw["weights"] = Weights(**{k: rd.number(v, f"controller.weights.{k}", positive=True) for k, v in wr.items()})
    if "y0" in raw and raw["y0"] != "auto":
        if h is not None:
            kw["y0"] = rd.vector(raw["y0"], "controller.y0", h)
        else:
            if not isinstance(raw["y0"], list):
                raise rd.err("controller.y0", f"must be 'auto' or a list of numbers, got {_got(raw['y0'])}")
            kw["y0"] = np.array([rd.number(v, f"controller.y0[{i}]") for i, v in enumerate(raw["y0"])])
    if "Z" in raw:
        kw["Z"] = _metric(rd, raw["Z"], h)
    return _controller(rd, kw)


def _metric(rd: _Reader, Zr: Any, h: int | None) -> np.ndarray:
    """``controller.Z``: a scalar, a list (diagonal) or a symmetric positive definite matrix."""
    if isinstance(Zr, (int, float)) and not isinstance(Zr, bool):
        Z = np.asarray(rd.number(Zr, "controller.Z", positive=True))
    elif isinstance(Zr, list) and Zr and all(isinstance(r, list) for r in Zr):
        Z = np.vstack([rd.vector(r, f"controller.Z[{i}]", len(Zr)) for i, r in enumerate(Zr)])
    elif isinstance(Zr, list):
        Z = np.array([rd.number(v, f"controller.Z[{i}]", positive=True) for i, v in enumerate(Zr)])
    else:
        raise rd.err("controller.Z", f"must be a number, a list or a matrix, got {_got(Zr)}")
    if h is not None and Z.ndim and Z.shape[0] != h:
        raise rd.err("controller.Z", f"must have h = {h} rows, got {Z.shape[0]}")
    if Z.ndim == 2:
        scale = float(np.abs(Z).max()) or 1.0
        Zs = Z / scale
        if not np.allclose(Zs, Zs.T) or np.linalg.eigvalsh(0.5 * (Zs + Zs.T)).min() <= 0:
            raise rd.err("controller.Z", "must be symmetric positive definite")
    return Z


def _controller(rd: _Reader, kw: dict[str, Any]) -> Controller:
    """``Controller(**kw)`` with its refusals naming the file."""
    try:
        return Controller(**kw)
    except InputError as exc:
        raise rd.err(exc.field, exc.message, exc.hint) from None


def scenario_warnings(history: LoadHistory, controller: Controller, source: str | None = None) -> list[str]:
    """Warnings about a scenario: the events that start after the end of the run (they never act).

    ``history.events[i]`` is named ``history[i]``; each warning is one escaped line.
    """
    end = controller.steps * controller.dt
    out = []
    for i, ev in enumerate(history.events):
        if ev.start > end * (1 + 1e-9):
            key = "time" if ev.kind == "step" else "start"
            where = f"{source}: " if source else ""
            out.append(escape(
                f"{where}history[{i}].{key}: the {ev.kind} starts at t = {ev.start:g} s, after the end of the run "
                f"(controller.duration = {controller.duration:g} s): it never acts"
            ))
    return out


def scenario_from_spec(spec: GraspSpec, h: int | None = None, *, max_steps: int = MAX_STEPS) -> tuple[LoadHistory, Controller]:
    """The load history and the controller settings of a contacts file (``max_steps``: see :func:`parse_controller`)."""
    raw: Mapping[str, Any] = spec.raw or {}
    hist = parse_history(raw.get("history"), spec.source, spec.origin, spec.load)
    ctrl = parse_controller(raw.get("controller"), spec.source, h, max_steps=max_steps)
    return hist, ctrl
