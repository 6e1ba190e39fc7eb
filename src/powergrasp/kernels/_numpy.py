"""Pure-numpy kernels of the hot paths (the contract: :mod:`powergrasp.kernels`; same numbers as the compiled backend).

Every kernel is vectorised over the contacts; the arguments and outputs are those of
:class:`powergrasp.kernels.Kernels`.

* :func:`derivatives`, :func:`value`, :func:`values`: V (eq. 20), its gradient and Hessian (eqs. 25-28).
* :func:`minimize`: damped Newton (or metric-gradient) descent with an Armijo line search that never
  leaves the strictly feasible set; stops on the relative gradient ``||g|| F / V <= tol``, or at
  round-off. When the full step fails the Armijo test while the first-order decrease it predicts,
  ``-alpha0 g.d`` (the squared Newton decrement for Newton steps), is below ``roundoff * V`` (a
  decrease V cannot resolve, so backtracking would only creep on round-off noise), the step is taken
  if V does not grow beyond its round-off (``V_ROUNDOFF``) and ``||g||`` shrinks; otherwise the run
  stops, converged to round-off.
* :func:`controller_step`: one discrete step of the controller of Section 5 (eqs. 31, 34).
* :func:`phase1`: log-barrier phase 1 on (y, s): maximise the smallest normalised margin s.

The sigma rule is :func:`_constraints` (the joints': :func:`_joint_sigma`), the V rule :func:`_V_rows` (the
joints': :func:`_V_joints`); everything else reads them. Every joint term is skipped when no joint is limited.
"""

from __future__ import annotations

import math

import numpy as np

from . import (ARMIJO, BACKTRACK_HALVINGS, PHASE1_ARMIJO, PHASE1_EARLY_LAM, PHASE1_EARLY_T, PHASE1_HALVINGS,
               PHASE1_NU, PHASE1_NU_JOINT, PHASE1_S_OFFSET, PHASE1_T_MIN, PREDICT_HALVINGS, STATIONARY, V_ROUNDOFF,
               V_TINY, LoadStatus, Method, Packed, Phase1Status, Status, StepReason, pack_arrays)

__all__ = ["BACKEND", "pack", "particular", "value", "values", "derivatives", "state", "forces_state", "joint_state",
           "min_margin", "min_eig", "minimize", "solve_data", "solve_from", "controller_step", "phase1", "max_load",
           "reduced_analysis"]
# __all__ = KERNELS + BACKEND (a literal: mypy reads it)

BACKEND = "numpy"

_BACKTRACK = 0.5 ** np.arange(1, BACKTRACK_HALVINGS + 1)  # step fractions tried after a rejected full step


def pack(E3, NE, f_max, f_min, alpha, weights, normals, TD=None, t_lim=None) -> Packed:
    """The per-grasp record, with ``EtE`` (read by the Hessians of :func:`derivatives` and :func:`phase1`)."""
    return pack_arrays(E3, NE, f_max, f_min, alpha, weights, normals, TD, t_lim, gram=True)


def particular(w, G3, normals):
    """``(P0, pn0)``: ``-G_K^R w`` as (n, b) contact blocks and their normal parts (n,). ``G3`` is G_K^R as (n, b, 6)."""
    n, b = G3.shape[0], G3.shape[1]
    P0 = -(G3.reshape(b * n, 6) @ w).reshape(n, b)
    return P0, np.einsum("ni,ni->n", P0[:, :3] if b != 3 else P0, normals)


def _E(K: Packed) -> np.ndarray:
    """E as (b n, h) (a view of ``K.E3``)."""
    n, b, h = K.E3.shape
    return K.E3.reshape(b * n, h)


def _norms(P) -> tuple[np.ndarray, np.ndarray]:
    """``(r, rf)`` of contact blocks P (..., n, b): the force norms |p_i| and the friction norms (b = 4: the block's
    norm ``sqrt(|p_i|^2 + z_i^2)``, z the scaled torsional moment; b = 3: r itself)."""
    if P.shape[-1] == 3:
        r = np.sqrt(np.einsum("...i,...i->...", P, P))
        return r, r
    F = P[..., :3]
    return np.sqrt(np.einsum("...i,...i->...", F, F)), np.sqrt(np.einsum("...i,...i->...", P, P))


def _constraints(r, pn, K: Packed, rf) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sigma rule: (max_force, min_normal, friction) values from the force norms r, the friction norms rf
    (:func:`_norms`) and normal parts pn (..., n) (friction ``-inf`` for the contacts without one, ``K.free``: their
    V terms and derivatives are exact zeros)."""
    fric = K.alpha * rf - pn
    if K.free.size:
        fric[..., K.free] = -np.inf
    return r - K.f_max, K.f_min - pn, fric


def _V_rows(sig, wv) -> np.ndarray | float:
    """The V rule: ``sum_ij w_j / (2 sigma_ij^2)`` of sigma (..., 3, n) (rows: the constraints); no feasibility test."""
    q = 1.0 / sig
    q *= q
    return 0.5 * (q.sum(axis=-1) @ wv[:3])


def _joint_sigma(T, K: Packed) -> np.ndarray:
    """The joints' sigma rule: (..., 2, l) from the scaled torques T = TD t (..., l): ``T - t_lim``, ``-T - t_lim``."""
    return np.stack([T - K.t_lim, -T - K.t_lim], axis=-2)


