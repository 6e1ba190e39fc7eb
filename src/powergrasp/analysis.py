"""Structure of the grasp forces (paper, Section 3).

Given a :class:`~powergrasp.grasp.Grasp`, :func:`analyze` computes

* ``G`` and ``A`` (basis of N(G), ``g`` columns): the internal forces;
* ``Q = [A, -K D, K G^T]`` and ``B`` (basis of N(Q), ``q`` columns);
* ``E`` (basis of R(A B1), ``h`` columns): the controllable internal forces;
* ``E_check`` = basis of R((I - G_K^R G) K D), the same subspace by another route;
* ``uncontrollable``: orthonormal basis of R(A) minus R(E) (``g - h`` columns);
* the particular solution ``t_hat = -G_K^R w`` of ``G t + w = 0`` and ``D^T t_hat``.

Rank decisions use a tolerance relative to the largest singular value, applied
to unit-free versions of the matrices (moments about the contact centroid
divided by a characteristic length; columns normalised), so the results do not
change when lengths are rescaled or the scene is moved rigidly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .grasp import Grasp, grasp_matrix
from .linalg import (
    RankDecision, normalize_columns, null_basis, range_basis, rank_split, readable_basis, skew, subspace_sin,
)

__all__ = [
    "Analysis",
    "ContactShare",
    "Equilibrium",
    "analyze",
    "stiffness_right_inverse",
    "DEFAULT_TOL",
    "COORDINATE_PRECISION",
]

DEFAULT_TOL = 1e-9
"""Default relative tolerance of every rank decision."""

COORDINATE_PRECISION = 2e-8
"""Relative precision of a grasp's coordinates that the equilibrium test allows for.

