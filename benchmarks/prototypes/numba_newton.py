"""Prototype, NOT used by powergrasp: the Newton loop of ``optimize`` as one compiled (numba) kernel.

Evidence for issue 6: the same iterates as ``powergrasp.optimize.optimize(..., y0=...)`` (same V, same
line search, same stopping test; |dy| ~ 1e-15) with the Python/numpy per-call overhead removed. It shows
how far the "100x faster than Nelder-Mead" target is reachable with a compiled kernel where numpy
cannot reach it (small h: Nelder-Mead needs only 30-500 evaluations of V there).

Needs numba, which is not a dependency of powergrasp (``pip install numba``). Run from the checkout:
``PYTHONPATH=src python benchmarks/prototypes/numba_newton.py``. The first call compiles (~seconds).
"""
import os, sys
_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(_HERE))
import numpy as np, numba as nb
from powergrasp.loading import load_grasp
from powergrasp.analysis import analyze
from powergrasp.cost import ForceCost
from powergrasp.optimize import optimize
from scipy.optimize import minimize as spm
from conic import Problem, clarabel_max_margin
from synthetic import synthetic_grasp
from timing import median_time

@nb.njit(cache=False, fastmath=False)
def _derivs(y, P0, pn0, E3, NE, fmax, fmin, a, wv, want):
    n, _, h = E3.shape
    V = 0.0; g = np.zeros(h); H = np.zeros((h, h))
    gr = np.zeros(h); u = np.zeros(3); s3g = np.zeros(h)
    for i in range(n):
        p = P0[i].copy()
        for k in range(3):
            acc = 0.0
            for j in range(h): acc += E3[i, k, j] * y[j]
            p[k] += acc
        r = np.sqrt(p[0]*p[0] + p[1]*p[1] + p[2]*p[2])
        pn = pn0[i]
        for j in range(h): pn += NE[i, j] * y[j]
        s1 = r - fmax[i]; s2 = fmin[i] - pn; s3 = a[i]*r - pn
        if s1 >= 0 or s2 >= 0 or s3 >= 0: return np.inf, g, H
        V += 0.5*(wv[0]/(s1*s1) + wv[1]/(s2*s2) + wv[2]/(s3*s3))
        if not want: continue
        c1 = -wv[0]/(s1*s1*s1); c2 = -wv[1]/(s2*s2*s2); c3 = -wv[2]/(s3*s3*s3)
        d1 = 3*wv[0]/(s1**4); d2 = 3*wv[1]/(s2**4); d3 = 3*wv[2]/(s3**4)
        for k in range(3): u[k] = p[k]/r
        for j in range(h):
            gr[j] = u[0]*E3[i,0,j] + u[1]*E3[i,1,j] + u[2]*E3[i,2,j]
            s3g[j] = a[i]*gr[j] - NE[i, j]
        kr = c1 + a[i]*c3; kor = kr/r
        for j in range(h):
            g[j] += kr*gr[j] - (c2 + c3)*NE[i, j]
        for j in range(h):
            for l in range(j, h):
                eij = E3[i,0,j]*E3[i,0,l] + E3[i,1,j]*E3[i,1,l] + E3[i,2,j]*E3[i,2,l]
                H[j, l] += kor*eij + (d1 - kor)*gr[j]*gr[l] + d2*NE[i,j]*NE[i,l] + d3*s3g[j]*s3g[l]
    for j in range(h):
        for l in range(j): H[j, l] = H[l, j]
    return V, g, H

@nb.njit(cache=False)
def newton(y0, P0, pn0, E3, NE, fmax, fmin, a, wv, F, tol, max_iter):
    y = y0.copy()
    V, g, H = _derivs(y, P0, pn0, E3, NE, fmax, fmin, a, wv, True)
    for it in range(max_iter):
        if np.sqrt(g @ g) * F <= tol * V: return y, V, it, True
        d = -np.linalg.solve(H, g)
        slope = g @ d; al = 1.0; ok = False
        for _ in range(30):
            yn = y + al*d
            Vn, _, _ = _derivs(yn, P0, pn0, E3, NE, fmax, fmin, a, wv, False)
            if Vn <= V + 1e-4*al*slope: ok = True; break
            al *= 0.5
        if not ok: return y, V, it, False
        y = yn
        V, g, H = _derivs(y, P0, pn0, E3, NE, fmax, fmin, a, wv, True)
    return y, V, max_iter, False

def solve(cost, w, y0):
    P0 = cost.particular(w).copy(); pn0 = np.einsum("ni,ni->n", P0, cost.normals)
    return newton(np.asarray(y0,float), P0, pn0, np.ascontiguousarray(cost.En), np.ascontiguousarray(cost.NE), cost.f_max, cost.f_min, cost.alpha,
                  np.array([1.0,1,1]), float(cost.force_scale.max()), 1e-8, 200)

def main():
    probs=[]
    R = os.path.dirname(os.path.dirname(_HERE)); lg = load_grasp(os.path.join(R, "urdf/fig6_two_fingers.urdf"), os.path.join(R, "contacts/fig6.yaml")); probs.append(("fig6",lg.grasp, analyze(lg.grasp)))
    for n,k in ((3,"defective"),(6,"full"),(10,"full"),(32,"full")):
        sg=synthetic_grasp(n,k); probs.append((f"{k}{n}",sg.grasp,sg.analysis))
    for name,g,a in probs:
        w=np.asarray(g.load); c=ForceCost(g,a); pb=Problem.from_analysis(a)
        y0=clarabel_max_margin(pb,w)[0]
        ref=optimize(g,a,load=w,y0=y0)
        y,V,it,conv = solve(c,w,y0)
        t_nb = median_time(lambda: solve(c,w,y0), 200)
        t_py = median_time(lambda: optimize(g,a,load=w,y0=y0), 50)
        t_nm = median_time(lambda: spm(lambda z: c.value(z,w), y0, method="Nelder-Mead"), 3, 1)
        V_nm = pb.V(spm(lambda z: c.value(z,w), y0, method="Nelder-Mead").x, w)
        print(f"{name} h={a.h}: numba {t_nb*1e6:.1f} us ({it} it, conv {conv}, |dy| {np.abs(y-ref.y).max():.1e}, dV {pb.V(y,w)-ref.V:.1e}) "
              f"| optimize {t_py*1e6:.1f} us | NM {t_nm*1e6:.0f} us -> ratio numba {t_nm/t_nb:.0f}x, V_nb<=V_nm {pb.V(y,w)<=V_nm*(1+1e-7)}")


if __name__ == "__main__":
    main()
