#!/usr/bin/env python
"""Benchmark rows of issue 12: the optimiser with soft-finger contacts against the same grasp with point contacts.

The grasps: ``synthetic_grasp(n, kind)`` of benchmarks/synthetic.py (n contacts on a sphere; "full": each moved by its
own three joints, every internal force controllable; "defective": m = (3n - 6) / 2 joints, a hand that controls only
some). Each soft twin has the same contacts, joints and load, every contact soft (``mu_torsion`` a twentieth of the
radius, torsional stiffness 1), the same joints also turning each pad about its normal (a seeded random angular
Jacobian, zero for the first joint): its kernels work on blocks of 4 (the force and the scaled torsional moment)
instead of 3, and where the joints can twist the pads it has more controllable internal forces (h, in the label: the
full hand's grows from 3n - 6, the defective hand's stays m). "ours" is the soft grasp, "theirs" the point grasp (the
reference): per backend, the cold optimum (``optimize()`` with its phase 1) and one warm controller step after a +2 %
load change, interleaved per round; the ratio is soft / point, paired by round. Target: at most 1.5x. The load is the
point grasp's, halved until the soft twin resists it too (the same load for both). A real hand too: the bundled
Allegro power grasp with every contact soft (:func:`allegro_pair`, the torsion rows from Pinocchio), its own load.

Run from the repository root: ``python benchmarks/bench_models.py [--quick]``; :func:`bench_models` returns the rows
for benchmarks/run.py (``Row`` passed in, so this file duplicates nothing of run.py).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
if (ROOT / "src" / "powergrasp").is_dir():
    sys.path.insert(0, str(ROOT / "src"))

import numpy as np  # noqa: E402

from timing import interleave, paired_ratio  # noqa: E402

TARGET = 1.5
"""Soft contacts cost at most this many times point contacts at the same n."""


def soft_twin(grasp, seed: int = 0):
    """The grasp with every contact soft, its joints also turning the pads (see the module doc)."""
    from powergrasp import Grasp
    from powergrasp.contact_models import jacobian_rows, layout_of

    n, m = grasp.n, grasp.m
    Jw = np.random.default_rng(seed).normal(size=(3 * n, m)) * (np.abs(grasp.D).max() or 1.0)
    Jw[:, 0] = 0.0  # (the defective hand's first joint squeezes along its central internal force: no twist)
    D = jacobian_rows(layout_of("soft", n), grasp.normals, grasp.D, Jw)
    kd = np.diag(grasp.K).reshape(n, 3)
    K = np.diag(np.hstack([kd, np.ones((n, 1))]).ravel())
    radius = float(np.linalg.norm(grasp.points, axis=1).max())
    return Grasp.from_arrays(grasp.points, grasp.normals, D, K, model="soft", mu=grasp.mu, mu_torsion=radius / 20,
                             f_min=grasp.f_min, f_max=grasp.f_max, origin=grasp.origin, load=grasp.load)


def allegro_pair(mu_torsion: float = 0.005):
    """The bundled Allegro power grasp (contacts/allegro_power.yaml) as written and with every contact soft
    (``defaults: {model: soft, mu_torsion: ...}``: the torsion rows from Pinocchio's frame Jacobians, the file's
    stiffness numbers s giving s mu_torsion^2 torsional), the file's load."""
    import json

    from powergrasp.loading import build_grasp, load_hand
    from powergrasp.spec import parse_document
    from powergrasp.yamlio import read_yaml

    path = str(ROOT / "contacts" / "allegro_power.yaml")
    hand = load_hand("allegro_right_hand")
    doc = read_yaml(path, path)
    point = build_grasp(hand, parse_document(json.loads(json.dumps(doc)), path, str(ROOT / "contacts"))).grasp
    soft_doc = json.loads(json.dumps(doc))
    soft_doc.setdefault("defaults", {}).update(model="soft", mu_torsion=mu_torsion)
    soft = build_grasp(hand, parse_document(soft_doc, path, str(ROOT / "contacts"))).grasp
    return point, soft


