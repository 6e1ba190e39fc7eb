"""The kernel contract: what every backend of the hot paths provides, and the names it shares.

Two backends implement it, with the same algorithms and the same numbers to round-off:
:mod:`powergrasp.kernels._numba` (compiled loops) and :mod:`powergrasp.kernels._numpy` (vectorised
over the contacts). :func:`powergrasp.backend.kernels` is the one registry that returns one of them;
the tests run the same cases over both (``tests/test_kernels_contract.py``).

Shapes: n contacts, h = dim y. Every kernel takes the per-grasp arrays as one :class:`Packed` record
``K`` (built once per grasp by :class:`powergrasp.cost.ForceCost` with the backend's :func:`pack`) and
the load as ``P0`` (n, 3), ``pn0`` (n,): the particular solution ``-G_K^R w`` and its normal components
(:func:`particular`). Units: forces [force], V [1/force^2].

The three constraints of contact i at the contact force p_i (columns of every sigma array, in the
order of :data:`powergrasp.cost.CONSTRAINTS`): ``||p_i|| - f_max,i`` (maximum force),
``f_min,i - p_i.n_i`` (minimum normal force), ``alpha_i ||p_i|| - p_i.n_i`` (friction), and
``V = sum_ij w_j / (2 sigma_ij^2)`` where every sigma < 0 (``inf`` elsewhere).

Joint torque limits (``|tau_k| <= tau_max,k``, tau = D^T t) add two one-sided constraints per limited joint k, in
force units like the contacts' (the rows ``TD`` of :class:`Packed` are ``(F / tau_max,k) D_k^T``, F the force scale,
``t_lim = F``): ``sigma_k^+ = TD_k t - t_lim,k`` and ``sigma_k^- = -TD_k t - t_lim,k`` (columns of every joint sigma
array, :func:`joint_state`), normalised margin ``-sigma / t_lim,k`` = ``1 - |tau_k| / tau_max,k``, and the term
``w_torque (1/(2 (sigma_k^+)^2) + 1/(2 (sigma_k^-)^2))`` of V. Every kernel that evaluates V, its derivatives, a
margin or phase 1 includes them; with no limited joint (l = 0) the arrays are empty and the kernels do no extra work.
In the kernels of a point y, ``TD_k t = TD_k t_hat + TE_k y`` (``TE = TD E``; ``TD_k t_hat`` once per call); from
given forces (:func:`forces_state`, :func:`joint_state`) ``TD_k t``.

A new kernel (a constraint kind, a contact model) is a change here (the name in :data:`KERNELS`, its
signature in :class:`Kernels`), one function per backend and one case in the contract test.

The numeric constants of the algorithms are defined here once and read by both backends. The compiled
backend freezes them at compilation and numba's on-disk cache only watches its own source file: after
changing a constant here, touch ``_numba.py`` (or empty ``NUMBA_CACHE_DIR``).
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple, Protocol

import numpy as np

__all__ = [
    "Packed", "pack_arrays", "no_joints", "NO_FRICTION", "Method", "Status", "StepReason", "Phase1Status", "LoadStatus",
    "Kernels", "KERNELS",
    "ARMIJO", "V_ROUNDOFF", "BACKTRACK_HALVINGS", "STATIONARY", "V_TINY",
    "PHASE1_NU", "PHASE1_ARMIJO", "PHASE1_HALVINGS", "PHASE1_T_MIN", "PHASE1_S_OFFSET",
    "PHASE1_EARLY_LAM", "PHASE1_EARLY_T", "PHASE1_NU_JOINT", "PREDICT_HALVINGS",
]


class Packed(NamedTuple):
    """The per-grasp arrays every kernel reads (contiguous float64; the same fields in both backends).

    Every contact is a block of b components: its force (3, world axes) and, when some contact of the grasp is soft
    (b = 4), its torsional moment about the normal divided by its torsional friction coefficient (force units; 0
    for the other contacts). The max-force constraint reads the force, the friction constraint the whole block:
    ``alpha_i sqrt(|p_i|^2 + z_i^2) - p_i . n_i`` (the soft-finger limit surface, :mod:`powergrasp.cost`).

    Attributes:
        E3: The blocks E_i of E, (n, b, h).
        NE: ``n_i^T E_i``, (n, h).
        f_max: Maximum contact forces, (n,).
        f_min: Minimum normal forces, (n,).
        alpha: Friction coefficients ``1/sqrt(1 + mu_i^2)``, (n,); :data:`NO_FRICTION` for a contact without a
            friction constraint (a frictionless contact: its friction sigma is ``-inf``, so it adds nothing to V, to
            the barriers or to the margins).
        weights: Constraint weights w_j (4,), columns max_force, min_normal, friction, torque.
        normals: Contact normals n_i, (n, 3).
        EtE: ``E_i^T E_i`` of the force rows flattened, (n, h*h): read by the numpy backend's Hessians only; the compiled
            backend, whose loops do not need it, packs it empty (0, 0) (n h^2 floats per grasp saved).
        TD: The l torque-limited joints' rows of D^T, each scaled to force units: ``(F / tau_max,k) D_k^T``,
            (l, b n); (0, b n) without limits.
        TE: ``TD E``, (l, h): the joint torques' derivative in y (scaled).
        t_lim: The scaled limits, (l,) (``F`` each): ``sigma_k^+- = +-TD_k t - t_lim,k``.
        free: The contacts without a friction constraint (``alpha < 0``), (k,) indices (empty for point contacts):
            derived from ``alpha`` here, read by the numpy backend's vectorised barriers.
    """

    E3: np.ndarray
    NE: np.ndarray
    f_max: np.ndarray
    f_min: np.ndarray
    alpha: np.ndarray
    weights: np.ndarray
    normals: np.ndarray
    EtE: np.ndarray
    TD: np.ndarray
    TE: np.ndarray
    t_lim: np.ndarray
    free: np.ndarray


NO_FRICTION = -1.0
"""``alpha`` of a contact without a friction constraint (a frictionless contact; :class:`Packed`)."""


def no_joints(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``(TD (0, 3n), t_lim (0,))``: no torque-limited joint (pack_arrays reshapes TD to (0, b n))."""
    return np.zeros((0, 3 * n)), np.zeros(0)


