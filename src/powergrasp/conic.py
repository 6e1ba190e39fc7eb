"""Second-order-cone programs on the grasp forces, solved with Clarabel.

The three constraints of a contact are cones in the contact force p_i:
max force ``||p_i|| <= f_max,i`` and friction ``alpha_i ||p_i|| <= p_i^T n_i``
are second-order cones, the minimum normal force ``p_i^T n_i >= f_min,i`` is
linear. With ``p = P0 + E y + s L`` (affine in the unknowns ``x = (y, s)``)
two problems are SOCPs:

* :func:`max_min_margin` (phase 1 of the optimiser): maximise ``s`` such that
  ``sigma_ij(y) + s * f_scale_i <= 0``: the largest smallest margin,
  normalised by each contact's f_max. ``s > 0`` iff a strictly feasible y
  exists; the dual multipliers name the constraints that limit it.
* :func:`max_load_multiple`: the largest ``s`` such that the load
  ``w0 + s d`` is resisted by some y (every ``sigma <= 0``): with the compiled backend by the barrier kernel
  (:meth:`~powergrasp.kernels.Kernels.max_load`; s is attained at a strictly feasible y and its duality bound
  certifies ``s* - s <= 1e-8 s``), by Clarabel otherwise and wherever the barrier cannot certify s.

A torque-limited joint k (:attr:`~powergrasp.cost.ForceCost.TD`, the scaled rows of D^T) adds two linear rows,
``+-TD_k t <= t_lim,k (1 - s)`` in phase 1 (its normalised margin, as the contacts') and ``+-TD_k t <= t_lim,k``
for the load multiple; without limits the programs are those of the contacts alone.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field

import numpy as np

from .cost import CONSTRAINTS, TORQUE, ForceCost

__all__ = ["ConicResult", "max_min_margin", "max_load_multiple", "max_load_multiples"]


@dataclass(frozen=True)
class ConicResult:
    """Result of one SOCP.

    Attributes:
        ok: The solver reported an (almost) optimal solution.
        status: Clarabel's status text.
        s: Optimal value of ``s`` (normalised margin, or load multiple).
        y: Optimal y (h,).
        multipliers: Dual multiplier of every constraint, (n, 3), columns
            :data:`~powergrasp.cost.CONSTRAINTS` (first component of the
            cone duals); the constraints with a large multiplier are those
            that limit ``s``.
        active: ``(contact index, constraint name)`` of the limiting
            constraints, strongest first; a torque-limited joint is ``(its column of D,``
            :data:`~powergrasp.cost.TORQUE` ``)`` (names: :func:`powergrasp.optimize.describe_constraints`).
        s_upper: Upper bound on the optimal s (equal to s for Clarabel; for the
            barrier phase 1 of :func:`powergrasp.optimize.feasible_start`, its duality bound).
        method: ``"clarabel"`` or ``"barrier"``.
    """

    ok: bool
    status: str
    s: float
    y: np.ndarray
    multipliers: np.ndarray
    active: tuple[tuple[int, str], ...]
    s_upper: float = float("nan")
    method: str = "clarabel"
    joint_multipliers: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Dual multiplier of each torque-limited joint (l,) (the sum of its two rows' multipliers)."""


