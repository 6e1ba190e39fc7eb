"""The faster steps of :func:`powergrasp.analysis.analyze` (issues 13 and 15) report the numbers the slower ones did.

* Steps that promise the same bits (the dense route's glue: the unit-free G, the column norms, the orientation of a
  basis without repeated singular values) are compared with ``np.testing.assert_array_equal`` against the plain
  definitions written here.
* Steps that promise the same numbers to round-off (the reduced route's symmetric eigenproblem for G_K^R, the row
  scaling of a diagonal K, the column Gram for small matrices, the deferred Q and E' decisions for every number of
  joints) are compared with the paper's dense route (``dense=True``) on random, rank-deficient, defective and large
  grasps by ``assert_same_analysis`` (ranks, singular values, E and E' column for column, G_K^R, t_hat).
* The cheap certificate of rank Q (:func:`powergrasp.analysis._AGn_lower_bound`) is a lower bound of the smallest
  singular value of [A, Gn] computed here by SVD, and not a loose one.
* The optimum V is the same whichever route analysed the grasp.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import CONTACTS, FIG6, random_grasp
from powergrasp import Grasp, load_grasp
from powergrasp.analysis import (
    _AGn_lower_bound, _Decisions, _right_inverse, _to_unit_free, _unit_free_G, analyze, orient_basis,
    stiffness_apply, stiffness_diagonal, stiffness_right_inverse,
)
from powergrasp.linalg import left_singular, normalize_columns, skew, stiffness_blocks, subspace_sin
from test_analysis_scaling import assert_oriented, assert_same_analysis, independent


# ------------------------------------------------------------------------------------------------- same bits
def test_normalize_columns_is_the_plain_definition_bit_for_bit() -> None:
    rng = np.random.default_rng(21)
    M = rng.normal(size=(40, 9))
    M[:, 2] = 0.0  # a zero column stays zero, scale 0
    M[:, 4] *= 1e-200  # the plain norm underflows: rescaled first
    M[:, 5] *= 1e200  # the plain norm overflows: rescaled first
    M[:7, 6] = 1e-310  # subnormal entries
    M[:, 7] *= 1e-160  # squares underflow partly
    Mn, scale = normalize_columns(M)
    with np.errstate(over="ignore", under="ignore"):
        plain = np.linalg.norm(M, axis=0)  # the column norms as earlier versions took them
    big = np.abs(M).max(axis=0)
    extreme = (big > 0) & ((plain < 1e-150) | ~np.isfinite(plain))
    assert extreme.tolist() == [False, False, False, False, True, True, False, True, False]
    plain[extreme] = big[extreme] * np.linalg.norm(M[:, extreme] / big[extreme], axis=0)
    np.testing.assert_array_equal(scale, np.where(plain > 1e-300, plain, 0.0))
    np.testing.assert_array_equal(Mn, M / np.where(plain > 1e-300, plain, 1.0))
    np.testing.assert_allclose(np.linalg.norm(Mn[:, [0, 1, 3, 4, 5, 7, 8]], axis=0), 1.0, rtol=1e-14)


def test_unit_free_G_is_the_plain_definition_bit_for_bit() -> None:
    gr = random_grasp(np.random.default_rng(22), n=9, m=5)
    Gc, c, L = _unit_free_G(gr)
    P = gr.points
    c0 = P.mean(axis=0)
    L0 = float(np.sqrt(np.mean(np.sum((P - c0) ** 2, axis=1))))
    np.testing.assert_array_equal(c, c0)
    assert L == L0
    from powergrasp.grasp import grasp_matrix

    G0 = grasp_matrix(P, c0)
    G0[3:] /= L0
    np.testing.assert_array_equal(Gc, G0)


def test_skew_of_one_vector_is_the_stacked_rule_bit_for_bit() -> None:
    rng = np.random.default_rng(29)
    for v in (rng.normal(size=3), np.array([0.0, -0.0, 2.5]), np.array([-1e-310, 1e300, -3.0])):
        one, stacked = skew(v), skew(np.stack([v, 2 * v]))[0]
        np.testing.assert_array_equal(one, stacked)
        np.testing.assert_array_equal(np.signbit(one), np.signbit(stacked))  # the signs of the zeros too
        x = rng.normal(size=3)
        np.testing.assert_allclose(one @ x, np.cross(v, x), rtol=1e-15)


def _orient_reference(U: np.ndarray, T: np.ndarray) -> np.ndarray:
    """The rule for columns whose singular values are all apart, written out column by column: the first reading
    (row of T u) above ORIENT_ROW times the largest is made positive; a column no row reads is read by its rows."""
    from powergrasp.analysis import ORIENT_ROW

    out = U.copy()
    R = T @ U
    scale = max(1.0, float(np.abs(R).max(initial=0.0)))
    for j in range(U.shape[1]):
        r = R[:, j]
        if not np.abs(r).max(initial=0.0) > 1e-12 * scale:
            r = U[:, j]
        first = int(np.flatnonzero(np.abs(r) > ORIENT_ROW * np.abs(r).max())[0])
        if r[first] < 0:
            out[:, j] = -U[:, j]
    return out


def test_orientation_of_distinct_singular_values_is_the_rule_bit_for_bit() -> None:
    rng = np.random.default_rng(23)
    U = np.linalg.qr(rng.normal(size=(30, 7)))[0]
    T = rng.normal(size=(5, 30))
    T[:, :] -= np.outer(T @ U[:, 6], U[:, 6])  # column 6: no torque reads it (its contact-force rows decide)
    s = np.array([3.0, 2.5, 2.0, 1.0, 0.5, 0.25, 0.1])
    for flips in (np.ones(7), rng.choice([-1.0, 1.0], 7), -np.ones(7)):
        V = U * flips
        got = orient_basis(V, s, T)
        np.testing.assert_array_equal(got, _orient_reference(V, T))
        np.testing.assert_array_equal(got, orient_basis(U, s, T))  # the same whatever the signs given
    # a repeated singular value still takes the cluster rule (an echelon of the readings), not the per-column one
    s2 = np.array([3.0, 2.0, 2.0, 1.0, 0.5, 0.25, 0.1])
    got = orient_basis(U, s2, T)
    R = T @ got[:, 1:3]
    np.testing.assert_allclose(got[:, [0, 3, 4, 5, 6]], _orient_reference(U, T)[:, [0, 3, 4, 5, 6]], atol=0)
    assert R[0, 0] > 0 and abs(R[0, 1]) < 1e-12


@pytest.mark.parametrize("name", ["fig6", "allegro_power"])
def test_default_small_grasps_keep_the_dense_bits(name: str) -> None:
    """Small grasps take the dense route by default: the same E, E', G_K^R as dense=True, bit for bit; the reduced
    route (what ``powergrasp batch`` asks for) agrees with it to round-off."""
    gr = load_grasp(*({"fig6": FIG6, "allegro_power": ("allegro_right_hand", CONTACTS / "allegro_power.yaml")}[name])).grasp
    a, d, r = analyze(gr), analyze(gr, dense=True), analyze(gr, dense=False)
    for key in ("E", "E_check", "G_KR", "particular_forces"):
        np.testing.assert_array_equal(getattr(a, key), getattr(d, key), err_msg=key)
        ref = getattr(d, key)
        np.testing.assert_allclose(getattr(r, key), ref, rtol=0, atol=1e-12 * np.abs(ref).max(), err_msg=key)
    assert a.E_angle_sin == d.E_angle_sin and abs(r.E_angle_sin - d.E_angle_sin) < 1e-12
    assert (r.g, r.q, r.h) == (d.g, d.q, d.h)


# ------------------------------------------------------------------------------------------- same numbers
def test_diagonal_stiffness_is_a_row_scaling() -> None:
    rng = np.random.default_rng(24)
    n, k = 200, 30
    kd = rng.uniform(0.5, 2.0, 3 * n)
    K = np.diag(kd)
    X = rng.normal(size=(3 * n, k))
    blocks = stiffness_blocks(K)
    diag = stiffness_diagonal(blocks)
    assert diag is not None and diag.shape == (3 * n, 1)
    got = stiffness_apply(K, X, blocks, diag)
    np.testing.assert_array_equal(got, kd[:, None] * X)
    np.testing.assert_array_equal(got, stiffness_apply(K, X, blocks))  # the block product adds exact zeros
    np.testing.assert_allclose(got, K @ X, rtol=1e-15, atol=0)
    K[3, 4] = K[4, 3] = 0.3  # one coupled block: not diagonal, the block product
    assert stiffness_diagonal(stiffness_blocks(K)) is None and stiffness_diagonal(None) is None
    np.testing.assert_allclose(stiffness_apply(K, X, stiffness_blocks(K)), K @ X, rtol=0, atol=1e-14)


def _coupled(rng: np.random.Generator, n: int) -> np.ndarray:
    X = rng.normal(size=(3 * n, 3 * n))
    return X @ X.T / (3 * n) + np.eye(3 * n)


def test_right_inverse_by_eigenproblem_is_the_pseudo_inverse() -> None:
    rng = np.random.default_rng(25)
    grasps = [random_grasp(rng, n=n) for n in (3, 5, 11)]
    base = random_grasp(rng, n=6, m=4)
    grasps.append(Grasp.from_arrays(base.points, base.normals, base.D, _coupled(rng, 6)))
    line = np.column_stack([np.linspace(-1, 1, 7), np.zeros(7), np.zeros(7)])  # rank G = 5
    grasps.append(Grasp.from_arrays(line, np.tile([0, 0, 1.0], (7, 1)), rng.normal(size=(21, 3)),
                                    rng.uniform(0.5, 2, 21)))
    for gr in grasps:
        Gc, c, L = _unit_free_G(gr)
        G_KR, invT, rank = _right_inverse(Gc, _to_unit_free(gr, c, L), gr.K @ Gc.T, 1e-9)
        want = stiffness_right_inverse(gr)
        assert rank == np.linalg.matrix_rank(Gc)
        np.testing.assert_allclose(G_KR, want, atol=1e-12 * np.abs(want).max())
        # the definition: K G^T (G K G^T)^+ (moments about the origin), independent of the unit-free detour
        G, K = gr.G, gr.K
        np.testing.assert_allclose(G_KR, K @ G.T @ np.linalg.pinv(G @ K @ G.T, rcond=1e-10),
                                   atol=1e-9 * np.abs(want).max())


def _AGn(gr: Grasp) -> tuple[np.ndarray, np.ndarray, float]:
    """(Vr, Gn, s_min([A, Gn]) by SVD) for the certificate test."""
    Gc = _unit_free_G(gr)[0]
    _, s, Vt = np.linalg.svd(Gc)
    r = int(np.sum(s > 1e-9 * s[0]))
    Gn = normalize_columns(gr.K @ gr.G.T)[0]
    A = Vt[r:].T
    return Vt[:r], Gn, float(np.linalg.svd(np.hstack([A, Gn]), compute_uv=False)[3 * gr.n - 1])


def test_the_cheap_rank_Q_certificate_is_a_lower_bound() -> None:
    rng = np.random.default_rng(26)
    grasps = [random_grasp(rng) for _ in range(12)]
    for n in (4, 9):
        base = random_grasp(rng, n=n, m=5)
        grasps.append(Grasp.from_arrays(base.points, base.normals, base.D, _coupled(rng, n)))
        K = np.diag(np.geomspace(1e-3, 1e3, 3 * n))  # strongly anisotropic stiffness
        grasps.append(Grasp.from_arrays(base.points, base.normals, base.D, K))
    line = np.column_stack([np.linspace(-1, 1, 6), np.zeros(6), np.zeros(6)])
    grasps.append(Grasp.from_arrays(line, np.tile([0, 0, 1.0], (6, 1)), rng.normal(size=(18, 3)), 2.0))
    ratios = []
    for gr in grasps:
        Vr, Gn, exact = _AGn(gr)
        bound = _AGn_lower_bound(Vr, Gn)
        assert 0.0 <= bound <= exact * (1 + 1e-12), (bound, exact)
        ratios.append(bound / exact)
    assert np.median(ratios) > 0.5, ratios  # a useful bound: it decides the common case


def _cases() -> list[tuple[str, Grasp]]:
    rng = np.random.default_rng(27)
    out: list[tuple[str, Grasp]] = []
    for k in range(6):
        n = int(rng.integers(3, 14))
        out.append((f"random n={n} #{k}", random_grasp(rng, n=n, m=int(rng.integers(1, 3 * n + 3)))))
    out.append(("fully actuated n=8", random_grasp(rng, n=8, m=24)))
    base = random_grasp(rng, n=6, m=4)  # defective: redundant columns, a rigid-body motion, a zero column
    D = np.column_stack([base.D, base.G.T[:, 2], base.D[:, :1], np.zeros(18)])
    out.append(("redundant joints n=6", Grasp.from_arrays(base.points, base.normals, D, base.K, load=base.load)))
    out.append(("rigid-body joints only n=6", Grasp.from_arrays(base.points, base.normals, base.G.T[:, :3].copy(),
                                                                base.K, load=base.load)))
    line = np.column_stack([np.linspace(-1, 1, 8), np.zeros(8), np.zeros(8)])  # rank G = 5
    out.append(("collinear n=8", Grasp.from_arrays(line, np.tile([0, 0.2, 1.0], (8, 1)), rng.normal(size=(24, 5)),
                                                   rng.uniform(0.5, 2, 24))))
    out.append(("coupled K n=7", Grasp.from_arrays(base.points[:5], base.normals[:5], rng.normal(size=(15, 6)),
                                                   _coupled(rng, 5), load=base.load)))
    sym = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])  # repeated s
    out.append(("octahedron, identity D", Grasp.from_arrays(2 * sym, -sym, np.eye(18)[:, :12], 1.0)))
    out.append(("allegro power", load_grasp("allegro_right_hand", CONTACTS / "allegro_power.yaml").grasp))
    out.append(("fig6", load_grasp(*FIG6).grasp))
    return out


CASES = _cases()


@pytest.mark.parametrize("what,grasp", CASES, ids=[c[0] for c in CASES])
def test_reduced_route_with_deferred_checks_reports_the_dense_numbers(what: str, grasp: Grasp) -> None:
    """Few joints too: the reduced route shows rank Q and E_agrees by certificates where it can, and every deferred
    number (the singular values of Q, E', its decision, the angle) is the dense route's on access."""
    fast, dense = analyze(grasp, dense=False), analyze(grasp, dense=True)
    assert fast._reduced is not None or fast.q == 0 or fast.h == 0 or what.startswith("collinear"), what
    assert_same_analysis(fast, dense, what)  # accesses the deferred decisions and E'
    assert fast.E_agrees == dense.E_agrees
    assert fast.E_angle_sin == pytest.approx(dense.E_angle_sin, abs=1e-9)
    ind = independent(grasp)
    assert (fast.g, fast.q, fast.h) == (ind["g"], ind["q"], ind["h"]), what
    assert subspace_sin(fast.E, ind["E"]) < 1e-8, what
    assert_oriented(fast, what)


def test_the_cross_check_is_deferred_for_few_joints() -> None:
    """The Allegro power grasp by the reduced route: Q's singular values and E' wait until asked for."""
    gr = load_grasp("allegro_right_hand", CONTACTS / "allegro_power.yaml").grasp
    fast = analyze(gr, dense=False)
    assert isinstance(fast.decisions, _Decisions)
    assert {"Q", "E_check"} <= set(fast.decisions._pending)
    assert fast.__dict__.get("E_check") is None and fast.E_agrees is True
    dense = analyze(gr, dense=True)
    np.testing.assert_allclose(fast.decisions["Q"].singular_values, dense.decisions["Q"].singular_values,
                               rtol=1e-9, atol=1e-12)
    assert fast.E_check.shape == dense.E_check.shape


def test_a_large_synthetic_hand() -> None:
    """A fully actuated sphere hand (n = 60, m = 180, h = 174): the reduced route's E is the dense route's."""
    rng = np.random.default_rng(28)
    n = 60
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    phi = np.pi * (1 + 5**0.5) * k
    P = 3.0 * np.stack([np.sqrt(1 - z**2) * np.cos(phi), np.sqrt(1 - z**2) * np.sin(phi), z], axis=1)
    D = np.zeros((3 * n, 3 * n))
    for i in range(n):
        U = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        V = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        D[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = U @ np.diag(rng.uniform(0.5, 2.0, 3)) @ V.T
    gr = Grasp.from_arrays(P, -P / 3.0, D, rng.uniform(0.5, 2.0, 3 * n), load=[0, 0, -1.0, 0.1, 0, 0])
    fast, dense = analyze(gr), analyze(gr, dense=True)
    assert fast._reduced is not None and fast.h == fast.g == 3 * n - 6
    assert_same_analysis(fast, dense, "sphere n=60")
    assert_oriented(fast, "sphere n=60")


@pytest.mark.parametrize("N,m,cond", [(36, 16, 3.0), (12, 6, 50.0), (20, 20, 2.0), (30, 10, 1e5)])
def test_small_gram_is_the_svd(N: int, m: int, cond: float) -> None:
    """left_singular(..., gram=1): the column Gram for a small matrix, the SVD where the Gram would lose digits."""
    rng = np.random.default_rng(N * m)
    k = min(N, m)
    M = np.linalg.qr(rng.normal(size=(N, k)))[0] @ np.diag(np.geomspace(1, 1 / cond, k)) @ \
        np.linalg.qr(rng.normal(size=(m, k)))[0].T
    U, s = left_singular(M, gram=1)
    U0, s0, _ = np.linalg.svd(M, full_matrices=False)
    np.testing.assert_allclose(s, s0, rtol=1e-11, atol=1e-14)
    signs = np.sign(np.sum(U * U0, axis=0))
    np.testing.assert_allclose(U * signs, U0, atol=1e-11)
    np.testing.assert_allclose(U.T @ U, np.eye(k), atol=1e-12)


# ------------------------------------------------------------------------------------------------ downstream
@pytest.mark.parametrize("name", ["fig6", "allegro_power", "random"])
def test_the_optimum_is_the_same_whichever_route(name: str) -> None:
    from powergrasp.optimize import optimize

    if name == "random":
        gr = random_grasp(np.random.default_rng(5), n=5, m=12)
    else:
        gr = load_grasp(*({"fig6": FIG6, "allegro_power": ("allegro_right_hand",
                                                            CONTACTS / "allegro_power.yaml")}[name])).grasp
    fast, dense = analyze(gr, dense=False), analyze(gr, dense=True)
    try:
        v_dense = optimize(gr, dense, backend="numpy")
    except Exception as exc:  # an infeasible random grasp: both routes must say so
        with pytest.raises(type(exc)):
            optimize(gr, fast, backend="numpy")
        return
    v_fast = optimize(gr, fast, backend="numpy")
    assert v_fast.V == pytest.approx(v_dense.V, rel=1e-10)
    for key in ("forces", "torques"):
        want = getattr(v_dense, key)
        np.testing.assert_allclose(getattr(v_fast, key), want, atol=1e-8 * max(1.0, float(np.abs(want).max())),
                                   err_msg=key)
