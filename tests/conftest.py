"""Shared fixtures: paths, the paper's two grasps (as arrays and from the bundled files), an in-process CLI runner."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from powergrasp import Grasp, load_grasp

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
FIG1 = (ROOT / "urdf" / "fig1_gripper.urdf", ROOT / "contacts" / "fig1.yaml")
FIG6 = (ROOT / "urdf" / "fig6_two_fingers.urdf", ROOT / "contacts" / "fig6.yaml")

S3 = np.sqrt(3.0) / 2.0

# The paper's printed data (docs/paper-notes.md), a = 1 m for fig. 1.
FIG1_POINTS = np.array([[0, 0, 2], [0, 2, 1], [0, 2, 3]], dtype=float)
FIG1_NORMALS = np.array([[0, 1, 0], [0, -S3, 0.5], [0, -S3, -0.5]])
FIG1_DT = np.array([0, -2, 0, 0, 0, 0, 0, 0, 0], dtype=float)
FIG1_K = np.diag([100, 1, 100, 100, 100, 100, 100, 100, 100.0])
FIG1_G = np.array(
    [
        [1, 0, 0, 1, 0, 0, 1, 0, 0],
        [0, 1, 0, 0, 1, 0, 0, 1, 0],
        [0, 0, 1, 0, 0, 1, 0, 0, 1],
        [0, -2, 0, 0, -1, 2, 0, -3, 2],
        [2, 0, 0, 1, 0, 0, 3, 0, 0],
        [0, 0, 0, -2, 0, 0, -2, 0, 0],
    ],
    dtype=float,
)
FIG1_LOAD = np.array([4, 0, 0, 0, 8, -4], dtype=float)

FIG6_POINTS = np.array([[0, 0, 1], [2, 0, 1], [0, 3, 1], [2, 3, 1]], dtype=float)
FIG6_NORMALS = np.array([[1, 0, 0], [-1, 0, 0], [1, 0, 0], [-1, 0, 0]], dtype=float)
# Printed D (12 x 6), rows x, y, z of c1 .. c4 (docs/paper-notes.md).
FIG6_D = np.array(
    [
        [0, 0, 0, 0, 0, 0], [-1, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0],
        [0, -1, -1, 0, 0, 0], [-1, 0, 0, 0, 0, 0], [0, -2, 0, 0, 0, 0],
        [0, 0, 0, 0, 0, 0], [0, 0, 0, -1, 0, 0], [0, 0, 0, 0, 0, 0],
        [0, 0, 0, 0, -1, -1], [0, 0, 0, -1, 0, 0], [0, 0, 0, 0, -2, 0],
    ],
    dtype=float,
)
FIG6_LOAD = np.array([0, 0, 1, 1.5, -1, 0], dtype=float)


@pytest.fixture(scope="session")
def fig1_loaded():
    return load_grasp(*FIG1)


@pytest.fixture(scope="session")
def fig6_loaded():
    return load_grasp(*FIG6)


@pytest.fixture(scope="session")
def fig1_arrays() -> Grasp:
    return Grasp.from_arrays(FIG1_POINTS, FIG1_NORMALS, FIG1_DT.reshape(9, 1), FIG1_K, load=FIG1_LOAD)


@pytest.fixture(scope="session")
def fig6_arrays() -> Grasp:
    return Grasp.from_arrays(FIG6_POINTS, FIG6_NORMALS, FIG6_D, 1.0, load=FIG6_LOAD)


class CliResult:
    def __init__(self, code, out, err):
        self.code, self.out, self.err = code, out, err


@pytest.fixture
def cli(capsys):
    """Run ``powergrasp ARGS`` through main(argv); returns exit code, stdout, stderr."""
    from powergrasp_cli.main import main

    def run(*args):
        capsys.readouterr()
        try:
            main([str(a) for a in args])
            code = 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        cap = capsys.readouterr()
        assert "Traceback" not in cap.err
        return CliResult(code, cap.out, cap.err)

    return run
