"""``powergrasp batch`` and ``powergrasp.batch.evaluate``: bad rows, engines agreeing row by row, resume, outputs."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT
from powergrasp.errors import InputError

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

DATASET = Path(os.environ.get("POWERGRASP_DEXGRASPNET", ROOT.parent / "shared" / "datasets" / "dexgraspnet_shadow"))
HAND = DATASET / "hand" / "shadow_hand_dexgraspnet.urdf"
TOL = 2e-3  # DexGraspNet leaves the links a few mm from the surface
pytestmark = pytest.mark.skipif(not (DATASET / "grasps.jsonl").is_file(), reason="shared dataset not present")

SETTINGS = "root: robot0:palm\ndefaults: {mu: 0.5, f_min: 0.1, f_max: 10}\nload: {force: [0, 0, -1]}\n"


def dataset_rows(k: int, step: int = 7) -> list[dict]:
    lines = (DATASET / "grasps.jsonl").read_text().splitlines()
    return [json.loads(lines[i]) for i in range(0, step * k, step)][:k]


def write_table(tmp: Path, rows: list[dict], name: str = "grasps.jsonl", raw_lines: tuple[str, ...] = ()) -> Path:
    """The rows as JSON Lines in ``tmp`` with the dataset's objects linked beside (relative mesh paths)."""
    (tmp / "objects").exists() or (tmp / "objects").symlink_to(DATASET / "objects")
    path = tmp / name
    path.write_text("\n".join([json.dumps(r) for r in rows] + list(raw_lines)) + "\n")
    return path


@pytest.fixture()
def settings(tmp_path) -> Path:
    p = tmp_path / "settings.yaml"
    p.write_text(SETTINGS)
    return p


def _env() -> dict:
    env = dict(os.environ)
    env["POWERGRASP_BACKEND"] = "numpy"
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), str(ROOT / "cli"), env.get("PYTHONPATH", "")])
    return env


def batch_cmd(*args) -> list[str]:
    return [sys.executable, "-m", "powergrasp_cli", "batch", str(HAND), *map(str, args), "--backend", "numpy"]


def without_time(table) -> list[dict]:
    rows = table.to_pylist()
    for r in rows:
        r.pop("time_s")
    return rows


def test_bad_rows_are_input_errors_naming_the_field(tmp_path, settings):
    from powergrasp.batch import evaluate

    good = dataset_rows(2)
    bad_joint = dict(good[0], grasp_id="bad-joint", configuration={**good[0]["configuration"], "robot0:XXJ9": 0.1})
    bad_link = dict(good[0], grasp_id="bad-link",
                    contacts=[{"link": "robot0:nolink", "point": [0, 0, 0], "normal": [1, 0, 0], "frame": "world"}])
    bad_mesh = dict(good[0], grasp_id="bad-mesh", object={**good[0]["object"], "mesh": "objects/missing.obj"})
    nan_pose = dict(good[0], grasp_id="nan-pose", hand_pose=[0, 0, 0, float("nan"), 0, 0])
    no_conf = {k: v for k, v in good[0].items() if k != "configuration"} | {"grasp_id": "no-conf"}
    rows = [good[0], bad_joint, bad_link, bad_mesh, nan_pose, no_conf, good[1]]
    path = write_table(tmp_path, rows, raw_lines=("{not json",))
    text = path.read_text().replace("NaN", "NaN")  # json.dumps writes NaN: the JSON Lines NaN token
    path.write_text(text)
    out = evaluate(path, hand=HAND, settings=settings, tol=TOL).to_pylist()
    assert [r["grasp_id"] for r in out[:7]] == [r["grasp_id"] for r in rows]
    status = [r["status"] for r in out]
    assert status[0] in ("ok", "infeasible") and status[6] in ("ok", "infeasible")
    assert status[1:6] == ["input_error"] * 5 and status[7] == "input_error"
    msg = [r["message"] for r in out]
    assert "row 1: configuration.robot0:XXJ9: unknown joint" in msg[1]
    assert "contacts[0].link: unknown link 'robot0:nolink'" in msg[2]
    assert "objects/missing.obj: object.mesh: file not found" in msg[3]
    assert "hand_pose[3]: must be finite" in msg[4]
    assert "row 5: configuration: missing" in msg[5]
    assert "line 8: not JSON" in msg[7]
    for r in out[1:6]:
        assert r["n"] is None and r["V"] is None
    # extra columns carried through (the dataset's own ids)
    assert out[0]["source"]["object_code"] == good[0]["source"]["object_code"] and out[7]["source"] is None


