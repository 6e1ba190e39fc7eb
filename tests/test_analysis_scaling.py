"""The analysis that scales (issue 15) and its one orientation rule.

* The reduced route (``analyze(..., dense=False)``) reports what the paper's dense route reports
  (``dense=True``): the same g, q, h, rank decisions, the same E, E' and uncontrollable bases column for column
  (one orientation rule, :func:`powergrasp.analysis.orient_basis`, in both), the same particular solution.
* Both agree with an independent computation written here (null spaces by SVD, G_K^R by the pseudo-inverse):
  same dimensions, the same subspaces, and the production E read through the joint torques obeys the rule.
* 2,000 contacts: completes without a (3n)^2 array (peak memory bound), the shapes are right.
* Short reprs (issue 14)."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from conftest import CONTACTS, FIG1, FIG6, random_grasp, run_python
from powergrasp import Grasp, load_grasp
from powergrasp.analysis import ORIENT_ROW, Analysis, analyze, orient_basis, stiffness_apply
from powergrasp.blas import blas_threads
from powergrasp.linalg import stiffness_blocks, subspace_sin

NOISE_GAP = 1e11  # a gap above this is a kept singular value over round-off: both routes only agree it is huge


# ------------------------------------------------------------------------------------- independent computation
def _null(M: np.ndarray, tol: float) -> np.ndarray:
    U, s, Vt = np.linalg.svd(M)
    r = int(np.sum(s > tol * s[0])) if s.size and s[0] > 0 else 0
    return Vt[r:].T


def _range(M: np.ndarray, tol: float, ref: float) -> np.ndarray:
    U, s, _ = np.linalg.svd(M)
    return U[:, : int(np.sum(s > tol * ref))]


def independent(gr: Grasp, tol: float = 1e-9) -> dict:
    """g, q, h and the subspaces from the paper's definitions, written without powergrasp.analysis: N(G) from the
    SVD of G with moments about the centroid divided by the length scale (the same null space as G), N(Q) of the
    unit-column Q, E = R(A B1), E' = R((I - G_K^R G) K D) with G_K^R = K G^T (G K G^T)^+."""
    n3 = 3 * gr.n
    c = gr.points.mean(axis=0)
    L = float(np.sqrt(np.mean(np.sum((gr.points - c) ** 2, axis=1))))

    def S(v):  # S(v) f = v x f
        return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])

    Gc = np.vstack([np.hstack([np.eye(3)] * gr.n), np.hstack([S(p - c) for p in gr.points]) / L])
    A = _null(Gc, tol)
    K, D, G = gr.K, gr.D, gr.G
    Q = np.hstack([A, -K @ D, K @ G.T])
    Qn = Q / np.where(np.linalg.norm(Q, axis=0) > 0, np.linalg.norm(Q, axis=0), 1.0)
    Bn = _null(Qn, tol)
    g = A.shape[1]
    E = _range(A @ Bn[:g], tol, 1.0) if Bn.size and g else np.zeros((n3, 0))
    # P = G_K^R G, the projector onto R(K G^T) along N(G), does not depend on the reference point: from Gc
    P = K @ Gc.T @ np.linalg.pinv(Gc @ K @ Gc.T, rcond=1e-12) @ Gc
    KDn = K @ D / np.where(np.linalg.norm(K @ D, axis=0) > 0, np.linalg.norm(K @ D, axis=0), 1.0)
    Mc = (np.eye(n3) - P) @ KDn
    Mc = A @ (A.T @ Mc)
    E2 = _range(Mc, tol, 1.0) if Mc.size else np.zeros((n3, 0))
    return {"g": g, "q": Bn.shape[1], "h": E.shape[1], "A": A, "E": E, "E_check": E2, "P": P}


# ------------------------------------------------------------------------------------------------- the cases
def _coupled_K(rng: np.random.Generator, n: int) -> np.ndarray:
    X = rng.normal(size=(3 * n, 3 * n))
    return X @ X.T / (3 * n) + np.eye(3 * n)