def _V_joints(sig_t, wv) -> np.ndarray | float:
    """The joints' V terms ``w_torque sum_k 1/(2 sigma_k^2)`` of sigma (..., 2, l); no feasibility test."""
    q = 1.0 / sig_t
    q *= q
    return 0.5 * wv[3] * q.sum(axis=(-2, -1))


def _T_of_y(y, P0, K: Packed):
    """The scaled joint torques at the point(s) y (h,) or (k, h): ``TD t_hat + TE y`` -> (l,) or (k, l)."""
    return K.TD @ P0.ravel() + y @ K.TE.T


def _V_many(sig, wv, sig_t=None) -> np.ndarray:
    """:func:`_V_rows` of sigma (k, 3, n) (plus :func:`_V_joints` of the joints' (k, 2, l)), inf where some sigma >= 0."""
    k = sig.shape[0]
    bad = (sig >= 0).reshape(k, -1).any(axis=1)
    with np.errstate(divide="ignore"):
        V = np.asarray(_V_rows(sig, wv), dtype=float).reshape(k)
        if sig_t is not None and sig_t.shape[-1]:
            V += _V_joints(sig_t, wv)
            bad |= (sig_t >= 0).reshape(k, -1).any(axis=1)
    V[bad] = np.inf
    return V


def _sig(y, P0, pn0, K: Packed):
    """``(P, r, pn, sigma, rf)`` at y: contact blocks (n, b), their force norms and normal parts (n,), sigma (3, n) and
    the friction norms (n,) (:func:`_norms`)."""
    n, b, _ = K.E3.shape
    P = P0 + (_E(K) @ y).reshape(n, b)
    r, rf = _norms(P)
    pn = pn0 + K.NE @ y
    sig = np.empty((3, n))
    sig[0], sig[1], sig[2] = _constraints(r, pn, K, rf)
    return P, r, pn, sig, rf


def value(y, P0, pn0, K: Packed) -> float:
    """V(y) [1/force^2]; inf unless every sigma < 0."""
    sig = _sig(y, P0, pn0, K)[3]
    if sig.size and sig.max() >= 0:
        return float("inf")
    if not K.t_lim.size:
        return float(_V_rows(sig, K.weights))
    sig_t = _joint_sigma(_T_of_y(y, P0, K), K)
    if sig_t.max() >= 0:
        return float("inf")
    return float(_V_rows(sig, K.weights)) + float(_V_joints(sig_t, K.weights))


def values(Y, P0, pn0, K: Packed) -> np.ndarray:
    """V at several points: Y (k, h) -> (k,) (inf where infeasible)."""
    n, b, _ = K.E3.shape
    k = Y.shape[0]
    P = P0[None] + (Y @ _E(K).T).reshape(k, n, b)
    r, rf = _norms(P)
    pn = pn0[None] + Y @ K.NE.T
    sig_t = _joint_sigma(_T_of_y(Y, P0, K), K) if K.t_lim.size else None
    return _V_many(np.stack(_constraints(r, pn, K, rf), axis=1), K.weights, sig_t)


def forces_state(P, K: Packed) -> tuple[np.ndarray, np.ndarray]:
    """``(sigma (k, n, 3), V (k,))`` of k sets of contact blocks P (k, n, b)."""
    P = np.asarray(P, dtype=float)
    r, rf = _norms(P)
    pn = np.einsum("kni,ni->kn", P[..., :3], K.normals)
    sig = np.stack(_constraints(r, pn, K, rf), axis=1)  # (k, 3, n)
    sig_t = _joint_sigma(P.reshape(P.shape[0], -1) @ K.TD.T, K) if K.t_lim.size else None
    return np.ascontiguousarray(sig.transpose(0, 2, 1)), _V_many(sig, K.weights, sig_t)


def joint_state(P, K: Packed) -> np.ndarray:
    """``sigma (k, l, 2)`` of the torque-limited joints under k sets of contact blocks P (k, n, b)."""
    P = np.asarray(P, dtype=float)
    T = P.reshape(P.shape[0], -1) @ K.TD.T
    return np.ascontiguousarray(_joint_sigma(T, K).transpose(0, 2, 1))


