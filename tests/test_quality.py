"""Grasp quality (issue 11): the classic epsilons against geometry and independent hulls, force-closure negatives,
invariances, and every hand-aware max load certified by a second route (the optimiser; an independent cvxpy SOCP)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from powergrasp import Grasp, analyze
from powergrasp.conic import LOAD_ACCEPT
from powergrasp.errors import InfeasibleError
from powergrasp.optimize import optimize
from powergrasp.quality import (
    classic, default_directions, edge_wrenches, epsilon_l1, max_loads, quality, quasi_uniform_directions,
    torque_length,
)

from conftest import random_grasp

OCTA = np.vstack([np.eye(3), -np.eye(3)])  # contacts at +-R e_j on a sphere, normals to the centre


def octahedral(mu: float, R: float = 1.0, **kw) -> Grasp:
    return Grasp.from_arrays(R * OCTA, -OCTA, np.eye(18), mu=mu, **kw)


# ------------------------------------------------------------------------------ independent pieces written here


def my_edges(normals, mu, N):
    """The documented edge rule, written again: t1 = least-aligned world axis (first on ties) made tangent."""
    out = []
    for n, m in zip(normals, mu):
        n = n / np.linalg.norm(n)
        j = int(np.argmin(np.abs(n)))
        e = np.zeros(3)
        e[j] = 1.0
        t1 = e - (e @ n) * n
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(n, t1)
        out.append([n + m * (np.cos(2 * np.pi * k / N) * t1 + np.sin(2 * np.pi * k / N) * t2) for k in range(N)])
    return np.array(out)


def my_wrenches(g: Grasp, N: int, L: float) -> np.ndarray:
    F = my_edges(g.normals, g.mu, N)
    out = np.zeros(F.shape[:2] + (6,))
    for i in range(g.n):
        r = g.points[i] - g.origin
        for k in range(N):
            out[i, k, :3] = F[i, k]
            out[i, k, 3:] = np.cross(r, F[i, k]) / L
    return out


def hull_epsilon(points: np.ndarray) -> float:
    """Smallest facet distance of the hull from the origin (negative/zero when the origin is not inside)."""
    h = ConvexHull(points)
    return float(-h.equations[:, -1].max())


def unit_sphere(k: int, seed: int = 0) -> np.ndarray:
    V = np.random.default_rng(seed).normal(size=(k, 6))
    return V / np.linalg.norm(V, axis=1)[:, None]


# ------------------------------------------------------------------------------ classic epsilon


@pytest.mark.parametrize("mu", [0.2, 0.3, 0.5])
def test_epsilon_l1_of_the_octahedral_sphere_grasp_follows_from_geometry(mu):
    """Six contacts at +-R e_j, normals to the centre, L = R. The edge wrenches' moment parts are e_j x mu t: for
    N = 4 the six points +-mu e_l (an octahedron, inradius mu/sqrt(3)); for N = 8 also mu (+-e_a +-e_b)/sqrt(2)
    (support along (1,1,1)/sqrt(3): mu sqrt(2/3)). The 6-D ball can be no larger than its moment projection's, and
    for small mu the force parts (support 1 along every axis) do not limit it: eps_l1 = mu/sqrt(3), mu sqrt(2/3)."""
    g = octahedral(mu, R=2.5)
    assert torque_length(g) == pytest.approx(2.5)
    e4, e8 = epsilon_l1(edge_wrenches(g, 4).reshape(-1, 6)), epsilon_l1(edge_wrenches(g, 8).reshape(-1, 6))
    assert e4.value == pytest.approx(mu / np.sqrt(3), rel=1e-9)
    assert e8.value == pytest.approx(mu * np.sqrt(2 / 3), rel=1e-9)
    # the weakest load of the N = 4 union is a pure moment along a cube diagonal
    np.testing.assert_allclose(np.abs(e4.direction), [0, 0, 0] + [1 / np.sqrt(3)] * 3, atol=1e-9)


@pytest.mark.parametrize("mu,N,expected", [(0.2, 4, 6 * 0.2 / np.sqrt(3)), (0.3, 4, 6 * 0.3 / np.sqrt(3)),
                                           (0.2, 8, 4 * 0.2)])
def test_epsilon_linf_of_the_octahedral_sphere_grasp_follows_from_geometry(mu, N, expected):
    """The Minkowski sum's support along a moment direction u adds each contact's best edge: along the diagonal
    (1,1,1)/sqrt(3) with N = 4 every contact gives mu/sqrt(3) (6 mu/sqrt(3) in all); along a moment axis with
    N = 8 the four contacts off that axis give mu each (4 mu). For small mu these are the sum's epsilon."""
    c = classic(octahedral(mu, R=2.5), cone_edges=N)
    assert c.force_closure
    assert c.epsilon_linf == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_epsilon_l1_equals_an_independent_hull_and_its_support_function(seed):
    rng = np.random.default_rng(seed)
    g = random_grasp(rng, n=int(rng.integers(4, 7)))
    N = int(rng.integers(4, 9))
    c = classic(g, cone_edges=N)
    W = my_wrenches(g, N, torque_length(g)).reshape(-1, 6)
    np.testing.assert_allclose(edge_wrenches(g, N).reshape(-1, 6), W, atol=1e-12, err_msg="edge wrenches")
    ref = hull_epsilon(W)
    assert c.force_closure == (ref > 1e-9)
    if ref > 1e-9:
        assert c.epsilon_l1 == pytest.approx(ref, rel=1e-9)
        # eps = min over unit v of h(v) = max_k v.w_k: never below it, attained at minus the weakest load direction
        h = (unit_sphere(4000, seed) @ W.T).max(axis=1)
        assert h.min() >= c.epsilon_l1 * (1 - 1e-12)
        assert (W @ -c.worst_l1).max() == pytest.approx(c.epsilon_l1, rel=1e-9)
    else:
        assert c.epsilon_l1 == 0.0 and c.notes


