"""The engines that run a batch's chunks: in this process, a pool of local processes, or a Dask cluster.

Every engine runs the same task, :func:`powergrasp.batch.worker.evaluate_chunk` ``(job, start, rows)``, and
hands each finished chunk to ``on_done(k, start, records)`` in this process (the caller writes it), in the order
the chunks finish. A record depends only on its row and the job, so the results are the same row by row whatever
the engine and the number of workers (the ``time_s`` column aside).

* :class:`SerialEngine`: this process (``workers=0``; the Python API's default).
* :class:`LocalEngine`: ``workers`` processes (default: every core, :func:`os.process_cpu_count`), started by
  ``spawn``; each loads the job once (the hand, the kernels) before its first chunk. Each chunk is shared by the
  workers (one task of consecutive rows each, the chunk written when all are done), so none is left waiting while
  another finishes the last chunk. Ctrl-C in the driver stops them; they ignore it themselves (the driver decides
  what is kept).
* :class:`DaskEngine`: a running ``dask.distributed`` scheduler (``tcp://host:8786``); each chunk is one task,
  retried on another worker when its worker dies (the scheduler's rescheduling, plus ``retries`` for errors).
  The workers need powergrasp and the same files (hand, meshes) at the same paths.
"""

from __future__ import annotations

import os
import signal
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from ..errors import InputError
from .worker import Job, context, evaluate_chunk

__all__ = ["Chunk", "SerialEngine", "LocalEngine", "DaskEngine", "default_workers", "make_engine"]

Chunk = tuple[int, int, list]
"""``(k, start, rows)``: chunk k holds the rows ``start, start + 1, ...``."""
OnDone = Callable[[int, int, list], None]


def default_workers() -> int:
    """The number of cores this process may use."""
    count = getattr(os, "process_cpu_count", None)
    n = count() if count is not None else None
    if n is None:
        try:
            n = len(os.sched_getaffinity(0))
        except (AttributeError, OSError):
            n = os.cpu_count()
    return max(1, int(n or 1))


class SerialEngine:
    """Every chunk in this process, one after the other."""

    name = "serial"
    workers = 1

    def run(self, job: Job, chunks: Iterable[Chunk], on_done: OnDone) -> None:
        for k, start, rows in chunks:
            on_done(k, start, evaluate_chunk(job, start, rows))


def _init_worker(job: Job, blas_threads: int | None = None) -> None:
    """A pool process: Ctrl-C is the driver's to handle; ``blas_threads`` BLAS threads (one per worker when the
    workers fill the cores: theirs would only compete, and wait spinning); load the job (the hand; the kernels'
    module) once. After its first chunk the process moves what it holds out of the garbage collector's sight
    (:func:`powergrasp.batch.worker.settle`)."""
    from .worker import mark_pool_worker

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if blas_threads is not None:
        from ..blas import library

        lib = library()
        if lib is not None and lib.set_threads is not None:
            lib.set_threads(blas_threads)
    mark_pool_worker()
    context(job)


def _bounded(chunks: Iterable[Chunk], submit: Callable[[Chunk], Any], wait_one: Callable[[set], tuple[Any, set]],
             limit: int, finish: Callable[[Any], None]) -> None:
    """Submit chunks with at most ``limit`` in flight; ``finish`` each as it completes."""
    pending: set = set()
    it: Iterator[Chunk] = iter(chunks)
    exhausted = False
    while True:
        while not exhausted and len(pending) < limit:
            try:
                pending.add(submit(next(it)))
            except StopIteration:
                exhausted = True
        if not pending:
            return
        done, pending = wait_one(pending)
        for fut in done:
            finish(fut)


