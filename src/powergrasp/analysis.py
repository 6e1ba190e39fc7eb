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

Two routes give the same numbers: the paper's, dense (``analyze(..., dense=True)``: the null spaces of the
full G and Q, O(n^3)), and a reduced one, the default (:func:`_fast_parts`: K applied contact by contact, N(Q)
parametrised by the joint motions, O(n (m + 6)^2) time and O(n (m + 6)) memory for m << n; one symmetric
eigenproblem instead of an SVD, :func:`~powergrasp.linalg.left_singular`); A, Q, B and the uncontrollable basis
are built on first access, and so, in the reduced route, are E', its rank decision, ``E_angle_sin`` and the full
singular values of Q, once a certificate has shown the rank of Q and the agreement of E with E'
(:func:`_rank_Q_certified`, :func:`_agreement_certified`; where they cannot, all are computed at once).
Bases whose columns are not fixed by the mathematics (a
singular vector's sign, a rotation inside a repeated singular value, any basis of the uncontrollable forces)
are oriented by one rule, :func:`orient_basis`, in both routes, so E (and with it every y) is the same whichever
route, BLAS or machine computed it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from .blas import blas_threads
from .contact_models import force_part
from .grasp import Grasp, grasp_matrix
from .linalg import (
    RankDecision, decide, left_singular, normalize_columns, null_basis, range_basis, rank_split, readable_basis,
    GRAM_GUARD, skew, stiffness_blocks, subspace_sin,
)

if TYPE_CHECKING:
    from .kernels import Kernels

__all__ = [
    "Analysis",
    "ContactShare",
    "Equilibrium",
    "analyze",
    "orient_basis",
    "stiffness_right_inverse",
    "stiffness_apply",
    "DEFAULT_TOL",
    "COORDINATE_PRECISION",
    "DENSE_CONTACTS",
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


_LAZY: Any = None
"""Passed for A, Q, B, uncontrollable by :func:`analyze`: the member is built on first access."""


@dataclass(frozen=True)
class Analysis:
    """Result of :func:`analyze`. Matrices follow the paper's symbols.

    ``A``, ``Q``, ``B`` and ``uncontrollable`` are (3n)^2-sized for large grasps and no kernel reads them: they are
    built on first access (and then kept). Where its certificates decide, the reduced route also defers ``E_check``,
    ``E_angle_sin`` and the entries ``"Q"`` and ``"E_check"`` of ``decisions`` (each computed on first access, the
    same numbers as computed at once; ``E_agrees`` was then shown by a certificate).
    ``repr()`` shows the dimensions and key numbers; in a notebook the
    analysis shows as a small table (``_repr_html_``).
    """

    grasp: Grasp
    tol: float
    G: np.ndarray
    A: np.ndarray = field(compare=False)
    Q: np.ndarray = field(compare=False)
    B: np.ndarray = field(compare=False)
    E: np.ndarray
    E_check: np.ndarray = field(compare=False)
    uncontrollable: np.ndarray = field(compare=False)
    G_KR: np.ndarray
    rank_G: int
    g: int
    q: int
    h: int
    E_agrees: bool
    E_angle_sin: float = field(compare=False)
    decisions: dict = field(repr=False)
    particular_forces: np.ndarray | None = None
    particular_torques: np.ndarray | None = None
    load_residual: float | None = None
    equilibrium_tol: float = DEFAULT_TOL
    _equilibrium_map: np.ndarray | None = field(default=None, repr=False, compare=False)
    _reduced: dict | None = field(default=None, repr=False, compare=False)
    _all_loads: bool | None = field(default=None, repr=False, compare=False)  # every_load_in_range, when known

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

    def __repr__(self) -> str:
        gr = self.grasp
        parts = [f"n={gr.n}", f"m={gr.m}", f"rank_G={self.rank_G}", f"g={self.g}", f"q={self.q}", f"h={self.h}",
                 f"uncontrollable={self.g - self.h}", f"E={_shape(self.E)}",
                 f"E_agrees={self.E_agrees}", f"E_angle_sin={self.E_angle_sin:.1e}", f"tol={self.tol:g}"]
        if gr.load is not None:
            eq = self.equilibrium(gr.load)
            parts += [f"load={_vec(gr.load)}", f"load_residual={eq.residual:.1e}",
                      f"equilibrium={'ok' if eq.ok else 'NOT in R(G)'}"]
        return "Analysis(" + ", ".join(parts) + ")"

    def _repr_html_(self) -> str:
        """A small table for notebooks: the structure in the paper's symbols, as ``powergrasp analyze`` prints it."""
        gr = self.grasp
        rows = [
            ("n", gr.n, "contacts"),
            ("m", gr.m, "actuated joints"),
            ("rank G", self.rank_G, "independent wrenches the contacts can resist (6 = any)"),
            ("g", self.g, "internal forces, dim N(G)"),
            ("q", self.q, "dim N(Q), Q = [A  -KD  KG^T]"),
            ("h", self.h, f"controllable internal forces, columns of E ({_shape(self.E)})"),
            ("g - h", self.g - self.h, "internal forces the hand cannot control"),
            ("E check", "agrees" if self.E_agrees else "DISAGREES",
             f"R(A B1) vs R((I - G_K^R G) K D), sin angle {self.E_angle_sin:.1e}"),
            ("tolerance", f"{self.tol:g}", "relative, for every rank decision"),
        ]
        if gr.load is not None:
            eq = self.equilibrium(gr.load)
            rows.append(("load w", _vec(gr.load), f"equilibrium {'ok' if eq.ok else 'NOT in R(G)'}: {eq.describe()}"))
        import html  # only for notebooks (html.entities builds a large table on import)

        body = "".join(f"<tr><td><b>{html.escape(str(a))}</b></td><td style='text-align:right'>{html.escape(str(b))}"
                       f"</td><td>{html.escape(c)}</td></tr>" for a, b, c in rows)
        return ("<table><caption style='text-align:left'><b>powergrasp Analysis</b></caption>"
                "<tr><th>quantity</th><th>value</th><th>meaning</th></tr>" + body + "</table>")

    def equilibrium(self, w) -> Equilibrium:
        """Is the load w (6,) (force; moment about the grasp origin) in R(G)? The one test of every command.

        The residual of ``G (-G_K^R w) + w`` is taken unit-free (about the contact centroid, moments
        divided by the length scale) and compared with :attr:`equilibrium_tol` (see :class:`Equilibrium`).
        """
        R = self._equilibrium_map
        if R is None:  # an Analysis built by hand
            R = _equilibrium_map(self.grasp, self.G_KR)
        return Equilibrium(_residual(R, w), self.equilibrium_tol, self.rank_G)

    def every_load_in_range(self) -> bool:
        """Whether every load passes :meth:`equilibrium`: the residual ``||R_1 w|| / ||R_2 w||`` of its (12, 6) map
        is at most ``||R_1||_2 / sigma_min(R_2)`` for every w, and that bound is below a thousandth of the tolerance
        (G of full row rank: the residual is round-off). Callers that test many loads may skip the test then."""
        if self._all_loads is not None:  # found with the analysis (the compiled reduced route)
            return self._all_loads
        R = self._equilibrium_map
        if R is None:
            R = _equilibrium_map(self.grasp, self.G_KR)
        if not np.all(np.isfinite(R)):
            return False
        s1 = np.linalg.svd(R[:6], compute_uv=False)
        s2 = np.linalg.svd(R[6:], compute_uv=False)
        return bool(s2[-1] > 0 and s1[0] <= 1e-3 * self.equilibrium_tol * s2[-1])

    def shares(self, basis: np.ndarray) -> list[ContactShare]:
        """Per-contact summary of a subspace of contact forces given by an orthonormal ``basis`` (3n x k)."""
        return contact_shares(self.grasp, basis)

    def uncontrollable_by_contact(self) -> list[ContactShare]:
        """Per-contact summary of the uncontrollable internal forces.

        For a large grasp whose basis was not built, from the 3 x 3 diagonal blocks of the projector onto
        R(A) minus R(E), ``I - Vr_i^T Vr_i - E_i E_i^T`` (the same shares and directions, in O(n (h + 6)^2)).
        """
        if (self.grasp.c <= _DENSE_BASES or not self.grasp.layout.uniform
                or self.__dict__.get("uncontrollable") is not None):
            return self.shares(self.uncontrollable)
        Vr = _row_space(self.grasp, self.rank_G)
        n, k = self.n, self.g - self.h
        Vb = Vr.T.reshape(n, 3, -1)
        Eb = self.E.reshape(n, 3, -1)
        blocks = np.eye(3) - Vb @ Vb.transpose(0, 2, 1) - Eb @ Eb.transpose(0, 2, 1)
        return _shares_from_blocks(self.grasp, 0.5 * (blocks + blocks.transpose(0, 2, 1)), k)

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
            "c": gr.c,
            "models": list(gr.layout.models),
            "layout": gr.layout.describe(gr.contact_names),
            "mu_torsion": None if gr.mu_torsion is None else mat(gr.mu_torsion),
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


def _shape(M: np.ndarray) -> str:
    return "x".join(str(d) for d in np.shape(M))


def _vec(v) -> str:
    return "[" + ", ".join(f"{float(x):.4g}" for x in np.asarray(v, dtype=float).ravel()) + "]"


def _lazy_member(name: str, build: Callable[[Analysis], Any], doc: str) -> property:
    """A member of :class:`Analysis` given to its constructor or, when given as :data:`_LAZY`, built on first
    access (read-only) and kept."""

    def get(self: Analysis) -> Any:
        M = self.__dict__.get(name)
        if M is None:
            M = build(self)
            if isinstance(M, np.ndarray):
                M.setflags(write=False)
            self.__dict__[name] = M
        return M

    def put(self: Analysis, value: Any) -> None:  # only the dataclass's own __init__ gets here (frozen)
        self.__dict__[name] = value

    return property(get, put, doc=doc)


def _build_A(a: Analysis) -> np.ndarray:
    return _internal_forces(a.grasp, a.tol)[0]


def _build_Q(a: Analysis) -> np.ndarray:
    gr = a.grasp
    return np.hstack([a.A, -(gr.K @ gr.D), gr.K @ a.G.T])


def _build_B(a: Analysis) -> np.ndarray:
    if a._reduced is None or "W" not in a._reduced or a.grasp.c <= _DENSE_BASES:
        return _null_Q(a.Q, a.tol)[0]
    return _null_Q_reduced(a.A, a._reduced)


def _build_uncontrollable(a: Analysis) -> np.ndarray:
    if a.grasp.c <= _DENSE_BASES:
        U = _uncontrollable(a.A, a.E)
    else:
        U = _uncontrollable_qr(_row_space(a.grasp, a.rank_G), a.E)
    return orient_basis(U)


def _build_E_check(a: Analysis) -> np.ndarray:
    return _fast_check(a._reduced["check"])[0]  # type: ignore[index]  # given eagerly unless the reduced route deferred it


def _build_E_angle_sin(a: Analysis) -> float:
    E, E_check = a.E, a.E_check
    with blas_threads(E.shape[0] * (E.shape[1] + 12) ** 2):
        return float(subspace_sin(E, E_check))


for _name, _build, _doc in (
    ("E_check", _build_E_check,
     "Basis of R((I - G_K^R G) K D), the controllable internal forces by the second route (3n x h when they "
     "agree), oriented like E. By the reduced route built on first access where ``E_agrees`` was decided by a "
     "certificate (:func:`_agreement_certified`)."),
    ("E_angle_sin", _build_E_angle_sin, "Sine of the largest principal angle between R(E) and R(E_check)."),
    ("A", _build_A, "Orthonormal basis of N(G), the internal forces (3n x g)."),
    ("Q", _build_Q, "``Q = [A, -K D, K G^T]`` (3n x (g + m + 6))."),
    ("B", _build_B, "Basis of N(Q) (q columns; the first g rows are the paper's B1)."),
    ("uncontrollable", _build_uncontrollable,
     "Orthonormal basis of R(A) minus R(E) (3n x (g - h)): the internal forces the hand cannot control, oriented "
     "by :func:`orient_basis` (contact-force rows)."),
):
    setattr(Analysis, _name, _lazy_member(_name, _build, _doc))
del _name, _build, _doc


# --------------------------------------------------------------------------------------------- orientation
ORIENT_CLUSTER = 1e-6
"""Columns whose singular values differ by at most this times the largest form one cluster in
:func:`orient_basis` (inside a cluster the singular vectors are not determined; any rotation is as good)."""

ORIENT_ROW = 0.05
"""A reading row counts in :func:`orient_basis` when its norm (outside the directions already chosen) exceeds this
times the largest row norm: far above round-off, so every route reads the same rows."""


def orient_basis(U: np.ndarray, s: np.ndarray | None = None, T: np.ndarray | None = None) -> np.ndarray:
    """The one orientation rule of every basis :func:`analyze` reports whose columns the mathematics leaves open.

    ``U`` (N x k) has orthonormal columns; ``s`` (k,) are the singular values its columns belong to (descending),
    or None: the columns form one cluster; ``T`` (r x N) is the reading map (the joint torques ``D^T`` for E), or
    None: the rows of U themselves (contact-force components). Within each cluster of singular values that differ
    by at most :data:`ORIENT_CLUSTER` times the largest (one column, almost always), the rows of ``T U_c`` are read
    in order: each row whose part outside the directions already chosen is larger than :data:`ORIENT_ROW` times the
    largest row gives the next direction (its normalised part), and the cluster becomes ``U_c [d_1 ... d_k]``.
    So a single column is turned so that its first clearly nonzero reading is positive, and a cluster so that its
    readings form an echelon with positive leading entries. Rows of U complete a cluster that T does not separate.

    The result depends only on the subspaces (and their singular values), not on the basis given: rotating or
    flipping columns inside a cluster gives the same output. The columns' order (by singular value) is kept.
    """
    U = np.asarray(U, dtype=float)
    k = U.shape[1]
    if k == 0:
        return U.copy()
    # a reversed view (D^T[::-1]) is copied first: matmul takes BLAS only for positive strides
    R = U if T is None else np.ascontiguousarray(T, dtype=float) @ U
    if s is None:
        edges = [0, k]
    else:
        s = np.asarray(s, dtype=float)[:k]
        gapped = np.flatnonzero(s[:-1] - s[1:] > ORIENT_CLUSTER * max(float(s[0]), 1e-300)) + 1
        edges = [0, *gapped.tolist(), k]
    all_single = len(edges) == k + 1  # no cluster (almost always)
    singles = list(range(k)) if all_single else [a for a, b in zip(edges[:-1], edges[1:]) if b - a == 1]
    if singles:
        cols = np.asarray(singles)
        Ra = np.abs(R)
        Rs = Ra if all_single else Ra[:, cols]
        big = Rs.max(axis=0) if Rs.shape[0] else np.zeros(cols.size)
        first = np.argmax(Rs > ORIENT_ROW * big, axis=0)
        flip = R[first, cols] < 0
        unread = ~(big > 1e-12 * max(1.0, float(Ra.max(initial=0.0))))  # T U_j = 0: read U_j itself
        if unread.any():
            Uu = np.abs(U[:, cols[unread]])
            fu = np.argmax(Uu > ORIENT_ROW * Uu.max(axis=0), axis=0)
            flip[unread] = U[fu, cols[unread]] < 0
        if all_single:
            return U * np.where(flip, -1.0, 1.0)  # an exact negation of the flipped columns
        out = U.copy()
        out[:, cols[flip]] *= -1.0
    else:
        out = U.copy()
    for a, b in zip(edges[:-1], edges[1:]):
        if b - a > 1:
            out[:, a:b] = U[:, a:b] @ _echelon(R[:, a:b], U[:, a:b])
    return out


def _echelon(R: np.ndarray, U: np.ndarray) -> np.ndarray:
    """The k x k orthogonal O of :func:`orient_basis` for one cluster: reading rows ``R`` (r x k), then the rows of U."""
    k = R.shape[1]
    scale = float(np.sqrt(np.max(np.sum(R * R, axis=1), initial=0.0)))
    if R.shape[0] >= k and scale > 0:  # the common case: the first k rows all count (one QR, no loop)
        Qk, Rk = np.linalg.qr(R[:k].T)
        d = np.diag(Rk)
        if np.all(np.abs(d) > ORIENT_ROW * scale):
            return Qk * np.sign(d)
    dirs = np.zeros((k, k))
    got = 0
    for rows in (R, U):
        sc = float(np.sqrt(np.max(np.sum(rows * rows, axis=1), initial=0.0)))
        if not sc > 0:
            continue
        res = rows - (rows @ dirs[:, :got]) @ dirs[:, :got].T if got else rows.copy()
        i = 0
        while got < k and i < res.shape[0]:
            norms = np.sqrt(np.sum(res[i:] * res[i:], axis=1))
            hit = np.flatnonzero(norms > ORIENT_ROW * sc)
            if not hit.size:
                break
            i += int(hit[0])
            d = res[i] / norms[hit[0]]
            d -= dirs[:, :got] @ (dirs[:, :got].T @ d)  # re-orthogonalise once (modified Gram-Schmidt drifts)
            d /= np.linalg.norm(d)
            dirs[:, got] = d
            got += 1
            res[i + 1 :] -= np.outer(res[i + 1 :] @ d, d)
            i += 1
        if got == k:
            break
    if got < k:  # cannot happen for orthonormal U (its rows span R^k); keep the basis given
        return np.eye(k)
    return dirs
def _unit_free_G(grasp: Grasp) -> tuple[np.ndarray, np.ndarray, float]:
    """G about the contact centroid with moment rows divided by a length scale.

    Same null space as G (row operations only); invariant in its singular
    values under rigid motions and uniform scaling of the scene.

    Returns:
        ``(Gc, centroid, L)``.
    """
    P = grasp.points
    if grasp.models:  # other contact models: G's columns by the layout (the same row operations)
        return _unit_free_from(grasp.G, grasp)
    c, L = _centroid_scale(P)
    Gc = grasp_matrix(P, c)
    Gc[3:] /= L
    return Gc, c, L


def _centroid_scale(P: np.ndarray) -> tuple[np.ndarray, float]:
    """(contact centroid c, length scale L: the root mean square distance from c, 1 when 0) of the points P (n, 3),
    as ``np.add.reduce / n`` (what ``np.mean`` computes, the same bits, without its dispatch)."""
    n = P.shape[0]
    if not n:
        return np.zeros(3), 1.0
    c = np.add.reduce(P, axis=0) / n
    L = float(np.sqrt(np.add.reduce(np.add.reduce((P - c) ** 2, axis=1)) / n))
    return c, (L if L > 0 else 1.0)


def _unit_free_from(G: np.ndarray, grasp: Grasp) -> tuple[np.ndarray, np.ndarray, float]:
    """:func:`_unit_free_G` from the grasp matrix G (moments about the origin o) by the row operation
    ``Gc[3:] = (G[3:] - S(c - o) G[:3]) / L`` (S(p - c) = S(p - o) - S(c - o)): the same matrix to round-off, for the
    reduced route (whose G_c only decides ranks and spans subspaces), without building a second grasp matrix."""
    c, L = _centroid_scale(grasp.points)
    Gc = G.copy()
    Gc[3:] -= skew(c - grasp.origin) @ G[:3]
    Gc[3:] /= L
    return Gc, c, L


def stiffness_right_inverse(grasp: Grasp, tol: float = DEFAULT_TOL) -> np.ndarray:
    """``G_K^R = K G^T (G K G^T)^+`` (3n x 6), moments about ``grasp.origin``.

    ``-G_K^R w`` is the contact force the elastic structure itself produces
    against the wrench ``w``; it lies in R(K G^T). Computed on the unit-free
    grasp matrix and mapped back, so it is well conditioned in any units.

    The dense route's, with dense K products in the order earlier versions took them (the same bits); the reduced
    route takes :func:`_right_inverse` (K block by block), the same matrix to round-off.
    """
    return _dense_right_inverse(grasp, tol, _unit_free_G(grasp))


def _dense_right_inverse(grasp: Grasp, tol: float, unit_free: tuple[np.ndarray, np.ndarray, float],
                         T: np.ndarray | None = None) -> np.ndarray:
    """:func:`stiffness_right_inverse` from the unit-free ``(Gc, c, L)`` of :func:`_unit_free_G` (``T``: its
    :func:`_to_unit_free` when already at hand)."""
    Gc, c, L = unit_free
    K = grasp.K
    M = Gc @ K @ Gc.T
    U, s, Vt, d = rank_split(M, tol)
    inv = (Vt[: d.rank].T / s[: d.rank]) @ U[:, : d.rank].T
    return K @ Gc.T @ inv @ (_to_unit_free(grasp, c, L) if T is None else T)


def _to_unit_free(grasp: Grasp, c: np.ndarray, L: float) -> np.ndarray:
    """T (6 x 6): a wrench about the grasp origin -> the wrench about the centroid c, moments divided by L."""
    T = np.eye(6)
    T[3:, :3] = -skew(c - grasp.origin)
    T[3:] /= L
    return T


def _right_inverse(Gc: np.ndarray, T: np.ndarray, KGcT: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray, int]:
    """(G_K^R, ``(Gc K Gc^T)^+ T``, the rank of ``Gc K Gc^T``) from the unit-free ``Gc``, its map ``T``
    (:func:`_to_unit_free`) and ``K Gc^T``: ``G_K^R = K Gc^T (Gc K Gc^T)^+ T``. ``Gc K Gc^T`` is symmetric positive
    semidefinite: its eigenvalues are its singular values, its pseudo-inverse ``V diag(1/lam) V^T`` over the kept ones
    (one 6 x 6 symmetric eigenproblem, the same matrix as from the SVD to round-off)."""
    M = Gc @ KGcT
    lam, V = np.linalg.eigh(0.5 * (M + M.T))
    lam, V = lam[::-1], V[:, ::-1]  # descending; a negative eigenvalue is round-off, far below the tolerance
    d = decide(np.abs(lam), tol)
    invT = ((V[:, : d.rank] / lam[: d.rank]) @ V[:, : d.rank].T) @ T
    return KGcT @ invT, invT, d.rank


def stiffness_apply(K: np.ndarray, X: np.ndarray, blocks: np.ndarray | None = None,
                    diagonal: np.ndarray | None = None) -> np.ndarray:
    """``K @ X`` for X (3n, k), contact by contact when K is block-diagonal (``blocks`` from
    :func:`stiffness_blocks`; found here when not given): O(n k) instead of O(n^2 k). ``diagonal``: the diagonal of
    a diagonal K as a (3n, 1) column (:func:`stiffness_diagonal`), which makes the product a row scaling (the same
    numbers: each block product adds exact zeros)."""
    if diagonal is not None:
        return diagonal * X
    if blocks is None:
        blocks = stiffness_blocks(K)
    if blocks is None:
        return K @ X
    n = blocks.shape[0]
    k = X.shape[1]
    return np.matmul(blocks, X.reshape(n, 3, k)).reshape(3 * n, k)


def stiffness_diagonal(blocks: np.ndarray | None) -> np.ndarray | None:
    """The diagonal (3n, 1) of K when its 3 x 3 ``blocks`` (:func:`stiffness_blocks`) are diagonal (every
    contacts file's stiffness), else None."""
    if blocks is None:
        return None
    flat = blocks.reshape(blocks.shape[0], 9)
    if np.any(flat[:, _OFF_DIAGONAL]):
        return None
    return flat[:, ::4].reshape(-1, 1)


def _diagonal_of(K: np.ndarray) -> np.ndarray | None:
    """The diagonal (c, 1) of K when K is diagonal, else None (a grasp with other contact models: its blocks have
    the layout's sizes; a non-diagonal K is then applied as the dense matrix)."""
    d = np.diagonal(K)
    if np.count_nonzero(K) != np.count_nonzero(d):
        return None
    return d.reshape(-1, 1).copy()


_OFF_DIAGONAL = np.array([1, 2, 3, 5, 6, 7])
"""Positions of the off-diagonal entries in a flattened 3 x 3 block."""


def _equilibrium_map(grasp: Grasp, G_KR: np.ndarray, G: np.ndarray | None = None,
                     frame: tuple[np.ndarray, float] | None = None, T: np.ndarray | None = None) -> np.ndarray:
    """(12, 6): rows 0-5 map w to the unit-free residual ``T (w - G G_K^R w)``, rows 6-11 to ``T w``.

    ``T``: a wrench about the grasp origin -> the wrench about the contact centroid, moments divided by
    the length scale (as in :func:`stiffness_right_inverse`). ``G``, ``frame`` (c, L): grasp.G and the
    unit-free frame when already at hand (``T``: its :func:`_to_unit_free`).
    """
    if T is None:
        c, L = _unit_free_G(grasp)[1:] if frame is None else frame
        T = _to_unit_free(grasp, c, L)
    return np.vstack([T @ (np.eye(6) - (grasp.G if G is None else G) @ G_KR), T])


def _residual(R: np.ndarray, w) -> float:
    """Relative residual of the load w from the map of :func:`_equilibrium_map` (0 for w = 0)."""
    w = np.asarray(w, dtype=float).reshape(6)
    b, a = R[6:] @ w, R[:6] @ w
    nw = float(np.sqrt(b.dot(b)))  # np.linalg.norm of a vector (the same bits), without its dispatch
    return float(np.sqrt(a.dot(a))) / nw if nw > 0 else 0.0


def equilibrium_tolerance(grasp: Grasp, tol: float = DEFAULT_TOL, L: float | None = None) -> float:
    """Largest relative equilibrium residual counted as zero: ``max(tol, COORDINATE_PRECISION * max(1, C / L))``.

    C: largest coordinate magnitude of the contact points and the origin; L: the grasp's length scale.
    Rounding every coordinate to 9 significant digits moves the lever arms by up to about 5e-9 C.
    """
    if not grasp.n:
        return float(tol)
    if L is None:
        L = _unit_free_G(grasp)[2]
    C = max(float(np.abs(grasp.points).max()), float(np.abs(grasp.origin).max()))
    return float(max(tol, COORDINATE_PRECISION * max(1.0, C / L)))


def contact_shares(grasp: Grasp, basis: np.ndarray) -> list[ContactShare]:
    """Per-contact decomposition of an orthonormal basis of contact forces (c x k). A contact's share counts all
    its components; its directions and normal fraction are those of the force it exerts
    (:func:`powergrasp.contact_models.force_part`: a frictionless contact's along its normal, a soft contact's
    without the torsional moment)."""
    k = basis.shape[1]
    out = []
    lay = grasp.layout
    F = force_part(lay, grasp.normals, basis)[0] if not lay.uniform else None
    for i, name in enumerate(grasp.contact_names):
        Ui = basis[3 * i : 3 * i + 3] if F is None else F[i]
        energy = float(np.sum(Ui**2)) if F is None else float(np.sum(basis[lay.rows(i)] ** 2))
        if F is not None and energy > 1e-24 and float(np.sum(Ui**2)) <= 1e-24:  # a soft contact's torsion alone
            out.append(ContactShare(name, energy / k if k else 0.0, (), (), 0.0))
            continue
        share = energy / k if k else 0.0
        if energy <= 1e-24:
            out.append(ContactShare(name, 0.0, (), (), 0.0))
            continue
        W, s, _ = np.linalg.svd(Ui, full_matrices=False)
        fe = energy if F is None else float(np.sum(Ui**2))  # the force's own energy (a soft contact's: less)
        nfrac = float(np.sum((grasp.normals[i] @ Ui) ** 2) / fe)
        out.append(_share(name, share, W, s**2 / fe, nfrac))
    return out


def _share(name: str, share: float, W: np.ndarray, wts: np.ndarray, nfrac: float) -> ContactShare:
    """A contact's :class:`ContactShare` from its principal directions ``W`` (columns) and their weights ``wts``
    (each direction's sign: its largest component positive)."""
    keep = wts > 1e-9
    dirs: list[tuple[float, float, float]] = []
    for col in W[:, keep].T:
        j = int(np.argmax(np.abs(col)))
        col = col if col[j] >= 0 else -col
        dirs.append((float(col[0]), float(col[1]), float(col[2])))
    return ContactShare(name, share, tuple(dirs), tuple(float(x) for x in wts[keep]), nfrac)


def _shares_from_blocks(grasp: Grasp, blocks: np.ndarray, k: int) -> list[ContactShare]:
    """:func:`contact_shares` of a k-dimensional subspace from the diagonal 3 x 3 blocks of its projector."""
    out = []
    for i, name in enumerate(grasp.contact_names):
        lam, W = np.linalg.eigh(blocks[i])
        lam, W = np.clip(lam[::-1], 0.0, None), W[:, ::-1]
        energy = float(np.trace(blocks[i]))
        if energy <= 1e-24:
            out.append(ContactShare(name, 0.0, (), (), 0.0))
            continue
        nrm = grasp.normals[i]
        nfrac = float(nrm @ blocks[i] @ nrm / energy)
        out.append(_share(name, energy / k if k else 0.0, W, lam / energy, nfrac))
    return out


_DENSE_BASES = 600
"""Up to this many force components (3n) the lazy bases B and uncontrollable are built by the paper's dense
SVDs; above, by QR routes in O((3n)^2 (m + 6)) (the same subspaces; the uncontrollable basis is then oriented by
:func:`orient_basis` either way, so it is the same basis; B, any basis of N(Q), is not oriented)."""


def _uncontrollable_qr(Vr: np.ndarray, E: np.ndarray) -> np.ndarray:
    """:func:`_uncontrollable` as the orthogonal complement of ``R(Gc^T) + R(E)`` (orthonormal columns
    ``[Vr^T, E]``): the last columns of a complete QR."""
    Y = np.hstack([Vr.T, E])
    Qf = np.linalg.qr(Y, mode="complete")[0]
    return Qf[:, Y.shape[1]:].copy()


def _null_Q_reduced(A: np.ndarray, red: dict) -> np.ndarray:
    """:func:`_null_Q` from the reduced route's pieces (see :func:`_fast_parts`): the orthonormal basis
    ``[[A^T W, 0], [I, 0], [M, N]] diag(L^-T, I)`` of N(Qn), mapped to N(Q) by the column scales of Q."""
    W, Mx, Nw, scale = red["W"], red["Mx"], red["Nw"], red["scale"]
    g, m, kn = A.shape[1], W.shape[1], Nw.shape[1]
    Lc = np.linalg.cholesky(W.T @ W + np.eye(m) + Mx.T @ Mx)  # S11 = L L^T
    Z = np.zeros((g + m + 6, m + kn))
    Z[:g, :m] = A.T @ W
    Z[g : g + m, :m] = np.eye(m)
    Z[g + m :, :m] = Mx
    Z[:, :m] = np.linalg.solve(Lc, Z[:, :m].T).T
    Z[g + m :, m:] = Nw
    full_scale = np.concatenate([np.linalg.norm(A, axis=0), scale])
    inv_scale = np.where(full_scale > 0, 1.0 / np.where(full_scale > 0, full_scale, 1.0), 1.0)
    return Z * inv_scale[:, None]


def _empty(rows: int, tol: float) -> tuple[np.ndarray, RankDecision]:
    """An empty basis of contact forces (``rows`` = c x 0) and its rank decision."""
    return np.zeros((rows, 0)), RankDecision(0, tol, np.zeros(0), float("inf"))


def _internal_forces(grasp: Grasp, tol: float,
                     unit_free: tuple[np.ndarray, np.ndarray, float] | None = None
                     ) -> tuple[np.ndarray, RankDecision, np.ndarray]:
    """(A, the rank decision of G, N(G^T)): A is an orthonormal basis of N(G) (the internal forces, g columns),
    from the unit-free G (same null space; ``unit_free``: :func:`_unit_free_G` when already at hand); N(G^T)
    (6 x (6 - rank G)) are the wrenches no contact force produces, N(Gc^T) mapped back to wrenches about the grasp
    origin."""
    Gc, c, L = _unit_free_G(grasp) if unit_free is None else unit_free
    U_G, _, Vt_G, dG = rank_split(Gc, tol)
    A = Vt_G[dG.rank:].T.copy()
    return A, dG, _wrench_null(U_G[:, dG.rank:], c, L, grasp.origin)


def _wrench_null(Wn: np.ndarray, c: np.ndarray, L: float, origin: np.ndarray) -> np.ndarray:
    """N(G^T) (6 x (6 - rank G)) about the grasp origin from N(Gc^T) (``Wn``, unit-free, about the centroid c)."""
    if not Wn.size:
        return Wn
    T = np.eye(6)  # unit-free wrench about c -> wrench about o (force; moment)
    T[3:, 3:] *= L
    T[3:, :3] = skew(c - origin)
    # Directions in wrench space orthogonal to R(G): N(G^T) = T^{-T} N(Gc^T)
    Wn_o = np.linalg.solve(T.T, Wn) if Wn.size else Wn
    if Wn_o.size:
        Wn_o = range_basis(Wn_o, 1e-12)[0]
    return Wn_o


def _null_Q(Q: np.ndarray, tol: float) -> tuple[np.ndarray, RankDecision]:
    """(B, its rank decision): a basis of N(Q), the rank decided on unit-norm columns of Q."""
    Qn, scale = normalize_columns(Q)
    Bn, dQ = null_basis(Qn, tol)
    # N(Q) = diag(1/scale) N(Qn) on columns with nonzero scale; zero columns are free.
    with np.errstate(divide="ignore"):
        inv_scale = np.where(scale > 0, 1.0 / np.where(scale > 0, scale, 1.0), 1.0)
    return Bn * inv_scale[:, None], dQ


def _controllable(A: np.ndarray, B1: np.ndarray, tol: float) -> tuple[np.ndarray, RankDecision]:
    """(E, its rank decision): a basis of R(A B1), the controllable internal forces (h columns).

    B1 = rows of the orthonormal N(Qn) basis (A's columns have unit norm, so no rescaling): its singular values
    are at most 1 and are compared with 1, so that B1 = 0 up to round-off gives h = 0. A B1 has orthonormal A,
    so its singular values are those of B1 (unit-free once Qn was).
    """
    if not (A.shape[1] and B1.shape[1]):
        return _empty(A.shape[0], tol)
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
    return range_basis(Mcheck, tol, ref=1.0) if Mcheck.size else _empty(n3, tol)


def _uncontrollable(A: np.ndarray, E: np.ndarray) -> np.ndarray:
    """An orthonormal basis of R(A) minus R(E) (g - h columns): the internal forces the hand cannot control."""
    g, h = A.shape[1], E.shape[1]
    if g - h <= 0:
        return np.zeros((A.shape[0], 0))
    Uu, _, _ = np.linalg.svd(A - E @ (E.T @ A), full_matrices=False)
    return Uu[:, : g - h].copy()


@dataclass
class _Parts:
    """What :func:`analyze` computes, by either route."""

    E: np.ndarray
    E_check: np.ndarray | None  # None: deferred (decisions["E_check"] pending)
    G_KR: np.ndarray
    q: int
    g: int
    decisions: dict
    lazy: dict
    G: np.ndarray
    frame: tuple[np.ndarray, float]
    reduced: dict | None = None
    agrees: bool | None = None  # E_agrees shown without E' (which is then built on access); None: from E and E'
    T: np.ndarray | None = None  # _to_unit_free(grasp, *frame)
    tail: tuple | None = None  # analyze's (t_hat, tau_hat, equilibrium map, residual, tolerance, every load in range)


_Q_GUARD = 1e-5
"""The reduced route decides rank Q = 3n only when sigma_min(Qn) > _Q_GUARD sigma_max(Qn) (its singular values
come from a Gram matrix, accurate to ~1e-8 sigma_max); closer calls go to the dense SVD of Q."""


_G_GAP = 1e3
"""The reduced route takes rank G as decided only when its gap is at least this (always, unless a contact sits
within ~1e-6 of the singular configuration); otherwise the dense route decides every rank."""


def _rank_Q(Vr: np.ndarray, Dn: np.ndarray, Gn: np.ndarray, tol: float) -> RankDecision | None:
    """The rank decision of ``Qn = [A, -Dn, Gn]`` (unit columns) without A: singular values from
    ``Qn Qn^T = I - Vr^T Vr + Dn Dn^T + Gn Gn^T`` (A A^T = I - Vr^T Vr, Vr: orthonormal rows spanning R(Gc^T)),
    the identity plus a rank-k update (k = rank G + m + 6): its eigenvalues are 1 (3n - k times) and those of
    ``I + R S R^T`` (k x k, ``Y = [Vr^T, Dn, Gn]``, ``Y^T Y = R^T R``, ``S = diag(-I, I, I)``).

    In exact arithmetic R(A) + R(K G^T) = R^3n (K > 0: K G^T x in N(G) forces x^T G K G^T x = 0), so rank Q = 3n
    and ``q = g + m + 6 - 3n = m + 6 - rank G``. Returns None when the smallest singular value is too close
    to the tolerance for this O(n k^2) route to decide (see :data:`_Q_GUARD`).
    """
    n3 = Vr.shape[1]
    s = _Q_singular_values(Vr, Dn, Gn)
    if not s[-1] > _Q_GUARD * s[0]:
        return None
    d = decide(s, tol)
    return d if d.rank == n3 else None


def _Q_singular_values(Vr: np.ndarray, Dn: np.ndarray, Gn: np.ndarray) -> np.ndarray:
    """The 3n singular values (descending) of ``Qn = [A, -Dn, Gn]`` from the eigenvalues of ``I + Y S Y^T``
    (:func:`_rank_Q`); with ``Dn`` of no columns, those of ``[A, Gn]``."""
    n3 = Vr.shape[1]
    Y = np.hstack([Vr.T, Dn, Gn])
    k = Y.shape[1]
    sign = np.ones(k)
    sign[: Vr.shape[0]] = -1.0
    if 2 * k < n3:
        lam_y, V = np.linalg.eigh(Y.T @ Y)
        R = np.sqrt(np.clip(lam_y, 0.0, None))[:, None] * V.T
        lam = np.concatenate([np.linalg.eigvalsh(np.eye(k) + (R * sign) @ R.T), np.ones(n3 - k)])
    else:
        lam = np.linalg.eigvalsh(np.eye(n3) + (Y * sign) @ Y.T)
    return np.sqrt(np.clip(np.sort(lam)[::-1], 0.0, None))


def _Q_decision(Vr: np.ndarray, Dn: np.ndarray, Gn: np.ndarray, tol: float) -> RankDecision:
    """The rank decision of Qn with all its singular values (a deferred entry of ``Analysis.decisions``)."""
    with blas_threads(Dn.shape[0] * (Dn.shape[1] + 12) ** 2):
        return decide(_Q_singular_values(Vr, Dn, Gn), tol)


def _rank_Q_certified(Vr: np.ndarray, Gn: np.ndarray, columns: int, tol: float) -> bool:
    """Whether :func:`_rank_Q` would decide rank Q = 3n, shown without the (3n)^2 eigenproblem of ``Qn Qn^T``.

    ``Qn Qn^T = A A^T + Dn Dn^T + Gn Gn^T >= A A^T + Gn Gn^T``, whose eigenvalues come from a (rank G + 6)-sized
    problem (:func:`_Q_singular_values` without Dn), so ``s_min(Qn) >= s_min([A, Gn])``; and ``s_max(Qn)^2 <=
    ||Qn||_F^2 = columns`` (its nonzero columns have unit norm). When ``s_min([A, Gn])`` exceeds twice the guard
    and the tolerance times ``sqrt(columns)``, :func:`_rank_Q` passes its guard and decides rank 3n (its own
    eigenvalues are accurate to ~1e-16 s_max^2 / s_min far inside the factor 2).

    ``s_min([A, Gn])`` is first bounded from below in O(n) (:func:`_AGn_lower_bound`, no eigenproblem of the
    rank G + 6 columns); only when that bound does not clear the threshold is it computed."""
    need = 2.0 * max(_Q_GUARD, tol) * np.sqrt(columns)
    if _AGn_lower_bound(Vr, Gn) > need:
        return True
    lo = float(_Q_singular_values(Vr, Gn[:, :0], Gn)[-1])
    return lo > need


def _AGn_lower_bound(Vr: np.ndarray, Gn: np.ndarray) -> float:
    """A lower bound of ``s_min([A, Gn])`` (the 3n-th singular value; A: orthonormal basis of N(Gc), Vr: orthonormal
    rows spanning its complement) from the r x 6 block ``B = Vr Gn`` alone.

    A unit x = A a + Vr^T b (|a|^2 + |b|^2 = 1) has ``x^T (A A^T + Gn Gn^T) x = |a|^2 + |C^T a + B^T b|^2``
    (C = A^T Gn) ``>= t^2 + max(0, sigma u - c t)^2`` with t = |a|, u = |b|, sigma = s_r(B) (its smallest of r
    singular values: |B^T b| >= sigma u) and c >= ||C||_2. Where sigma u >= c t this is the quadratic form of
    ``[[1 + c^2, -c sigma], [-c sigma, sigma^2]]``, at least its smaller eigenvalue ``sigma^2 / lam_max`` (the
    determinant is sigma^2); where sigma u < c t it is at least t^2 > sigma^2 / (sigma^2 + c^2), the form's value on
    the line sigma u = c t, again at least that eigenvalue. With ``c^2 = ||C||_F^2 = ||Gn||_F^2 - ||B||_F^2`` (A and
    Vr^T together are orthogonal; a larger c only lowers the bound). 0 when r = 0."""
    r = Vr.shape[0]
    if r == 0:
        return 0.0
    B = Vr @ Gn
    if r > B.shape[1]:
        return 0.0
    nB = float(np.vdot(B, B))
    # sigma^2: the smallest eigenvalue of B B^T (r x r), less its round-off (a few eps ||B||_F^2)
    sigma2 = max(0.0, float(np.linalg.eigvalsh(B @ B.T)[0]) - 1e-13 * nB)
    gg = float(np.vdot(Gn, Gn))
    c2 = max(0.0, gg - nB) + 2.3e-16 * Gn.shape[0] * gg  # rounded up by the error bound of the two sums
    tr = 1.0 + c2 + sigma2
    lam_max = 0.5 * (tr + np.sqrt(max(tr * tr - 4.0 * sigma2, 0.0)))
    return max(0.0, float(np.sqrt(sigma2 / lam_max)) * (1.0 - 1e-10))


def _agreement_certified(s: np.ndarray, h: int, W: np.ndarray, Mx: np.ndarray, tol: float) -> bool:
    """Whether E' (:func:`_fast_check`, from the SVD of W) would have h columns and agree with E (sin <= 1e-6),
    shown from the singular values ``s`` of ``W L^-T`` that E came from, without the SVD of W.

    ``W = (W L^-T) L^T`` with ``L L^T = S11 = W^T W + I + M^T M >= I``: ``s_i(W) >= s_i(W L^-T)`` and
    ``s_i(W) <= s_i(W L^-T) ||L||``, ``||L||^2 <= 1 + ||W||_F^2 + ||M||_F^2``. So rank W is decided as h when
    ``s_h`` clears the tolerance and ``s_{h+1} ||L||`` (plus round-off) stays well below it. R(W L^-T) = R(W):
    both bases span R(W) to round-off over the gap, which ``s_h >= 1e-6`` keeps below 1e-8 (the test is 1e-6)."""
    if h and not s[h - 1] > max(1e-6, 1.01 * tol):
        return False
    if h == s.size:
        return True
    norm_L = np.sqrt(1.0 + float(np.sum(W * W)) + float(np.sum(Mx * Mx)))
    return bool(s[h] * norm_L + 1e-14 * norm_L < 0.5 * tol)


def _fast_check(red: dict) -> tuple[np.ndarray, RankDecision]:
    """(E', its rank decision) of the reduced route: the range of ``W = (I - P) Dn`` (oriented), computed once."""
    got = red.get("result")
    if got is None:
        W = red["W"]
        with blas_threads(W.shape[0] * (W.shape[1] + 12) ** 2):
            Uw, sw = left_singular(W, red["Vr"], gram=1)
            dE2 = decide(sw, red["tol"], ref=1.0)
            got = red["result"] = (_oriented(Uw[:, : dE2.rank], dE2, red["D"]), dE2)
    return got


def _check_decision(red: dict) -> RankDecision:
    return _fast_check(red)[1]


class _Decisions(dict):
    """``Analysis.decisions``: the rank decisions (and N(G^T)) by name. An entry given as pending, a module function
    and its arguments, is computed on first access (by key, ``get``, ``in`` or any iteration): the full singular
    values of a large Q and of E' cost more than the rest of the analysis and no kernel reads them."""

    def __init__(self, ready: dict, pending: dict | None = None) -> None:
        super().__init__(ready)
        self._pending = dict(pending or {})

    def __missing__(self, key):
        job = self._pending.pop(key, None)
        if job is None:
            raise KeyError(key)
        value = job[0](*job[1])
        self[key] = value
        return value

    def _resolve(self) -> None:
        for key in list(self._pending):
            self.__missing__(key)

    def __contains__(self, key) -> bool:
        return super().__contains__(key) or key in self._pending

    def get(self, key, default=None):
        return self[key] if key in self else default

    def __iter__(self):
        self._resolve()
        return super().__iter__()

    def __len__(self) -> int:
        return super().__len__() + len(self._pending)

    def keys(self):
        self._resolve()
        return super().keys()

    def values(self):
        self._resolve()
        return super().values()

    def items(self):
        self._resolve()
        return super().items()


def _row_space(grasp: Grasp, rank_G: int) -> np.ndarray:
    """Orthonormal rows (rank G x 3n) spanning R(Gc^T) = N(G)^perp (the unit-free G: same null space)."""
    Gc = _unit_free_G(grasp)[0]
    return np.linalg.svd(Gc, full_matrices=False)[2][:rank_G]


def _oriented(U: np.ndarray, d: RankDecision, D: np.ndarray) -> np.ndarray:
    """A basis of controllable internal forces (left singular vectors, decision ``d``) under :func:`orient_basis`,
    read through the joint torques ``D^T`` from the last joint to the first (``D^T`` is one-to-one on
    R((I - G_K^R G) K D): every controllable internal force needs some torque). So a column's torque at the last
    joint it clearly drives is positive; the bundled examples keep the signs earlier versions printed (fig. 1's
    ``y0 = -11.9``)."""
    return orient_basis(U, d.singular_values[: U.shape[1]], D.T[::-1])


def _fast_parts(grasp: Grasp, tol: float) -> _Parts | None:
    """E, E', G_K^R and every rank decision in O(n (m + 6)^2) time and O(n (m + 6)) memory, or None when the
    reduced route cannot decide as the dense one would (then :func:`_dense_parts` answers).

    N(Q) without Q (``Qn = [A, -Dn, Gn]``, the unit columns of Q; P = G_K^R G, the projector onto R(K G^T)
    along N(G)): ``A x1 - Dn x2 + Gn x3 = 0`` splits into ``A x1 = W x2`` with ``W = (I - P) Dn`` (in N(G))
    and ``Gn x3 = P Dn x2``, so N(Qn) is spanned by the columns of ``Z = [[A^T W, 0], [I, 0], [M, N]]``
    (``M = Gn^+ P Dn``, N: orthonormal basis of N(Gn), orthogonal to the columns of M) and ``Z^T Z = diag(S11, I)``
    with ``S11 = W^T W + I + M^T M``. For the orthonormal basis B of N(Qn) the paper's ``A B1`` has
    ``(A B1)(A B1)^T = W S11^-1 W^T``: E (its left singular vectors) and the singular values of the E decision
    are those of ``W L^-T`` (``S11 = L L^T``; m values, then 6 - rank G zeros for the columns of N). With
    ``T = I + M^T M`` (S11 = W^T W + T) and ``Z = W T^-1/2``, ``W S11^-1 W^T = Z (Z^T Z + I)^-1 Z^T``: the left
    singular vectors of Z with ``s = s_Z / sqrt(1 + s_Z^2)`` (no Cholesky factor, no triangular solve; T^-1/2 from
    the 6 x 6 eigenproblem of M M^T). E' is the range of W itself (:func:`_E_check`'s matrix). Both are then
    oriented as the dense route orients them. The full singular values of Q and E' (with its decision) are
    deferred when :func:`_rank_Q_certified` and :func:`_agreement_certified` show what they decide (for any number
    of joints: at a dozen contacts each LAPACK call avoided is a tenth of the analysis). Small matrices take the
    column Gram too (``left_singular(..., gram=1)``: one m x m eigenproblem instead of an SVD, the SVD where the
    Gram would lose digits).
    """
    n, m = grasp.n, grasp.m
    n3 = grasp.c  # the force components (3n for point contacts; other models: the layout's)
    if n < 3:
        return None
    G = grasp.G
    Gc, c, L = _unit_free_from(G, grasp)
    U_G, sG, Vt_G = np.linalg.svd(Gc, full_matrices=False)
    dG = decide(sG, tol)
    r = dG.rank
    if dG.gap < _G_GAP:
        return None  # a near-tolerance rank of G: the dense route decides every later rank exactly as it always did
    Vr = Vt_G[:r]
    g = n3 - r
    Wn_o = _wrench_null(U_G[:, r:], c, L, grasp.origin)
    K = grasp.K
    if grasp.models:  # blocks of the layout's sizes: K as a row scaling when diagonal, else as the matrix
        Kb, Kd = None, _diagonal_of(K)
    else:  # a point grasp's 3 x 3 blocks
        Kb = stiffness_blocks(K)
        Kd = stiffness_diagonal(Kb)
    T_uf = _to_unit_free(grasp, c, L)
    G_KR, invT, rank_M = _right_inverse(Gc, T_uf, stiffness_apply(K, Gc.T, Kb, Kd), tol)
    if rank_M != r:
        return None
    Dn, sD = normalize_columns(stiffness_apply(K, grasp.D, Kb, Kd))
    Gn, sgn0 = normalize_columns(stiffness_apply(K, G.T, Kb, Kd))
    # the full singular values of Q and E' (with its decision) only on access, where certificates show what they decide
    pending: dict = {}
    if _rank_Q_certified(Vr, Gn, g + int(np.count_nonzero(sD)) + int(np.count_nonzero(sgn0)), tol):
        pending["Q"] = (_Q_decision, (Vr, Dn, Gn, tol))
        rank_Q = n3
    else:
        dQ = _rank_Q(Vr, Dn, Gn, tol)
        if dQ is None:
            return None
        rank_Q = dQ.rank
    sgn = np.where(sgn0 > 0, sgn0, 1.0)  # a zero column of K G^T: Gn = K Gc^T T_o^T diag(1/sgn) still holds
    q = g + m + 6 - rank_Q
    GDn = G @ Dn
    W = Dn - G_KR @ GDn  # (I - P) Dn
    W = W - Vr.T @ (Vr @ W)  # only the component inside N(G) (removes round-off leaking out of R(A))
    D = grasp.D
    check = {"W": W, "Vr": Vr, "D": D, "tol": tol}
    if q and m:
        # M = Gn^+ P Dn: P Dn = K Gc^T y (y = (Gc K Gc^T)^+ T G Dn) and Gn = K Gc^T T_o^T diag(1/sgn) (G = T_o Gc),
        # so Gn x3 = P Dn x2 for x3 = diag(sgn) T_o^-T y + N(Gn), N(Gn) = diag(sgn) T_o^-T N(Gc^T); M: orthogonal to it.
        To_invT = T_uf.T  # T_o^-1 is the map to the unit-free wrench
        Mx = sgn[:, None] * (To_invT @ (invT @ GDn))
        if r < 6:
            Nw = np.linalg.qr(sgn[:, None] * (To_invT @ U_G[:, r:]))[0]
            Mx = Mx - Nw @ (Nw.T @ Mx)
        else:
            Nw = np.zeros((6, 0))
        # W L^-T (S11 = L L^T) has the left singular vectors of Z = W T^-1/2 (T = I + M^T M: S11 = W^T W + T), and
        # s = sz / sqrt(1 + sz^2): W S11^-1 W^T = Z (Z^T Z + I)^-1 Z^T. T^-1/2 from the (6 x 6) eigenproblem of M M^T.
        lam_m, Qm = np.linalg.eigh(Mx @ Mx.T)
        root = np.sqrt(1.0 + np.clip(lam_m, 0.0, None))
        Z = W - ((W @ Mx.T) @ Qm / (root * (1.0 + root))) @ (Qm.T @ Mx)
        U, sz = left_singular(Z, Vr, gram=1)
        s = sz / np.sqrt(1.0 + sz * sz)
        reduced = {"W": W, "Mx": Mx, "Nw": Nw, "scale": np.concatenate([sD, sgn0])}
    else:
        U, s, Mx = np.zeros((n3, 0)), np.zeros(0), np.zeros((6, m))
        reduced = None
    if q:
        s_all = np.zeros(min(n3, q))
        s_all[: min(s.size, s_all.size)] = s[: s_all.size]
        dE = decide(s_all, tol, ref=1.0)
        E = U[:, : dE.rank]
    else:
        E, dE = _empty(n3, tol)
    ready = {"G": dG, "wrench_null": Wn_o, "E": dE}
    if "Q" not in pending:
        ready["Q"] = dQ
    lazy: dict = {}
    if q and _agreement_certified(s, dE.rank, W, Mx, tol):
        pending["E_check"] = (_check_decision, (check,))
        agrees = True
    elif m:
        lazy["E_check"], ready["E_check"] = _fast_check(check)
        agrees = None
    else:
        lazy["E_check"], ready["E_check"] = _empty(n3, tol)
        agrees = None
    if "E_check" in pending:
        reduced = {**(reduced or {}), "check": check}
    return _Parts(E=_oriented(E, dE, D), E_check=lazy.pop("E_check", None), G_KR=G_KR, q=q, g=g,
                  decisions=_Decisions(ready, pending), lazy=lazy, G=G, frame=(c, L), reduced=reduced, agrees=agrees,
                  T=T_uf)


def _compiled_parts(grasp: Grasp, tol: float, kernels: Kernels) -> _Parts | None:
    """:func:`_fast_parts` and :func:`analyze`'s tail from a backend's one-call kernel (``reduced_analysis``, the
    common case of a point-contact grasp with diagonal K), or None where the backend declines (then the Python route
    answers). The same decisions, deferred entries and lazily built members as :func:`_fast_parts` gives there."""
    if grasp.models:  # (the kernel sees no contact models; it declines the other cases itself)
        return None
    kd = _diagonal_of(grasp.K)
    if kd is None:
        return None
    G = grasp.G
    load = grasp.load
    w = np.zeros(6) if load is None else np.asarray(load, dtype=float)
    out = kernels.reduced_analysis(G, grasp.points, grasp.origin, kd, grasp.D, w, tol,
                                   (_G_GAP, _Q_GUARD, ORIENT_CLUSTER, ORIENT_ROW, COORDINATE_PRECISION, GRAM_GUARD))
    if out is None:
        return None
    (r, gap_G, q, sG, Vr, G_KR, T, Dn, sD, Gn, sgn0, W, Mx, s_E, h, gap_E, E, c, L, t_hat, tau_hat, eq, res, eq_tol,
     all_loads) = out
    check = {"W": W, "Vr": Vr, "D": grasp.D, "tol": tol}
    ready = {"G": RankDecision(int(r), tol, sG, float(gap_G)), "wrench_null": np.zeros((6, 0)),
             "E": RankDecision(int(h), tol, s_E, float(gap_E))}
    pending = {"Q": (_Q_decision, (Vr, Dn, Gn, tol)), "E_check": (_check_decision, (check,))}
    reduced = {"W": W, "Mx": Mx, "Nw": np.zeros((6, 0)), "scale": np.concatenate([sD, sgn0]), "check": check}
    tail = ((None, None, eq, None, float(eq_tol), bool(all_loads)) if load is None
            else (t_hat, tau_hat, eq, float(res), float(eq_tol), bool(all_loads)))
    return _Parts(E=E, E_check=None, G_KR=G_KR, q=int(q), g=grasp.c - int(r), decisions=_Decisions(ready, pending),
                  lazy={}, G=G, frame=(c, float(L)), reduced=reduced, agrees=True, T=T, tail=tail)


def _dense_parts(grasp: Grasp, tol: float) -> _Parts:
    """The paper's route, dense: A = N(G), B = N(Q) with the full Q, E = R(A B1), E' = R((I - G_K^R G) K D)."""
    K, D = grasp.K, grasp.D
    G = grasp.G
    unit_free = _unit_free_G(grasp)
    A, dG, Wn_o = _internal_forces(grasp, tol, unit_free)
    g = A.shape[1]
    KD = K @ D
    Q = np.hstack([A, -KD, K @ G.T])
    B, dQ = _null_Q(Q, tol)
    E, dE = _controllable(A, B[:g], tol)
    _, c, L = unit_free
    T_uf = _to_unit_free(grasp, c, L)
    G_KR = _dense_right_inverse(grasp, tol, unit_free, T_uf)
    E_check, dE2 = _E_check(A, G_KR, G, KD, tol)
    decisions = {"G": dG, "wrench_null": Wn_o, "Q": dQ, "E": dE, "E_check": dE2}
    return _Parts(E=_oriented(E, dE, D), E_check=_oriented(E_check, dE2, D), G_KR=G_KR, q=B.shape[1], g=g,
                  decisions=decisions, lazy={"A": A, "Q": Q, "B": B}, G=G, frame=(c, L), T=T_uf)


DENSE_CONTACTS = 16
"""Up to this many contacts :func:`analyze` takes the paper's dense route by default: bit for bit the numbers earlier
versions computed (up to the sign rule of :func:`orient_basis`, an exact negation), which matters where a trajectory
is compared at round-off (two kernel backends stepping the same controller: with the reduced route's E, equal to this
one's to round-off, the fig. 6 gradient controller at zeta = 1e5 reduces one step more in numba than in numpy). The
reduced route (``dense=False``) is about twice as fast at this size (fewer and smaller LAPACK calls, E' deferred):
callers that analyse many grasps (``powergrasp batch``) ask for it; its numbers agree with these to round-off."""


def analyze(grasp: Grasp, tol: float = DEFAULT_TOL, *, dense: bool | None = None,
            kernels: Kernels | None = None) -> Analysis:
    """Analyse the internal forces of a grasp (paper, Section 3).

    The steps, each in the paper's symbols: A = N(G) (:func:`_internal_forces`), B = N(Q) with
    ``Q = [A, -K D, K G^T]`` (:func:`_null_Q`), E = R(A B1) (:func:`_controllable`), its cross-check
    E' (:func:`_E_check`), the uncontrollable rest (:func:`_uncontrollable`) and the particular solution
    ``t_hat = -G_K^R w`` of the grasp's load.

    By default the same subspaces, ranks and rank decisions come from a reduced route in O(n (m + 6)^2) time
    and O(n (m + 6)) memory (:func:`_fast_parts`: K applied contact by contact, N(Q) parametrised by the joint
    motions, never a (3n)^2 array); A, Q, B and the uncontrollable basis are then built on first access. Grasps of
    at most :data:`DENSE_CONTACTS` contacts take the dense route unless ``dense=False``; ``dense=True`` takes it
    at any size (as does any grasp the reduced route cannot decide as it would). Either way E, E' and the
    uncontrollable basis are oriented by :func:`orient_basis` (E and E' read through the joint torques D^T), so
    both routes report the same bases (to round-off).

    Args:
        grasp: The grasp.
        tol: Relative tolerance of every rank decision (singular values
            ``<= tol * s_max`` count as zero), applied to unit-free matrices.
        dense: ``True``: the dense route; ``False``: the reduced route (where it can decide); ``None``: by size.
        kernels: A backend's kernels (:func:`powergrasp.backend.kernels`): the reduced route then takes the
            backend's one-call form where it answers (the compiled backend, in the common case; the same numbers to
            round-off, several times faster); ``None`` (default): the route's numpy form.

    Returns:
        An :class:`Analysis`.
    """
    if not (0 < tol < 1):
        raise ValueError(f"tol must lie in (0, 1), got {tol}")
    n3, m = grasp.c, grasp.m
    if dense is None:
        dense = grasp.n <= DENSE_CONTACTS
    with blas_threads(n3 * (m + 12) ** 2 + (n3**3 if dense else 0)):
        parts = None
        if not dense:
            parts = None if kernels is None else _compiled_parts(grasp, tol, kernels)
            if parts is None:
                parts = _fast_parts(grasp, tol)
        if parts is None:
            parts = _dense_parts(grasp, tol)
        E, E_check, G_KR = parts.E, parts.E_check, parts.G_KR
        if E_check is None:  # deferred: the agreement was shown without E' (_agreement_certified)
            sin_angle, agrees = _LAZY, parts.agrees
        else:
            sin_angle = float(subspace_sin(E, E_check))
            agrees = E.shape[1] == E_check.shape[1] and sin_angle <= 1e-6

        all_loads = None
        if parts.tail is not None:
            t_hat, tau_hat, eq_map, resid, eq_tol, all_loads = parts.tail
        else:
            t_hat = tau_hat = None
            if grasp.load is not None:
                t_hat = -G_KR @ np.asarray(grasp.load, dtype=float)
                tau_hat = grasp.D.T @ t_hat
            eq_map = _equilibrium_map(grasp, G_KR, parts.G, parts.frame, parts.T)
            resid = None if grasp.load is None else _residual(eq_map, grasp.load)
            eq_tol = equilibrium_tolerance(grasp, tol, parts.frame[1])

    for M in (E, E_check, G_KR, eq_map, *parts.lazy.values()):
        if M is not None:
            M.setflags(write=False)
    dG = parts.decisions["G"]
    lazy = parts.lazy
    return Analysis(
        grasp=grasp, tol=tol, G=parts.G, A=lazy.get("A", _LAZY), Q=lazy.get("Q", _LAZY), B=lazy.get("B", _LAZY),
        E=E, E_check=_LAZY if E_check is None else E_check, uncontrollable=_LAZY, G_KR=G_KR,
        rank_G=dG.rank, g=parts.g, q=parts.q, h=E.shape[1], E_agrees=bool(agrees), E_angle_sin=sin_angle,
        decisions=parts.decisions, particular_forces=t_hat, particular_torques=tau_hat, load_residual=resid,
        equilibrium_tol=eq_tol, _equilibrium_map=eq_map, _reduced=parts.reduced, _all_loads=all_loads,
    )
