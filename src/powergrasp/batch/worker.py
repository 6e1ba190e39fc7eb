"""One row of a batch: merge it with the settings, find its contacts, analyse, optimise; one output record.

A :class:`Job` (picklable: paths and plain values) describes what every row shares; a :class:`Context` is a
job loaded once per worker (the hand, the link shapes, the kernels, a bounded cache of the object meshes):
:func:`context` keeps one per job key and thread. :func:`evaluate_row` never raises for a row's fault: the
record's ``status`` says what happened (``ok``, ``input_error``, ``infeasible``, ``error``: the CLI's exit codes
0, 2, 3, 1), ``message`` why, naming the row's field.
"""

from __future__ import annotations

import collections
import copy
import gc
import hashlib
import json
import math
import sys
import threading
import time
import traceback
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InfeasibleError, InputError, PowerGraspError, escape, excerpt
from .rows import NOT_READ_KEYS, NOT_READ_MESSAGE, ROW_KEYS, SHARED_KEYS

__all__ = ["Job", "Context", "context", "evaluate_row", "evaluate_chunk", "STATUSES", "MESH_CACHE"]

STATUSES = ("ok", "input_error", "infeasible", "error")
"""A row's status, for the exit codes 0, 2, 3, 1 of a single-grasp command."""

MESH_CACHE = 32
"""The most (mesh file, scale) pairs a worker keeps loaded."""


