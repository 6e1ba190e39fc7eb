"""Compiled (numba) kernels of the hot paths; the contract is :mod:`powergrasp.kernels`, the same algorithms as
:mod:`powergrasp.kernels._numpy`.

Imported only through :func:`powergrasp.backend.kernels` (never by ``powergrasp analyze``): importing
this module imports numba and loads (or, on the first run, compiles and caches on disk) the kernels.

Every public function has the signature and the meaning given in :class:`powergrasp.kernels.Kernels`;
the numbers agree with the numpy backend to round-off (``tests/test_kernels_contract.py``).
The sigma rule is :func:`_sigma3`, the V terms :func:`_vterms` (both inlined into their callers, so that
the callers' floating-point flags apply); the torque-limited joints' scaled torque at y is :func:`_torque`
(``TD t_hat + TE y``), their terms are added after the contacts' loop (a loop over zero joints without limits).
The loops run over contacts and over the entries of y; nothing allocates inside the per-contact loop.
One difference of method: the Newton direction is solved by Cholesky here (H is positive definite on the
strictly feasible set, V being convex; a failed Cholesky means a gradient step), by LU in numpy
(``numpy.linalg.solve``, one call); both give the same direction to round-off whenever H is positive definite.

Why one module of ~800 lines: the compiled kernels call each other (``_minimize`` and ``_controller_step`` call
``_eval`` and ``_chol_solve``; ``_solve_from`` calls ``_minimize``, ``_state`` and ``_min_eig``; ``_phase1``
calls ``_barrier`` and ``_state``; ``_sigma3`` and ``_vterms`` are inlined into every caller), and numba's
on-disk cache (``cache=True``) is invalidated only by a change of the file that defines the cached function: a
change of a callee in another module would leave the callers' cached machine code stale ("Cache invalidation
fails to recognize changes in symbols defined in a different file", numba's notes on caching). One file keeps
every cached kernel consistent with its callees. Two functions exceed ~80 lines, each for one reason:
``_minimize`` is one Newton / gradient loop with its line search on preallocated work arrays (split, the pieces
would pass a dozen arrays back and forth per iteration), and ``_tridiag_min_eig`` is Householder
tridiagonalisation followed by Sturm-count bisection (the one split worth making, into those two steps, when the
kernels are next recompiled anyway).
"""

from __future__ import annotations

import numpy as np

from ..backend import numba_cache_dir

numba_cache_dir()  # before numba is imported, also when this module is imported directly: never cache in the package
from numba import njit  # noqa: E402

from . import (  # noqa: E402
    ARMIJO, BACKTRACK_HALVINGS, PHASE1_ARMIJO, PHASE1_EARLY_LAM, PHASE1_EARLY_T, PHASE1_HALVINGS, PHASE1_NU,
    PHASE1_NU_JOINT, PHASE1_S_OFFSET, PHASE1_T_MIN, PREDICT_HALVINGS, STATIONARY, V_ROUNDOFF, V_TINY, LoadStatus,
    Method, Packed,
    Phase1Status, Status, StepReason, pack_arrays,
)

__all__ = ["BACKEND", "pack", "particular", "value", "values", "derivatives", "state", "forces_state", "joint_state",
           "min_margin", "min_eig", "minimize", "solve_from", "controller_step", "phase1", "max_load"]
# __all__ = KERNELS + BACKEND (a literal: mypy reads it)

BACKEND = "numba"

_FM = {"reassoc", "contract"}  # lets LLVM vectorise the sums (round-off-level reordering); inf/nan semantics kept
_GEMM_MIN_H = 16  # from this h on, sum_i E_i^T M_i E_i is one BLAS product E^T [M_i E_i] (faster than the loops)
_JACOBI_MAX_H = 8  # min_eig: cyclic Jacobi up to this h, Householder + bisection above
_NEWTON = int(Method.NEWTON)  # the compiled kernels take the method as a plain int (one specialisation)


@njit(cache=True)
def particular(w, G3, normals):
    """(-G_K^R w as (n, 3), its normal parts (n,))."""
    n = G3.shape[0]
    P0 = np.empty((n, 3))
    pn0 = np.empty(n)
    for i in range(n):
        acc_n = 0.0
        for k in range(3):
            acc = 0.0
            for j in range(6):
                acc += G3[i, k, j] * w[j]
            P0[i, k] = -acc
            acc_n += P0[i, k] * normals[i, k]
        pn0[i] = acc_n
    return P0, pn0