def derivatives(y, P0, pn0, K: Packed):
    """``(V, grad (h,), hess (h, h))`` (eqs. 25-28); ``(inf, nan, nan)`` outside the strictly feasible set.

    With u_i = p_i/|p_i| and q_i = alpha_i u_i - n_i the gradient is ``sum_i E_i^T (k_r u_i - (c2 + c3) n_i)``
    and the Hessian ``sum_i (k_r/r) E_i^T E_i + (d1 - k_r/r) gr gr^T + d2 NE NE^T + d3 s3 s3^T`` with the rows
    ``gr = u^T E_i``, ``NE = n^T E_i``, ``s3 = q^T E_i`` (c = dV/dsigma, d = d2V/dsigma2, k_r = c1 + alpha c3),
    stacked so that the three rank-one sums are one matrix product.
    """
    E3, NE, a, wv = K.E3, K.NE, K.alpha, K.weights
    n, b, h = E3.shape
    P, r, pn, sig, rf = _sig(y, P0, pn0, K)
    if n and sig.max() >= 0:
        return float("inf"), np.full(h, np.nan), np.full((h, h), np.nan)
    inv = 1.0 / sig
    q = inv * inv
    wq = wv[:3, None] * q
    V = 0.5 * float(wq.sum())
    c = -wq * inv  # dV/dsigma = -w / sigma^3, (3, n)
    d = 3.0 * wq * q  # d2V/dsigma2 = 3 w / sigma^4
    if b == 3:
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
        H += (kor @ K.EtE).reshape(h, h)
    else:  # soft contacts: friction on the block's norm rf, max force on the force's r
        gr = np.einsum("ni,nih->nh", P[:, :3] / r[:, None], E3[:, :3])  # d||p_i||/dy
        gf = np.einsum("ni,nih->nh", P / rf[:, None], E3)  # d rf_i/dy
        kf = a * c[2]
        grad = c[0] @ gr + kf @ gf - (c[1] + c[2]) @ NE
        k1, k3 = c[0] / r, kf / rf  # (I - u u^T) / r terms of the two norms
        S = np.empty((4 * n, h))
        S[:n] = gr
        S[n:2 * n] = NE
        np.multiply(a[:, None], gf, out=S[2 * n:3 * n])
        S[2 * n:3 * n] -= NE
        S[3 * n:] = gf
        D = np.concatenate([d[0] - k1, d[1], d[2], -k3])
        H = (S.T * D) @ S
        H += ((k1 + k3) @ K.EtE).reshape(h, h)
        Z = E3[:, 3]  # the torsion rows
        H += (Z.T * k3) @ Z
    if K.t_lim.size:  # the joints: sigma^+- = +-T - t_lim, dT/dy = TE
        sig_t = _joint_sigma(_T_of_y(y, P0, K), K)
        if sig_t.max() >= 0:
            return float("inf"), np.full(h, np.nan), np.full((h, h), np.nan)
        it = 1.0 / sig_t
        qt = it * it
        wqt = wv[3] * qt
        V += 0.5 * float(wqt.sum())
        ct = -wqt * it  # dV/dsigma, (2, l)
        grad = grad + (ct[0] - ct[1]) @ K.TE
        H += (K.TE.T * (3.0 * (wqt * qt).sum(axis=0))) @ K.TE
    return V, grad, H


def state(y, P0, pn0, K: Packed) -> tuple[np.ndarray, np.ndarray]:
    """``(P (n, b), sigma (n, 3))``: contact blocks at y and their constraint values (columns max_force, min_normal, friction)."""
    P, _, _, sig, _ = _sig(y, P0, pn0, K)
    return P, np.ascontiguousarray(sig.T)


def min_margin(sig, Fs, sig_t=None, t_lim=None):
    """Smallest normalised margin ``min_ij -sigma_ij / F_i`` (inf for n = 0; nan propagates as not > 0); with the
    joints' sigma (l, 2) and their scaled limits t_lim (l,), also ``min_k -sigma_k / t_lim,k``."""
    m = float(np.min(-sig / Fs[:, None])) if sig.size else float("inf")
    if sig_t is not None and np.size(sig_t):
        mt = float(np.min(-sig_t / t_lim[:, None]))
        m = mt if mt != mt else min(m, mt)
    return m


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


def minimize(y0, P0, pn0, K: Packed, F, tol, max_iter, method, Z, roundoff):
    """Minimise V from the strictly feasible y0: :class:`~powergrasp.kernels.Method` NEWTON (eq. 34) or GRADIENT
    in the metric Z (eq. 31).

    Returns ``(Y (k+1, h) iterates, Vs (k+1,), hess_fallback (k,) bool, status, k, g, H, slope)``,
    status a :class:`~powergrasp.kernels.Status`.
    """
    h = K.E3.shape[2]
    y = np.array(y0, dtype=float)
    V, g, H = derivatives(y, P0, pn0, K)
    Y = [y.copy()]
    Vs = [V]
    fb: list[bool] = []
    if not np.isfinite(V):
        return np.array(Y), np.array(Vs), np.zeros(0, bool), Status.NOT_FEASIBLE, 0, g, H, 0.0
    if h == 0:
        return np.array(Y), np.array(Vs), np.zeros(0, bool), Status.CONVERGED, 0, g, H, 0.0
    it = 0
    slope = 0.0
    while True:
        gn = float(np.sqrt(g @ g))
        if gn * F <= tol * V:
            status = Status.CONVERGED
            break
        if it >= max_iter:
            status = Status.MAX_ITER
            break
        if method == Method.NEWTON:
            d, ok = _newton_dir(H, g)
            flag = False
            if not ok or not float(g @ d) < 0:  # H singular or not positive definite
                d = -g * (F * F / max(V, V_TINY))
                flag = True
            alpha0 = 1.0
        else:
            flag = False
            d = -(Z @ g)
            curv = float(d @ H @ d)
            alpha0 = float(-(g @ d) / curv) if curv > 0 else 1.0
        slope = float(g @ d)
        if not slope < 0:
            status = Status.NO_DESCENT
            break
        y_new = y + alpha0 * d
        V_new, g_new, H_new = derivatives(y_new, P0, pn0, K)  # reused when the full step is accepted
        if not V_new <= V + ARMIJO * alpha0 * slope:
            if -alpha0 * slope <= roundoff * V:
                # V cannot resolve the predicted decrease: take the step if V does not grow and the
                # gradient shrinks (the Newton step is reliable there), else stop: optimal to round-off
                if V_new <= V * (1.0 + V_ROUNDOFF) and float(g_new @ g_new) < float(g @ g):
                    fb.append(flag)
                    y, V, g, H = y_new, V_new, g_new, H_new
                    it += 1
                    Y.append(y.copy())
                    Vs.append(V)
                    continue
                status = Status.ROUNDOFF
                break
            fr = alpha0 * _BACKTRACK
            Vk = values(y[None] + fr[:, None] * d[None], P0, pn0, K)
            ok = np.nonzero(Vk <= V + ARMIJO * fr * slope)[0]
            if ok.size == 0:
                status = Status.ROUNDOFF if -alpha0 * slope <= roundoff * V else Status.LINE_SEARCH_FAILED
                break
            y_new = y + float(fr[int(ok[0])]) * d
            V_new, g_new, H_new = derivatives(y_new, P0, pn0, K)
        fb.append(flag)
        y, V, g, H = y_new, V_new, g_new, H_new
        it += 1
        Y.append(y.copy())
        Vs.append(V)
    return np.array(Y), np.array(Vs), np.array(fb, dtype=bool), status, it, g, H, slope


