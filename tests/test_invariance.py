"""The analysis does not depend on where the scene is, how it is turned, its units or the contact order."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.linalg import block_diag

from powergrasp import Grasp, analyze
from powergrasp.linalg import subspace_sin


def _rigid(gr: Grasp, R: np.ndarray, p: np.ndarray, s: float = 1.0, prismatic=()) -> Grasp:
    """Rotate by R, translate by p, scale lengths by s (revolute columns of D scale by s)."""
    n = gr.n
    Rb = block_diag(*[R] * n)
    D = Rb @ gr.D
    for j in range(gr.m):
        if j not in prismatic:
            D[:, j] *= s
    w = None
    if gr.load is not None:
        w = np.concatenate([R @ gr.load[:3], s * (R @ gr.load[3:])])
    return Grasp.from_arrays(
        s * (gr.points @ R.T) + p,
        gr.normals @ R.T,
        D,
        Rb @ gr.K @ Rb.T / s,
        mu=gr.mu,
        f_min=gr.f_min,
        f_max=gr.f_max,
        origin=s * (R @ gr.origin) + p,
        load=w,
        contact_names=gr.contact_names,
        joint_names=gr.joint_names,
    )


CASES = [
    (Rotation.from_euler("xyz", [0.3, -1.2, 2.0]).as_matrix(), np.array([5.0, -3.0, 12.0]), 1.0),
    (np.eye(3), np.zeros(3), 0.01),  # cm -> m
    (np.eye(3), np.zeros(3), 1000.0),
    (Rotation.from_euler("zyx", [1.0, 0.2, -0.4]).as_matrix(), np.array([-100.0, 40.0, 7.0]), 0.001),
]


@pytest.mark.parametrize("R,p,s", CASES)
def test_rigid_motion_and_units(fig1_arrays, fig6_arrays, R, p, s):
    for gr, prismatic in ((fig1_arrays, ()), (fig6_arrays, (0, 3))):
        a = analyze(gr)
        moved = _rigid(gr, R, p, s, prismatic)
        b = analyze(moved)
        assert (b.rank_G, b.g, b.q, b.h) == (a.rank_G, a.g, a.q, a.h)
        Rb = block_diag(*[R] * gr.n)
        assert subspace_sin(Rb @ a.E, b.E) < 1e-9
        assert subspace_sin(Rb @ a.uncontrollable, b.uncontrollable) < 1e-9
        # forces do not change with lengths; they turn with the scene
        np.testing.assert_allclose(b.particular_forces, Rb @ a.particular_forces, atol=1e-9)
        for sa, sb in zip(a.uncontrollable_by_contact(), b.uncontrollable_by_contact()):
            assert sb.share == pytest.approx(sa.share, abs=1e-9)
            assert sb.normal_fraction == pytest.approx(sa.normal_fraction, abs=1e-9)


def test_object_origin_does_not_matter(fig6_arrays):
    a = analyze(fig6_arrays)
    o = np.array([10.0, -4.0, 2.0])
    w = fig6_arrays.load
    # the same physical load expressed about o
    w_o = np.concatenate([w[:3], w[3:] - np.cross(o, w[:3])])
    gr = Grasp.from_arrays(
        fig6_arrays.points, fig6_arrays.normals, fig6_arrays.D, fig6_arrays.K, origin=o, load=w_o
    )
    b = analyze(gr)
    assert (b.g, b.q, b.h) == (a.g, a.q, a.h)
    np.testing.assert_allclose(b.particular_forces, a.particular_forces, atol=1e-12)
    assert subspace_sin(a.E, b.E) < 1e-10


@pytest.mark.parametrize("order", [[2, 0, 1], [1, 2, 0]])
def test_contact_order_fig1(fig1_arrays, order):
    a = analyze(fig1_arrays)
    b = analyze(fig1_arrays.permuted(order))
    rows = (3 * np.asarray(order)[:, None] + np.arange(3)).ravel()
    assert (b.g, b.q, b.h) == (a.g, a.q, a.h)
    assert subspace_sin(a.E[rows], b.E) < 1e-10
    assert subspace_sin(a.uncontrollable[rows], b.uncontrollable) < 1e-10
    np.testing.assert_allclose(b.particular_forces, a.particular_forces[rows], atol=1e-12)
    assert b.grasp.contact_names == tuple(a.grasp.contact_names[i] for i in order)
    sa = {s.contact: s.share for s in a.uncontrollable_by_contact()}
    sb = {s.contact: s.share for s in b.uncontrollable_by_contact()}
    assert sa == pytest.approx(sb)


def test_contact_order_fig6(fig6_arrays):
    order = [3, 1, 0, 2]
    a = analyze(fig6_arrays)
    b = analyze(fig6_arrays.permuted(order))
    rows = (3 * np.asarray(order)[:, None] + np.arange(3)).ravel()
    assert (b.g, b.q, b.h) == (a.g, a.q, a.h)
    assert subspace_sin(a.E[rows], b.E) < 1e-10
    np.testing.assert_allclose(b.particular_torques, a.particular_torques, atol=1e-12)