def pack_arrays(E3, NE, f_max, f_min, alpha, weights, normals, TD=None, t_lim=None, *, gram: bool) -> Packed:
    """A :class:`Packed` of contiguous float64 arrays; ``gram``: build ``EtE`` (else empty).

    ``weights``: (3,) (the torque weight is then 1) or (4,). ``TD`` (l, 3n) and ``t_lim`` (l,): the scaled torque
    rows and limits (``None``: no limited joint); ``TE = TD E`` is built here.
    """
    c = np.ascontiguousarray
    E3 = c(E3, dtype=float)
    n, b, h = E3.shape
    F3 = E3 if b == 3 else E3[:, :3]
    EtE = np.einsum("nih,nik->nhk", F3, F3).reshape(n, h * h) if gram else np.empty((0, 0))
    wv = np.asarray(weights, dtype=float).ravel()
    if wv.shape == (3,):
        wv = np.append(wv, 1.0)
    if wv.shape != (4,):
        raise ValueError(f"weights must have 3 or 4 entries, got shape {np.shape(weights)}")
    if TD is None:
        TD, t_lim = no_joints(n)
    TD = c(np.asarray(TD, dtype=float).reshape(-1, b * n))
    t_lim = c(np.asarray(t_lim, dtype=float).ravel())
    if t_lim.shape != (TD.shape[0],):
        raise ValueError(f"t_lim must have one entry per row of TD ({TD.shape[0]}), got shape {t_lim.shape}")
    TE = c(TD @ E3.reshape(b * n, h)) if TD.shape[0] else np.zeros((0, h))
    alpha = c(alpha, dtype=float)
    return Packed(E3, c(NE, dtype=float), c(f_max, dtype=float), c(f_min, dtype=float), alpha,
                  c(wv), c(normals, dtype=float), EtE, TD, TE, t_lim, np.flatnonzero(alpha < 0))


class Method(IntEnum):
    """Descent direction of :func:`minimize` and :func:`controller_step`."""

    NEWTON = 0
    """``-H^-1 g`` (eq. 34); a gradient step when H is not positive definite."""
    GRADIENT = 1
    """``-Z g`` in the metric Z (eq. 31)."""


