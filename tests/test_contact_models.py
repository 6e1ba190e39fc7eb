"""Contact models in the maths core (issue 12): the grasp matrix, the layout of t and the analysis of grasps with
soft-finger and frictionless contacts, checked against independent computations written here."""

from __future__ import annotations

import json

import numpy as np
import pytest

from powergrasp import Grasp, analyze
from powergrasp.contact_models import Layout, force_part, jacobian_rows, layout_of, wrench_basis
from powergrasp.linalg import subspace_sin


def _rot(seed: int) -> np.ndarray:
    Q, R = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    Q = Q * np.sign(np.diag(R))
    return Q if np.linalg.det(Q) > 0 else -Q


def _wrench(points, normals, models, t, origin) -> np.ndarray:
    """The object wrench of contact components t, written out contact by contact (no grasp matrix)."""
    w = np.zeros(6)
    k = 0
    for p, nrm, model in zip(points, normals, models):
        if model == "frictionless":
            f, m = nrm * t[k], 0.0
            k += 1
        else:
            f = t[k : k + 3]
            m = t[k + 3] if model == "soft" else 0.0
            k += 4 if model == "soft" else 3
        w[:3] += f
        w[3:] += np.cross(p - origin, f) + m * nrm
    return w


def _rank(M: np.ndarray) -> int:
    s = np.linalg.svd(M, compute_uv=False)
    return int(np.sum(s > 1e-9 * s[0])) if s.size else 0


def _pinch(model: str, torsion_joint: bool = True) -> Grasp:
    """Two pads squeezing along x; each finger moves its pad in x, y, z (3 joints) and, for soft pads with
    ``torsion_joint``, turns it about the pinch axis (a 4th joint)."""
    P = np.array([[0.03, 0.0, 0.0], [-0.03, 0.0, 0.0]])
    N = -P / np.linalg.norm(P, axis=1)[:, None]
    Jv = np.zeros((6, 8))
    Jw = np.zeros((6, 8))
    for i in range(2):
        Jv[3 * i : 3 * i + 3, 4 * i : 4 * i + 3] = np.eye(3)
        if torsion_joint:
            Jw[3 * i : 3 * i + 3, 4 * i + 3] = -N[i]  # the pad turns about the x axis
    lay = layout_of(model, 2)
    D = jacobian_rows(lay, N, Jv, Jw)
    return Grasp.from_arrays(P, N, D, 1000.0, model=model, mu_torsion=0.005, load=np.zeros(6))


def _mixed(seed: int = 0, m: int = 9) -> Grasp:
    """Five contacts on a sphere with all three models, a random hand Jacobian and a random block stiffness."""
    rng = np.random.default_rng(seed)
    models = ("point", "soft", "frictionless", "soft", "point")
    n = len(models)
    P = rng.normal(size=(n, 3))
    P /= np.linalg.norm(P, axis=1)[:, None]
    P *= 0.05
    N = -P / np.linalg.norm(P, axis=1)[:, None]
    lay = layout_of(models, n)
    D = jacobian_rows(lay, N, rng.normal(size=(3 * n, m)) * 0.04, rng.normal(size=(3 * n, m)))
    blocks = []
    for model in models:
        k = {"point": 3, "soft": 4, "frictionless": 1}[model]
        X = rng.normal(size=(k, k))
        blocks.append(X @ X.T + k * np.eye(k))
    K = np.zeros((lay.c, lay.c))
    for i, B in enumerate(blocks):
        K[lay.rows(i), lay.rows(i)] = B * 500.0
    return Grasp.from_arrays(P, N, D, K, model=models, mu=0.6, mu_torsion=0.004,
                             load=np.array([0.2, -0.1, 1.5, 0.01, 0.02, -0.005]))


