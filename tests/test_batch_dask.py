"""A real Dask cluster on 127.0.0.1: a scheduler and two workers started here, the batch compared row by row with the
local engine, one worker killed mid-run (the result still complete, without duplicates); everything stopped."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT
from test_batch import DATASET, HAND, SETTINGS, TOL, dataset_rows, without_time, write_table

pytest.importorskip("distributed")
pytestmark = pytest.mark.skipif(not (DATASET / "grasps.jsonl").is_file(), reason="shared dataset not present")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask() -> str:
    exe = Path(sys.executable).parent / "dask"
    if not exe.exists():
        pytest.skip("the dask command is not installed")
    return str(exe)


@pytest.fixture()
def cluster(tmp_path):
    """``(address, [worker processes])``; every process started is stopped by its PID, also on failure."""
    env = dict(os.environ)
    env["POWERGRASP_BACKEND"] = "numpy"
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), str(ROOT / "cli"), env.get("PYTHONPATH", "")])
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs: list[subprocess.Popen] = []
    log = open(tmp_path / "dask.log", "w")
    try:
        procs.append(subprocess.Popen([_dask(), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                       "--no-dashboard"], env=env, stdout=log, stderr=log))
        workers = []
        for _ in range(2):
            w = subprocess.Popen([_dask(), "worker", address, "--host", "127.0.0.1", "--nthreads", "1",
                                  "--no-nanny", "--no-dashboard", "--death-timeout", "60"],
                                 env=env, stdout=log, stderr=log, cwd=tmp_path)
            procs.append(w)
            workers.append(w)
        from distributed import Client

        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=90)
        yield address, workers
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in reversed(procs):
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        log.close()


def run_killing_a_worker(table, job, address: str, victim: subprocess.Popen, output: Path):
    """``run`` the table on Dask one row per chunk, SIGKILLing ``victim`` (by PID) after 2 rows are done, while chunks
    are in flight on both workers; ``(the run's result, the progress counts seen)``."""
    from powergrasp.batch import run
    from powergrasp.batch.engines import DaskEngine

    engine = DaskEngine(address)
    seen: list[int] = []

    def progress(done: int) -> None:
        seen.append(done)
        if done >= 2 and victim.poll() is None:
            os.kill(victim.pid, signal.SIGKILL)
            victim.wait()

    try:
        res = run(table, job, engine=engine, chunk_size=1, output=output, progress=progress)
    finally:
        engine.close()
    return res, seen


def test_dask_equals_local_and_survives_a_dead_worker(tmp_path, cluster):
    from powergrasp.batch import evaluate, make_job
    from powergrasp.batch.rows import read_table

    address, workers = cluster
    settings = tmp_path / "settings.yaml"
    settings.write_text(SETTINGS)
    path = write_table(tmp_path, dataset_rows(10))
    local = evaluate(path, hand=HAND, settings=settings, tol=TOL, backend="numpy")
    on_dask = evaluate(path, hand=HAND, settings=settings, tol=TOL, scheduler=address, chunk_size=2, backend="numpy")
    assert without_time(on_dask) == without_time(local)
    import gc

    from distributed import Client

    with Client(address, timeout=60) as client:  # worker.settle: each worker froze what it held after its first chunk
        assert all(count > 1000 for count in client.run(gc.get_freeze_count).values())

    table = read_table(path)
    job = make_job(HAND, settings, folder=table.folder, source=table.source, tol=TOL, backend="numpy")
    victim = workers[0]
    res, seen = run_killing_a_worker(table, job, address, victim, tmp_path / "r.parquet")
    assert victim.returncode == -signal.SIGKILL and seen[-1] == 10 and max(seen) < 10 + 1
    import pyarrow.parquet as pq

    written = pq.read_table(tmp_path / "r.parquet")
    ids = written.column("grasp_id").to_pylist()
    assert len(ids) == len(set(ids)) == 10
    assert without_time(written) == without_time(local) == without_time(res.table)