def test_rows_refuse_the_settings_keys_and_simulates_not_ignore_them(tmp_path, settings, cli):
    """A row that gives a key only the settings give (actuated, root, transmission, defaults, torque_limits) or one a
    batch does not read (simulate's history, controller) is an input_error naming it, in JSON Lines and in Parquet
    alike (a Parquet column was carried through and its value ignored, as torque_limits was in every table); a null
    value is an absent key; the column is still carried through. Settings with history or controller are exit 2."""
    from powergrasp.batch import evaluate, make_job
    from powergrasp.batch.rows import REFUSED_KEYS, SHARED_KEYS

    good = dataset_rows(1)[0]
    values = {"actuated": ["robot0:FFJ3"], "root": "robot0:palm", "transmission": {"matrix": [[1.0]]},
              "defaults": {"mu": 0.1}, "torque_limits": {"robot0:FFJ3": 1e-6}, "history": [{"t": 0.0}],
              "controller": {"duration": 1.0}}
    assert set(values) == set(REFUSED_KEYS)
    rows = [good] + [dict(good, grasp_id=k, **{k: v}) for k, v in values.items()] + [dict(good, grasp_id="null",
                                                                                          root=None)]
    out = evaluate(write_table(tmp_path, rows), hand=HAND, settings=settings, tol=TOL, backend="numpy").to_pylist()
    assert out[0]["status"] in ("ok", "infeasible") and out[-1]["status"] == out[0]["status"]
    for k, r in zip(values, out[1:-1]):
        assert r["status"] == "input_error" and r["n"] is None, r
        why = "is shared by every row: give it in --settings" if k in SHARED_KEYS else "is not read by powergrasp batch"
        assert f"row {list(values).index(k) + 1}: {k}: {why}" in r["message"]
    assert out[5]["torque_limits"] == values["torque_limits"] and out[0]["torque_limits"] is None  # carried through
    # Parquet: the same rule (a struct column of torque limits, null in the other rows)
    tab = pa.table({"grasp_id": ["a", "b"], "configuration": [good["configuration"]] * 2,
                    "hand_pose": [good["hand_pose"]] * 2, "object": [good["object"]] * 2,
                    "torque_limits": [{"robot0:FFJ3": 1e-6}, None]})
    pq.write_table(tab, tmp_path / "grasps.parquet")
    got = evaluate(tmp_path / "grasps.parquet", hand=HAND, settings=settings, tol=TOL, backend="numpy").to_pylist()
    assert got[0]["status"] == "input_error" and "row 0: torque_limits: is shared by every row" in got[0]["message"]
    assert got[1]["status"] == out[0]["status"] and got[1]["V"] == out[0]["V"]
    assert got[0]["torque_limits"] == {"robot0:FFJ3": 1e-6} and got[1]["torque_limits"] is None
    # settings: simulate's keys are refused, naming the file and the key
    for key, value in (("history", "[{t: 0.0}]"), ("controller", "{duration: 1.0}")):
        bad = tmp_path / f"settings_{key}.yaml"
        bad.write_text(SETTINGS + f"{key}: {value}\n")
        with pytest.raises(InputError) as info:
            make_job(HAND, bad)
        assert info.value.field == key and info.value.file == str(bad)
        res = cli(*batch_cmd(tmp_path / "grasps.parquet", "--settings", bad, "-o", tmp_path / f"{key}.parquet")[3:])
        assert res.code == 2 and f"settings_{key}.yaml: {key}: is not read by powergrasp batch" in res.err
        assert not (tmp_path / f"{key}.parquet").exists()