# ------------------------------------------------------------------------------------------------ layout and G
def test_layout_rows_and_components():
    lay = layout_of(("point", "soft", "frictionless"), 3)
    assert (lay.c, lay.uniform) == (8, False)
    assert [lay.rows(i) for i in range(3)] == [slice(0, 3), slice(3, 7), slice(7, 8)]
    assert lay.rows_of([2, 0]).tolist() == [7, 0, 1, 2]
    assert lay.components(1) == ("f_x", "f_y", "f_z", "m_n")
    assert layout_of(None, 4).uniform and layout_of(["point"] * 4, 4).c == 12
    with pytest.raises(ValueError, match="contact 2: unknown contact model 'hard'"):
        layout_of(["point", "hard"], 2)
    with pytest.raises(ValueError, match="one per contact"):
        layout_of(["point"], 2)


def test_grasp_matrix_is_the_wrench_of_every_model():
    g = _mixed(1)
    assert g.c == 3 + 4 + 1 + 4 + 3 and g.G.shape == (6, g.c)
    rng = np.random.default_rng(5)
    for _ in range(3):
        t = rng.normal(size=g.c)
        np.testing.assert_allclose(g.G @ t, _wrench(g.points, g.normals, g.models, t, g.origin), atol=1e-14)
    # a point grasp keeps the paper's G, and the wrench basis agrees with it
    pts = np.random.default_rng(2).normal(size=(4, 3))
    gp = Grasp.from_arrays(pts, -pts, np.eye(12), 1.0)
    assert gp.models == () and gp.layout.uniform
    np.testing.assert_array_equal(wrench_basis(layout_of(None, 4), pts, gp.normals), gp.G)


def test_force_part_and_jacobian_rows():
    g = _mixed(2)
    rng = np.random.default_rng(3)
    t = rng.normal(size=g.c)
    F, M = force_part(g.layout, g.normals, t)
    # the wrench of the forces and moments force_part returns is G t
    w = np.zeros(6)
    for i in range(g.n):
        w[:3] += F[i, :, 0]
        w[3:] += np.cross(g.points[i] - g.origin, F[i, :, 0]) + M[i, 0] * g.normals[i]
    np.testing.assert_allclose(w, g.G @ t, atol=1e-14)
    assert np.all(M[[0, 2, 4], 0] == 0.0)
    # D's rows: the power of the components along the link motions (t . D dq = sum f . v + m_n (n . omega))
    Jv, Jw = rng.normal(size=(3 * g.n, 4)), rng.normal(size=(3 * g.n, 4))
    D = jacobian_rows(g.layout, g.normals, Jv, Jw)
    dq = rng.normal(size=4)
    v, om = (Jv @ dq).reshape(g.n, 3), (Jw @ dq).reshape(g.n, 3)
    power = sum(F[i, :, 0] @ v[i] + M[i, 0] * (g.normals[i] @ om[i]) for i in range(g.n))
    assert t @ D @ dq == pytest.approx(power, rel=1e-12)
    with pytest.raises(ValueError, match="angular Jacobian"):
        jacobian_rows(g.layout, g.normals, Jv)


def test_grasp_checks_the_models_fields():
    P = np.array([[0.03, 0, 0], [-0.03, 0, 0.0]])
    with pytest.raises(ValueError, match="mu_torsion"):
        Grasp.from_arrays(P, -P, np.eye(8), 1.0, model="soft")
    with pytest.raises(ValueError, match="mu_torsion of soft contact 2"):
        Grasp.from_arrays(P, -P, np.eye(8), 1.0, model="soft", mu_torsion=[0.01, 0.0])
    with pytest.raises(ValueError, match=r"c = 8 \(the contacts' components\) rows"):
        Grasp.from_arrays(P, -P, np.eye(6), 1.0, model="soft", mu_torsion=0.01)
    with pytest.raises(ValueError, match=r"K must have shape \(2, 2\)"):
        Grasp.from_arrays(P, -P, np.eye(2), np.eye(6), model="frictionless")
    with pytest.raises(ValueError, match="positive definite"):
        Grasp.from_arrays(P, -P, np.eye(2), np.diag([1.0, -1.0]), model="frictionless")
    g = Grasp.from_arrays(P, -P, np.eye(7), 1.0, model=["soft", "point"], mu_torsion=0.01)
    assert g.mu_torsion.tolist() == [0.01, 0.0] and g.models == ("soft", "point")
    # a point grasp: no models, no torsion (the fields as before)
    g0 = Grasp.from_arrays(P, -P, np.eye(6), 1.0, mu_torsion=0.01)
    assert g0.models == () and g0.mu_torsion is None