def _margin_y(y, P0, sig, Fs, K: Packed) -> float:
    """The smallest normalised margin at y, the joints' included (sig: the contacts' sigma at y)."""
    if not K.t_lim.size:
        return min_margin(sig, Fs)
    return min_margin(sig, Fs, _joint_sigma(_T_of_y(y, P0, K), K).T, K.t_lim)


def solve_data(G3, DT, K: Packed, Fs) -> tuple:
    """``(G3, DT, K, Fs)``: what :func:`solve_from` reads, as given (this backend has no dispatch cost to save)."""
    return G3, DT, K, Fs


def solve_from(y0, w, S, F, tol, max_iter, method, Z, roundoff):
    """The particular forces of the load w (:func:`particular`), then check y0, minimise from it and evaluate the
    result, in one call.

    Returns ``(m0, y, V, hess_fallback, status, k, gnorm, H, slope, P, sigma, torques, ww)``: m0 the smallest
    normalised margin of y0 (when not > 0, status NOT_FEASIBLE and nothing was minimised: P, sigma and the torques are
    those of y0, y, V, gnorm nan), then of :func:`minimize`'s run the last iterate y, its V, ``||g||`` and H, and the
    contact blocks P (n, b), sigma (n, 3) and the joint torques ``DT P`` (m,) there; ww = w.w.
    """
    G3, DT, K, Fs = S
    P0, pn0 = particular(w, G3, K.normals)
    P, sig = state(y0, P0, pn0, K)
    m0 = _margin_y(y0, P0, sig, Fs, K)
    h = K.E3.shape[2]
    ww = float(np.dot(w, w))
    if not m0 > 0:
        return (m0, np.full(h, np.nan), float("nan"), np.zeros(0, bool), Status.NOT_FEASIBLE, 0, float("nan"),
                np.full((h, h), np.nan), 0.0, P, sig, DT @ P.ravel(), ww)
    Y, Vs, fb, status, it, g, H, slope = minimize(y0, P0, pn0, K, F, tol, max_iter, method, Z, roundoff)
    Pf, sigf = state(Y[-1], P0, pn0, K)
    return (m0, Y[-1], float(Vs[-1]), fb, status, it, math.sqrt(float(np.dot(g, g))), H, slope, Pf, sigf,
            DT @ Pf.ravel(), ww)


def controller_step(y, P0, pn0, K: Packed, F, method, Z, step_scale, max_reductions, v_roundoff):
    """One discrete controller step from y: :class:`~powergrasp.kernels.Method` NEWTON law (eq. 34) or GRADIENT law
    (eq. 31).

    The step ``step_scale * d`` (``step_scale = dt zeta``, d the Newton direction ``-H^-1 g`` or
    ``-Z g``; ``-Z g`` also when H is not positive definite) is halved while V would grow beyond
    ``V (1 + v_roundoff)`` or leave the feasible set, at most ``max_reductions`` times (then y is kept).

    Returns ``(y_new, V, frac, reason, hess_fallback)``, reason a :class:`~powergrasp.kernels.StepReason`.
    """
    h = K.E3.shape[2]
    V, g, H = derivatives(y, P0, pn0, K)
    if not math.isfinite(V) or h == 0 or math.sqrt(float(g @ g)) * F <= STATIONARY * V:
        return np.array(y, dtype=float), V, 0.0, StepReason.NOT_MOVED, False
    fbk = False
    if method == Method.NEWTON:
        d, ok = _newton_dir(H, g)
        if not ok or not float(g @ d) < 0:
            d = -(Z @ g)
            fbk = True
    else:
        d = -(Z @ g)
    step = step_scale * d
    frac = 1.0
    reason = StepReason.ACCEPTED
    bound = V * (1.0 + v_roundoff)
    for _ in range(max_reductions + 1):
        Vn = value(y + frac * step if frac != 1.0 else y + step, P0, pn0, K)
        if Vn <= bound:  # V does not grow (beyond the round-off of its evaluation)
            break
        if frac == 1.0 and abs(float(g @ step)) <= STATIONARY * V:
            frac, reason = 0.0, StepReason.AT_REST  # the predicted decrease is below what V resolves
            break
        if reason == StepReason.ACCEPTED:
            reason = StepReason.LEAVES_FEASIBLE if not math.isfinite(Vn) else StepReason.V_GROWS
        frac *= 0.5
    else:
        frac = 0.0
    return (y + step if frac == 1.0 else y + frac * step), V, frac, reason, fbk


