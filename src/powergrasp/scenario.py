"""Reading the ``history:`` and ``controller:`` sections of a contacts file into the controller's inputs.

The types they are read into, :class:`~powergrasp.controller.LoadHistory` and
:class:`~powergrasp.controller.Controller`, live with the controller (:mod:`powergrasp.controller`);
this module only reads the file.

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

Bounds: a run has at most :data:`~powergrasp.controller.MAX_STEPS` time steps (``duration / dt``;
refused naming ``controller.dt`` unless the cap is raised: ``max_steps=`` here, ``--max-steps N`` on
the command line) and a history at most :data:`~powergrasp.controller.MAX_EVENTS` events.
:func:`scenario_warnings` names the events that start after the end of the run (they would never act).
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np

from .controller import COMPENSATIONS, EVENT_KINDS, MAX_EVENTS, MAX_STEPS, METHODS, Controller, LoadEvent, LoadHistory
from .cost import WEIGHT_KINDS, Weights
from .errors import InputError, escape, got
from .spec import GraspSpec, _Reader

__all__ = ["parse_history", "parse_controller", "scenario_from_spec", "scenario_warnings"]

_EVENT_KEYS = ("kind", "time", "start", "end", "period", "phase", "force", "at", "moment", "wrench")
_CONTROLLER_KEYS = ("method", "zeta", "Z", "dt", "duration", "y0", "compensation", "delay", "weights")


_TIMES = {"step": ("time",), "ramp": ("start", "end"), "sine": ("start", "end", "period", "phase")}
"""The time fields of each event kind."""


def parse_history(raw: Any, source: str, origin: Sequence[float] = (0.0, 0.0, 0.0), base: Any = None) -> LoadHistory:
    """Parse the ``history:`` list (``None`` -> constant load ``base``)."""
    rd = _Reader(source)
    origin_v = np.asarray(origin, dtype=float)
    base_v = np.zeros(6) if base is None else np.asarray(base, dtype=float).reshape(6)
    if raw is None:
        return LoadHistory(base_v)
    if not isinstance(raw, list):
        raise rd.err("history", f"must be a list of load events (step, ramp, sine), got {got(raw)}")
    if len(raw) > MAX_EVENTS:
        raise rd.err("history", f"lists {len(raw)} events; at most {MAX_EVENTS} are supported")
    return LoadHistory(base_v, tuple(_event(rd, item, f"history[{i}]", origin_v) for i, item in enumerate(raw)))


def _event(rd: _Reader, item: Any, f: str, origin: np.ndarray) -> LoadEvent:
    """One event ``history[i]``: its kind, its wrench (the ``load:`` rule) and the time fields of its kind."""
    ev = rd.mapping(item, f, _EVENT_KEYS, required=True)
    if "kind" not in ev:
        raise rd.err(f"{f}.kind", "missing: step, ramp or sine")
    kind = rd.choice(ev["kind"], f"{f}.kind", EVENT_KINDS)
    w = rd.wrench(ev, f, origin, required=True)
    allowed = _TIMES[kind]
    for k in ("time", "start", "end", "period", "phase"):
        if k in ev and k not in allowed:
            raise rd.err(f"{f}.{k}", f"not a field of a {kind}", "valid: " + ", ".join(allowed))
    if kind == "step":
        if "time" not in ev:
            raise rd.err(f"{f}.time", "missing: the time of the step [s]")
        return LoadEvent("step", w, start=rd.number(ev["time"], f"{f}.time"))
    if kind == "ramp":
        for k in ("start", "end"):
            if k not in ev:
                raise rd.err(f"{f}.{k}", "missing")
        s, e = _span(rd, ev, f, rd.number(ev["start"], f"{f}.start"))
        return LoadEvent("ramp", w, start=s, end=e)
    if "period" not in ev:
        raise rd.err(f"{f}.period", "missing: the period of the sinusoid [s]")
    s, e = _span(rd, ev, f, rd.number(ev.get("start", 0.0), f"{f}.start"))
    return LoadEvent("sine", w, start=s, end=e, period=rd.number(ev["period"], f"{f}.period", positive=True),
                     phase=rd.number(ev.get("phase", 0.0), f"{f}.phase"))


def _span(rd: _Reader, ev: dict, f: str, start: float) -> tuple[float, float]:
    """(start, end) of a ramp or a sine: ``end`` (default +inf) after ``start``."""
    end = rd.number(ev["end"], f"{f}.end") if "end" in ev else math.inf
    if not end > start:
        raise rd.err(f"{f}.end", f"must be after start ({start:g}), got {end:g}")
    return start, end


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
        wr = rd.mapping(raw["weights"], "controller.weights", WEIGHT_KINDS, required=True)
        kw["weights"] = Weights(**{k: rd.number(v, f"controller.weights.{k}", positive=True) for k, v in wr.items()})
    if "y0" in raw and raw["y0"] != "auto":
        if h is not None:
            kw["y0"] = rd.vector(raw["y0"], "controller.y0", h)
        else:
            if not isinstance(raw["y0"], list):
                raise rd.err("controller.y0", f"must be 'auto' or a list of numbers, got {got(raw['y0'])}")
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
        raise rd.err("controller.Z", f"must be a number, a list or a matrix, got {got(Zr)}")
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