# ------------------------------------------------------------------------------------------------ analysis
def test_pinch_resists_torsion_only_with_soft_pads():
    point, soft = analyze(_pinch("point")), analyze(_pinch("soft"))
    # point pads: no torque about the pinch axis (x), one internal force (the squeeze)
    assert (point.rank_G, point.g, point.h) == (5, 1, 1)
    np.testing.assert_allclose(np.abs(point.wrench_null[:, 0]), [0, 0, 0, 1, 0, 0], atol=1e-12)
    # soft pads: every wrench, and two internal forces (the squeeze and the pads' opposed torsions), both
    # controllable when each pad can turn
    assert (soft.rank_G, soft.g, soft.h) == (6, 2, 2) and soft.wrench_null.shape == (6, 0)
    twist = np.zeros(8)
    twist[[3, 7]] = 1.0  # equal torsional moments about opposite normals: no net wrench
    np.testing.assert_allclose(soft.G @ twist, 0, atol=1e-15)
    assert subspace_sin(soft.E, np.column_stack([twist / np.sqrt(2), np.r_[1, 0, 0, 0, -1, 0, 0, 0] / np.sqrt(2)])) < 1e-9
    assert soft.E_agrees
    # soft pads that cannot turn: the torsion is internal but not controllable
    stiff = analyze(_pinch("soft", torsion_joint=False))
    assert (stiff.rank_G, stiff.g, stiff.h) == (6, 2, 1)
    np.testing.assert_allclose(np.abs(stiff.uncontrollable[:, 0]), twist / np.sqrt(2), atol=1e-9)


def test_frictionless_grasp_matches_an_independent_count():
    rng = np.random.default_rng(7)
    n = 7
    P = rng.normal(size=(n, 3))
    N = -P / np.linalg.norm(P, axis=1)[:, None] + 0.5 * rng.normal(size=(n, 3))  # (not all through one point)
    N /= np.linalg.norm(N, axis=1)[:, None]
    D = rng.normal(size=(n, 4))
    g = Grasp.from_arrays(P, N, D, 1.0, model="frictionless")
    a = analyze(g)
    Gf = np.vstack([N.T, np.cross(P, N).T])  # unit normal forces' wrenches
    assert a.rank_G == _rank(Gf) == 6 and a.g == n - 6
    np.testing.assert_allclose(Gf @ a.A, 0, atol=1e-12)
    # controllable internal forces: the null-space part of K D (K = I), as the paper's E' = R((I - G_K^R G) K D)
    Pn = a.A @ a.A.T
    assert a.h == _rank(Pn @ D) and subspace_sin(a.E, np.linalg.svd(Pn @ D)[0][:, : a.h]) < 1e-9


def test_mixed_analysis_agrees_with_itself_and_is_serialisable():
    g = _mixed(3)
    a = analyze(g)
    assert a.E.shape == (g.c, a.h) and a.E_agrees and a.g == g.c - a.rank_G
    np.testing.assert_allclose(g.G @ a.E, 0, atol=1e-12)
    np.testing.assert_allclose(a.E.T @ a.E, np.eye(a.h), atol=1e-12)
    # t_hat = -G_K^R w is in equilibrium with the load and a stiffness-weighted least-squares force
    np.testing.assert_allclose(g.G @ a.particular_forces, -g.load, atol=1e-12)
    d = json.loads(json.dumps(a.to_dict()))
    assert d["c"] == g.c and d["models"] == list(g.models)
    assert d["layout"][2] == {"contact": "c3", "model": "frictionless", "rows": [7, 8], "components": ["f_n"]}
    shares = a.uncontrollable_by_contact() + a.shares(a.E)
    assert all(0.0 <= s.share <= 1.0 + 1e-12 for s in shares)
    fr = a.shares(a.E)[2]  # a frictionless contact's force is along its normal
    assert fr.directions == () or abs(abs(np.dot(fr.directions[0], g.normals[2])) - 1) < 1e-12