def minkowski_points(W3: np.ndarray) -> np.ndarray:
    """Every sum of one point of conv{0, w_i1..w_iN} per contact (vertices of the sum among them)."""
    choices = [np.vstack([np.zeros(6), Wi]) for Wi in W3]
    return np.array([np.sum(c, axis=0) for c in itertools.product(*choices)])


@pytest.mark.parametrize("seed", range(3))
def test_epsilon_linf_equals_the_hull_of_every_minkowski_sum_point(seed):
    rng = np.random.default_rng(10 + seed)
    g = random_grasp(rng, n=4)
    c = classic(g, cone_edges=4)
    W3 = my_wrenches(g, 4, torque_length(g))
    ref = hull_epsilon(minkowski_points(W3))  # 5^4 = 625 points
    if ref <= 1e-9:
        assert not c.force_closure and c.epsilon_linf == 0.0
        return
    assert c.epsilon_linf == pytest.approx(ref, rel=1e-8)
    h = np.maximum(np.einsum("ike,me->mik", W3, unit_sphere(3000, seed)).max(axis=2), 0).sum(axis=1)
    assert h.min() >= c.epsilon_linf * (1 - 1e-12)
    assert c.epsilon_linf >= c.epsilon_l1  # the sum contains the union


def test_duplicated_contacts_keep_epsilon_l1_and_double_epsilon_linf():
    """The union of a set with itself is the set; the Minkowski sum of a convex set with itself is twice it."""
    g = random_grasp(np.random.default_rng(3), n=5)
    twice = Grasp.from_arrays(np.vstack([g.points, g.points]), np.vstack([g.normals, g.normals]),
                              np.vstack([g.D, g.D]), mu=np.concatenate([g.mu, g.mu]))
    a, b = classic(g, cone_edges=6), classic(twice, cone_edges=6)
    assert a.force_closure
    assert b.epsilon_l1 == pytest.approx(a.epsilon_l1, rel=1e-9)
    assert b.epsilon_linf == pytest.approx(2 * a.epsilon_linf, rel=1e-8)


# ------------------------------------------------------------------------------ force-closure negatives


