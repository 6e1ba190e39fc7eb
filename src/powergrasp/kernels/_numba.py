"""Compiled (numba) kernels of the hot paths; the contract is :mod:`powergrasp.kernels`, the same algorithms as
:mod:`powergrasp.kernels._numpy`.

Imported only through :func:`powergrasp.backend.kernels` (never by ``powergrasp analyze``): importing
this module imports numba and loads (or, on the first run, compiles and caches on disk) the kernels.

Every public function has the signature and the meaning given in :class:`powergrasp.kernels.Kernels`;
the numbers agree with the numpy backend to round-off (``tests/test_kernels_contract.py``).
The sigma rule is :func:`_sigma3`, the V terms :func:`_vterms` (both inlined into their callers, so that
the callers' floating-point flags apply). V, the phase-1 barrier and the max load work on the *state* ``z = C0 + CT^T x`` of
:func:`_state_map`: the contact forces, the torque-limited joints' scaled torques (``TD t_hat + TE y``) and the normal
parts, affine in the variables x (y, and s for phase 1 and the max load), with CT the transposed E, TE, NE. A trial
point of a line search is then one :func:`_affine` (or ``z + step dz``), and every Hessian is ``CT W^T`` with W the
per-contact 3 x 3 Hessians applied to CT's columns (:func:`_assemble`, dot products of contiguous rows).
One difference of method: the Newton direction is solved by Cholesky here (H is positive definite on the
strictly feasible set, V being convex; a failed Cholesky means a gradient step), by LU in numpy
(``numpy.linalg.solve``, one call); both give the same direction to round-off whenever H is positive definite.

Why one module of ~1,700 lines: the compiled kernels call each other (``_minimize`` and ``_controller_step`` call
``_evalz`` and the Cholesky steps; ``_solve_packed`` calls ``_solve_from``, which calls ``particular``, ``_minimize``
and ``_state``; ``_phase1`` calls ``_barrier`` and ``_state``; ``_max_load`` calls ``_barrier`` and ``_chol_factor``;
``_sigma3`` and ``_vterms`` are inlined into every caller), and numba's
on-disk cache (``cache=True``) is invalidated only by a change of the file that defines the cached function: a
change of a callee in another module would leave the callers' cached machine code stale ("Cache invalidation
fails to recognize changes in symbols defined in a different file", numba's notes on caching). One file keeps
every cached kernel consistent with its callees. Some functions exceed ~80 lines, each for one reason:
``_minimize`` and ``_max_load`` are one Newton loop each with its line search on preallocated work arrays (split,
the pieces would pass a dozen arrays back and forth per iteration), and ``_tridiag_min_eig`` is Householder
tridiagonalisation followed by Sturm-count bisection (the one split worth making, into those two steps, when the
kernels are next recompiled anyway); ``_reduced_analysis`` is the reduced route of powergrasp.analysis in the
order of its steps, each feeding the next and each able to decline (split, the pieces would return the route's
two dozen arrays to one another).
"""

from __future__ import annotations

import numpy as np

from ..backend import numba_cache_dir

numba_cache_dir()  # before numba is imported, also when this module is imported directly: never cache in the package
from numba import njit  # noqa: E402

from . import (  # noqa: E402
    ARMIJO, BACKTRACK_HALVINGS, PHASE1_ARMIJO, PHASE1_EARLY_LAM, PHASE1_EARLY_T, PHASE1_HALVINGS, PHASE1_NU,
    PHASE1_NU_JOINT, PHASE1_S_OFFSET, PHASE1_T_MIN, PREDICT_HALVINGS, STATIONARY, V_ROUNDOFF, V_TINY, LoadStatus,
    Method, Packed, Phase1Status, Status, StepReason, pack_arrays,
)

__all__ = ["BACKEND", "pack", "particular", "value", "values", "derivatives", "state", "forces_state", "joint_state",
           "min_margin", "min_eig", "minimize", "solve_data", "solve_from", "controller_step", "phase1", "max_load",
           "reduced_analysis"]
# __all__ = KERNELS + BACKEND (a literal: mypy reads it)

BACKEND = "numba"

_FM = {"reassoc", "contract"}  # lets LLVM vectorise the sums (round-off-level reordering); inf/nan semantics kept
_JACOBI_MAX_H = 8  # min_eig: cyclic Jacobi up to this h, Householder + bisection above
_NEWTON = int(Method.NEWTON)  # the compiled kernels take the method as a plain int (one specialisation)


@njit(cache=True)
def particular(w, G3, normals):
    """(-G_K^R w as (n, b), its normal parts (n,))."""
    n = G3.shape[0]
    b = G3.shape[1]
    P0 = np.empty((n, b))
    pn0 = np.empty(n)
    for i in range(n):
        acc_n = 0.0
        for k in range(b):
            acc = 0.0
            for j in range(6):
                acc += G3[i, k, j] * w[j]
            P0[i, k] = -acc
            if k < 3:
                acc_n += P0[i, k] * normals[i, k]
        pn0[i] = acc_n
    return P0, pn0


@njit(cache=True)
def _contact(i, y, P0, pn0, E3, NE, p):
    """p (b,) = p_i = P0_i + E_i y (the contact block at y); returns p_i . n_i = pn0_i + NE_i y."""
    h = E3.shape[2]
    for k in range(E3.shape[1]):
        acc = P0[i, k]
        for j in range(h):
            acc += E3[i, k, j] * y[j]
        p[k] = acc
    pn = pn0[i]
    for j in range(h):
        pn += NE[i, j] * y[j]
    return pn


@njit(inline="always")
def _torque(k, y, P0, TD, TE):
    """The scaled torque ``TD_k t`` of limited joint k at y: ``TD_k t_hat + TE_k y`` (P0 = t_hat as (n, b))."""
    n = P0.shape[0]
    b = P0.shape[1]
    T = 0.0
    for i in range(n):
        T += TD[k, b * i] * P0[i, 0] + TD[k, b * i + 1] * P0[i, 1] + TD[k, b * i + 2] * P0[i, 2]
        if b == 4:
            T += TD[k, b * i + 3] * P0[i, 3]
    for j in range(TE.shape[1]):
        T += TE[k, j] * y[j]
    return T


@njit(inline="always")
def _sigma3(r, pn, fmax_i, fmin_i, a_i, rf):
    """The sigma rule of one contact: (max_force, min_normal, friction) from |p_i|, p_i . n_i and the friction norm rf
    (the block's norm: r itself for b = 3; with the scaled torsion for b = 4) (friction ``-inf`` for a contact
    without one, ``a_i < 0``: its V terms and derivatives are then exact zeros)."""
    s3 = a_i * rf - pn
    if a_i < 0.0:
        s3 = -np.inf
    return r - fmax_i, fmin_i - pn, s3


@njit(inline="always")
def _vterms(s1, s2, s3, wv):
    """``(1/s1, 1/s2, 1/s3, w_1/s1^2, w_2/s2^2, w_3/s3^2)``: the V terms of one contact (V = half their sum)."""
    i1 = 1.0 / s1
    i2 = 1.0 / s2
    i3 = 1.0 / s3
    return i1, i2, i3, wv[0] * (i1 * i1), wv[1] * (i2 * i2), wv[2] * (i3 * i3)


@njit(inline="always")
def _dot(u, v):
    """u . v of two 1-D arrays, summed in order: a BLAS ``ddot`` call per product of h numbers costs microseconds when
    its code is not in the cache, longer than the product. (The controller step keeps ``np.dot``, as the numpy
    backend's: its step decisions at the edge of V's round-off then match that backend's to the step.)"""
    acc = 0.0
    for j in range(u.shape[0]):
        acc += u[j] * v[j]
    return acc


# ------------------------------------------------------------------ the state z = C0 + CT^T x and V on it
@njit(cache=True)
def _state_map(P0, pn0, E3, NE, TD, TE, extra):
    """``(C0 (R,), CT (h + extra, R))``: the state ``z = C0 + CT^T x = (p (b n), T (nl), pn (n))`` of the contact
    blocks ``p_i = P0_i + E_i y``, the limited joints' scaled torques ``T_k = TD_k t_hat + TE_k y`` and the normal parts
    ``pn_i = pn0_i + NE_i y`` at ``x = (y, extra more variables)`` (their rows zero, for the caller to fill)."""
    n = E3.shape[0]
    b = E3.shape[1]
    h = E3.shape[2]
    nl = TE.shape[0]
    RH = b * n + nl
    CT = np.zeros((h + extra, RH + n))
    C0 = np.empty(RH + n)
    for i in range(n):
        for k in range(b):
            for j in range(h):
                CT[j, b * i + k] = E3[i, k, j]
            C0[b * i + k] = P0[i, k]
        for j in range(h):
            CT[j, RH + i] = NE[i, j]
        C0[RH + i] = pn0[i]
    for k in range(nl):
        T0 = 0.0
        for i in range(n):
            T0 += TD[k, b * i] * P0[i, 0] + TD[k, b * i + 1] * P0[i, 1] + TD[k, b * i + 2] * P0[i, 2]
            if b == 4:
                T0 += TD[k, b * i + 3] * P0[i, 3]
        for j in range(h):
            CT[j, b * n + k] = TE[k, j]
        C0[b * n + k] = T0
    return C0, CT


@njit(inline="always")
def _contact_z(z, i, RH, b):
    """Contact i's force p_i and its normal part pn_i from the state z (blocks of b, pn at RH + i)."""
    return z[b * i], z[b * i + 1], z[b * i + 2], z[RH + i]


