"""Pure-numpy kernels of the hot paths (the fallback of :mod:`powergrasp._kernels_numba`, same numbers).

Every kernel is vectorised over the contacts. Shapes: n contacts, h = dim y.
``K`` is the tuple :func:`pack` returns (built once per grasp by :class:`powergrasp.cost.ForceCost`);
``P0`` (n, 3) and ``pn0`` (n,) are the particular solution ``-G_K^R w`` and its normal components
(see :func:`particular`). Units: forces [force], V [1/force^2].

* :func:`derivatives`, :func:`value`: V (eq. 20), its gradient and Hessian (eqs. 25-28).
* :func:`minimize`: damped Newton (or metric-gradient) descent with an Armijo line search that never
  leaves the strictly feasible set; stops on the relative gradient ``||g|| F / V <= tol``, or at
  round-off. When the full step fails the Armijo test while the first-order decrease it predicts,
  ``-alpha0 g.d`` (the squared Newton decrement for Newton steps), is below ``roundoff * V`` (a
  decrease V cannot resolve, so backtracking would only creep on round-off noise), the step is taken
  if V does not grow beyond its round-off (``_V_ROUNDOFF``) and ``||g||`` shrinks; otherwise the run
  stops, converged to round-off.
* :func:`controller_step`: one discrete step of the controller of Section 5 (eqs. 31, 34).
* :func:`phase1`: log-barrier phase 1 on (y, s): maximise the smallest normalised margin s.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["pack", "particular", "derivatives", "value", "values", "state", "min_margin", "min_eig", "minimize", "solve_from",
           "controller_step",
           "phase1", "BACKEND"]

BACKEND = "numpy"

_ARMIJO = 1e-4
_V_ROUNDOFF = 4e-15  # relative round-off of an evaluation of V (about 18 ulp; powergrasp.control.V_ROUNDOFF)
_BACKTRACK = 0.5 ** np.arange(1, 31)  # step fractions tried after a rejected full step


def pack(E3, NE, fmax, fmin, alpha, wv, normals):
    """Per-grasp arrays: ``(E3 (n,3,h), NE (n,h), f_max, f_min, alpha (n,), w (3,), normals (n,3), E (3n,h), EtE, NENE)``."""
    c = np.ascontiguousarray
    E3, NE = c(E3, dtype=float), c(NE, dtype=float)
    n, _, h = E3.shape
    EtE = np.einsum("nih,nik->nhk", E3, E3).reshape(n, h * h)  # E_i^T E_i
    NENE = np.einsum("nh,nk->nhk", NE, NE).reshape(n, h * h)  # NE_i NE_i^T
    return (E3, NE, c(fmax, dtype=float), c(fmin, dtype=float), c(alpha, dtype=float), c(wv, dtype=float),
            c(normals, dtype=float), E3.reshape(3 * n, h), EtE, NENE)


def particular(w, G3, normals):
    """``(P0, pn0)``: ``-G_K^R w`` as (n, 3) contact forces and their normal parts (n,). ``G3`` is G_K^R as (n, 3, 6)."""
    n = G3.shape[0]
    P0 = -(G3.reshape(3 * n, 6) @ w).reshape(n, 3)
    return P0, np.einsum("ni,ni->n", P0, normals)


def _sig(y, P0, pn0, K):
    """``(P, r, pn, sigma)`` at y: contact forces (n, 3), their norms and normal parts (n,), sigma (3, n)."""
    E3, NE, fmax, fmin, a = K[:5]
    E = K[7]
    n = E3.shape[0]
    P = P0 + (E @ y).reshape(n, 3)
    r = np.sqrt(np.einsum("ni,ni->n", P, P))
    pn = pn0 + NE @ y
    sig = np.empty((3, n))
    np.subtract(r, fmax, out=sig[0])
    np.subtract(fmin, pn, out=sig[1])
    np.multiply(a, r, out=sig[2])
    sig[2] -= pn
    return P, r, pn, sig


def value(y, P0, pn0, K):
    """V(y) [1/force^2]; inf unless every sigma < 0."""
    wv = K[5]
    sig = _sig(y, P0, pn0, K)[3]
    if sig.size and sig.max() >= 0:
        return float("inf")
    q = 1.0 / sig
    q *= q
    return 0.5 * float(wv @ q.sum(axis=1))


def values(Y, P0, pn0, K) -> np.ndarray:
    """V at several points: Y (k, h) -> (k,) (inf where infeasible)."""
    E3, NE, fmax, fmin, a, wv, _, E = K[:8]
    n = E3.shape[0]
    k = Y.shape[0]
    P = P0[None] + (Y @ E.T).reshape(k, n, 3)
    r = np.sqrt(np.einsum("kni,kni->kn", P, P))
    pn = pn0[None] + Y @ NE.T
    s1 = r - fmax
    s2 = fmin - pn
    s3 = a * r - pn
    with np.errstate(divide="ignore"):
        V = 0.5 * (wv[0] * np.sum(1.0 / (s1 * s1), axis=1) + wv[1] * np.sum(1.0 / (s2 * s2), axis=1)
                   + wv[2] * np.sum(1.0 / (s3 * s3), axis=1))
    bad = (s1.max(axis=1, initial=-1.0) >= 0) | (s2.max(axis=1, initial=-1.0) >= 0) | (s3.max(axis=1, initial=-1.0) >= 0)
    V[bad] = np.inf
    return V


def derivatives(y, P0, pn0, K):
    """``(V, grad (h,), hess (h, h))`` (eqs. 25-28); ``(inf, nan, nan)`` outside the strictly feasible set.

    With u_i = p_i/|p_i| and q_i = alpha_i u_i - n_i the gradient is ``sum_i E_i^T (k_r u_i - (c2 + c3) n_i)``
    and the Hessian ``sum_i (k_r/r) E_i^T E_i + (d1 - k_r/r) gr gr^T + d2 NE NE^T + d3 s3 s3^T`` with the rows
    ``gr = u^T E_i``, ``NE = n^T E_i``, ``s3 = q^T E_i`` (c = dV/dsigma, d = d2V/dsigma2, k_r = c1 + alpha c3),
    stacked so that the three rank-one sums are one matrix product.
    """
    E3, NE, fmax, fmin, a, wv, _, E, EtE, NENE = K
    n, _, h = E3.shape
    P, r, pn, sig = _sig(y, P0, pn0, K)
    if n and sig.max() >= 0:
        return float("inf"), np.full(h, np.nan), np.full((h, h), np.nan)
    inv = 1.0 / sig
    q = inv * inv
    wq = wv[:, None] * q
    V = 0.5 * float(wq.sum())
    c = -wq * inv  # dV/dsigma = -w / sigma^3, (3, n)
    d = 3.0 * wq * q  # d2V/dsigma2 = 3 w / sigma^4
    gr = np.einsum("ni,nih->nh", P / r[:, None], E3)  # d||p_i||/dy, (n, h)
    kr = c[0] + a * c[2]  # coefficient of d||p_i||/dy in dV/dy
    grad = kr @ gr - (c[1] + c[2]) @ NE
    kor = kr / r
    S = np.empty((3 * n, h))
    S[:n] = gr
    S[n:2 * n] = NE
    np.multiply(a[:, None], gr, out=S[2 * n:])
    S[2 * n:] -= NE
    D = np.concatenate([d[0] - kor, d[1], d[2]])
    H = (S.T * D) @ S
    H += (kor @ EtE).reshape(h, h)
    return V, grad, H


def state(y, P0, pn0, K):
    """``(P (n, 3), sigma (n, 3))``: contact forces at y and their constraint values (columns max_force, min_normal, friction)."""
    _, r, pn, sig = _sig(y, P0, pn0, K)
    n = K[0].shape[0]
    P = P0 + (K[7] @ y).reshape(n, 3)
    return P, np.ascontiguousarray(sig.T)


def min_margin(sig, Fs):
    """Smallest normalised margin ``min_ij -sigma_ij / F_i`` (inf for n = 0; nan propagates as not > 0)."""
    return float(np.min(-sig / Fs[:, None])) if sig.size else float("inf")


def min_eig(H):
    """Smallest eigenvalue of the symmetric H (inf for h = 0, nan if H is not finite)."""
    if H.size == 0:
        return float("inf")
    if not np.all(np.isfinite(H)):
        return float("nan")
    return float(np.linalg.eigvalsh(0.5 * (H + H.T))[0])


def _newton_dir(H, g):
    try:
        return -np.linalg.solve(H, g), True
    except np.linalg.LinAlgError:
        return np.zeros_like(g), False


def minimize(y0, P0, pn0, K, F, tol, max_iter, method, Z, roundoff):
    """Minimise V from the strictly feasible y0: method 0 Newton (eq. 34), 1 gradient in the metric Z (eq. 31).

    Returns ``(Y (k+1, h) iterates, Vs (k+1,), hess_fallback (k,) bool, status, k, g, H, slope)``.
    status: 0 converged (relative gradient <= tol), 1 iteration limit, 2 line search failed,
    3 line search failed at round-off (converged: ``-alpha0 g.d <= roundoff V``), 4 no descent
    direction, 5 start not strictly feasible.
    """
    h = K[0].shape[2]
    y = np.array(y0, dtype=float)
    V, g, H = derivatives(y, P0, pn0, K)
    Y = [y.copy()]
    Vs = [V]
    fb: list[bool] = []
    if not np.isfinite(V):
        return np.array(Y), np.array(Vs), np.zeros(0, bool), 5, 0, g, H, 0.0
    if h == 0:
        return np.array(Y), np.array(Vs), np.zeros(0, bool), 0, 0, g, H, 0.0
    it = 0
    slope = 0.0
    while True:
        gn = float(np.sqrt(g @ g))
        if gn * F <= tol * V:
            status = 0
            break
        if it >= max_iter:
            status = 1
            break
        if method == 0:
            d, ok = _newton_dir(H, g)
            flag = False
            if not ok or not float(g @ d) < 0:  # H singular or not positive definite
                d = -g * (F * F / max(V, 1e-300))
                flag = True
            alpha0 = 1.0
        else:
            flag = False
            d = -(Z @ g)
            curv = float(d @ H @ d)
            alpha0 = float(-(g @ d) / curv) if curv > 0 else 1.0
        slope = float(g @ d)
        if not slope < 0:
            status = 4
            break
        y_new = y + alpha0 * d
        V_new, g_new, H_new = derivatives(y_new, P0, pn0, K)  # reused when the full step is accepted
        if not V_new <= V + _ARMIJO * alpha0 * slope:
            if -alpha0 * slope <= roundoff * V:
                # V cannot resolve the predicted decrease: take the step if V does not grow and the
                # gradient shrinks (the Newton step is reliable there), else stop: optimal to round-off
                if V_new <= V * (1.0 + _V_ROUNDOFF) and float(g_new @ g_new) < float(g @ g):
                    fb.append(flag)
                    y, V, g, H = y_new, V_new, g_new, H_new
                    it += 1
                    Y.append(y.copy())
                    Vs.append(V)
                    continue
                status = 3
                break
            fr = alpha0 * _BACKTRACK
            Vk = values(y[None] + fr[:, None] * d[None], P0, pn0, K)
            ok = np.nonzero(Vk <= V + _ARMIJO * fr * slope)[0]
            if ok.size == 0:
                status = 3 if -alpha0 * slope <= roundoff * V else 2
                break
            y_new = y + float(fr[int(ok[0])]) * d
            V_new, g_new, H_new = derivatives(y_new, P0, pn0, K)
        fb.append(flag)
        y, V, g, H = y_new, V_new, g_new, H_new
        it += 1
        Y.append(y.copy())
        Vs.append(V)
    return np.array(Y), np.array(Vs), np.array(fb, dtype=bool), status, it, g, H, slope


def solve_from(y0, P0, pn0, K, Fs, F, tol, max_iter, method, Z, roundoff):
    """Check y0, minimise from it and evaluate the result, in one call.

    Returns ``(m0, Y, Vs, hess_fallback, status, k, g, H, slope, P, sigma, min_eig)``: m0 the smallest
    normalised margin of y0 (when not > 0, status 5 and nothing was minimised: P, sigma are those of y0),
    then :func:`minimize`'s outputs, the contact forces P (n, 3) and sigma (n, 3) at the last iterate and
    the smallest eigenvalue of its Hessian.
    """
    P, sig = state(y0, P0, pn0, K)
    m0 = min_margin(sig, Fs)
    h = K[0].shape[2]
    if not m0 > 0:
        return (m0, np.empty((0, h)), np.empty(0), np.zeros(0, bool), 5, 0, np.empty(h), np.empty((h, h)), 0.0,
                P, sig, float("nan"))
    Y, Vs, fb, status, it, g, H, slope = minimize(y0, P0, pn0, K, F, tol, max_iter, method, Z, roundoff)
    Pf, sigf = state(Y[-1], P0, pn0, K)
    return m0, Y, Vs, fb, status, it, g, H, slope, Pf, sigf, min_eig(H)


def controller_step(y, P0, pn0, K, F, method, Z, step_scale, max_reductions, v_roundoff):
    """One discrete controller step from y: method 0 Newton law (eq. 34), 1 gradient law (eq. 31).

    The step ``step_scale * d`` (``step_scale = dt zeta``, d the Newton direction ``-H^-1 g`` or
    ``-Z g``; ``-Z g`` also when H is not positive definite) is halved while V would grow beyond
    ``V (1 + v_roundoff)`` or leave the feasible set, at most ``max_reductions`` times (then y is kept).

    Returns ``(y_new, V, frac, reason, hess_fallback)``; reason: 0 step (or reduced step) accepted,
    1 at rest (the predicted decrease is below what V resolves: y kept), 2 the step would leave the
    feasible set, 3 V would grow, 4 not moved (V infinite at y, h = 0, or stationary to round-off).
    """
    h = K[0].shape[2]
    V, g, H = derivatives(y, P0, pn0, K)
    if not math.isfinite(V) or h == 0 or math.sqrt(float(g @ g)) * F <= 1e-12 * V:
        return np.array(y, dtype=float), V, 0.0, 4, False
    fbk = False
    if method == 0:
        d, ok = _newton_dir(H, g)
        if not ok or not float(g @ d) < 0:
            d = -(Z @ g)
            fbk = True
    else:
        d = -(Z @ g)
    step = step_scale * d
    frac = 1.0
    reason = 0
    bound = V * (1.0 + v_roundoff)
    for _ in range(max_reductions + 1):
        Vn = value(y + frac * step if frac != 1.0 else y + step, P0, pn0, K)
        if Vn <= bound:  # V does not grow (beyond the round-off of its evaluation)
            break
        if frac == 1.0 and abs(float(g @ step)) <= 1e-12 * V:
            frac, reason = 0.0, 1  # the predicted decrease is below what V resolves: at rest
            break
        if reason == 0:
            reason = 2 if not math.isfinite(Vn) else 3
        frac *= 0.5
    else:
        frac = 0.0
    return (y + step if frac == 1.0 else y + frac * step), V, frac, reason, fbk


# ------------------------------------------------------------------------------------------ phase 1 (log barrier)
def _barrier(x, P0, pn0, K, Fs, t, want):
    """``f_t(x) = -t s + phi(x)`` with phi the log barrier of the phase-1 cones of every contact.

    x = (y, s). Per contact i, with p = P0_i + E_i y and pn = n_i^T p:
    max-force cone ``-log((f_max - s F)^2 - |p|^2)``, friction cone ``-log((pn - s F)^2 - alpha^2 |p|^2)``,
    minimum normal force ``-log(pn - f_min - s F)`` (barrier parameter nu = 5 n). For a cone with
    affine ``u(x)`` (gradient c_u) and ``v(x)`` (Jacobian J): ``grad = -(2/D) r``, ``hess = (4/D^2) r r^T
    + (2/D)(J^T J - c_u c_u^T)`` with ``D = u^2 - |v|^2``, ``r = u c_u - J^T v``.
    """
    E3, NE, fmax, fmin, a, wv, _, E, EtE, NENE = K
    n, _, h = E3.shape
    y, s = x[:h], x[h]
    P = P0 + (E @ y).reshape(n, 3)
    pp = (P * P).sum(axis=1)
    pn = pn0 + NE @ y
    u1 = fmax - s * Fs
    D1 = u1 * u1 - pp
    u3 = pn - s * Fs
    a2 = a * a
    D3 = u3 * u3 - a2 * pp
    l2 = pn - fmin - s * Fs
    if n and (u1.min() <= 0 or D1.min() <= 0 or u3.min() <= 0 or D3.min() <= 0 or l2.min() <= 0):
        return float("inf"), None, None
    f = -t * s - float(np.log(D1).sum() + np.log(D3).sum() + np.log(l2).sum())
    if not want:
        return f, None, None
    Ep = np.einsum("nkh,nk->nh", E3, P)  # E_i^T p_i
    R1 = np.empty((n, h + 1))
    R1[:, :h] = -Ep
    R1[:, h] = -u1 * Fs
    C3 = np.empty((n, h + 1))
    C3[:, :h] = u3[:, None] * NE - a2[:, None] * Ep
    C3[:, h] = -u3 * Fs
    Cl = np.empty((n, h + 1))
    Cl[:, :h] = NE
    Cl[:, h] = -Fs
    k1, k3, il = 2.0 / D1, 2.0 / D3, 1.0 / l2
    g = -(k1 @ R1) - (k3 @ C3) - (il @ Cl)
    g[h] -= t
    H = (R1.T * (k1 * k1)) @ R1 + (C3.T * (k3 * k3)) @ C3 + (Cl.T * (il * il - k3)) @ Cl
    H[:h, :h] += ((k1 + k3 * a2) @ EtE).reshape(h, h)
    H[h, h] -= float(k1 @ (Fs * Fs))
    return f, g, H


def phase1(P0, pn0, K, Fs, kappa, mu, lam_center, max_newton, s_floor):
    """Barrier phase 1: a y with the smallest normalised margin ``s = min_ij -sigma_ij / F_i`` > 0.

    Maximises s over x = (y, s) by the barrier method: minimise ``-t s + phi(x)`` by Newton steps
    (halved until they stay inside the domain and pass an Armijo test), multiplying t by ``mu`` each time
    the point is centred (``lambda <= lam_center``). Starts at y = 0, s = (smallest margin at y = 0) - 1,
    t = ds phi there. At a centred point, ``s* - s <= bound = (nu + (lambda + sqrt(nu)) lambda / (1 -
    lambda)) / t`` (Nesterov, Introductory Lectures, Thm 4.2.7; nu = 5n).

    Returns ``(y, s, status, newton_steps, bound)``; status 0: s > 0 and ``bound <= kappa s`` (so
    ``s >= s*/(1 + kappa)``); 1: ``s + bound <= s_floor`` (no margin above s_floor exists); 2: step
    limit; 3: numerical failure (Hessian not positive definite, or no decrease).
    """
    E3, NE, fmax, fmin, a = K[:5]
    n, _, h = E3.shape
    nu = 5.0 * n
    x = np.zeros(h + 1)
    r0 = np.sqrt((P0 * P0).sum(axis=1))
    m0 = np.concatenate([(fmax - r0) / Fs, (pn0 - fmin) / Fs, (pn0 - a * r0) / Fs])
    x[h] = float(m0.min(initial=np.inf)) - 1.0
    _, g, _ = _barrier(x, P0, pn0, K, Fs, 0.0, True)
    t = max(float(g[h]), 1e-8)
    newton = 0
    bound = float("inf")
    while newton < max_newton:
        f, g, H = _barrier(x, P0, pn0, K, Fs, t, True)
        try:
            dx = np.linalg.solve(H, -g)
        except np.linalg.LinAlgError:
            return x[:h].copy(), float(x[h]), 3, newton, bound
        lam2 = -float(g @ dx)
        if not lam2 >= 0:  # H not positive definite (round-off)
            return x[:h].copy(), float(x[h]), 3, newton, bound
        lam = float(np.sqrt(lam2))
        if lam <= lam_center:
            bound = (nu + (lam + np.sqrt(nu)) * lam / (1.0 - lam)) / t
            s = float(x[h])
            if s > 0.0 and bound <= kappa * s:
                return x[:h].copy(), s, 0, newton, bound
            if s + bound <= s_floor:
                return x[:h].copy(), s, 1, newton, bound
            t *= mu
            continue
        step = 1.0
        slope = float(g @ dx)
        for _ in range(40):
            xn = x + step * dx
            fn = _barrier(xn, P0, pn0, K, Fs, t, False)[0]
            if fn <= f + 0.01 * step * slope:
                break
            step *= 0.5
        else:
            return x[:h].copy(), float(x[h]), 3, newton + 1, bound
        newton += 1
        x = xn
    return x[:h].copy(), float(x[h]), 2, newton, bound
