"""The paper's two examples: printed D and G, g, q, h, and the structure of E."""

from __future__ import annotations

import numpy as np
import pytest

from powergrasp import analyze
from powergrasp.linalg import subspace_sin

from conftest import FIG1_DT, FIG1_G, FIG1_K, FIG1_LOAD, FIG6_D, FIG6_LOAD, FIG6_NORMALS, FIG6_POINTS
from conftest import FIG1_NORMALS, FIG1_POINTS, assert_norm_close


def test_fig1_files_give_printed_D_G_K(fig1_loaded):
    gr = fig1_loaded.grasp
    assert gr.joint_names == ("finger_joint",)
    np.testing.assert_allclose(gr.D[:, 0], FIG1_DT, atol=1e-12)
    np.testing.assert_allclose(gr.G, FIG1_G, atol=1e-12)
    np.testing.assert_allclose(gr.K, FIG1_K, atol=1e-12)
    np.testing.assert_allclose(gr.points, FIG1_POINTS, atol=1e-12)
    np.testing.assert_allclose(gr.normals, FIG1_NORMALS, atol=1e-12)
    np.testing.assert_allclose(gr.load, FIG1_LOAD, atol=1e-12)


def test_fig6_files_give_printed_D_entry_by_entry(fig6_loaded):
    gr = fig6_loaded.grasp
    assert gr.joint_names == tuple(f"joint{k}" for k in range(1, 7))
    np.testing.assert_allclose(gr.D, FIG6_D, atol=1e-12)
    np.testing.assert_allclose(gr.points, FIG6_POINTS, atol=1e-12)
    np.testing.assert_allclose(gr.normals, FIG6_NORMALS, atol=1e-12)
    np.testing.assert_allclose(gr.K, np.eye(12))
    np.testing.assert_allclose(gr.load, FIG6_LOAD, atol=1e-12)


def test_fig6_G_matches_printed_blocks(fig6_loaded):
    G = fig6_loaded.grasp.G
    # Rows of the printed G^T that the OCR kept intact (docs/paper-notes.md: G = [I; S(c_i)]).
    GT = G.T
    np.testing.assert_allclose(GT[0], [1, 0, 0, 0, 1, 0])
    np.testing.assert_allclose(GT[1], [0, 1, 0, -1, 0, 0])
    np.testing.assert_allclose(GT[4], [0, 1, 0, -1, 0, 2])
    np.testing.assert_allclose(GT[5], [0, 0, 1, 0, -2, 0])
    np.testing.assert_allclose(GT[6], [1, 0, 0, 0, 1, -3])
    np.testing.assert_allclose(GT[8], [0, 0, 1, 3, 0, 0])
    for i, c in enumerate(FIG6_POINTS):
        np.testing.assert_allclose(G[:3, 3 * i : 3 * i + 3], np.eye(3))
        S = G[3:, 3 * i : 3 * i + 3]
        v = np.array([0.3, -1.1, 2.0])
        np.testing.assert_allclose(S @ v, np.cross(c, v))


@pytest.mark.parametrize("which", ["fig1_loaded", "fig1_arrays"])
def test_fig1_structure(which, request):
    a = analyze(request.getfixturevalue(which).grasp if which.endswith("loaded") else request.getfixturevalue(which))
    assert (a.rank_G, a.g, a.q, a.h) == (6, 3, 1, 1)
    assert a.E_agrees
    # The single controllable internal force: the finger pushes c1 along +y against the palm.
    e = a.E[:, 0] * np.sign(a.E[4, 0])
    expected = np.array([0, -2, 0, 0, 1, 0, 0, 1, 0]) / np.sqrt(6)
    np.testing.assert_allclose(e, expected, atol=1e-12)


@pytest.mark.parametrize("which", ["fig6_loaded", "fig6_arrays"])
def test_fig6_structure(which, request):
    obj = request.getfixturevalue(which)
    a = analyze(obj.grasp if which.endswith("loaded") else obj)
    assert (a.rank_G, a.g, a.q, a.h) == (6, 6, 6, 4)
    assert a.E_agrees and a.E_angle_sin < 1e-10
    # The printed E's first and third columns survived the OCR intact: both internal, both controllable.
    for col in ([1, 0, 0, -1, 0, 0, 1, 0, 0, -1, 0, 0], [0, 0, 1, 0, 0, -1, 0, 0, -1, 0, 0, 1]):
        v = np.array(col, dtype=float)
        np.testing.assert_allclose(a.G @ v, 0, atol=1e-12)
        assert_norm_close(a.E @ (a.E.T @ v), v, rtol=1e-10, err_msg=f"printed E column {col} projected on R(E)")
    # Squeezing finger 1 against finger 2 along y is controllable (the prismatic joints), but how
    # that squeeze splits between the first links (c1-c3) and the last links (c2-c4) is not: no
    # joint distributes a y force between a finger's first and last link.
    whole = np.array([0, 1, 0, 0, 1, 0, 0, -1, 0, 0, -1, 0], dtype=float)
    split = np.array([0, 1, 0, 0, -1, 0, 0, -1, 0, 0, 1, 0], dtype=float)
    for v in (whole, split):
        np.testing.assert_allclose(a.G @ v, 0, atol=1e-12)
    assert_norm_close(a.E @ (a.E.T @ whole), whole, atol=1e-10, err_msg="the whole squeeze projected on R(E)")
    assert_norm_close(a.E.T @ split, 0, atol=1e-10, err_msg="E^T (the split squeeze)")
    assert_norm_close(a.uncontrollable @ (a.uncontrollable.T @ split), split, atol=1e-10,
                      err_msg="the split squeeze projected on the uncontrollable space")


