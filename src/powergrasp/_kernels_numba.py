"""Compiled (numba) kernels of the hot paths; the same algorithms as :mod:`powergrasp._kernels_numpy`.

Imported only through :func:`powergrasp.backend.kernels` (never by ``powergrasp analyze``): importing
this module imports numba and loads (or, on the first run, compiles and caches on disk) the kernels.

Every function has the signature and the meaning of its namesake in :mod:`powergrasp._kernels_numpy`
(see there for the arguments); the numbers agree to round-off (the tests compare both backends).
The loops run over contacts and over the entries of y; nothing allocates inside the per-contact loop.
One difference of method: the Newton direction is solved by Cholesky here (H is positive definite on the
strictly feasible set, V being convex; a failed Cholesky means a gradient step), by LU in numpy
(``numpy.linalg.solve``, one call); both give the same direction to round-off whenever H is positive definite.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["pack", "particular", "derivatives", "value", "state", "min_margin", "min_eig", "minimize", "solve_from", "controller_step",
           "phase1", "BACKEND"]

BACKEND = "numba"

_ARMIJO = 1e-4
_FM = {"reassoc", "contract"}  # lets LLVM vectorise the sums (round-off-level reordering); inf/nan semantics kept
_V_ROUNDOFF = 4e-15  # relative round-off of an evaluation of V (about 18 ulp; powergrasp.control.V_ROUNDOFF)
_BIG = 1e300
_GEMM_MIN_H = 16  # from this h on, sum_i E_i^T M_i E_i is one BLAS product E^T [M_i E_i] (faster than the loops)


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
def _eval(y, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, want, g, H):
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
        s1 = r - fmax[i]
        s2 = fmin[i] - pn
        s3 = a[i] * r - pn
        if s1 >= 0.0 or s2 >= 0.0 or s3 >= 0.0:
            return np.inf
        i1 = 1.0 / s1
        i2 = 1.0 / s2
        i3 = 1.0 / s3
        q1 = wv[0] * (i1 * i1)
        q2 = wv[1] * (i2 * i2)
        q3 = wv[2] * (i3 * i3)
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
    if want:
        for j in range(h):
            for l in range(j):
                H[j, l] = H[l, j]
    return 0.5 * V


@njit(cache=True)
def _derivatives(y, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn):
    """(V, grad (h,), hess (h, h)); (inf, nan, nan) outside the strictly feasible set."""
    h = E3.shape[2]
    g = np.empty(h)
    H = np.empty((h, h))
    V = _eval(y, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, True, g, H)
    if not np.isfinite(V):
        g[:] = np.nan
        H[:, :] = np.nan
    return V, g, H


@njit(cache=True)
def _value(y, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn):
    """V at y (inf outside the strictly feasible set)."""
    dummy_g = np.empty(0)
    dummy_H = np.empty((0, 0))
    return _eval(y, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, False, dummy_g, dummy_H)


@njit(cache=True)
def _state(y, P0, pn0, E3, NE, fmax, fmin, a):
    n = E3.shape[0]
    h = E3.shape[2]
    P = np.empty((n, 3))
    sig = np.empty((n, 3))
    for i in range(n):
        pn = _contact(i, y, P0, pn0, E3, NE, P[i])
        r = np.sqrt(P[i, 0] * P[i, 0] + P[i, 1] * P[i, 1] + P[i, 2] * P[i, 2])
        sig[i, 0] = r - fmax[i]
        sig[i, 1] = fmin[i] - pn
        sig[i, 2] = a[i] * r - pn
    return P, sig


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


@njit(cache=True)
def _minimize(y0, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, F, tol, max_iter, method, Z, roundoff):
    """Damped Newton (method 0) or metric-gradient (method 1) minimisation of V from a strictly feasible y0.

    Returns ``(Y (k+1, h) iterates, Vs (k+1,), hess_fallback (k,), status, k, g, H, slope)``.
    status: 0 converged (relative gradient <= tol), 1 iteration limit, 2 line search failed,
    3 line search failed at round-off (converged), 4 no descent direction, 5 start infeasible.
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
    V = _eval(y, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, True, g, H)
    Y[0] = y
    Vs[0] = V
    if not np.isfinite(V):
        return Y[:1], Vs[:1], fb[:0], 5, 0, g, H, 0.0
    if h == 0:
        return Y[:1], Vs[:1], fb[:0], 0, 0, g, H, 0.0
    it = 0
    status = 1
    slope = 0.0
    yn = np.empty(h)
    while True:
        gn = np.sqrt(np.dot(g, g))
        if gn * F <= tol * V:
            status = 0
            break
        if it >= max_iter:
            status = 1
            break
        if method == 0:
            d, ok = _chol_solve(H, -g)
            if not ok or not np.dot(g, d) < 0.0:
                sc = F * F / max(V, 1e-300)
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
            status = 4
            break
        for j in range(h):
            yn[j] = y[j] + alpha0 * d[j]
        Vn = _eval(yn, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, True, gn_, Hn_)
        if not Vn <= V + _ARMIJO * alpha0 * slope:
            if -alpha0 * slope <= roundoff * V:
                # V cannot resolve the predicted decrease: take the step if V does not grow and the
                # gradient shrinks (the Newton step is reliable there), else stop: optimal to round-off
                if Vn <= V * (1.0 + _V_ROUNDOFF) and np.dot(gn_, gn_) < np.dot(g, g):
                    y[:] = yn
                    V = Vn
                    g[:] = gn_
                    H[:, :] = Hn_
                    it += 1
                    Y[it] = y
                    Vs[it] = V
                    continue
                status = 3
                break
            found = False
            fr = alpha0
            for _ in range(30):
                fr *= 0.5
                for j in range(h):
                    yn[j] = y[j] + fr * d[j]
                Vk = _eval(yn, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, False, gn_, Hn_)
                if Vk <= V + _ARMIJO * fr * slope:
                    found = True
                    break
            if not found:
                status = 3 if -alpha0 * slope <= roundoff * V else 2
                break
            Vn = _eval(yn, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, True, gn_, Hn_)
        y[:] = yn
        V = Vn
        g[:] = gn_
        H[:, :] = Hn_
        it += 1
        Y[it] = y
        Vs[it] = V
    return Y[: it + 1], Vs[: it + 1], fb[:it], status, it, g, H, slope