# ------------------------------------------------------------------------------------------ phase 1 (log barrier)
def _barrier(x, P0, pn0, K: Packed, Fs, t, want):
    """``f_t(x) = -t s + phi(x)`` with phi the log barrier of the phase-1 cones of every contact.

    x = (y, s). Per contact i, with p = P0_i + E_i y and pn = n_i^T p:
    max-force cone ``-log((f_max - s F)^2 - |p|^2)``, friction cone ``-log((pn - s F)^2 - alpha^2 |p|^2)``,
    minimum normal force ``-log(pn - f_min - s F)`` (barrier parameter nu = PHASE1_NU n); per torque-limited joint
    ``-log(t_lim (1 - s) - T) - log(t_lim (1 - s) + T)`` (T = TD t, nu += PHASE1_NU_JOINT l). For a cone with
    affine ``u(x)`` (gradient c_u) and ``v(x)`` (Jacobian J): ``grad = -(2/D) r``, ``hess = (4/D^2) r r^T
    + (2/D)(J^T J - c_u c_u^T)`` with ``D = u^2 - |v|^2``, ``r = u c_u - J^T v``.
    """
    E3, NE, fmax, fmin, a = K.E3, K.NE, K.f_max, K.f_min, K.alpha
    n, b, h = E3.shape
    y, s = x[:h], x[h]
    P = P0 + (_E(K) @ y).reshape(n, b)
    P3 = P if b == 3 else P[:, :3]
    pp = (P3 * P3).sum(axis=1)
    pf = pp if b == 3 else (P * P).sum(axis=1)  # the friction cone's |.|^2 (with the scaled torsion)
    pn = pn0 + NE @ y
    u1 = fmax - s * Fs
    D1 = u1 * u1 - pp
    u3 = pn - s * Fs
    a2 = a * a
    D3 = u3 * u3 - a2 * pf
    if K.free.size:  # no friction cone: its terms left out (u3 = D3 = 1, k3 = 0 below)
        u3[K.free] = 1.0
        D3[K.free] = 1.0
        a2[K.free] = 0.0
    l2 = pn - fmin - s * Fs
    if n and (u1.min() <= 0 or D1.min() <= 0 or u3.min() <= 0 or D3.min() <= 0 or l2.min() <= 0):
        return float("inf"), None, None
    f = -t * s - float(np.log(D1).sum() + np.log(D3).sum() + np.log(l2).sum())
    joints = K.t_lim.size > 0
    if joints:
        T = _T_of_y(y, P0, K)
        ut = K.t_lim * (1.0 - s)
        bp, bm = ut - T, ut + T  # the two half-lines of each joint
        if bp.min() <= 0 or bm.min() <= 0:
            return float("inf"), None, None
        f -= float(np.log(bp).sum() + np.log(bm).sum())
    if not want:
        return f, None, None
    Ep = np.einsum("nkh,nk->nh", E3, P)  # E_i^T p_i
    Ep3 = Ep if b == 3 else np.einsum("nkh,nk->nh", E3[:, :3], P3)
    R1 = np.empty((n, h + 1))
    R1[:, :h] = -Ep3
    R1[:, h] = -u1 * Fs
    C3 = np.empty((n, h + 1))
    C3[:, :h] = u3[:, None] * NE - a2[:, None] * Ep
    C3[:, h] = -u3 * Fs
    Cl = np.empty((n, h + 1))
    Cl[:, :h] = NE
    Cl[:, h] = -Fs
    k1, k3, il = 2.0 / D1, 2.0 / D3, 1.0 / l2
    if K.free.size:
        k3[K.free] = 0.0
    g = -(k1 @ R1) - (k3 @ C3) - (il @ Cl)
    g[h] -= t
    H = (R1.T * (k1 * k1)) @ R1 + (C3.T * (k3 * k3)) @ C3 + (Cl.T * (il * il - k3)) @ Cl
    H[:h, :h] += ((k1 + k3 * a2) @ K.EtE).reshape(h, h)
    if b == 4:  # the friction cone's identity part on the torsion rows
        Z = E3[:, 3]
        H[:h, :h] += (Z.T * (k3 * a2)) @ Z
    H[h, h] -= float(k1 @ (Fs * Fs))
    if joints:  # rows (dT, d s) of the half-lines: (-TE, -t_lim) and (TE, -t_lim)
        l = K.t_lim.size
        Ct = np.empty((2 * l, h + 1))
        Ct[:l, :h] = -K.TE
        Ct[l:, :h] = K.TE
        Ct[:, h] = -np.concatenate([K.t_lim, K.t_lim])
        ib = 1.0 / np.concatenate([bp, bm])
        g -= ib @ Ct
        H += (Ct.T * (ib * ib)) @ Ct
    return f, g, H


def _s_outside(s: float, K: Packed, Fs) -> bool:
    """True when s alone puts x outside :func:`_barrier`'s domain: some contact's ``f_max - s F <= 0`` or some
    joint's ``t_lim (1 - s) <= 0``, the same arithmetic as its tests (one of a joint's two then fails)."""
    return bool((K.f_max - s * Fs).min(initial=np.inf) <= 0 or (K.t_lim * (1.0 - s)).min(initial=np.inf) <= 0)


