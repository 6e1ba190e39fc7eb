"""Benchmark rows of ``powergrasp batch`` (issue 13): grasps per second per core, worker scaling, Dask vs local.

    python benchmarks/bench_batch.py --quick     # prints the rows (the lead wires bench_batch() into run.py)

* contacts given: the Allegro power grasp (``contacts/allegro_power.yaml``, its contacts as the row's) evaluated
  row by row in one process (parse + D from Pinocchio + analysis + optimum + max load);
* contacts from the mesh: the shared DexGraspNet rows (``../shared/datasets/dexgraspnet_shadow``), contact search on
  the object mesh included;
* 2 local workers vs 1 (no Dask cluster alive meanwhile), and Dask (a scheduler and 2 workers on 127.0.0.1, started
  by docs/batch.md's commands; the workers' profiler off as recommended there, then on, Dask's default) vs 2 local
  workers: the wall time of the same batch, the engines interleaved per round (``timing.interleave``), the ratio
  paired per round.
"""

from __future__ import annotations

import contextlib
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT / "src"))
DATASET = Path(os.environ.get("POWERGRASP_DEXGRASPNET", ROOT.parent / "shared" / "datasets" / "dexgraspnet_shadow"))
SETTINGS = {"root": "robot0:palm", "defaults": {"mu": 0.5, "f_min": 0.1, "f_max": 10.0}, "load": {"force": [0, 0, -1]}}


def _per_row(ctx, rows, repeats: int) -> tuple[float, float]:
    """Median (wall, CPU) seconds per row over ``repeats`` passes (first pass untimed), on one core: one BLAS
    thread (as each worker of a pool filling the cores has; a second thread would only spin on another core). The
    CPU time of this thread is the per-core cost when other programs share the cores. What this process has loaded is
    frozen out of the garbage collector's sight while timing, as a pool worker does after loading its job
    (``engines._init_worker``): else every row's collections walk the benchmark's own objects too."""
    import gc

    from threadpoolctl import threadpool_limits

    from powergrasp.batch.worker import evaluate_row

    with threadpool_limits(limits=1, user_api="blas"):
        for i, r in enumerate(rows):
            evaluate_row(ctx, r, i)
        gc.collect()
        gc.freeze()
        ts, cs = [], []
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.thread_time()
            for i, r in enumerate(rows):
                evaluate_row(ctx, r, i)
            ts.append((time.perf_counter() - t0) / len(rows))
            cs.append((time.thread_time() - c0) / len(rows))
        gc.unfreeze()
    return statistics.median(ts), statistics.median(cs)


def _allegro_rows(k: int) -> tuple[list[dict], dict]:
    import yaml

    doc = yaml.safe_load((ROOT / "contacts" / "allegro_power.yaml").read_text())
    row = {"grasp_id": "allegro", "configuration": doc["configuration"], "contacts": doc["contacts"],
           "object": {"origin": doc["object"]["origin"]}}
    return [dict(row, grasp_id=f"allegro-{i}") for i in range(k)], {"load": {"force": [0, 0, -1]}}


def _profile(ctx, row) -> str:
    """Where one row's time goes (cProfile, the 6 largest cumulative entries of powergrasp)."""
    import cProfile
    import pstats

    from powergrasp.batch.worker import evaluate_row

    pr = cProfile.Profile()
    pr.enable()
    for _ in range(5):
        evaluate_row(ctx, row, 0)
    pr.disable()
    st = pstats.Stats(pr)
    items = []
    for (fname, _line, func), (_cc, _nc, _tt, ct, _callers) in st.stats.items():  # type: ignore[attr-defined]
        if "powergrasp" in fname and func not in ("evaluate_row", "<module>"):
            items.append((ct / 5, f"{Path(fname).stem}.{func}"))
    items.sort(reverse=True)
    return ", ".join(f"{name} {1e3 * t:.2g} ms" for t, name in items[:6])


def _row_row(Row, problem: str, task: str, max_load: bool, ctx, rows, reps: int, target: int, profiled,
             over: str = ""):
    """The Row of one per-row timing: wall and CPU time per row of ``rows`` (``reps`` passes), the target in grasps
    per second per core, and a profile of the row ``profiled``."""
    t, c = _per_row(ctx, rows, reps)
    return Row(problem, task + ("" if max_load else ", --no-max-load"), t,
               targets=[(f"≥ {target:,} grasps/s/core", 1.0 / c >= target)],
               note=f"{1 / t:,.0f} grasps/s wall, {1 / c:,.0f} per CPU second{over}; profile: {_profile(ctx, profiled)}")