@dataclass(frozen=True)
class Job:
    """What every row of a batch shares (sent to every worker).

    Attributes:
        hand: The URDF path (absolute) or model name.
        settings: The settings document (a contacts file without contacts), already validated.
        settings_source: Its file name (messages).
        folder: The table's folder (relative mesh paths).
        source: The table's name (messages: ``grasps.jsonl: row 3: configuration.j1: ...``).
        tol: Largest link-object gap counted as contact when a row has no contacts [length].
        max_load: Compute the largest multiple of the load direction (the settings' or row's load).
        quality: Add the classic quality metrics (:func:`powergrasp.quality.classic`: force closure, epsilon).
        backend: The kernel backend of every worker, ``numba`` or ``numpy`` (:func:`powergrasp.batch.make_job` decides
            ``auto`` once for the whole batch).
    """

    hand: str
    settings: dict = field(repr=False)
    settings_source: str = "<settings>"
    folder: str = "."
    source: str = "<rows>"
    tol: float = 1e-4
    max_load: bool = True
    backend: str | None = None
    quality: bool = False

    @property
    def key(self) -> str:
        """A digest of the job (workers keep one context per key)."""
        text = json.dumps([self.hand, self.settings, self.folder, self.tol, self.max_load, self.backend, self.quality],
                          sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


class Context:
    """A job loaded in a worker: hand, the settings' spec (a row's shared sections are taken from it, not read
    again), link shapes, D's column names and the hand part they come from, kernels, meshes (LRU)."""

    def __init__(self, job: Job):
        from ..backend import kernels
        from ..loading import column_names, hand_part, load_hand
        from ..spec import parse_document

        self.job = job
        self.hand = load_hand(job.hand)
        self.settings_spec = parse_document(copy.deepcopy(job.settings), job.settings_source, job.folder,
                                            contacts_required=False)
        self.part = hand_part(self.hand, self.settings_spec)  # every row's root, actuated, transmission: found once
        self.columns = column_names(self.hand, self.settings_spec, self.part)
        # numba: compiled once for the machine; each kernel is loaded from the on-disk cache at its first call here
        self.kernels = kernels(job.backend)
        self._shapes: list | None = None
        self._geometries: list = []
        self._shape_warnings: list[str] = []
        self._meshes: collections.OrderedDict = collections.OrderedDict()
        self._below: dict[str, tuple[list, list]] = {}
        self.settled = False  # see settle()

    def shapes(self) -> tuple[list, list]:
        """The hand's link shapes and their coal geometries (made once)."""
        if self._shapes is None:
            from ..geometry import coal_geometry, link_shapes

            if self.hand.urdf is None:
                raise InputError("contact search needs the hand's URDF geometry", file=self.hand.source)
            self._shapes, self._shape_warnings = link_shapes(self.hand.urdf)
            self._geometries = [coal_geometry(s) for s in self._shapes]
        return self._shapes, self._geometries

    def shapes_below(self, root: str | None) -> tuple[list, list]:
        """:meth:`shapes` of the links below ``root`` (all: ``None``), the same lists for every row (kept)."""
        shapes, geoms = self.shapes()
        if root is None:
            return shapes, geoms
        got = self._below.get(root)
        if got is None:
            below = set(self.hand.links_below(root))
            keep = [i for i, s in enumerate(shapes) if s.link in below]
            got = self._below[root] = ([shapes[i] for i in keep], [geoms[i] for i in keep])
        return got

    def mesh(self, path: str, scale: tuple[float, float, float], shown: str) -> Any:
        """The :class:`~powergrasp.mesh.MeshShape` of a file at a scale (kept for the next rows)."""
        from ..mesh import mesh_shape

        key = (path, tuple(scale))
        if key in self._meshes:
            self._meshes.move_to_end(key)
            return self._meshes[key]
        shape = mesh_shape(path, scale, source=shown)
        self._meshes[key] = shape
        if len(self._meshes) > MESH_CACHE:
            self._meshes.popitem(last=False)
        return shape


_LOCAL = threading.local()


def context(job: Job) -> Context:
    """The worker's :class:`Context` of ``job`` (one per thread: a Pinocchio model's data is not shared)."""
    cache = getattr(_LOCAL, "contexts", None)
    if cache is None:
        cache = _LOCAL.contexts = {}
    key = job.key
    if key not in cache:
        cache.clear()
        cache[key] = Context(job)
    return cache[key]


def _document(job: Job, row: dict, index: int) -> tuple[dict, str]:
    """The contacts document of a row: the settings, the row's configuration over theirs, its object, load,
    contacts and hand_pose; and the row's name for messages."""
    source = f"{job.source}: row {index}"
    for k in row:
        if k in SHARED_KEYS and row[k] is not None:
            raise InputError("is shared by every row: give it in --settings, not per row", file=source, field=k)
        if k in NOT_READ_KEYS and row[k] is not None:
            raise InputError(NOT_READ_MESSAGE, file=source, field=k)
    doc = dict(job.settings)  # (a new top level; the settings' own values are only read)
    conf = row.get("configuration")
    if conf is None:
        raise InputError("missing: the joint values of the grasp {joint: value}", file=source, field="configuration")
    if not isinstance(conf, dict):
        raise InputError(f"must be a mapping joint: value, got {excerpt(conf)}", file=source, field="configuration")
    doc["configuration"] = {**(doc.get("configuration") or {}), **conf}
    for k in ("hand_pose", "object", "contacts", "load"):
        if row.get(k) is not None:
            doc[k] = row[k]
    return doc, source


def _grasp_id(row: dict, index: int) -> str:
    gid = row.get("grasp_id")
    if gid is None:
        return f"row {index}"
    return gid if isinstance(gid, str) else json.dumps(gid, default=str)


def _found_contacts(ctx: Context, spec, doc: dict, source: str) -> list[dict]:
    """The contacts of a row without ``contacts``: the link shapes within the tolerance of its object."""
    from ..contact_search import Primitive, find_contacts, pose_matrix
    from ..loading import hand_pose_matrix
    from ..mesh import MeshObject

    obj = spec.object
    if obj is None:
        raise InputError("missing: a row without contacts needs an object to find them from", file=source,
                         field="object")
    if obj.shape == "mesh":
        shown = obj.mesh
        raw = doc["object"].get("mesh")
        if isinstance(raw, str):
            shown = raw
        try:
            shape = ctx.mesh(obj.mesh, obj.scale, shown)
        except InputError as exc:
            raise InputError(exc.message, file=f"{source}: {exc.file}", field=exc.field, hint=exc.hint) from None
        target: Any = MeshObject(shape, pose_matrix(obj.pose))
    else:
        target = Primitive(obj.shape, obj.size, pose_matrix(obj.pose))
    q, _w = ctx.hand.configuration(spec.configuration, source=source)
    shapes, geoms = ctx.shapes_below(spec.root)
    found, _warn, nearest = find_contacts(ctx.hand, q, target, ctx.job.tol, hand_pose=hand_pose_matrix(spec),
                                          shapes=shapes, geometries=geoms, near_misses=False)
    if not found:
        where = f" (nearest: link {nearest[0]} at {nearest[1]:.4g})" if nearest else ""
        raise InputError(f"no link surface within {ctx.job.tol:g} of the object{where}", file=source, field="object",
                         hint="move the object or raise --tol")
    count = collections.Counter(c.link for c in found)
    seen: dict[str, int] = collections.Counter()
    out = []
    for c in found:
        seen[c.link] += 1
        name = c.link if count[c.link] == 1 else f"{c.link}#{seen[c.link]}"
        out.append({"name": name, "link": c.link, "frame": "world", "point": [float(x) for x in c.point],
                    "normal": [float(x) for x in c.normal]})
    return out


def _spec(ctx: Context, row: dict, index: int):
    from ..spec import parse_document, with_contacts

    job = ctx.job
    if "__error__" in row:
        raise InputError(row["__error__"], file=job.source, field=None)
    doc, source = _document(job, row, index)
    shared = ctx.settings_spec  # the settings' sections no row can change: validated once per worker
    if doc.get("contacts") is not None:
        return parse_document(doc, source, job.folder, settings=shared)
    spec = parse_document(doc, source, job.folder, contacts_required=False, settings=shared)
    doc["contacts"] = _found_contacts(ctx, spec, doc, source)
    return with_contacts(spec, doc)  # the full parse of doc, its other sections not read again


def _empty(ctx: Context, grasp_id: str) -> dict:
    rec: dict[str, Any] = {"grasp_id": grasp_id, "status": "ok", "message": "", "warnings": ""}
    for k in ("n", "m", "rank_G", "g", "q", "h", "feasible", "converged", "V", "min_margin", "limiting_contact",
              "limiting_constraint", "max_load", "max_load_limiting"):
        rec[k] = None
    for name in ctx.columns:
        rec[f"tau[{name}]"] = None
    return rec


def evaluate_row(ctx: Context, row: dict, index: int) -> dict:
    """The output record of one row (never raises for the row's own faults; see :data:`STATUSES`)."""
    from ..analysis import analyze
    from ..loading import build_grasp
    from ..optimize import optimize, robustness

    t0 = time.perf_counter()
    rec = _empty(ctx, _grasp_id(row, index))
    try:
        spec = _spec(ctx, row, index)
        loaded = build_grasp(ctx.hand, spec, ctx.part)
        grasp = loaded.grasp
        rec["warnings"] = "; ".join(loaded.warnings)
        rec["n"], rec["m"] = grasp.n, grasp.m
        # the reduced route (the dense one's numbers to round-off, ~2x faster), compiled in one call where the job's
        # backend can (numba: the common case, several times faster again)
        a = analyze(grasp, dense=False, kernels=ctx.kernels)
        rec.update(rank_G=a.rank_G, g=a.g, q=a.q, h=a.h)
        try:
            sol = optimize(grasp, a, backend=ctx.job.backend)
        except InfeasibleError as exc:
            rec.update(status="infeasible", message=exc.one_line(), feasible=False)
        else:
            c, k = sol.limiting(grasp)
            rec.update(feasible=True, converged=sol.converged, V=sol.V, min_margin=sol.min_margin,
                       limiting_contact=c, limiting_constraint=k)
            for name, tau in zip(grasp.joint_names, sol.torques):
                rec[f"tau[{name}]"] = float(tau)
            if not sol.converged:
                rec["message"] = sol.message
        if ctx.job.quality:
            from ..quality import classic

            cq = classic(grasp)
            rec.update(force_closure=cq.force_closure, epsilon_l1=float(cq.epsilon_l1),
                       epsilon_linf=float(cq.epsilon_linf))
        if ctx.job.max_load and grasp.load is not None and np.any(grasp.load) and rec["status"] == "ok":
            rob = robustness(grasp, grasp.load, a, backend=ctx.job.backend, start=sol)  # from the row's optimum
            rec["max_load"] = None if math.isnan(rob.s_max) else float(rob.s_max)
            rec["max_load_limiting"] = ", ".join(f"{c}.{k}" for c, k in rob.limiting)
    except InputError as exc:
        rec.update(status="input_error", message=exc.one_line())
    except InfeasibleError as exc:
        rec.update(status="infeasible", message=exc.one_line(), feasible=False)
    except PowerGraspError as exc:
        rec.update(status="error", message=exc.one_line())
    except Exception as exc:  # a bug: the row says so, the batch goes on
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" at {tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno}" if tb else ""
        rec.update(status="error", message=escape(f"internal error {type(exc).__name__}: {exc}{where}"))
    rec["time_s"] = time.perf_counter() - t0
    return rec


_POOL_WORKER = [False]
"""True in a local pool's worker process (:func:`mark_pool_worker`)."""


def mark_pool_worker() -> None:
    """This process is a local pool's worker (its initializer, :func:`powergrasp.batch.engines._init_worker`, says
    so before loading the job): :func:`settle` freezes it after its first chunk."""
    _POOL_WORKER[0] = True


def _worker_process() -> bool:
    """This process exists to run chunks: a local pool's worker, or a Dask worker (``distributed.get_worker``
    answers; only asked when distributed is loaded). The Python API's own process (``workers=0``) is not."""
    if _POOL_WORKER[0]:
        return True
    distributed = sys.modules.get("distributed")
    if distributed is None:
        return False
    try:
        distributed.get_worker()
    except (ValueError, AttributeError):
        return False
    return True


def settle(ctx: Context) -> None:
    """After a worker process's first chunk of a job: move what the process holds (its engine's modules, the hand,
    the kernels, the link shapes and meshes the chunk loaded) out of the garbage collector's sight
    (``gc.freeze``). They live as long as the worker, and every full collection of later rows would walk them again.
    One rule for every engine's workers, local and Dask (whose own objects are many); its gain is within the benchmark
    machine's noise. Not in the caller's process (the Python API with ``workers=0``): its objects are the caller's."""
    if ctx.settled:
        return
    ctx.settled = True
    if _worker_process():
        gc.collect()
        gc.freeze()


def evaluate_chunk(job: Job, start: int, rows: list[dict]) -> list[dict]:
    """The records of the rows ``start, start + 1, ...`` (the task every engine runs)."""
    ctx = context(job)
    records = [evaluate_row(ctx, row, start + k) for k, row in enumerate(rows)]
    settle(ctx)
    return records


__all__ += ["ROW_KEYS"]
