"""`powergrasp optimize` and `powergrasp simulate` end to end (in-process, exit codes, JSON keys, files)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import FIG1, FIG1_SIM, FIG6, FIG6_POINTS, FIG6_SIM


def test_optimize_json_keys(cli):
    code, out, err = cli("optimize", *FIG6, "--json")
    assert code == 0, err
    d = json.loads(out)
    for k in ("feasible", "converged", "iterations", "grad_norm", "V", "y", "forces", "torques", "margins", "g", "q", "h"):
        assert k in d
    assert d["feasible"] and d["converged"] and (d["g"], d["q"], d["h"]) == (6, 6, 4)
    assert set(d["forces"]) == {"c1", "c2", "c3", "c4"}
    assert set(d["torques"]) == {f"joint{i}" for i in range(1, 7)}
    for m in d["margins"].values():
        assert set(m) == {"max_force", "min_normal", "friction"} and all(v < 0 for v in m.values())
    # equilibrium of the printed forces
    t = np.concatenate([d["forces"][c] for c in ("c1", "c2", "c3", "c4")])
    P = FIG6_POINTS
    f = t.reshape(4, 3)
    w = np.array(d["load"])
    np.testing.assert_allclose(f.sum(0) + w[:3], 0, atol=1e-9, err_msg="force balance of the printed forces")
    np.testing.assert_allclose(np.cross(P, f).sum(0) + w[3:], 0, atol=1e-9, err_msg="moment balance of the printed forces")


def test_optimize_table_and_options(cli):
    code, out, err = cli("optimize", *FIG1, "--method", "gradient", "--weights", "friction=2", "--max-load", "load")
    assert code == 0, err
    assert "finger_joint" in out and "smallest margin" in out and "s_max" in out
    code, out, _ = cli("optimize", *FIG1, "--json", "--weights", "1,1,1", "--max-load", "4,0,0,0,8,-4")
    d = json.loads(out)
    assert d["max_load"]["s_max"] > 1 and d["max_load"]["limiting"]


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--method", "bfgs"], "--method"),
        (["--weights", "a,b"], "--weights"),
        (["--weights", "grip=2"], "--weights"),
        (["--y0", "0,0,0,0"], "--y0"),
        (["--y0", "1,2"], "--y0"),
        (["--max-load", "1,2,3"], "--max-load"),
    ],
)
def test_optimize_bad_options_exit_2(cli, args, needle):
    code, out, err = cli("optimize", *FIG6, *args)
    assert code == 2 and needle in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_optimize_infeasible_exit_3(cli, tmp_path):
    text = FIG1[1].read_text().replace("f_max: 10.0", "f_max: 5.0")
    f = tmp_path / "tight.yaml"
    f.write_text(text)
    code, out, err = cli("optimize", FIG1[0], str(f))
    assert code == 3 and "c2.friction" in err and "c3.friction" in err and str(f) in err
    code, out, err = cli("optimize", FIG1[0], str(f), "--json")
    assert code == 3 and json.loads(out)["feasible"] is False


def test_simulate_json_csv_plot(cli, tmp_path):
    csv_f, png_f = tmp_path / "h.csv", tmp_path / "h.png"
    sim = FIG6_SIM
    code, out, err = cli("simulate", FIG6[0], sim, "--json", "--csv", str(csv_f), "--plot", str(png_f))
    assert code == 0, err
    d = json.loads(out)
    for k in ("times", "y", "torques", "V", "min_margin", "events", "stopped", "final"):
        assert k in d
    assert len(d["times"]) == 201 and not d["stopped"]
    lines = csv_f.read_text().splitlines()
    assert lines[0].startswith("run,time,w_fx") and len(lines) == 202
    assert png_f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # never overwrite without --overwrite
    code, _, err = cli("simulate", FIG6[0], sim, "--csv", str(csv_f))
    assert code == 2 and "not overwritten" in err and "--overwrite" in err


def test_simulate_two_starts_and_delay(cli):
    sim = FIG1_SIM
    code, out, err = cli("simulate", FIG1[0], sim, "--json", "--y0", "auto", "--y0=-11.9")
    assert code == 0, err
    d = json.loads(out)
    assert len(d["runs"]) == 2 and d["runs"][1]["y0"] == [-11.9]
    code, out, err = cli("simulate", *FIG6, "--delay", "0.05", "--duration", "0.3")
    assert code == 0 and "Sensor delay 0.05 s" in out


def test_simulate_bad_y0_exit_2(cli):
    code, _, err = cli("simulate", *FIG1, "--y0=-30")
    assert code == 2 and "--y0" in err and "not strictly feasible" in err


def test_simulate_unresistible_history_exit_3(cli, tmp_path):
    text = FIG6[1].read_text() + (
        "history:\n  - {kind: ramp, start: 0.1, end: 0.5, force: [0, 0, 60], at: [1, 1.5, 1]}\n"
        "controller: {duration: 0.6}\n"
    )
    f = tmp_path / "ramp.yaml"
    f.write_text(text)
    code, out, err = cli("simulate", FIG6[0], str(f), "--json")
    assert code == 3 and "cannot be resisted" in err and "Traceback" not in err
    d = json.loads(out)
    assert d["stopped"] and "null" not in out.replace("\"measured_loads\": null", "")


def test_simulate_bad_controller_yaml_exit_2(cli, tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text(FIG6[1].read_text() + "controller: {zeta: -1}\n")
    code, _, err = cli("simulate", FIG6[0], str(f))
    assert code == 2 and f"{f}: controller.zeta: must be > 0" in err
    # the other commands accept the two sections
    code, out, err = cli("optimize", FIG1[0], FIG1_SIM, "--json")
    assert code == 0 and json.loads(out)["converged"]
