"""The controller's inputs: the load history w_d(t) and the controller settings (Section 5).

:class:`LoadHistory` (a constant base load plus :class:`LoadEvent` terms) and :class:`Controller`
(control law, gain zeta, metric Z, time step, compensation, ...) are plain values of the maths core:
:func:`powergrasp.control.simulate` takes them, and nothing here reads a file. The ``history:``
and ``controller:`` sections of a contacts file are read into them by :mod:`powergrasp.scenario`.

A :class:`Controller` checks its own settings: every refusal is an
:class:`~powergrasp.errors.InputError` naming the field (``controller.dt``, ...), so that a file
reader can add the file's name and the command line can print one line (exit code 2).

Bounds: a run has at most :data:`MAX_STEPS` time steps (``duration / dt``) unless the cap is raised
(``max_steps=``; ``--max-steps N`` on the command line); a history at most :data:`MAX_EVENTS` events.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .cost import Weights
from .errors import InputError, got

__all__ = [
    "LoadEvent",
    "LoadHistory",
    "Controller",
    "EVENT_KINDS",
    "METHODS",
    "COMPENSATIONS",
    "MAX_STEPS",
    "MAX_EVENTS",
]

EVENT_KINDS = ("step", "ramp", "sine")
"""The kinds of :class:`LoadEvent`."""
METHODS = ("newton", "gradient")
"""The control laws: Newton (eq. 34) and gradient (eq. 31)."""
COMPENSATIONS = ("servo", "measured")
"""The disturbance compensations: hybrid position servo (fig. 3) and measured load (fig. 2)."""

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
        """The constant load ``load`` (6,) (``None``: no load)."""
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
        InputError: a setting out of range (a subclass of ``ValueError``), naming ``controller.<setting>``.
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
            raise InputError(f"must be one of {', '.join(METHODS)}, got {got(self.method)}", field="controller.method")
        if self.compensation not in COMPENSATIONS:
            raise InputError(
                f"must be one of {', '.join(COMPENSATIONS)}, got {got(self.compensation)}", field="controller.compensation"
            )
        for k in ("zeta", "dt", "duration"):
            v = getattr(self, k)
            if not (_real(v) and math.isfinite(v) and v > 0):
                raise InputError(f"must be a finite number > 0, got {got(v)}", field=f"controller.{k}")
        if not (_real(self.delay) and math.isfinite(self.delay) and self.delay >= 0):
            raise InputError(f"must be a finite number >= 0, got {got(self.delay)}", field="controller.delay")
        if isinstance(self.max_steps, bool) or not isinstance(self.max_steps, numbers.Integral) or self.max_steps < 1:
            raise InputError(f"must be a whole number >= 1, got {got(self.max_steps)}", field="max_steps")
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