powergrasp writes coordinates with 9 significant digits (``powergrasp contacts``): each is within
5e-9 of its own magnitude, and an equilibrium residual adds up a few such errors (the lever arms of
the load and of two or more contacts). See :meth:`Analysis.equilibrium`.
"""


@dataclass(frozen=True)
class Equilibrium:
    """Whether some contact forces balance a load w (w in R(G)): :meth:`Analysis.equilibrium`.

    Attributes:
        residual: Relative residual ``||G t + w|| / ||w||`` of the particular solution
            ``t = -G_K^R w``, moments about the contact centroid divided by the grasp's length scale
            (unit-free, invariant under rigid motions); 0 for w = 0.
        tolerance: Largest residual that counts as zero: the larger of the rank tolerance
            (``analyze(tol=...)``, ``--tol`` of ``powergrasp analyze``) and
            :data:`COORDINATE_PRECISION` times the coordinates' magnitude over the length scale.
        rank_G: Rank of G.
    """

    residual: float
    tolerance: float
    rank_G: int

    @property
    def ok(self) -> bool:
        """The load is in R(G) up to the tolerance (resistible in principle)."""
        return self.residual <= self.tolerance

    def describe(self) -> str:
        """``relative equilibrium residual 3.1e-06 > tolerance 1.0e-08; rank G = 5`` (for messages)."""
        rel = "<=" if self.ok else ">"
        return (f"relative equilibrium residual {self.residual:.2e} {rel} tolerance {self.tolerance:.1e}; "
                f"rank G = {self.rank_G}")


@dataclass(frozen=True)
class ContactShare:
    """How much of a subspace of internal forces lives at one contact.

    Attributes:
        contact: Contact name.
        share: Fraction of the subspace's energy at this contact (the shares of
            all contacts add up to 1 for a nonempty subspace).
        directions: Principal force directions at the contact (unit 3-vectors,
            world axes), strongest first, with ``weights`` (their shares).
        weights: Share carried by each direction.
        normal_fraction: Fraction of this contact's share along its normal
            (1 = pure squeezing, 0 = purely tangential).
    """

    contact: str
    share: float
    directions: tuple[tuple[float, float, float], ...]
    weights: tuple[float, ...]
    normal_fraction: float


@dataclass(frozen=True)
class Analysis:
    """Result of :func:`analyze`. Matrices follow the paper's symbols."""

    grasp: Grasp
    tol: float
    G: np.ndarray
    A: np.ndarray
    Q: np.ndarray
    B: np.ndarray
    E: np.ndarray
    E_check: np.ndarray
    uncontrollable: np.ndarray
    G_KR: np.ndarray
    rank_G: int
    g: int
    q: int
    h: int
    E_agrees: bool
    E_angle_sin: float
    decisions: dict = field(repr=False)
    particular_forces: np.ndarray | None = None
    particular_torques: np.ndarray | None = None
    load_residual: float | None = None
    equilibrium_tol: float = DEFAULT_TOL
    _equilibrium_map: np.ndarray | None = field(default=None, repr=False, compare=False)

    @property
    def n(self) -> int:
        return self.grasp.n

    @property
    def m(self) -> int:
        return self.grasp.m

    @property
    def wrench_null(self) -> np.ndarray:
        """Basis of N(G^T): wrench directions no contact force can produce or resist (6 x (6 - rank G))."""
        return self.decisions["wrench_null"]

    def equilibrium(self, w) -> Equilibrium:
        """Is the load w (6,) (force; moment about the grasp origin) in R(G)? The one test of every command.

        The residual of ``G (-G_K^R w) + w`` is taken unit-free (about the contact centroid, moments
        divided by the length scale) and compared with :attr:`equilibrium_tol` (see :class:`Equilibrium`).
        """
        R = self._equilibrium_map
        if R is None:  # an Analysis built by hand
            R = _equilibrium_map(self.grasp, self.G_KR)
        return Equilibrium(_residual(R, w), self.equilibrium_tol, self.rank_G)

    def shares(self, basis: np.ndarray) -> list[ContactShare]:
        """Per-contact summary of a subspace of contact forces given by an orthonormal ``basis`` (3n x k)."""
        return contact_shares(self.grasp, basis)

    def uncontrollable_by_contact(self) -> list[ContactShare]:
        """Per-contact summary of the uncontrollable internal forces."""
        return self.shares(self.uncontrollable)

    def to_dict(self) -> dict:
        """Plain-JSON form (matrices as lists of rows, contact and joint order of the grasp)."""
        gr = self.grasp

        def mat(M):
            return np.asarray(M, dtype=float).tolist()

        out = {
            "contacts": list(gr.contact_names),
            "links": list(gr.links),
            "joints": list(gr.joint_names),
            "n": gr.n,
            "m": gr.m,
            "rank_G": self.rank_G,
            "g": self.g,
            "q": self.q,
            "h": self.h,
            "uncontrollable_count": self.g - self.h,
            "tolerance": self.tol,
            "rank_gaps": {k: v.gap for k, v in self.decisions.items() if isinstance(v, RankDecision)},
            "origin": mat(gr.origin),
            "points": mat(gr.points),
            "normals": mat(gr.normals),
            "G": mat(self.G),
            "D": mat(gr.D),
            "K": mat(gr.K),
            "A": mat(self.A),
            "Q": mat(self.Q),
            "B": mat(self.B),
            "E": mat(self.E),
            "E_readable": mat(readable_basis(self.E)),
            "E_check": mat(self.E_check),
            "E_agrees": self.E_agrees,
            "E_angle_sin": self.E_angle_sin,
            "uncontrollable": mat(self.uncontrollable),
            "uncontrollable_by_contact": [
                {
                    "contact": s.contact,
                    "share": s.share,
                    "directions": [list(d) for d in s.directions],
                    "weights": list(s.weights),
                    "normal_fraction": s.normal_fraction,
                }
                for s in self.uncontrollable_by_contact()
            ],
            "unresistible_wrenches": mat(self.wrench_null.T),
        }
        if gr.load is not None:
            out["load"] = mat(gr.load)
            out["particular_forces"] = mat(self.particular_forces)
            out["particular_torques"] = mat(self.particular_torques)
            out["load_residual"] = self.load_residual
            out["equilibrium_tolerance"] = self.equilibrium_tol
        return out