def _early_margin(y, P0, pn0, K: Packed, Fs) -> float:
    """The smallest normalised margin at y, the joints' included (the early-stopping test of :func:`phase1`)."""
    return _margin_y(y, P0, state(y, P0, pn0, K)[1], Fs, K)


def _particular_decrement(g, H, dt: float) -> float:
    """The Newton decrement at y = 0 (the particular solution) at the usual initial t: g[s] + dt (H does not
    depend on t); inf when H is singular."""
    gb = g.copy()
    gb[-1] += dt
    try:
        db = np.linalg.solve(H, -gb)
    except np.linalg.LinAlgError:
        return float("inf")
    return float(np.sqrt(max(-float(gb @ db), 0.0)))


def phase1(P0, pn0, K: Packed, Fs, kappa, mu, lam_center, max_newton, s_floor, early=False):
    """Barrier phase 1: a y with the smallest normalised margin ``s = min_ij -sigma_ij / F_i`` > 0.

    Maximises s over x = (y, s) by the barrier method: minimise ``-t s + phi(x)`` by Newton steps
    (halved until they stay inside the domain and pass an Armijo test), multiplying t by ``mu`` each time
    the point is centred (``lambda <= lam_center``). Starts at y = 0, s = (smallest margin at y = 0) -
    PHASE1_S_OFFSET, t = ds phi there. At a centred point, ``s* - s <= bound = (nu + (lambda + sqrt(nu))
    lambda / (1 - lambda)) / t`` (Nesterov, Introductory Lectures, Thm 4.2.7; nu = PHASE1_NU n).

    With ``early``, starts with t PHASE1_EARLY_T times larger and also stops (FOUND, bound inf) at the first
    point whose smallest margin m > s_floor has a Newton decrement <= PHASE1_EARLY_LAM or did not double since
    the previous point, and returns s = m.

    Returns ``(y, s, status, newton_steps, bound)``, status a :class:`~powergrasp.kernels.Phase1Status`.
    """
    n, _, h = K.E3.shape
    nu = PHASE1_NU * n + PHASE1_NU_JOINT * K.t_lim.size
    x = np.zeros(h + 1)
    r0, rf0 = _norms(P0)
    sig0 = np.stack(_constraints(r0, pn0, K, rf0), axis=1)  # sigma at y = 0
    x[h] = _margin_y(x[:h], P0, sig0, Fs, K) - PHASE1_S_OFFSET
    phi0, g, H = _barrier(x, P0, pn0, K, Fs, 0.0, True)
    t_base = max(float(g[h]), PHASE1_T_MIN)
    t = t_base * (PHASE1_EARLY_T if early else 1.0)
    newton = 0
    bound = float("inf")
    m_prev = -float("inf")
    # the first point's f and g at t from its t = 0 evaluation (H does not depend on t): the same bits as evaluating
    # it again when no joint is limited (-t s - S = -S - t s; g's s-component gets -t last); with joints, evaluated
    fresh = not K.t_lim.size
    while newton < max_newton:
        if fresh:
            f = phi0 - t * x[h]
            g[h] -= t
            fresh = False
        else:
            f, g, H = _barrier(x, P0, pn0, K, Fs, t, True)
        try:
            dx = np.linalg.solve(H, -g)
        except np.linalg.LinAlgError:
            return x[:h].copy(), float(x[h]), Phase1Status.NUMERICAL, newton, bound
        lam2 = -float(g @ dx)
        if not lam2 >= 0:  # H not positive definite (round-off)
            return x[:h].copy(), float(x[h]), Phase1Status.NUMERICAL, newton, bound
        lam = float(np.sqrt(lam2))
        if early:
            m = _early_margin(x[:h], P0, pn0, K, Fs)
            if m > s_floor:
                lam_e = lam
                if newton == 0 and m_prev == -float("inf") and t != t_base:
                    lam_e = _particular_decrement(g, H, t - t_base)
                if lam_e <= PHASE1_EARLY_LAM or m <= 2.0 * m_prev:
                    return x[:h].copy(), m, Phase1Status.FOUND, newton, float("inf")
            m_prev = m
        if lam <= lam_center:
            bound = (nu + (lam + np.sqrt(nu)) * lam / (1.0 - lam)) / t
            s = float(x[h])
            if s > 0.0 and bound <= kappa * s:
                return x[:h].copy(), s, Phase1Status.FOUND, newton, bound
            if s + bound <= s_floor:
                return x[:h].copy(), s, Phase1Status.NO_MARGIN, newton, bound
            t *= mu
            continue
        step = 1.0
        slope = float(g @ dx)
        for _ in range(PHASE1_HALVINGS):
            xn = x + step * dx
            if _s_outside(float(xn[h]), K, Fs):  # _barrier would be inf, whatever y: not evaluated
                step *= 0.5
                continue
            fn = _barrier(xn, P0, pn0, K, Fs, t, False)[0]
            if fn <= f + PHASE1_ARMIJO * step * slope:
                break
            step *= 0.5
        else:
            return x[:h].copy(), float(x[h]), Phase1Status.NUMERICAL, newton + 1, bound
        newton += 1
        x = xn
    return x[:h].copy(), float(x[h]), Phase1Status.STEP_LIMIT, newton, bound