@njit(inline="always")
def _put_M4(CT, r, ca, a0, a1, a2, a3, cb, b0, b1, b2, b3, cc, c0, c1, c2, c3, cd, d0, d1, d2, d3, g3, g4, W):
    """W[:, r:r+4] = CT[:, r:r+4] M for one soft contact's block (its Hessian in p, symmetric 4 x 4) of the form
    ``M = ca a a^T + cb b b^T + cc c c^T + cd d d^T + g3 (I_3 + 0) + g4 I_4``."""
    m00 = ca * a0 * a0 + cb * b0 * b0 + cc * c0 * c0 + cd * d0 * d0 + g3 + g4
    m01 = ca * a0 * a1 + cb * b0 * b1 + cc * c0 * c1 + cd * d0 * d1
    m02 = ca * a0 * a2 + cb * b0 * b2 + cc * c0 * c2 + cd * d0 * d2
    m03 = ca * a0 * a3 + cb * b0 * b3 + cc * c0 * c3 + cd * d0 * d3
    m11 = ca * a1 * a1 + cb * b1 * b1 + cc * c1 * c1 + cd * d1 * d1 + g3 + g4
    m12 = ca * a1 * a2 + cb * b1 * b2 + cc * c1 * c2 + cd * d1 * d2
    m13 = ca * a1 * a3 + cb * b1 * b3 + cc * c1 * c3 + cd * d1 * d3
    m22 = ca * a2 * a2 + cb * b2 * b2 + cc * c2 * c2 + cd * d2 * d2 + g3 + g4
    m23 = ca * a2 * a3 + cb * b2 * b3 + cc * c2 * c3 + cd * d2 * d3
    m33 = ca * a3 * a3 + cb * b3 * b3 + cc * c3 * c3 + cd * d3 * d3 + g4
    for j in range(CT.shape[0]):
        e0 = CT[j, r]
        e1 = CT[j, r + 1]
        e2 = CT[j, r + 2]
        e3 = CT[j, r + 3]
        W[j, r] = m00 * e0 + m01 * e1 + m02 * e2 + m03 * e3
        W[j, r + 1] = m01 * e0 + m11 * e1 + m12 * e2 + m13 * e3
        W[j, r + 2] = m02 * e0 + m12 * e1 + m22 * e2 + m23 * e3
        W[j, r + 3] = m03 * e0 + m13 * e1 + m23 * e2 + m33 * e3


@njit(inline="always")
def _put_M(CT, r, m00, m01, m02, m11, m12, m22, W):
    """W[:, r:r+3] = CT[:, r:r+3] M for the symmetric 3 x 3 M of one contact (its Hessian in p)."""
    for j in range(CT.shape[0]):
        e0 = CT[j, r]
        e1 = CT[j, r + 1]
        e2 = CT[j, r + 2]
        W[j, r] = m00 * e0 + m01 * e1 + m02 * e2
        W[j, r + 1] = m01 * e0 + m11 * e1 + m12 * e2
        W[j, r + 2] = m02 * e0 + m12 * e1 + m22 * e2


@njit(inline="always")
def _put_rank3(CT, r, ca, a0, a1, a2, cb, b0, b1, b2, cc, c0, c1, c2, dg, W):
    """:func:`_put_M` of ``M = ca a a^T + cb b b^T + cc c c^T + dg I``, the form of every contact's Hessian in p."""
    _put_M(CT, r,
           ca * a0 * a0 + cb * b0 * b0 + cc * c0 * c0 + dg,
           ca * a0 * a1 + cb * b0 * b1 + cc * c0 * c1,
           ca * a0 * a2 + cb * b0 * b2 + cc * c0 * c2,
           ca * a1 * a1 + cb * b1 * b1 + cc * c1 * c1 + dg,
           ca * a1 * a2 + cb * b1 * b2 + cc * c1 * c2,
           ca * a2 * a2 + cb * b2 * b2 + cc * c2 * c2 + dg, W)


@njit(inline="always")
def _put_joint(CT, r, c, W):
    """W[:, r] = c CT[:, r]: a limited joint's second derivative c in its torque."""
    for j in range(CT.shape[0]):
        W[j, r] = c * CT[j, r]


@njit(cache=True, fastmath=_FM)
def _assemble(CT, GV, W, R, g, H):
    """``g = CT[:, :R] GV`` and ``H = CT[:, :R] W^T``: the gradient and the Hessian in x from those in the state (the
    per-contact Hessians applied to CT's columns in W)."""
    for j in range(CT.shape[0]):
        acc = 0.0
        for r in range(R):
            acc += CT[j, r] * GV[r]
        g[j] = acc
    _gram_upper(CT, W, R, H)


@njit(cache=True, fastmath=_FM)
def _evalz(z, n, nl, CT, fmax, fmin, a, wv, Nn, tl, want, GV, W, g, H):
    """V at the state z (:func:`_state_map`); with ``want`` also g, H in the variables of CT. Returns inf when
    infeasible.

    Per contact the gradient is ``E_i^T (k_r u - (c2 + c3) n)`` and the Hessian ``E_i^T M_i E_i`` with the
    3 x 3 ``M_i = (k_r/r) I + (d1 - k_r/r) u u^T + d2 n n^T + d3 (a u - n)(a u - n)^T`` (u = p/|p|):
    the same sums as eqs. 25-28, grouped so that E_i is touched once per contact. GV (b n + nl) and W (h, b n + nl)
    are work arrays. With blocks of b = 4 (soft contacts: the 4th component the scaled torsion) the friction
    constraint reads the block's norm rf: with u = (force/r, 0), w = p/rf, n = (n_i, 0), v = a w - n, kf = a c3, the
    gradient is ``c1 u + kf w - (c2 + c3) n`` and ``M_i = (c1/r)(I_3 + 0 - u u^T) + d1 u u^T + d2 n n^T + d3 v v^T +
    (kf/rf)(I_4 - w w^T)`` (max force on the force's norm, friction on the block's).
    """
    b = (CT.shape[1] - nl) // n - 1 if n else 3
    RH = b * n + nl
    V = 0.0
    for i in range(n):
        p0, p1, p2, pn = _contact_z(z, i, RH, b)
        r = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
        rf = r
        p3 = 0.0
        if b == 4:
            p3 = z[b * i + 3]
            rf = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2 + p3 * p3)
        s1, s2, s3 = _sigma3(r, pn, fmax[i], fmin[i], a[i], rf)
        if s1 >= 0.0 or s2 >= 0.0 or s3 >= 0.0:
            return np.inf
        i1, i2, i3, q1, q2, q3 = _vterms(s1, s2, s3, wv)
        V += q1 + q2 + q3
        if not want:
            continue
        c1 = -q1 * i1
        c2 = -q2 * i2
        c3 = -q3 * i3
        d1 = 3.0 * q1 * (i1 * i1)
        d2 = 3.0 * q2 * (i2 * i2)
        d3 = 3.0 * q3 * (i3 * i3)
        ai = a[i]
        if b == 4:  # the soft block (see the docstring). Its loads and u repeat the point path's below on purpose:
            # hoisted above the branch, they change how LLVM fuses the point path (fastmath), and its round-off
            n0 = Nn[i, 0]
            n1 = Nn[i, 1]
            n2 = Nn[i, 2]
            u0 = p0 / r
            u1 = p1 / r
            u2 = p2 / r
            c23 = c2 + c3
            kf = ai * c3
            w0 = p0 / rf
            w1 = p1 / rf
            w2 = p2 / rf
            w3 = p3 / rf
            r0 = 4 * i
            GV[r0] = c1 * u0 + kf * w0 - c23 * n0
            GV[r0 + 1] = c1 * u1 + kf * w1 - c23 * n1
            GV[r0 + 2] = c1 * u2 + kf * w2 - c23 * n2
            GV[r0 + 3] = kf * w3
            k1 = c1 / r
            k3 = kf / rf
            _put_M4(CT, r0, d1 - k1, u0, u1, u2, 0.0, d2, n0, n1, n2, 0.0, d3, ai * w0 - n0, ai * w1 - n1,
                    ai * w2 - n2, ai * w3, -k3, w0, w1, w2, w3, k1, k3, W)
            continue
        kr = c1 + ai * c3
        kor = kr / r
        c23 = c2 + c3
        dk = d1 - kor
        n0 = Nn[i, 0]
        n1 = Nn[i, 1]
        n2 = Nn[i, 2]
        u0 = p0 / r
        u1 = p1 / r
        u2 = p2 / r
        GV[3 * i] = kr * u0 - c23 * n0
        GV[3 * i + 1] = kr * u1 - c23 * n1
        GV[3 * i + 2] = kr * u2 - c23 * n2
        v0 = ai * u0 - n0
        v1 = ai * u1 - n1
        v2 = ai * u2 - n2
        _put_rank3(CT, 3 * i, dk, u0, u1, u2, d2, n0, n1, n2, d3, v0, v1, v2, kor, W)
    for k in range(nl):  # the torque-limited joints: sigma^+- = +-T - t_lim, dT/dy = TE_k
        T = z[b * n + k]
        sp = T - tl[k]
        sm = -T - tl[k]
        if sp >= 0.0 or sm >= 0.0:
            return np.inf
        ip = 1.0 / sp
        im = 1.0 / sm
        qp = wv[3] * (ip * ip)
        qm = wv[3] * (im * im)
        V += qp + qm
        if not want:
            continue
        GV[b * n + k] = qm * im - qp * ip  # dV/dT = dV/dsigma^+ - dV/dsigma^-, dV/dsigma = -w / sigma^3
        _put_joint(CT, b * n + k, 3.0 * (qp * (ip * ip) + qm * (im * im)), W)  # d2V/dT2 = 3 w / sigma^4
    if want:
        _assemble(CT, GV, W, RH, g, H)
    return 0.5 * V


@njit(cache=True)
def _eval_work(CT):
    """Work arrays of :func:`_evalz` for the map CT: ``(z, GV, W)``."""
    n4 = CT.shape[1]
    return np.empty(n4), np.empty(n4), np.empty((CT.shape[0], n4))


@njit(cache=True)
def _v_start(y, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl, g, H):
    """V, g, H at y (:func:`_evalz`) with the state map and the work arrays for the steps from it: ``(V, C0, CT, z,
    GV, W)``."""
    C0, CT = _state_map(P0, pn0, E3, NE, TD, TE, 0)
    z, GV, W = _eval_work(CT)
    _affine(C0, CT, y, z)
    V = _evalz(z, E3.shape[0], tl.shape[0], CT, fmax, fmin, a, wv, Nn, tl, True, GV, W, g, H)
    return V, C0, CT, z, GV, W