def test_normals_in_a_half_space_give_no_force_closure():
    rng = np.random.default_rng(5)
    P = rng.normal(size=(6, 3))
    P[:, 2] = -np.abs(P[:, 2]) - 0.5  # below the object, every normal pushing up: nothing resists a push down
    N = -P / np.linalg.norm(P, axis=1)[:, None]
    N[:, 2] = np.abs(N[:, 2]) + 0.3
    c = classic(Grasp.from_arrays(P, N, np.eye(18), mu=0.5))
    assert not c.force_closure and c.epsilon_l1 == 0.0 and c.epsilon_linf == 0.0
    assert c.rank == 6 and "not strictly inside" in c.notes[0]


def test_two_contacts_and_rank_deficient_grasps_give_a_note_not_a_qhull_error():
    two = Grasp.from_arrays([[1, 0, 0], [-1, 0, 0]], [[-1, 0, 0], [1, 0, 0]], np.eye(6), mu=0.8)
    assert analyze(two).rank_G == 5
    c = classic(two)
    assert not c.force_closure and c.epsilon_l1 == 0.0 and c.rank == 5 and "span only 5" in c.notes[0]
    frictionless = octahedral(0.0)  # forces through the centre: no moment at all (rank 3)
    c = classic(frictionless)
    assert not c.force_closure and c.rank == 3 and "span only 3" in c.notes[0]
    collinear = Grasp.from_arrays([[0, 0, -1], [0, 0, 0.2], [0, 0, 1]], [[0, 0, 1], [1, 0, 0], [0, 0, -1]],
                                  np.eye(9), mu=0.5)
    c = classic(collinear)
    assert analyze(collinear).rank_G == 5 and not c.force_closure and c.epsilon_linf == 0.0


# ------------------------------------------------------------------------------ invariances


def signed_permutation() -> np.ndarray:
    return np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], dtype=float)  # a proper rotation (det +1)


def test_classic_epsilon_is_invariant_under_rigid_motion_order_and_units():
    g = random_grasp(np.random.default_rng(7), n=5)
    base = classic(g)
    assert base.force_closure
    R, p = signed_permutation(), np.array([0.3, -2.0, 5.0])
    moved = Grasp.from_arrays(g.points @ R.T + p, g.normals @ R.T, g.D, mu=g.mu, origin=R @ g.origin + p)
    # the edge rule follows the world axes; a signed permutation maps it onto itself up to t1 -> -t1, i.e. the
    # edge set turned by pi, the same set for an even N
    c = classic(moved)
    assert c.epsilon_l1 == pytest.approx(base.epsilon_l1, rel=1e-9)
    assert c.epsilon_linf == pytest.approx(base.epsilon_linf, rel=1e-8)
    c = classic(g.permuted([3, 1, 4, 0, 2]))
    assert c.epsilon_l1 == pytest.approx(base.epsilon_l1, rel=1e-9)
    assert c.epsilon_linf == pytest.approx(base.epsilon_linf, rel=1e-8)
    big = Grasp.from_arrays(100 * g.points, g.normals, 100 * g.D, mu=g.mu, origin=100 * g.origin)
    c = classic(big)  # the default L scales with the lengths
    assert c.torque_length == pytest.approx(100 * base.torque_length)
    assert c.epsilon_l1 == pytest.approx(base.epsilon_l1, rel=1e-9)
    c = classic(big, torque_length=3.0 * 100)
    assert c.epsilon_l1 == pytest.approx(classic(g, torque_length=3.0).epsilon_l1, rel=1e-9)


def test_quasi_uniform_directions_are_unit_deterministic_and_spread():
    U = quasi_uniform_directions(200)
    np.testing.assert_allclose(np.linalg.norm(U, axis=1), 1.0, atol=1e-12)
    np.testing.assert_array_equal(U, quasi_uniform_directions(200))
    assert np.abs(U.mean(axis=0)).max() < 0.1  # no preferred direction
    D = default_directions(5)
    assert D.shape == (17, 6)
    np.testing.assert_array_equal(D[:2], [[1, 0, 0, 0, 0, 0], [-1, 0, 0, 0, 0, 0]])


# ------------------------------------------------------------------------------ hand-aware max loads