def _unit_free_G(grasp: Grasp) -> tuple[np.ndarray, np.ndarray, float]:
    """G about the contact centroid with moment rows divided by a length scale.

    Same null space as G (row operations only); invariant in its singular
    values under rigid motions and uniform scaling of the scene.

    Returns:
        ``(Gc, centroid, L)``.
    """
    P = grasp.points
    c = P.mean(axis=0) if grasp.n else np.zeros(3)
    L = float(np.sqrt(np.mean(np.sum((P - c) ** 2, axis=1)))) if grasp.n else 1.0
    if not L > 0:
        L = 1.0
    Gc = grasp_matrix(P, c)
    Gc[3:] /= L
    return Gc, c, L


def stiffness_right_inverse(grasp: Grasp, tol: float = DEFAULT_TOL) -> np.ndarray:
    """``G_K^R = K G^T (G K G^T)^+`` (3n x 6), moments about ``grasp.origin``.

    ``-G_K^R w`` is the contact force the elastic structure itself produces
    against the wrench ``w``; it lies in R(K G^T). Computed on the unit-free
    grasp matrix and mapped back, so it is well conditioned in any units.
    """
    Gc, c, L = _unit_free_G(grasp)
    K = grasp.K
    M = Gc @ K @ Gc.T
    U, s, Vt, d = rank_split(M, tol)
    inv = (Vt[: d.rank].T / s[: d.rank]) @ U[:, : d.rank].T
    # Map a wrench about o to the unit-free wrench about c: T_inv (6x6)
    T_inv = np.eye(6)
    T_inv[3:, :3] = -skew(c - grasp.origin)
    T_inv[3:] /= L
    return K @ Gc.T @ inv @ T_inv


def _equilibrium_map(grasp: Grasp, G_KR: np.ndarray) -> np.ndarray:
    """(12, 6): rows 0-5 map w to the unit-free residual ``T (w - G G_K^R w)``, rows 6-11 to ``T w``.

    ``T``: a wrench about the grasp origin -> the wrench about the contact centroid, moments divided by
    the length scale (as in :func:`stiffness_right_inverse`).
    """
    _, c, L = _unit_free_G(grasp)
    T = np.eye(6)
    T[3:, :3] = -skew(c - grasp.origin)
    T[3:] /= L
    return np.vstack([T @ (np.eye(6) - grasp.G @ G_KR), T])


def _residual(R: np.ndarray, w) -> float:
    """Relative residual of the load w from the map of :func:`_equilibrium_map` (0 for w = 0)."""
    w = np.asarray(w, dtype=float).reshape(6)
    nw = float(np.linalg.norm(R[6:] @ w))
    return float(np.linalg.norm(R[:6] @ w)) / nw if nw > 0 else 0.0


def equilibrium_tolerance(grasp: Grasp, tol: float = DEFAULT_TOL) -> float:
    """Largest relative equilibrium residual counted as zero: ``max(tol, COORDINATE_PRECISION * max(1, C / L))``.

    C: largest coordinate magnitude of the contact points and the origin; L: the grasp's length scale.
    Rounding every coordinate to 9 significant digits moves the lever arms by up to about 5e-9 C.
    """
    if not grasp.n:
        return float(tol)
    _, _, L = _unit_free_G(grasp)
    C = max(float(np.abs(grasp.points).max()), float(np.abs(grasp.origin).max()))
    return float(max(tol, COORDINATE_PRECISION * max(1.0, C / L)))


