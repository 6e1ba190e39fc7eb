"""Shared test pieces, defined once: paths, the paper's two grasps (as arrays and from the bundled files), random
grasps, and the two ways of running the CLI (in-process: the ``cli`` fixture; a separate process: :func:`run_cli`)."""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from powergrasp import Grasp, load_grasp

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
CONTACTS = ROOT / "contacts"
ARTIFACTS = ROOT / "test-artifacts"  # screenshots and pictures kept for a human (git-ignored)
FIG1 = (ROOT / "urdf" / "fig1_gripper.urdf", CONTACTS / "fig1.yaml")
FIG6 = (ROOT / "urdf" / "fig6_two_fingers.urdf", CONTACTS / "fig6.yaml")
FIG1_SIM = CONTACTS / "fig1_simulate.yaml"
FIG6_SIM = CONTACTS / "fig6_simulate.yaml"

S3 = np.sqrt(3.0) / 2.0


def pytest_sessionstart(session: pytest.Session) -> None:
    """Compile the numba kernels once, in the background, while the first tests run (powergrasp.backend): the
    first test that needs numba waits for it, every later one (and every subprocess) loads them from the cache.
    Not with POWERGRASP_BACKEND=numpy (a numpy-only run compiles only what a test asks for explicitly)."""
    from powergrasp.backend import env_backend, start_background_compile
    from powergrasp.errors import PowerGraspError

    try:
        if env_backend() != "numpy":
            start_background_compile()
    except PowerGraspError:  # a bad POWERGRASP_BACKEND: the tests that read it report it
        pass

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
def fig1(fig1_loaded) -> Grasp:
    """The fig. 1 grasp from the bundled files."""
    return fig1_loaded.grasp


@pytest.fixture(scope="session")
def fig6(fig6_loaded) -> Grasp:
    """The fig. 6 grasp from the bundled files."""
    return fig6_loaded.grasp


@pytest.fixture(scope="session")
def fig1_arrays() -> Grasp:
    return Grasp.from_arrays(FIG1_POINTS, FIG1_NORMALS, FIG1_DT.reshape(9, 1), FIG1_K, load=FIG1_LOAD)


@pytest.fixture(scope="session")
def fig6_arrays() -> Grasp:
    return Grasp.from_arrays(FIG6_POINTS, FIG6_NORMALS, FIG6_D, 1.0, load=FIG6_LOAD)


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


def assert_norm_close(actual, desired, *, rtol: float = 0.0, atol: float = 0.0, err_msg: str) -> None:
    """``||actual - desired|| <= atol + rtol * ||desired||`` (2-norm of the flattened arrays), for the checks that
    bound a whole vector's error rather than each entry's; the failure names the array and gives both norms and the
    largest entry-wise difference."""
    a, d = np.asarray(actual, dtype=float), np.asarray(desired, dtype=float)
    diff = a - d
    err, bound = float(np.linalg.norm(diff)), atol + rtol * float(np.linalg.norm(d))
    assert err <= bound, (f"{err_msg}: ||actual - desired|| = {err:.3g} > {bound:.3g} (atol {atol:g}, rtol {rtol:g}); "
                          f"largest entry-wise difference {float(np.abs(diff).max(initial=0.0)):.3g}")


# ----------------------------------------------------------------------------------------------- running the CLI


@dataclass
class CliResult:
    """What one run of ``powergrasp ARGS`` gave: exit code, stdout, stderr."""

    code: int
    out: str
    err: str

    def __iter__(self) -> Iterator[int | str]:
        """Unpacks as ``code, out, err``."""
        return iter((self.code, self.out, self.err))


@pytest.fixture
def cli(capsys) -> Callable[..., CliResult]:
    """Run ``powergrasp ARGS`` in-process through main(argv); returns exit code, stdout, stderr."""
    from powergrasp_cli.main import main

    def run(*args: object) -> CliResult:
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


def cli_env(**changes: str | None) -> dict[str, str]:
    """Environment of a CLI subprocess: this checkout's src/ and cli/ first on PYTHONPATH, the numpy kernels, one BLAS
    thread, no display, no debug tracebacks; then ``changes`` (a value of ``None`` removes the variable)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), str(ROOT / "cli")]
                                        + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env["POWERGRASP_BACKEND"] = "numpy"
    env["OPENBLAS_NUM_THREADS"] = "1"
    env["MPLBACKEND"] = "Agg"
    env.pop("POWERGRASP_DEBUG", None)
    for k, v in changes.items():
        if v is None:
            env.pop(k, None)
        else:
            env[k] = v
    return env


def child_setup(memory_mb: int | None = None) -> Callable[[], None]:
    """``preexec_fn`` of a CLI subprocess: its own session, at most ``memory_mb`` of address space."""

    def setup() -> None:
        if memory_mb is not None:
            resource.setrlimit(resource.RLIMIT_AS, (memory_mb << 20, memory_mb << 20))
        os.setsid()  # its own process group: a time-out kills everything it started

    return setup


def _run_child(argv: list[str], what: str, env: dict[str, str] | None, timeout: float, cwd: Path | None,
               memory_mb: int | None) -> CliResult:
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True,
                         env=env if env is not None else cli_env(), cwd=cwd, preexec_fn=child_setup(memory_mb))
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.communicate()
        pytest.fail(f"{what} did not finish within {timeout:g} s")
    return CliResult(p.returncode, out, err)


def run_cli(*args: object, env: dict[str, str] | None = None, timeout: float = 180.0, cwd: Path | None = ROOT,
            memory_mb: int | None = None) -> CliResult:
    """``python -m powergrasp_cli ARGS`` as a user runs it (a separate process; environment :func:`cli_env` unless
    given), with a time limit and optionally an address-space limit; never a traceback."""
    r = _run_child([sys.executable, "-m", "powergrasp_cli", *map(str, args)], f"powergrasp {' '.join(map(str, args))}",
                   env, timeout, cwd, memory_mb)
    assert "Traceback" not in r.err, r.err[-3000:]
    return r


def run_python(code: str, *args: object, env: dict[str, str] | None = None, timeout: float = 300.0,
               cwd: Path | None = ROOT) -> CliResult:
    """``python -c CODE ARGS`` in a fresh interpreter (environment :func:`cli_env` unless given): for what must be
    checked from a clean start (which modules an import loads, the numba cache folder, a command's backend)."""
    return _run_child([sys.executable, "-c", code, *map(str, args)], "python -c ...", env, timeout, cwd, None)