def test_engines_agree_row_by_row_and_parquet_input(tmp_path, settings):
    from powergrasp.batch import evaluate

    rows = dataset_rows(8)
    path = write_table(tmp_path, rows)
    serial = evaluate(path, hand=HAND, settings=settings, tol=TOL, chunk_size=3, backend="numpy")
    pool = evaluate(path, hand=HAND, settings=settings, tol=TOL, chunk_size=2, workers=2, backend="numpy")
    assert without_time(serial) == without_time(pool)
    got = serial.to_pylist()
    assert {r["status"] for r in got} <= {"ok", "infeasible"} and any(r["status"] == "ok" for r in got)
    for r in got:
        assert r["n"] >= 4 and r["m"] == 22 and r["g"] >= r["h"] >= 0 and r["time_s"] > 0
        if r["status"] == "ok":
            assert r["V"] > 0 and r["min_margin"] > 0 and r["max_load"] is not None and r["max_load"] >= 0
            assert math.isfinite(r["tau[robot0:THJ0]"])
    # the same rows from Parquet (struct/map columns, nulls as absent keys)
    tab = pa.Table.from_pylist(rows)
    pq.write_table(tab, tmp_path / "grasps.parquet")
    from_parquet = evaluate(tmp_path / "grasps.parquet", hand=HAND, settings=settings, tol=TOL, backend="numpy")
    a, b = without_time(serial), without_time(from_parquet)
    for r in a + b:
        r.pop("source")
    assert a == b


def test_contacts_given_rows_and_python_rows(settings):
    """Rows with their own contacts (world frame) in Python: hand_pose moves the hand, not the given points."""
    from powergrasp.batch import evaluate

    row = dataset_rows(1)[0]
    found = evaluate([row], hand=HAND, settings=settings, tol=TOL, folder=DATASET).to_pylist()[0]
    assert found["n"] >= 4
    moved = dict(row, hand_pose=[x + (0.5 if i == 0 else 0) for i, x in enumerate(row["hand_pose"])])
    far = evaluate([moved], hand=HAND, settings=settings, tol=TOL, folder=DATASET).to_pylist()[0]
    assert far["status"] == "input_error" and "object: no link surface within" in far["message"]


def test_quality_columns(settings):
    """The classic metrics when asked: eps_l1 (hull of the union of the edge wrenches, total normal force <= 1)
    <= eps_linf (Minkowski sum, each normal force <= 1: it contains that hull); closure iff eps > 0."""
    from powergrasp.batch import evaluate

    rows = dataset_rows(3)
    got = evaluate(rows, hand=HAND, settings=settings, tol=TOL, folder=DATASET, quality=True).to_pylist()
    plain = evaluate(rows[:1], hand=HAND, settings=settings, tol=TOL, folder=DATASET).to_pylist()
    assert "epsilon_l1" not in plain[0]
    for r in got:
        assert r["epsilon_l1"] >= 0 and r["epsilon_l1"] <= r["epsilon_linf"] + 1e-9
        assert r["force_closure"] == (r["epsilon_l1"] > 0)


def _wait_for(cond, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.05)
    return False