@njit(cache=True)
def _controller_step(y, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, F, method, Z, step_scale, max_reductions, v_roundoff):
    """One discrete controller step (Newton law: method 0, gradient law: method 1).

    Returns ``(y_new, V, frac, reason, hess_fallback)``; reason: 0 full or reduced step accepted,
    1 at rest (y kept, nothing to log), 2 the step would leave the feasible set, 3 V would grow,
    4 not moved (V infinite at y, h = 0, or stationary to round-off).
    """
    h = E3.shape[2]
    g = np.empty(h)
    H = np.empty((h, h))
    V = _eval(y, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, True, g, H)
    if not np.isfinite(V) or h == 0:
        return y.copy(), V, 0.0, 4, False
    if np.sqrt(np.dot(g, g)) * F <= 1e-12 * V:
        return y.copy(), V, 0.0, 4, False
    fbk = False
    if method == 0:
        d, ok = _chol_solve(H, -g)
        if not ok or not np.dot(g, d) < 0.0:
            d = -(Z @ g)
            fbk = True
    else:
        d = -(Z @ g)
    step = step_scale * d
    frac = 1.0
    reason = 0
    yn = np.empty(h)
    done = False
    for _ in range(max_reductions + 1):
        for j in range(h):
            yn[j] = y[j] + frac * step[j]
        Vn = _eval(yn, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, False, g[:0], H[:0, :0])
        if Vn <= V * (1.0 + v_roundoff):
            done = True
            break
        if frac == 1.0 and abs(np.dot(g, step)) <= 1e-12 * V:
            frac = 0.0
            reason = 1
            done = True
            break
        if reason == 0:
            reason = 2 if not np.isfinite(Vn) else 3
        frac *= 0.5
    if not done:
        frac = 0.0
    out = np.empty(h)
    for j in range(h):
        out[j] = y[j] + frac * step[j]
    return out, V, frac, reason, fbk


