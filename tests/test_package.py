"""The package as a user installs it: the built wheel in a fresh virtual environment, run outside any checkout.

The wheel is built from a copy of the sources (the shared checkout gets no build/ or egg-info folder) and installed
with ``--no-deps`` into a new venv. Its dependencies (numpy, scipy, Pinocchio, ...: about 1.5 GB) are not downloaded
again: a ``.pth`` file in the new venv appends this interpreter's site-packages folders (not the checkout) to its
``sys.path``, so they are importable *after* the venv's own site-packages, which holds the installed wheel. What
runs is therefore the wheel's code and package data, never the checkout's (checked: ``powergrasp.__file__``).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import numpy as np
import pytest

from conftest import FIG6, ROOT, child_setup

from powergrasp import __version__
from powergrasp.examples import EXAMPLES, data_dir

SOURCES = ("pyproject.toml", "README.md", "LICENSE", "CHANGELOG.md", "src", "cli")


def _run(argv: list[str], env: dict[str, str], cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(argv, env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL, preexec_fn=child_setup())


def _build_wheel(tmp: Path) -> Path:
    """``python -m build --wheel --no-isolation`` of a copy of the sources (no network: the build backend is the
    one installed here; the test extra names it). Skipped, with the reason, when building is impossible."""
    try:
        import build  # noqa: F401
        import setuptools
    except ImportError as exc:
        pytest.skip(f"cannot build the wheel: {exc.name} is not installed (pip install 'powergrasp[test]')")
    if int(setuptools.__version__.split(".")[0]) < 77:
        pytest.skip(f"cannot build the wheel: setuptools {setuptools.__version__} < 77 (pyproject's build-system)")
    src = tmp / "src-copy"
    src.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc", "*.egg-info")
    for name in SOURCES:
        p = ROOT / name
        if p.is_dir():
            shutil.copytree(p, src / name, ignore=ignore)  # symbolic links are copied as the files they name
        elif p.exists():
            shutil.copy2(p, src / name)
    dist = tmp / "dist"
    r = _run([sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", str(dist), str(src)],
             dict(os.environ), tmp, timeout=180)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    wheels = list(dist.glob("powergrasp-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


def _fresh_venv(tmp: Path, wheel: Path) -> tuple[Path, dict[str, str]]:
    """A new venv with the wheel installed (``--no-deps``) and this interpreter's dependencies importable."""
    home = tmp / "venv"
    try:
        venv.EnvBuilder(with_pip=False, symlinks=os.name != "nt").create(home)
    except (OSError, subprocess.CalledProcessError) as exc:
        pytest.skip(f"cannot create a virtual environment: {exc}")
    bindir = home / ("Scripts" if os.name == "nt" else "bin")
    python = bindir / "python"
    r = _run([python.as_posix(), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], {}, tmp)
    assert r.returncode == 0, r.stderr
    purelib = Path(r.stdout.strip())
    # this interpreter's site-packages (and Pinocchio's cmeel prefix), never the checkout's src/ or cli/
    checkout = [(ROOT / d).resolve() for d in ("src", "cli", "tests")]
    deps = [p for p in sys.path if p and Path(p).name == "site-packages" and Path(p).is_dir()
            and not any(Path(p).resolve().is_relative_to(c) for c in checkout)]
    assert deps, sys.path
    (purelib / "zz_powergrasp_test_deps.pth").write_text("\n".join(deps) + "\n")
    r = _run([sys.executable, "-m", "pip", "--python", python.as_posix(), "install", "--no-deps", "--no-index", "-q",
              str(wheel)], dict(os.environ, PIP_DISABLE_PIP_VERSION_CHECK="1"), tmp, timeout=180)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "POWERGRASP", "NUMBA", "VIRTUAL_ENV"))}
    env.update(PATH=f"{bindir}{os.pathsep}{env.get('PATH', '')}", HOME=str(tmp / "home"), XDG_CACHE_HOME=str(tmp / "cache"),
               OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg", POWERGRASP_NO_BACKGROUND_COMPILE="1")
    (tmp / "home").mkdir()
    return bindir, env


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, str], Path]:
    tmp = tmp_path_factory.mktemp("wheel")
    assert not tmp.resolve().is_relative_to(ROOT.resolve()), "the test runs outside the checkout"
    wheel = _build_wheel(tmp)
    bindir, env = _fresh_venv(tmp, wheel)
    work = tmp / "work"
    work.mkdir()
    return bindir, env, work


