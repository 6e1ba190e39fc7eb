"""The fast route for many joints (issue 15): the Gram eigenproblems of :func:`powergrasp.linalg.left_singular`,
E from ``Z = W T^-1/2`` and the deferred cross-check (E', its decision, the full singular values of Q).

Every case has m >= linalg.GRAM_COLUMNS, so the reduced route (``dense=False``) takes the new steps; each is compared
with the paper's dense route (``dense=True``) on every reported quantity: g, q, h, rank G, every rank decision
(rank, singular values, gap), E and E' column for column (one orientation rule in both routes) and as projectors,
the uncontrollable forces, G_K^R, the particular solution and the agreement of E with E'. A wrong basis fails the
projector comparison; a wrong sign or a rotated column fails the column comparison."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import random_grasp
from powergrasp import Grasp
from powergrasp.analysis import Analysis, _Decisions, analyze
from powergrasp.linalg import GRAM_COLUMNS, GRAM_GUARD, _Reflectors, left_singular
from test_analysis_scaling import assert_oriented, assert_same_analysis, independent


def _sphere(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    phi = np.pi * (1 + 5**0.5) * k
    rho = np.sqrt(1 - z**2)
    P = 3.0 * np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)
    return P, -P / 3.0 + 0.1 * rng.normal(size=(n, 3))


def _blocks(n: int, rng: np.random.Generator) -> np.ndarray:
    """Fully actuated: a well-conditioned 3 x 3 block of D per contact (m = 3n)."""
    D = np.zeros((3 * n, 3 * n))
    for i in range(n):
        U = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        V = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        D[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = U @ np.diag(rng.uniform(0.5, 2.0, 3)) @ V.T
    return D


def _cases() -> list[tuple[str, Grasp]]:
    rng = np.random.default_rng(1515)
    out: list[tuple[str, Grasp]] = []
    load = np.array([0.3, -0.2, -1.0, 0.1, 0.05, -0.02])
    for n in (24, 40):  # fully actuated: m = 3n > g, h = g (the Gram of C = A^T Z in N(G) coordinates)
        P, N = _sphere(n, rng)
        out.append((f"fully actuated n={n}", Grasp.from_arrays(P, N, _blocks(n, rng), rng.uniform(0.5, 2, 3 * n),
                                                               load=load)))
    P, N = _sphere(40, rng)  # under-actuated: m < g, h = m (the Gram Z^T Z)
    out.append(("under-actuated n=40 m=70", Grasp.from_arrays(P, N, rng.normal(size=(120, 70)),
                                                              rng.uniform(0.5, 2, 120), load=load)))
    base = random_grasp(rng, n=30, m=80)  # a transmission: 80 joints, 66 actuators
    S = np.zeros((80, 66))
    S[np.arange(66), np.arange(66)] = 1.0
    S[66:, :14] = rng.normal(size=(14, 14))
    out.append(("transmission n=30 80 joints 66 actuators",
                Grasp.from_arrays(base.points, base.normals, base.D @ S, base.K, load=base.load)))
    n = 30  # rank G = 5: collinear contacts
    pts = np.column_stack([np.linspace(-1, 1, n), np.zeros(n), np.zeros(n)])
    out.append(("collinear (rank G 5) n=30 m=70", Grasp.from_arrays(pts, np.tile([0.0, 0.3, 1.0], (n, 1)),
                                                                   rng.normal(size=(3 * n, 70)), 2.0)))
    base = random_grasp(rng, n=30, m=60)  # defective: rigid-body columns, a repeated and a zero column
    D = np.column_stack([base.D, base.G.T[:, :3], base.D[:, :2], np.zeros(90)])
    out.append(("defective joints n=30 m=66", Grasp.from_arrays(base.points, base.normals, D, base.K, load=base.load)))
    base = random_grasp(rng, n=25, m=70)  # one joint column almost a rigid-body motion: a tiny singular value
    D = base.D.copy()
    D[:, 0] = base.G.T[:, 2] + 1e-7 * rng.normal(size=75)
    out.append(("nearly rigid joint n=25 m=70", Grasp.from_arrays(base.points, base.normals, D, base.K,
                                                                  load=base.load)))
    return out


CASES = _cases()


def _projector_close(U: np.ndarray, V: np.ndarray, what: str, atol: float = 1e-9) -> None:
    assert U.shape == V.shape, what
    np.testing.assert_allclose(U @ U.T, V @ V.T, atol=atol, rtol=0, err_msg=f"{what}: projectors")


@pytest.mark.parametrize("what,grasp", CASES, ids=[c[0] for c in CASES])
def test_fast_route_reports_what_the_dense_route_reports(what: str, grasp: Grasp) -> None:
    assert grasp.m >= GRAM_COLUMNS and grasp.n > 16
    fast, dense = analyze(grasp), analyze(grasp, dense=True)
    assert fast._reduced is not None, f"{what}: the reduced route answered"
    assert_same_analysis(fast, dense, what)  # ranks, decisions, bases column for column, G_K^R, t_hat
    for name in ("E", "E_check", "uncontrollable"):
        _projector_close(getattr(fast, name), getattr(dense, name), f"{what}: {name}")
    assert fast.E_angle_sin <= 1e-8 and dense.E_angle_sin <= 1e-8, what
    ind = independent(grasp)  # the paper's definitions, written in the test
    assert (fast.g, fast.q, fast.h) == (ind["g"], ind["q"], ind["h"]), what
    _projector_close(fast.E, ind["E"], f"{what}: E vs the independent R(A B1)", atol=1e-8)
    _projector_close(fast.E_check, ind["E_check"], f"{what}: E' vs the independent one", atol=1e-8)
    assert_oriented(fast, what)


def test_the_cross_check_is_deferred_and_exact_on_access() -> None:
    """For the fully actuated hand, analyze() shows E_agrees without E' and the full singular values of Q; on access
    they are the dense route's (to round-off) and E_agrees is what E' gives."""
    grasp = CASES[1][1]
    fast = analyze(grasp)
    assert isinstance(fast.decisions, _Decisions)
    assert fast.__dict__.get("E_check") is None and fast.__dict__.get("E_angle_sin") is None
    assert {"Q", "E_check"} <= set(fast.decisions._pending), "deferred"
    assert "Q" in fast.decisions and len(fast.decisions) == 5
    dense = analyze(grasp, dense=True)
    s_fast, s_dense = fast.decisions["Q"].singular_values, dense.decisions["Q"].singular_values
    np.testing.assert_allclose(s_fast, s_dense, rtol=1e-9)
    assert fast.q == grasp.m + 6 - fast.rank_G
    assert fast.E_agrees is True and fast.E_check.shape == fast.E.shape
    assert fast.E_angle_sin == pytest.approx(0.0, abs=1e-10)
    gaps = fast.to_dict()["rank_gaps"]  # iteration computes what is still pending
    assert set(gaps) == {"G", "Q", "E", "E_check"} and not fast.decisions._pending


def test_a_close_call_takes_the_full_cross_check() -> None:
    """A controllable force barely above the tolerance (a joint 1e-8 away from a rigid-body motion): the certificate
    does not decide, so E' and its decision are computed at once, as the dense route computes them."""
    rng = np.random.default_rng(8)
    base = random_grasp(rng, n=24, m=66)
    D = base.D.copy()
    D[:, 0] = np.linalg.solve(base.K, base.K @ base.G.T[:, 1]) + 3e-9 * rng.normal(size=72)
    grasp = Grasp.from_arrays(base.points, base.normals, D, base.K, load=base.load)
    fast, dense = analyze(grasp), analyze(grasp, dense=True)
    assert fast._reduced is not None and "E_check" not in fast.decisions._pending
    assert fast.__dict__.get("E_check") is not None, "E' was computed by analyze()"
    assert_same_analysis(fast, dense, "close call")
    assert fast.h == dense.h and fast.E_agrees == dense.E_agrees


