"""Numerical linear algebra on subspaces, with explicit relative rank tolerances.

Every rank decision in powergrasp goes through :func:`rank_split`: singular
values ``s_i > tol * s_max`` count as nonzero. Bases are orthonormal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "RankDecision",
    "rank_split",
    "range_basis",
    "null_basis",
    "normalize_columns",
    "subspace_sin",
    "skew",
    "readable_basis",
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


def _decide(s: np.ndarray, tol: float, ref: float | None = None) -> RankDecision:
    if s.size == 0 or s[0] == 0.0:
        return RankDecision(0, tol, s, float("inf"))
    r = int(np.sum(s > tol * (s[0] if ref is None else ref)))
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
    return U, s, Vt, _decide(s, tol, ref)


def range_basis(M: np.ndarray, tol: float, ref: float | None = None) -> tuple[np.ndarray, RankDecision]:
    """Orthonormal basis of the range of ``M`` (columns) and the rank decision (``ref``: see :func:`rank_split`)."""
    U, _, _, d = rank_split(M, tol, ref)
    return U[:, : d.rank].copy(), d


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
        scale = np.linalg.norm(M, axis=0)
    big = np.abs(M).max(axis=0) if M.shape[0] else np.zeros(M.shape[1])
    extreme = (big > 0) & ((scale < 1e-150) | ~np.isfinite(scale))  # the plain norm under- or overflows there
    if extreme.any():
        scale[extreme] = big[extreme] * np.linalg.norm(M[:, extreme] / big[extreme], axis=0)
    safe = np.where(scale > tiny, scale, 1.0)
    return M / safe, np.where(scale > tiny, scale, 0.0)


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
    return min(1.0, float(np.linalg.norm(R, 2)))


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix: ``skew(v) @ x == np.cross(v, x)``. Works on (..., 3)."""
    v = np.asarray(v, dtype=float)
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
    """
    from scipy.linalg import qr

    M = np.asarray(M, dtype=float)
    if M.shape[1] == 0:
        return M.copy()
    _, _, piv = qr(M.T, pivoting=True, mode="economic")
    rows = np.sort(piv[: M.shape[1]])
    R = M @ np.linalg.inv(M[rows])
    R[np.abs(R) < 1e-12 * max(1.0, np.abs(R).max())] = 0.0
    return R