@njit(cache=True)
def _affine(C0, CT, x, out):
    """out (R,) = C0 + CT^T x (CT (hh, R): row j is the derivative of the state in x_j); C0 None: CT^T x.

    Without fastmath: each entry is the sum in the order of x, unfused, as the contact forces have always been
    computed (the iterates of the minimiser then match the numpy backend's as closely as before)."""
    for r in range(CT.shape[1]):
        out[r] = 0.0 if C0 is None else C0[r]
    for j in range(CT.shape[0]):
        xj = x[j]
        for r in range(CT.shape[1]):
            out[r] += CT[j, r] * xj


@njit(cache=True, fastmath=_FM)
def _axpy(z, step, dz, out):
    """out = z + step dz."""
    for r in range(z.shape[0]):
        out[r] = z[r] + step * dz[r]


@njit(cache=True, fastmath=_FM)
def _gram_upper(A, B, R, H):
    """H = A[:, :R] B[:, :R]^T for a symmetric result: the upper triangle by dot products of rows (four at a time,
    each row of A loaded once per four), mirrored."""
    hh = A.shape[0]
    for j in range(hh):
        l = j
        while l + 4 <= hh:
            a0 = 0.0
            a1 = 0.0
            a2 = 0.0
            a3 = 0.0
            for r in range(R):
                c = A[j, r]
                a0 += c * B[l, r]
                a1 += c * B[l + 1, r]
                a2 += c * B[l + 2, r]
                a3 += c * B[l + 3, r]
            H[j, l] = a0
            H[j, l + 1] = a1
            H[j, l + 2] = a2
            H[j, l + 3] = a3
            l += 4
        while l < hh:
            acc = 0.0
            for r in range(R):
                acc += A[j, r] * B[l, r]
            H[j, l] = acc
            l += 1
    for j in range(hh):
        for l in range(j):
            H[j, l] = H[l, j]


# ------------------------------------------------------------------------------------------ V and friends
@njit(cache=True)
def _derivatives(y, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl):
    """(V, grad (h,), hess (h, h)); (inf, nan, nan) outside the strictly feasible set."""
    h = E3.shape[2]
    g = np.empty(h)
    H = np.empty((h, h))
    V = _v_start(y, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl, g, H)[0]
    if not np.isfinite(V):
        g[:] = np.nan
        H[:, :] = np.nan
    return V, g, H


@njit(cache=True)
def _value(y, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl):
    """V at y (inf outside the strictly feasible set)."""
    return _values(y.reshape(1, y.shape[0]), P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl)[0]


@njit(cache=True)
def _state(y, P0, pn0, E3, NE, fmax, fmin, a):
    n = E3.shape[0]
    b = E3.shape[1]
    P = np.empty((n, b))
    sig = np.empty((n, 3))
    for i in range(n):
        pn = _contact(i, y, P0, pn0, E3, NE, P[i])
        r = np.sqrt(P[i, 0] * P[i, 0] + P[i, 1] * P[i, 1] + P[i, 2] * P[i, 2])
        rf = np.sqrt(P[i, 0] * P[i, 0] + P[i, 1] * P[i, 1] + P[i, 2] * P[i, 2] + P[i, 3] * P[i, 3]) if b == 4 else r
        sig[i, 0], sig[i, 1], sig[i, 2] = _sigma3(r, pn, fmax[i], fmin[i], a[i], rf)
    return P, sig


@njit(cache=True)
def _forces_torque(P, t, q, TD):
    """Row q of a torque map times the contact blocks P[t] (n, b): ``TD_q t`` (a limited joint's scaled torque, or with
    TD = D^T the joint torque of column q)."""
    b = P.shape[2]
    T = 0.0
    for i in range(P.shape[1]):
        T += TD[q, b * i] * P[t, i, 0] + TD[q, b * i + 1] * P[t, i, 1] + TD[q, b * i + 2] * P[t, i, 2]
        if b == 4:
            T += TD[q, b * i + 3] * P[t, i, 3]
    return T


@njit(cache=True)
def _joint_state(P, TD, tl):
    """sigma (k, l, 2) of the torque-limited joints under k sets of contact blocks P (k, n, b)."""
    k = P.shape[0]
    nl = tl.shape[0]
    out = np.empty((k, nl, 2))
    for t in range(k):
        for q in range(nl):
            T = _forces_torque(P, t, q, TD)
            out[t, q, 0] = T - tl[q]
            out[t, q, 1] = -T - tl[q]
    return out


@njit(cache=True)
def _forces_state(P, fmax, fmin, a, wv, Nn, TD, TE, tl):
    """(sigma (k, n, 3), V (k,)) of k sets of contact blocks P (k, n, b) (V with the joints' terms)."""
    k = P.shape[0]
    n = P.shape[1]
    b = P.shape[2]
    sig = np.empty((k, n, 3))
    V = np.empty(k)
    for t in range(k):
        v = 0.0
        for i in range(n):
            p = P[t, i]
            r = np.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2])
            rf = np.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + p[3] * p[3]) if b == 4 else r
            pn = p[0] * Nn[i, 0] + p[1] * Nn[i, 1] + p[2] * Nn[i, 2]
            s1, s2, s3 = _sigma3(r, pn, fmax[i], fmin[i], a[i], rf)
            sig[t, i, 0] = s1
            sig[t, i, 1] = s2
            sig[t, i, 2] = s3
            if s1 >= 0.0 or s2 >= 0.0 or s3 >= 0.0:
                v = np.inf
            elif v < np.inf:
                q = _vterms(s1, s2, s3, wv)
                v += q[3] + q[4] + q[5]
        for kq in range(tl.shape[0]):
            if not v < np.inf:
                break
            T = _forces_torque(P, t, kq, TD)
            sp = T - tl[kq]
            sm = -T - tl[kq]
            if sp >= 0.0 or sm >= 0.0:
                v = np.inf
            else:
                v += wv[3] * (1.0 / (sp * sp)) + wv[3] * (1.0 / (sm * sm))
        V[t] = 0.5 * v
    return sig, V


@njit(cache=True)
def _values(Y, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl):
    """V at the rows of Y (k, h)."""
    k = Y.shape[0]
    out = np.empty(k)
    g0 = np.empty(0)
    H0 = np.empty((0, 0))
    C0, CT = _state_map(P0, pn0, E3, NE, TD, TE, 0)
    z, GV, W = _eval_work(CT)
    for t in range(k):
        _affine(C0, CT, Y[t], z)
        out[t] = _evalz(z, E3.shape[0], tl.shape[0], CT, fmax, fmin, a, wv, Nn, tl, False, GV, W, g0, H0)
    return out


@njit(cache=True)
def _jacobi_min_eig(H):
    """Smallest eigenvalue of the symmetric part of H by cyclic Jacobi rotations (small h)."""
    h = H.shape[0]
    if h == 0:
        return np.inf
    A = np.empty((h, h))
    for j in range(h):
        for l in range(h):
            if not np.isfinite(H[j, l]):
                return np.nan
            A[j, l] = 0.5 * (H[j, l] + H[l, j])
    for _ in range(100):
        off = 0.0
        tot = 0.0
        for j in range(h):
            tot += A[j, j] * A[j, j]
            for l in range(j + 1, h):
                off += A[j, l] * A[j, l]
        if off <= 1e-32 * (tot + off):
            break
        for p in range(h - 1):
            for q in range(p + 1, h):
                apq = A[p, q]
                if apq == 0.0:
                    continue
                theta = (A[q, q] - A[p, p]) / (2.0 * apq)
                t = (1.0 if theta >= 0 else -1.0) / (abs(theta) + np.sqrt(theta * theta + 1.0))
                c = 1.0 / np.sqrt(t * t + 1.0)
                sn = t * c
                for k in range(h):
                    akp = A[k, p]
                    akq = A[k, q]
                    A[k, p] = c * akp - sn * akq
                    A[k, q] = sn * akp + c * akq
                for k in range(h):
                    apk = A[p, k]
                    aqk = A[q, k]
                    A[p, k] = c * apk - sn * aqk
                    A[q, k] = sn * apk + c * aqk
    m = A[0, 0]
    for j in range(1, h):
        m = min(m, A[j, j])
    return m


# The compiled kernels return their status codes as plain ints (a boxed IntEnum costs microseconds per call); the
# entry points below turn them into the contract's Status / StepReason / Phase1Status members by one dict lookup.
_CONVERGED = int(Status.CONVERGED)
_MAX_ITER = int(Status.MAX_ITER)
_LINE_SEARCH_FAILED = int(Status.LINE_SEARCH_FAILED)
_ROUNDOFF = int(Status.ROUNDOFF)
_NO_DESCENT = int(Status.NO_DESCENT)
_NOT_FEASIBLE = int(Status.NOT_FEASIBLE)
_ACCEPTED = int(StepReason.ACCEPTED)
_AT_REST = int(StepReason.AT_REST)
_LEAVES_FEASIBLE = int(StepReason.LEAVES_FEASIBLE)
_V_GROWS = int(StepReason.V_GROWS)
_NOT_MOVED = int(StepReason.NOT_MOVED)
_P1_FOUND = int(Phase1Status.FOUND)
_P1_NO_MARGIN = int(Phase1Status.NO_MARGIN)
_P1_STEP_LIMIT = int(Phase1Status.STEP_LIMIT)
_P1_NUMERICAL = int(Phase1Status.NUMERICAL)
_STATUS_OF = {int(c): c for c in Status}
_REASON_OF = {int(c): c for c in StepReason}
_PHASE1_OF = {int(c): c for c in Phase1Status}