def test_wheel_ships_the_examples_and_the_license(installed):
    bindir, env, work = installed
    wheel = next((work.parent / "dist").glob("*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    bundled = {f"powergrasp/examples_data/{p.parent.name}/{p.name}" for e in EXAMPLES.values() for p in e.files()}
    assert bundled <= names, sorted(bundled - names)
    assert "powergrasp/py.typed" in names
    assert any(n.endswith(".dist-info/licenses/LICENSE") or n.endswith(".dist-info/LICENSE") for n in names), names


def test_installed_wheel_runs_outside_the_checkout(installed):
    bindir, env, work = installed
    exe = str(bindir / "powergrasp")
    r = _run([str(bindir / "python"), "-c", "import powergrasp, powergrasp_cli; print(powergrasp.__file__);"
              " print(powergrasp_cli.__file__)"], env, work)
    assert r.returncode == 0, r.stderr
    for f in r.stdout.split():
        assert Path(f).resolve().is_relative_to((bindir.parent).resolve()), f"imported from outside the venv: {f}"

    r = _run([exe, "--version"], env, work)
    assert (r.returncode, r.stdout.strip()) == (0, f"powergrasp {__version__}"), r.stderr

    r = _run([exe, "examples", "--json"], env, work)
    assert r.returncode == 0, r.stderr
    listed = json.loads(r.stdout)
    assert [e["name"] for e in listed["examples"]] == list(EXAMPLES)
    assert Path(listed["data_dir"]).resolve().is_relative_to(bindir.parent.resolve())

    dest = work / "ex"
    r = _run([exe, "examples", "fig6", "--copy", str(dest)], env, work)
    assert r.returncode == 0, r.stderr
    for p in EXAMPLES["fig6"].files():  # byte for byte the bundled files
        assert (dest / p.name).read_bytes() == p.read_bytes()
    # never replaced without --overwrite, and then nothing is written
    (dest / "fig6.yaml").write_text("# mine\n")
    r = _run([exe, "examples", "fig6", "--copy", str(dest)], env, work)
    assert r.returncode == 2 and "--overwrite" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert (dest / "fig6.yaml").read_text() == "# mine\n"
    r = _run([exe, "examples", "fig6", "--copy", str(dest), "--overwrite"], env, work)
    assert r.returncode == 0, r.stderr

    r = _run([exe, "analyze", str(dest / "fig6_two_fingers.urdf"), str(dest / "fig6.yaml"), "--json"], env, work)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout)
    # the same analysis as the checkout's files give in this process (and the paper's g = 6, h = 4)
    from powergrasp import analyze, load_grasp

    want = analyze(load_grasp(*FIG6).grasp)
    assert (got["g"], got["h"]) == (want.g, want.h) == (6, 4)
    np.testing.assert_allclose(np.array(got["G"], dtype=float), want.grasp.G, atol=1e-12)
    r = _run([exe, "analyze", str(dest / "fig6_two_fingers.urdf"), str(dest / "fig6.yaml")], env, work)
    assert r.returncode == 0 and "h" in r.stdout, r.stderr


def test_numba_never_writes_its_cache_into_the_installed_package(installed):
    """A compiled kernel of the installed package is cached in the per-user cache folder, not next to its source."""
    pytest.importorskip("numba")
    bindir, env, work = installed
    code = ("import numpy as np, powergrasp\n"
            "from powergrasp import backend\n"
            "k = backend.kernels('numba')\n"
            "k.particular(np.zeros(6), np.zeros((2, 3, 6)), np.ones((2, 3)))\n"
            "print(powergrasp.__file__)\n")
    r = _run([str(bindir / "python"), "-c", code], dict(env, POWERGRASP_BACKEND="numba"), work, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    package = Path(r.stdout.strip()).parent
    assert package.resolve().is_relative_to(bindir.parent.resolve())
    assert not [p for p in package.rglob("*") if p.suffix in (".nbi", ".nbc")], "numba cache inside the package"
    assert list((Path(env["XDG_CACHE_HOME"]) / "powergrasp" / "numba").rglob("*.nbi")), "cached in the user folder"


def test_every_bundled_file_belongs_to_an_example():
    on_disk = {p for p in data_dir().rglob("*") if p.is_file()}
    listed = {p for e in EXAMPLES.values() for p in e.files()}
    assert on_disk == listed, sorted(map(str, on_disk ^ listed))
    # the checkout's old paths are links to the package data
    for name in ("urdf", "contacts"):
        assert (ROOT / name).is_symlink() and (ROOT / name).resolve() == (data_dir() / name).resolve()


def test_optional_dependency_missing_is_exit_2_naming_the_extra(tmp_path):
    """A feature whose extra is not installed: one line naming the extra, exit 2 (simulated by hiding matplotlib)."""
    from conftest import cli_env, run_python

    code = ("import sys\n"
            "sys.modules['matplotlib'] = None  # as if not installed: import raises ImportError(name='matplotlib')\n"
            "from powergrasp_cli.main import main\n"
            "main(sys.argv[1:])\n")
    r = run_python(code, "view", *FIG6, "--png", str(tmp_path / "x.png"), env=cli_env(), timeout=120)
    assert r.code == 2, r.err
    lines = r.err.strip().splitlines()
    assert len(lines) == 1 and "pip install 'powergrasp[viewer]'" in lines[0] and "matplotlib" in lines[0], r.err
    assert not (tmp_path / "x.png").exists()