@njit(cache=True)
def _contact(i, y, P0, pn0, E3, NE, p):
    """p (3,) = p_i = P0_i + E_i y (the contact force at y); returns p_i . n_i = pn0_i + NE_i y."""
    h = E3.shape[2]
    for k in range(3):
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
    """The scaled torque ``TD_k t`` of limited joint k at y: ``TD_k t_hat + TE_k y`` (P0 = t_hat as (n, 3))."""
    n = P0.shape[0]
    T = 0.0
    for i in range(n):
        T += TD[k, 3 * i] * P0[i, 0] + TD[k, 3 * i + 1] * P0[i, 1] + TD[k, 3 * i + 2] * P0[i, 2]
    for j in range(TE.shape[1]):
        T += TE[k, j] * y[j]
    return T


@njit(inline="always")
def _sigma3(r, pn, fmax_i, fmin_i, a_i):
    """The sigma rule of one contact: (max_force, min_normal, friction) from |p_i| and p_i . n_i."""
    return r - fmax_i, fmin_i - pn, a_i * r - pn


@njit(inline="always")
def _vterms(s1, s2, s3, wv):
    """``(1/s1, 1/s2, 1/s3, w_1/s1^2, w_2/s2^2, w_3/s3^2)``: the V terms of one contact (V = half their sum)."""
    i1 = 1.0 / s1
    i2 = 1.0 / s2
    i3 = 1.0 / s3
    return i1, i2, i3, wv[0] * (i1 * i1), wv[1] * (i2 * i2), wv[2] * (i3 * i3)


@njit(cache=True, fastmath=_FM)
def _ME(Ei, M, B, h):
    """B (3, h) = M E_i."""
    for k in range(3):
        for j in range(h):
            B[k, j] = M[k, 0] * Ei[0, j] + M[k, 1] * Ei[1, j] + M[k, 2] * Ei[2, j]


@njit(cache=True)
def _add_gemm(H, E3, Ball, h):
    """H[:h, :h] += E^T Ball (upper triangle), E = E3 as (3n, h), Ball = the stacked M_i E_i: one BLAS product."""
    n = E3.shape[0]
    E2 = E3.reshape(3 * n, h)
    R = np.dot(E2.T, Ball)
    for j in range(h):
        for l in range(j, h):
            H[j, l] += R[j, l]


@njit(cache=True, fastmath=_FM)
def _add_ETME(H, Ei, M, B, h):
    """H[:h, :h] += E_i^T M E_i (upper triangle only), B (3, h) work space."""
    for k in range(3):
        for j in range(h):
            B[k, j] = M[k, 0] * Ei[0, j] + M[k, 1] * Ei[1, j] + M[k, 2] * Ei[2, j]
    for j in range(h):
        e0 = Ei[0, j]
        e1 = Ei[1, j]
        e2 = Ei[2, j]
        for l in range(j, h):
            H[j, l] += e0 * B[0, l] + e1 * B[1, l] + e2 * B[2, l]