@njit(cache=True)
def _minimize(y0, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl, F, tol, max_iter, method, Z, roundoff):
    """Damped Newton (Method.NEWTON) or metric-gradient minimisation of V from a strictly feasible y0.

    Returns ``(Y (k+1, h) iterates, Vs (k+1,), hess_fallback (k,), status (int code of Status), k, g, H, slope)``.
    """
    h = E3.shape[2]
    Y = np.empty((max_iter + 1, h))
    Vs = np.empty(max_iter + 1)
    fb = np.zeros(max_iter, dtype=np.bool_)
    y = y0.copy()
    g = np.empty(h)
    H = np.empty((h, h))
    gn_ = np.empty(h)
    Hn_ = np.empty((h, h))
    n = E3.shape[0]
    nl = tl.shape[0]
    V, C0, CT, z, GV, W = _v_start(y, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl, g, H)
    Y[0] = y
    Vs[0] = V
    if not np.isfinite(V):
        return Y[:1], Vs[:1], fb[:0], _NOT_FEASIBLE, 0, g, H, 0.0
    if h == 0:
        return Y[:1], Vs[:1], fb[:0], _CONVERGED, 0, g, H, 0.0
    it = 0
    status = _MAX_ITER
    slope = 0.0
    yn = np.empty(h)
    Lw = np.empty((h, h))  # the Newton solve's work arrays (_chol_solve_into's, allocated once per run)
    dd = np.empty(h)
    mg = np.empty(h)
    d = np.empty(h)
    while True:
        gn = np.sqrt(_dot(g, g))
        if gn * F <= tol * V:
            status = _CONVERGED
            break
        if it >= max_iter:
            status = _MAX_ITER
            break
        if method == _NEWTON:
            for j in range(h):
                mg[j] = -g[j]
            ok = _chol_solve_into(H, mg, Lw, dd, d)
            if not ok or not _dot(g, d) < 0.0:
                sc = F * F / max(V, V_TINY)
                for j in range(h):
                    d[j] = -g[j] * sc
                fb[it] = True
            alpha0 = 1.0
        else:
            d = -(Z @ g)
            curv = np.dot(d, H @ d)
            alpha0 = -_dot(g, d) / curv if curv > 0.0 else 1.0
        slope = _dot(g, d)
        if not slope < 0.0:
            status = _NO_DESCENT
            break
        for j in range(h):
            yn[j] = y[j] + alpha0 * d[j]
        _affine(C0, CT, yn, z)
        Vn = _evalz(z, n, nl, CT, fmax, fmin, a, wv, Nn, tl, True, GV, W, gn_, Hn_)
        if not Vn <= V + ARMIJO * alpha0 * slope:
            if -alpha0 * slope <= roundoff * V:
                # V cannot resolve the predicted decrease: take the step if V does not grow and the
                # gradient shrinks (the Newton step is reliable there), else stop: optimal to round-off
                if Vn <= V * (1.0 + V_ROUNDOFF) and _dot(gn_, gn_) < _dot(g, g):
                    y[:] = yn
                    V = Vn
                    g[:] = gn_
                    H[:, :] = Hn_
                    it += 1
                    Y[it] = y
                    Vs[it] = V
                    continue
                status = _ROUNDOFF
                break
            found = False
            fr = alpha0
            for _ in range(BACKTRACK_HALVINGS):
                fr *= 0.5
                for j in range(h):
                    yn[j] = y[j] + fr * d[j]
                _affine(C0, CT, yn, z)
                Vk = _evalz(z, n, nl, CT, fmax, fmin, a, wv, Nn, tl, False, GV, W, gn_, Hn_)
                if Vk <= V + ARMIJO * fr * slope:
                    found = True
                    break
            if not found:
                status = _ROUNDOFF if -alpha0 * slope <= roundoff * V else _LINE_SEARCH_FAILED
                break
            _affine(C0, CT, yn, z)
            Vn = _evalz(z, n, nl, CT, fmax, fmin, a, wv, Nn, tl, True, GV, W, gn_, Hn_)
        y[:] = yn
        V = Vn
        g[:] = gn_
        H[:, :] = Hn_
        it += 1
        Y[it] = y
        Vs[it] = V
    return Y[: it + 1], Vs[: it + 1], fb[:it], status, it, g, H, slope


@njit(cache=True)
def _controller_step(y, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl, F, method, Z, step_scale, max_reductions, v_roundoff):
    """One discrete controller step (Newton law when ``method == Method.NEWTON``, else the gradient law).

    Returns ``(y_new, V, frac, reason (int code of StepReason), hess_fallback)``.
    """
    h = E3.shape[2]
    g = np.empty(h)
    H = np.empty((h, h))
    n = E3.shape[0]
    nl = tl.shape[0]
    V, C0, CT, z, GV, W = _v_start(y, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl, g, H)
    if not np.isfinite(V) or h == 0:
        return y.copy(), V, 0.0, _NOT_MOVED, False
    if np.sqrt(np.dot(g, g)) * F <= STATIONARY * V:
        return y.copy(), V, 0.0, _NOT_MOVED, False
    fbk = False
    if method == _NEWTON:
        d, ok = _chol_solve(H, -g)
        if not ok or not np.dot(g, d) < 0.0:
            d = -(Z @ g)
            fbk = True
    else:
        d = -(Z @ g)
    step = step_scale * d
    frac = 1.0
    reason = _ACCEPTED
    yn = np.empty(h)
    done = False
    for _ in range(max_reductions + 1):
        for j in range(h):
            yn[j] = y[j] + frac * step[j]
        _affine(C0, CT, yn, z)
        Vn = _evalz(z, n, nl, CT, fmax, fmin, a, wv, Nn, tl, False, GV, W, g[:0], H[:0, :0])
        if Vn <= V * (1.0 + v_roundoff):
            done = True
            break
        if frac == 1.0 and abs(np.dot(g, step)) <= STATIONARY * V:
            frac = 0.0
            reason = _AT_REST
            done = True
            break
        if reason == _ACCEPTED:
            reason = _LEAVES_FEASIBLE if not np.isfinite(Vn) else _V_GROWS
        frac *= 0.5
    if not done:
        frac = 0.0
    out = np.empty(h)
    for j in range(h):
        out[j] = y[j] + frac * step[j]
    return out, V, frac, reason, fbk


# ------------------------------------------------------------------------------------------ phase 1 (log barrier)
@njit(cache=True, fastmath=_FM)
def _barrier(z, s, n, nl, CT, fmax, fmin, a, Nn, tl, Fs, margins, t, want, GV, MV, W, g, H):
    """``f_t = -t s + phi``, phi the log barrier of every contact's cones and every limited joint's half-lines at the
    state z (:func:`_state_map`); inf outside. Fills g, H when want (GV, MV (b n + nl), W (rows of CT, b n + nl): work).

    * ``margins`` (phase 1): each constraint keeps the margin ``s F_i`` (a joint ``s t_lim,k``), s is a variable
      after CT's rows: H is (h + 1) x (h + 1), its (y, s) column ``E_i^T m_i`` per contact.
    * not ``margins`` (the max load; pass F = 0): the cones themselves, s is CT's last row (the load direction's
      particular forces move the state): H is that of CT's rows.

    Per contact ``-log(u1^2 - |p|^2) - log(u3^2 - alpha^2 |p|^2) - log(pn - f_min - s F)`` (u1 = f_max - s F, u3 = pn -
    s F); its Hessian in p ``k1^2 p p^T + k3^2 gam gam^T + (1/l^2 - k3) n n^T + (k1 + k3 alpha^2) I`` (k = 2 / D, gam =
    u3 n - alpha^2 p): the formulas of :func:`powergrasp.kernels._numpy._barrier` and ``_load_barrier`` grouped per
    contact. With blocks of b = 4 the friction cone reads the block (force and scaled torsion) and the max-force cone
    the force: the same terms on the block, the max-force ones with a zero 4th component.
    """
    h = CT.shape[0]
    b = (CT.shape[1] - nl) // n - 1 if n else 3
    RH = b * n + nl
    f = -t * s
    gs = -t
    hss = 0.0
    for i in range(n):
        p0, p1, p2, pn = _contact_z(z, i, RH, b)
        pp = p0 * p0 + p1 * p1 + p2 * p2
        Fi = Fs[i]
        ai = a[i]
        a2 = ai * ai
        u1 = fmax[i] - s * Fi
        D1 = u1 * u1 - pp
        u3 = pn - s * Fi
        D3 = u3 * u3 - a2 * pp
        l2 = pn - fmin[i] - s * Fi
        p3 = 0.0
        if b == 4:  # the friction cone reads the block: its scaled torsion too
            p3 = z[b * i + 3]
            D3 = u3 * u3 - a2 * (p0 * p0 + p1 * p1 + p2 * p2 + p3 * p3)
        fric = ai >= 0.0
        if not fric:  # a frictionless contact has no friction cone: its terms are left out
            a2 = 0.0
            u3 = 1.0
            D3 = 1.0
        if u1 <= 0.0 or D1 <= 0.0 or u3 <= 0.0 or D3 <= 0.0 or l2 <= 0.0:
            return np.inf
        f -= np.log(D1) + np.log(D3) + np.log(l2)
        if not want:
            continue
        k1 = 2.0 / D1
        k1b = k1 * k1
        k3 = 2.0 / D3
        if not fric:
            k3 = 0.0
        k3b = k3 * k3
        il = 1.0 / l2
        il2 = il * il
        r_h = -u1 * Fi  # s-components of r (max force) and c (friction)
        c_h = -u3 * Fi
        n0 = Nn[i, 0]
        n1 = Nn[i, 1]
        n2 = Nn[i, 2]
        g0 = u3 * n0 - a2 * p0
        g1 = u3 * n1 - a2 * p1
        g2 = u3 * n2 - a2 * p2
        g3 = -a2 * p3
        r0 = b * i
        # gradient (y part): E^T (k1 p - k3 gam - il n); max-force r_y = -E^T p
        GV[r0] = k1 * p0 - k3 * g0 - il * n0
        GV[r0 + 1] = k1 * p1 - k3 * g1 - il * n1
        GV[r0 + 2] = k1 * p2 - k3 * g2 - il * n2
        if b == 4:
            GV[r0 + 3] = -k3 * g3
        if margins:
            cn = Fi * (k3 - il2)
            MV[r0] = -k1b * r_h * p0 + k3b * c_h * g0 + cn * n0
            MV[r0 + 1] = -k1b * r_h * p1 + k3b * c_h * g1 + cn * n1
            MV[r0 + 2] = -k1b * r_h * p2 + k3b * c_h * g2 + cn * n2
            if b == 4:
                MV[r0 + 3] = k3b * c_h * g3
            gs += -k1 * r_h - k3 * c_h + il * Fi
            hss += k1b * r_h * r_h - k1 * Fi * Fi + k3b * c_h * c_h + (il2 - k3) * Fi * Fi
        dn = il2 - k3
        dg = k1 + k3 * a2
        if b == 4:  # k1^2 p p^T + k1 I on the force; k3^2 gam gam^T + k3 a^2 I on the block; dn n n^T
            _put_M4(CT, r0, k1b, p0, p1, p2, 0.0, k3b, g0, g1, g2, g3, dn, n0, n1, n2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                    k1, k3 * a2, W)
            continue
        _put_rank3(CT, 3 * i, k1b, p0, p1, p2, k3b, g0, g1, g2, dn, n0, n1, n2, dg, W)
    for k in range(nl):  # the joints' half-lines t_lim (1 - s) -+ T > 0, rows (-+TE_k, -t_lim,k)
        T = z[b * n + k]
        ut = tl[k] * (1.0 - s) if margins else tl[k]
        bp = ut - T
        bm = ut + T
        if bp <= 0.0 or bm <= 0.0:
            return np.inf
        f -= np.log(bp) + np.log(bm)
        if not want:
            continue
        ip = 1.0 / bp
        im = 1.0 / bm
        ip2 = ip * ip
        im2 = im * im
        GV[b * n + k] = ip - im
        _put_joint(CT, b * n + k, ip2 + im2, W)
        if margins:
            MV[b * n + k] = (ip2 - im2) * tl[k]
            gs += (ip + im) * tl[k]
            hss += (ip2 + im2) * tl[k] * tl[k]
    if want:
        _assemble(CT, GV, W, RH, g, H)  # g, H of CT's rows
        if margins:
            for j in range(h):
                acc = 0.0
                for r in range(RH):
                    acc += CT[j, r] * MV[r]
                H[j, h] = acc
                H[h, j] = acc
            g[h] = gs
            H[h, h] = hss
        else:
            g[h - 1] -= t
    return f