def _cases() -> list[tuple[str, Grasp]]:
    rng = np.random.default_rng(15)
    out: list[tuple[str, Grasp]] = []
    for k in range(10):
        n = int(rng.integers(3, 25))
        out.append((f"random n={n} #{k}", random_grasp(rng, n=n, m=int(rng.integers(1, 3 * n + 4)))))
    for n in (3, 5, 9, 16):  # fully actuated: h = g
        out.append((f"fully actuated n={n}", random_grasp(rng, n=n, m=3 * n)))
    for n in (4, 7, 12):  # redundant joints: motions that are rigid-body motions, a repeated column, a zero column
        base = random_grasp(rng, n=n, m=4)
        D = np.column_stack([base.D, np.linalg.solve(base.K, base.K @ base.G.T[:, :2]), base.D[:, :1], np.zeros(3 * n)])
        out.append((f"redundant joints n={n}", Grasp.from_arrays(base.points, base.normals, D, base.K, load=base.load)))
        rigid = base.G.T[:, 1:4].copy()  # only rigid-body joint motions: h = 0
        out.append((f"rigid-body joints only n={n}", Grasp.from_arrays(base.points, base.normals, rigid, base.K,
                                                                       load=base.load)))
    for n in (3, 6, 20):  # rank G < 6: collinear contacts
        pts = np.column_stack([np.linspace(-1, 1, n), np.zeros(n), np.zeros(n)])
        nrm = np.tile([0.0, 0.0, 1.0], (n, 1))
        out.append((f"collinear (rank G 5) n={n}", Grasp.from_arrays(pts, nrm, rng.normal(size=(3 * n, 5)), 2.0)))
    for n in (5, 18):  # a coupled transmission: 3 actuators drive 6 joints through a coupling matrix (tendons)
        base = random_grasp(rng, n=n, m=6)
        C = np.array([[1.0, 0, 0], [0.5, 0, 0], [0, 1, 0], [0, 0.7, 0.3], [0, 0, 1], [0, 0, -0.4]])
        out.append((f"coupled transmission n={n}", Grasp.from_arrays(base.points, base.normals, base.D @ C, base.K,
                                                                     load=base.load)))
    for n in (4, 17):  # a coupled (not block-diagonal) stiffness
        base = random_grasp(rng, n=n, m=6)
        out.append((f"coupled K n={n}", Grasp.from_arrays(base.points, base.normals, base.D, _coupled_K(rng, n),
                                                          load=base.load)))
    far = random_grasp(rng, n=20, m=8)  # far from the origin, centimetre-sized stiffness
    out.append(("far origin n=20", Grasp.from_arrays(far.points * 100 + 1e4, far.normals, far.D * 100, far.K * 1e3,
                                                     origin=(0, 0, 0), load=far.load)))
    sym = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])  # symmetric: repeated s
    out.append(("octahedron, identity D", Grasp.from_arrays(2 * sym, -sym, np.eye(18)[:, :12], 1.0)))
    return out


CASES = _cases()


def assert_same_analysis(fast: Analysis, dense: Analysis, what: str) -> None:
    """Everything the dense route reports, the reduced one reports too, column for column (to round-off)."""
    assert (fast.rank_G, fast.g, fast.q, fast.h) == (dense.rank_G, dense.g, dense.q, dense.h), what
    assert fast.E_agrees == dense.E_agrees, what
    for key in ("G", "Q", "E", "E_check"):
        df, dd = fast.decisions[key], dense.decisions[key]
        assert df.rank == dd.rank, f"{what}: rank of {key}"
        ref = max(1.0, float(dd.singular_values[0]) if dd.singular_values.size else 1.0)
        np.testing.assert_allclose(df.singular_values, dd.singular_values, rtol=1e-7, atol=1e-9 * ref,
                                   err_msg=f"{what}: singular values of {key}")
        if min(df.gap, dd.gap) < NOISE_GAP:
            s_d = float(dd.singular_values[dd.rank]) / ref
            assert df.gap == pytest.approx(dd.gap, rel=1e-6 + 1e-13 / s_d), f"{what}: gap of {key}"
    # a basis is known to ~ eps / (smallest kept singular value, smallest gap between them)
    tiny = [float(d.singular_values[d.rank - 1]) for d in (dense.decisions["E"], dense.decisions["E_check"]) if d.rank]
    close = 1e-10 + 1e-13 / min(tiny, default=1.0)
    for name in ("E", "E_check", "uncontrollable", "G_KR"):
        Mf, Md = getattr(fast, name), getattr(dense, name)
        assert Mf.shape == Md.shape, f"{what}: shape of {name}"
        scale = max(1.0, float(np.abs(Md).max(initial=0.0)))
        np.testing.assert_allclose(Mf, Md, atol=close * scale, rtol=0, err_msg=f"{what}: {name} column for column")
    np.testing.assert_allclose(fast.E.T @ fast.E, np.eye(fast.h), atol=1e-12, err_msg=what)
    if dense.particular_forces is not None:
        s = max(1.0, float(np.abs(dense.particular_forces).max()))
        np.testing.assert_allclose(fast.particular_forces, dense.particular_forces, atol=1e-10 * s, err_msg=what)
        np.testing.assert_allclose(fast.particular_torques, dense.particular_torques, atol=1e-9 * s, err_msg=what)
    assert fast.equilibrium_tol == dense.equilibrium_tol, what
    np.testing.assert_array_equal(fast.A, dense.A, err_msg=f"{what}: A is the dense route's own")
    assert fast.B.shape == dense.B.shape, what
    np.testing.assert_allclose(fast.Q @ fast.B, 0, atol=1e-9 * max(1.0, float(np.abs(fast.Q).max())), err_msg=what)