def bench_models(Row, quick: bool = False, backends=("numba", "numpy"), n: int = 10) -> list:
    """Rows "soft vs point contacts: cold optimum" and "...: one warm step" per grasp and backend: the synthetic
    hands of each kind, and the Allegro power grasp (a real hand's torsion rows)."""
    rows = []
    for kind in ("full", "defective"):
        rows += _rows(Row, quick, backends, n, kind)
    from powergrasp.analysis import analyze

    point, soft = allegro_pair()
    pairs = {"point": (point, analyze(point)), "soft": (soft, analyze(soft))}
    label = (f"Allegro power, every contact soft, mu_torsion 5 mm (n={point.n}, m={point.m}; h {pairs['soft'][1].h} "
             f"vs {pairs['point'][1].h})")
    for be in backends:
        rows += _backend_rows(Row, be, pairs, np.asarray(point.load, float), 5 if quick else 15, label)
    return rows


def _rows(Row, quick: bool, backends, n: int, kind: str) -> list:
    from powergrasp.analysis import analyze
    from powergrasp.optimize import optimize

    from synthetic import synthetic_grasp

    from powergrasp.errors import InfeasibleError

    point = synthetic_grasp(n, kind).grasp
    soft = soft_twin(point)
    pairs = {"point": (point, analyze(point)), "soft": (soft, analyze(soft))}
    w = np.asarray(point.load, float)
    for _ in range(30):  # the point grasp's load, halved until the soft twin resists it too (same load for both)
        try:
            optimize(soft, pairs["soft"][1], load=w, backend="numpy")
            break
        except InfeasibleError:
            w = 0.5 * w
    else:
        raise RuntimeError(f"no load both the point and the soft {kind} grasp resist")
    rounds = 5 if quick else 15
    rows: list = []
    label = (f"sphere {kind}, soft vs point contacts (n={n}, m={point.m}; h {pairs['soft'][1].h} vs "
             f"{pairs['point'][1].h})")
    for be in backends:
        rows += _backend_rows(Row, be, pairs, w, rounds, label)
    return rows


def _backend_rows(Row, be: str, pairs: dict, w: np.ndarray, rounds: int, label: str) -> list:
    """The two rows of one backend: cold optimum and one warm step, soft / point, interleaved."""
    from powergrasp.control import controller_step
    from powergrasp.cost import cost_for
    from powergrasp.optimize import optimize

    sols = {k: optimize(g, a, load=w, backend=be) for k, (g, a) in pairs.items()}
    cold = {k: (lambda g=g, a=a: optimize(g, a, load=w, backend=be)) for k, (g, a) in pairs.items()}
    T = interleave(cold, rounds, inner=20 if be == "numba" else 3, warmup=1)
    st = paired_ratio(T["point"], T["soft"])  # soft / point
    rows = [Row(label, f"[{be}] cold optimum (phase 1 + Newton), soft / point", T["soft"].median,
                "the same grasp with point contacts", T["point"].median, sols["soft"].V, sols["point"].V,
                [(f"≤ {TARGET:g}x point", bool(st.median <= TARGET))],
                f"iterations {sols['soft'].iterations} vs {sols['point'].iterations}; V: soft | point", st,
                inverse=True)]
    costs = {k: cost_for(g, a, backend=be) for k, (g, a) in pairs.items()}
    w2 = 1.02 * w
    loads = [w2, w2 * (1 + 1e-13)]  # two loads alternate so that no per-load cache hides the load update
    flip = {k: [0] for k in pairs}

    def step(k: str) -> np.ndarray:
        flip[k][0] ^= 1
        return controller_step(costs[k], sols[k].y, loads[flip[k][0]], method="newton", zeta=1.0, dt=1.0).y

    T = interleave({k: (lambda k=k: step(k)) for k in pairs}, rounds, inner=200 if be == "numba" else 20, warmup=1)
    st = paired_ratio(T["point"], T["soft"])
    rows.append(Row(label, f"[{be}] one warm step after +2 % load, soft / point", T["soft"].median,
                    "the same grasp with point contacts", T["point"].median, None, None,
                    [(f"≤ {TARGET:g}x point", bool(st.median <= TARGET))],
                    "controller_step(): gradient + Hessian + Newton solve + line search", st, inverse=True))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="5 interleaved rounds instead of 15")
    args = ap.parse_args(argv)
    from powergrasp.backend import numba_available

    from run import Row

    backends = ("numba", "numpy") if numba_available() else ("numpy",)
    for r in bench_models(Row, quick=args.quick, backends=backends):
        print(f"{r.problem}: {r.task}: soft {r.ours * 1e6:.1f} us, point {r.theirs * 1e6:.1f} us; paired "
              f"{r.stats.median:.2f}x ({r.stats.spread()}); targets {r.targets}; {r.note}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