def cvxpy_max_load(g: Grasp, a, d, w0, full: bool) -> float:
    """max s with w0 + s d resisted: p = t, G t = -(w0 + s d), t - t_hat(w) in R(E) (or any t: full), cones."""
    import cvxpy as cp

    n = g.n
    t, s = cp.Variable(3 * n), cp.Variable()
    w = w0 + s * d
    cons = [g.G @ t == -w]
    if not full:
        Pp = np.eye(3 * n) - a.E @ a.E.T  # t + G_KR w must lie in R(E)
        cons.append(Pp @ (t + a.G_KR @ w) == 0)
    for i in range(n):
        p = t[3 * i:3 * i + 3]
        pn = g.normals[i] @ p
        cons += [cp.norm(p) <= g.f_max[i], pn >= g.f_min[i], cp.norm(p) <= np.sqrt(1 + g.mu[i] ** 2) * pn]
    prob = cp.Problem(cp.Maximize(s), cons)
    prob.solve(solver=cp.CLARABEL)
    assert prob.status == "optimal", prob.status
    return float(s.value)


def scaled(U, L):
    D = np.array(U, dtype=float)
    D[:, 3:] *= L
    return D


@pytest.mark.parametrize("which", ["fig1", "fig6"])
def test_every_max_load_is_certified_by_the_optimiser_and_by_cvxpy(which, request):
    g = request.getfixturevalue(which)
    a = analyze(g)
    q = quality(g, a, directions=4)
    w0 = q.load
    D = scaled(q.directions, q.torque_length)
    for k, d in enumerate(D):
        s = q.max_load_hand[k]
        assert 0 < s < np.inf, (k, s)
        optimize(g, a, load=w0 + 0.99 * s * d)  # resisted, strictly
        with pytest.raises(InfeasibleError):
            optimize(g, a, load=w0 + 1.01 * s * d)
        assert cvxpy_max_load(g, a, d, w0, full=False) == pytest.approx(s, rel=1e-6)
        assert cvxpy_max_load(g, a, d, w0, full=True) == pytest.approx(q.max_load_full[k], rel=1e-6)
    # hand <= full: every value is attained (a lower bound) and certified within 1e-6 of its optimum (conic.LOAD_ACCEPT)
    assert np.all(q.max_load_hand <= q.max_load_full * (1 + LOAD_ACCEPT))
    assert q.epsilon_hand == pytest.approx(q.max_load_hand.min()) and q.epsilon_full == pytest.approx(q.max_load_full.min())
    assert q.actuation_ratio == pytest.approx(q.epsilon_hand / q.epsilon_full)
    k = int(np.argmin(q.max_load_hand))
    np.testing.assert_array_equal(q.worst_hand.direction, q.directions[k])
    assert q.worst_hand.limiting and all("." in x for x in q.worst_hand.limiting)


def test_fig1_gripper_with_one_controllable_internal_force_has_a_small_actuation_ratio(fig1):
    """h = 1 of g = 3: the hand can squeeze in one way only, so most of what the contacts could resist is lost."""
    a = analyze(fig1)
    assert (a.h, a.g) == (1, 3)
    q = quality(fig1, a)
    assert q.actuation_ratio < 0.25, q.actuation_ratio
    # each value is attained and certified within conic.LOAD_ACCEPT of its optimum: hand <= full to that tolerance
    assert np.all(q.max_load_hand <= q.max_load_full * (1 + LOAD_ACCEPT))


def test_fully_actuated_hand_without_torque_limits_loses_nothing():
    rng = np.random.default_rng(11)
    g = random_grasp(rng, n=4, m=14)  # D has full row rank 12: every internal force is controllable
    a = analyze(g)
    assert a.h == a.g
    q = quality(g, a, directions=10)
    np.testing.assert_allclose(q.max_load_hand, q.max_load_full, rtol=1e-7, err_msg="hand vs full")
    assert q.actuation_ratio == pytest.approx(1.0, rel=1e-7)