# ------------------------------------------------------------------------------- max load (log barrier, no margins)
def _augmented(L, K: Packed) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(E3a (n, b, h+1), NEa (n, h+1), TEa (l, h+1))``: E, n^T E and TD E with the load direction's particular
    blocks L (n, b) as the last column (the contact blocks are then ``P0 + E3a x``, x = (y, s))."""
    n, b, h = K.E3.shape
    E3a = np.empty((n, b, h + 1))
    E3a[:, :, :h] = K.E3
    E3a[:, :, h] = L
    NEa = np.empty((n, h + 1))
    NEa[:, :h] = K.NE
    NEa[:, h] = (K.normals * L[:, :3]).sum(axis=1)
    TEa = np.empty((K.t_lim.size, h + 1))
    TEa[:, :h] = K.TE
    TEa[:, h] = K.TD @ L.ravel()
    return E3a, NEa, TEa


def _load_barrier(x, P0, pn0, E3a, NEa, TEa, K: Packed, t, want):
    """``f_t(x) = -t s + phi(P0 + E3a x)``, x = (y, s): the log barrier of the cones themselves (no margins).

    Per contact: ``-log(f_max^2 - |p|^2) - log(pn^2 - alpha^2 |p|^2) - log(pn - f_min)``; per limited joint
    ``-log(t_lim - T) - log(t_lim + T)``. ``grad_p = k1 p - k3 (pn n - alpha^2 p) - n / l`` and
    ``hess_p = k1^2 p p^T + k3^2 gam gam^T + (1/l^2 - k3) n n^T + (k1 + k3 alpha^2) I`` (k = 2 / D, gam = pn n -
    alpha^2 p): :func:`_barrier` with no margin (F = 0), in the variables of E3a. Returns ``(f, g, H)``.
    """
    n, b, hh = E3a.shape
    E2 = E3a.reshape(b * n, hh)
    P = P0 + (E2 @ x).reshape(n, b)
    P3 = P if b == 3 else P[:, :3]
    pp = (P3 * P3).sum(axis=1)
    pf = pp if b == 3 else (P * P).sum(axis=1)
    pn = pn0 + NEa @ x
    a2 = K.alpha * K.alpha
    D1 = K.f_max * K.f_max - pp
    D3 = pn * pn - a2 * pf
    if K.free.size:  # no friction cone (k3 = 0 below; pn > f_min >= 0 still holds by l2)
        a2[K.free] = 0.0
        D3[K.free] = 1.0
    l2 = pn - K.f_min
    if n and (D1.min() <= 0 or pn.min() <= 0 or D3.min() <= 0 or l2.min() <= 0):
        return float("inf"), None, None
    f = -t * float(x[-1]) - float(np.log(D1).sum() + np.log(D3).sum() + np.log(l2).sum())
    joints = K.t_lim.size > 0
    if joints:
        T = K.TD @ P0.ravel() + TEa @ x
        bp, bm = K.t_lim - T, K.t_lim + T
        if bp.min() <= 0 or bm.min() <= 0:
            return float("inf"), None, None
        f -= float(np.log(bp).sum() + np.log(bm).sum())
    if not want:
        return f, None, None
    k1, k3, il = 2.0 / D1, 2.0 / D3, 1.0 / l2
    if K.free.size:
        k3[K.free] = 0.0
    Nn = K.normals if b == 3 else np.hstack([K.normals, np.zeros((n, 1))])
    P1 = P if b == 3 else np.hstack([P3, np.zeros((n, 1))])  # the max-force cone's block (no torsion)
    gam = pn[:, None] * Nn - a2[:, None] * P
    gp = k1[:, None] * P1 - k3[:, None] * gam - il[:, None] * Nn  # grad_p per contact
    g = np.einsum("nkh,nk->h", E3a, gp)
    g[-1] -= t
    Ep = np.einsum("nkh,nk->nh", E3a, P1)
    Eg = np.einsum("nkh,nk->nh", E3a, gam)
    H = (Ep.T * (k1 * k1)) @ Ep + (Eg.T * (k3 * k3)) @ Eg + (NEa.T * (il * il - k3)) @ NEa
    if b == 3:
        H += np.einsum("nkh,nkl,n->hl", E3a, E3a, k1 + k3 * a2)
    else:
        H += np.einsum("nkh,nkl,n->hl", E3a[:, :3], E3a[:, :3], k1 + k3 * a2)
        H += np.einsum("nh,nl,n->hl", E3a[:, 3], E3a[:, 3], k3 * a2)
    if joints:
        ip, im = 1.0 / bp, 1.0 / bm
        g += (ip - im) @ TEa
        H += (TEa.T * (ip * ip + im * im)) @ TEa
    return f, g, H


def _load_multipliers(x, P0, pn0, E3a, NEa, TEa, K: Packed, t) -> tuple[np.ndarray, np.ndarray]:
    """The barrier's dual estimates at x (see :meth:`powergrasp.kernels.Kernels.max_load`)."""
    n, b, hh = E3a.shape
    P = P0 + (E3a.reshape(b * n, hh) @ x).reshape(n, b)
    P3 = P if b == 3 else P[:, :3]
    pp = (P3 * P3).sum(axis=1)
    pf = pp if b == 3 else (P * P).sum(axis=1)
    pn = pn0 + NEa @ x
    mult = np.empty((n, 3))
    mult[:, 0] = 2.0 * K.f_max / (t * (K.f_max * K.f_max - pp))
    mult[:, 1] = 1.0 / (t * (pn - K.f_min))
    mult[:, 2] = 2.0 * pn / (t * (pn * pn - K.alpha * K.alpha * pf))
    mult[K.free, 2] = 0.0
    T = K.TD @ P0.ravel() + TEa @ x
    return mult, 1.0 / (t * (K.t_lim - T)) + 1.0 / (t * (K.t_lim + T))


