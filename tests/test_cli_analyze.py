"""`powergrasp analyze`: tables, JSON keys and values, exit codes."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import FIG1, FIG1_DT, FIG1_G, FIG1_LOAD, FIG6, FIG6_D, ROOT


def run_cli(*args, check=None):
    """Run the CLI as a user would (a separate process)."""
    env = dict(os.environ)
    extra = os.pathsep.join([str(ROOT / "src"), str(ROOT / "cli")])
    env["PYTHONPATH"] = extra + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    p = subprocess.run(
        [sys.executable, "-m", "powergrasp_cli", *map(str, args)], capture_output=True, text=True, env=env, cwd=ROOT
    )
    assert "Traceback" not in p.stderr, p.stderr
    if check is not None:
        assert p.returncode == check, (p.returncode, p.stdout, p.stderr)
    return p


REQUIRED = {"contacts", "joints", "n", "m", "rank_G", "g", "q", "h", "G", "D", "K", "A", "E", "uncontrollable",
            "tolerance", "load", "particular_forces", "particular_torques"}


def test_json_fig1():
    p = run_cli("analyze", *FIG1, "--json", check=0)
    d = json.loads(p.stdout)
    assert REQUIRED <= d.keys()
    assert (d["n"], d["m"], d["rank_G"], d["g"], d["q"], d["h"]) == (3, 1, 6, 3, 1, 1)
    assert d["contacts"] == ["c1", "c2", "c3"] and d["joints"] == ["finger_joint"]
    np.testing.assert_allclose(np.array(d["D"])[:, 0], FIG1_DT, atol=1e-12)
    np.testing.assert_allclose(d["G"], FIG1_G, atol=1e-12)
    np.testing.assert_allclose(d["load"], FIG1_LOAD)
    G = np.array(d["G"])
    np.testing.assert_allclose(G @ np.array(d["particular_forces"]) + FIG1_LOAD, 0, atol=1e-10)
    assert np.array(d["E"]).shape == (9, 1)
    assert np.array(d["uncontrollable"]).shape == (9, 2)
    assert d["tolerance"] == 1e-9


def test_json_fig6_and_tol():
    d = json.loads(run_cli("analyze", *FIG6, "--json", "--tol", "1e-7", check=0).stdout)
    assert (d["g"], d["q"], d["h"]) == (6, 6, 4)
    assert d["tolerance"] == 1e-7
    np.testing.assert_allclose(d["D"], FIG6_D, atol=1e-12)
    assert len(d["particular_torques"]) == 6
    assert d["E_agrees"] is True


def test_tables_fig6():
    p = run_cli("analyze", *FIG6, check=0)
    for word in ("Structure", "controllable", "NOT controllable", "joint1", "f1_distal", "particular"):
        assert word in p.stdout


@pytest.mark.parametrize("tol", ["0", "1.5", "-1"])
def test_bad_tol(tol):
    p = run_cli("analyze", *FIG6, "--tol", tol, check=2)
    assert "--tol" in p.stderr


def test_swapped_arguments_are_explained():
    p = run_cli("analyze", FIG1[1], FIG1[0], check=2)
    assert "HAND CONTACTS" in p.stderr and "XML" in p.stderr


@pytest.mark.parametrize("cmd", [["view", "--html"], ["simulate", "--csv"]])
def test_output_that_is_a_folder_is_refused(cmd, tmp_path):
    p = run_cli(cmd[0], *FIG1, cmd[1], tmp_path, check=2)
    assert "is a folder" in p.stderr and cmd[1] in p.stderr


def test_cli_defaults_to_numpy_kernels():
    """One-shot commands use the numpy kernels (start-up dominates); POWERGRASP_BACKEND overrides."""
    code = (
        "import os, sys\n"
        "from powergrasp_cli.main import main\n"
        "try:\n"
        "    main(['optimize', sys.argv[1], sys.argv[2], '--json'])\n"
        "except SystemExit:\n"
        "    pass\n"
        "print('numba' in sys.modules, os.environ['POWERGRASP_BACKEND'], file=sys.stderr)\n"
    )
    env = dict(os.environ)
    env.pop("POWERGRASP_BACKEND", None)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), str(ROOT / "cli")] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    p = subprocess.run([sys.executable, "-c", code, *map(str, FIG6)], capture_output=True, text=True, env=env)
    assert p.stderr.strip().splitlines()[-1] == "False numpy", p.stderr
    json.loads(p.stdout)