def _moved(g: Grasp, R: np.ndarray, p: np.ndarray) -> Grasp:
    """The grasp after the rigid motion x -> R x + p: force rows and 3 x 3 stiffness blocks turn, a soft contact's
    torsion and a frictionless contact's normal component are scalars."""
    lay = g.layout
    T = np.zeros((g.c, g.c))
    for i, model in enumerate(lay.models):
        r = lay.rows(i)
        if model == "frictionless":
            T[r, r] = 1.0
        else:
            T[r.start : r.start + 3, r.start : r.start + 3] = R
            if model == "soft":
                T[r.start + 3, r.start + 3] = 1.0
    load = np.concatenate([R @ g.load[:3], R @ g.load[3:]])  # (its moment is about the moved origin)
    return Grasp.from_arrays(g.points @ R.T + p, g.normals @ R.T, T @ g.D, T @ g.K @ T.T, model=g.models,
                             mu=g.mu, mu_torsion=g.mu_torsion, f_min=g.f_min, f_max=g.f_max, origin=R @ g.origin + p,
                             load=load), T


def _scaled(g: Grasp, s: float) -> tuple[Grasp, np.ndarray]:
    """The grasp in other length units (lengths x s): force rows of D x s, torsion rows unchanged; linear
    stiffness / s, torsional x s; moments x s."""
    lay = g.layout
    S = np.ones(g.c)  # t' = S t
    for i, model in enumerate(lay.models):
        if model == "soft":
            S[lay.rows(i).start + 3] = s
    load = g.load * np.r_[1, 1, 1, s, s, s]
    D = g.D * (s / S)[:, None]  # delta c' = D' dq: force rows x s, torsion rows (rad) x 1
    K = g.K * np.outer(S, S) / s  # t' = K' delta c'
    return Grasp.from_arrays(g.points * s, g.normals, D, K, model=g.models, mu=g.mu, mu_torsion=g.mu_torsion * s,
                             f_min=g.f_min, f_max=g.f_max, origin=g.origin * s, load=load), S


@pytest.mark.parametrize("seed", [0, 4])
def test_mixed_analysis_is_invariant_under_rigid_motion_units_and_order(seed):
    g = _mixed(seed, m=5)  # (h = 5 of g = 9: E is a proper subspace of the internal forces)
    a = analyze(g)
    # rigid motion
    g2, T = _moved(g, _rot(seed + 10), np.array([0.3, -0.2, 0.5]))
    a2 = analyze(g2)
    assert (a2.rank_G, a2.g, a2.q, a2.h) == (a.rank_G, a.g, a.q, a.h)
    assert a.h == 5 and subspace_sin(a2.E, T @ a.E) < 1e-8
    np.testing.assert_allclose(a2.particular_torques, a.particular_torques, rtol=1e-9, atol=1e-12)
    # units: lengths in millimetres
    g3, S = _scaled(g, 1000.0)
    a3 = analyze(g3)
    assert (a3.rank_G, a3.g, a3.q, a3.h) == (a.rank_G, a.g, a.q, a.h)
    assert subspace_sin(a3.E, np.linalg.qr(S[:, None] * a.E)[0]) < 1e-8
    np.testing.assert_allclose(a3.particular_torques, 1000.0 * a.particular_torques, rtol=1e-8)
    np.testing.assert_allclose(a3.particular_forces, S * a.particular_forces, rtol=1e-8, atol=1e-12)
    # contact order
    order = [3, 0, 4, 2, 1]
    g4 = g.permuted(order)
    assert g4.models == tuple(g.models[i] for i in order)
    a4 = analyze(g4)
    rows = g.layout.rows_of(order)
    assert (a4.rank_G, a4.g, a4.q, a4.h) == (a.rank_G, a.g, a.q, a.h)
    np.testing.assert_array_equal(g4.G, g.G[:, rows])
    assert subspace_sin(a4.E, a.E[rows]) < 1e-9
    np.testing.assert_allclose(a4.particular_forces, a.particular_forces[rows], atol=1e-12)