@njit(cache=True, fastmath=_FM)
def _eval(y, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl, want, g, H):
    """V at y; with ``want`` also fills g (h,) and H (h, h) (zeroed here). Returns inf when infeasible.

    Per contact the gradient is ``E_i^T (k_r u - (c2 + c3) n)`` and the Hessian ``E_i^T M_i E_i`` with the
    3 x 3 ``M_i = (k_r/r) I + (d1 - k_r/r) u u^T + d2 n n^T + d3 (a u - n)(a u - n)^T`` (u = p/|p|):
    the same sums as eqs. 25-28, grouped so that E_i is touched once per contact.
    """
    n = E3.shape[0]
    h = E3.shape[2]
    if want:
        for j in range(h):
            g[j] = 0.0
            for l in range(h):
                H[j, l] = 0.0
    V = 0.0
    p = np.empty(3)
    gv = np.empty(3)
    q = np.empty(3)
    M = np.empty((3, 3))
    B = np.empty((3, h))
    gemm = want and h >= _GEMM_MIN_H
    Ball = np.empty((3 * n if gemm else 0, h))
    for i in range(n):
        pn = _contact(i, y, P0, pn0, E3, NE, p)
        r = np.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2])
        s1, s2, s3 = _sigma3(r, pn, fmax[i], fmin[i], a[i])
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
        kr = c1 + a[i] * c3
        kor = kr / r
        c23 = c2 + c3
        dk = d1 - kor
        ai = a[i]
        for k in range(3):
            u = p[k] / r
            gv[k] = kr * u - c23 * Nn[i, k]
            q[k] = ai * u - Nn[i, k]
            p[k] = u
        for k in range(3):
            for l in range(3):
                M[k, l] = dk * p[k] * p[l] + d2 * Nn[i, k] * Nn[i, l] + d3 * q[k] * q[l]
            M[k, k] += kor
        Ei = E3[i]
        for j in range(h):
            g[j] += Ei[0, j] * gv[0] + Ei[1, j] * gv[1] + Ei[2, j] * gv[2]
        if gemm:
            _ME(Ei, M, Ball[3 * i : 3 * i + 3], h)
        else:
            _add_ETME(H, Ei, M, B, h)
    if gemm:
        _add_gemm(H, E3, Ball, h)
    for k in range(tl.shape[0]):  # the torque-limited joints: sigma^+- = +-T - t_lim, dT/dy = TE_k
        T = _torque(k, y, P0, TD, TE)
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
        ct = qm * im - qp * ip  # dV/dT = dV/dsigma^+ - dV/dsigma^-, dV/dsigma = -w / sigma^3
        dt = 3.0 * (qp * (ip * ip) + qm * (im * im))  # d2V/dT2 = 3 w / sigma^4, both sides
        for j in range(h):
            tj = TE[k, j]
            g[j] += ct * tj
            for l in range(j, h):
                H[j, l] += dt * tj * TE[k, l]
    if want:
        for j in range(h):
            for l in range(j):
                H[j, l] = H[l, j]
    return 0.5 * V


@njit(cache=True)
def _derivatives(y, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl):
    """(V, grad (h,), hess (h, h)); (inf, nan, nan) outside the strictly feasible set."""
    h = E3.shape[2]
    g = np.empty(h)
    H = np.empty((h, h))
    V = _eval(y, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl, True, g, H)
    if not np.isfinite(V):
        g[:] = np.nan
        H[:, :] = np.nan
    return V, g, H


@njit(cache=True)
def _value(y, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl):
    """V at y (inf outside the strictly feasible set)."""
    dummy_g = np.empty(0)
    dummy_H = np.empty((0, 0))
    return _eval(y, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl, False, dummy_g, dummy_H)


@njit(cache=True)
def _state(y, P0, pn0, E3, NE, fmax, fmin, a):
    n = E3.shape[0]
    P = np.empty((n, 3))
    sig = np.empty((n, 3))
    for i in range(n):
        pn = _contact(i, y, P0, pn0, E3, NE, P[i])
        r = np.sqrt(P[i, 0] * P[i, 0] + P[i, 1] * P[i, 1] + P[i, 2] * P[i, 2])
        sig[i, 0], sig[i, 1], sig[i, 2] = _sigma3(r, pn, fmax[i], fmin[i], a[i])
    return P, sig


@njit(cache=True)
def _forces_torque(P, t, q, TD):
    """The scaled torque ``TD_q t`` of limited joint q under the contact forces P[t] (n, 3)."""
    T = 0.0
    for i in range(P.shape[1]):
        T += TD[q, 3 * i] * P[t, i, 0] + TD[q, 3 * i + 1] * P[t, i, 1] + TD[q, 3 * i + 2] * P[t, i, 2]
    return T