@njit(cache=True, fastmath=_FM)
def _chol_factor(H, Lw, d):
    """Lw (lower) with Lw Lw^T = S H S, S = diag(d) = diag(H)^-1/2 (Jacobi equilibration); False if not PD."""
    m = H.shape[0]
    for j in range(m):
        if not H[j, j] > 0.0:
            return False
        d[j] = 1.0 / np.sqrt(H[j, j])
    for j in range(m):
        dj = d[j]
        acc = H[j, j] * dj * dj
        for k in range(j):
            acc -= Lw[j, k] * Lw[j, k]
        if not acc > 0.0:
            return False
        ljj = np.sqrt(acc)
        Lw[j, j] = ljj
        inv = 1.0 / ljj
        for i in range(j + 1, m):
            acc = H[i, j] * d[i] * dj
            for k in range(j):
                acc -= Lw[i, k] * Lw[j, k]
            Lw[i, j] = acc * inv
    return True


@njit(cache=True, fastmath=_FM)
def _chol_apply(Lw, d, b, out):
    """out = H^-1 b from the factor of _chol_factor."""
    m = b.shape[0]
    for i in range(m):
        acc = b[i] * d[i]
        for k in range(i):
            acc -= Lw[i, k] * out[k]
        out[i] = acc / Lw[i, i]
    for i in range(m - 1, -1, -1):  # L^T u = v by columns of L^T (rows of L: contiguous)
        ui = out[i] / Lw[i, i]
        out[i] = ui
        for k in range(i):
            out[k] -= Lw[i, k] * ui
    for i in range(m):
        out[i] *= d[i]


@njit(cache=True)
def _chol_solve(H, b):
    """(H^-1 b, ok) by the Cholesky factor of :func:`_chol_factor`; ok False when H is not numerically positive
    definite."""
    m = H.shape[0]
    out = np.zeros(m)
    return out, _chol_solve_into(H, b, np.zeros((m, m)), np.empty(m), out)


@njit(cache=True)
def _chol_solve_into(H, b, Lw, d, out):
    """:func:`_chol_solve` on the caller's work arrays ``Lw`` (m, m) and ``d`` (m,): out = H^-1 b when it returns
    True (out untouched otherwise)."""
    if not _chol_factor(H, Lw, d):
        return False
    _chol_apply(Lw, d, b, out)
    return True


@njit(cache=True)
def _s_outside(s, fmax, Fs, tl):
    """True when s alone puts x outside :func:`_barrier`'s domain (margins): some contact's ``f_max - s F <= 0`` or
    some joint's ``t_lim (1 - s) <= 0``, the same arithmetic as its tests (one of a joint's two then fails)."""
    for i in range(fmax.shape[0]):
        if fmax[i] - s * Fs[i] <= 0.0:
            return True
    for k in range(tl.shape[0]):
        if tl[k] * (1.0 - s) <= 0.0:
            return True
    return False


@njit(cache=True)
def _phase1(P0, pn0, E3, NE, fmax, fmin, a, Nn, TD, TE, tl, Fs, kappa, mu, lam_center, max_newton, s_floor, early):
    """Barrier phase 1 (see :func:`powergrasp.kernels._numpy.phase1`). Returns ``(y, s, status (int code of
    Phase1Status), newton, bound)``."""
    n = E3.shape[0]
    h = E3.shape[2]
    nu = PHASE1_NU * n + PHASE1_NU_JOINT * tl.shape[0]
    x = np.zeros(h + 1)
    # start: y = 0, s PHASE1_S_OFFSET below the smallest normalised margin at y = 0
    sig0 = _state(x[:h], P0, pn0, E3, NE, fmax, fmin, a)[1]
    x[h] = _margin_y(x, P0, sig0, Fs, TD, TE, tl) - PHASE1_S_OFFSET
    g = np.empty(h + 1)
    H = np.empty((h + 1, h + 1))
    g2 = np.empty(0)
    H2 = np.empty((0, 0))
    nl = tl.shape[0]
    C0, CT = _state_map(P0, pn0, E3, NE, TD, TE, 0)
    z, GV, W = _eval_work(CT)
    MV = np.empty(GV.shape[0])
    # t0: the s-component of grad phi at the start (so the start is nearly centred in s)
    _affine(C0, CT, x, z)
    _barrier(z, x[h], n, nl, CT, fmax, fmin, a, Nn, tl, Fs, True, 0.0, True, GV, MV, W, g, H)
    t_base = max(g[h], PHASE1_T_MIN)
    t = t_base * (PHASE1_EARLY_T if early else 1.0)
    newton = 0
    bound = np.inf
    m_prev = -np.inf
    xn = np.empty(h + 1)
    while newton < max_newton:
        _affine(C0, CT, x, z)
        f = _barrier(z, x[h], n, nl, CT, fmax, fmin, a, Nn, tl, Fs, True, t, True, GV, MV, W, g, H)
        dx, ok = _chol_solve(H, -g)
        if not ok:
            return x[:h].copy(), x[h], _P1_NUMERICAL, newton, bound
        lam2 = -_dot(g, dx)
        lam = np.sqrt(max(lam2, 0.0))
        if early:
            m = _margin_y(x, P0, _state(x[:h], P0, pn0, E3, NE, fmax, fmin, a)[1], Fs, TD, TE, tl)
            if m > s_floor:
                lam_e = lam
                if newton == 0 and m_prev == -np.inf and t != t_base:
                    # y = 0, the particular solution: its decrement at the usual initial t (H does not depend on t)
                    gb = g.copy()
                    gb[h] += t - t_base
                    db, okb = _chol_solve(H, -gb)
                    lam_e = np.sqrt(max(-_dot(gb, db), 0.0)) if okb else np.inf
                if lam_e <= PHASE1_EARLY_LAM or m <= 2.0 * m_prev:
                    return x[:h].copy(), m, _P1_FOUND, newton, np.inf
            m_prev = m
        if lam <= lam_center:
            bound = (nu + (lam + np.sqrt(nu)) * lam / (1.0 - lam)) / t
            s = x[h]
            if s > 0.0 and bound <= kappa * s:
                return x[:h].copy(), s, _P1_FOUND, newton, bound
            if s + bound <= s_floor:
                return x[:h].copy(), s, _P1_NO_MARGIN, newton, bound
            t *= mu
            continue
        # Newton step, halved until it stays inside the domain and passes the Armijo test
        step = 1.0
        accepted = False
        for _ in range(PHASE1_HALVINGS):
            for j in range(h + 1):
                xn[j] = x[j] + step * dx[j]
            if _s_outside(xn[h], fmax, Fs, tl):  # _barrier would be inf, whatever y: not evaluated
                step *= 0.5
                continue
            _affine(C0, CT, xn, z)
            fn = _barrier(z, xn[h], n, nl, CT, fmax, fmin, a, Nn, tl, Fs, True, t, False, GV, MV, W, g2, H2)
            if fn <= f + PHASE1_ARMIJO * step * _dot(g, dx):
                accepted = True
                break
            step *= 0.5
        newton += 1
        if not accepted:
            return x[:h].copy(), x[h], _P1_NUMERICAL, newton, bound
        x[:] = xn
    return x[:h].copy(), x[h], _P1_STEP_LIMIT, newton, bound


# ------------------------------------------------------------------------------ max load (log barrier, no margins)
_LOAD_FOUND = int(LoadStatus.FOUND)  # the compiled kernels return plain ints (no boxed IntEnum per call)
_LOAD_NOT_FEASIBLE = int(LoadStatus.NOT_FEASIBLE)
_LOAD_UNBOUNDED = int(LoadStatus.UNBOUNDED)
_LOAD_STEP_LIMIT = int(LoadStatus.STEP_LIMIT)
_LOAD_NUMERICAL = int(LoadStatus.NUMERICAL)