def test_max_loads_invariant_under_rigid_motion_and_order_and_scale_with_force():
    rng = np.random.default_rng(12)
    g = random_grasp(rng, n=4, m=7)
    a = analyze(g)
    U = default_directions(6)
    L = torque_length(g)
    s0 = max_loads(g, U, a, length=L, base=g.load)[0]
    R, p = signed_permutation(), np.array([1.0, 2.0, -3.0])
    RR = np.kron(np.eye(2), R)
    moved = Grasp.from_arrays(g.points @ R.T + p, g.normals @ R.T, g.D @ np.eye(g.m), np.kron(np.eye(4), R) @ g.K @
                              np.kron(np.eye(4), R).T, mu=g.mu, f_min=g.f_min, f_max=g.f_max, origin=R @ g.origin + p,
                              load=RR @ g.load)
    np.testing.assert_allclose(max_loads(moved, U @ RR.T, None, length=L, base=moved.load)[0], s0, rtol=1e-6,
                               err_msg="rigid motion")
    perm = g.permuted([2, 0, 3, 1])
    np.testing.assert_allclose(max_loads(perm, U, None, length=L, base=g.load)[0], s0, rtol=1e-6, err_msg="order")
    k = 7.5
    strong = Grasp.from_arrays(g.points, g.normals, g.D, g.K, mu=g.mu, f_min=k * g.f_min, f_max=k * g.f_max,
                               origin=g.origin, load=k * g.load)
    np.testing.assert_allclose(max_loads(strong, U, None, length=L, base=strong.load)[0], k * s0, rtol=1e-6,
                               err_msg="force units")
    lam = 40.0
    big = Grasp.from_arrays(lam * g.points, g.normals, lam * g.D, g.K, mu=g.mu, f_min=g.f_min, f_max=g.f_max,
                            origin=lam * g.origin, load=np.concatenate([g.load[:3], lam * g.load[3:]]))
    np.testing.assert_allclose(max_loads(big, U, None, length=lam * L, base=big.load)[0], s0, rtol=1e-6,
                               err_msg="length units with L scaled")


def test_a_load_the_hand_cannot_resist_raises_infeasible(fig1):
    with pytest.raises(InfeasibleError):
        quality(fig1.with_load([400.0, 0, 0, 0, 800, -400]), directions=0)


def test_directions_not_in_the_range_of_G_are_zero_for_both():
    two = Grasp.from_arrays([[1, 0, 0], [-1, 0, 0]], [[-1, 0, 0], [1, 0, 0]], np.eye(6), mu=0.8, f_min=0.1)
    q = quality(two, directions=0)
    k = 6  # +mx: the moment about the line through both contacts
    assert q.max_load_hand[k] == 0.0 and q.max_load_full[k] == 0.0
    assert q.epsilon_hand == 0.0 and np.isnan(q.actuation_ratio) and not q.force_closure
    assert q.limiting_hand[k] == ("equilibrium (not in R(G))",)


def test_torque_limits_lower_the_hand_loads_name_the_joints_and_leave_the_full_loads(fig6):
    if not hasattr(fig6, "with_torque_limits"):
        pytest.skip("joint torque limits (Grasp.with_torque_limits) are not in this checkout")
    a = analyze(fig6)
    free = quality(fig6, a, directions=8)
    tau = np.abs(optimize(fig6, a).torques)
    limited = fig6.with_torque_limits(1.3 * tau.max())  # w0 stays strictly resistible
    al = analyze(limited)
    q = quality(limited, al, directions=8)
    assert set(q.torque_limits) == set(fig6.joint_names)
    assert np.all(q.max_load_hand <= free.max_load_hand * (1 + 1e-9))
    np.testing.assert_allclose(q.max_load_full, free.max_load_full, rtol=1e-9, err_msg="full: no torque limits")
    by_torque = [k for k, lim in enumerate(q.limiting_hand) if any(x.endswith(".torque") for x in lim)]
    assert by_torque, q.limiting_hand
    assert all(x.split(".")[0] in fig6.joint_names for x in q.limiting_hand[by_torque[0]] if x.endswith(".torque"))
    k = by_torque[0]
    d = scaled(q.directions[k:k + 1], q.torque_length)[0]
    s = q.max_load_hand[k]
    optimize(limited, al, load=q.load + 0.99 * s * d)
    with pytest.raises(InfeasibleError):
        optimize(limited, al, load=q.load + 1.01 * s * d)