@njit(cache=True)
def _joint_state(P, TD, tl):
    """sigma (k, l, 2) of the torque-limited joints under k sets of contact forces P (k, n, 3)."""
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
    """(sigma (k, n, 3), V (k,)) of k sets of contact forces P (k, n, 3) (V with the joints' terms)."""
    k = P.shape[0]
    n = P.shape[1]
    sig = np.empty((k, n, 3))
    V = np.empty(k)
    for t in range(k):
        v = 0.0
        for i in range(n):
            p = P[t, i]
            r = np.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2])
            pn = p[0] * Nn[i, 0] + p[1] * Nn[i, 1] + p[2] * Nn[i, 2]
            s1, s2, s3 = _sigma3(r, pn, fmax[i], fmin[i], a[i])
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
    for t in range(k):
        out[t] = _eval(Y[t], P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl, False, g0, H0)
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
    V = _eval(y, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl, True, g, H)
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
    while True:
        gn = np.sqrt(np.dot(g, g))
        if gn * F <= tol * V:
            status = _CONVERGED
            break
        if it >= max_iter:
            status = _MAX_ITER
            break
        if method == _NEWTON:
            d, ok = _chol_solve(H, -g)
            if not ok or not np.dot(g, d) < 0.0:
                sc = F * F / max(V, V_TINY)
                for j in range(h):
                    d[j] = -g[j] * sc
                fb[it] = True
            alpha0 = 1.0
        else:
            d = -(Z @ g)
            curv = np.dot(d, H @ d)
            alpha0 = -np.dot(g, d) / curv if curv > 0.0 else 1.0
        slope = np.dot(g, d)
        if not slope < 0.0:
            status = _NO_DESCENT
            break
        for j in range(h):
            yn[j] = y[j] + alpha0 * d[j]
        Vn = _eval(yn, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl, True, gn_, Hn_)
        if not Vn <= V + ARMIJO * alpha0 * slope:
            if -alpha0 * slope <= roundoff * V:
                # V cannot resolve the predicted decrease: take the step if V does not grow and the
                # gradient shrinks (the Newton step is reliable there), else stop: optimal to round-off
                if Vn <= V * (1.0 + V_ROUNDOFF) and np.dot(gn_, gn_) < np.dot(g, g):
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
                Vk = _eval(yn, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl, False, gn_, Hn_)
                if Vk <= V + ARMIJO * fr * slope:
                    found = True
                    break
            if not found:
                status = _ROUNDOFF if -alpha0 * slope <= roundoff * V else _LINE_SEARCH_FAILED
                break
            Vn = _eval(yn, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl, True, gn_, Hn_)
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
    V = _eval(y, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl, True, g, H)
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
        Vn = _eval(yn, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl, False, g[:0], H[:0, :0])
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
def _barrier(x, P0, pn0, E3, NE, fmax, fmin, a, Nn, TD, TE, tl, Fs, t, want, g, H):
    """f_t(x) = -t s + phi(x), phi the log barrier of the phase-1 cones; inf outside. Fills g, H when want.

    The y-block of the Hessian of contact i is ``E_i^T M_i E_i`` (M_i 3 x 3) and its (y, s) column
    ``E_i^T m_i``: the formulas of :func:`powergrasp.kernels._numpy._barrier` grouped per contact.
    """
    n = E3.shape[0]
    h = E3.shape[2]
    s = x[h]
    if want:
        for j in range(h + 1):
            g[j] = 0.0
            for l in range(h + 1):
                H[j, l] = 0.0
        g[h] = -t
    f = -t * s
    p = np.empty(3)
    gam = np.empty(3)
    gv = np.empty(3)
    mv = np.empty(3)
    M = np.empty((3, 3))
    B = np.empty((3, h))
    gemm = want and h >= _GEMM_MIN_H
    Ball = np.empty((3 * n if gemm else 0, h))
    for i in range(n):
        pn = _contact(i, x, P0, pn0, E3, NE, p)
        pp = p[0] * p[0] + p[1] * p[1] + p[2] * p[2]
        Fi = Fs[i]
        ai = a[i]
        a2 = ai * ai
        u1 = fmax[i] - s * Fi
        D1 = u1 * u1 - pp
        u3 = pn - s * Fi
        D3 = u3 * u3 - a2 * pp
        l2 = pn - fmin[i] - s * Fi
        if u1 <= 0.0 or D1 <= 0.0 or u3 <= 0.0 or D3 <= 0.0 or l2 <= 0.0:
            return np.inf
        f -= np.log(D1) + np.log(D3) + np.log(l2)
        if not want:
            continue
        k1 = 2.0 / D1
        k1b = k1 * k1
        k3 = 2.0 / D3
        k3b = k3 * k3
        il = 1.0 / l2
        il2 = il * il
        r_h = -u1 * Fi  # s-components of r (max force) and c (friction)
        c_h = -u3 * Fi
        for k in range(3):
            gam[k] = u3 * Nn[i, k] - a2 * p[k]
            # gradient (y part): E^T (k1 p - k3 gam - il n); max-force r_y = -E^T p
            gv[k] = k1 * p[k] - k3 * gam[k] - il * Nn[i, k]
            mv[k] = -k1b * r_h * p[k] + k3b * c_h * gam[k] + Fi * (k3 - il2) * Nn[i, k]
        for k in range(3):
            for l in range(3):
                M[k, l] = k1b * p[k] * p[l] + k3b * gam[k] * gam[l] + (il2 - k3) * Nn[i, k] * Nn[i, l]
            M[k, k] += k1 + k3 * a2
        Ei = E3[i]
        for j in range(h):
            g[j] += Ei[0, j] * gv[0] + Ei[1, j] * gv[1] + Ei[2, j] * gv[2]
            H[j, h] += Ei[0, j] * mv[0] + Ei[1, j] * mv[1] + Ei[2, j] * mv[2]
        g[h] += -k1 * r_h - k3 * c_h + il * Fi
        H[h, h] += k1b * r_h * r_h - k1 * Fi * Fi + k3b * c_h * c_h + (il2 - k3) * Fi * Fi
        if gemm:
            _ME(Ei, M, Ball[3 * i : 3 * i + 3], h)
        else:
            _add_ETME(H, Ei, M, B, h)
    if gemm:
        _add_gemm(H, E3, Ball, h)
    for k in range(tl.shape[0]):  # the joints' half-lines t_lim (1 - s) -+ T > 0, rows (-+TE_k, -t_lim,k)
        T = _torque(k, x, P0, TD, TE)
        ut = tl[k] * (1.0 - s)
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
        for j in range(h):
            tj = TE[k, j]
            g[j] += (ip - im) * tj
            for l in range(j, h):
                H[j, l] += (ip2 + im2) * tj * TE[k, l]
            H[j, h] += (ip2 - im2) * tl[k] * tj
        g[h] += (ip + im) * tl[k]
        H[h, h] += (ip2 + im2) * tl[k] * tl[k]
    if want:
        for j in range(h + 1):
            for l in range(j):
                H[j, l] = H[l, j]
    return f


