"""Numerical linear algebra on subspaces, with explicit relative rank tolerances.

Every rank decision in powergrasp goes through :func:`rank_split`: singular
values ``s_i > tol * s_max`` count as nonzero. Bases are orthonormal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .blas import qr_pivots

__all__ = [
    "RankDecision",
    "rank_split",
    "range_basis",
    "null_basis",
    "normalize_columns",
    "subspace_sin",
    "skew",
    "readable_basis",
    "decide",
    "stiffness_blocks",
    "left_singular",
]


@dataclass(frozen=True)
class RankDecision:
    """Outcome of a rank decision by SVD.

    Attributes:
        rank: Number of singular values above ``tol * s_max``.
        tol: Relative tolerance used.
        singular_values: All singular values, descending.
        gap: Ratio (smallest kept)/(largest dropped) singular value; ``inf``
            when nothing was dropped or everything was. A large gap means the
            decision is robust to the choice of tolerance.
    """

    rank: int
    tol: float
    singular_values: np.ndarray
    gap: float


def decide(s: np.ndarray, tol: float, ref: float | None = None) -> RankDecision:
    """The rank decision on singular values ``s`` (descending): ``s_i > tol * (ref or s_max)``, and its gap."""
    if s.size == 0 or s[0] == 0.0:
        return RankDecision(0, tol, s, float("inf"))
    r = int(np.count_nonzero(s > tol * (s[0] if ref is None else ref)))
    if 0 < r < s.size:
        gap = float(s[r - 1] / s[r]) if s[r] > 0 else float("inf")
    else:
        gap = float("inf")
    return RankDecision(r, tol, s, gap)


def rank_split(M: np.ndarray, tol: float, ref: float | None = None):
    """Full SVD of ``M`` and the rank decision.

    ``ref`` (optional) is the scale the singular values are compared with
    (``s > tol * ref``) instead of the largest one: for a matrix whose entries
    have a known natural size (products of orthonormal bases), so that a
    matrix that is zero up to round-off gets rank 0, not the rank of its noise.

    Returns:
        ``(U, s, Vt, decision)`` as from :func:`numpy.linalg.svd` with
        ``full_matrices=True``.
    """
    M = np.atleast_2d(np.asarray(M, dtype=float))
    if M.size == 0:
        U = np.eye(M.shape[0])
        Vt = np.eye(M.shape[1])
        return U, np.zeros(0), Vt, RankDecision(0, tol, np.zeros(0), float("inf"))
    U, s, Vt = np.linalg.svd(M, full_matrices=True)
    return U, s, Vt, decide(s, tol, ref)


def range_basis(M: np.ndarray, tol: float, ref: float | None = None,
                thin: bool = False) -> tuple[np.ndarray, RankDecision]:
    """Orthonormal basis of the range of ``M`` (columns) and the rank decision (``ref``: see :func:`rank_split`).

    ``thin``: from the thin SVD (a tall ``M`` never builds a square factor). Its columns span the same range but
    may differ from the full SVD's in sign (LAPACK takes another path), so callers whose basis is reported without
    a canonical orientation (:func:`powergrasp.analysis.orient_basis`) keep the full one.
    """
    if not thin:
        U, _, _, d = rank_split(M, tol, ref)
        return U[:, : d.rank].copy(), d
    M = np.atleast_2d(np.asarray(M, dtype=float))
    if M.size == 0:
        return np.zeros((M.shape[0], 0)), RankDecision(0, tol, np.zeros(0), float("inf"))
    U, s, _ = np.linalg.svd(M, full_matrices=False)
    d = decide(s, tol, ref)
    return U[:, : d.rank].copy(), d


GRAM_COLUMNS = 64
"""From this many columns on :func:`left_singular` takes a symmetric eigenproblem instead of the SVD."""

GRAM_GUARD = 1e-2
""":func:`left_singular` keeps the eigenproblem's answer only when every singular value it finds is above this
times the largest (then the vectors and values agree with the SVD's to ~1e-12); otherwise the SVD answers."""


def left_singular(M: np.ndarray, outside: np.ndarray | None = None,
                  gram: int = GRAM_COLUMNS) -> tuple[np.ndarray, np.ndarray]:
    """``(U, s)`` of the thin SVD ``M = U diag(s) V^T`` (s: the k = min(N, m) singular values, descending; U: a
    column per singular value at least up to the last nonzero one), in about half the time of the SVD for many
    columns.

    Up to :data:`GRAM_COLUMNS` columns, ``np.linalg.svd(M, full_matrices=False)``. Beyond, from the eigenproblem of
    a Gram matrix (a symmetric eigensolver costs less than half an SVD with its right vectors): with ``outside``
    (r x N, orthonormal rows with ``outside @ M = 0`` up to round-off, e.g. R(G^T) for forces inside N(G)) and
    more columns than ``N - r``, of ``C C^T`` with ``C = A^T M`` (A: orthonormal basis of the complement, as
    Householder reflectors, :class:`_Reflectors`; the eigenvectors are orthonormal, U = A U_C, and the last
    ``k - (N - r)`` singular values are zero by construction, returned as exact zeros); else of ``M^T M``
    (U = M V / s). A Gram matrix cannot tell a small singular value from round-off (its eigenvalues carry errors
    of ~1e-16 times the largest), so its answer is kept only when every eigenvalue is above :data:`GRAM_GUARD`
    squared times the largest; otherwise the SVD answers. Columns come in the SVD's order; their signs are open,
    as the SVD's are. ``gram``: the number of columns from which a Gram answers (a small matrix, where the fixed
    cost of each LAPACK call dominates, may take the column Gram too: one small eigenproblem instead of an SVD).
    """
    M = np.asarray(M, dtype=float)
    N, m = M.shape
    k = min(N, m)
    if m >= gram and k:
        r = 0 if outside is None else outside.shape[0]
        if outside is not None and r and m > N - r > 0:
            H = _Reflectors(outside.T)  # Q = H_0 ... H_{r-1} = [basis of R(outside^T), A]: A^T M = (Q^T M)[r:]
            C = H.apply_qt(M)[r:]
            lam, W = np.linalg.eigh(C @ C.T)
            if lam[-1] > 0 and lam[0] > GRAM_GUARD**2 * lam[-1]:
                s = np.zeros(k)
                s[: N - r] = np.sqrt(lam[::-1])
                X = np.zeros((N, N - r))
                X[r:] = W[:, ::-1]
                return H.apply_q(X), s
        elif m <= N:
            lam, V = np.linalg.eigh(M.T @ M)
            if lam[-1] > 0 and lam[0] > GRAM_GUARD**2 * lam[-1]:
                s = np.sqrt(lam[::-1])
                return (M @ V[:, ::-1]) / s, s
    U, s, _ = np.linalg.svd(M, full_matrices=False)
    return U, s


class _Reflectors:
    """The Householder reflectors of the QR of a tall ``Y`` (N x r): ``Q = H_0 ... H_{r-1} = I - V T V^T`` (N x N,
    orthogonal, its first r columns span R(Y); V: the unit lower-trapezoidal reflector vectors, T: r x r upper
    triangular, LAPACK's compact WY form) applied in O(N r) per column, never formed."""

    def __init__(self, Y: np.ndarray) -> None:
        h, tau = np.linalg.qr(np.asarray(Y, dtype=float), mode="raw")  # h: LAPACK's factor, transposed
        r = tau.size
        V = np.tril(h.T[:, :r], -1)
        V[np.arange(r), np.arange(r)] = 1.0
        T = np.zeros((r, r))
        for j in range(r):  # dlarft, forward and columnwise
            T[:j, j] = -tau[j] * (T[:j, :j] @ (V[:, :j].T @ V[:, j]))
            T[j, j] = tau[j]
        self.V, self.T = V, T

    def apply_qt(self, M: np.ndarray) -> np.ndarray:
        """``Q^T M``."""
        return M - self.V @ (self.T.T @ (self.V.T @ M))

    def apply_q(self, M: np.ndarray) -> np.ndarray:
        """``Q M``."""
        return M - self.V @ (self.T @ (self.V.T @ M))


def null_basis(M: np.ndarray, tol: float) -> tuple[np.ndarray, RankDecision]:
    """Orthonormal basis of the null space of ``M`` (columns) and the rank decision."""
    _, _, Vt, d = rank_split(M, tol)
    return Vt[d.rank :].T.copy(), d


def normalize_columns(M: np.ndarray, tiny: float = 1e-300) -> tuple[np.ndarray, np.ndarray]:
    """Scale each column of ``M`` to unit norm (zero columns stay zero).

    Column scaling does not change the range and maps the null space by a
    diagonal matrix, so it removes units from rank decisions (a revolute and a
    prismatic joint column, metres and centimetres).

    Returns:
        ``(M_scaled, scale)`` with ``M = M_scaled * scale``.
    """
    M = np.asarray(M, dtype=float)
    with np.errstate(over="ignore", under="ignore"):
        scale = np.sqrt(np.add.reduce(M * M, axis=0))  # np.linalg.norm(M, axis=0), without its dispatch
    suspect = (scale < 1e-150) | ~np.isfinite(scale)  # the plain norm may under- or overflow there
    if suspect.any() and M.shape[0]:
        cols = np.flatnonzero(suspect)
        big = np.abs(M[:, cols]).max(axis=0)
        cols, big = cols[big > 0], big[big > 0]
        if cols.size:
            scale[cols] = big * np.linalg.norm(M[:, cols] / big, axis=0)
    keep = scale > tiny
    return M / np.where(keep, scale, 1.0), np.where(keep, scale, 0.0)


def subspace_sin(U: np.ndarray, W: np.ndarray) -> float:
    """Sine of the largest principal angle between ``R(U)`` and ``R(W)``.

    Both must have orthonormal columns. Returns 1.0 when the dimensions differ
    (the subspaces cannot be equal) and 0.0 for two empty subspaces.
    """
    if U.shape[1] != W.shape[1]:
        return 1.0
    if U.shape[1] == 0:
        return 0.0
    R = U - W @ (W.T @ U)
    if U.shape[1] <= _GRAM_SIN:
        return min(1.0, float(np.linalg.svd(R, compute_uv=False)[0]))  # = norm(R, 2), without its overhead
    # ||R||_2 from the small Gram R^T R (k x k) of R itself (not a difference of Grams): relative accuracy kept,
    # an eigenvalue problem instead of an SVD of the tall R
    return min(1.0, float(np.sqrt(max(float(np.linalg.eigvalsh(R.T @ R)[-1]), 0.0))))


_GRAM_SIN = 64
"""Above this many columns :func:`subspace_sin` takes the largest eigenvalue of R^T R (the same value to
round-off); up to it the SVD of R as always (the same digits as earlier versions printed)."""


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix: ``skew(v) @ x == np.cross(v, x)``. Works on (..., 3)."""
    v = np.asarray(v, dtype=float)
    if v.shape == (3,):  # one vector: the same entries, without the (..., 3, 3) assignments
        x, y, z = v.tolist()
        return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1] = -v[..., 2]
    S[..., 0, 2] = v[..., 1]
    S[..., 1, 0] = v[..., 2]
    S[..., 1, 2] = -v[..., 0]
    S[..., 2, 0] = -v[..., 1]
    S[..., 2, 1] = v[..., 0]
    return S


def readable_basis(M: np.ndarray) -> np.ndarray:
    """Another basis of R(M) that is easier to read: the identity on h pivot rows.

    Chooses h well-conditioned pivot rows by column-pivoted QR of ``M^T`` and
    returns ``M @ inv(M[pivots])``: column k is 1 at pivot row k and 0 at the
    other pivots (like a reduced echelon form; the paper prints E this way).

    The pivots are LAPACK's ``dgeqp3`` from numpy's own OpenBLAS (:func:`powergrasp.blas.qr_pivots`: no scipy
    import), else from ``scipy.linalg.qr``: the same routine, the same pivots.
    """
    M = np.asarray(M, dtype=float)
    if M.shape[1] == 0:
        return M.copy()
    piv = qr_pivots(M.T)
    if piv is None:  # numpy links another BLAS: the same LAPACK routine through scipy
        from scipy.linalg import qr

        _, _, piv = qr(M.T, pivoting=True, mode="economic")
    rows = np.sort(piv[: M.shape[1]])
    R = M @ np.linalg.inv(M[rows])
    R[np.abs(R) < 1e-12 * max(1.0, np.abs(R).max())] = 0.0
    return R


def stiffness_blocks(K: np.ndarray) -> np.ndarray | None:
    """The 3 x 3 diagonal blocks (n, 3, 3) of K when K is block-diagonal (one block per contact), else None.

    Reads K in row slabs (no (3n)^2 temporary). Every stiffness powergrasp builds from a contacts file is
    block-diagonal; a coupled K (any nonzero outside the blocks) is then applied as the dense matrix.
    """
    K = np.asarray(K)
    n3 = K.shape[0]
    n = n3 // 3
    if n == 0 or K.shape != (3 * n, 3 * n):
        return None
    idx = np.arange(n)
    blocks = K.reshape(n, 3, n, 3)[idx, :, idx, :]  # (n, 3, 3): [i, a, b] = K[3i + a, 3i + b]
    inside = int(np.count_nonzero(blocks))
    total = 0
    step = max(3, (1 << 18) // max(1, n3) // 3 * 3)
    for i0 in range(0, n3, step):
        total += int(np.count_nonzero(K[i0 : i0 + step]))
        if total > inside:
            return None
    return blocks