@njit(cache=True)
def _max_load(y0, P0, pn0, L, E3, NE, fmax, fmin, a, Nn, TD, TE, tl, rel_tol, mu, lam_center, max_newton, s_cap):
    """The barrier method of :func:`powergrasp.kernels._numpy.max_load` (the same iterates to round-off). Returns
    ``(y, s, status (int), newton, bound, multipliers, joint_multipliers)``.

    The variables x = (y, s) act on the state z = C0 + CT^T x (:func:`_affine`): the contact forces, the limited
    joints' torques and the normal parts, the load direction's particular forces L being the last row of CT. A
    trial point of a line search is z + step dz (dz = CT^T dx, once per step), so each trial costs O(n); the
    Hessian is factored once per iterate and serves the Newton step and the predictor's tangent."""
    n = E3.shape[0]
    b = E3.shape[1]
    h = E3.shape[2]
    hh = h + 1
    nl = tl.shape[0]
    R = (b + 1) * n + nl
    RH = b * n + nl
    C0, CT = _state_map(P0, pn0, E3, NE, TD, TE, 1)  # the last row: the load direction's particular blocks L
    for i in range(n):
        acc = 0.0
        for k in range(b):
            CT[h, b * i + k] = L[i, k]
            if k < 3:
                acc += Nn[i, k] * L[i, k]
        CT[h, RH + i] = acc
    for k in range(nl):
        acc = 0.0
        for i in range(n):
            for c in range(b):
                acc += TD[k, b * i + c] * L[i, c]
        CT[h, b * n + k] = acc
    nu = PHASE1_NU * n + PHASE1_NU_JOINT * nl
    x = np.zeros(hh)
    for j in range(h):
        x[j] = y0[j]
    z, GV, W = _eval_work(CT)
    dz = np.empty(R)
    zn = np.empty(R)
    MV = np.empty(GV.shape[0])
    F0 = np.zeros(n)  # no margins: the cones themselves
    g = np.empty(hh)
    H = np.empty((hh, hh))
    Lw = np.zeros((hh, hh))
    dvec = np.empty(hh)
    dx = np.empty(hh)
    xdot = np.empty(hh)
    es = np.zeros(hh)
    es[h] = 1.0
    mg = np.empty(hh)
    mult = np.zeros((n, 3))
    jmult = np.zeros(nl)
    upper = np.inf
    _affine(C0, CT, x, z)
    f = _barrier(z, x[h], n, nl, CT, fmax, fmin, a, Nn, tl, F0, False, 0.0, True, GV, MV, W, g, H)
    if not f < np.inf:
        return x[:h].copy(), 0.0, _LOAD_NOT_FEASIBLE, 0, upper, mult, jmult
    t = max(g[h], PHASE1_T_MIN)
    first = True
    frac = 1.0
    newton = 0
    status = _LOAD_STEP_LIMIT
    while newton < max_newton:
        if x[h] > s_cap:
            status = _LOAD_UNBOUNDED
            break
        _affine(C0, CT, x, z)
        f = _barrier(z, x[h], n, nl, CT, fmax, fmin, a, Nn, tl, F0, False, t, True, GV, MV, W, g, H)
        if not _chol_factor(H, Lw, dvec):
            status = _LOAD_NUMERICAL
            break
        for j in range(hh):
            mg[j] = -g[j]
        _chol_apply(Lw, dvec, mg, dx)
        slope = _dot(g, dx)
        lam = np.sqrt(max(-slope, 0.0))
        if lam <= lam_center:
            upper = min(upper, x[h] + (nu + (lam + np.sqrt(nu)) * lam / (1.0 - lam)) / t)
            if upper - x[h] <= rel_tol * x[h]:
                status = _LOAD_FOUND
                break
            _chol_apply(Lw, dvec, es, xdot)
            t_new = mu * t
            if first and xdot[h] > 0.0:
                t_new = max(t_new, 1.0 / np.sqrt(xdot[h]))
            first = False
            f_here = _barrier(z, x[h], n, nl, CT, fmax, fmin, a, Nn, tl, F0, False, t_new, False, GV, MV, W, g, H)
            _affine(None, CT, xdot, dz)
            moved = False
            for kk in range(PREDICT_HALVINGS):
                step = frac * (t_new - t)
                _axpy(z, step, dz, zn)
                fn = _barrier(zn, x[h] + step * xdot[h], n, nl, CT, fmax, fmin, a, Nn, tl, F0, False, t_new, False, GV,
                              MV, W, g, H)
                if fn < f_here:
                    for j in range(hh):
                        x[j] = x[j] + step * xdot[j]
                    moved = True
                    if kk == 0:
                        frac = min(1.0, 2.0 * frac)
                    break
                frac *= 0.5
            if not moved:
                frac = 1.0
            t = t_new
            continue
        _affine(None, CT, dx, dz)
        step = 1.0
        accepted = False
        for _ in range(PHASE1_HALVINGS):
            _axpy(z, step, dz, zn)
            fn = _barrier(zn, x[h] + step * dx[h], n, nl, CT, fmax, fmin, a, Nn, tl, F0, False, t, False, GV, MV, W,
                          g, H)
            if fn <= f + PHASE1_ARMIJO * step * slope:
                accepted = True
                break
            step *= 0.5
        newton += 1
        if not accepted:
            status = _LOAD_NUMERICAL
            break
        for j in range(hh):
            x[j] = x[j] + step * dx[j]
    _affine(C0, CT, x, z)
    for i in range(n):
        p0, p1, p2, pn = _contact_z(z, i, RH, b)
        pp = p0 * p0 + p1 * p1 + p2 * p2
        p3 = z[b * i + 3] if b == 4 else 0.0
        pf = p0 * p0 + p1 * p1 + p2 * p2 + p3 * p3 if b == 4 else pp
        mult[i, 0] = 2.0 * fmax[i] / (t * (fmax[i] * fmax[i] - pp))
        mult[i, 1] = 1.0 / (t * (pn - fmin[i]))
        mult[i, 2] = 2.0 * pn / (t * (pn * pn - a[i] * a[i] * pf)) if a[i] >= 0.0 else 0.0
    for k in range(nl):
        T = z[b * n + k]
        jmult[k] = 1.0 / (t * (tl[k] - T)) + 1.0 / (t * (tl[k] + T))
    return x[:h].copy(), x[h], status, newton, max(upper - x[h], 0.0), mult, jmult


# ------------------------------------------------------------------------------------------ Python entry points
def pack(E3, NE, f_max, f_min, alpha, weights, normals, TD=None, t_lim=None) -> Packed:
    """The per-grasp record; ``EtE`` empty (the loops assemble the Hessians without it)."""
    return pack_arrays(E3, NE, f_max, f_min, alpha, weights, normals, TD, t_lim, gram=False)


def _arrays(K: Packed):
    """The arrays of K the compiled loops take, in their argument order (E3, NE, f_max, f_min, alpha, weights, normals,
    TD, TE, t_lim)."""
    return K.E3, K.NE, K.f_max, K.f_min, K.alpha, K.weights, K.normals, K.TD, K.TE, K.t_lim


def derivatives(y, P0, pn0, K: Packed):
    return _derivatives(y, P0, pn0, *_arrays(K))


def value(y, P0, pn0, K: Packed) -> float:
    return float(_value(y, P0, pn0, *_arrays(K)))


def values(Y, P0, pn0, K: Packed) -> np.ndarray:
    return _values(np.ascontiguousarray(Y, dtype=float), P0, pn0, *_arrays(K))


def state(y, P0, pn0, K: Packed):
    return _state(y, P0, pn0, K.E3, K.NE, K.f_max, K.f_min, K.alpha)


def forces_state(P, K: Packed):
    return _forces_state(np.ascontiguousarray(P, dtype=float), K.f_max, K.f_min, K.alpha, K.weights, K.normals, K.TD,
                         K.TE, K.t_lim)


def joint_state(P, K: Packed):
    return _joint_state(np.ascontiguousarray(P, dtype=float), K.TD, K.t_lim)


@njit(cache=True)
def _min_margin(sig, Fs):
    m = np.inf
    for i in range(sig.shape[0]):
        for j in range(3):
            v = -sig[i, j] / Fs[i]
            if v != v:  # nan (y not finite): as numpy.min
                return np.nan
            m = min(m, v)
    return m


@njit(cache=True)
def _min_margin_t(sig_t, tl):
    """Smallest normalised margin ``min_k -sigma_k / t_lim,k`` of the joints' sigma (l, 2) (nan propagates)."""
    m = np.inf
    for k in range(sig_t.shape[0]):
        for j in range(2):
            v = -sig_t[k, j] / tl[k]
            if v != v:
                return np.nan
            m = min(m, v)
    return m


@njit(cache=True)
def _margin_y(y, P0, sig, Fs, TD, TE, tl):
    """The smallest normalised margin at y, the joints' included (sig: the contacts' sigma at y)."""
    m = _min_margin(sig, Fs)
    if m != m:
        return m
    for k in range(tl.shape[0]):
        T = _torque(k, y, P0, TD, TE)
        v1 = -(T - tl[k]) / tl[k]
        v2 = -(-T - tl[k]) / tl[k]
        if v1 != v1 or v2 != v2:
            return np.nan
        m = min(m, min(v1, v2))
    return m


def min_margin(sig, Fs, sig_t=None, t_lim=None):
    m = float(_min_margin(sig, Fs))
    if sig_t is not None and np.size(sig_t):
        mt = float(_min_margin_t(np.ascontiguousarray(sig_t, dtype=float), np.ascontiguousarray(t_lim, dtype=float)))
        m = mt if mt != mt else min(m, mt)
    return m


@njit(cache=True)
def _min_eig(H):
    return _jacobi_min_eig(H) if H.shape[0] <= _JACOBI_MAX_H else _tridiag_min_eig(H)


def min_eig(H) -> float:
    return float(_min_eig(np.ascontiguousarray(H, dtype=float)))


