"""Optimal grasp forces: minimise V over the controllable internal forces (paper, Section 4).

:func:`optimize` finds a strictly feasible start (phase 1, or the user's ``y0`` after
checking it), then minimises V by damped Newton steps (or by gradient steps in the
metric Z) with a line search that never leaves the strictly feasible set and never
lets V grow. It stops when the relative gradient ``||dV/dy|| * F / V`` falls below
``tol`` (F = largest f_max, so the test is unit-free), or when the line search can no
longer resolve the decrease the step predicts (``-alpha g.d <= 1e-12 V``: converged to
round-off, said so in the message), and says honestly which happened.

Where the start comes from (``ForceSolution.start_from``): the caller's ``y0``; with ``warm=True`` the previous
optimum of the same grasp (:attr:`powergrasp.cost.ForceCost.last_y`) when it is strictly feasible for the new load;
else a cold start that uses nothing remembered: :func:`quick_start` (``phase1="auto"`` with numba: the barrier
phase 1 stopped at the first point with a margin good enough for the minimiser, y = 0, the particular solution,
when it already is one), and the SOCP when the barrier cannot show a margin. The optimum is the same whatever
the start (V is strictly convex); only the iterations to reach it differ.

Phase 1 (:func:`feasible_start`, the centred start of :func:`powergrasp.control.simulate`) is, with the numba
backend, a log-barrier method on (y, s) that maximises the smallest normalised margin s (kernel ``phase1`` of
:mod:`powergrasp.backend`); it stops once s > 0 and its duality bound shows ``s >= s_max / (1 + PHASE1_KAPPA)``.
When it cannot show s > 0 (and always with the numpy backend, where Clarabel is faster than the barrier's numpy
kernel), the second-order-cone program of :func:`~powergrasp.conic.max_min_margin` (Clarabel) decides, and names
the constraints that cannot be met together.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from dataclasses import field as dc_field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from .analysis import Analysis, Equilibrium
from .backend import kernels
from .conic import ConicResult, max_load_multiples, max_min_margin
from .cost import _DEFAULT_WEIGHTS, CONSTRAINTS, TORQUE, ForceCost, Weights, cost_for
from .errors import InfeasibleError, InputError, excerpt
from .grasp import Grasp
from .kernels import Method, Phase1Status, Status
from .records import frozen_record

__all__ = [
    "ForceSolution",
    "Robustness",
    "optimize",
    "minimize",
    "feasible_start",
    "quick_start",
    "check_load",
    "check_start",
    "robustness",
    "describe_constraints",
    "constraint_names",
    "constraint_pairs",
    "use_barrier",
    "PHASE1_KAPPA",
    "PHASE1_MU",
    "PHASE1_CENTERED",
    "PHASE1_MAX_NEWTON",
    "STRICT_MARGIN",
    "PHASE1_CHOICES",
    "START_FROM",
]

PHASE1_KAPPA = 0.25
"""Barrier phase 1 stops once its bound shows s >= s_max / (1 + PHASE1_KAPPA) (s_max: the largest smallest margin)."""
STRICT_MARGIN = 1e-9
"""A phase-1 point counts as strictly feasible when its phase-1 value s (its smallest normalised margin, or the
barrier's lower bound of it) exceeds this [x f_max] and every sigma < 0 (:func:`_strict`, both phase 1s). The
barrier also gives up once its bound shows no margin above it."""
PHASE1_MU = 64.0
"""Barrier phase 1: the barrier weight t grows by this factor each time a point is centred."""
PHASE1_CENTERED = 0.5
"""Barrier phase 1: a point counts as centred when its Newton decrement is at most this."""
PHASE1_MAX_NEWTON = 200
"""Barrier phase 1: the most Newton steps before it gives up (Clarabel then decides)."""
ROUNDOFF = 1e-12
"""A failed line search counts as converged when the predicted decrease ``-alpha g.d`` is <= ROUNDOFF * V."""


@dataclass(frozen=True)
class ForceSolution:
    """Optimal grasp forces.

    Attributes:
        feasible: A strictly feasible y was found (always True when returned by :func:`optimize`).
        converged: The relative gradient test was met (``||grad|| * F / V <= tol``).
        iterations: Newton / gradient iterations done.
        grad_norm: Final ``||dV/dy||`` [1/force^3].
        V: Final cost [1/force^2].
        y: Final y (h,) [force].
        forces: Contact forces p_i the hand applies, (n, 3) [force].
        torques: Joint torques ``D^T t``, (m,) [force*length or force].
        margins: sigma values (n, 3), columns max_force, min_normal, friction [force]; all < 0.
        hessian: The Hessian of V at y, (h, h) [1/force^4] (its smallest eigenvalue: :attr:`min_hess_eig`).
        message: Human-readable summary of how the run ended (from :func:`optimize`, written when first read).
        load: The load w (6,) used.
        method: ``"newton"`` or ``"gradient"``.
        start: Starting y (h,).
        start_margin: Smallest normalised margin of the start (``-max sigma_ij / f_max,i``).
        events: Notable events of the run (rejected steps, fallbacks).
        phase1: How the start was found: ``"barrier"``, ``"clarabel"`` (the SOCP, when the
            barrier could not show a margin > 0, or when asked for), ``""`` (y0 given, or the previous optimum).
        start_from: Where the start came from (:data:`START_FROM`): ``"y0"`` (given), ``"previous"`` (the
            previous optimum of this grasp, ``warm=True``), ``"particular"`` (y = 0, -G_K^R w itself, strictly
            feasible), ``"phase1"`` (a phase-1 point, ``phase1`` says which).
        joint_margins: sigma of each torque-limited joint (l,), ``(F / tau_max,k) (|tau_k| - tau_max,k)``
            [force] (the larger of its two one-sided constraints); all < 0. Empty without torque limits.
        limited_joints: The columns of D (indices into ``grasp.joint_names``) of ``joint_margins``.
        torsion: The torsional moments m_n about the normals, (n,) [force*length] (0 for contacts that are not soft),
            or ``None`` when no contact is soft (:mod:`powergrasp.contact_models`).
    """

    feasible: bool
    converged: bool
    iterations: int
    grad_norm: float
    V: float
    y: np.ndarray
    forces: np.ndarray
    torques: np.ndarray
    margins: np.ndarray
    hessian: np.ndarray
    message: str
    load: np.ndarray
    method: str = "newton"
    start: np.ndarray | None = None
    start_margin: float = float("nan")
    events: tuple[str, ...] = ()
    phase1: str = ""
    start_from: str = ""
    joint_margins: np.ndarray = dc_field(default_factory=lambda: np.zeros(0))
    limited_joints: tuple[int, ...] = ()
    torsion: np.ndarray | None = None

    if not TYPE_CHECKING:  # (hidden from the type checker, which would otherwise accept any attribute name)

        def __getattr__(self, name: str):
            # reached only when the instance has no such attribute: the message of an optimize() result, written
            # when first read (formatting its floats costs more than the rest of the Python around a warm optimum)
            ending = self.__dict__.pop(_LAZY_MESSAGE, None) if name == "message" else None
            if ending is None:
                raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
            msg = _message(ending)
            object.__setattr__(self, "message", msg)
            return msg

    @cached_property
    def min_hess_eig(self) -> float:
        """Smallest eigenvalue of :attr:`hessian` (> 0 at a strict minimum; ``inf`` for h = 0), computed when first
        read (kernel ``min_eig``): the one part of the result that costs O(h^3) and that only diagnostics read."""
        return float(kernels().min_eig(self.hessian))

    @property
    def min_margin(self) -> float:
        """Smallest margin ``min -sigma`` over the contacts' and the torque-limited joints' constraints [force]
        (load-independent robustness of the optimum)."""
        m = float(-self.margins.max()) if self.margins.size else float("inf")
        if self.joint_margins.size:
            m = min(m, float(-self.joint_margins.max()))
        return m

    def limiting(self, grasp: Grasp) -> tuple[str, str]:
        """(contact or joint name, constraint) of the smallest margin (a joint: ``(joint, "torque")``)."""
        if self.joint_margins.size and (not self.margins.size or self.joint_margins.max() > self.margins.max()):
            return grasp.joint_names[self.limited_joints[int(np.argmax(self.joint_margins))]], TORQUE
        i, j = np.unravel_index(int(np.argmax(self.margins)), self.margins.shape)
        return grasp.contact_names[i], CONSTRAINTS[j]


@dataclass(frozen=True)
class Robustness:
    """How far a load can grow along a direction (``--max-load``).

    Attributes:
        direction: Load direction d (6,).
        base: Load always present (6,).
        s_max: Largest s with ``base + s d`` resistible [units of d]; 0 when
            d cannot be resisted at all, ``nan`` when even ``base`` is not.
        limiting: ``(contact, constraint)`` pairs that bound s_max (``(joint, "torque")`` for a joint).
        message: Explanation.
    """

    direction: np.ndarray
    base: np.ndarray
    s_max: float
    limiting: tuple[tuple[str, str], ...]
    message: str


def constraint_names(grasp: Grasp, active) -> tuple[str, ...]:
    """``("c2.friction", "joint_1.torque")`` from ``(index, name)`` pairs: the index is a contact's, or for
    :data:`~powergrasp.cost.TORQUE` a column of D (a joint)."""
    return tuple(f"{grasp.joint_names[i] if c == TORQUE else grasp.contact_names[i]}.{c}" for i, c in active)


def constraint_pairs(grasp: Grasp, active) -> tuple[tuple[str, str], ...]:
    """``(contact or joint name, constraint)`` pairs from ``(index, name)`` pairs (see :func:`constraint_names`)."""
    return tuple((grasp.joint_names[i] if c == TORQUE else grasp.contact_names[i], c) for i, c in active)


def describe_constraints(grasp: Grasp, active) -> str:
    """``c2.friction, c3.friction, joint_1.torque`` from ``(index, name)`` pairs (see :func:`constraint_names`)."""
    return ", ".join(constraint_names(grasp, active))


def _resolve(grasp, analysis, load, weights, backend=None) -> tuple[ForceCost, np.ndarray]:
    w = grasp.load if load is None else load
    if type(w) is np.ndarray and w.shape == _W_SHAPE and w.dtype == _FLOAT:
        w = w.copy()  # a writeable copy of its own (the common case, a third of the general conversion's time)
    else:
        w = np.zeros(6) if w is None else np.array(w, dtype=float).reshape(6)
    return cost_for(grasp, analysis, weights or _DEFAULT_WEIGHTS, backend), w


_W_SHAPE = (6,)
_FLOAT = np.dtype(float)


def _source(grasp: Grasp):
    return grasp.meta.get("contacts") if grasp.meta else None


def barrier_start(cost: ForceCost, w) -> ConicResult | None:
    """Barrier phase 1 (kernel): a ConicResult with s > 0 and a strictly feasible y, or None when it cannot show one."""
    if cost.n == 0:  # no constraint to keep away from: the SOCP path handles this degenerate case
        return None
    P0, pn0 = cost.load_terms(w)
    y, s, status, steps, bound = cost.kernels.phase1(P0, pn0, cost.K, cost.force_scale, PHASE1_KAPPA, PHASE1_MU,
                                                     PHASE1_CENTERED, PHASE1_MAX_NEWTON, STRICT_MARGIN)
    if status != Phase1Status.FOUND:
        return None
    P, sig = cost.kernels.state(y, P0, pn0, cost.K)
    sig_t = _joint_sigma(cost, P)
    if not _strict(s, sig, sig_t):
        return None
    margin = _margin(cost, sig, sig_t)  # >= s (s is a lower bound of the margins)
    return ConicResult(True, f"barrier phase 1: {steps} Newton steps, s_max <= {s + bound:.4g}", margin, y,
                       np.zeros((cost.n, 3)), (), s_upper=float(s + bound), method="barrier")


def _strict(s: float, sig: np.ndarray, sig_t: np.ndarray | None = None) -> bool:
    """The acceptance test of a phase-1 point (barrier or Clarabel): ``s >`` :data:`STRICT_MARGIN`, every sigma < 0
    (the torque-limited joints' ``sig_t`` too)."""
    return bool(s > STRICT_MARGIN and np.all(sig < 0) and (sig_t is None or np.all(sig_t < 0)))


def _joint_sigma(cost: ForceCost, P: np.ndarray) -> np.ndarray | None:
    """sigma (l, 2) of the torque-limited joints under the contact blocks P (n, b); ``None`` without limits."""
    return cost.kernels.joint_state(np.ascontiguousarray(P[None]), cost.K)[0] if cost.n_limited else None


def _margin(cost: ForceCost, sig: np.ndarray, sig_t: np.ndarray | None) -> float:
    """The smallest normalised margin of the contacts' sigma and the joints' sig_t (kernel ``min_margin``)."""
    if sig_t is None:
        return cost.kernels.min_margin(sig, cost.force_scale)
    return cost.kernels.min_margin(sig, cost.force_scale, sig_t, cost.t_lim)


def use_barrier(cost: ForceCost, phase1: str = "auto") -> bool:
    """Whether phase 1 tries the barrier kernel first: ``"barrier"`` yes, ``"clarabel"`` no, ``"auto"``
    with the numba backend only (in pure numpy the barrier's ~10 Newton steps take longer than Clarabel)."""
    return phase1 == "barrier" or (phase1 == "auto" and cost.backend == "numba")


PHASE1_CHOICES = ("auto", "barrier", "clarabel")
START_FROM = ("y0", "previous", "particular", "phase1")
"""The values of :attr:`ForceSolution.start_from`."""


def check_phase1(phase1: str) -> None:
    """InputError unless ``phase1`` is one of :data:`PHASE1_CHOICES`."""
    if phase1 not in PHASE1_CHOICES:
        raise InputError(f"unknown phase 1 {excerpt(phase1)}", field="phase1", hint=", ".join(PHASE1_CHOICES))


def check_load(cost: ForceCost, w) -> None:
    """:class:`InfeasibleError` (field ``load``) unless the load w is in R(G)
    (:meth:`~powergrasp.analysis.Analysis.equilibrium`): the first test of every phase 1 and warm start (skipped
    where :func:`_equilibrium` knows its outcome)."""
    eq = _equilibrium(cost, w)
    if eq is not None and not eq.ok:
        raise InfeasibleError(
            f"{_load_text(w)} has a part no contact force can resist ({eq.describe()})",
            file=_source(cost.grasp),
            field="load",
            hint="add contacts that resist it or change the load",
            load=w,
            residual=eq.residual,
            tolerance=eq.tolerance,
        )


def _equilibrium(cost: ForceCost, w) -> Equilibrium | None:
    """The equilibrium test of the load w (:meth:`~powergrasp.analysis.Analysis.equilibrium`), or None where its
    outcome is known to pass: every load passes (:attr:`ForceCost.every_load_in_range
    <powergrasp.cost.ForceCost.every_load_in_range>`) and w is finite and not tiny (``1e-280 < w.w < inf``: no
    overflow or underflow can move the residual)."""
    if cost.every_load_in_range:
        r = math.hypot(*np.asarray(w, dtype=float).reshape(6).tolist())  # |w| without a BLAS call (~10 us cold)
        if _load_passes(cost, r * r):  # (r * r: inf, not OverflowError, above ~1.3e154)
            return None
    return cost.analysis.equilibrium(w)


def _load_passes(cost: ForceCost, ww: float) -> bool:
    """Whether a load with ``w.w = ww`` passes the equilibrium test without computing it: every load passes
    (:attr:`ForceCost.every_load_in_range <powergrasp.cost.ForceCost.every_load_in_range>`) and
    ``1e-280 < ww < inf`` (no overflow or underflow can move the residual; False for nan)."""
    return cost.every_load_in_range and 1e-280 < ww < math.inf


def _load_text(w) -> str:
    return f"the load {np.round(w, 6).tolist()}"


def feasible_start(cost: ForceCost, w, *, phase1: str = "auto") -> tuple[np.ndarray, ConicResult]:
    """A strictly feasible y for load w (phase 1), or :class:`InfeasibleError` naming the conflicting constraints.

    The one phase-1 policy of :func:`powergrasp.control.simulate` (start and re-plans; :func:`optimize` uses
    :func:`quick_start`, the same tests): the load must be in R(G) (:func:`check_load`), then
    ``phase1``: ``"barrier"`` (the barrier kernel, then Clarabel if the barrier cannot show s > 0),
    ``"clarabel"`` (the SOCP only: the largest smallest margin itself) or ``"auto"`` (barrier with
    the numba backend, Clarabel with the numpy backend: see :func:`use_barrier`). The start is strictly
    feasible when its smallest normalised margin exceeds :data:`STRICT_MARGIN` and every sigma < 0.
    The returned ConicResult's ``method`` says which phase 1 found it. A zero load (none given) is never
    blamed: the error then names the contacts' constraints (field ``contacts``).
    """
    check_phase1(phase1)
    w = np.asarray(w, dtype=float).reshape(6)
    check_load(cost, w)
    if use_barrier(cost, phase1):
        res = barrier_start(cost, w)
        if res is not None:
            return res.y, res
    return _conic_start(cost, w)


def _conic_start(cost: ForceCost, w: np.ndarray) -> tuple[np.ndarray, ConicResult]:
    """Phase 1 by the SOCP (Clarabel) for a load already in R(G); InfeasibleError naming the conflicting constraints."""
    grasp = cost.grasp
    res = max_min_margin(cost, w)
    loaded = bool(np.any(w))
    field = "load" if loaded else "contacts"
    if not res.ok:
        raise InfeasibleError(
            f"the feasibility problem could not be solved ({res.status})"
            + (f" for {_load_text(w)}" if loaded else ""),
            file=_source(grasp), field=field, load=w if loaded else None,
        )
    y = res.y
    P, sig = cost.state(y, w)
    if not _strict(res.s, sig, _joint_sigma(cost, P)):
        active = constraint_names(grasp, res.active)
        names = ", ".join(active[:8]) or "(none identified)"
        what = f"{_load_text(w)} cannot be resisted" if loaded else "no strictly feasible grasp forces"
        joints = any(c == TORQUE for _, c in res.active)
        whose = "of the contacts and joints" if joints else "of the contacts"
        scale = "x f_max or x tau_max" if cost.n_limited else "x f_max"
        raise InfeasibleError(
            f"{what}: the constraints {names} {whose} cannot be met together "
            f"(best smallest margin {res.s:.4g} {scale}; it must be > {STRICT_MARGIN:g})",
            file=_source(grasp),
            field=field,
            hint=("raise f_max or mu, lower f_min, or reduce the load" if loaded
                  else "raise f_max or mu, or lower f_min, of these contacts")
            + (", or raise the torque limits (torque_limits:)" if joints else ""),
            load=w if loaded else None,
            active=active,
            best_margin=float(res.s),
        )
    return y, res


def quick_start(cost: ForceCost, w, *, phase1: str = "auto") -> tuple[np.ndarray, str, str]:
    """A strictly feasible start for the minimiser, cold (nothing remembered): ``(y, start_from, phase1)``.

    For a load already checked by :func:`check_load`. ``phase1="auto"`` with the numba backend: the barrier phase 1
    stopped early (kernel ``phase1(..., early=True)``: the first point whose smallest margin exceeds
    :data:`STRICT_MARGIN` and that is near-central or no longer gains margin fast; y = 0 when the particular
    solution already is such a point: ``start_from = "particular"``). ``phase1="barrier"``: the centred barrier
    point of :func:`feasible_start` (the start :func:`powergrasp.control.simulate` uses). When the barrier cannot
    show a margin (and with ``"clarabel"``, or ``"auto"`` with numpy), the SOCP decides and raises
    :class:`InfeasibleError` naming the conflicting constraints, as :func:`feasible_start`.
    """
    if use_barrier(cost, phase1) and cost.n:
        if phase1 == "barrier":
            res = barrier_start(cost, w)
            if res is not None:
                return res.y, "phase1", "barrier"
        else:
            P0, pn0 = cost.load_terms(w)
            y, s, status, steps, _ = cost.kernels.phase1(P0, pn0, cost.K, cost.force_scale, PHASE1_KAPPA, PHASE1_MU,
                                                         PHASE1_CENTERED, PHASE1_MAX_NEWTON, STRICT_MARGIN, True)
            if status == _FOUND and s > STRICT_MARGIN:  # s: the smallest margin of y (all sigma < 0, joints too)
                return y, ("particular" if steps == 0 else "phase1"), "barrier"
    return _conic_start(cost, w)[0], "phase1", "clarabel"


def start_vector(cost: ForceCost, y0, *, field: str = "y0", file: str | None = None) -> np.ndarray:
    """A given start y0 as a contiguous (h,) array, or InputError naming ``field``."""
    y0 = np.array(y0, dtype=float).ravel()  # a writeable copy (the kernels' dispatcher is slow on read-only arrays)
    if y0.shape != (cost.h,):
        raise InputError(f"must have h = {cost.h} components, got {y0.size}", file=file, field=field)
    return y0


def check_start(cost: ForceCost, y0, w, *, field: str = "y0", file: str | None = None, when: str = "",
                hint: str = "omit y0 to let powergrasp find a strictly feasible start") -> tuple[np.ndarray, float]:
    """(y0, its smallest normalised margin) if the given start y0 is strictly feasible for load w (every
    sigma < 0), else InputError naming ``field`` and the violated constraints. The one test of a start given
    by the user (:func:`optimize`'s ``y0``, :func:`powergrasp.control.simulate`'s ``controller.y0``); ``when``
    is added to the message (`` at t = 0``). A phase-1 start must do more: :data:`STRICT_MARGIN`."""
    y0 = start_vector(cost, y0, field=field, file=file)
    P0, pn0 = cost.load_terms(w)
    P, sig = cost.kernels.state(y0, P0, pn0, cost.K)
    sig_t = _joint_sigma(cost, P)
    margin = _margin(cost, sig, sig_t)
    if margin > 0:  # every sigma < 0 (and no nan)
        return y0, margin
    if not np.all(np.isfinite(y0)):
        raise InputError("must be finite", file=file, field=field)
    bad = [(int(i), CONSTRAINTS[int(j)], float(sig[i, j])) for i, j in np.argwhere(sig >= 0)]
    if sig_t is not None:
        st = cost.joint_margins(sig_t)
        bad += [(int(cost.joints[k]), TORQUE, float(st[k])) for k in np.flatnonzero(st >= 0)]
    names = ", ".join(
        f"{constraint_names(cost.grasp, [(i, c)])[0]} (sigma = {v:.4g})" for i, c, v in bad[:8]
    )
    raise InputError(f"the given y0 is not strictly feasible{when}: {names}", file=file, field=field, hint=hint)


_EYES: dict = {}


def _eye(h: int) -> np.ndarray:
    """A cached h x h identity (the default metric Z; never written to)."""
    e = _EYES.get(h)
    if e is None:
        e = _EYES[h] = np.eye(h)
    return e


# the members the hot paths compare with, as module globals (an Enum class attribute costs ~0.4 us to look up)
_CONVERGED, _MAX_ITER, _ROUNDOFF, _NOT_FEASIBLE = Status.CONVERGED, Status.MAX_ITER, Status.ROUNDOFF, Status.NOT_FEASIBLE
_FOUND = Phase1Status.FOUND

_STATUS = {
    Status.LINE_SEARCH_FAILED: "NOT converged: line search failed at relative gradient {r:.2e}",
    Status.NO_DESCENT: "NOT converged: no descent direction (Hessian singular?)",
}


_METHODS = {"newton": Method.NEWTON, "gradient": Method.GRADIENT}


def _check_method(method: str) -> None:
    """InputError unless ``method`` is ``"newton"`` (eq. 34) or ``"gradient"`` (eq. 31)."""
    if not isinstance(method, str) or method not in _METHODS:
        raise InputError(f"unknown method {excerpt(method)}", field="method", hint="newton or gradient")


def minimize(cost: ForceCost, w, y0, *, method="newton", Z=None, tol=1e-8, max_iter=200, callback=None):
    """Minimise V(.; w) from the strictly feasible y0 (kernel ``minimize`` of the cost's backend).

    Returns ``(y, V, grad, H, iterations, converged, message, events)``.
    Each accepted step satisfies the Armijo condition, so V strictly decreases
    and every iterate stays strictly feasible. ``callback(y, V)`` is called for
    the start and every accepted iterate (after the run: the kernel records them).
    """
    _check_method(method)
    w = np.asarray(w, dtype=float)
    y0 = np.ascontiguousarray(y0, dtype=float)
    h = cost.h
    Zm = _eye(h) if Z is None else np.ascontiguousarray(Z, dtype=float)
    P0, pn0 = cost.load_terms(w)
    Y, Vs, fb, status, it, g, H, slope = cost.kernels.minimize(
        y0, P0, pn0, cost.K, cost.F, float(tol), int(max_iter), _METHODS[method], Zm, ROUNDOFF)
    if status == _NOT_FEASIBLE:
        raise InputError("the start is not strictly feasible", field="y0")
    if callback is not None:
        for k in range(len(Vs)):
            callback(Y[k].copy(), float(Vs[k]))
    return _report(cost, Y, Vs, fb, status, it, g, H, slope, tol, max_iter)


def _report(cost, Y, Vs, fb, status, it, g, H, slope, tol, max_iter):
    """minimize()'s return tuple from the kernel's outputs: the honest message of how the run ended."""
    y, V = Y[-1].copy(), float(Vs[-1])
    it, conv, msg, events = _outcome(cost, status, math.sqrt(np.dot(g, g)), V, slope, fb, it, tol, max_iter)
    return y, V, g, H, it, conv, msg, events


def _outcome(cost, status, gnorm: float, V: float, slope: float, fb, it, tol: float,
             max_iter: int) -> tuple[int, bool, str, tuple[str, ...]]:
    """``(iterations, converged, message, events)`` of a minimiser run (``gnorm``: the final gradient's norm)."""
    it, conv, ending, events = _outcome_parts(cost, status, gnorm, V, slope, fb, it, tol, max_iter)
    return it, conv, _message(ending), events


def _outcome_parts(cost, status, gnorm: float, V: float, slope: float, fb, it, tol: float,
                   max_iter: int) -> tuple[int, bool, str | tuple, tuple[str, ...]]:
    """:func:`_outcome` with the message not yet written: ``ending`` is the message, or the arguments of
    :func:`_ending` that write it (:func:`_message`)."""
    if cost.h == 0:
        return 0, True, _H0, ()
    return int(it), status == _CONVERGED or status == _ROUNDOFF, (status, gnorm * cost.F / V, V, slope, tol,
                                                                    max_iter), _fallbacks(fb, it)


def _message(ending: str | tuple) -> str:
    """The message of a run's ``ending`` (:func:`_outcome_parts`)."""
    return ending if isinstance(ending, str) else _ending(*ending)


_H0 = "h = 0: no internal force to optimise"


def _fallbacks(fb: np.ndarray, it: int) -> tuple[str, ...]:
    """The events of the iterations whose Hessian was not positive definite (``fb``: the kernel's flags)."""
    if not it or 1 not in fb.tobytes():  # one byte per flag: faster than fb.any() on the hot path
        return ()
    return tuple(f"iteration {k}: Hessian not positive definite, gradient step instead" for k in np.flatnonzero(fb))


def _ending(status, r: float, V: float, slope: float, tol: float, max_iter: int) -> str:
    """The message of a run that ended with ``status`` at relative gradient r (converged: CONVERGED and ROUNDOFF,
    :func:`_outcome_parts`)."""
    if status == _CONVERGED:
        return f"converged: relative gradient {r:.2e} <= {tol:g}"
    if status == _MAX_ITER:
        return f"NOT converged: {max_iter} iterations, relative gradient {r:.2e} > {tol:g}"
    if status == _ROUNDOFF:
        return (f"converged to round-off: relative gradient {r:.2e} > {tol:g}, but the step fails the line "
                f"search while the decrease it predicts ({-slope / V:.1e} V) is below what V resolves "
                f"(<= {ROUNDOFF:g} V)")
    return _STATUS[status].format(r=r)


def optimize(
    grasp: Grasp,
    analysis: Analysis | None = None,
    *,
    load=None,
    method: str = "newton",
    weights: Weights | None = None,
    y0=None,
    tol: float = 1e-8,
    max_iter: int = 200,
    Z=None,
    backend: str | None = None,
    phase1: str = "auto",
    warm: bool = False,
) -> ForceSolution:
    """Optimal grasp forces for a load (default: the grasp's own load, or none).

    Args:
        grasp: The grasp.
        analysis: Its analysis (computed when ``None``).
        load: Wrench w (6,), overrides ``grasp.load``.
        method: ``"newton"`` (eq. 34) or ``"gradient"`` (eq. 31, metric Z).
        weights: Constraint weights of V.
        y0: Strictly feasible start (h,); checked, :class:`InputError` if not
            strictly feasible. ``None``: a cold start (:func:`quick_start`), or with ``warm`` the previous optimum.
        tol: Tolerance of the relative gradient ``||grad V|| * F / V``.
        max_iter: Iteration limit.
        Z: Positive definite metric of the gradient method (h, h); identity when ``None``.
        backend: Kernel backend ``"auto"``, ``"numba"`` or ``"numpy"`` (``None``: ``POWERGRASP_BACKEND``).
        phase1: ``"barrier"`` (the centred barrier phase 1 of :func:`feasible_start`; Clarabel when it cannot
            show a margin > 0), ``"clarabel"`` (the SOCP alone) or ``"auto"`` (with the numba backend the barrier
            stopped as soon as its point is a good start, :func:`quick_start`; Clarabel with numpy).
        warm: Without ``y0``, start from the previous optimum of this grasp (same analysis, weights and backend:
            :attr:`~powergrasp.cost.ForceCost.last_y`) when it is strictly feasible for this load, else cold.
            Same optimum to the solver's tolerance, fewer iterations after a small load change;
            ``start_from`` says which start was used.

    Raises:
        InfeasibleError: No strictly feasible y exists for this load.
    """
    cost, w = _resolve(grasp, analysis, load, weights, backend)
    if method != "newton":
        _check_method(method)
    if phase1 != "auto":
        check_phase1(phase1)
    Zm = _eye(cost.h) if Z is None else np.ascontiguousarray(Z, dtype=float)
    args = (w, cost.S, cost.F, float(tol), int(max_iter), _METHODS[method], Zm, ROUNDOFF)
    # one kernel call: the load terms, check the start, minimise, evaluate forces, margins and torques
    out = None
    how = ""
    if y0 is not None:
        start, origin = start_vector(cost, y0), "y0"
    else:
        previous = cost.last_y if warm else None
        if previous is None:
            check_load(cost, w)
        else:
            start, origin = previous, "previous"
            out = cost.kernels.solve_from(start, *args)
            if not _load_passes(cost, out[12]):  # the kernel's w.w: the test of check_load without its Python
                check_load(cost, w)  # raises for a load no contact force resists (what the kernel found is not used)
            if out[4] == _NOT_FEASIBLE:  # the previous optimum is not strictly feasible for this load
                out = None
        if out is None:
            start, origin, how = quick_start(cost, w, phase1=phase1)
    if out is None:
        out = cost.kernels.solve_from(start, *args)
    start_margin, y, V, fb, status, it, gnorm, H, slope, forces, margins, torques, _ = out  # views of one buffer
    if status == _NOT_FEASIBLE:
        check_start(cost, start, w)  # raises, naming the violated constraints
        raise InputError("the start is not strictly feasible", field="y0")  # pragma: no cover (nan margins)
    it, conv, ending, events = _outcome_parts(cost, status, gnorm, V, slope, fb, it, tol, max_iter)
    if not cost.analysis.E_agrees:
        events = events + (
            f"warning: the analysis' two constructions of E disagree (h = {cost.h}, "
            f"E_check has {cost.analysis.E_check.shape[1]} columns); the optimum is over R(E)",
        )
    cost.last_y = y.copy()  # the warm start of the next optimize(..., warm=True) of this grasp
    fields = {
        "feasible": True,
        "converged": conv,
        "iterations": it,
        "grad_norm": gnorm,
        "V": V,
        "y": y,
        "forces": forces,
        "torques": torques,
        "margins": margins,
        "hessian": H,
        _LAZY_MESSAGE: ending,  # ForceSolution.message from it, when first read
        "load": w,
        "method": method,
        "start": start,  # private to this solution: y0 copied by start_vector, the replaced last_y, a phase-1 point
        "start_margin": start_margin,
        "events": events,
        "phase1": how,
        "start_from": origin,
        "joint_margins": cost.joint_margins(_joint_sigma(cost, forces)) if cost.n_limited else _NO_JOINTS,
        "limited_joints": cost.limited_joints,
        "torsion": None,
    }
    if cost.b != 3:  # soft contacts: the kernel's blocks carry the scaled torsional moments
        fields["forces"], fields["torsion"] = cost.split(forces)
    return _solution(fields)


_NO_JOINTS = np.zeros(0)
_NO_JOINTS.setflags(write=False)
_LAZY_MESSAGE = "_ending"
"""The key of a :class:`ForceSolution`'s unwritten message (:func:`_outcome_parts`'s ``ending``) in its ``__dict__``."""


def _solution(fields: dict) -> ForceSolution:
    """A :class:`ForceSolution` of every field by name (:func:`~powergrasp.records.frozen_record`)."""
    return frozen_record(ForceSolution, fields)


def robustness(grasp: Grasp, direction, analysis: Analysis | None = None, *, base=None,
               backend: str | None = None, start: ForceSolution | None = None) -> Robustness:
    """Largest multiple s of the load direction d still resistible, on top of ``base`` (conic solver:
    :func:`powergrasp.conic.max_load_multiple`; ``backend``: the kernels', which decide the method: the barrier
    kernel with numba, Clarabel with numpy).

    ``start``: an optimum of this grasp (:func:`optimize`), for a load on the ray ``base + s0 d`` (s0 >= 0: e.g.
    d the optimised load itself, no base): the barrier starts from it instead of its own phase 1, and finds the same
    s_max to its tolerance (:data:`powergrasp.conic.LOAD_RTOL`). Another load's optimum is not used."""
    return robustness_many(grasp, np.asarray(direction, dtype=float).reshape(1, 6), analysis, base=base,
                           backend=backend, start=start)[0]


def _on_ray(load: np.ndarray, base: np.ndarray, d: np.ndarray) -> float | None:
    """s0 >= 0 with ``load = base + s0 d`` (to round-off), or None."""
    r = load - base
    dd = float(d @ d)
    s0 = float(d @ r) / dd if dd > 0 else -1.0
    if not s0 >= 0 or float(np.abs(r - s0 * d).max()) > 1e-12 * max(float(np.abs(r).max()), float(np.abs(d).max())):
        return None
    return s0


def _is_optimum_of(cost: ForceCost, sol: ForceSolution) -> bool:
    """The solution's y gives its forces with this cost's E and load terms (the same grasp and analysis)."""
    y = np.asarray(sol.y, dtype=float)
    if y.shape != (cost.h,):
        return False
    forces = cost.split(cost.forces(y, sol.load).reshape(cost.n, cost.b))[0]
    scale = float(np.max(np.abs(cost.f_max), initial=1.0)) if np.all(np.isfinite(cost.f_max)) else 1.0
    return bool(np.abs(forces - np.asarray(sol.forces, dtype=float)).max(initial=0.0) <= 1e-9 * scale)


def robustness_many(grasp: Grasp, directions, analysis: Analysis | None = None, *, base=None,
                    backend: str | None = None, start: ForceSolution | None = None) -> list[Robustness]:
    """:func:`robustness` for each row of ``directions`` (k, 6) on one base (one strictly feasible start shared by
    all: :func:`powergrasp.conic.max_load_multiples`; ``start`` as in :func:`robustness`, used when its load lies on
    every direction's ray)."""
    cost, _ = _resolve(grasp, analysis, None, None, backend)
    D = np.asarray(directions, dtype=float).reshape(-1, 6)
    b = np.zeros(6) if base is None else np.asarray(base, dtype=float).reshape(6)
    if not np.all(np.any(D, axis=1)):
        raise InputError("the load direction is zero", field="--max-load")
    from_opt = None
    if start is not None and start.feasible and len(D) and _is_optimum_of(cost, start):
        ray = {_on_ray(np.asarray(start.load, dtype=float), b, d) for d in D}
        s0 = ray.pop() if len(ray) == 1 else None
        if s0 is not None:
            from_opt = (start.y, s0)
    eq_b = _equilibrium(cost, b)
    out: list[Robustness | None] = [None] * len(D)
    todo = []
    for k, d in enumerate(D):
        eq_d = _equilibrium(cost, d)
        if eq_d is not None and not eq_d.ok:
            out[k] = Robustness(d, b, 0.0, (), f"the direction has a part no contact force can resist (not in R(G): "
                                f"{eq_d.describe()})")
        elif eq_b is not None and not eq_b.ok:
            out[k] = Robustness(d, b, float("nan"), (), f"the base load itself cannot be resisted (not in R(G): "
                                f"{eq_b.describe()})")
        else:
            todo.append(k)
    for k, res in zip(todo, max_load_multiples(cost, D[todo], b, start=from_opt) if todo else ()):
        if not res.ok:
            out[k] = Robustness(D[k], b, float("nan"), (), f"no s makes the load resistible ({res.status})")
            continue
        lim = constraint_pairs(grasp, res.active)
        out[k] = Robustness(D[k], b, float(res.s), lim, "limited by " + ", ".join(f"{a}.{c}" for a, c in lim[:8]))
    return [r for r in out if r is not None]
