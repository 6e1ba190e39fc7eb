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

Every problem raises :class:`~powergrasp.errors.InputError` naming the file and field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from .cost import CONSTRAINTS, Weights
from .errors import InputError
from .spec import GraspSpec, suggest

__all__ = [
    "LoadEvent",
    "LoadHistory",
    "Controller",
    "parse_history",
    "parse_controller",
    "scenario_from_spec",
    "EVENT_KINDS",
    "METHODS",
    "COMPENSATIONS",
]

EVENT_KINDS = ("step", "ramp", "sine")
METHODS = ("newton", "gradient")
COMPENSATIONS = ("servo", "measured")
_EVENT_KEYS = ("kind", "time", "start", "end", "period", "phase", "force", "at", "moment", "wrench")
_CONTROLLER_KEYS = ("method", "zeta", "Z", "dt", "duration", "y0", "compensation", "delay", "weights")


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
    def constant(cls, load) -> "LoadHistory":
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

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}")
        if self.compensation not in COMPENSATIONS:
            raise ValueError(f"compensation must be one of {COMPENSATIONS}")
        for k in ("zeta", "dt", "duration"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{k} must be > 0")
        if not (math.isfinite(self.delay) and self.delay >= 0):
            raise ValueError("delay must be >= 0")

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


def _err(spec_source, fieldname, message, hint=None):
    return InputError(message, file=spec_source, field=fieldname, hint=hint)


def _number(src, value, fieldname, *, positive=False, nonneg=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _err(src, fieldname, f"must be a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise _err(src, fieldname, f"must be finite, got {value!r}")
    if positive and not x > 0:
        raise _err(src, fieldname, f"must be > 0, got {x:g}")
    if nonneg and x < 0:
        raise _err(src, fieldname, f"must be >= 0, got {x:g}")
    return x


def _vector(src, value, fieldname, length) -> np.ndarray:
    if not isinstance(value, (list, tuple)):
        raise _err(src, fieldname, f"must be a list of {length} numbers, got {value!r}")
    if len(value) != length:
        raise _err(src, fieldname, f"must have {length} components, got {len(value)}")
    return np.array([_number(src, v, f"{fieldname}[{i}]") for i, v in enumerate(value)])


def _mapping(src, value, fieldname, allowed) -> dict:
    if not isinstance(value, dict):
        raise _err(src, fieldname, f"must be a mapping, got {type(value).__name__}")
    for k in value:
        if not isinstance(k, str) or k not in allowed:
            raise _err(src, f"{fieldname}.{k}", "unknown key", suggest(k, allowed))
    return value


def _wrench(src, ev, f, origin) -> np.ndarray:
    if "wrench" in ev:
        if any(k in ev for k in ("force", "at", "moment")):
            raise _err(src, f, "give either 'wrench' or 'force' (+ 'at', 'moment'), not both")
        return _vector(src, ev["wrench"], f"{f}.wrench", 6)
    if not any(k in ev for k in ("force", "moment")):
        raise _err(src, f, "missing the load: give 'force' (+ 'at'), 'moment' or 'wrench'")
    force = _vector(src, ev["force"], f"{f}.force", 3) if "force" in ev else np.zeros(3)
    at = _vector(src, ev["at"], f"{f}.at", 3) if "at" in ev else origin
    moment = _vector(src, ev["moment"], f"{f}.moment", 3) if "moment" in ev else np.zeros(3)
    return np.concatenate([force, np.cross(at - origin, force) + moment])


def parse_history(raw, source: str, origin=(0.0, 0.0, 0.0), base=None) -> LoadHistory:
    """Parse the ``history:`` list (``None`` -> constant load ``base``)."""
    origin = np.asarray(origin, dtype=float)
    base = np.zeros(6) if base is None else np.asarray(base, dtype=float).reshape(6)
    if raw is None:
        return LoadHistory(base)
    if not isinstance(raw, list):
        raise _err(source, "history", "must be a list of load events (step, ramp, sine)")
    events = []
    for i, ev in enumerate(raw):
        f = f"history[{i}]"
        ev = _mapping(source, ev, f, _EVENT_KEYS)
        kind = ev.get("kind")
        if kind not in EVENT_KINDS:
            raise _err(source, f"{f}.kind", f"must be one of {', '.join(EVENT_KINDS)}, got {kind!r}", suggest(str(kind), EVENT_KINDS))
        w = _wrench(source, ev, f, origin)
        allowed = {"step": ("time",), "ramp": ("start", "end"), "sine": ("start", "end", "period", "phase")}[kind]
        for k in ("time", "start", "end", "period", "phase"):
            if k in ev and k not in allowed:
                raise _err(source, f"{f}.{k}", f"not a field of a {kind}", "valid: " + ", ".join(allowed))
        if kind == "step":
            if "time" not in ev:
                raise _err(source, f"{f}.time", "missing: the time of the step [s]")
            events.append(LoadEvent("step", w, start=_number(source, ev["time"], f"{f}.time")))
        elif kind == "ramp":
            for k in ("start", "end"):
                if k not in ev:
                    raise _err(source, f"{f}.{k}", "missing")
            s = _number(source, ev["start"], f"{f}.start")
            e = _number(source, ev["end"], f"{f}.end")
            if not e > s:
                raise _err(source, f"{f}.end", f"must be after start ({s:g}), got {e:g}")
            events.append(LoadEvent("ramp", w, start=s, end=e))
        else:
            if "period" not in ev:
                raise _err(source, f"{f}.period", "missing: the period of the sinusoid [s]")
            s = _number(source, ev.get("start", 0.0), f"{f}.start")
            e = _number(source, ev["end"], f"{f}.end") if "end" in ev else math.inf
            if not e > s:
                raise _err(source, f"{f}.end", f"must be after start ({s:g}), got {e:g}")
            events.append(
                LoadEvent(
                    "sine",
                    w,
                    start=s,
                    end=e,
                    period=_number(source, ev["period"], f"{f}.period", positive=True),
                    phase=_number(source, ev.get("phase", 0.0), f"{f}.phase"),
                )
            )
    return LoadHistory(base, tuple(events))


def parse_controller(raw, source: str, h: int | None = None) -> Controller:
    """Parse the ``controller:`` mapping (``None`` -> defaults). ``h`` validates y0 and Z when known."""
    if raw is None:
        return Controller()
    raw = _mapping(source, raw, "controller", _CONTROLLER_KEYS)
    kw: dict[str, Any] = {}
    if "method" in raw:
        if raw["method"] not in METHODS:
            raise _err(source, "controller.method", f"must be newton or gradient, got {raw['method']!r}", suggest(str(raw["method"]), METHODS))
        kw["method"] = raw["method"]
    if "compensation" in raw:
        if raw["compensation"] not in COMPENSATIONS:
            raise _err(source, "controller.compensation", f"must be servo or measured, got {raw['compensation']!r}", suggest(str(raw["compensation"]), COMPENSATIONS))
        kw["compensation"] = raw["compensation"]
    for k in ("zeta", "dt", "duration"):
        if k in raw:
            kw[k] = _number(source, raw[k], f"controller.{k}", positive=True)
    if "delay" in raw:
        kw["delay"] = _number(source, raw["delay"], "controller.delay", nonneg=True)
        if kw["delay"] > 0 and kw.get("compensation", "servo") != "measured":
            raise _err(source, "controller.delay", "a sensor delay needs compensation: measured")
    if kw.get("dt", 0.01) > kw.get("duration", 1.0):
        raise _err(source, "controller.dt", "must not exceed controller.duration")
    if "weights" in raw:
        wr = _mapping(source, raw["weights"], "controller.weights", CONSTRAINTS)
        kw["weights"] = Weights(**{k: _number(source, v, f"controller.weights.{k}", positive=True) for k, v in wr.items()})
    if "y0" in raw and raw["y0"] != "auto":
        if h is not None:
            kw["y0"] = _vector(source, raw["y0"], "controller.y0", h)
        else:
            if not isinstance(raw["y0"], list):
                raise _err(source, "controller.y0", f"must be 'auto' or a list of numbers, got {raw['y0']!r}")
            kw["y0"] = np.array([_number(source, v, f"controller.y0[{i}]") for i, v in enumerate(raw["y0"])])
    if "Z" in raw:
        Zr = raw["Z"]
        if isinstance(Zr, (int, float)) and not isinstance(Zr, bool):
            Z = np.asarray(_number(source, Zr, "controller.Z", positive=True))
        elif isinstance(Zr, list) and Zr and all(isinstance(r, list) for r in Zr):
            Z = np.vstack([_vector(source, r, f"controller.Z[{i}]", len(Zr)) for i, r in enumerate(Zr)])
        elif isinstance(Zr, list):
            Z = np.array([_number(source, v, f"controller.Z[{i}]", positive=True) for i, v in enumerate(Zr)])
        else:
            raise _err(source, "controller.Z", f"must be a number, a list or a matrix, got {Zr!r}")
        if h is not None and Z.ndim and Z.shape[0] != h:
            raise _err(source, "controller.Z", f"must have h = {h} rows, got {Z.shape[0]}")
        if Z.ndim == 2:
            if not np.allclose(Z, Z.T) or np.linalg.eigvalsh(0.5 * (Z + Z.T)).min() <= 0:
                raise _err(source, "controller.Z", "must be symmetric positive definite")
        kw["Z"] = Z
    return Controller(**kw)


def scenario_from_spec(spec: GraspSpec, h: int | None = None) -> tuple[LoadHistory, Controller]:
    """The load history and the controller settings of a contacts file."""
    raw: Mapping[str, Any] = spec.raw or {}
    hist = parse_history(raw.get("history"), spec.source, spec.origin, spec.load)
    ctrl = parse_controller(raw.get("controller"), spec.source, h)
    return hist, ctrl