@njit(cache=True, fastmath=_FM)
def _tridiag_min_eig(H):
    """Smallest eigenvalue of the symmetric part of H: Householder tridiagonalisation, then Sturm-count
    bisection to full precision (accurate to ~eps ||H||, like LAPACK; numpy's eigvalsh calls LAPACK
    through a multithreaded BLAS whose time swings by 10x on a shared machine)."""
    m = H.shape[0]
    A = np.empty((m, m))
    for j in range(m):
        for l in range(m):
            if not np.isfinite(H[j, l]):
                return np.nan
            A[j, l] = 0.5 * (H[j, l] + H[l, j])
    v = np.empty(m)
    pv = np.empty(m)
    for k in range(m - 2):
        nx = 0.0
        for i in range(k + 1, m):
            nx += A[i, k] * A[i, k]
        nx = np.sqrt(nx)
        if nx == 0.0:
            continue
        alpha = -nx if A[k + 1, k] >= 0.0 else nx
        for i in range(k + 1, m):
            v[i] = A[i, k]
        v[k + 1] -= alpha
        nv = 0.0
        for i in range(k + 1, m):
            nv += v[i] * v[i]
        if nv == 0.0:
            continue
        nv = np.sqrt(nv)
        for i in range(k + 1, m):
            v[i] /= nv
        kk = 0.0
        for i in range(k + 1, m):
            acc = 0.0
            for l in range(k + 1, m):
                acc += A[i, l] * v[l]
            pv[i] = acc
            kk += v[i] * acc
        for i in range(k + 1, m):
            pv[i] -= kk * v[i]  # q = p - (v.p) v
        for i in range(k + 1, m):
            for l in range(k + 1, m):
                A[i, l] -= 2.0 * (v[i] * pv[l] + pv[i] * v[l])
        A[k + 1, k] = alpha
        A[k, k + 1] = alpha
        for i in range(k + 2, m):
            A[i, k] = 0.0
            A[k, i] = 0.0
    d = np.empty(m)
    e2 = np.zeros(m)
    lo = np.inf
    hi = -np.inf
    for i in range(m):
        d[i] = A[i, i]
        r = 0.0
        if i > 0:
            r += abs(A[i, i - 1])
            e2[i] = A[i, i - 1] * A[i, i - 1]
        if i < m - 1:
            r += abs(A[i + 1, i])
        lo = min(lo, d[i] - r)
        hi = max(hi, d[i] + r)
    tiny = 1e-300
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi or hi - lo <= 2.2e-16 * max(abs(lo), abs(hi)):
            break
        # Sturm count: negative pivots of T - mid I
        cnt = 0
        qq = d[0] - mid
        if qq < 0.0:
            cnt += 1
        for i in range(1, m):
            if qq == 0.0:
                qq = tiny
            qq = d[i] - mid - e2[i] / qq
            if qq < 0.0:
                cnt += 1
        if cnt >= 1:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def minimize(y0, P0, pn0, K: Packed, F, tol, max_iter, method, Z, roundoff):
    Y, Vs, fb, status, it, g, H, slope = _minimize(y0, P0, pn0, *_arrays(K), F, tol, max_iter, int(method), Z, roundoff)
    return Y, Vs, fb, _STATUS_OF[status], it, g, H, slope


@njit(cache=True)
def _solve_from(y0, w, G3, DT, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl, Fs, F, tol, max_iter, method, Z, roundoff):
    """The particular forces of the load w (:func:`particular`), then check y0, minimise from it, evaluate the end
    point. Returns ``(m0, out, fb, status (int code), k, slope, V, gnorm, w.w)``: ``out`` packs y (h,), H (h, h),
    P (n, b), sigma (n, 3) and the joint torques ``D^T t`` (m,) of the last iterate (y0's P, sigma and torques when
    y0 is not strictly feasible), which :func:`solve_from` returns as views: one array to box instead of five (each
    costs microseconds). The torques are summed here: a BLAS call of this size costs more than the whole minimiser
    step when its code is not in the cache."""
    n = E3.shape[0]
    b = E3.shape[1]
    h = E3.shape[2]
    m = DT.shape[0]
    P0, pn0 = particular(w, G3, Nn)
    out = np.empty(h + h * h + (b + 3) * n + m)
    P, sig = _state(y0, P0, pn0, E3, NE, fmax, fmin, a)
    m0 = _margin_y(y0, P0, sig, Fs, TD, TE, tl)
    if m0 > 0.0:
        Y, Vs, fb, status, it, g, H, slope = _minimize(y0, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl, F, tol,
                                                       max_iter, method, Z, roundoff)
        V = Vs[it]
        gnorm = np.sqrt(_dot(g, g))
        for j in range(h):
            out[j] = Y[it, j]
            for k in range(h):
                out[h + h * j + k] = H[j, k]
        P, sig = _state(Y[it], P0, pn0, E3, NE, fmax, fmin, a)
    else:
        fb = np.zeros(0, dtype=np.bool_)
        status, it, slope, V, gnorm = _NOT_FEASIBLE, 0, 0.0, np.nan, np.nan
    o = h + h * h
    for i in range(n):
        for k in range(b):
            out[o + b * i + k] = P[i, k]
        for k in range(3):
            out[o + b * n + 3 * i + k] = sig[i, k]
    o += (b + 3) * n
    P1 = P.reshape(1, n, b)
    for q in range(m):
        out[o + q] = _forces_torque(P1, 0, q, DT)
    ww = 0.0
    for j in range(6):
        ww += w[j] * w[j]
    return m0, out, fb, status, it, slope, V, gnorm, ww


def solve_data(G3, DT, K: Packed, Fs) -> tuple:
    """``(buf, dims, n, h, c, d, e, b)``: every array :func:`_solve_from` reads in one float64 buffer, its sizes
    ``dims = (n, h, m, l, b)`` and the offsets of :func:`solve_from`'s views. Two arrays to type and unbox per call
    instead of thirteen (numba's dispatcher costs ~0.15 us per array argument); a snapshot of the arrays given."""
    n, b, h = K.E3.shape
    m, nl = DT.shape[0], K.TD.shape[0]
    parts = (G3, DT, K.E3, K.NE, K.f_max, K.f_min, K.alpha, K.weights, K.normals, K.TD, K.TE, K.t_lim, Fs)
    buf = np.concatenate(parts, axis=None, dtype=np.float64)  # each part raveled (C order), in this order
    dims = np.array([n, h, m, nl, b], dtype=np.int64)
    c = h + h * h
    d = c + b * n
    return buf, dims, n, h, c, d, d + 3 * n, b


@njit(cache=True)
def _solve_packed(y0, w, buf, dims, F, tol, max_iter, method, Z, roundoff):
    """:func:`_solve_from` with its arrays read from the buffer of :func:`solve_data` (views, in its order)."""
    n, h, m, nl, b = dims[0], dims[1], dims[2], dims[3], dims[4]
    o = 0
    G3 = buf[o : o + 6 * b * n].reshape(n, b, 6)
    o += 6 * b * n
    DT = buf[o : o + b * n * m].reshape(m, b * n)
    o += b * n * m
    E3 = buf[o : o + b * n * h].reshape(n, b, h)
    o += b * n * h
    NE = buf[o : o + n * h].reshape(n, h)
    o += n * h
    fmax = buf[o : o + n]
    fmin = buf[o + n : o + 2 * n]
    a = buf[o + 2 * n : o + 3 * n]
    wv = buf[o + 3 * n : o + 3 * n + 4]
    o += 3 * n + 4
    Nn = buf[o : o + 3 * n].reshape(n, 3)
    o += 3 * n
    TD = buf[o : o + b * n * nl].reshape(nl, b * n)
    o += b * n * nl
    TE = buf[o : o + nl * h].reshape(nl, h)
    o += nl * h
    tl = buf[o : o + nl]
    Fs = buf[o + nl : o + nl + n]
    return _solve_from(y0, w, G3, DT, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl, Fs, F, tol, max_iter, method, Z,
                       roundoff)


def solve_from(y0, w, S, F, tol, max_iter, method, Z, roundoff):
    buf, dims, n, h, c, d, e, b = S
    m0, out, fb, status, it, slope, V, gnorm, ww = _solve_packed(y0, w, buf, dims, F, tol, max_iter, int(method), Z,
                                                                 roundoff)
    return (m0, out[:h], V, fb, _STATUS_OF[status], it, gnorm, out[h:c].reshape(h, h), slope, out[c:d].reshape(n, b),
            out[d:e].reshape(n, 3), out[e:], ww)


def controller_step(y, P0, pn0, K: Packed, F, method, Z, step_scale, max_reductions, v_roundoff):
    y_new, V, frac, reason, fb = _controller_step(y, P0, pn0, *_arrays(K), F, int(method), Z, step_scale,
                                                  max_reductions, v_roundoff)
    return y_new, V, frac, _REASON_OF[reason], fb


def phase1(P0, pn0, K: Packed, Fs, kappa, mu, lam_center, max_newton, s_floor, early=False):
    y, s, status, newton, bound = _phase1(P0, pn0, K.E3, K.NE, K.f_max, K.f_min, K.alpha, K.normals, K.TD, K.TE, K.t_lim,
                                          Fs, kappa, mu, lam_center, max_newton, s_floor, bool(early))
    return y, s, _PHASE1_OF[status], newton, bound


def max_load(y0, P0, pn0, L, K: Packed, rel_tol, mu, lam_center, max_newton, s_cap):
    y, s, status, newton, bound, mult, jmult = _max_load(
        np.ascontiguousarray(y0, dtype=np.float64), P0, pn0,
        np.ascontiguousarray(L, dtype=np.float64).reshape(-1, K.E3.shape[1]),
        K.E3, K.NE, K.f_max, K.f_min, K.alpha, K.normals, K.TD, K.TE, K.t_lim, float(rel_tol), float(mu),
        float(lam_center), int(max_newton), float(s_cap))
    return y, s, LoadStatus(status), newton, bound, mult, jmult


# --- the reduced analysis (powergrasp.analysis._fast_parts and analyze's tail, compiled) -------------------------

_DECLINED = 1  # _reduced_analysis's status: the Python route of powergrasp.analysis decides


