"""Synthetic feasible grasps for the benchmark.

n contacts on a sphere of radius ``radius`` (cm) centred at the origin, normals
pointing inward (into the object), mu = 0.7, f_min = 0.1 N, f_max = 10 N,
random diagonal stiffness. Two hands:

* ``fully actuated``: D block-diagonal with a random well-conditioned 3 x 3
  block per contact (3 independent columns per contact, m = 3n), so every
  internal force is controllable (h = g = 3n - 6);
* ``defective``: m = max(1, (3n - 6) // 2) joints, so h = m < g. The first
  column of D is K^-1 t_int for a strictly feasible internal force t_int (the
  max-min-margin internal force of the fully actuated hand at zero load), the
  others random; this keeps a squeezing force controllable.

The load is a random wrench, halved until the max-min-margin SOCP (Clarabel)
proves it resistible with a margin of at least ``min_margin`` N.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from powergrasp.analysis import Analysis, analyze
from powergrasp.grasp import Grasp

from conic import Problem, clarabel_max_margin

__all__ = ["SyntheticGrasp", "synthetic_grasp", "synthetic_hand", "sphere_points"]


@dataclass(frozen=True)
class SyntheticGrasp:
    """A generated grasp, its analysis and the certificate of feasibility."""

    grasp: Grasp
    analysis: Analysis
    kind: str  # "full" or "defective"
    margin: float  # max-min margin at the load [N], > 0


def sphere_points(n: int, rng: np.random.Generator) -> np.ndarray:
    """n well-spread unit vectors (Fibonacci sphere, randomly rotated); n = 3 on a great circle."""
    if n == 3:
        ang = 2 * np.pi * np.arange(3) / 3 + rng.uniform(-0.2, 0.2, 3)
        P = np.stack([np.cos(ang), np.sin(ang), np.zeros(3)], axis=1)
    else:
        k = np.arange(n) + 0.5
        z = 1 - 2 * k / n
        phi = np.pi * (1 + 5**0.5) * k
        rho = np.sqrt(1 - z**2)
        P = np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)
    Qr, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return P @ Qr.T


def _blocks(n: int, rng: np.random.Generator) -> np.ndarray:
    D = np.zeros((3 * n, 3 * n))
    for i in range(n):
        U, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        V, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        D[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = U @ np.diag(rng.uniform(0.5, 2.0, 3)) @ V.T
    return D


def synthetic_hand(n: int, joints: int | None = None, seed: int = 0, radius: float = 3.0) -> Grasp:
    """n contacts on the sphere (as in :func:`synthetic_grasp`) with a random load, no feasibility certificate.

    For timing the analysis at sizes where the certificate (a conic solve) would cost more than the analysis:
    ``joints=None`` is the fully actuated hand (D block diagonal, m = 3n), ``joints=m`` a hand of m joints
    (D dense random, 3n x m). Deterministic in ``seed``.
    """
    if n < 3:
        raise ValueError("need n >= 3 contacts")
    rng = np.random.default_rng([n, seed, 2 if joints is None else 3 + int(joints)])
    P = radius * sphere_points(n, rng)
    Kd = rng.uniform(0.5, 2.0, 3 * n)
    D = _blocks(n, rng) if joints is None else rng.normal(size=(3 * n, int(joints)))
    g = Grasp.from_arrays(P, -P / radius, D, Kd, mu=0.7, f_min=0.1, f_max=10.0)
    f, mo = rng.normal(size=3), rng.normal(size=3)
    return g.with_load(np.concatenate([f / np.linalg.norm(f), 0.5 * radius * mo / np.linalg.norm(mo)]))


def synthetic_grasp(
    n: int, kind: str = "full", seed: int = 0, radius: float = 3.0, min_margin: float = 0.05
) -> SyntheticGrasp:
    """A strictly feasible synthetic grasp (see module doc). Deterministic in ``seed``."""
    if kind not in ("full", "defective"):
        raise ValueError("kind must be 'full' or 'defective'")
    if n < 3:
        raise ValueError("need n >= 3 contacts")
    rng = np.random.default_rng([n, seed, 0 if kind == "full" else 1])
    P = radius * sphere_points(n, rng)
    N = -P / radius
    Kd = rng.uniform(0.5, 2.0, 3 * n)
    full = Grasp.from_arrays(P, N, _blocks(n, rng), Kd, mu=0.7, f_min=0.1, f_max=10.0)
    a_full = analyze(full)
    if kind == "full":
        grasp = full
    else:
        # t_int: most central internal force of the fully actuated hand at zero load.
        y_int, s_int, _ = clarabel_max_margin(Problem.from_analysis(a_full), np.zeros(6))
        if not s_int > 0:
            raise RuntimeError(f"no strictly feasible internal force for n={n}")
        t_int = a_full.E @ y_int
        m = max(1, (3 * n - 6) // 2)
        D = np.column_stack([t_int / Kd, rng.normal(size=(3 * n, m - 1))])
        grasp = Grasp.from_arrays(P, N, D, Kd, mu=0.7, f_min=0.1, f_max=10.0)
    a0 = analyze(grasp)
    pb = Problem.from_analysis(a0)
    f = rng.normal(size=3)
    mo = rng.normal(size=3)
    w = np.concatenate([f / np.linalg.norm(f), 0.5 * radius * mo / np.linalg.norm(mo)])
    for _ in range(30):
        _, s, _ = clarabel_max_margin(pb, w)
        if s >= min_margin:
            break
        w = 0.5 * w
    else:
        raise RuntimeError(f"could not find a resistible load for n={n}, kind={kind}")
    g = grasp.with_load(w)
    return SyntheticGrasp(g, analyze(g), kind, s)