def test_resume_after_sigint_equals_uninterrupted_run(tmp_path, settings, cli):
    rows = dataset_rows(40, step=2)  # 20 chunks: the interrupt comes well before the last (rows take ~20 ms)
    path = write_table(tmp_path, rows)
    out = tmp_path / "r.parquet"
    parts = tmp_path / "r.parquet.parts"
    args = batch_cmd(path, "--settings", settings, "--tol", TOL, "-o", out, "--workers", "1", "--chunk-size", "2")
    proc = subprocess.Popen(args, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert _wait_for(lambda: parts.is_dir() and len(list(parts.glob("chunk-*.parquet"))) >= 2, 120)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    assert "--resume" in err and not out.exists()
    kept = {p.name: p.stat().st_mtime_ns for p in parts.glob("chunk-*.parquet")}
    assert 2 <= len(kept) < 20
    again = cli(*batch_cmd(path, "--settings", settings, "--tol", TOL, "-o", out, "--chunk-size", "2")[3:])
    assert again.code == 2 and "--resume" in again.err  # partial results are never replaced silently
    done = subprocess.run(args + ["--resume"], env=_env(), capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr
    assert f"({len(kept)} chunk(s) from the earlier run)" in " ".join(done.stderr.split())
    resumed = pq.read_table(out)
    from powergrasp.batch import evaluate

    whole = evaluate(path, hand=HAND, settings=settings, tol=TOL, backend="numpy")
    assert resumed.num_rows == len(rows) and without_time(resumed) == without_time(whole)
    assert not parts.exists()
    refused = cli(*args[3:])
    assert refused.code == 2 and "file exists" in refused.err


def test_fail_fast_and_bad_table(tmp_path, settings, cli, monkeypatch):
    monkeypatch.setenv("POWERGRASP_BACKEND", "numpy")
    rows = dataset_rows(2)
    rows[0] = dict(rows[0], hand_pose=[0, 0, 0, 0, 0])
    path = write_table(tmp_path, rows)
    res = cli(*batch_cmd(path, "--settings", settings, "--tol", TOL, "-o", tmp_path / "r.parquet", "--workers", "0",
                         "--fail-fast")[3:])
    assert res.code == 2 and "row 0" in res.err and "hand_pose" in res.err
    assert not (tmp_path / "r.parquet").exists()
    bad = tmp_path / "settings_bad.yaml"
    bad.write_text(SETTINGS + "contacts: [{link: a, point: [0, 0, 0], normal: [1, 0, 0]}]\n")
    res = cli(*batch_cmd(path, "--settings", bad, "-o", tmp_path / "s.parquet")[3:])
    assert res.code == 2 and "settings_bad.yaml: contacts: a settings file has no contacts" in res.err
    empty = tmp_path / "empty.jsonl"
    empty.write_text("\n")
    res = cli(*batch_cmd(empty, "-o", tmp_path / "e.parquet")[3:])
    assert res.code == 2 and "has no rows" in res.err
    res = cli(*batch_cmd(path, "-o", tmp_path / "e.parquet", "--chunk-size", "0")[3:])
    assert res.code == 2 and "--chunk-size" in res.err


def test_summary_counts_and_quantiles():
    from powergrasp.batch import summary

    tab = pa.table({"status": ["ok", "ok", "infeasible", "input_error"], "h": [1, 3, 2, None],
                    "V": [1.0, 3.0, None, None], "min_margin": [0.5, 0.1, None, None], "time_s": [0.1] * 4})
    s = summary(tab)
    assert s["status"] == {"ok": 2, "input_error": 1, "infeasible": 1, "error": 0}
    assert s["h"]["median"] == 2 and s["V"]["max"] == 3.0 and np.isclose(s["min_margin"]["min"], 0.1)


def test_summary_table_says_which_rows_each_distribution_covers(capsys):
    """h is known for every analysed row (an infeasible one too), V and the margin only for the feasible rows: each
    printed distribution says which rows it covers (the table's title said "over the feasible rows" for all three),
    with its count."""
    from powergrasp.batch import summary
    from powergrasp_cli.commands.batch import _render

    tab = pa.table({"status": ["ok", "ok", "infeasible", "input_error"], "h": [1, 3, 2, None],
                    "V": [1.0, 3.0, None, None], "min_margin": [0.5, 0.1, None, None], "time_s": [0.1] * 4})
    capsys.readouterr()
    _render(summary(tab))
    text = capsys.readouterr().out
    assert "over the feasible rows" not in text
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip("│┃ ").split("│")]
        if len(cells) == 7:
            rows[cells[0]] = cells[1:]
    assert rows["h (analysed rows)"][0] == "3" and rows["h (analysed rows)"][3] == "2"  # count, median
    assert rows["V (feasible rows)"][0] == "2" and rows["V (feasible rows)"][5] == "3"  # count, max
    assert rows["smallest margin (feasible rows)"][0] == "2" and rows["smallest margin (feasible rows)"][1] == "0.1"


def test_worker_processes_freeze_what_they_hold_the_callers_process_does_not(tmp_path, settings):
    """``worker.settle``: after its first chunk a pool worker moves what it holds (modules, hand, shapes, meshes) out
    of the garbage collector's sight; the Python API's own process (``workers=0``) never freezes the caller's
    objects."""
    import gc

    from powergrasp.batch import make_job, run
    from powergrasp.batch.engines import LocalEngine
    from powergrasp.batch.rows import read_table
    from powergrasp.batch.worker import evaluate_chunk

    table = read_table(write_table(tmp_path, dataset_rows(4)))
    job = make_job(HAND, settings, folder=table.folder, source=table.source, tol=TOL, backend="numpy")
    before = gc.get_freeze_count()
    evaluate_chunk(job, 0, table.rows[:2])
    evaluate_chunk(job, 2, table.rows[2:])
    assert gc.get_freeze_count() == before
    engine = LocalEngine(1)
    try:
        pool = engine._pool_for(job)
        assert pool.submit(gc.get_freeze_count).result() == 0  # the job loaded, no chunk yet
        serial = run(table, job, chunk_size=2)
        pooled = run(table, job, engine=engine, chunk_size=2)
        frozen = pool.submit(gc.get_freeze_count).result()
        assert frozen > 1000  # the worker's modules, hand and meshes
        run(table, job, engine=engine, chunk_size=2)
        assert pool.submit(gc.get_freeze_count).result() == frozen  # once per job
    finally:
        engine.close()
    assert without_time(serial.table) == without_time(pooled.table)


def test_contacts_command_places_the_hand_as_a_batch_row_does(tmp_path, cli):
    """``powergrasp contacts --hand-pose`` (a dataset's wrist pose) writes the contacts a batch row finds for the same
    grasp (``--one-point``: one per touching shape, as the batch), with ``hand_pose:``; read back with the batch's
    settings the file gives the row's D; and placing the hand by T equals placing the object by T^-1, the contacts
    moved by T."""
    import yaml

    from powergrasp.batch import make_job
    from powergrasp.batch.rows import rows_table
    from powergrasp.batch.worker import _spec, context
    from powergrasp.contact_search import pose_matrix, pose_vector
    from powergrasp.loading import build_grasp, load_grasp

    row = dataset_rows(3)[1]
    obj = row["object"]
    conf = tmp_path / "conf.yaml"
    conf.write_text(yaml.safe_dump({"configuration": row["configuration"]}))
    mesh = DATASET / obj["mesh"]
    scale = str(obj["scale"])

    def contacts(out, *extra):
        res = cli("contacts", HAND, "--object", mesh, "--scale", scale, "--configuration", conf, "--one-point",
                  "--tol", TOL, "-o", out, "-q", *extra)
        assert res.code == 0, res.err
        return yaml.safe_load(out.read_text())

    placed = contacts(tmp_path / "placed.yaml", "--hand-pose", " ".join(repr(x) for x in row["hand_pose"]))
    assert len(placed["contacts"]) >= 4
    assert np.allclose(placed["hand_pose"], row["hand_pose"], rtol=1e-8, atol=1e-10)
    job = make_job(HAND, yaml.safe_load(SETTINGS), folder=DATASET, tol=TOL, backend="numpy")
    ctx = context(job)
    table = rows_table([row], str(DATASET))
    spec = _spec(ctx, table.rows[0], 0)
    assert [c["link"] for c in placed["contacts"]] == [c.link for c in spec.contacts]
    assert [c["name"] for c in placed["contacts"]] == [c.name for c in spec.contacts]
    for c, s in zip(placed["contacts"], spec.contacts):
        assert np.allclose(c["point"], s.point, rtol=0, atol=1e-9) and np.allclose(c["normal"], s.normal, atol=1e-8)
    # read back with the batch's settings: the row's grasp (D from the placed hand)
    merged = tmp_path / "merged.yaml"
    merged.write_text((tmp_path / "placed.yaml").read_text() + SETTINGS)
    from_file = load_grasp(HAND, merged).grasp
    from_row = build_grasp(ctx.hand, spec, ctx.part).grasp
    assert from_file.joint_names == from_row.joint_names and from_file.n == from_row.n
    assert np.allclose(from_file.D, from_row.D, rtol=0, atol=1e-7 * np.abs(from_row.D).max())
    # hand placed by T == object placed by T^-1, contacts moved by T
    T = pose_matrix(row["hand_pose"])
    moved = contacts(tmp_path / "moved.yaml", "--pose", " ".join(repr(float(x)) for x in pose_vector(np.linalg.inv(T))))
    assert "hand_pose" not in moved and len(moved["contacts"]) == len(placed["contacts"])
    R, t = T[:3, :3], T[:3, 3]
    for a, b in zip(moved["contacts"], placed["contacts"]):
        assert a["link"] == b["link"]
        assert np.allclose(R @ np.array(a["point"]) + t, b["point"], atol=1e-8)
        assert np.allclose(R @ np.array(a["normal"]), b["normal"], atol=1e-7)
    bad = cli("contacts", HAND, "--object", mesh, "--scale", scale, "--hand-pose", "0 0 nan 0 0 0", "-o",
              tmp_path / "bad.yaml")
    assert bad.code == 2 and "--hand-pose: must be finite" in bad.err and not (tmp_path / "bad.yaml").exists()