# ------------------------------------------------------------------------------------------------ refusals
def test_classic_metrics_of_every_model():
    from powergrasp.quality import classic, edge_wrenches

    # two soft pads close a pinch (they resist the twist about its axis); two point pads do not
    P = np.array([[0.03, 0.0, 0.0], [-0.03, 0.0, 0.0]])
    pts = Grasp.from_arrays(P, -P, np.eye(6), 1.0, mu=0.8)
    soft = Grasp.from_arrays(P, -P, np.eye(8), 1.0, model="soft", mu=0.8, mu_torsion=0.01)
    assert not classic(pts).force_closure and classic(soft).force_closure
    # the limits: a point contact with mu = 0 is a frictionless one, a soft one with mu_torsion -> 0 a point one
    rng = np.random.default_rng(3)
    Q = rng.normal(size=(9, 3))
    Nq = -Q / np.linalg.norm(Q, axis=1)[:, None] + 0.4 * rng.normal(size=(9, 3))
    fr = Grasp.from_arrays(Q, Nq, np.eye(9), 1.0, model="frictionless")
    p0 = Grasp.from_arrays(Q, Nq, np.eye(27), 1.0, mu=0.0)
    c_fr, c_p0 = classic(fr), classic(p0)
    assert c_fr.epsilon_l1 == pytest.approx(c_p0.epsilon_l1, rel=1e-9, abs=1e-12)
    assert c_fr.epsilon_linf == pytest.approx(c_p0.epsilon_linf, rel=1e-9, abs=1e-12)
    models = ["soft", "point"] * 4 + ["soft"]
    D = np.eye(layout_of(models, 9).c)
    sq = Grasp.from_arrays(Q, Nq, D, 1.0, model=models, mu=0.6, mu_torsion=1e-12)
    pq = Grasp.from_arrays(Q, Nq, np.eye(27), 1.0, mu=0.6)
    assert classic(sq).epsilon_l1 == pytest.approx(classic(pq).epsilon_l1, rel=1e-8)
    assert classic(sq).epsilon_linf == pytest.approx(classic(pq).epsilon_linf, rel=1e-8)
    # a soft contact's primitive wrenches lie on its limit surface |(f_t, m_n / mu_torsion)| = mu f_n, f_n = 1
    W = edge_wrenches(soft, 8, 1.0)
    nrm = soft.normals[0]
    f, m = W[0, :, :3], (W[0, :, 3:] - np.cross(soft.points[0] - soft.origin, W[0, :, :3])) @ nrm
    ft = f - np.outer(f @ nrm, nrm)
    np.testing.assert_allclose(f @ nrm, 1.0, atol=1e-12)
    np.testing.assert_allclose(np.hypot(np.linalg.norm(ft, axis=1), m / 0.01), 0.8, atol=1e-12)


def test_layout_is_a_frozen_description():
    lay = Layout(("soft", "point"))
    assert lay.describe(["a", "b"])[0] == {"contact": "a", "model": "soft", "rows": [0, 4],
                                           "components": ["f_x", "f_y", "f_z", "m_n"]}
    with pytest.raises(AttributeError):
        lay.models = ("point",)  # type: ignore[misc]
