"""powergrasp.linalg: rank decisions (with their gaps), range and null bases, column scaling, principal angles.

The matrices are built with a known answer (orthonormal factors with chosen singular values, subspaces at chosen
principal angles), so each test fails if the numbers were wrong, not only if they changed.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import subspace_angles

from powergrasp.linalg import (
    normalize_columns,
    null_basis,
    range_basis,
    rank_split,
    readable_basis,
    skew,
    subspace_sin,
)


def orthonormal(rng: np.random.Generator, n: int, k: int) -> np.ndarray:
    """k orthonormal columns in R^n (Haar-like: QR of a Gaussian matrix)."""
    Q, R = np.linalg.qr(rng.normal(size=(n, k)))
    return Q * np.sign(np.diag(R))


def known_rank(rng: np.random.Generator, m: int, n: int, s: np.ndarray) -> np.ndarray:
    """An m x n matrix with exactly the singular values ``s`` (descending) and random singular vectors."""
    k = len(s)
    return orthonormal(rng, m, k) @ np.diag(s) @ orthonormal(rng, n, k).T


def assert_orthonormal(B: np.ndarray, what: str) -> None:
    np.testing.assert_allclose(B.T @ B, np.eye(B.shape[1]), atol=1e-12, err_msg=f"{what}: B^T B")


# ----------------------------------------------------------------------------------------------- rank decisions


@pytest.mark.parametrize("m,n,r", [(6, 9, 3), (9, 6, 5), (12, 4, 1), (5, 5, 4)])
def test_rank_of_a_matrix_with_a_gap_and_the_gap_reported(m, n, r):
    rng = np.random.default_rng(m * 100 + n * 10 + r)
    kept = np.geomspace(10.0, 1.0, r)  # s_max = 10, smallest kept 1
    dropped = np.geomspace(1e-8, 1e-10, min(m, n) - r)  # the "round-off" part, a gap of 1e8
    M = known_rank(rng, m, n, np.r_[kept, dropped])
    U, s, Vt, d = rank_split(M, 1e-6)
    assert d.rank == r and d.tol == 1e-6
    assert U.shape == (m, m) and Vt.shape == (n, n) and s.shape == (min(m, n),)
    np.testing.assert_allclose(s, np.r_[kept, dropped], rtol=1e-6, atol=1e-14, err_msg="singular values")
    np.testing.assert_allclose(d.singular_values, s, rtol=0, atol=0, err_msg="decision's singular values")
    if dropped.size:
        assert d.gap == pytest.approx(kept[-1] / dropped[0], rel=1e-5)  # smallest kept / largest dropped
    else:
        assert d.gap == float("inf")
    # the decision is relative to s_max: the same matrix at another scale has the same rank
    assert rank_split(1e-20 * M, 1e-6)[3].rank == r and rank_split(1e20 * M, 1e-6)[3].rank == r
    if r > 1:  # a tolerance just above the smallest kept singular value (relative 0.1) drops exactly that one
        assert rank_split(M, 0.15)[3].rank == r - 1


def test_tolerance_inside_the_gap_does_not_change_the_rank():
    rng = np.random.default_rng(7)
    M = known_rank(rng, 8, 8, np.r_[np.ones(5), 1e-9 * np.ones(3)])
    assert {rank_split(M, tol)[3].rank for tol in (1e-8, 1e-6, 1e-3, 0.5)} == {5}
    assert rank_split(M, 1e-10)[3].rank == 8  # below the small singular values: they count


def test_full_rank_zero_and_empty_matrices():
    rng = np.random.default_rng(3)
    full = known_rank(rng, 4, 6, np.array([3.0, 2.0, 1.0, 0.5]))
    d = rank_split(full, 1e-9)[3]
    assert d.rank == 4 and d.gap == float("inf")  # nothing dropped
    U, s, Vt, d = rank_split(np.zeros((3, 5)), 1e-9)
    assert d.rank == 0 and d.gap == float("inf") and U.shape == (3, 3) and Vt.shape == (5, 5)
    U, s, Vt, d = rank_split(np.zeros((0, 4)), 1e-9)
    assert d.rank == 0 and s.size == 0
    np.testing.assert_array_equal(Vt, np.eye(4), err_msg="empty matrix: Vt")
    np.testing.assert_array_equal(U, np.eye(0), err_msg="empty matrix: U")


def test_ref_scale_turns_round_off_into_rank_zero():
    """A product of orthonormal bases that is zero up to round-off: relative to its own s_max it has full rank
    (the rank of its noise); relative to its natural size ``ref`` = 1 it has rank 0."""
    rng = np.random.default_rng(11)
    A = orthonormal(rng, 6, 3)
    B = np.linalg.svd(A.T)[2][3:].T  # orthonormal basis of the complement of R(A)
    noise = A.T @ B  # exactly 0 in exact arithmetic
    assert 0 < np.abs(noise).max() < 1e-14
    assert rank_split(noise, 1e-9)[3].rank == 3
    assert rank_split(noise, 1e-9, ref=1.0)[3].rank == 0
    r, d = range_basis(noise, 1e-9, ref=1.0)
    assert r.shape == (3, 0) and d.rank == 0
    # with ref, a real entry of size 1e-3 still counts
    M = noise.copy()
    M[0, 0] += 1e-3
    assert rank_split(M, 1e-9, ref=1.0)[3].rank == 1


# ----------------------------------------------------------------------------------------------- bases


@pytest.mark.parametrize("m,n,r", [(7, 5, 3), (5, 7, 2), (6, 6, 6), (4, 9, 1)])
def test_range_and_null_bases(m, n, r):
    rng = np.random.default_rng(m + 10 * n + 100 * r)
    M = known_rank(rng, m, n, np.geomspace(5.0, 0.5, r))
    R, dr = range_basis(M, 1e-9)
    N, dn = null_basis(M, 1e-9)
    assert dr.rank == dn.rank == r and R.shape == (m, r) and N.shape == (n, n - r)
    assert_orthonormal(R, "range basis")
    assert_orthonormal(N, "null basis")
    scale = np.linalg.norm(M, 2)
    np.testing.assert_allclose(R @ (R.T @ M), M, atol=1e-12 * scale, err_msg="M projected on its range basis")
    np.testing.assert_allclose(M @ N, 0, atol=1e-12 * scale, err_msg="M times its null basis")
    # the null space is the orthogonal complement of the row space: together they span R^n
    Rrow, _ = range_basis(M.T, 1e-9)
    np.testing.assert_allclose(np.hstack([Rrow, N]).T @ np.hstack([Rrow, N]), np.eye(n), atol=1e-12,
                               err_msg="row space + null space")


def test_null_basis_of_a_known_kernel():
    """x + y + z = 0 (one equation in R^3): the null space is the plane orthogonal to (1, 1, 1)."""
    N, d = null_basis(np.array([[1.0, 1.0, 1.0]]), 1e-9)
    assert d.rank == 1 and N.shape == (3, 2)
    np.testing.assert_allclose(np.ones(3) @ N, 0, atol=1e-15, err_msg="(1, 1, 1) . null basis")
    # the plane's orthonormal projector is I - 1 1^T / 3, whatever basis was chosen
    np.testing.assert_allclose(N @ N.T, np.eye(3) - np.ones((3, 3)) / 3, atol=1e-14, err_msg="projector on the plane")


# ----------------------------------------------------------------------------------------------- column scaling


def test_normalize_columns_scales_to_unit_norm_and_keeps_zero_columns():
    M = np.array([[3.0, 0.0, 0.0, 1e-100], [4.0, 0.0, 2.0, 0.0]])
    S, scale = normalize_columns(M)
    np.testing.assert_allclose(scale, [5.0, 0.0, 2.0, 1e-100], rtol=1e-15, atol=0, err_msg="column norms")
    np.testing.assert_allclose(S[:, [0, 2, 3]], [[0.6, 0.0, 1.0], [0.8, 1.0, 0.0]], rtol=1e-15, atol=0,
                               err_msg="scaled columns")
    np.testing.assert_array_equal(S[:, 1], 0.0, err_msg="zero column")
    np.testing.assert_allclose(S * scale, M, rtol=1e-15, atol=0, err_msg="M = M_scaled * scale")
    S, scale = normalize_columns(np.array([[1e-4, 1.0], [0.0, 0.0]]), tiny=1e-3)  # a norm below `tiny`: as if zero
    np.testing.assert_array_equal(scale, [0.0, 1.0], err_msg="scale with tiny = 1e-3")
    np.testing.assert_array_equal(S, [[1e-4, 1.0], [0.0, 0.0]], err_msg="columns with tiny = 1e-3 (left unscaled)")


def test_column_scaling_makes_the_rank_unit_free():
    """Two independent joint columns, one 1e-12 the size of the other (a length in other units): unscaled, the small
    one looks like round-off (rank 1); scaled, the rank is 2."""
    rng = np.random.default_rng(5)
    a, b = rng.normal(size=6), rng.normal(size=6)
    M = np.column_stack([a, 1e-12 * b])
    assert rank_split(M, 1e-9)[3].rank == 1
    S, scale = normalize_columns(M)
    assert rank_split(S, 1e-9)[3].rank == 2
    np.testing.assert_allclose(scale, [np.linalg.norm(a), 1e-12 * np.linalg.norm(b)], rtol=1e-14, err_msg="scale")


def test_column_scaling_keeps_the_range_and_maps_the_null_space_by_the_scale():
    rng = np.random.default_rng(6)
    a, b = rng.normal(size=6), rng.normal(size=6)
    M = np.column_stack([a, 1e-3 * b, a + 1e-3 * b])  # third column = first + second: rank 2, null vector (1, 1, -1)
    S, scale = normalize_columns(M)
    N, d = null_basis(S, 1e-9)
    assert d.rank == 2 and N.shape == (3, 1)
    x = N[:, 0] / scale  # M x = S (scale * x) = 0
    np.testing.assert_allclose(x / x[0], [1.0, 1.0, -1.0], rtol=1e-10, err_msg="null vector of M from that of S")
    assert subspace_sin(range_basis(M, 1e-9)[0], range_basis(S, 1e-9)[0]) < 1e-12


# ----------------------------------------------------------------------------------------------- principal angles


@pytest.mark.parametrize("angles", [[0.0], [0.3], [0.1, 1.2], [0.0, 0.0, 0.7], [np.pi / 2, 0.2]])
def test_subspace_sin_is_the_sine_of_the_largest_principal_angle(angles):
    rng = np.random.default_rng(len(angles))
    k = len(angles)
    Q = orthonormal(rng, 2 * k + 1, 2 * k)  # 2k orthonormal directions in R^(2k+1)
    e, f = Q[:, :k], Q[:, k:]
    U = e
    W = e * np.cos(angles) + f * np.sin(angles)  # column j at angle angles[j] from e_j, in its own plane
    expected = np.sin(max(angles))
    assert subspace_sin(U, W) == pytest.approx(expected, abs=1e-12)
    assert subspace_sin(W, U) == pytest.approx(expected, abs=1e-12)
    # independent of the bases chosen, and equal to scipy's largest principal angle
    Rot = orthonormal(rng, k, k)
    assert subspace_sin(U @ Rot, W) == pytest.approx(expected, abs=1e-12)
    assert subspace_sin(U, W) == pytest.approx(np.sin(subspace_angles(U, W).max()), abs=1e-12)


def test_subspace_sin_edge_cases():
    rng = np.random.default_rng(2)
    U = orthonormal(rng, 5, 2)
    assert subspace_sin(U, orthonormal(rng, 5, 3)) == 1.0  # different dimensions: never equal
    assert subspace_sin(np.zeros((5, 0)), np.zeros((5, 0))) == 0.0
    assert subspace_sin(U, U) < 1e-15
    assert subspace_sin(U, -U[:, ::-1]) < 1e-15  # the same subspace in another basis


# ----------------------------------------------------------------------------------------------- skew, readable basis


def test_skew_is_the_cross_product_matrix_also_batched():
    rng = np.random.default_rng(9)
    v, x = rng.normal(size=(4, 2, 3)), rng.normal(size=(4, 2, 3))
    S = skew(v)
    assert S.shape == (4, 2, 3, 3)
    np.testing.assert_allclose(np.einsum("...ij,...j->...i", S, x), np.cross(v, x), rtol=1e-14, atol=1e-15,
                               err_msg="skew(v) x vs v x x")
    np.testing.assert_array_equal(S, -np.swapaxes(S, -1, -2), err_msg="skew(v) antisymmetric")
    np.testing.assert_array_equal(skew([1.0, 2.0, 3.0]), [[0, -3, 2], [3, 0, -1], [-2, 1, 0]], err_msg="skew(1, 2, 3)")


def test_readable_basis_spans_the_same_space_and_is_the_identity_on_pivot_rows():
    rng = np.random.default_rng(4)
    M = orthonormal(rng, 9, 3)
    R = readable_basis(M)
    assert R.shape == (9, 3)
    Q, _ = np.linalg.qr(R)
    assert subspace_sin(Q, M) < 1e-12
    # h = 3 rows of R are rows of the identity, in order: column k is 1 at the k-th pivot row, 0 at the others
    pivots = [i for i in range(9) if np.count_nonzero(R[i]) == 1 and abs(R[i].max() - 1.0) < 1e-12]
    assert len(pivots) == 3, R
    np.testing.assert_allclose(R[pivots], np.eye(3), rtol=0, atol=1e-12, err_msg="R on its pivot rows")
    assert readable_basis(np.zeros((4, 0))).shape == (4, 0)


def test_readable_basis_of_the_printed_fig6_E():
    """Two columns of the printed fig. 6 E (entries 0, ±1, disjoint supports), mixed by a rotation: the readable
    basis gives them back exactly, up to order and sign."""
    v1 = np.array([1, 0, 0, -1, 0, 0, 1, 0, 0, -1, 0, 0], dtype=float)
    v3 = np.array([0, 0, 1, 0, 0, -1, 0, 0, -1, 0, 0, 1], dtype=float)
    rng = np.random.default_rng(0)
    M = np.column_stack([v1, v3]) @ orthonormal(rng, 2, 2)  # the same space, mixed
    R = readable_basis(M)
    Q, _ = np.linalg.qr(R)
    V, _ = np.linalg.qr(np.column_stack([v1, v3]))
    assert subspace_sin(Q, V) < 1e-12
    cols = sorted((R[:, k] * np.sign(R[np.argmax(np.abs(R[:, k])), k]) for k in range(2)), key=lambda c: -c[0])
    np.testing.assert_allclose(np.column_stack(cols), np.column_stack([v1, v3]), rtol=0, atol=1e-12,
                               err_msg="readable basis of span(v1, v3)")


def test_normalize_columns_of_extreme_magnitude():
    """Columns whose plain 2-norm under- or overflows (|x| ~ 1e-200, 1e200) are still scaled to unit norm."""
    from powergrasp.linalg import normalize_columns

    M = np.array([[3e-200, 1.0, 0.0, 1e200], [4e-200, 0.0, 0.0, 1e200]])
    A, s = normalize_columns(M)
    np.testing.assert_allclose(s, [5e-200, 1.0, 0.0, np.sqrt(2) * 1e200], rtol=1e-15, err_msg="column scales")
    np.testing.assert_allclose(A, [[0.6, 1, 0, 2**-0.5], [0.8, 0, 0, 2**-0.5]], rtol=1e-15, err_msg="scaled columns")


# ----------------------------------------------------------------------------------------------- LAPACK by ctypes
def _pivot_cases() -> list[np.ndarray]:
    rng = np.random.default_rng(611)
    out = []
    for k in range(300):
        r, c = int(rng.integers(1, 40)), int(rng.integers(1, 60))
        M = rng.normal(size=(r, c))
        if k % 5 == 1:
            M[:, rng.integers(0, c, size=c // 3)] = 0.0  # zero columns
        elif k % 5 == 2:
            M = np.round(2 * M)  # integer entries: exact ties in the column norms
        elif k % 5 == 3:
            M = M[:, :1] @ rng.normal(size=(1, c)) + 1e-12 * M  # rank 1 up to 1e-12
        elif k % 5 == 4:
            M = orthonormal(rng, max(r, c), min(r, c))[: r, : c] if r >= c else orthonormal(rng, c, r).T
        out.append(M)
    return out


def test_qr_pivots_equal_scipy_pivots():
    """powergrasp.blas.qr_pivots (dgeqp3 of numpy's OpenBLAS by ctypes) gives scipy.linalg.qr's pivots, including
    ties, zero and (nearly) dependent columns; readable_basis therefore needs no scipy."""
    from scipy.linalg import qr

    from powergrasp.blas import qr_pivots

    if qr_pivots(np.eye(2)) is None:
        pytest.skip("numpy does not link an OpenBLAS exporting LAPACKE_dgeqp3")
    for M in _pivot_cases():
        _, _, expected = qr(M, pivoting=True, mode="economic")
        np.testing.assert_array_equal(qr_pivots(M), expected, err_msg=f"pivots of a {M.shape} matrix")
    assert qr_pivots(np.zeros((3, 0))).shape == (0,)


def test_readable_basis_without_the_ctypes_route(monkeypatch):
    """The scipy fallback gives the same readable basis."""
    import powergrasp.linalg as la

    M = orthonormal(np.random.default_rng(5), 12, 4)
    ours = readable_basis(M)
    monkeypatch.setattr(la, "qr_pivots", lambda _: None)
    np.testing.assert_array_equal(la.readable_basis(M), ours)


def test_blas_threads_restores_the_count():
    from powergrasp.blas import blas_threads, library

    lib = library()
    if lib is None or lib.get_threads is None:
        pytest.skip("numpy does not link an OpenBLAS with a thread control")
    before = int(lib.get_threads())
    with blas_threads(1.0):
        assert int(lib.get_threads()) == 1
    assert int(lib.get_threads()) == before
    with blas_threads(1e300):
        assert int(lib.get_threads()) == before