# ------------------------------------------------------------------------------------------ phase 1 (log barrier)
@njit(cache=True, fastmath=_FM)
def _barrier(x, P0, pn0, E3, NE, fmax, fmin, a, Nn, Fs, t, want, g, H):
    """f_t(x) = -t s + phi(x), phi the log barrier of the phase-1 cones; inf outside. Fills g, H when want.

    The y-block of the Hessian of contact i is ``E_i^T M_i E_i`` (M_i 3 x 3) and its (y, s) column
    ``E_i^T m_i``: the formulas of :func:`powergrasp._kernels_numpy._barrier` grouped per contact.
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
def _phase1(P0, pn0, E3, NE, fmax, fmin, a, Nn, Fs, kappa, mu, lam_center, max_newton, s_floor):
    """Barrier phase 1 (see :func:`powergrasp._kernels_numpy.phase1`). Returns ``(y, s, status, newton, bound)``."""
    n = E3.shape[0]
    h = E3.shape[2]
    nu = 5.0 * n
    x = np.zeros(h + 1)
    # start: y = 0, s one unit below the smallest normalised margin at y = 0
    smin = np.inf
    for i in range(n):
        pp = P0[i, 0] ** 2 + P0[i, 1] ** 2 + P0[i, 2] ** 2
        r = np.sqrt(pp)
        m1 = (fmax[i] - r) / Fs[i]
        m2 = (pn0[i] - fmin[i]) / Fs[i]
        m3 = (pn0[i] - a[i] * r) / Fs[i]
        smin = min(smin, m1, m2, m3)
    x[h] = smin - 1.0
    g = np.empty(h + 1)
    H = np.empty((h + 1, h + 1))
    g2 = np.empty(0)
    H2 = np.empty((0, 0))
    # t0: the s-component of grad phi at the start (so the start is nearly centred in s)
    _barrier(x, P0, pn0, E3, NE, fmax, fmin, a, Nn, Fs, 0.0, True, g, H)
    t = max(g[h], 1e-8)
    newton = 0
    bound = np.inf
    xn = np.empty(h + 1)
    while newton < max_newton:
        f = _barrier(x, P0, pn0, E3, NE, fmax, fmin, a, Nn, Fs, t, True, g, H)
        dx, ok = _chol_solve(H, -g)
        if not ok:
            return x[:h].copy(), x[h], 3, newton, bound
        lam2 = -np.dot(g, dx)
        lam = np.sqrt(max(lam2, 0.0))
        if lam <= lam_center:
            bound = (nu + (lam + np.sqrt(nu)) * lam / (1.0 - lam)) / t
            s = x[h]
            if s > 0.0 and bound <= kappa * s:
                return x[:h].copy(), s, 0, newton, bound
            if s + bound <= s_floor:
                return x[:h].copy(), s, 1, newton, bound
            t *= mu
            continue
        # Newton step, halved until it stays inside the domain and passes the Armijo test
        step = 1.0
        accepted = False
        for _ in range(40):
            for j in range(h + 1):
                xn[j] = x[j] + step * dx[j]
            fn = _barrier(xn, P0, pn0, E3, NE, fmax, fmin, a, Nn, Fs, t, False, g2, H2)
            if fn <= f + 0.01 * step * np.dot(g, dx):
                accepted = True
                break
            step *= 0.5
        newton += 1
        if not accepted:
            return x[:h].copy(), x[h], 3, newton, bound
        x[:] = xn
    return x[:h].copy(), x[h], 2, newton, bound


# ------------------------------------------------------------------------------------------ Python entry points
def pack(E3, NE, fmax, fmin, alpha, wv, normals):
    """The per-grasp arrays, in the order the kernels take them (contiguous float64)."""
    c = np.ascontiguousarray
    return (c(E3, dtype=float), c(NE, dtype=float), c(fmax, dtype=float), c(fmin, dtype=float),
            c(alpha, dtype=float), c(wv, dtype=float), c(normals, dtype=float))


def derivatives(y, P0, pn0, K):
    return _derivatives(y, P0, pn0, *K)


def value(y, P0, pn0, K):
    return _value(y, P0, pn0, *K)


def state(y, P0, pn0, K):
    return _state(y, P0, pn0, *K[:5])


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


def min_margin(sig, Fs):
    return float(_min_margin(sig, Fs))


def min_eig(H):
    H = np.ascontiguousarray(H, dtype=float)
    if H.shape[0] <= 8:
        return float(_jacobi_min_eig(H))
    return float(_tridiag_min_eig(H))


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


def minimize(y0, P0, pn0, K, F, tol, max_iter, method, Z, roundoff):
    return _minimize(y0, P0, pn0, *K, F, tol, max_iter, method, Z, roundoff)


@njit(cache=True)
def _solve_from(y0, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, Fs, F, tol, max_iter, method, Z, roundoff):
    P, sig = _state(y0, P0, pn0, E3, NE, fmax, fmin, a)
    m0 = _min_margin(sig, Fs)
    h = E3.shape[2]
    if not m0 > 0.0:
        e = np.empty((0, h))
        return (m0, e, np.empty(0), np.zeros(0, dtype=np.bool_), 5, 0, np.empty(h), np.empty((h, h)), 0.0,
                P, sig, np.nan)
    Y, Vs, fb, status, it, g, H, slope = _minimize(y0, P0, pn0, E3, NE, fmax, fmin, a, wv, Nn, F, tol, max_iter,
                                                   method, Z, roundoff)
    Pf, sigf = _state(Y[Y.shape[0] - 1], P0, pn0, E3, NE, fmax, fmin, a)
    me = _jacobi_min_eig(H) if h <= 8 else _tridiag_min_eig(H)
    return m0, Y, Vs, fb, status, it, g, H, slope, Pf, sigf, me


def solve_from(y0, P0, pn0, K, Fs, F, tol, max_iter, method, Z, roundoff):
    return _solve_from(y0, P0, pn0, *K, Fs, F, tol, max_iter, method, Z, roundoff)


def controller_step(y, P0, pn0, K, F, method, Z, step_scale, max_reductions, v_roundoff):
    return _controller_step(y, P0, pn0, *K, F, method, Z, step_scale, max_reductions, v_roundoff)


def phase1(P0, pn0, K, Fs, kappa, mu, lam_center, max_newton, s_floor):
    E3, NE, fmax, fmin, a, _, Nn = K
    return _phase1(P0, pn0, E3, NE, fmax, fmin, a, Nn, Fs, kappa, mu, lam_center, max_newton, s_floor)