def pieces(start: int, rows: list, workers: int) -> list[tuple[int, list]]:
    """A chunk's rows as ``workers`` tasks of consecutive rows ``(start, rows)`` (at least one row each): the
    workers share every chunk, so none waits for another's last chunk (the chunk is still written as one)."""
    n = len(rows)
    size = max(1, -(-n // max(1, workers)))
    return [(start + i, rows[i : i + size]) for i in range(0, n, size)] or [(start, rows)]


class _Pieces:
    """The tasks of one chunk (:func:`pieces`); done when all are, its records in row order."""

    def __init__(self, k: int, start: int, futures: list):
        self.k, self.start, self.futures = k, start, futures

    def done(self) -> bool:
        return all(f.done() for f in self.futures)

    def records(self) -> list:
        return [r for f in self.futures for r in f.result()]


class LocalEngine:
    """A pool of ``workers`` local processes (each chunk split in ``workers`` tasks: :func:`pieces`)."""

    name = "local"

    def __init__(self, workers: int | None = None):
        self.workers = default_workers() if workers is None else int(workers)
        if self.workers < 1:
            raise InputError(f"must be >= 1, got {self.workers}", field="--workers")
        self._pool: Any = None
        self._job_key: str | None = None

    def _pool_for(self, job: Job) -> Any:
        """The pool (kept for the next run of the same job: its workers have the job loaded)."""
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        if self._pool is None or self._job_key != job.key:
            self.close()
            threads = max(1, default_workers() // self.workers)  # the cores each worker may use
            self._pool = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_init_worker, initargs=(job, threads))
            self._job_key = job.key
        return self._pool

    def close(self) -> None:
        """Stop the worker processes."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def run(self, job: Job, chunks: Iterable[Chunk], on_done: OnDone) -> None:
        from concurrent.futures import FIRST_COMPLETED, wait

        pool = self._pool_for(job)

        def submit(chunk: Chunk) -> _Pieces:
            k, start, rows = chunk
            return _Pieces(k, start, [pool.submit(evaluate_chunk, job, s, r) for s, r in
                                      pieces(start, rows, self.workers)])

        def wait_one(pending: set):
            while True:
                done = {c for c in pending if c.done()}
                if done:
                    return done, pending - done
                wait([f for c in pending for f in c.futures if not f.done()], return_when=FIRST_COMPLETED)

        def finish(chunk: _Pieces) -> None:
            on_done(chunk.k, chunk.start, chunk.records())

        ok = False
        try:
            _bounded(chunks, submit, wait_one, 2 * self.workers, finish)
            ok = True
        finally:
            if not ok:  # Ctrl-C or an error: stop the workers now, keep what was written
                procs = list((getattr(pool, "_processes", None) or {}).values())
                pool.shutdown(wait=False, cancel_futures=True)
                self._pool = None
                for p in procs:
                    p.terminate()
                for p in procs:
                    p.join(5)


class DaskEngine:
    """The chunks as tasks of a Dask distributed cluster."""

    name = "dask"

    def __init__(self, address: str, retries: int = 3, timeout: float = 30.0):
        try:
            from distributed import Client
        except ImportError:  # pragma: no cover (dask[distributed] is a dependency of the batch)
            raise InputError("needs dask.distributed: pip install 'dask[distributed]'", field="--scheduler") from None
        self.address = address
        self.retries = retries
        try:
            self.client = Client(address, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"cannot connect to the Dask scheduler: {exc}", file=address, field="--scheduler") from None
        self.workers = max(1, len(self.client.scheduler_info().get("workers", {})))

    def run(self, job: Job, chunks: Iterable[Chunk], on_done: OnDone) -> None:
        import uuid

        from distributed import as_completed

        meta: dict = {}
        token = f"{job.key}-{uuid.uuid4().hex[:8]}"
        finished = as_completed(loop=self.client.loop)

        def submit(chunk: Chunk):
            k, start, rows = chunk
            fut = self.client.submit(evaluate_chunk, job, start, rows, key=f"powergrasp-{token}-chunk-{k}",
                                     pure=False, retries=self.retries)
            meta[fut.key] = (k, start, fut)
            finished.add(fut)
            return fut

        def wait_one(pending: set):
            fut = next(finished)
            return {fut}, pending - {fut}

        def finish(fut) -> None:
            k, start, _ = meta.pop(fut.key)
            on_done(k, start, fut.result())

        try:
            _bounded(chunks, submit, wait_one, 2 * max(1, self.workers) + 2, finish)
        finally:
            for _k, _s, fut in list(meta.values()):
                fut.cancel()

    def close(self) -> None:
        self.client.close()


def make_engine(workers: int | None = None, scheduler: str | None = None) -> Any:
    """The engine for the options: ``scheduler`` -> Dask; ``workers == 0`` -> this process; else a local pool."""
    if scheduler:
        return DaskEngine(scheduler)
    if workers == 0:
        return SerialEngine()
    return LocalEngine(workers)
