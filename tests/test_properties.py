"""Property-based tests (hypothesis) on random hands and contact sets.

Random arrays (D, K, points, normals) for the analysis, random small URDF chains for the whole
pipeline. Checked: rigid-motion and unit invariance of g, q, h (and of E as a subspace); G E = 0;
E inside R(K D) + R(K G^T); contact reordering permutes the results and changes nothing else; the
optimum (powergrasp.optimize) strictly feasible and in equilibrium.
"""

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from powergrasp.analysis import analyze
from powergrasp.grasp import Grasp
from powergrasp.hand import Hand
from powergrasp.linalg import subspace_sin
from powergrasp.loading import build_grasp
from powergrasp.spec import parse_spec

from conftest import FIG6, assert_norm_close

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def blockdiag(R, n):
    return np.kron(np.eye(n), R)


@st.composite
def grasps(draw):
    """A random grasp: n contacts, m joints, some contacts on the palm (zero rows), SPD per-contact K."""
    n = draw(st.integers(1, 6))
    m = draw(st.integers(0, 7))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    P = rng.normal(size=(n, 3))
    N = rng.normal(size=(n, 3))
    N /= np.linalg.norm(N, axis=1)[:, None]
    D = rng.normal(size=(3 * n, m))
    palm = rng.random(n) < 0.3
    for i in np.flatnonzero(palm):
        D[3 * i : 3 * i + 3] = 0
    if m >= 2 and draw(st.booleans()):  # a dependent column (coupled or redundant joints)
        D[:, -1] = D[:, 0] * rng.normal()
    Ks = []
    for _ in range(n):
        A = rng.normal(size=(3, 3))
        Ks.append(A @ A.T + 0.5 * np.eye(3))
    K = np.kron(np.eye(n), np.eye(3)) * 0
    for i, Ki in enumerate(Ks):
        K[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = Ki
    w = rng.normal(size=6)
    return Grasp.from_arrays(P, N, D, K, origin=rng.normal(size=3), load=w)


def maxabs(M):
    return float(np.abs(M).max()) if np.size(M) else 0.0


def same_space(U, W, tol=1e-6):
    return U.shape[1] == W.shape[1] and subspace_sin(U, W) < tol


@SETTINGS
@given(grasps(), st.integers(0, 2**32 - 1))
def test_rigid_motion_invariance(g0, seed):
    rng = np.random.default_rng(seed)
    R = Rotation.random(random_state=seed).as_matrix()
    t = rng.normal(size=3) * 10
    n = g0.n
    Rb = blockdiag(R, n)
    g1 = Grasp.from_arrays(
        g0.points @ R.T + t, g0.normals @ R.T, Rb @ g0.D, Rb @ g0.K @ Rb.T,
        origin=R @ g0.origin + t, load=np.concatenate([R @ g0.load[:3], R @ g0.load[3:]]),
    )
    a0, a1 = analyze(g0), analyze(g1)
    assert (a0.rank_G, a0.g, a0.q, a0.h) == (a1.rank_G, a1.g, a1.q, a1.h)
    assert same_space(Rb @ a0.E, a1.E)
    assert same_space(Rb @ a0.uncontrollable, a1.uncontrollable)
    np.testing.assert_allclose(Rb @ a0.particular_forces, a1.particular_forces, atol=1e-8 * (1 + np.abs(a0.particular_forces).max()))


@SETTINGS
@given(grasps(), st.floats(1e-3, 1e3))
def test_unit_invariance(g0, s):
    # lengths x s: points, origin, D (length per rad) scale by s; K (force per length) by 1/s; moments by s
    g1 = Grasp.from_arrays(
        g0.points * s, g0.normals, g0.D * s, g0.K / s, origin=g0.origin * s,
        load=np.concatenate([g0.load[:3], g0.load[3:] * s]),
    )
    a0, a1 = analyze(g0), analyze(g1)
    assert (a0.rank_G, a0.g, a0.q, a0.h) == (a1.rank_G, a1.g, a1.q, a1.h)
    assert same_space(a0.E, a1.E)
    np.testing.assert_allclose(a0.particular_forces, a1.particular_forces, atol=1e-7 * (1 + np.abs(a0.particular_forces).max()))


@SETTINGS
@given(grasps())
def test_E_is_internal_and_realisable(gr):
    a = analyze(gr)
    scale = max(1.0, np.abs(a.G).max())
    assert maxabs(a.G @ a.E) <= 1e-9 * scale
    assert maxabs(a.G @ a.uncontrollable) <= 1e-9 * scale
    assert maxabs(a.E.T @ a.uncontrollable) <= 1e-9
    assert a.h <= min(a.g, gr.m)
    # E inside R(K D) + R(K G^T)
    M = np.hstack([gr.K @ gr.D, gr.K @ a.G.T])
    U, s, _ = np.linalg.svd(M, full_matrices=False)
    U = U[:, s > 1e-10 * s[0]] if s.size and s[0] > 0 else U[:, :0]
    if a.h:
        assert_norm_close(U @ (U.T @ a.E), a.E, atol=1e-7, err_msg="E projected on R(K D) + R(K G^T)")
    assert a.E_agrees


@SETTINGS
@given(grasps(), st.randoms(use_true_random=False))
def test_contact_reordering(gr, rnd):
    order = list(range(gr.n))
    rnd.shuffle(order)
    gp = gr.permuted(order)
    a0, a1 = analyze(gr), analyze(gp)
    assert (a0.rank_G, a0.g, a0.q, a0.h) == (a1.rank_G, a1.g, a1.q, a1.h)
    rows = (3 * np.asarray(order)[:, None] + np.arange(3)).ravel()
    assert same_space(a0.E[rows], a1.E)
    assert same_space(a0.uncontrollable[rows], a1.uncontrollable)
    np.testing.assert_allclose(a0.particular_forces[rows], a1.particular_forces, atol=1e-8 * (1 + np.abs(a0.particular_forces).max()))
    np.testing.assert_allclose(a0.particular_torques, a1.particular_torques, atol=1e-8 * (1 + maxabs(a0.particular_torques)))
    s0 = {s.contact: s.share for s in a0.uncontrollable_by_contact()}
    s1 = {s.contact: s.share for s in a1.uncontrollable_by_contact()}
    assert s0.keys() == s1.keys() and all(abs(s0[k] - s1[k]) < 1e-7 for k in s0)


# ---- random URDF chains, through the whole loader -------------------------------------------------

@st.composite
def chains(draw):
    """A random serial chain (revolute/prismatic joints, random origins and axes) in a random world placement."""
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    k = draw(st.integers(1, 4))
    parts = ["<robot name='chain'>", "<link name='world'/>", "<link name='palm'/>"]
    xyz, rpy = rng.normal(size=3), rng.uniform(-np.pi, np.pi, 3)
    parts.append(f"<joint name='mount' type='fixed'><parent link='world'/><child link='palm'/>"
                 f"<origin xyz='{' '.join(map(str, xyz))}' rpy='{' '.join(map(str, rpy))}'/></joint>")
    parent = "palm"
    for j in range(k):
        kind = draw(st.sampled_from(["revolute", "prismatic"]))
        o = rng.normal(size=3)
        ax = rng.normal(size=3)
        ax /= np.linalg.norm(ax)
        parts.append(f"<link name='l{j}'/>")
        parts.append(f"<joint name='j{j}' type='{kind}'><parent link='{parent}'/><child link='l{j}'/>"
                     f"<origin xyz='{' '.join(map(str, o))}'/><axis xyz='{' '.join(map(str, ax))}'/>"
                     f"<limit lower='-3' upper='3' effort='1' velocity='1'/></joint>")
        parent = f"l{j}"
    parts.append("</robot>")
    n = draw(st.integers(2, 5))
    links = ["palm"] + [f"l{j}" for j in range(k)]
    contacts = ["contacts:"]
    for _ in range(n):
        p, nn = rng.normal(size=3), rng.normal(size=3)
        contacts.append(f"  - {{link: {links[rng.integers(len(links))]}, point: {p.tolist()}, normal: {nn.tolist()}}}")
    conf = {f"j{j}": float(rng.uniform(-1, 1)) for j in range(k)}
    return "\n".join(parts), "configuration: " + str(conf).replace("'", "") + "\n" + "\n".join(contacts) + "\n", xyz, rpy


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(chains())
def test_random_chains_world_placement_invariance(tmp_path_factory, chain):
    urdf, text, xyz, rpy = chain
    d = tmp_path_factory.mktemp("chain")
    u = d / "c.urdf"
    u.write_text(urdf)
    # the same hand with the mount at the identity
    u0 = d / "c0.urdf"
    u0.write_text(urdf.replace(f"xyz='{' '.join(map(str, xyz))}' rpy='{' '.join(map(str, rpy))}'", "xyz='0 0 0' rpy='0 0 0'"))
    spec = parse_spec(text, "c.yaml")  # points and normals in link frames: they move with the mount
    a1 = analyze(build_grasp(Hand.from_urdf(u), spec).grasp)
    a0 = analyze(build_grasp(Hand.from_urdf(u0), spec).grasp)
    assert (a0.rank_G, a0.g, a0.q, a0.h) == (a1.rank_G, a1.g, a1.q, a1.h)
    R = Rotation.from_euler("xyz", rpy).as_matrix()  # URDF rpy: R = Rz Ry Rx (extrinsic x, y, z)
    assert same_space(blockdiag(R, a0.n) @ a0.E, a1.E)
    np.testing.assert_allclose(a1.grasp.points, a0.grasp.points @ R.T + xyz, rtol=1e-5, atol=1e-9,
                               err_msg="contact points of the moved hand")


# ---- the optimum ----

@settings(max_examples=15, deadline=None)
@given(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5))
def test_optimum_strictly_feasible_and_in_equilibrium(fx, fy, fz):
    from powergrasp.errors import InfeasibleError
    from powergrasp.loading import load_grasp
    from powergrasp.optimize import optimize

    lg = load_grasp(*FIG6)
    gr = lg.grasp
    w = np.array([fx, fy, fz, 0, 0, 0])
    try:
        sol = optimize(gr, load=w)
    except InfeasibleError:
        assume(False)
    assert sol.feasible
    assert np.all(sol.margins < 0)  # every sigma_ij < 0: strictly feasible
    t = sol.forces.reshape(-1)
    np.testing.assert_allclose(gr.G @ t, -w, rtol=0, atol=1e-8 * (1 + np.abs(t).max()), err_msg="equilibrium G t + w = 0")
    np.testing.assert_allclose(sol.torques, gr.D.T @ t, atol=1e-8 * (1 + np.abs(t).max()))
