"""The cost V of the grasp forces (paper, Section 4, eqs. 20-28).

For each contact i the three constraints (6), (7), (8) are written
``sigma_ij = alpha_j ||p_i|| + gamma_j p_i^T n_i + delta_ij <= 0`` with
(see ``docs/paper-notes.md``)

====  =====================  ==================  ======  ==========
j     constraint             alpha               gamma   delta
====  =====================  ==================  ======  ==========
0     maximum force (6)      1                   0       -f_max,i
1     minimum normal (7)     0                   -1      f_min,i
2     friction (8)           1/sqrt(1+mu_i^2)    -1      0
====  =====================  ==================  ======  ==========

and ``V(y) = sum_ij w_j / (2 sigma_ij(y)^2)`` on the open set where every
``sigma_ij < 0`` (``+inf`` elsewhere), with ``t = -G_K^R w + E y`` and
``p_i = t[3i:3i+3]``. Every sigma is in force units, V in 1/force^2, y in
force units (E is orthonormal).

Joint torque limits (``Grasp.tau_max``, finite entries: the l limited columns of D) add per limited joint k
the constraint kind ``torque`` (:data:`TORQUE`): ``|tau_k| <= tau_max,k`` with ``tau = D^T t``, as two one-sided
constraints in force units ``sigma_k^+- = (F / tau_max,k) (+-tau_k - tau_max,k)`` (F: the force scale
:attr:`ForceCost.F`, the largest f_max), so that ``-sigma / F = 1 - |tau_k| / tau_max,k`` is its normalised
margin, and the terms ``w_torque / (2 sigma^2)`` of V (see :mod:`powergrasp.kernels`). Without limits nothing
changes.

:class:`ForceCost` precomputes everything that depends only on the grasp
(the blocks ``E_i`` of E, ``n_i^T E_i``: the kernels' :class:`~powergrasp.kernels.Packed` record),
so one evaluation of sigma, V, its gradient and its Hessian is one call of a kernel: compiled (numba) or
pure numpy, vectorised over the contacts (see :mod:`powergrasp.backend` and the contract
:mod:`powergrasp.kernels`; both give the same numbers to round-off). sigma and V are computed by
the kernels only. :func:`cost_for` returns the cost of a grasp from a
small cache, so repeated calls on one grasp (a batch of loads, a controller) build it once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .analysis import Analysis, analyze
from .backend import kernels, resolve_backend
from .contact_models import FRICTIONLESS, block_width, kernel_blocks
from .kernels import NO_FRICTION
from .grasp import Grasp

__all__ = ["Weights", "ForceCost", "CONSTRAINTS", "TORQUE", "WEIGHT_KINDS", "cost_for"]

CONSTRAINTS = ("max_force", "min_normal", "friction")
"""Names of the three constraints per contact, in the column order of :meth:`ForceCost.sigma`."""
TORQUE = "torque"
"""Name of the joint constraint kind ``|tau_k| <= tau_max,k`` (limiting-constraint pairs ``(joint column, TORQUE)``)."""
WEIGHT_KINDS = CONSTRAINTS + (TORQUE,)
"""The fields of :class:`Weights`, in the order of :meth:`Weights.as_array`."""


@dataclass(frozen=True)
class Weights:
    """Weights w_j of the constraint kinds in V (dimensionless, > 0).

    With equal weights V pushes every force away from all its bounds at once;
    a larger ``max_force`` weight keeps forces further below f_max (softer
    grasp), larger ``min_normal``/``friction`` weights squeeze harder, a larger
    ``torque`` weight keeps the joint torques further below their limits (it
    acts only on the joints with a torque limit).
    """

    max_force: float = 1.0
    min_normal: float = 1.0
    friction: float = 1.0
    torque: float = 1.0

    def __post_init__(self):
        for k in WEIGHT_KINDS:
            v = getattr(self, k)
            if isinstance(v, bool) or not (isinstance(v, (int, float, np.floating)) and np.isfinite(v) and v > 0):
                raise ValueError(f"weight {k} must be a finite number > 0, got {v!r}")

    def as_array(self) -> np.ndarray:
        """(4,) array in the order of :data:`WEIGHT_KINDS`."""
        return np.array([self.max_force, self.min_normal, self.friction, self.torque], dtype=float)


class ForceCost:
    """V(y; w) of a grasp, with its analytic gradient and Hessian.

    Args:
        grasp: The grasp.
        analysis: Its :class:`~powergrasp.analysis.Analysis` (computed when ``None``).
        weights: Constraint weights.
        backend: Kernel backend, ``"auto"``, ``"numba"`` or ``"numpy"`` (``None``: the environment
            variable ``POWERGRASP_BACKEND``, default auto); see :mod:`powergrasp.backend`.

    Attributes:
        backend: The backend in use (``"numba"`` or ``"numpy"``).
        h: Dimension of y (columns of E).
        n: Number of contacts.
        b: Width of the kernels' contact blocks: 3 (the force), or 4 when some contact is soft (the force, then the
            torsional moment divided by mu_torsion: force units).
        E: Controllable internal forces, (b n, h), as the contacts' blocks (the analysis's E mapped by
            :func:`powergrasp.contact_models.kernel_blocks`: for point contacts E itself; a frictionless contact's
            force is along its normal).
        G_KR: Stiffness-weighted right inverse of G, (b n, 6), as blocks likewise.
        mu_torsion: The torsional friction coefficients (n,) [length] (0 for contacts that are not soft).
        alpha: Friction coefficients ``1/sqrt(1+mu^2)``, (n,) (:data:`powergrasp.kernels.NO_FRICTION` for a
            frictionless contact).
        kernels: The backend's kernel module (:class:`powergrasp.kernels.Kernels`).
        K: The per-grasp record the kernels read (:class:`powergrasp.kernels.Packed`).
        last_y: The last optimum :func:`powergrasp.optimize.optimize` found with this cost (``None`` before the
            first): the start of ``optimize(..., warm=True)`` when it is strictly feasible for the new load.
        joints: Columns of D with a torque limit (indices into ``grasp.joint_names``), (l,).
        joint_names: Their names.
        tau_max: Their limits (l,) [force*length or force].
        TD: Their rows of D^T scaled to force units, ``(F / tau_max,k) D_k^T``, (l, 3n).
        t_lim: The scaled limits (l,) (each F): the joints' normalising scale, as ``force_scale`` the contacts'.
        limited_joints: ``joints`` as a tuple of ints (:attr:`powergrasp.optimize.ForceSolution.limited_joints`).
        DT: ``D^T`` (m, b n) (point contacts: a copy of ``grasp.D.T``; else D mapped by
            :func:`powergrasp.contact_models.kernel_blocks`): the joint torques of contact blocks.
        S: What the kernel ``solve_from`` reads (kernel ``solve_data`` of G3, DT, K and ``force_scale``).
    """

    def __init__(self, grasp: Grasp, analysis: Analysis | None = None, weights: Weights = Weights(),
                 backend: str | None = None):
        if analysis is None:
            analysis = analyze(grasp)
        self.grasp = grasp
        self.analysis = analysis
        self.weights = weights if weights is not None else Weights()
        n, h = grasp.n, analysis.h
        self.n, self.h = n, h
        self.normals = np.ascontiguousarray(grasp.normals, dtype=float)
        lay = grasp.layout
        self.b = b = block_width(lay)  # the kernels' contact blocks: force (3), and the scaled torsion when b = 4
        self.mu_torsion = np.zeros(n) if grasp.mu_torsion is None else np.asarray(grasp.mu_torsion, dtype=float)
        if grasp.models:  # everything below is in the kernels' contact blocks (b n): t mapped by kernel_blocks
            mu_t = self.mu_torsion
            self.E = np.ascontiguousarray(kernel_blocks(lay, self.normals, analysis.E, mu_t).reshape(b * n, h))
            self.G_KR = np.ascontiguousarray(kernel_blocks(lay, self.normals, analysis.G_KR, mu_t).reshape(b * n, 6))
            D_f = kernel_blocks(lay, self.normals, grasp.D, mu_t, rows_of_D=True).reshape(b * n, grasp.m)
        else:
            self.E = np.ascontiguousarray(analysis.E, dtype=float)
            self.G_KR = np.ascontiguousarray(analysis.G_KR, dtype=float)
            D_f = grasp.D
        self.f_min = np.asarray(grasp.f_min, dtype=float)
        self.f_max = np.asarray(grasp.f_max, dtype=float)
        self.alpha = 1.0 / np.sqrt(1.0 + np.asarray(grasp.mu, dtype=float) ** 2)
        if grasp.models:
            self.alpha[[m == FRICTIONLESS for m in grasp.layout.models]] = NO_FRICTION
        self.En = self.E.reshape(n, b, h)  # E_i blocks
        self.NE = np.einsum("ni,nih->nh", self.normals, self.En[:, :3])  # n_i^T E_i, (n, h)
        # force scale used to normalise margins (unit-free comparisons)
        self.force_scale = np.where(self.f_max > 0, self.f_max, 1.0)
        self._w_key: bytes | None = None
        self._P0 = np.zeros((n, b))
        self._pn0 = np.zeros(n)
        self.backend = resolve_backend(backend)
        self.kernels = kernels(self.backend)
        self.F = float(self.force_scale.max()) if n else 1.0  # force scale of the unit-free tests
        tau_max = np.asarray(grasp.torque_limits, dtype=float)
        self.joints = np.flatnonzero(np.isfinite(tau_max))
        self.joint_names = tuple(grasp.joint_names[k] for k in self.joints)
        self.tau_max = tau_max[self.joints]
        self.TD = np.ascontiguousarray((D_f[:, self.joints] * (self.F / self.tau_max)).T)
        self.t_lim = np.full(self.joints.size, self.F)
        # the kernels get writeable copies of the read-only grasp and analysis arrays: numba's dispatcher types a
        # read-only argument by a slow path (about a microsecond each, a dozen per optimum)
        self.K = self.kernels.pack(np.array(self.En), self.NE, np.array(self.f_max), np.array(self.f_min), self.alpha,
                                   self.weights.as_array(), np.array(self.normals), self.TD, self.t_lim)
        self.G3 = np.array(self.G_KR.reshape(n, b, 6))
        self.last_y: np.ndarray | None = None
        self.limited_joints = tuple(int(k) for k in self.joints)
        self.n_limited = len(self.limited_joints)  # the number of torque-limited joints
        self.DT = np.ascontiguousarray(D_f.T)  # D^T (m, b n): the joint torques D^T t of a solution (kernel solve_from)
        self.S = self.kernels.solve_data(self.G3, self.DT, self.K, self.force_scale)  # what solve_from reads
        self._all_loads: bool | None = None

    # ----------------------------------------------------------------- load
    def particular(self, w) -> np.ndarray:
        """Particular solution ``-G_K^R w`` as (n, b) contact blocks (cached for the last w)."""
        w = np.asarray(w, dtype=float)
        key = w.tobytes()
        if key != self._w_key:
            self._P0, self._pn0 = self.kernels.particular(w if w.flags.writeable else w.copy(), self.G3, self.K.normals)
            self._w_key = key
        return self._P0

    def load_terms(self, w) -> tuple[np.ndarray, np.ndarray]:
        """``(P0 (n, b), pn0 (n,))``: ``-G_K^R w`` per contact and its normal components (the kernels' load input)."""
        self.particular(w)
        return self._P0, self._pn0

    def forces(self, y, w) -> np.ndarray:
        """Contact blocks ``-G_K^R w + E y``, shape (b n,) [force] (for point contacts t itself; :meth:`split`)."""
        y = np.asarray(y, dtype=float)
        return self.particular(w).ravel() + self.E @ y

    def split(self, blocks) -> tuple[np.ndarray, np.ndarray | None]:
        """``(forces (..., n, 3), torsion (..., n) or None)`` of contact blocks (..., n, b): the forces the contacts
        exert and, when some contact is soft, their torsional moments m_n [force x length] (0 for the contacts that
        are not soft)."""
        B = np.asarray(blocks, dtype=float)
        if self.b == 3:
            return B, None
        return np.ascontiguousarray(B[..., :3]), B[..., 3] * self.mu_torsion

    def _point(self, y) -> np.ndarray:
        """y as a contiguous float (h,) array (ValueError otherwise: the compiled kernels do not check shapes)."""
        y = np.ascontiguousarray(y, dtype=float)
        if y.shape != (self.h,):
            raise ValueError(f"y must have h = {self.h} components, got shape {y.shape}")
        return y

    def state(self, y, w) -> tuple[np.ndarray, np.ndarray]:
        """``(P (n, b), sigma (n, 3))``: the contact blocks at y and their constraint values (kernel ``state``)."""
        P0, pn0 = self.load_terms(w)
        return self.kernels.state(self._point(y), P0, pn0, self.K)

    def sigma(self, y, w) -> np.ndarray:
        """Constraint values sigma_ij, shape (n, 3), columns :data:`CONSTRAINTS` [force]; feasible iff all < 0."""
        return self.state(y, w)[1]

    def forces_state(self, forces) -> tuple[np.ndarray, np.ndarray]:
        """``(sigma (k, n, 3), V (k,))`` of k sets of contact blocks (k, n, b) or (k, b n), whatever produced them
        (V includes the torque-limited joints' terms)."""
        P = np.asarray(forces, dtype=float).reshape(-1, self.n, self.b)
        return self.kernels.forces_state(P, self.K)

    @property
    def every_load_in_range(self) -> bool:
        """:meth:`powergrasp.analysis.Analysis.every_load_in_range`, computed once per cost:
        :func:`powergrasp.optimize.check_load` then skips the per-load test, whose outcome it already knows."""
        if self._all_loads is None:
            self._all_loads = self.analysis.every_load_in_range()
        return self._all_loads

    def joint_state(self, forces) -> np.ndarray:
        """sigma (k, l, 2) of the torque-limited joints under k sets of contact blocks (k, n, b) or (k, b n)
        [force]: columns ``(F / tau_max) (tau - tau_max)`` and ``(F / tau_max) (-tau - tau_max)``."""
        P = np.ascontiguousarray(np.asarray(forces, dtype=float).reshape(-1, self.n, self.b))
        return self.kernels.joint_state(P, self.K)

    def joint_sigma(self, y, w) -> np.ndarray:
        """sigma (l, 2) of the torque-limited joints at y (the scaled one-sided constraints; feasible iff all < 0)."""
        return self.joint_state(self.forces(self._point(y), w))[0]

    def joint_margins(self, sig_t) -> np.ndarray:
        """The one sigma per limited joint (..., l) from (..., l, 2): the larger of its two sides [force]."""
        return np.asarray(sig_t).max(axis=-1)

    def min_margin(self, y, w) -> float:
        """Smallest normalised margin at y: ``min(-sigma_ij / f_scale_i, -sigma_k / t_lim,k)`` (kernel ``min_margin``)."""
        P, sig = self.state(y, w)
        if not self.n_limited:
            return float(self.kernels.min_margin(sig, self.force_scale))
        sig_t = self.kernels.joint_state(np.ascontiguousarray(P[None]), self.K)[0]
        return float(self.kernels.min_margin(sig, self.force_scale, sig_t, self.t_lim))

    def value(self, y, w) -> float:
        """V(y; w) [1/force^2]; ``+inf`` unless every sigma < 0."""
        P0, pn0 = self.load_terms(w)
        return float(self.kernels.value(self._point(y), P0, pn0, self.K))

    def values(self, Y, w) -> np.ndarray:
        """V at several points at once: ``Y`` of shape (k, h) -> (k,) (``inf`` where infeasible)."""
        P0, pn0 = self.load_terms(w)
        return self.kernels.values(np.ascontiguousarray(Y, dtype=float).reshape(-1, self.h), P0, pn0, self.K)

    def derivatives(self, y, w):
        """``(V, grad (h,), hess (h, h))`` at y (eqs. 25-28).

        Outside the strictly feasible set returns ``(inf, nan..., nan...)``.
        """
        P0, pn0 = self.load_terms(w)
        V, g, H = self.kernels.derivatives(self._point(y), P0, pn0, self.K)
        return float(V), g, H

    def gradient(self, y, w) -> np.ndarray:
        """dV/dy (h,) (eq. 25)."""
        return self.derivatives(y, w)[1]

    def dV_dw(self, y, w) -> np.ndarray:
        """dV/dw (6,): how V changes with the load at fixed y (paper, proof of the Claim)."""
        P, sig = self.state(y, w)
        if np.any(sig >= 0):
            return np.full(6, np.nan)
        c1, c2, c3 = (-self.weights.as_array()[:3] / sig**3).T  # dV/dsigma
        # dp_i/dw = -G_KR_i (b x 6)
        Gi = -self.G_KR.reshape(self.n, self.b, 6)
        F, GF = P[:, :3], Gi[:, :3]
        r = np.sqrt(np.einsum("ni,ni->n", F, F))
        dr = np.einsum("ni,nij->nj", F / r[:, None], GF)
        dpn = np.einsum("ni,nij->nj", self.normals, GF)
        if self.b == 3:
            out = dr.T @ (c1 + self.alpha * c3) - dpn.T @ (c2 + c3)
        else:  # the friction constraint reads the block's norm (force and scaled torsion)
            rf = np.sqrt(np.einsum("ni,ni->n", P, P))
            drf = np.einsum("ni,nij->nj", P / rf[:, None], Gi)
            out = dr.T @ c1 + drf.T @ (self.alpha * c3) - dpn.T @ (c2 + c3)
        if self.n_limited:  # sigma^+- = +-TD t - t_lim, dt/dw = -G_KR
            sig_t = self.joint_sigma(y, w)
            if np.any(sig_t >= 0):
                return np.full(6, np.nan)
            ct = -self.weights.torque / sig_t**3
            out = out + (ct[:, 0] - ct[:, 1]) @ (self.TD @ -self.G_KR)
        return out


_CACHE: dict = {}
_CACHE_SIZE = 16
_LAST: list[tuple | None] = [None]  # (grasp, analysis, weights, resolved backend, cost, backend asked for): the last call
_FIXED = ("numba", "numpy")  # backends asked for by a name whose meaning cannot change (unlike None or auto)
_DEFAULT_WEIGHTS = Weights()


def cost_for(grasp: Grasp, analysis: Analysis | None = None, weights: Weights | None = None,
             backend: str | None = None) -> ForceCost:
    """The :class:`ForceCost` of a grasp, built once and kept in a small cache.

    Keyed by the identity of ``grasp`` and of ``analysis`` (both immutable; ``None``: the grasp's
    default analysis, computed once), the weights and the resolved backend. The cache holds the
    last 16 costs (and so keeps their grasps alive); the oldest is dropped first.
    """
    last = _LAST[0]  # one immutable tuple, read once: safe when threads share the cache
    if last is not None and last[0] is grasp and last[1] is analysis and last[2] is weights:
        if backend == last[5] and backend in _FIXED:
            return last[4]  # the cost this function returned last (so still in the cache): the same answer, sooner
        be = resolve_backend(backend)
        if be == last[3]:
            return last[4]
    else:
        be = resolve_backend(backend)
    w8 = weights if weights is not None else _DEFAULT_WEIGHTS
    key = (id(grasp), None if analysis is None else id(analysis), w8, be)
    cost = _CACHE.get(key)
    if cost is None or cost.grasp is not grasp or (analysis is not None and cost.analysis is not analysis):
        cost = ForceCost(grasp, analysis, w8, be)
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = cost
    _LAST[0] = (grasp, analysis, weights, be, cost, backend)
    return cost
