"""The cost V of the grasp forces (paper, Section 4, eqs. 20-28).

For each contact i the three constraints (6), (7), (8) are written
``sigma_ij = alpha_j ||p_i|| + gamma_j p_i^T n_i + delta_ij <= 0`` with
(see ``NOTES.md``)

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

:class:`ForceCost` precomputes everything that depends only on the grasp
(the blocks ``E_i`` of E, ``n_i^T E_i``, ``E_i^T E_i``), so one evaluation
of V, its gradient and its Hessian is a handful of small numpy operations,
vectorised over the contacts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .analysis import Analysis, analyze
from .grasp import Grasp

__all__ = ["Weights", "ForceCost", "CONSTRAINTS"]

CONSTRAINTS = ("max_force", "min_normal", "friction")
"""Names of the three constraints per contact, in the column order of :meth:`ForceCost.sigma`."""


@dataclass(frozen=True)
class Weights:
    """Weights w_j of the three constraint kinds in V (dimensionless, > 0).

    With equal weights V pushes every force away from all its bounds at once;
    a larger ``max_force`` weight keeps forces further below f_max (softer
    grasp), larger ``min_normal``/``friction`` weights squeeze harder.
    """

    max_force: float = 1.0
    min_normal: float = 1.0
    friction: float = 1.0

    def __post_init__(self):
        for k in CONSTRAINTS:
            v = getattr(self, k)
            if isinstance(v, bool) or not (isinstance(v, (int, float, np.floating)) and np.isfinite(v) and v > 0):
                raise ValueError(f"weight {k} must be a finite number > 0, got {v!r}")

    def as_array(self) -> np.ndarray:
        """(3,) array in the order of :data:`CONSTRAINTS`."""
        return np.array([self.max_force, self.min_normal, self.friction], dtype=float)


class ForceCost:
    """V(y; w) of a grasp, with its analytic gradient and Hessian.

    Args:
        grasp: The grasp.
        analysis: Its :class:`~powergrasp.analysis.Analysis` (computed when ``None``).
        weights: Constraint weights.

    Attributes:
        h: Dimension of y (columns of E).
        n: Number of contacts.
        E: Controllable internal forces, (3n, h).
        G_KR: Stiffness-weighted right inverse of G, (3n, 6).
        alpha: Friction coefficients ``1/sqrt(1+mu^2)``, (n,).
    """

    def __init__(self, grasp: Grasp, analysis: Analysis | None = None, weights: Weights = Weights()):
        if analysis is None:
            analysis = analyze(grasp)
        self.grasp = grasp
        self.analysis = analysis
        self.weights = weights if weights is not None else Weights()
        n, h = grasp.n, analysis.h
        self.n, self.h = n, h
        self.E = np.ascontiguousarray(analysis.E, dtype=float)
        self.G_KR = np.ascontiguousarray(analysis.G_KR, dtype=float)
        self.normals = np.ascontiguousarray(grasp.normals, dtype=float)
        self.f_min = np.asarray(grasp.f_min, dtype=float)
        self.f_max = np.asarray(grasp.f_max, dtype=float)
        self.alpha = 1.0 / np.sqrt(1.0 + np.asarray(grasp.mu, dtype=float) ** 2)
        self.En = self.E.reshape(n, 3, h)  # E_i blocks
        self.NE = np.einsum("ni,nih->nh", self.normals, self.En)  # n_i^T E_i, (n, h)
        self.EtE = np.einsum("nih,nik->nhk", self.En, self.En).reshape(n, h * h)  # E_i^T E_i
        self.NENE = np.einsum("nh,nk->nhk", self.NE, self.NE).reshape(n, h * h)  # NE_i NE_i^T
        # sigma = ca * ||p|| + cg * p.n + cd, rows = the three constraints (3, n)
        self._ca = np.vstack([np.ones(n), np.zeros(n), self.alpha])
        self._cg = np.vstack([np.zeros(n), -np.ones(n), -np.ones(n)])
        self._cd = np.vstack([-self.f_max, self.f_min, np.zeros(n)])
        wj = self.weights.as_array()
        self._w1, self._w2, self._w3 = (float(x) for x in wj)
        self._wcol = wj[:, None]
        # force scale used to normalise margins (unit-free comparisons)
        self.force_scale = np.where(self.f_max > 0, self.f_max, 1.0)
        self._w_key: bytes | None = None
        self._P0 = np.zeros((n, 3))
        self._pn0 = np.zeros(n)

    # ----------------------------------------------------------------- load
    def particular(self, w) -> np.ndarray:
        """Particular solution ``-G_K^R w`` as (n, 3) contact forces (cached for the last w)."""
        w = np.asarray(w, dtype=float)
        key = w.tobytes()
        if key != self._w_key:
            self._P0 = (-(self.G_KR @ w)).reshape(self.n, 3)
            self._pn0 = np.einsum("ni,ni->n", self._P0, self.normals)
            self._w_key = key
        return self._P0

    def forces(self, y, w) -> np.ndarray:
        """Contact forces ``t = -G_K^R w + E y``, shape (3n,) [force]."""
        y = np.asarray(y, dtype=float)
        return self.particular(w).ravel() + self.E @ y

    def _parts(self, y, w):
        P = self.particular(w) + (self.E @ y).reshape(self.n, 3)
        r = np.sqrt(np.einsum("ni,ni->n", P, P))
        pn = self._pn0 + self.NE @ y
        return P, r, pn

    def _sig(self, r, pn):
        s1 = r - self.f_max
        s2 = self.f_min - pn
        s3 = self.alpha * r - pn
        return s1, s2, s3

    def sigma(self, y, w) -> np.ndarray:
        """Constraint values sigma_ij, shape (n, 3), columns :data:`CONSTRAINTS` [force]; feasible iff all < 0."""
        _, r, pn = self._parts(y, w)
        return np.stack(self._sig(r, pn), axis=1)

    def value(self, y, w) -> float:
        """V(y; w) [1/force^2]; ``+inf`` unless every sigma < 0."""
        P = self.particular(w) + (self.E @ y).reshape(self.n, 3)
        r = np.sqrt((P * P).sum(axis=1))
        sig = self._ca * r + self._cg * (self._pn0 + self.NE @ y) + self._cd
        if sig.size and sig.max() >= 0:
            return float("inf")
        q = 1.0 / sig
        return 0.5 * float((self._wcol * (q * q)).sum())

    def values(self, Y, w) -> np.ndarray:
        """V at several points at once: ``Y`` of shape (k, h) -> (k,) (``inf`` where infeasible)."""
        Y = np.asarray(Y, dtype=float)
        k = Y.shape[0]
        P = self.particular(w)[None] + (Y @ self.E.T).reshape(k, self.n, 3)
        r = np.sqrt(np.einsum("kni,kni->kn", P, P))
        pn = self._pn0[None] + Y @ self.NE.T
        s1 = r - self.f_max
        s2 = self.f_min - pn
        s3 = self.alpha * r - pn
        with np.errstate(divide="ignore"):
            V = 0.5 * (self._w1 * np.sum(1.0 / (s1 * s1), axis=1) + self._w2 * np.sum(1.0 / (s2 * s2), axis=1)
                       + self._w3 * np.sum(1.0 / (s3 * s3), axis=1))
        bad = (s1.max(axis=1, initial=-1.0) >= 0) | (s2.max(axis=1, initial=-1.0) >= 0) | (s3.max(axis=1, initial=-1.0) >= 0)
        V[bad] = np.inf
        return V

    def derivatives(self, y, w):
        """``(V, grad (h,), hess (h, h))`` at y (eqs. 25-28).

        Outside the strictly feasible set returns ``(inf, nan..., nan...)``.
        """
        y = np.asarray(y, dtype=float)
        P0 = self.particular(w)
        P = P0 + (self.E @ y).reshape(self.n, 3)
        r = np.sqrt((P * P).sum(axis=1))
        pn = self._pn0 + self.NE @ y
        sig = self._ca * r + self._cg * pn + self._cd  # (3, n): rows max_force, min_normal, friction
        h = self.h
        if sig.size and sig.max() >= 0:
            return float("inf"), np.full(h, np.nan), np.full((h, h), np.nan)
        inv = 1.0 / sig
        q = inv * inv
        wq = self._wcol * q
        V = 0.5 * float(wq.sum())
        c = -wq * inv  # dV/dsigma = -w / sigma^3
        d = 3.0 * wq * q  # d2V/dsigma2 = 3 w / sigma^4
        a = self.alpha
        gr = np.matmul((P / r[:, None])[:, None, :], self.En)[:, 0, :]  # d||p_i||/dy, (n, h)
        NE = self.NE
        kr = c[0] + a * c[2]  # coefficient of d||p_i||/dy in dV/dy
        grad = kr @ gr - (c[1] + c[2]) @ NE
        kor = kr / r
        ad3 = a * d[2]
        # sum_i k_i/r_i E_i^T E_i + (d2+d3)_i NE_i NE_i^T   (curvature of ||p_i|| and the linear parts)
        H = (kor @ self.EtE + (d[1] + d[2]) @ self.NENE).reshape(h, h)
        H += (gr.T * (d[0] - kor + a * ad3)) @ gr
        X = (gr.T * ad3) @ NE
        H -= X
        H -= X.T
        return V, grad, H

    def gradient(self, y, w) -> np.ndarray:
        """dV/dy (h,) (eq. 25)."""
        return self.derivatives(y, w)[1]

    def dV_dw(self, y, w) -> np.ndarray:
        """dV/dw (6,): how V changes with the load at fixed y (paper, proof of the Claim)."""
        y = np.asarray(y, dtype=float)
        P, r, pn = self._parts(y, w)
        s1, s2, s3 = self._sig(r, pn)
        if max(s1.max(initial=-1.0), s2.max(initial=-1.0), s3.max(initial=-1.0)) >= 0:
            return np.full(6, np.nan)
        c1, c2, c3 = -self._w1 / s1**3, -self._w2 / s2**3, -self._w3 / s3**3
        U = P / r[:, None]
        # dp_i/dw = -G_KR_i (3 x 6)
        Gi = -self.G_KR.reshape(self.n, 3, 6)
        dr = np.einsum("ni,nij->nj", U, Gi)
        dpn = np.einsum("ni,nij->nj", self.normals, Gi)
        return dr.T @ (c1 + self.alpha * c3) - dpn.T @ (c2 + c3)
