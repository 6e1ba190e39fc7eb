"""Prototype, NOT used by powergrasp: phase 1 (max-min-margin SOCP) posed in the contact forces t.

Evidence for issue 6. ``powergrasp.conic.max_min_margin`` poses the SOCP in (y, s): every cone of contact i
repeats the dense block E_i (7 dense rows of h per contact), so the KKT system Clarabel factorises is dense
and the solve grows fast with n (tens of ms at n = 32). Here the unknowns are (t, s): each cone touches only
its own three t_i (sparse), and t in t0 + R(E) is one equality C^T t = C^T t0 with C an orthonormal basis of
the complement of R(E) (3n - h columns: 6 for a fully actuated hand). Same optimum s (to 1e-9); y = E^T (t - t0).

Run from the checkout: ``PYTHONPATH=src python benchmarks/prototypes/phase1_t_space.py``.
"""
import os, sys
_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(_HERE))
import numpy as np, clarabel, scipy.sparse as sp
from powergrasp.cost import ForceCost
from powergrasp.conic import max_min_margin
from powergrasp.loading import load_grasp
from powergrasp.analysis import analyze
from synthetic import synthetic_grasp
from timing import median_time

def mm_t(c, w):
    """max s s.t. cones on p_i = t_i, normalised margins s*F_i, C^T t = C^T t0 (C: complement of R(E))."""
    n, h = c.n, c.h; N3 = 3*n
    t0 = (-(c.G_KR @ w))
    if not hasattr(c, "_Cc"):
        U, _, _ = np.linalg.svd(c.E, full_matrices=True)
        c._Cc = U[:, h:]  # orthonormal complement
    C = c._Cc; F = c.force_scale; a = c.alpha; Nn = c.normals
    nv = N3 + 1
    rows = []; cols = []; vals = []; b = []; cones = []
    r = 0
    # equality C^T t = C^T t0 (zero cone)
    k = C.shape[1]
    if k:
        Ct = C.T
        ii, jj = np.nonzero(np.abs(Ct) > 0)
        rows += list(ii); cols += list(jj); vals += list(Ct[ii, jj]); b += list(Ct @ t0); r += k
        cones.append(clarabel.ZeroConeT(k))
    # min normal: n.t_i - f_min - s F >= 0  -> z = b - A x: A = [-n^T, F], b = -f_min
    for i in range(n):
        for d in range(3): rows.append(r+i); cols.append(3*i+d); vals.append(-Nn[i, d])
        rows.append(r+i); cols.append(N3); vals.append(F[i]); b.append(-c.f_min[i])
    r += n; cones.append(clarabel.NonnegativeConeT(n))
    for i in range(n):
        # max force: (f_max - s F, t_i)
        rows.append(r); cols.append(N3); vals.append(F[i]); b.append(c.f_max[i])
        for d in range(3): rows.append(r+1+d); cols.append(3*i+d); vals.append(-1.0); b.append(0.0)
        r += 4; cones.append(clarabel.SecondOrderConeT(4))
        # friction: (n.t_i - s F, a t_i)
        for d in range(3): rows.append(r); cols.append(3*i+d); vals.append(-Nn[i, d])
        rows.append(r); cols.append(N3); vals.append(F[i]); b.append(0.0)
        for d in range(3): rows.append(r+1+d); cols.append(3*i+d); vals.append(-a[i]); b.append(0.0)
        r += 4; cones.append(clarabel.SecondOrderConeT(4))
    A = sp.csc_matrix((vals, (rows, cols)), shape=(r, nv))
    q = np.zeros(nv); q[N3] = -1.0
    st = clarabel.DefaultSettings(); st.verbose = False
    st.tol_gap_abs = 1e-10; st.tol_gap_rel = 1e-10; st.tol_feas = 1e-10
    sol = clarabel.DefaultSolver(sp.csc_matrix((nv, nv)), q, A, np.array(b), cones, st).solve()
    x = np.asarray(sol.x); t = x[:N3]
    y = c.E.T @ (t - t0)
    return y, x[N3], str(sol.status)

def main():
    cases=[]
    R = os.path.dirname(os.path.dirname(_HERE)); lg = load_grasp(os.path.join(R, "urdf/fig6_two_fingers.urdf"), os.path.join(R, "contacts/fig6.yaml")); cases.append(("fig6", lg.grasp, analyze(lg.grasp)))
    for n,k in ((10,"full"),(10,"defective"),(32,"full"),(32,"defective")):
        sg=synthetic_grasp(n,k); cases.append((f"{k}{n}", sg.grasp, sg.analysis))
    for name,g,a in cases:
        w=np.asarray(g.load); c=ForceCost(g,a)
        ref = max_min_margin(c, w)
        y, s, st = mm_t(c, w)
        print(f"{name}: s {ref.s:.9f} vs {s:.9f} ({st}); max sigma at y {c.sigma(y,w).max():.3e}; "
              f"time {median_time(lambda: max_min_margin(c,w),7,1)*1e3:.2f} ms -> {median_time(lambda: mm_t(c,w),7,1)*1e3:.2f} ms")


if __name__ == "__main__":
    main()