def contact_shares(grasp: Grasp, basis: np.ndarray) -> list[ContactShare]:
    """Per-contact decomposition of an orthonormal basis of contact forces."""
    k = basis.shape[1]
    out = []
    for i, name in enumerate(grasp.contact_names):
        Ui = basis[3 * i : 3 * i + 3]
        energy = float(np.sum(Ui**2))
        share = energy / k if k else 0.0
        if energy <= 1e-24:
            out.append(ContactShare(name, 0.0, (), (), 0.0))
            continue
        W, s, _ = np.linalg.svd(Ui, full_matrices=False)
        wts = s**2 / energy
        keep = wts > 1e-9
        dirs: list[tuple[float, float, float]] = []
        for col in W[:, keep].T:
            j = int(np.argmax(np.abs(col)))
            col = col if col[j] >= 0 else -col
            dirs.append((float(col[0]), float(col[1]), float(col[2])))
        nfrac = float(np.sum((grasp.normals[i] @ Ui) ** 2) / energy)
        out.append(ContactShare(name, share, tuple(dirs), tuple(float(x) for x in wts[keep]), nfrac))
    return out


def _empty(n: int, tol: float) -> tuple[np.ndarray, RankDecision]:
    """An empty basis of contact forces (3n x 0) and its rank decision."""
    return np.zeros((3 * n, 0)), RankDecision(0, tol, np.zeros(0), float("inf"))


def _internal_forces(grasp: Grasp, tol: float) -> tuple[np.ndarray, RankDecision, np.ndarray]:
    """(A, the rank decision of G, N(G^T)): A is an orthonormal basis of N(G) (the internal forces, g columns),
    from the unit-free G (same null space); N(G^T) (6 x (6 - rank G)) are the wrenches no contact force produces,
    N(Gc^T) mapped back to wrenches about the grasp origin."""
    Gc, c, L = _unit_free_G(grasp)
    U_G, _, Vt_G, dG = rank_split(Gc, tol)
    A = Vt_G[dG.rank:].T.copy()
    Wn = U_G[:, dG.rank:]
    T = np.eye(6)  # unit-free wrench about c -> wrench about o (force; moment)
    T[3:, 3:] *= L
    T[3:, :3] = skew(c - grasp.origin)
    # Directions in wrench space orthogonal to R(G): N(G^T) = T^{-T} N(Gc^T)
    Wn_o = np.linalg.solve(T.T, Wn) if Wn.size else Wn
    if Wn_o.size:
        Wn_o = range_basis(Wn_o, 1e-12)[0]
    return A, dG, Wn_o


def _null_Q(Q: np.ndarray, tol: float) -> tuple[np.ndarray, RankDecision]:
    """(B, its rank decision): a basis of N(Q), the rank decided on unit-norm columns of Q."""
    Qn, scale = normalize_columns(Q)
    Bn, dQ = null_basis(Qn, tol)
    # N(Q) = diag(1/scale) N(Qn) on columns with nonzero scale; zero columns are free.
    with np.errstate(divide="ignore"):
        inv_scale = np.where(scale > 0, 1.0 / np.where(scale > 0, scale, 1.0), 1.0)
    return Bn * inv_scale[:, None], dQ


def _controllable(A: np.ndarray, B1: np.ndarray, n: int, tol: float) -> tuple[np.ndarray, RankDecision]:
    """(E, its rank decision): a basis of R(A B1), the controllable internal forces (h columns).

    B1 = rows of the orthonormal N(Qn) basis (A's columns have unit norm, so no rescaling): its singular values
    are at most 1 and are compared with 1, so that B1 = 0 up to round-off gives h = 0. A B1 has orthonormal A,
    so its singular values are those of B1 (unit-free once Qn was).
    """
    if not (A.shape[1] and B1.shape[1]):
        return _empty(n, tol)
    return range_basis(A @ B1, tol, ref=1.0)