class Status(IntEnum):
    """How :func:`minimize` (and :func:`solve_from`) ended."""

    CONVERGED = 0
    """The relative gradient ``||g|| F / V <= tol``."""
    MAX_ITER = 1
    """The iteration limit was reached."""
    LINE_SEARCH_FAILED = 2
    """No backtracked step passed the Armijo test."""
    ROUNDOFF = 3
    """The line search failed where the predicted decrease ``-alpha0 g.d <= roundoff V``: converged to round-off."""
    NO_DESCENT = 4
    """The direction is not a descent direction (``g.d >= 0``)."""
    NOT_FEASIBLE = 5
    """The start is not strictly feasible (nothing was minimised)."""


class StepReason(IntEnum):
    """Why :func:`controller_step` took less than the full step (or none)."""

    ACCEPTED = 0
    """The full step (or, with ``frac < 1``, a reduced step) was taken."""
    AT_REST = 1
    """The predicted decrease is below what V resolves: y kept."""
    LEAVES_FEASIBLE = 2
    """The full step would leave the strictly feasible set (then halved)."""
    V_GROWS = 3
    """The full step would make V grow (then halved)."""
    NOT_MOVED = 4
    """Not moved: V infinite at y, h = 0, or stationary to round-off."""


class Phase1Status(IntEnum):
    """How the barrier :func:`phase1` ended."""

    FOUND = 0
    """s > 0 and its duality bound shows ``s >= s* / (1 + kappa)``."""
    NO_MARGIN = 1
    """``s + bound <= s_floor``: no margin above s_floor exists."""
    STEP_LIMIT = 2
    """The Newton step limit was reached."""
    NUMERICAL = 3
    """Numerical failure (Hessian not positive definite, or no decrease)."""


class LoadStatus(IntEnum):
    """How the barrier :func:`max_load` ended."""

    FOUND = 0
    """Its duality bound shows ``s* - s <= rel_tol * s``; s itself is attained (a strictly feasible point)."""
    NOT_FEASIBLE = 1
    """The start (y0, s = 0) is not strictly feasible (nothing was solved)."""
    UNBOUNDED = 2
    """s passed ``s_cap`` at a strictly feasible point: no bound on the load multiple was found below it."""
    STEP_LIMIT = 3
    """The Newton step limit was reached (s is attained; ``bound`` is that of the last centred point)."""
    NUMERICAL = 4
    """Numerical failure (Hessian not positive definite, or no decrease); s and ``bound`` as for STEP_LIMIT."""


ARMIJO = 1e-4
"""Sufficient-decrease factor of the line search of :func:`minimize`."""
V_ROUNDOFF = 4e-15
"""Relative round-off of an evaluation of V (about 18 ulp): a step may not make V grow beyond ``V (1 + V_ROUNDOFF)``."""
BACKTRACK_HALVINGS = 30
"""Step fractions tried by :func:`minimize` after a rejected full step: ``0.5, 0.25, ..., 0.5**30``."""
STATIONARY = 1e-12
""":func:`controller_step`: y is stationary when ``||g|| F <= STATIONARY V``, at rest when ``|g.step| <= STATIONARY V``."""
V_TINY = 1e-300
"""Floor of V in the scale ``F^2 / V`` of the gradient step that replaces a failed Newton step."""
PHASE1_NU = 5.0
"""Barrier parameter of phase 1 per contact (nu = 5 n: two second-order cones and one half-line)."""
PHASE1_ARMIJO = 0.01
"""Sufficient-decrease factor of the damped Newton steps of phase 1."""
PHASE1_HALVINGS = 40
"""Step halvings tried by a phase-1 Newton step before it counts as a numerical failure."""
PHASE1_T_MIN = 1e-8
"""Floor of the initial barrier weight t of phase 1."""
PREDICT_HALVINGS = 40
"""Fractions of the tangent step tried by the predictor of :func:`max_load` (from the last accepted one, halved)."""
PHASE1_NU_JOINT = 2.0
"""Barrier parameter of phase 1 per torque-limited joint (two half-lines: ``+-tau_k <= tau_max,k``)."""
PHASE1_S_OFFSET = 1.0
"""Phase 1 starts at y = 0 with s this far below the smallest normalised margin there."""
PHASE1_EARLY_LAM = 2.0
"""Early-stopping phase 1 (``early``): stop at a point whose smallest margin m > s_floor once its Newton decrement is
at most this, or once m no longer doubles per Newton step (a start for the minimiser, not a centred point)."""
PHASE1_EARLY_T = 8.0
"""Early-stopping phase 1: the initial barrier weight t is this multiple of the usual one (it need not centre first);
y = 0 (the particular solution) is tested with the usual t."""


