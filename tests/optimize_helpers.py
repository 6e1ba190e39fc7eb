"""Helpers of the optimiser/controller tests: the paper's two grasps from the bundled files, random grasps.

Imported by the test modules (not a conftest, so it does not clash with tests/conftest.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from powergrasp.grasp import Grasp
from powergrasp.loading import load_grasp

ROOT = Path(__file__).resolve().parents[1]
FIG1 = (str(ROOT / "urdf" / "fig1_gripper.urdf"), str(ROOT / "contacts" / "fig1.yaml"))
FIG6 = (str(ROOT / "urdf" / "fig6_two_fingers.urdf"), str(ROOT / "contacts" / "fig6.yaml"))


@pytest.fixture(scope="session")
def fig1():
    return load_grasp(*FIG1).grasp


@pytest.fixture(scope="session")
def fig6():
    return load_grasp(*FIG6).grasp


def random_grasp(rng: np.random.Generator, n: int | None = None, m: int | None = None) -> Grasp:
    """Contacts on a unit sphere with inward normals, a random hand Jacobian and stiffness, a small load."""
    n = n or int(rng.integers(3, 7))
    m = m or int(rng.integers(2, 3 * n))
    pts = rng.normal(size=(n, 3))
    pts /= np.linalg.norm(pts, axis=1)[:, None]
    normals = -pts + 0.2 * rng.normal(size=(n, 3))
    D = rng.normal(size=(3 * n, m))
    K = np.diag(rng.uniform(0.5, 5.0, 3 * n))
    load = 0.3 * rng.normal(size=6)
    return Grasp.from_arrays(pts, normals, D, K, mu=rng.uniform(0.5, 1.0, n), f_min=0.1,
                             f_max=rng.uniform(8.0, 12.0, n), load=load)