@contextlib.contextmanager
def dask_cluster(workers: int, *, profile: bool):
    """A scheduler and ``workers`` workers on 127.0.0.1 started by the commands docs/batch.md shows (``dask
    scheduler``, ``dask worker --nthreads 1 --nworkers N``, the worker's statistical profiler off unless
    ``profile``); yields the address; stops every process it started, by PID."""
    import signal
    import socket
    import subprocess

    dask = Path(sys.executable).parent / "dask"
    if not dask.exists():
        raise RuntimeError("the dask command is not installed")
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]))
    if not profile:
        env["DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED"] = "False"
    procs = []
    try:
        procs.append(subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                       "--no-dashboard"], env=env, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL))
        procs.append(subprocess.Popen([str(dask), "worker", address, "--host", "127.0.0.1", "--nthreads", "1",
                                       "--nworkers", str(workers), "--no-dashboard"], env=env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(address, timeout=60) as client:
            client.wait_for_workers(workers, timeout=120)
        yield address
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def bench_batch(Row, quick: bool = True, backend: str = "auto") -> list:
    """The rows (``Row`` is benchmarks/run.py's dataclass)."""
    from powergrasp.batch import make_job, run
    from powergrasp.batch.engines import DaskEngine, LocalEngine
    from powergrasp.batch.rows import read_table, rows_table
    from powergrasp.batch.worker import context
    from timing import interleave, paired_ratio

    rows_out = []
    arows, asettings = _allegro_rows(20 if quick else 200)
    table = rows_table(arows, str(ROOT))
    for max_load in (True, False):
        job = make_job("allegro_right_hand", asettings, folder=table.folder, backend=backend, max_load=max_load)
        ctx = context(job)
        rows_out.append(_row_row(Row, "Allegro power (n=16)", f"[{backend}] batch row, contacts given (1 core)",
                                 max_load, ctx, arows, 3 if quick else 10, 1000, arows[0]))
    if not (DATASET / "grasps.jsonl").is_file():
        return rows_out
    tab = read_table(DATASET / "grasps.jsonl")
    sample = tab.rows[:: 5 if quick else 1]
    for max_load in (False, True):
        dj = make_job(DATASET / "hand" / "shadow_hand_dexgraspnet.urdf", SETTINGS, folder=tab.folder,
                      source=tab.source, tol=2e-3, backend=backend, max_load=max_load)
        dctx = context(dj)
        rows_out.append(_row_row(Row, "DexGraspNet Shadow (m=22)",
                                 f"[{backend}] batch row, contacts from the mesh (1 core)", max_load, dctx, sample,
                                 1 if quick else 3, 200, sample[2], f" over {len(sample)} rows"))
    if "--rows-only" in sys.argv:
        return rows_out
    # engines: the same batch, wall time; pools kept warm across rounds (start-up is not per batch)
    big = rows_table(tab.rows * (1 if quick else 4), tab.folder, tab.source)
    rounds = 2 if quick else 5

    def batch(engine):
        return lambda: run(big, dj, engine=engine, chunk_size=16)

    one, two = LocalEngine(1), LocalEngine(2)
    # 1 vs 2 local workers with no Dask cluster alive: an idle one (scheduler, nannies, workers) takes ~17 % of a core
    with tempfile.TemporaryDirectory():
        T = interleave({"1 worker": batch(one), "2 workers": batch(two)}, rounds, warmup=1)
    one.close()
    r12 = paired_ratio(T["2 workers"], T["1 worker"])
    rows_out.append(Row("DexGraspNet Shadow", f"[{backend}] batch of {len(big.rows)} rows: 2 local workers vs 1",
                        T["2 workers"].median, "1 worker", T["1 worker"].median, stats=r12,
                        targets=[("≥ 1.8x", r12.median >= 1.8)], note=f"machine cores: {os.cpu_count()}"))
    for profile in (False, True):
        try:
            with dask_cluster(2, profile=profile) as address:
                dask_engine = DaskEngine(address)
                with tempfile.TemporaryDirectory():
                    T = interleave({"local 2 workers": batch(two), "dask 2 workers": batch(dask_engine)}, rounds,
                                   warmup=1)
                dask_engine.close()
        except (OSError, RuntimeError) as exc:  # the row says why there is none
            print(f"no Dask cluster: {exc}", file=sys.stderr)
            break
        rd = paired_ratio(T["dask 2 workers"], T["local 2 workers"])
        how = "profiler on (Dask's default)" if profile else "profiler off (docs/batch.md)"
        rows_out.append(Row("DexGraspNet Shadow",
                            f"[{backend}] batch of {len(big.rows)} rows: Dask (2 workers, {how}) vs local 2",
                            T["dask 2 workers"].median, "local 2 workers", T["local 2 workers"].median, stats=rd,
                            targets=[] if profile else [("Dask within 15 %", rd.median >= 1 / 1.15)],
                            note="ratio = local time / Dask time; the cluster started by docs/batch.md's commands"))
    two.close()
    return rows_out


def main() -> None:
    from run import Row  # benchmarks/run.py

    quick = "--quick" in sys.argv
    backend = "numpy" if "--numpy" in sys.argv else "auto"
    for r in bench_batch(Row, quick=quick, backend=backend):
        ratio = "" if r.stats is None else f" ratio {r.stats.median:.2f}"
        print(json.dumps({"problem": r.problem, "task": r.task, "ours_s": r.ours, "theirs_s": r.theirs,
                          "targets": r.targets, "note": r.note}) + ratio)


if __name__ == "__main__":
    main()