class Kernels(Protocol):
    """The interface of a backend module (``BACKEND`` is its name, ``"numba"`` or ``"numpy"``).

    Every function below exists in both backends with this signature and meaning.
    """

    BACKEND: str

    def pack(self, E3, NE, f_max, f_min, alpha, weights, normals, TD=None, t_lim=None) -> Packed:
        """The per-grasp record (``EtE`` built only where the backend reads it; ``TD``, ``t_lim``: the torque
        limits, see :class:`Packed`)."""

    def particular(self, w, G3, normals) -> tuple[np.ndarray, np.ndarray]:
        """``(P0 (n, b), pn0 (n,))``: ``-G_K^R w`` per contact block (:class:`Packed`) and its normal parts; G3 is
        G_K^R as (n, b, 6)."""

    def value(self, y, P0, pn0, K: Packed) -> float:
        """V(y) [1/force^2]; inf unless every sigma < 0."""

    def values(self, Y, P0, pn0, K: Packed) -> np.ndarray:
        """V at the rows of Y (k, h) -> (k,) (inf where infeasible)."""

    def derivatives(self, y, P0, pn0, K: Packed) -> tuple[float, np.ndarray, np.ndarray]:
        """``(V, grad (h,), hess (h, h))`` (eqs. 25-28); ``(inf, nan, nan)`` outside the strictly feasible set."""

    def state(self, y, P0, pn0, K: Packed) -> tuple[np.ndarray, np.ndarray]:
        """``(P (n, b), sigma (n, 3))``: the contact blocks at y and their constraint values."""

    def forces_state(self, P, K: Packed) -> tuple[np.ndarray, np.ndarray]:
        """``(sigma (k, n, 3), V (k,))`` of k sets of contact blocks P (k, n, b) (V inf where some sigma >= 0, the
        joints' included)."""

    def joint_state(self, P, K: Packed) -> np.ndarray:
        """``sigma (k, l, 2)`` of the torque-limited joints under k sets of contact blocks P (k, n, b): columns
        ``TD_k t - t_lim,k`` (upper) and ``-TD_k t - t_lim,k`` (lower)."""

    def min_margin(self, sig, Fs, sig_t=None, t_lim=None) -> float:
        """Smallest normalised margin ``min_ij -sigma_ij / Fs_i`` (inf for n = 0; nan propagates); with the
        joints' ``sig_t`` (l, 2) and ``t_lim`` (l,) also ``min_k -sig_t,k / t_lim,k``."""

    def min_eig(self, H) -> float:
        """Smallest eigenvalue of the symmetric part of H (inf for h = 0, nan if H is not finite)."""

    def minimize(self, y0, P0, pn0, K: Packed, F, tol, max_iter, method, Z, roundoff) -> tuple:
        """Minimise V from the strictly feasible y0 (:class:`Method`); damped Newton or metric gradient.

        Returns ``(Y (k+1, h) iterates, Vs (k+1,), hess_fallback (k,) bool, status (:class:`Status`), k, g, H,
        slope)``.
        """

    def solve_data(self, G3, DT, K: Packed, Fs) -> tuple:
        """What :func:`solve_from` reads of a grasp, prepared once (backend-specific; a snapshot of the arrays): G3 =
        G_K^R as (n, b, 6), DT = D^T (m, b n) in the blocks' components, C-contiguous, K, and Fs (n,) the force
        scales of the margins."""

    def solve_from(self, y0, w, S, F, tol, max_iter, method, Z, roundoff) -> tuple:
        """The load terms of w (:func:`particular`), then check y0, :func:`minimize` from it and evaluate the
        result, in one call; S is :func:`solve_data`'s.

        Returns ``(m0, y, V, hess_fallback, status, k, gnorm, H, slope, P, sigma, torques, ww)``: m0 the smallest
        normalised margin of y0, the joints' included (when not > 0: status NOT_FEASIBLE, P, sigma and the torques
        those of y0, y, V and gnorm nan); then of the :func:`minimize` run the last iterate y (h,), its V, ``||g||``
        and H (h, h), its status and k, and the contact blocks P (n, b), sigma (n, 3) and the joint torques
        ``DT P`` (m,) at y (DT = D^T, (m, b n), C-contiguous); ww = w.w (the load's size, for the caller's test of
        it, :func:`powergrasp.optimize.check_load`).
        """

    def controller_step(self, y, P0, pn0, K: Packed, F, method, Z, step_scale, max_reductions,
                        v_roundoff) -> tuple:
        """One discrete controller step (eqs. 31, 34). Returns ``(y_new, V, frac, reason (:class:`StepReason`),
        hess_fallback)``."""

    def phase1(self, P0, pn0, K: Packed, Fs, kappa, mu, lam_center, max_newton, s_floor, early=False) -> tuple:
        """Barrier phase 1 on (y, s) (s: the smallest normalised margin, the joints' included).

        Returns ``(y, s, status (:class:`Phase1Status`), newton_steps, bound)``.

        With ``early`` it starts with t :data:`PHASE1_EARLY_T` times larger and also stops (FOUND, ``bound = inf``) at
        the first point whose smallest normalised margin m > s_floor passes the test of :data:`PHASE1_EARLY_LAM`,
        and returns ``s = m`` there (a good start for the minimiser at a fraction of the Newton steps; no bound on
        s_max)."""

    def max_load(self, y0, P0, pn0, L, K: Packed, rel_tol, mu, lam_center, max_newton, s_cap) -> tuple:
        """Barrier method for the largest load multiple: maximise s over x = (y, s) such that the contact forces
        ``p_i = P0_i + E_i y + s L_i`` lie in every contact's cones (``||p_i|| <= f_max,i``, ``p_i.n_i >= f_min,i``,
        ``alpha_i ||p_i|| <= p_i.n_i``) and every limited joint's ``|TD_k t| <= t_lim,k`` (no margins), from the
        strictly feasible start (y0, 0). ``L`` (n, b): the particular blocks of the load direction (b = 4: the
        friction cone reads the block, ``alpha_i ||(p_i, z_i)|| <= p_i.n_i``).

        Returns ``(y, s, status (:class:`LoadStatus`), newton_steps, bound, multipliers (n, 3), joint_multipliers
        (l,))``: s is attained at y (strictly feasible) and ``s* <= s + bound`` (the duality bound of the last
        centred point: ``(nu + (lambda + sqrt(nu)) lambda / (1 - lambda)) / t``, nu = PHASE1_NU n + PHASE1_NU_JOINT
        l); the multipliers are the barrier's dual estimates there (first components of the cone duals, columns
        of :data:`powergrasp.cost.CONSTRAINTS`: ``2 f_max / (t D_1)``, ``1 / (t (p.n - f_min))``,
        ``2 p.n / (t D_3)``; a joint's the sum of its two half-lines' ``1 / (t slack)``)."""

    def reduced_analysis(self, G, P, origin, kd, D, w, tol, consts) -> tuple | None:
        """The reduced route of :func:`powergrasp.analysis.analyze` in its common case, in one call, or None: the
        backend declines and the route's own numpy form (:func:`powergrasp.analysis._fast_parts`, the reference)
        answers. The numpy backend always declines; the compiled one answers a point-contact grasp with diagonal
        stiffness ``kd`` (3n,) whose rank G is 6 with its gap, whose rank Q and agreement of E' with E the
        certificates show, and whose columns of E are separate orientation clusters (every grasp of the shared
        dataset but a few), and declines the rest. G (6, 3n), P (n, 3) the contact points, D (3n, m), w (6,) the
        load (zeros for none); ``consts``: the route's constants ``(G gap, Q guard, orientation cluster,
        orientation row, coordinate precision, Gram guard)`` (read from powergrasp.analysis and
        powergrasp.linalg, where they are defined).

        Returns ``(rank G, its gap, q, singular values of Gc, Vr (6, 3n), G_K^R (3n, 6), T (6, 6), Dn, sD, Gn, sgn0,
        W (3n, m), Mx (6, m), the E decision's singular values, h, its gap, E (3n, h, oriented), centroid, L,
        t_hat, tau_hat, the equilibrium map (12, 6), the load's residual, the equilibrium tolerance, whether every
        load passes the equilibrium test)``, each as :func:`powergrasp.analysis._fast_parts`,
        :func:`powergrasp.analysis.analyze` and :meth:`powergrasp.analysis.Analysis.every_load_in_range` give them
        (to round-off).
        """


KERNELS = ("pack", "particular", "value", "values", "derivatives", "state", "forces_state", "joint_state", "min_margin",
           "min_eig", "minimize", "solve_data", "solve_from", "controller_step", "phase1", "max_load",
           "reduced_analysis")
"""The public kernels of every backend (with ``BACKEND``, a backend module's ``__all__``)."""