def _matrix(cost: ForceCost, L: np.ndarray, S: np.ndarray, s_bounds, St: np.ndarray):
    """(A (sparse), cones) of the SOCP; rows: n min-normal, then per contact 4 max-force and 4 friction rows, then
    the l torque-limited joints' upper rows and their l lower rows (``+-TD t + St s <= t_lim``)."""
    import clarabel
    import scipy.sparse as sp

    n, h, b = cost.n, cost.h, cost.b
    nv = h + 1
    R = 5 + b  # rows per contact: the max-force cone (4), the friction cone (1 + b: the block, torsion included)
    En, Nn, a = cost.En, cost.normals, cost.alpha
    nL = np.einsum("ni,ni->n", Nn, L[:, :3])
    A_lin = np.zeros((n, nv))
    A_lin[:, :h] = -cost.NE
    A_lin[:, h] = -nL + S[:, 1]
    B = np.zeros((n, R, nv))
    B[:, 0, h] = S[:, 0]  # max force: (f_max - S s, p_i)
    B[:, 1:4, :h] = -En[:, :3]
    B[:, 1:4, h] = -L[:, :3]
    B[:, 4, :h] = -cost.NE  # friction: (n.p - S s, alpha p_i) (p_i: the block)
    B[:, 4, h] = -nL + S[:, 2]
    B[:, 5:, :h] = -a[:, None, None] * En
    B[:, 5:, h] = -a[:, None] * L
    B[cost.K.free, 4:] = 0.0  # a frictionless contact: its friction cone is (1, 0, ...) (see _solve), always met
    rows = [A_lin, B.reshape(R * n, nv)]
    cones = [clarabel.NonnegativeConeT(n)] + [clarabel.SecondOrderConeT(4), clarabel.SecondOrderConeT(1 + b)] * n
    if cost.n_limited:
        TL = cost.TD @ L.ravel()
        At = np.zeros((2 * cost.n_limited, nv))
        At[: cost.n_limited, :h] = cost.K.TE
        At[: cost.n_limited, h] = TL + St
        At[cost.n_limited:, :h] = -cost.K.TE
        At[cost.n_limited:, h] = -TL + St
        rows.append(At)
        cones.append(clarabel.NonnegativeConeT(2 * cost.n_limited))
    if s_bounds is not None:  # lo <= s <= hi
        Ab = np.zeros((2, nv))
        Ab[0, h] = 1.0
        Ab[1, h] = -1.0
        rows.append(Ab)
        cones.append(clarabel.NonnegativeConeT(2))
    return sp.csc_matrix(np.vstack(rows)), cones


_MATRICES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
"""Per cost (dropped with it): cache key -> (A, cones) of :func:`_solve` (they do not depend on the load)."""


def _solve(cost: ForceCost, P0: np.ndarray, L: np.ndarray, S: np.ndarray, *, s_bounds=None,
           cache_key=None, St=None) -> ConicResult:
    """maximise s s.t. the cones of every contact with p = P0 + E y + s L and margins s*S (n, 3), and the
    torque-limited joints' rows with margins s*St (l,) (default 0).

    With ``cache_key`` the constraint matrix and cones (which do not depend on P0) are kept for the
    cost (in :data:`_MATRICES`) and only the right-hand side is rebuilt.
    """
    import clarabel
    import scipy.sparse as sp

    n, h = cost.n, cost.h
    nv = h + 1
    cache = _MATRICES.setdefault(cost, {})
    if cache_key is not None and cache_key in cache:
        A, cones = cache[cache_key]
    else:
        A, cones = _matrix(cost, L, S, s_bounds, np.zeros(cost.n_limited) if St is None else St)
        if cache_key is not None:
            cache[cache_key] = (A, cones)
    b_ = cost.b
    R = 5 + b_
    nP0 = np.einsum("ni,ni->n", cost.normals, P0[:, :3])
    Bb = np.empty((n, R))
    Bb[:, 0] = cost.f_max
    Bb[:, 1:4] = P0[:, :3]
    Bb[:, 4] = nP0
    Bb[:, 5:] = cost.alpha[:, None] * P0
    free = cost.K.free
    Bb[free, 4], Bb[free, 5:] = 1.0, 0.0  # (a frictionless contact's friction cone, always met: see _matrix)
    parts = [nP0 - cost.f_min, Bb.ravel()]
    if cost.n_limited:
        T0 = cost.TD @ P0.ravel()
        parts += [cost.t_lim - T0, cost.t_lim + T0]
    if s_bounds is not None:
        parts.append(np.array([s_bounds[1], -s_bounds[0]]))
    b = np.concatenate(parts)
    q = np.zeros(nv)
    q[h] = -1.0
    Pm = sp.csc_matrix((nv, nv))
    st = clarabel.DefaultSettings()
    st.verbose = False
    st.tol_gap_abs = 1e-10
    st.tol_gap_rel = 1e-10
    st.tol_feas = 1e-10
    solver = clarabel.DefaultSolver(Pm, q, A, b, cones, st)
    sol = solver.solve()
    status = str(sol.status)
    ok = status.endswith("Solved") or status.endswith("AlmostSolved")
    x = np.asarray(sol.x, dtype=float)
    z = np.asarray(sol.z, dtype=float)
    mult = np.zeros((n, 3))
    mult[:, 1] = z[:n]
    zc = z[n:n + R * n].reshape(n, R)
    mult[:, 0] = zc[:, 0]
    mult[:, 2] = zc[:, 4]
    mult[free, 2] = 0.0
    zt = z[(R + 1) * n:(R + 1) * n + 2 * cost.n_limited]
    jmult = zt[: cost.n_limited] + zt[cost.n_limited:]
    active = _active(cost, mult, jmult) if ok else ()
    s_opt = float(x[h]) if ok else float("nan")
    return ConicResult(ok, status, s_opt, x[:h].copy(), mult, active, s_upper=s_opt, joint_multipliers=jmult)