def assert_oriented(a: Analysis, what: str) -> None:
    """The rule, checked on the output: a column whose singular value is not repeated has its torque at the last
    joint it clearly drives (more than ORIENT_ROW of its largest torque) positive."""
    s = a.decisions["E"].singular_values[: a.h]
    T = (a.grasp.D.T @ a.E)[::-1]  # from the last joint to the first
    for j in range(a.h):
        apart = all(abs(s[j] - s[i]) > 1e-6 * s[0] for i in range(a.h) if i != j)
        if not apart:
            continue
        col = T[:, j]
        first = int(np.flatnonzero(np.abs(col) > ORIENT_ROW * np.abs(col).max())[0])
        assert col[first] > 0, f"{what}: column {j} torques {col}"


@pytest.mark.parametrize("what,grasp", CASES, ids=[c[0] for c in CASES])
def test_reduced_route_matches_dense_and_independent(what: str, grasp: Grasp) -> None:
    fast, dense = analyze(grasp, dense=False), analyze(grasp, dense=True)
    assert_same_analysis(fast, dense, what)
    ind = independent(grasp)
    assert (fast.g, fast.q, fast.h) == (ind["g"], ind["q"], ind["h"]), what
    assert subspace_sin(fast.E, ind["E"]) < 1e-8, f"{what}: R(E) vs the independent R(A B1)"
    assert subspace_sin(fast.E_check, ind["E_check"]) < 1e-8, f"{what}: R(E') vs the independent one"
    assert subspace_sin(fast.A, ind["A"]) < 1e-8, what
    np.testing.assert_allclose(fast.G_KR @ grasp.G, ind["P"], atol=1e-8, err_msg=f"{what}: G_K^R G")
    if fast.h:
        # the uncontrollable forces: orthonormal, inside N(G), orthogonal to E, together with E all of N(G)
        U = fast.uncontrollable
        np.testing.assert_allclose(np.hstack([U, fast.E]).T @ np.hstack([U, fast.E]), np.eye(fast.g), atol=1e-10)
        np.testing.assert_allclose(grasp.G @ U, 0, atol=1e-9 * max(1.0, float(np.abs(grasp.G).max())))
    assert_oriented(fast, what)


@pytest.mark.parametrize("what,grasp", CASES[:6], ids=[c[0] for c in CASES[:6]])
def test_q_from_ranks(what: str, grasp: Grasp) -> None:
    """q = g + m + 6 - rank Q with rank Q = 3n (R(A) + R(K G^T) is everything), so q = m + 6 - rank G."""
    a = analyze(grasp, dense=False)
    assert a.q == grasp.m + 6 - a.rank_G == a.Q.shape[1] - 3 * grasp.n, what


BUNDLED = {"fig1": FIG1, "fig6": FIG6, "allegro_power": ("allegro_right_hand", CONTACTS / "allegro_power.yaml"),
           "allegro_fingertip": ("allegro_right_hand", CONTACTS / "allegro_fingertip.yaml")}


@pytest.mark.parametrize("name", list(BUNDLED))
def test_bundled_files_same_by_both_routes(name: str) -> None:
    gr = load_grasp(*BUNDLED[name]).grasp
    a = analyze(gr)
    assert_same_analysis(analyze(gr, dense=False), a, name)
    np.testing.assert_array_equal(analyze(gr, dense=True).E, a.E, err_msg="small grasps take the dense route")
    ind = independent(gr)
    assert (a.g, a.q, a.h) == (ind["g"], ind["q"], ind["h"]) and subspace_sin(a.E, ind["E"]) < 1e-9
    assert_oriented(a, name)


def test_fig1_keeps_the_documented_sign():
    """fig1_simulate.yaml and the tests start the fig. 1 controller at y0 = -11.9 (a strictly feasible squeeze):
    the sign of fig. 1's single E column stays as it always was (its joint torque D^T E > 0)."""
    a = analyze(load_grasp(*FIG1).grasp)
    assert a.h == 1 and float((a.grasp.D.T @ a.E)[0, 0]) > 0
    assert a.E[1, 0] < 0  # the y component at c1 (the finger pushes the object along -y for y > 0)