def test_a_wrong_E_would_fail_the_comparison() -> None:
    """The comparison of the test above is not blind: rotating two columns of E, flipping one, or replacing a column
    by another internal force each fails it."""
    what, grasp = CASES[2]
    fast, dense = analyze(grasp), analyze(grasp, dense=True)
    E = fast.E
    c, s = np.cos(1e-6), np.sin(1e-6)
    rotated = E.copy()
    rotated[:, [0, 1]] = E[:, [0, 1]] @ np.array([[c, -s], [s, c]])
    flipped = E.copy()
    flipped[:, 3] *= -1
    other = fast.uncontrollable[:, 0]
    swapped = E.copy()
    swapped[:, 4] = other
    for bad in (rotated, flipped):
        with pytest.raises(AssertionError):
            assert_same_analysis(_with(fast, E=bad), dense, what)
    with pytest.raises(AssertionError):
        _projector_close(swapped, dense.E, what)


def _with(a: Analysis, **kw) -> Analysis:
    from dataclasses import replace

    return replace(a, **kw)


# --------------------------------------------------------------------------------------------- the linear algebra
@pytest.mark.parametrize("N,m,r,cond", [(90, 96, 6, 3.0), (120, 70, 6, 10.0), (80, 80, 0, 5.0), (120, 100, 5, 1e6),
                                        (60, 30, 0, 2.0)])
