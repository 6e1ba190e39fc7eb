"""`powergrasp analyze`: tables, JSON keys and values, exit codes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import FIG1, FIG1_DT, FIG1_G, FIG1_LOAD, FIG6, FIG6_D, CliResult, cli_env, run_cli, run_python


def exits(code: int, *args: object) -> CliResult:
    """``powergrasp ARGS`` in a separate process, which must exit with ``code``."""
    r = run_cli(*args)
    assert r.code == code, (r.code, r.out, r.err)
    return r


REQUIRED = {"contacts", "joints", "n", "m", "rank_G", "g", "q", "h", "G", "D", "K", "A", "E", "uncontrollable",
            "tolerance", "load", "particular_forces", "particular_torques"}


def test_json_fig1():
    p = exits(0, "analyze", *FIG1, "--json")
    d = json.loads(p.out)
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
    d = json.loads(exits(0, "analyze", *FIG6, "--json", "--tol", "1e-7").out)
    assert (d["g"], d["q"], d["h"]) == (6, 6, 4)
    assert d["tolerance"] == 1e-7
    np.testing.assert_allclose(d["D"], FIG6_D, atol=1e-12)
    assert len(d["particular_torques"]) == 6
    assert d["E_agrees"] is True


def test_tables_fig6():
    p = exits(0, "analyze", *FIG6)
    for word in ("Structure", "controllable", "NOT controllable", "joint1", "f1_distal", "particular"):
        assert word in p.out


@pytest.mark.parametrize("tol", ["0", "1.5", "-1"])
def test_bad_tol(tol):
    p = exits(2, "analyze", *FIG6, "--tol", tol)
    assert "--tol" in p.err


def test_swapped_arguments_are_explained():
    p = exits(2, "analyze", FIG1[1], FIG1[0])
    assert "HAND CONTACTS" in p.err and "XML" in p.err


@pytest.mark.parametrize("cmd", [["view", "--html"], ["simulate", "--csv"]])
def test_output_that_is_a_folder_is_refused(cmd, tmp_path):
    p = exits(2, cmd[0], *FIG1, cmd[1], tmp_path)
    assert "is a folder" in p.err and cmd[1] in p.err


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
    p = run_python(code, *FIG6, env=cli_env(POWERGRASP_BACKEND=None))
    assert p.err.strip().splitlines()[-1] == "False numpy", p.err
    json.loads(p.out)