# ------------------------------------------------------------------------------------------------ orientation
def test_orientation_depends_only_on_the_subspaces():
    """Flipping columns, and rotating inside a repeated singular value, give the same oriented basis."""
    rng = np.random.default_rng(7)
    N, m = 30, 8
    T = rng.normal(size=(m, N))
    U = np.linalg.qr(rng.normal(size=(N, 6)))[0]
    s = np.array([0.9, 0.7, 0.7, 0.7, 0.4, 0.2])  # one cluster of three
    ref = orient_basis(U, s, T)
    np.testing.assert_allclose(ref.T @ ref, np.eye(6), atol=1e-13)
    for _ in range(5):
        R3 = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        flips = np.diag(rng.choice([-1.0, 1.0], 6))
        V = U @ flips
        V[:, 1:4] = V[:, 1:4] @ R3
        np.testing.assert_allclose(orient_basis(V, s, T), ref, atol=1e-12)
    for j in (0, 4, 5):  # a single column only changes sign
        assert np.allclose(ref[:, j], U[:, j]) or np.allclose(ref[:, j], -U[:, j]), j
    # the cluster's torques form an echelon: its first column has a positive first torque row ...
    Tc = T @ ref[:, 1:4]
    i0 = int(np.flatnonzero(np.linalg.norm(T @ U[:, 1:4], axis=1) > ORIENT_ROW * np.linalg.norm(T @ U[:, 1:4],
                                                                                                  axis=1).max())[0])
    assert Tc[i0, 0] > 0 and np.allclose(Tc[i0, 1:], 0, atol=1e-12)
    # ... and without T (contact-force rows) the same invariance holds for one cluster of everything
    np.testing.assert_allclose(orient_basis(U @ np.linalg.qr(rng.normal(size=(6, 6)))[0]), orient_basis(U), atol=1e-12)


def test_orientation_of_a_single_column_by_hand():
    T = np.array([[0.0, 0.0, 1e-16], [0.0, -2.0, 1.0]])  # the first torque row is round-off: the second decides
    u = np.array([[0.0], [0.6], [0.8]])
    assert orient_basis(u, np.array([1.0]), T)[1, 0] == pytest.approx(-0.6)
    assert orient_basis(-u, np.array([1.0]), T)[1, 0] == pytest.approx(-0.6)
    assert orient_basis(u, np.array([1.0]), np.zeros((2, 3)))[1, 0] == pytest.approx(0.6)  # no torque: read U


# ------------------------------------------------------------------------------------------------ stiffness
def test_stiffness_blocks_and_apply() -> None:
    rng = np.random.default_rng(3)
    n = 5
    Kb = rng.normal(size=(n, 3, 3))
    K = np.zeros((3 * n, 3 * n))
    for i in range(n):
        K[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = Kb[i]
    np.testing.assert_array_equal(stiffness_blocks(K), Kb)
    X = rng.normal(size=(3 * n, 4))
    np.testing.assert_allclose(stiffness_apply(K, X), K @ X, atol=1e-13)
    K[0, 14] = 1e-300  # one entry outside the blocks: applied as the dense matrix
    assert stiffness_blocks(K) is None
    np.testing.assert_array_equal(stiffness_apply(K, X), K @ X)


def test_blas_threads_give_the_same_analysis() -> None:
    gr = random_grasp(np.random.default_rng(4), n=40, m=30)
    with blas_threads(1.0):  # one thread
        one = analyze(gr, dense=False)
    with blas_threads(1e300):  # left alone (two on this machine)
        other = analyze(gr, dense=False)
    for name in ("E", "E_check", "G_KR"):
        np.testing.assert_allclose(getattr(one, name), getattr(other, name), atol=1e-13, rtol=0, err_msg=name)
    assert (one.g, one.q, one.h) == (other.g, other.q, other.h)


# ------------------------------------------------------------------------------------------------ big grasps
def _sphere_grasp(n: int, m: int, seed: int = 0) -> Grasp:
    """n contacts on a sphere, m joints, diagonal K (Grasp.from_arrays checks K block by block: O(n))."""
    rng = np.random.default_rng(seed)
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    phi = np.pi * (1 + 5**0.5) * k
    rho = np.sqrt(1 - z**2)
    P = 3.0 * np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)
    return Grasp.from_arrays(P, -P, rng.normal(size=(3 * n, m)), rng.uniform(0.5, 2.0, 3 * n),
                             load=np.array([0.0, 0.0, -1.0, 0.1, 0.0, 0.0]))