def _E_check(A: np.ndarray, G_KR: np.ndarray, G: np.ndarray, KD: np.ndarray, tol: float) -> tuple[np.ndarray, RankDecision]:
    """(E', its rank decision): a basis of R((I - G_K^R G) K D), the controllable internal forces by another route.

    The unit columns of KD are projected and not renormalised after the projection (a column of KD inside
    R(K G^T) projects to round-off, which must stay negligible against 1); only the component inside N(G) is
    kept (removes round-off leaking out of R(A)).
    """
    n3 = G.shape[1]
    Mcheck = (np.eye(n3) - G_KR @ G) @ normalize_columns(KD)[0]
    Mcheck = A @ (A.T @ Mcheck) if A.shape[1] else Mcheck[:, :0]
    return range_basis(Mcheck, tol, ref=1.0) if Mcheck.size else _empty(n3 // 3, tol)


def _uncontrollable(A: np.ndarray, E: np.ndarray) -> np.ndarray:
    """An orthonormal basis of R(A) minus R(E) (g - h columns): the internal forces the hand cannot control."""
    g, h = A.shape[1], E.shape[1]
    if g - h <= 0:
        return np.zeros((A.shape[0], 0))
    Uu, _, _ = np.linalg.svd(A - E @ (E.T @ A), full_matrices=False)
    return Uu[:, : g - h].copy()


def analyze(grasp: Grasp, tol: float = DEFAULT_TOL) -> Analysis:
    """Analyse the internal forces of a grasp (paper, Section 3).

    The steps, each in the paper's symbols: A = N(G) (:func:`_internal_forces`), B = N(Q) with
    ``Q = [A, -K D, K G^T]`` (:func:`_null_Q`), E = R(A B1) (:func:`_controllable`), its cross-check
    E' (:func:`_E_check`), the uncontrollable rest (:func:`_uncontrollable`) and the particular solution
    ``t_hat = -G_K^R w`` of the grasp's load.

    Args:
        grasp: The grasp.
        tol: Relative tolerance of every rank decision (singular values
            ``<= tol * s_max`` count as zero), applied to unit-free matrices.

    Returns:
        An :class:`Analysis`.
    """
    if not (0 < tol < 1):
        raise ValueError(f"tol must lie in (0, 1), got {tol}")
    n = grasp.n
    K, D = grasp.K, grasp.D
    G = grasp.G
    A, dG, Wn_o = _internal_forces(grasp, tol)
    g = A.shape[1]
    KD = K @ D
    Q = np.hstack([A, -KD, K @ G.T])
    B, dQ = _null_Q(Q, tol)
    E, dE = _controllable(A, B[:g], n, tol)
    G_KR = stiffness_right_inverse(grasp, tol)
    E_check, dE2 = _E_check(A, G_KR, G, KD, tol)
    sin_angle = subspace_sin(E, E_check)
    agrees = E.shape[1] == E_check.shape[1] and sin_angle <= 1e-6
    unc = _uncontrollable(A, E)

    t_hat = tau_hat = None
    if grasp.load is not None:
        t_hat = -G_KR @ np.asarray(grasp.load, dtype=float)
        tau_hat = D.T @ t_hat
    eq_map = _equilibrium_map(grasp, G_KR)
    resid = None if grasp.load is None else _residual(eq_map, grasp.load)

    for M in (A, Q, B, E, E_check, unc, G_KR, eq_map):
        M.setflags(write=False)
    return Analysis(
        grasp=grasp, tol=tol, G=G, A=A, Q=Q, B=B, E=E, E_check=E_check, uncontrollable=unc, G_KR=G_KR,
        rank_G=dG.rank, g=g, q=B.shape[1], h=E.shape[1], E_agrees=bool(agrees), E_angle_sin=float(sin_angle),
        decisions={"G": dG, "wrench_null": Wn_o, "Q": dQ, "E": dE, "E_check": dE2},
        particular_forces=t_hat, particular_torques=tau_hat, load_residual=resid,
        equilibrium_tol=equilibrium_tolerance(grasp, tol), _equilibrium_map=eq_map,
    )