def _predict(x, H, P0, pn0, E3a, NEa, TEa, K: Packed, t, mu, first, frac):
    """The next ``(x, t, frac)`` of :func:`max_load` from the centred x at t: ``t' = mu t`` (from the analytic centre,
    ``first``, at least 1 / its Dikin half-width in s, ``(H^-1)_ss^(-1/2)``: the s-range there is within [1, nu + 2
    sqrt(nu)] times that width), and x moved along the central path's tangent ``dx/dt = H^-1 e_s`` by ``frac (t' -
    t)``, frac halved (at most PREDICT_HALVINGS - 1 times) until the step lowers f at t' (else x itself). The
    fraction accepted is where the next prediction starts (doubled when it was accepted at once, at most 1)."""
    es = np.zeros(x.size)
    es[-1] = 1.0
    try:
        xdot = np.linalg.solve(H, es)
    except np.linalg.LinAlgError:
        return x, mu * t, frac
    t_new = mu * t
    if first and xdot[-1] > 0.0:
        t_new = max(t_new, 1.0 / math.sqrt(float(xdot[-1])))
    f_here = _load_barrier(x, P0, pn0, E3a, NEa, TEa, K, t_new, False)[0]
    for k in range(PREDICT_HALVINGS):
        xn = x + frac * (t_new - t) * xdot
        if _load_barrier(xn, P0, pn0, E3a, NEa, TEa, K, t_new, False)[0] < f_here:
            return xn, t_new, (min(1.0, 2.0 * frac) if k == 0 else frac)
        frac *= 0.5
    return x, t_new, 1.0


def max_load(y0, P0, pn0, L, K: Packed, rel_tol, mu, lam_center, max_newton, s_cap):
    """The largest load multiple by the barrier method (see :meth:`powergrasp.kernels.Kernels.max_load`).

    Minimises ``-t s + phi`` by damped Newton steps (halved until inside the domain and past an Armijo test),
    multiplying t by ``mu`` at each centred point (``lambda <= lam_center``) and moving along the central path's tangent
    to the new t (:func:`_predict`), from (y0, 0) and t = the s-derivative
    of phi there (at least PHASE1_T_MIN). Stops when the bound ``<= rel_tol * s`` (FOUND) or ``s > s_cap``
    (UNBOUNDED).
    """
    n, _, h = K.E3.shape
    E3a, NEa, TEa = _augmented(np.asarray(L, dtype=float).reshape(n, K.E3.shape[1]), K)
    nu = PHASE1_NU * n + PHASE1_NU_JOINT * K.t_lim.size
    x = np.zeros(h + 1)
    x[:h] = y0
    upper = float("inf")  # the smallest s + bound of the centred points so far
    f, g, H = _load_barrier(x, P0, pn0, E3a, NEa, TEa, K, 0.0, True)
    if not math.isfinite(f):
        return x[:h].copy(), 0.0, LoadStatus.NOT_FEASIBLE, 0, upper, np.zeros((n, 3)), np.zeros(K.t_lim.size)
    t = max(float(g[h]), PHASE1_T_MIN)
    first = True
    frac = 1.0  # the predictor's starting fraction of the tangent step
    newton = 0
    status = LoadStatus.STEP_LIMIT
    while newton < max_newton:
        if x[h] > s_cap:
            status = LoadStatus.UNBOUNDED
            break
        f, g, H = _load_barrier(x, P0, pn0, E3a, NEa, TEa, K, t, True)
        try:
            dx = np.linalg.solve(H, -g)
        except np.linalg.LinAlgError:
            status = LoadStatus.NUMERICAL
            break
        lam2 = -float(g @ dx)
        if not lam2 >= 0:
            status = LoadStatus.NUMERICAL
            break
        lam = math.sqrt(lam2)
        if lam <= lam_center:
            upper = min(upper, float(x[h]) + (nu + (lam + math.sqrt(nu)) * lam / (1.0 - lam)) / t)
            if upper - x[h] <= rel_tol * x[h]:
                status = LoadStatus.FOUND
                break
            x, t, frac = _predict(x, H, P0, pn0, E3a, NEa, TEa, K, t, mu, first, frac)
            first = False
            continue
        slope = float(g @ dx)
        step = 1.0
        for _ in range(PHASE1_HALVINGS):
            xn = x + step * dx
            fn = _load_barrier(xn, P0, pn0, E3a, NEa, TEa, K, t, False)[0]
            if fn <= f + PHASE1_ARMIJO * step * slope:
                break
            step *= 0.5
        else:
            newton += 1
            status = LoadStatus.NUMERICAL
            break
        newton += 1
        x = xn
    mult, jmult = _load_multipliers(x, P0, pn0, E3a, NEa, TEa, K, t)
    return x[:h].copy(), float(x[h]), status, newton, max(upper - float(x[h]), 0.0), mult, jmult


def reduced_analysis(G, P, origin, kd, D, w, tol, consts):
    """Declines (None): the numpy form of this route is :func:`powergrasp.analysis._fast_parts` itself, which
    answers whenever a backend declines."""
    return None