def test_2000_contacts_complete_without_a_square_array() -> None:
    """2,000 contacts, 16 joints: the analysis's peak memory stays O(n (m + 6)), far below one (3n)^2 array."""
    n, m = 2000, 16
    gr = _sphere_grasp(n, m)
    tracemalloc.start()
    try:
        a = analyze(gr)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    n3 = 3 * n
    square = 8 * n3 * n3  # one (3n)^2 float array: 288 MB
    bound = 8 * n3 * (m + 12) * 12  # a dozen (3n) x (m + 12) arrays: 32 MB
    assert peak < bound < square / 8, f"peak {peak / 1e6:.1f} MB, bound {bound / 1e6:.1f} MB"
    assert (a.rank_G, a.g, a.q, a.h) == (6, n3 - 6, m, m)
    assert a.E.shape == (n3, m) and a.E_check.shape == (n3, m) and a.G_KR.shape == (n3, 6)
    assert a.E_agrees and a.particular_forces.shape == (n3,) and a.particular_torques.shape == (m,)
    assert "uncontrollable" not in a.__dict__ or a.__dict__["uncontrollable"] is None
    shares = a.uncontrollable_by_contact()  # from 3 x 3 blocks, no (3n)^2 basis
    assert len(shares) == n and sum(s.share for s in shares) == pytest.approx(1.0)
    np.testing.assert_allclose(gr.G @ a.E, 0, atol=1e-10)
    np.testing.assert_allclose(gr.G @ a.particular_forces + gr.load, 0, atol=1e-10)
    assert_oriented(a, "2,000 contacts")
    assert len(repr(a)) < 1000


def test_large_grasp_lazy_bases_by_qr() -> None:
    """Above 3n = 600 the lazy B and uncontrollable come from QR routes: the uncontrollable basis equals the dense
    route's (same orientation rule), B spans the same null space, the per-contact shares agree."""
    gr = _sphere_grasp(210, 12, seed=2)
    fast, dense = analyze(gr), analyze(gr, dense=True)
    shares = fast.uncontrollable_by_contact()
    assert fast.__dict__.get("uncontrollable") is None  # the shares did not need the (3n)^2 basis
    for s, t in zip(shares, dense.uncontrollable_by_contact()):
        assert s.share == pytest.approx(t.share, abs=1e-12)
        assert s.normal_fraction == pytest.approx(t.normal_fraction, abs=1e-9)
    assert_same_analysis(fast, dense, "n=210, m=12")
    Bn = fast.B * np.linalg.norm(fast.Q, axis=0)[:, None]
    np.testing.assert_allclose(Bn.T @ Bn, np.eye(fast.q), atol=1e-10)
    assert subspace_sin(Bn, dense.B * np.linalg.norm(dense.Q, axis=0)[:, None]) < 1e-8


# ------------------------------------------------------------------------------------------------ reprs, imports
def test_short_repr_and_html() -> None:
    a = analyze(load_grasp("allegro_right_hand", CONTACTS / "allegro_power.yaml").grasp)
    r = repr(a)
    assert len(r) < 1000, len(r)
    for part in (f"n={a.n}", f"m={a.m}", f"g={a.g}", f"q={a.q}", f"h={a.h}", "rank_G=6", f"uncontrollable={a.g - a.h}",
                 f"E={3 * a.n}x{a.h}", "E_agrees=True", "equilibrium=ok"):
        assert part in r, (part, r)
    h = a._repr_html_()
    assert h.startswith("<table") and len(h) < 4000
    for part in (f"<td style='text-align:right'>{a.g}</td>", f"<td style='text-align:right'>{a.h}</td>", "agrees"):
        assert part in h, part
    line = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]])  # collinear: no moment about x is resistible
    bad = analyze(Grasp.from_arrays(line, np.tile([0, 0, 1.0], (3, 1)), np.eye(9)[:, :2], load=[0, 0, 0, 5.0, 0, 0]))
    assert bad.equilibrium(bad.grasp.load).ok is False and "NOT in R(G)" in repr(bad)


def test_analyze_imports_no_scipy():
    """``powergrasp analyze`` (table and --json, which prints the readable basis) runs without importing scipy."""
    code = ("import sys\nfrom powergrasp_cli.main import main\n"
            "for extra in ([], ['--json']):\n"
            "    try:\n        main(['analyze', sys.argv[1], sys.argv[2], *extra])\n"
            "    except SystemExit as exc:\n        assert not exc.code, exc.code\n"
            "print('SCIPY', sorted(m for m in sys.modules if m == 'scipy' or m.startswith('scipy.')), file=sys.stderr)\n")
    r = run_python(code, *FIG6)
    assert r.code == 0, r.err
    assert "SCIPY []" in r.err, r.err[-500:]