def test_left_singular_is_the_svd(N: int, m: int, r: int, cond: float) -> None:
    """U and s of the thin SVD whichever step answers: the N(G)-coordinates Gram (m > N - r), the column Gram, or the
    SVD itself (cond beyond 1 / GRAM_GUARD, or fewer than GRAM_COLUMNS columns)."""
    rng = np.random.default_rng(N + m + r)
    Vr = np.linalg.qr(rng.normal(size=(N, r)))[0].T if r else None
    k = min(N - r, m)
    basis = np.linalg.qr(rng.normal(size=(N, N)) if Vr is None else
                         (np.eye(N) - Vr.T @ Vr) @ rng.normal(size=(N, N)))[0][:, :k]
    s_true = np.geomspace(1.0, 1.0 / cond, k)
    M = basis @ np.diag(s_true) @ np.linalg.qr(rng.normal(size=(m, k)))[0].T
    U, s = left_singular(M, Vr)
    U0, s0, _ = np.linalg.svd(M, full_matrices=False)
    np.testing.assert_allclose(s[:k], s0[:k], rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(s[:k], s_true, rtol=1e-9)
    assert s.shape == s0.shape and np.all(np.abs(s[k:]) < 1e-12)
    signs = np.sign(np.sum(U[:, :k] * U0[:, :k], axis=0))
    tol = 1e-11 if cond < 1 / GRAM_GUARD else 1e-8
    np.testing.assert_allclose(U[:, :k] * signs, U0[:, :k], atol=tol, err_msg="columns, up to sign")
    np.testing.assert_allclose(U[:, :k].T @ U[:, :k], np.eye(k), atol=1e-12)


def test_reflectors_are_an_orthogonal_q() -> None:
    rng = np.random.default_rng(2)
    Y = rng.normal(size=(25, 6))
    H = _Reflectors(Y)
    Q = H.apply_q(np.eye(25))
    np.testing.assert_allclose(Q.T @ Q, np.eye(25), atol=1e-14)
    np.testing.assert_allclose(Q[:, 6:].T @ Y, 0, atol=1e-13)  # the last columns: the complement of R(Y)
    np.testing.assert_allclose(np.linalg.qr(Y)[0] @ np.linalg.qr(Y)[0].T, Q[:, :6] @ Q[:, :6].T, atol=1e-13)
    X = rng.normal(size=(25, 3))
    np.testing.assert_allclose(H.apply_qt(X), Q.T @ X, atol=1e-13)


def test_deferred_decisions_behave_as_a_dict() -> None:
    calls = []

    def later(x):
        calls.append(x)
        return 2 * x

    d = _Decisions({"a": 1}, {"b": (later, (5,))})
    assert "b" in d and len(d) == 2 and not calls
    assert d["b"] == 10 and calls == [5]
    assert d["b"] == 10 and calls == [5]  # computed once
    assert d.get("c", 7) == 7
    with pytest.raises(KeyError):
        d["c"]
    e = _Decisions({"a": 1}, {"b": (later, (1,))})
    assert dict(e.items()) == {"a": 1, "b": 2} and sorted(e) == ["a", "b"]