ACTIVE_RATIO = 1e-6
"""A constraint limits s when its dual multiplier exceeds this fraction of the largest one."""


def _active(cost: ForceCost, mult: np.ndarray, jmult: np.ndarray) -> tuple[tuple[int, str], ...]:
    """The limiting constraints from the dual multipliers (n, 3) and the joints' (l,), strongest first."""
    return _active_many(cost, mult[None], jmult[None])[0]


def _active_many(cost: ForceCost, mults: np.ndarray, jmults: np.ndarray) -> list[tuple[tuple[int, str], ...]]:
    """:func:`_active` of each of k sets of multipliers, (k, n, 3) and (k, l): those above :data:`ACTIVE_RATIO` of
    their set's largest, by decreasing multiplier (ties in the order contacts by constraint, then joints)."""
    M = np.concatenate([mults.reshape(len(mults), -1), jmults.reshape(len(mults), -1)], axis=1)
    top = np.max(M, axis=1, initial=0.0)
    keep = (M > (ACTIVE_RATIO * top)[:, None]) & (top > 0)[:, None]
    order = np.argsort(np.where(keep, -M, np.inf), axis=1, kind="stable")
    names = [(i // 3, CONSTRAINTS[i % 3]) for i in range(3 * cost.n)] + [(int(j), TORQUE) for j in cost.joints]
    return [tuple(names[i] for i in row[:c]) for row, c in zip(order.tolist(), keep.sum(axis=1).tolist())]


def max_min_margin(cost: ForceCost, w) -> ConicResult:
    """Phase 1: maximise the smallest normalised margin ``min_ij (-sigma_ij / f_scale_i)`` over y (and
    ``min_k (-sigma_k / t_lim,k)`` of the torque-limited joints).

    ``s > 0`` iff a strictly feasible y exists; then ``y`` is strictly
    feasible with every ``sigma_ij <= -s * f_scale_i`` (every joint's ``sigma_k <= -s * t_lim,k``).
    """
    P0 = cost.particular(w).copy()
    S = np.repeat(cost.force_scale[:, None], 3, axis=1)
    return _solve(cost, P0, np.zeros_like(P0), S, cache_key="max_min_margin", St=cost.t_lim)


def max_load_multiple(cost: ForceCost, direction, base=None, *, method: str = "auto") -> ConicResult:
    """Largest s such that the load ``base + s * direction`` is resisted (every ``sigma <= 0``) by some y.

    Args:
        cost: The grasp's cost (only its constraints, the joints' torque limits included, and E, G_K^R are used).
        direction: Load direction d (6,) (force; moment about the grasp origin).
        base: Load always present (6,), default zero.
        method: ``"barrier"`` (the kernel :meth:`~powergrasp.kernels.Kernels.max_load`, then Clarabel where it
            cannot certify s to :data:`LOAD_RTOL`), ``"clarabel"``, or ``"auto"`` (the barrier with the compiled
            backend, Clarabel with numpy, where Clarabel is faster).

    ``s`` is in units of ``direction``. The caller must check first that d is
    resistible in principle (:meth:`powergrasp.analysis.Analysis.equilibrium`).
    """
    return max_load_multiples(cost, np.asarray(direction, dtype=float).reshape(1, 6), base, method=method)[0]


def max_load_multiples(cost: ForceCost, directions, base=None, *, method: str = "auto",
                       start: tuple[np.ndarray, float] | None = None) -> list[ConicResult]:
    """:func:`max_load_multiple` for each row of ``directions`` (k, 6) on one base: one strictly feasible start (the
    barrier phase 1) and one set of load terms shared by all.

    ``start = (y, s0)``: a y strictly feasible for the load ``base + s0 d`` of every direction d (s0 >= 0; e.g. the
    optimum of that load): the barrier starts there, at s = s0, instead of from its own phase 1 (the same s* to the
    barrier's tolerance :data:`LOAD_RTOL`)."""
    D = np.asarray(directions, dtype=float).reshape(-1, 6)
    base = np.zeros(6) if base is None else np.asarray(base, dtype=float).reshape(6)
    if method not in ("auto", "barrier", "clarabel"):
        raise ValueError(f"method must be 'auto', 'barrier' or 'clarabel', got {method!r}")
    Ls = (-(D @ cost.G_KR.T)).reshape(len(D), cost.n, cost.b)  # the particular blocks of each direction
    out: list[ConicResult | None] = [None] * len(D)
    if method == "barrier" or (method == "auto" and cost.backend == "numba"):
        out = _barrier_loads(cost, Ls, base, D, start)
    P0 = None
    done: list[ConicResult] = []
    for k, res in enumerate(out):
        if res is None:  # Clarabel: the barrier does not apply or could not certify s
            P0 = cost.particular(base).copy() if P0 is None else P0  # (cost's cache is overwritten by other loads)
            res = _solve(cost, P0, Ls[k], np.zeros((cost.n, 3)))
        done.append(res)
    return done


LOAD_RTOL = 1e-8
"""The barrier max load stops once its duality bound shows ``s* - s <= LOAD_RTOL s``."""
LOAD_ACCEPT = 1e-6
"""A barrier run that stopped early (step limit, round-off) is kept when its bound is at most this fraction of s."""
LOAD_MU = 8.0
"""Barrier weight factor per centred point of the max load."""
LOAD_CENTERED = 0.9
"""Newton decrement of a centred point of the max load (its bound, which accounts for the decrement, needs < 1)."""
LOAD_MAX_NEWTON = 300
"""Newton step limit of the barrier max load."""
LOAD_S_CAP = 1e12
"""Multiples of the largest f_max beyond which a load multiple counts as unbounded (then Clarabel decides)."""


def _barrier_loads(cost: ForceCost, Ls: np.ndarray, base: np.ndarray, D: np.ndarray,
                   start: tuple[np.ndarray, float] | None = None) -> list[ConicResult | None]:
    """The barrier max load (kernel) per direction's particular forces ``Ls`` (k, n, 3); None where it does not apply
    or cannot certify s (then Clarabel). With ``start = (y, s0)`` (see :func:`max_load_multiples`) the kernel
    maximises s' over ``(base + s0 d) + s' d`` from (y, 0): s = s0 + s'."""
    from .kernels import LoadStatus

    out: list[ConicResult | None] = [None] * len(Ls)
    if cost.n == 0 or not np.all(np.isfinite(cost.f_max)):
        return out
    if start is None:
        from .optimize import barrier_start  # optimize imports this module

        found = barrier_start(cost, base)
        if found is None:
            return out
        y0, s0 = found.y, 0.0
        terms = [cost.load_terms(base)] * len(Ls)
    else:
        y0, s0 = np.asarray(start[0], dtype=float), float(start[1])
        terms = [tuple(a.copy() for a in cost.load_terms(base + s0 * d)) for d in D]  # (the cost keeps only the last)
    caps = LOAD_S_CAP * float(np.max(cost.f_max)) / np.maximum(np.abs(Ls).reshape(len(Ls), -1).max(axis=1), 1e-300)
    runs = [cost.kernels.max_load(y0, P0, pn0, L, cost.K, LOAD_RTOL, LOAD_MU, LOAD_CENTERED, LOAD_MAX_NEWTON,
                                  float(cap)) for L, cap, (P0, pn0) in zip(Ls, caps, terms)]
    if s0:
        runs = [(y, s0 + s, status, steps, bound, mult, jmult) for y, s, status, steps, bound, mult, jmult in runs]
    kept = [k for k, (_, s, status, _, bound, _, _) in enumerate(runs)
            if status == LoadStatus.FOUND or (status in (LoadStatus.STEP_LIMIT, LoadStatus.NUMERICAL)
                                              and bound <= LOAD_ACCEPT * s)]
    if not kept:
        return out
    limits = _active_many(cost, np.stack([runs[k][5] for k in kept]), np.stack([runs[k][6] for k in kept]))
    for k, active in zip(kept, limits):
        y, s, status, steps, bound, mult, jmult = runs[k]
        text = f"barrier: {steps} Newton steps, s* <= s + {bound:.3g} ({status.name.lower()})"
        out[k] = ConicResult(True, text, float(s), y, mult, active, s_upper=float(s + bound), method="barrier",
                             joint_multipliers=jmult)
    return out