def test_fig1_particular_solution(fig1_arrays):
    a = analyze(fig1_arrays)
    t = a.particular_forces
    G = fig1_arrays.G
    np.testing.assert_allclose(G @ t + FIG1_LOAD, 0, atol=1e-12)
    # It lies in R(K G^T): t = K G^T lam for some lam.
    lam, *_ = np.linalg.lstsq(FIG1_K @ G.T, t, rcond=None)
    np.testing.assert_allclose(FIG1_K @ G.T @ lam, t, atol=1e-10)
    np.testing.assert_allclose(a.particular_torques, FIG1_DT @ t, atol=1e-12)


def test_E_is_internal_and_realisable(fig6_arrays, fig1_arrays):
    for gr in (fig1_arrays, fig6_arrays):
        a = analyze(gr)
        np.testing.assert_allclose(gr.G @ a.E, 0, atol=1e-12)
        np.testing.assert_allclose(a.E.T @ a.E, np.eye(a.h), atol=1e-12)
        # E in R(K D) + R(K G^T)
        S = np.hstack([gr.K @ gr.D, gr.K @ gr.G.T])
        coef, *_ = np.linalg.lstsq(S, a.E, rcond=None)
        np.testing.assert_allclose(S @ coef, a.E, atol=1e-10)
        # Q B = 0 and E = basis of R(A B1)
        np.testing.assert_allclose(a.Q @ a.B, 0, atol=1e-10)
        AB1 = a.A @ a.B[: a.g]
        U = np.linalg.svd(AB1, full_matrices=False)[0][:, : a.h]
        assert subspace_sin(U, a.E) < 1e-10


def test_uncontrollable_complements_E_in_null_space(fig1_arrays, fig6_arrays):
    for gr in (fig1_arrays, fig6_arrays):
        a = analyze(gr)
        U = a.uncontrollable
        assert U.shape[1] == a.g - a.h
        np.testing.assert_allclose(gr.G @ U, 0, atol=1e-12)
        np.testing.assert_allclose(U.T @ a.E, 0, atol=1e-12)
        np.testing.assert_allclose(U.T @ U, np.eye(a.g - a.h), atol=1e-12)
        # E and U together span N(G)
        assert subspace_sin(np.hstack([a.E, U]), a.A) < 1e-10
        # No uncontrollable direction is reachable by the hand: outside R(KD) + R(KG^T)
        S = np.hstack([gr.K @ gr.D, gr.K @ gr.G.T])
        coef, *_ = np.linalg.lstsq(S, U, rcond=None)
        assert np.linalg.norm(S @ coef - U, axis=0).min() > 1e-3
        shares = a.uncontrollable_by_contact()
        assert sum(s.share for s in shares) == pytest.approx(1.0)


def test_fig1_uncontrollable_is_the_palm_squeeze(fig1_arrays):
    # Opposing forces between c2 and c3 (along c2 - c3) are internal but not realisable.
    a = analyze(fig1_arrays)
    v = np.zeros(9)
    d = np.array([0, 0, 1.0])
    v[3:6], v[6:9] = -d, d
    np.testing.assert_allclose(fig1_arrays.G @ v, 0, atol=1e-12)
    assert_norm_close(a.E.T @ v, 0, atol=1e-12, err_msg="E^T (palm squeeze)")
    assert_norm_close(a.uncontrollable @ (a.uncontrollable.T @ v), v, atol=1e-12,
                      err_msg="palm squeeze projected on the uncontrollable space")


def test_tolerance_is_reported_and_used(fig6_arrays):
    a = analyze(fig6_arrays, tol=1e-6)
    assert a.tol == 1e-6
    assert a.to_dict()["tolerance"] == 1e-6
    with pytest.raises(ValueError):
        analyze(fig6_arrays, tol=0.0)
