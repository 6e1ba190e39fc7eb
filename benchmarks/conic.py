"""The same convex problem as powergrasp's optimiser, posed for generic solvers.

Used by the benchmark as the "other ways a user could" solve it, and to check
feasibility of synthetic grasps. Everything is written from the paper's
definitions (t = -G_K^R w + E y, the three sigma of eq. 20 per contact), not
from powergrasp.cost, so the final V of every method is evaluated by one
independent function, :meth:`Problem.V`.

Formulations (x = decision vector given to the solver):

* :func:`clarabel_max_margin` -- the max-min-margin SOCP: maximise s subject to
  sigma_ij(y) <= -s for every contact i and constraint j (x = (y, s)). Its
  optimum is the most central strictly feasible point; s > 0 proves that a
  strictly feasible y exists (the load is resistible).
* :func:`clarabel_min_V` -- min sum_ij w_j/(2 sigma_ij^2) through Clarabel's own
  cones: r_ij <= -sigma_ij (second-order and nonnegative cones) and
  u_ij >= 1/r_ij^2 as (r_ij, u_ij, 1) in the 3-d power cone with alpha = 2/3;
  minimise sum w_j u_ij / 2 (x = (y, r, u)). Same optimum as V.
* :class:`CvxpyMinV` -- the same objective written in cvxpy (DCP:
  sum(power(inv_pos(-sigma), 2))/2 with sigma convex in y), load as a cvxpy
  Parameter so the problem is built and canonicalised once, solved by Clarabel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

__all__ = ["Problem", "clarabel_max_margin", "clarabel_min_V", "CvxpyMinV"]


@dataclass(frozen=True)
class Problem:
    """Constraint data of one grasp (from an :class:`~powergrasp.analysis.Analysis`).

    Attributes:
        E: Controllable internal forces (3n x h).
        G_KR: Stiffness-weighted right inverse of G (3n x 6).
        normals: (n, 3) unit normals into the object.
        f_min, f_max, mu: (n,) per-contact limits [force], friction.
        weights: (3,) weights of max force, min normal, friction in V.
    """

    E: np.ndarray
    G_KR: np.ndarray
    normals: np.ndarray
    f_min: np.ndarray
    f_max: np.ndarray
    mu: np.ndarray
    weights: np.ndarray

    @classmethod
    def from_analysis(cls, analysis, weights=(1.0, 1.0, 1.0)) -> "Problem":
        gr = analysis.grasp
        return cls(
            E=np.asarray(analysis.E, float),
            G_KR=np.asarray(analysis.G_KR, float),
            normals=np.asarray(gr.normals, float),
            f_min=np.asarray(gr.f_min, float),
            f_max=np.asarray(gr.f_max, float),
            mu=np.asarray(gr.mu, float),
            weights=np.asarray(weights, float),
        )

    @property
    def n(self) -> int:
        return self.normals.shape[0]

    @property
    def h(self) -> int:
        return self.E.shape[1]

    def forces(self, y, w) -> np.ndarray:
        """Contact forces (n, 3): t = -G_K^R w + E y."""
        return (-self.G_KR @ np.asarray(w, float) + self.E @ np.asarray(y, float)).reshape(-1, 3)

    def sigma(self, y, w) -> np.ndarray:
        """(n, 3): max force, min normal, friction (all < 0 when strictly feasible)."""
        P = self.forces(y, w)
        nrm = np.linalg.norm(P, axis=1)
        pn = np.einsum("ij,ij->i", P, self.normals)
        c = np.sqrt(1.0 + self.mu**2)
        return np.stack([nrm - self.f_max, self.f_min - pn, nrm / c - pn], axis=1)

    def V(self, y, w) -> float:
        """V = sum w_j / (2 sigma_ij^2), +inf unless every sigma < 0."""
        s = self.sigma(y, w)
        if not np.all(s < 0):
            return float("inf")
        return float(np.sum(self.weights / (2.0 * s**2)))


def _settings(**kw):
    import clarabel

    st = clarabel.DefaultSettings()
    st.verbose = False
    for k, v in kw.items():
        setattr(st, k, v)
    return st


def _constraint_blocks(pb: Problem, w, ncols: int, col_y: int, col_r):
    """Rows of A, b and cones for sigma_ij(y) + r_ij <= 0.

    ``col_r(i, j)`` gives the column of r_ij in x (the same column for all i, j
    in the max-margin problem).
    """
    import clarabel

    n, h = pb.n, pb.h
    t0 = (-pb.G_KR @ np.asarray(w, float)).reshape(n, 3)
    E3 = pb.E.reshape(n, 3, h)
    c = np.sqrt(1.0 + pb.mu**2)
    rows, bs, cones = [], [], []

    def row():
        return np.zeros(ncols)

    for i in range(n):
        Ni = pb.normals[i]
        NE = Ni @ E3[i]
        def soc(r0, b0):
            """(b0 - r0 x, p) in SOC, p = t0 + E y; slack z = b - A x."""
            blk = [r0]
            for k in range(3):
                rk = row()
                rk[col_y : col_y + h] = -E3[i, k]
                blk.append(rk)
            rows.extend(blk)
            bs.extend([b0, *t0[i]])
            cones.append(clarabel.SecondOrderConeT(4))

        # j = 1: (f_max - r, p) in SOC
        r0 = row()
        r0[col_r(i, 0)] = 1.0
        soc(r0, pb.f_max[i])
        # j = 3: (c (n.p - r), p) in SOC
        r0 = row()
        r0[col_y : col_y + h] = -c[i] * NE
        r0[col_r(i, 2)] = c[i]
        soc(r0, c[i] * (Ni @ t0[i]))
    # j = 2: n.p - f_min - r >= 0 (one nonnegative cone for all contacts)
    for i in range(n):
        Ni = pb.normals[i]
        r0 = row()
        r0[col_y : col_y + h] = -(Ni @ E3[i])
        r0[col_r(i, 1)] = 1.0
        rows.append(r0)
        bs.append(Ni @ t0[i] - pb.f_min[i])
    cones.append(clarabel.NonnegativeConeT(n))
    return rows, bs, cones


def clarabel_max_margin(pb: Problem, w, s_cap: float | None = None):
    """Max-min-margin point by Clarabel: max s s.t. sigma_ij(y) <= -s.

    Returns:
        ``(y, s, status)``; ``s > 0`` means strictly feasible.
    """
    import clarabel

    h = pb.h
    ncols = h + 1
    rows, bs, cones = _constraint_blocks(pb, w, ncols, 0, lambda i, j: h)
    # s <= s_cap keeps the problem bounded when h = 0 or limits are loose.
    cap = float(np.max(pb.f_max)) if s_cap is None else s_cap
    r = np.zeros(ncols)
    r[h] = 1.0
    rows.append(r)
    bs.append(cap)
    cones.append(clarabel.NonnegativeConeT(1))
    A = sp.csc_matrix(np.array(rows))
    q = np.zeros(ncols)
    q[h] = -1.0
    P = sp.csc_matrix((ncols, ncols))
    sol = clarabel.DefaultSolver(P, q, A, np.array(bs), cones, _settings()).solve()
    x = np.asarray(sol.x)
    return x[:h], float(x[h]), str(sol.status)


def clarabel_min_V(pb: Problem, w):
    """min V through Clarabel's power cones (see module doc).

    Returns:
        ``(y, status)``.
    """
    import clarabel

    n, h = pb.n, pb.h
    nr = 3 * n
    ncols = h + 2 * nr
    col_r = lambda i, j: h + 3 * i + j  # noqa: E731
    col_u = lambda i, j: h + nr + 3 * i + j  # noqa: E731
    rows, bs, cones = _constraint_blocks(pb, w, ncols, 0, col_r)
    for i in range(n):
        for j in range(3):
            a, b_, c0 = np.zeros(ncols), np.zeros(ncols), np.zeros(ncols)
            a[col_r(i, j)] = -1.0
            b_[col_u(i, j)] = -1.0
            rows += [a, b_, c0]
            bs += [0.0, 0.0, 1.0]
            cones.append(clarabel.PowerConeT(2.0 / 3.0))
    A = sp.csc_matrix(np.array(rows))
    q = np.zeros(ncols)
    q[h + nr :] = np.tile(pb.weights, n) / 2.0
    P = sp.csc_matrix((ncols, ncols))
    sol = clarabel.DefaultSolver(P, q, A, np.array(bs), cones, _settings()).solve()
    return np.asarray(sol.x)[:h], str(sol.status)


class CvxpyMinV:
    """min V in cvxpy, the load a Parameter; built and canonicalised once."""

    def __init__(self, pb: Problem):
        import cvxpy as cp

        n, h = pb.n, pb.h
        self.pb = pb
        self.y = cp.Variable(h)
        self.w = cp.Parameter(6)
        p = -pb.G_KR @ self.w + pb.E @ self.y
        Pm = cp.reshape(p, (n, 3), order="C")
        nrm = cp.norm(Pm, 2, axis=1)
        Nblk = np.zeros((n, 3 * n))
        for i in range(n):
            Nblk[i, 3 * i : 3 * i + 3] = pb.normals[i]
        pn = Nblk @ p
        c = np.sqrt(1.0 + pb.mu**2)
        sig = [nrm - pb.f_max, pb.f_min - pn, cp.multiply(1.0 / c, nrm) - pn]
        obj = sum(pb.weights[j] * cp.sum(cp.power(cp.inv_pos(-sig[j]), 2)) for j in range(3)) / 2.0
        self.problem = cp.Problem(cp.Minimize(obj))

    def solve(self, w):
        """Solve for load ``w``; returns ``(y, status)``."""
        import cvxpy as cp

        self.w.value = np.asarray(w, float)
        self.problem.solve(solver=cp.CLARABEL)
        y = self.y.value
        return (np.full(self.pb.h, np.nan) if y is None else np.asarray(y)), self.problem.status