@njit(cache=True)
def _rank_of(s, tol, ref):
    """``decide``'s rank and gap (powergrasp.linalg.decide) of the descending values s against ``tol * ref``."""
    if s.size == 0 or s[0] == 0.0:
        return 0, np.inf
    r = 0
    for x in s:
        if x > tol * ref:
            r += 1
    gap = np.inf
    if 0 < r < s.size and s[r] > 0:
        gap = s[r - 1] / s[r]
    return r, gap


@njit(cache=True)
def _unit_columns(M):
    """``normalize_columns`` (powergrasp.linalg) of M: (unit columns, scales, True); False where a column's plain
    norm under- or overflows (the Python route rescales it)."""
    N, k = M.shape
    out = np.zeros((N, k))
    scale = np.zeros(k)
    for j in range(k):
        s = 0.0
        for i in range(N):
            s += M[i, j] * M[i, j]
        s = np.sqrt(s)
        if s < 1e-150 or not np.isfinite(s):
            for i in range(N):
                if M[i, j] != 0.0:
                    return out, scale, False
            continue
        scale[j] = s
        for i in range(N):
            out[i, j] = M[i, j] / s
    return out, scale, True


@njit(cache=True)
def _reduced_analysis(G, P, origin, kd, D, w, tol, g_gap, q_guard, orient_cluster, orient_row, coord_prec, gram_guard):
    """The reduced route's common case in one call: rank G = 6 with its gap, rank Q = 3n and E' agreeing with E
    shown by their certificates, E from the Gram of Z, every column of E its own orientation cluster, K diagonal
    (``kd``). Any other case: status :data:`_DECLINED` (the Python route decides, as it always did)."""
    c3 = G.shape[1]
    n = P.shape[0]
    m = D.shape[1]
    z2 = np.zeros((0, 0))
    z1 = np.zeros(0)
    declined = (_DECLINED, 0, np.inf, 0, z1, z2, z2, z2, z2, z1, z2, z1, z2, z2, z1, 0, np.inf, z2, z1, 1.0, z1, z1, z2,
                0.0, 0.0, False)
    if n < 3 or m == 0:
        return declined
    # the unit-free G about the contact centroid (_unit_free_from)
    c = np.zeros(3)
    for i in range(n):
        c += P[i]
    c = c / n
    acc = 0.0
    for i in range(n):
        acc += (P[i, 0] - c[0]) ** 2 + (P[i, 1] - c[1]) ** 2 + (P[i, 2] - c[2]) ** 2
    L = np.sqrt(acc / n)
    if not L > 0:
        L = 1.0
    d = c - origin
    S = np.array([[0.0, -d[2], d[1]], [d[2], 0.0, -d[0]], [-d[1], d[0], 0.0]])
    Gc = G.copy()
    Gc[3:] -= S @ np.ascontiguousarray(G[:3])
    Gc[3:] /= L
    _U, sG, Vt = np.linalg.svd(Gc, full_matrices=False)
    r, gapG = _rank_of(sG, tol, sG[0])
    if r != 6 or gapG < g_gap:
        return declined
    Vr = np.ascontiguousarray(Vt[:r])
    g = c3 - r
    T = np.eye(6)  # _to_unit_free
    T[3:, :3] = -S
    T[3:] /= L
    # G_K^R = K Gc^T (Gc K Gc^T)^+ T (_right_inverse)
    KGcT = kd.reshape(-1, 1) * np.ascontiguousarray(Gc.T)
    M = Gc @ KGcT
    lam, V = np.linalg.eigh(0.5 * (M + M.T))
    lam = lam[::-1].copy()
    V = np.ascontiguousarray(V[:, ::-1])
    sl = np.abs(lam)
    rM, _gM = _rank_of(sl, tol, sl[0])
    if rM != r:
        return declined
    invT = ((V / lam) @ np.ascontiguousarray(V.T)) @ T
    G_KR = KGcT @ invT
    Dn, sD, ok_d = _unit_columns(kd.reshape(-1, 1) * D)
    Gn, sgn0, ok_g = _unit_columns(kd.reshape(-1, 1) * np.ascontiguousarray(G.T))
    if not (ok_d and ok_g):
        return declined
    # rank Q = 3n by the bound of _AGn_lower_bound (_rank_Q_certified's first test)
    need = 2.0 * max(q_guard, tol) * np.sqrt(g + np.count_nonzero(sD) + np.count_nonzero(sgn0))
    B = Vr @ Gn
    nB = np.sum(B * B)
    sigma2 = max(0.0, np.linalg.eigvalsh(B @ np.ascontiguousarray(B.T))[0] - 1e-13 * nB)
    gg = np.sum(Gn * Gn)
    c2 = max(0.0, gg - nB) + 2.3e-16 * c3 * gg
    tr = 1.0 + c2 + sigma2
    lam_max = 0.5 * (tr + np.sqrt(max(tr * tr - 4.0 * sigma2, 0.0)))
    if not max(0.0, np.sqrt(sigma2 / lam_max) * (1.0 - 1e-10)) > need:
        return declined
    q = g + m + 6 - c3
    if q <= 0 or m > c3 - r:  # (no controllable force to find; the Gram of Z's reflector route)
        return declined
    sgn = np.where(sgn0 > 0, sgn0, 1.0)
    GDn = G @ Dn
    W = Dn - G_KR @ GDn
    W = W - np.ascontiguousarray(Vr.T) @ (Vr @ W)
    Mx = sgn.reshape(-1, 1) * (np.ascontiguousarray(T.T) @ (invT @ GDn))
    lam_m, Qm = np.linalg.eigh(Mx @ np.ascontiguousarray(Mx.T))
    root = np.sqrt(1.0 + np.maximum(lam_m, 0.0))
    Qm = np.ascontiguousarray(Qm)
    Z = W - ((W @ np.ascontiguousarray(Mx.T)) @ Qm / (root * (1.0 + root))) @ (np.ascontiguousarray(Qm.T) @ Mx)
    # left_singular(Z, Vr, gram=1): the column Gram where it keeps its digits, else the SVD
    lz, Vz = np.linalg.eigh(np.ascontiguousarray(Z.T) @ Z)
    if lz[-1] > 0 and lz[0] > gram_guard * gram_guard * lz[-1]:
        sz = np.sqrt(lz[::-1].copy())
        U = (Z @ np.ascontiguousarray(Vz[:, ::-1])) / sz
    else:
        U, sz, _Vt = np.linalg.svd(Z, full_matrices=False)
    s = sz / np.sqrt(1.0 + sz * sz)
    s_all = np.zeros(min(c3, q))
    t = min(s.size, s_all.size)
    s_all[:t] = s[:t]
    h, gapE = _rank_of(s_all, tol, 1.0)
    # E' agrees with E (_agreement_certified), else the Python route builds E'
    if h and not s[h - 1] > max(1e-6, 1.01 * tol):
        return declined
    if h != s.size:
        norm_L = np.sqrt(1.0 + np.sum(W * W) + np.sum(Mx * Mx))
        if not s[h] * norm_L + 1e-14 * norm_L < 0.5 * tol:
            return declined
    # orient_basis(E, s, D^T[::-1]) with every column its own cluster (else the Python route orients)
    E = np.ascontiguousarray(U[:, :h])
    for j in range(h - 1):
        if not s_all[j] - s_all[j + 1] > orient_cluster * max(s_all[0], 1e-300):
            return declined
    if h:
        R = np.ascontiguousarray(D.T[::-1]) @ E
        Ra = np.abs(R)
        top = max(1.0, Ra.max())
        for j in range(h):
            big = 0.0
            for i in range(m):
                big = max(big, Ra[i, j])
            first = 0
            for i in range(m):
                if Ra[i, j] > orient_row * big:
                    first = i
                    break
            flip = R[first, j] < 0
            if not big > 1e-12 * top:  # T E_j = 0: read E_j itself
                ub = 0.0
                for i in range(c3):
                    ub = max(ub, abs(E[i, j]))
                fu = 0
                for i in range(c3):
                    if abs(E[i, j]) > orient_row * ub:
                        fu = i
                        break
                flip = E[fu, j] < 0
            if flip:
                for i in range(c3):
                    E[i, j] = -E[i, j]
    # analyze's tail: the particular solution, the equilibrium map, the load's residual, the equilibrium tolerance
    t_hat = -(G_KR @ w)
    tau_hat = np.ascontiguousarray(D.T) @ t_hat
    eq = np.zeros((12, 6))
    eq[:6] = T @ (np.eye(6) - G @ G_KR)
    eq[6:] = T
    a = eq[:6] @ w
    b = eq[6:] @ w
    nw = np.sqrt(b @ b)
    resid = np.sqrt(a @ a) / nw if nw > 0 else 0.0
    C = max(np.abs(P).max(), np.abs(origin).max())
    eq_tol = max(tol, coord_prec * max(1.0, C / L))
    # Analysis.every_load_in_range: ||R_1||_2 <= 1e-3 tol sigma_min(R_2), R_2 = T
    all_loads = False
    if np.all(np.isfinite(eq)):
        s1 = np.linalg.svd(np.ascontiguousarray(eq[:6]))[1]
        s2 = np.linalg.svd(T)[1]
        all_loads = s2[-1] > 0 and s1[0] <= 1e-3 * eq_tol * s2[-1]
    return (0, r, gapG, q, sG, Vr, G_KR, T, Dn, sD, Gn, sgn0, W, Mx, s_all, h, gapE, E, c, L, t_hat, tau_hat, eq,
            resid, eq_tol, all_loads)


def reduced_analysis(G, P, origin, kd, D, w, tol, consts):
    f = np.ascontiguousarray
    out = _reduced_analysis(f(G, dtype=np.float64), f(P, dtype=np.float64), f(origin, dtype=np.float64),
                            f(kd, dtype=np.float64).ravel(), f(D, dtype=np.float64), f(w, dtype=np.float64),
                            float(tol), *[float(x) for x in consts])
    return None if out[0] == _DECLINED else out[1:]
