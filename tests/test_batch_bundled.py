"""``powergrasp batch`` on rows built from the bundled fig. 6 example (no shared dataset needed, so CI runs it):
the local engines agree row by row, a real Dask cluster on 127.0.0.1 gives the same rows and survives a worker
killed mid-run, and each row equals a direct ``optimize`` of the same grasp (independent route)."""

from __future__ import annotations

import json
import signal
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import ROOT

pytest.importorskip("pyarrow")
pytest.importorskip("distributed")
from test_batch import without_time as _rows  # noqa: E402  (the rows of a result table without their timings)
from test_batch_dask import cluster, run_killing_a_worker  # noqa: E402,F401  (cluster: the fixture, processes by PID)

HAND = ROOT / "urdf" / "fig6_two_fingers.urdf"
DOC = yaml.safe_load((ROOT / "contacts" / "fig6.yaml").read_text())
SETTINGS = ("defaults: {mu: 0.7, f_min: 0.1, f_max: 10.0, stiffness: 1.0}\n"
            "actuated: [joint1, joint2, joint3, joint4, joint5, joint6]\n")


def fig6_rows(k: int) -> list[dict]:
    """k grasps of fig. 6 with loads of growing size and turning direction (some not resistible), and one bad row."""
    rows = []
    for i in range(k):
        a = 0.5 * i
        force = [2.0 * i * np.cos(a), 2.0 * i * np.sin(a), 1.0 + 1.5 * i]
        rows.append({"grasp_id": f"g{i}", "configuration": DOC["configuration"], "contacts": DOC["contacts"],
                     "object": {"origin": [1, 1.5, 1]}, "load": {"force": force}, "dataset_id": 100 + i})
    rows.append({"grasp_id": "bad", "configuration": {"no_such_joint": 0.0}, "contacts": DOC["contacts"],
                 "object": {"origin": [1, 1.5, 1]}})
    return rows


def _table(tmp: Path, rows: list[dict]) -> tuple[Path, Path]:
    path = tmp / "grasps.jsonl"
    path.write_text("\n".join(json.dumps(r) for r in rows) + "\n")
    settings = tmp / "settings.yaml"
    settings.write_text(SETTINGS)
    return path, settings


def test_rows_equal_a_direct_optimum_and_engines_agree(tmp_path) -> None:
    from powergrasp.analysis import analyze
    from powergrasp.batch import evaluate
    from powergrasp.loading import load_grasp
    from powergrasp.optimize import optimize

    path, settings = _table(tmp_path, fig6_rows(8))
    one = _rows(evaluate(path, hand=HAND, settings=settings, backend="numpy", workers=0))
    two = _rows(evaluate(path, hand=HAND, settings=settings, backend="numpy", workers=2, chunk_size=3))
    assert one == two
    assert [r["grasp_id"] for r in one] == [f"g{i}" for i in range(8)] + ["bad"]
    assert [r["dataset_id"] for r in one[:8]] == list(range(100, 108))  # extra columns carried through
    bad = one[-1]
    assert bad["status"] == "input_error" and "no_such_joint" in bad["message"]
    # the independent route: the bundled file's grasp (origin o = 0), the row's force at the row's origin c
    lg = load_grasp(HAND, ROOT / "contacts" / "fig6.yaml")
    a = analyze(lg.grasp)
    c = np.array([1, 1.5, 1.0])
    statuses = set()
    for i, r in enumerate(one[:8]):
        statuses.add(r["status"])
        assert (r["n"], r["m"], r["g"], r["h"]) == (4, 6, 6, 4)
        force = np.array(fig6_rows(8)[i]["load"]["force"])
        if r["status"] == "ok":
            sol = optimize(lg.grasp, a, load=_about(lg.grasp, force, c), backend="numpy")
            assert r["V"] == pytest.approx(sol.V, rel=1e-7), r["grasp_id"]
        else:
            assert r["status"] == "infeasible" and r["feasible"] is False, r
    assert statuses == {"ok", "infeasible"}, "the loads were chosen so that both outcomes occur"


def _about(grasp, force, at) -> np.ndarray:
    """The wrench (force; moment about the grasp's origin) of ``force`` applied at ``at`` (the row's object origin)."""
    o = np.asarray(grasp.origin, float)
    return np.concatenate([force, np.cross(np.asarray(at) - o, force)])


def test_a_real_dask_cluster_gives_the_same_rows_and_survives_a_killed_worker(tmp_path, cluster) -> None:  # noqa: F811
    from powergrasp.batch import evaluate, make_job
    from powergrasp.batch.rows import read_table

    address, workers = cluster
    path, settings = _table(tmp_path, fig6_rows(10))
    local = _rows(evaluate(path, hand=HAND, settings=settings, backend="numpy", workers=0))
    on_dask = _rows(evaluate(path, hand=HAND, settings=settings, backend="numpy", scheduler=address, chunk_size=2))
    assert on_dask == local
    table = read_table(path)
    job = make_job(str(HAND), settings, folder=table.folder, source=table.source, backend="numpy")
    victim = workers[0]
    res, _ = run_killing_a_worker(table, job, address, victim, tmp_path / "r.parquet")
    assert victim.returncode == -signal.SIGKILL
    import pyarrow.parquet as pq

    written = pq.read_table(tmp_path / "r.parquet")
    ids = written.column("grasp_id").to_pylist()
    assert len(ids) == len(set(ids)) == 11
    assert _rows(written) == local == _rows(res.table)
