"""The reduced analysis route with soft-finger and frictionless contacts: what the dense route reports, and the paper's
definitions written here with each contact's own wrench basis.

Grasps with contact models other than point once always took the dense route (the reduced one applied K in 3 x 3
blocks); the reduced route now applies K by the layout (diagonal, or the dense K), so a soft grasp of a hundred
contacts costs what a point grasp does.
"""

from __future__ import annotations

import numpy as np
import pytest

from powergrasp import Grasp
from powergrasp.analysis import analyze
from powergrasp.contact_models import jacobian_rows, layout_of

from test_analysis_fast import _sphere as sphere_of_radius_3
from test_analysis_scaling import _null, _range, assert_oriented, assert_same_analysis


def _sphere(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """:func:`test_analysis_fast._sphere` at a hand's size (radius 5 cm), the normals of unit length."""
    P, N = sphere_of_radius_3(n, rng)
    return P * (0.05 / 3.0), N / np.linalg.norm(N, axis=1)[:, None]


def _grasp(models, m: int, seed: int, coupled: bool) -> Grasp:
    rng = np.random.default_rng(seed)
    n = len(models)
    P, N = _sphere(n, rng)
    lay = layout_of(models, n)
    D = jacobian_rows(lay, N, rng.normal(size=(3 * n, m)) * 0.04, rng.normal(size=(3 * n, m)))
    K = np.zeros((lay.c, lay.c))
    for i, model in enumerate(models):
        k = lay.sizes[i]
        if coupled:
            X = rng.normal(size=(k, k))
            B = X @ X.T + k * np.eye(k)
        else:
            B = np.diag(rng.uniform(0.5, 2.0, k))
        if model == "soft":
            B[3, :] *= 0.004
            B[:, 3] *= 0.004
        K[lay.rows(i), lay.rows(i)] = 500.0 * B
    return Grasp.from_arrays(P, N, D, K, model=list(models), mu=0.6, mu_torsion=0.004,
                             load=np.array([0.2, -0.1, 1.5, 0.01, 0.02, -0.005]))


CYCLE = ("point", "soft", "frictionless")
CASES = [
    ("all soft n=24 m=80 diagonal K", _grasp(["soft"] * 24, 80, 1, False)),
    ("mixed n=30 m=70 coupled K", _grasp([CYCLE[i % 3] for i in range(30)], 70, 2, True)),
    ("mixed n=40 m=66 diagonal K (under-actuated)", _grasp([CYCLE[(i * 7) % 3] for i in range(40)], 66, 3, False)),
    ("soft and frictionless n=20 m=100 (fully actuated)", _grasp(["soft", "frictionless"] * 10, 100, 4, False)),
]


def independent(gr: Grasp, tol: float = 1e-9) -> dict:
    """g, q, h, E and E' from the paper's definitions with the grasp's wrench basis G (moments about the centroid
    divided by the length scale: the same null space), written without powergrasp.analysis."""
    c = gr.points.mean(axis=0)
    L = float(np.sqrt(np.mean(np.sum((gr.points - c) ** 2, axis=1))))
    G = gr.G
    v = c - gr.origin
    Sv = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    Gc = np.vstack([G[:3], (G[3:] - Sv @ G[:3]) / L])
    A = _null(Gc, tol)
    K, D = gr.K, gr.D
    Q = np.hstack([A, -K @ D, K @ G.T])
    Qn = Q / np.where(np.linalg.norm(Q, axis=0) > 0, np.linalg.norm(Q, axis=0), 1.0)
    Bn = _null(Qn, tol)
    g = A.shape[1]
    E = _range(A @ Bn[:g], tol, 1.0)
    P = K @ Gc.T @ np.linalg.pinv(Gc @ K @ Gc.T, rcond=1e-12) @ Gc
    KDn = K @ D / np.where(np.linalg.norm(K @ D, axis=0) > 0, np.linalg.norm(K @ D, axis=0), 1.0)
    Mc = A @ (A.T @ ((np.eye(gr.c) - P) @ KDn))
    return {"g": g, "q": Bn.shape[1], "h": E.shape[1], "E": E, "E_check": _range(Mc, tol, 1.0)}


@pytest.mark.parametrize("what,grasp", CASES, ids=[c[0] for c in CASES])
def test_reduced_route_reports_what_the_dense_route_reports_with_contact_models(what: str, grasp: Grasp) -> None:
    fast, dense = analyze(grasp, dense=False), analyze(grasp, dense=True)
    assert fast._reduced is not None, f"{what}: the reduced route answered"
    assert dense._reduced is None
    assert_same_analysis(fast, dense, what)  # ranks, decisions, bases column for column, G_K^R, t_hat
    ind = independent(grasp)
    assert (fast.g, fast.q, fast.h) == (ind["g"], ind["q"], ind["h"]), what
    for name in ("E", "E_check"):
        U, V = getattr(fast, name), ind[name]
        assert U.shape == V.shape, f"{what}: {name}"
        np.testing.assert_allclose(U @ U.T, V @ V.T, atol=1e-8, err_msg=f"{what}: {name} vs the paper's definition")
    assert_oriented(fast, what)


def test_a_large_soft_grasp_takes_the_reduced_route_by_default() -> None:
    """Above the dense route's size (16 contacts) the default is the reduced route, also for soft contacts."""
    a = analyze(CASES[0][1])
    assert a._reduced is not None and a.h > 0