@njit(cache=True, fastmath=_FM)
def _chol_solve(H, b):
    """(H^-1 b, ok) by Cholesky; ok False when H is not numerically positive definite."""
    m = H.shape[0]
    L = np.zeros((m, m))
    for j in range(m):
        acc = H[j, j]
        for k in range(j):
            acc -= L[j, k] * L[j, k]
        if not acc > 0.0:
            return np.zeros(m), False
        L[j, j] = np.sqrt(acc)
        for i in range(j + 1, m):
            acc = H[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            L[i, j] = acc / L[j, j]
    z = np.empty(m)
    for i in range(m):
        acc = b[i]
        for k in range(i):
            acc -= L[i, k] * z[k]
        z[i] = acc / L[i, i]
    xx = np.empty(m)
    for i in range(m - 1, -1, -1):
        acc = z[i]
        for k in range(i + 1, m):
            acc -= L[k, i] * xx[k]
        xx[i] = acc / L[i, i]
    return xx, True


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
    # t0: the s-component of grad phi at the start (so the start is nearly centred in s)
    _barrier(x, P0, pn0, E3, NE, fmax, fmin, a, Nn, TD, TE, tl, Fs, 0.0, True, g, H)
    t_base = max(g[h], PHASE1_T_MIN)
    t = t_base * (PHASE1_EARLY_T if early else 1.0)
    newton = 0
    bound = np.inf
    m_prev = -np.inf
    xn = np.empty(h + 1)
    while newton < max_newton:
        f = _barrier(x, P0, pn0, E3, NE, fmax, fmin, a, Nn, TD, TE, tl, Fs, t, True, g, H)
        dx, ok = _chol_solve(H, -g)
        if not ok:
            return x[:h].copy(), x[h], _P1_NUMERICAL, newton, bound
        lam2 = -np.dot(g, dx)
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
                    lam_e = np.sqrt(max(-np.dot(gb, db), 0.0)) if okb else np.inf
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
            fn = _barrier(xn, P0, pn0, E3, NE, fmax, fmin, a, Nn, TD, TE, tl, Fs, t, False, g2, H2)
            if fn <= f + PHASE1_ARMIJO * step * np.dot(g, dx):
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


@njit(cache=True, fastmath=_FM)
def _load_barrier(x, P0, pn0, E3a, NEa, fmax, fmin, a, Nn, TD, TEa, tl, t, want, g, H):
    """``f_t(x) = -t s + phi(P0 + E3a x)``, x = (y, s); fills g, H when want (see
    :func:`powergrasp.kernels._numpy._load_barrier`: the phase-1 cones of :func:`_barrier` without margins)."""
    n = E3a.shape[0]
    hh = E3a.shape[2]
    if want:
        for j in range(hh):
            g[j] = 0.0
            for l in range(hh):
                H[j, l] = 0.0
        g[hh - 1] = -t
    f = -t * x[hh - 1]
    p = np.empty(3)
    gam = np.empty(3)
    gv = np.empty(3)
    M = np.empty((3, 3))
    B = np.empty((3, hh))
    gemm = want and hh >= _GEMM_MIN_H
    Ball = np.empty((3 * n if gemm else 0, hh))
    for i in range(n):
        pn = _contact(i, x, P0, pn0, E3a, NEa, p)
        pp = p[0] * p[0] + p[1] * p[1] + p[2] * p[2]
        a2 = a[i] * a[i]
        D1 = fmax[i] * fmax[i] - pp
        D3 = pn * pn - a2 * pp
        l2 = pn - fmin[i]
        if D1 <= 0.0 or pn <= 0.0 or D3 <= 0.0 or l2 <= 0.0:
            return np.inf
        f -= np.log(D1) + np.log(D3) + np.log(l2)
        if not want:
            continue
        k1 = 2.0 / D1
        k3 = 2.0 / D3
        il = 1.0 / l2
        for k in range(3):
            gam[k] = pn * Nn[i, k] - a2 * p[k]
            gv[k] = k1 * p[k] - k3 * gam[k] - il * Nn[i, k]
        for k in range(3):
            for l in range(3):
                M[k, l] = k1 * k1 * p[k] * p[l] + k3 * k3 * gam[k] * gam[l] + (il * il - k3) * Nn[i, k] * Nn[i, l]
            M[k, k] += k1 + k3 * a2
        Ei = E3a[i]
        for j in range(hh):
            g[j] += Ei[0, j] * gv[0] + Ei[1, j] * gv[1] + Ei[2, j] * gv[2]
        if gemm:
            _ME(Ei, M, Ball[3 * i : 3 * i + 3], hh)
        else:
            _add_ETME(H, Ei, M, B, hh)
    if gemm:
        _add_gemm(H, E3a, Ball, hh)
    for k in range(tl.shape[0]):  # the joints' half-lines t_lim -+ T > 0
        T = _torque(k, x, P0, TD, TEa)
        bp = tl[k] - T
        bm = tl[k] + T
        if bp <= 0.0 or bm <= 0.0:
            return np.inf
        f -= np.log(bp) + np.log(bm)
        if not want:
            continue
        ip = 1.0 / bp
        im = 1.0 / bm
        for j in range(hh):
            tj = TEa[k, j]
            g[j] += (ip - im) * tj
            for l in range(j, hh):
                H[j, l] += (ip * ip + im * im) * tj * TEa[k, l]
    if want:
        for j in range(hh):
            for l in range(j):
                H[j, l] = H[l, j]
    return f


@njit(cache=True, fastmath=_FM)
def _chol_solve_scaled(H, b):
    """:func:`_chol_solve` on the Jacobi-equilibrated ``S H S`` (S = diag(H)^-1/2): the barrier Hessians of the max
    load are ill-conditioned mostly by scale near the optimum, where the unscaled Cholesky can fail on round-off."""
    m = H.shape[0]
    d = np.empty(m)
    for j in range(m):
        if not H[j, j] > 0.0:
            return np.zeros(m), False
        d[j] = 1.0 / np.sqrt(H[j, j])
    Hs = np.empty((m, m))
    bs = np.empty(m)
    for i in range(m):
        bs[i] = b[i] * d[i]
        for j in range(m):
            Hs[i, j] = H[i, j] * d[i] * d[j]
    z, ok = _chol_solve(Hs, bs)
    for i in range(m):
        z[i] *= d[i]
    return z, ok


@njit(cache=True)
def _max_load(y0, P0, pn0, L, E3, NE, fmax, fmin, a, Nn, TD, TE, tl, rel_tol, mu, lam_center, max_newton, s_cap):
    """The barrier method of :func:`powergrasp.kernels._numpy.max_load`. Returns ``(y, s, status (int), newton,
    bound, multipliers, joint_multipliers)``."""
    n = E3.shape[0]
    h = E3.shape[2]
    hh = h + 1
    nl = tl.shape[0]
    E3a = np.empty((n, 3, hh))
    NEa = np.empty((n, hh))
    for i in range(n):
        acc = 0.0
        for k in range(3):
            for j in range(h):
                E3a[i, k, j] = E3[i, k, j]
            E3a[i, k, h] = L[i, k]
            acc += Nn[i, k] * L[i, k]
        for j in range(h):
            NEa[i, j] = NE[i, j]
        NEa[i, h] = acc
    TEa = np.empty((nl, hh))
    for k in range(nl):
        acc = 0.0
        for i in range(n):
            acc += TD[k, 3 * i] * L[i, 0] + TD[k, 3 * i + 1] * L[i, 1] + TD[k, 3 * i + 2] * L[i, 2]
        for j in range(h):
            TEa[k, j] = TE[k, j]
        TEa[k, h] = acc
    nu = PHASE1_NU * n + PHASE1_NU_JOINT * nl
    x = np.zeros(hh)
    for j in range(h):
        x[j] = y0[j]
    g = np.empty(hh)
    H = np.empty((hh, hh))
    g2 = np.empty(0)
    H2 = np.empty((0, 0))
    mult = np.zeros((n, 3))
    jmult = np.zeros(nl)
    upper = np.inf
    f = _load_barrier(x, P0, pn0, E3a, NEa, fmax, fmin, a, Nn, TD, TEa, tl, 0.0, True, g, H)
    if not f < np.inf:
        return x[:h].copy(), 0.0, _LOAD_NOT_FEASIBLE, 0, upper, mult, jmult
    t = max(g[h], PHASE1_T_MIN)
    first = True
    frac = 1.0  # the predictor's starting fraction of the tangent step
    newton = 0
    status = _LOAD_STEP_LIMIT
    xn = np.empty(hh)
    while newton < max_newton:
        if x[h] > s_cap:
            status = _LOAD_UNBOUNDED
            break
        f = _load_barrier(x, P0, pn0, E3a, NEa, fmax, fmin, a, Nn, TD, TEa, tl, t, True, g, H)
        dx, ok = _chol_solve_scaled(H, -g)
        if not ok:
            status = _LOAD_NUMERICAL
            break
        slope = np.dot(g, dx)
        lam = np.sqrt(max(-slope, 0.0))
        if lam <= lam_center:
            upper = min(upper, x[h] + (nu + (lam + np.sqrt(nu)) * lam / (1.0 - lam)) / t)
            if upper - x[h] <= rel_tol * x[h]:
                status = _LOAD_FOUND
                break
            # predictor: the tangent of the central path, dx/dt = H^-1 e_s, to the next t (halved into the domain,
            # kept only where it lowers f at the new t)
            es = np.zeros(hh)
            es[h] = 1.0
            xdot, ok = _chol_solve_scaled(H, es)
            t_new = mu * t
            if first and ok and xdot[h] > 0.0:  # from the analytic centre: t = 1 / (its Dikin half-width in s)
                t_new = max(t_new, 1.0 / np.sqrt(xdot[h]))
            first = False
            f_here = _load_barrier(x, P0, pn0, E3a, NEa, fmax, fmin, a, Nn, TD, TEa, tl, t_new, False, g2, H2)
            moved = False
            for kk in range(PREDICT_HALVINGS if ok else 0):
                step = frac * (t_new - t)
                for j in range(hh):
                    xn[j] = x[j] + step * xdot[j]
                fn = _load_barrier(xn, P0, pn0, E3a, NEa, fmax, fmin, a, Nn, TD, TEa, tl, t_new, False, g2, H2)
                if fn < f_here:
                    x[:] = xn
                    moved = True
                    if kk == 0:
                        frac = min(1.0, 2.0 * frac)
                    break
                frac *= 0.5
            if not moved:
                frac = 1.0
            t = t_new
            continue
        step = 1.0
        accepted = False
        for _ in range(PHASE1_HALVINGS):
            for j in range(hh):
                xn[j] = x[j] + step * dx[j]
            fn = _load_barrier(xn, P0, pn0, E3a, NEa, fmax, fmin, a, Nn, TD, TEa, tl, t, False, g2, H2)
            if fn <= f + PHASE1_ARMIJO * step * slope:
                accepted = True
                break
            step *= 0.5
        newton += 1
        if not accepted:
            status = _LOAD_NUMERICAL
            break
        x[:] = xn
    p = np.empty(3)
    for i in range(n):  # the barrier's dual estimates at x
        pn = _contact(i, x, P0, pn0, E3a, NEa, p)
        pp = p[0] * p[0] + p[1] * p[1] + p[2] * p[2]
        mult[i, 0] = 2.0 * fmax[i] / (t * (fmax[i] * fmax[i] - pp))
        mult[i, 1] = 1.0 / (t * (pn - fmin[i]))
        mult[i, 2] = 2.0 * pn / (t * (pn * pn - a[i] * a[i] * pp))
    for k in range(nl):
        T = _torque(k, x, P0, TD, TEa)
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
def _solve_from(y0, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl, Fs, F, tol, max_iter, method, Z, roundoff):
    """Check y0, minimise from it, evaluate the end point. Returns ``(m0, out, fb, status (int code), k, slope,
    min_eig)``: ``out`` packs Y (r, h), Vs (r,), g (h,), H (h, h), P (n, 3), sigma (n, 3), with r = k + 1 rows (0 when
    y0 is not strictly feasible; P and sigma then those of y0), which :func:`solve_from` returns as views: one array
    to box instead of six (each costs microseconds)."""
    n = E3.shape[0]
    h = E3.shape[2]
    P, sig = _state(y0, P0, pn0, E3, NE, fmax, fmin, a)
    m0 = _margin_y(y0, P0, sig, Fs, TD, TE, tl)
    if not m0 > 0.0:
        out = np.empty(h + h * h + 6 * n)
        o = h + h * h
        for i in range(n):
            for k in range(3):
                out[o + 3 * i + k] = P[i, k]
                out[o + 3 * n + 3 * i + k] = sig[i, k]
        return m0, out, np.zeros(0, dtype=np.bool_), _NOT_FEASIBLE, 0, 0.0, np.nan
    Y, Vs, fb, status, it, g, H, slope = _minimize(y0, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, TD, TE, tl, F, tol, max_iter,
                                                   method, Z, roundoff)
    r = Y.shape[0]
    Pf, sigf = _state(Y[r - 1], P0, pn0, E3, NE, fmax, fmin, a)
    out = np.empty(r * (h + 1) + h + h * h + 6 * n)
    o = 0
    for k in range(r):
        for j in range(h):
            out[o] = Y[k, j]
            o += 1
    for k in range(r):
        out[o] = Vs[k]
        o += 1
    for j in range(h):
        out[o] = g[j]
        o += 1
    for j in range(h):
        for k in range(h):
            out[o] = H[j, k]
            o += 1
    for i in range(n):
        for k in range(3):
            out[o + 3 * i + k] = Pf[i, k]
            out[o + 3 * n + 3 * i + k] = sigf[i, k]
    return m0, out, fb, status, it, slope, _min_eig(H)


def solve_from(y0, P0, pn0, K: Packed, Fs, F, tol, max_iter, method, Z, roundoff):
    m0, out, fb, status, it, slope, me = _solve_from(y0, P0, pn0, *_arrays(K), Fs, F, tol, max_iter, int(method), Z,
                                                     roundoff)
    n, _, h = K.E3.shape
    r = 0 if status == _NOT_FEASIBLE else it + 1
    a = r * h
    b = a + r
    c = b + h
    d = c + h * h
    e = d + 3 * n
    return (m0, out[:a].reshape(r, h), out[a:b], fb, _STATUS_OF[status], it, out[b:c], out[c:d].reshape(h, h), slope,
            out[d:e].reshape(n, 3), out[e:].reshape(n, 3), me)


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
        np.ascontiguousarray(y0, dtype=np.float64), P0, pn0, np.ascontiguousarray(L, dtype=np.float64).reshape(-1, 3),
        K.E3, K.NE, K.f_max, K.f_min, K.alpha, K.normals, K.TD, K.TE, K.t_lim, float(rel_tol), float(mu),
        float(lam_center), int(max_newton), float(s_cap))
    return y, s, LoadStatus(status), newton, bound, mult, jmult
