"""The contacts file: parse and validate YAML into a frozen :class:`GraspSpec`.

Schema (see README for the full description)::

    configuration: {joint: value, ...}     # rad or length, by joint name
    actuated: [joint, ...]                 # columns of D, in this order
    root: link                             # the hand's root link (joints above it fixed)
    transmission: [[...], ...]             # joints x actuators (or {matrix, joints, actuators})
    object: {origin: [x, y, z],            # reference point of moments
             shape: cylinder|sphere|box, size: [...], pose: [x, y, z, roll, pitch, yaw]}  # optional, for drawing
             # or a mesh: {mesh: file.obj, scale: s, pose: [...]}  (path relative to the file's folder)
    hand_pose: [x, y, z, roll, pitch, yaw] # places the URDF root link in the world (default: identity)
    torque_limits: urdf | {joint: limit}   # |tau_k| <= limit, tau = D^T t (actuators with a transmission)
    defaults: {mu, f_min, f_max, stiffness, model, mu_torsion}
    contacts:
      - {name, link, point, normal, frame: link|world, model: point|soft|frictionless, mu, mu_torsion, f_min, f_max,
         stiffness, snap}
    load: {force: [3], at: [3], moment: [3]}  or  {wrench: [6]}

Every problem raises :class:`~powergrasp.errors.InputError` naming the file
and the field (``contacts[2].normal``).

The file is read by :mod:`powergrasp.yamlio` (at most 1 MiB, no duplicate keys, bounded aliases
and nesting, YAML 1.2 floats such as ``1e3``), and every number of it, in every section
(``history:`` and ``controller:`` too), follows one rule (:meth:`_Reader.number`): a finite
integer or float of magnitude at most :data:`MAX_NUMBER` (1e15). A file lists at most
:data:`MAX_CONTACTS` contacts.
"""

from __future__ import annotations

import collections
import math
import os
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping

import numpy as np

from .contact_models import FRICTIONLESS, MODELS, POINT, SOFT
from .errors import InputError, escape, excerpt, got, key_text, one_of, suggest, value_kind
from .records import frozen_record
from .yamlio import load_yaml, read_text, read_yaml

__all__ = [
    "ContactSpec", "GraspSpec", "ObjectSpec", "TransmissionSpec", "read_spec", "parse_spec", "DEFAULTS", "OBJECT_SIZES",
    "MAX_NUMBER", "MAX_CONTACTS", "suggest", "read_configuration", "parse_document", "with_contacts",
]

MAX_NUMBER = 1e15
"""The largest magnitude of any number in a contacts file (coordinates, forces, gains, times, ...).

Larger values are refused (exit code 2) naming the field: 1e308 coordinates or 10**400 would
overflow the geometry (squares, SVDs) and cannot be a hand's dimensions in any unit.
"""

_MAX_TEXT = "1e15"  # MAX_NUMBER as messages write it

MAX_CONTACTS = 2000
"""The most contacts a file may list.

The analysis takes O(n (m + 6)^2) time and O(n (m + 6)) memory beyond the grasp itself (``powergrasp.analysis``:
2,000 contacts on a 16-joint hand in about 0.15-0.6 s); the grasp keeps K as a dense (3n)^2 array (288 MB at this
bound), and ``powergrasp analyze --json`` also writes the (3n)^2-sized A, Q, B and uncontrollable bases."""

DEFAULTS = {"mu": 0.7, "f_min": 0.1, "f_max": 10.0, "stiffness": 1.0}
"""Defaults used when neither ``defaults:`` nor the contact give a value."""

DEFAULT_MODEL = POINT
"""The contact model of a contact when neither ``defaults.model`` nor the contact give one
(:data:`powergrasp.contact_models.MODELS`). ``mu_torsion`` has no default: a soft contact needs one."""

_STIFFNESS_AXES = {POINT: "x, y, z (world axes)", SOFT: "x, y, z (world axes), then the torsion about the normal",
                   FRICTIONLESS: "the normal"}

TOP_KEYS = (
    "configuration", "actuated", "root", "transmission", "object", "defaults", "contacts", "load", "history", "controller",
    "hand_pose", "torque_limits", "hand",
)
CONTACT_KEYS = ("name", "link", "point", "normal", "frame", "model", "mu", "mu_torsion", "f_min", "f_max", "stiffness",
                "snap")
TRANSMISSION_KEYS = ("matrix", "joints", "actuators")
DEFAULT_KEYS = ("model", "mu", "mu_torsion", "f_min", "f_max", "stiffness")
OBJECT_KEYS = ("origin", "shape", "size", "pose", "mesh", "scale")
OBJECT_SIZES = {"cylinder": ("radius", "length"), "sphere": ("radius",), "box": ("x", "y", "z")}
"""The ``object.size`` components of each shape (cylinder: axis = the object's z; box: full sizes)."""
HAND_KEYS = ("name", "fingerprint")
LOAD_KEYS = ("force", "at", "moment", "wrench")


@dataclass(frozen=True)
class ContactSpec:
    """One contact as written in the file (point and normal in ``frame``).

    ``stiffness`` is k x k for the contact's ``model`` (k: :data:`powergrasp.contact_models.MODELS`): 3 x 3 in world
    axes (point), 4 x 4 (soft: world x, y, z, then the torsion about the normal), 1 x 1 (frictionless: along the
    normal). ``mu`` of a frictionless contact is 0 (it has no friction); ``mu_torsion`` [length] is that of a soft
    contact, ``None`` for the others.
    """

    name: str
    link: str
    point: tuple[float, float, float]
    normal: tuple[float, float, float]
    frame: str
    mu: float
    f_min: float
    f_max: float
    stiffness: np.ndarray = field(repr=False)  # k x k (3 x 3 for a point contact), world axes
    index: int = 0
    snap: bool = False  # move the point onto the link surface, take the surface normal
    model: str = POINT  # point | soft | frictionless
    mu_torsion: float | None = None  # a soft contact's torsional friction coefficient [length]


@dataclass(frozen=True)
class TransmissionSpec:
    """A coupling of joints to actuators: joint velocities = ``matrix`` @ actuator velocities.

    Attributes:
        matrix: (joints x actuators) array S; D becomes D S and the torques
            reported are actuator efforts S^T D^T t.
        joints: Names of the rows (``None``: the actuated joints, in order).
        actuators: Names of the columns (default ``s1``, ``s2``, ...).
    """

    matrix: np.ndarray = field(repr=False)
    joints: tuple[str, ...] | None
    actuators: tuple[str, ...]


@dataclass(frozen=True)
class ObjectSpec:
    """The grasped object's shape, as described in ``object:`` (for drawing and the contact search; the analysis
    never uses it).

    Attributes:
        shape: ``cylinder``, ``sphere``, ``box``, or ``mesh`` (``object.mesh``: a file).
        size: See :data:`OBJECT_SIZES` [length]: cylinder (radius, length
            along the object's z axis); sphere (radius,); box full (x, y, z).
        pose: ``(x, y, z, roll, pitch, yaw)`` of the object's frame in the
            world [length, rad], URDF rpy convention (R = Rz(yaw) Ry(pitch) Rx(roll)).
        mesh: The mesh file (``shape == "mesh"``), relative paths resolved against the contacts file's folder
            (a batch table's folder).
        scale: The mesh's scale factors (x, y, z) about the mesh origin (one number in the file: all three).
    """

    shape: str
    size: tuple[float, ...]
    pose: tuple[float, float, float, float, float, float]
    mesh: str | None = None
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)

    @property
    def matrix(self) -> np.ndarray:
        """4x4 placement of the object's frame in the world."""
        from .urdf_xml import origin_matrix

        return origin_matrix(self.pose[:3], self.pose[3:])


@dataclass(frozen=True)
class GraspSpec:
    """A validated contacts file. ``source`` is the file path (for messages).

    ``hand_pose``: ``(x, y, z, roll, pitch, yaw)`` of the URDF root link in the world (``None``: the identity);
    world points, normals, the object, the origin and the load are then in that world.
    """

    source: str
    contacts: tuple[ContactSpec, ...]
    configuration: Mapping[str, float]
    actuated: tuple[str, ...] | None
    origin: tuple[float, float, float]
    load: np.ndarray | None
    warnings: tuple[str, ...] = ()
    root: str | None = None
    transmission: TransmissionSpec | None = None
    object: ObjectSpec | None = None
    raw: Mapping[str, Any] = field(default_factory=dict, repr=False)
    hand_pose: tuple[float, float, float, float, float, float] | None = None
    hand: Mapping[str, str] | None = None
    """``hand:``: ``{name, fingerprint}`` of the hand the file was written for (by ``powergrasp contacts``); a file
    used on a hand with another fingerprint gets a warning (:func:`powergrasp.loading.hand_mismatch`)."""
    torque_limits: str | Mapping[str, float] | None = None
    """``torque_limits:``: ``"urdf"`` (the URDF's ``<limit effort>`` of every column of D), a mapping column of D
    (joint, or actuator under ``transmission:``) -> limit > 0 [force*length or force], or ``None`` (no limit)."""

    def error(self, fieldname: str, message: str, hint: str | None = None) -> InputError:
        """An :class:`InputError` about ``fieldname`` of this file."""
        return InputError(message, file=self.source, field=fieldname, hint=hint)


def _plain(v: Any) -> bool:
    """Whether ``v`` is a plain float within the number rule (:meth:`_Reader.number` returns it as it is: ``float(v)``
    is ``v``; NaN and inf fail the comparison)."""
    return type(v) is float and -MAX_NUMBER <= v <= MAX_NUMBER


def _plain_floats(value: Any, length: int) -> tuple[float, ...] | None:
    """``value`` as a tuple when it is a list or tuple of ``length`` plain floats (:func:`_plain`: what
    :meth:`_Reader.floats` returns for it), else ``None``."""
    if (type(value) is not list and type(value) is not tuple) or len(value) != length:
        return None
    for v in value:
        if not _plain(v):
            return None
    return tuple(value)


def _unit(v: tuple[float, ...]) -> tuple[tuple[float, float, float] | None, float]:
    """(the unit vector of a 3-vector (``None`` when it is zero), its length), the vector scaled by its largest
    component first (no overflow, no underflow).

    The bits of numpy's ``u = v / big``, ``u.dot(u)``, ``u / length`` on the array: each division is IEEE (correctly
    rounded) in both; the squared length is numpy's own ``dot`` (its BLAS's ``ddot``, whose order of operations and
    fused multiply-adds are its own, not a Python sum's)."""
    x, y, z = v
    big = max(abs(x), abs(y), abs(z))
    if not big > 0:
        return None, 0.0
    x, y, z = x / big, y / big, z / big
    u = np.array((x, y, z))
    length = math.sqrt(u.dot(u))  # np.linalg.norm(u), computed once (>= 1: the largest component is +-1)
    return (x / length, y / length, z / length), big * length


class _Reader:
    """Reads the values of one contacts file: one number rule, one message format, did-you-mean hints.

    Used for every section of the file (the grasp here, ``history:`` and ``controller:`` in
    :mod:`powergrasp.scenario`).
    """

    def __init__(self, source: str):
        self.source = source
        self.warnings: list[str] = []

    def err(self, fieldname: str | None, message: str, hint: str | None = None) -> InputError:
        return InputError(message, file=self.source, field=fieldname or None, hint=hint)

    def warn(self, fieldname: str, message: str) -> None:
        """Record a warning ``file: field: message`` (escaped: always one line)."""
        self.warnings.append(escape(f"{self.source}: {fieldname}: {message}"))

    def mapping(self, value: Any, fieldname: str, allowed: Iterable[str], *, required: bool = False) -> dict:
        """``value`` as a mapping whose keys are all in ``allowed`` (``None``: ``{}`` unless ``required``)."""
        if value is None and not required:
            return {}
        if not isinstance(value, dict):
            raise self.err(fieldname, f"must be a mapping, got {value_kind(value)}")
        any_key = isinstance(allowed, _AnyKey)  # (its test, without a call per key)
        for k in value:
            if not isinstance(k, str) or (not any_key and k not in allowed):
                key = key_text(k)
                raise self.err(f"{fieldname}.{key}" if fieldname else key, "unknown key", suggest(k, allowed))
        return value

    def number(self, value: Any, fieldname: str, *, positive: bool = False, nonneg: bool = False) -> float:
        """The one number rule of the file: a finite int or float, ``|x| <=`` :data:`MAX_NUMBER`."""
        if _plain(value):
            x = value  # what the checks below return for it
        else:
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise self.err(fieldname, f"must be a number, got {got(value)}")
            if isinstance(value, (int, np.integer)) and abs(int(value)) > MAX_NUMBER:
                raise self.err(fieldname, f"must be a number of magnitude at most {_MAX_TEXT}, got {got(int(value))}")
            x = float(value)
            if not math.isfinite(x):
                raise self.err(fieldname, f"must be finite, got {x}")
            if abs(x) > MAX_NUMBER:
                raise self.err(fieldname, f"must be a number of magnitude at most {_MAX_TEXT}, got {x:g}")
        if positive and not x > 0:
            raise self.err(fieldname, f"must be > 0, got {x:g}")
        if nonneg and x < 0:
            raise self.err(fieldname, f"must be >= 0, got {x:g}")
        return x

    def numbers(self, value: dict, fieldname: str) -> dict[str, float]:
        """The values of a mapping (its keys checked) by :meth:`number`, by key (``fieldname.key`` named only for a
        value that is not plain)."""
        return {str(k): v if _plain(v) else self.number(v, f"{fieldname}.{key_text(k)}") for k, v in value.items()}

    def floats(self, value: Any, fieldname: str, length: int) -> tuple[float, ...]:
        """A list of ``length`` numbers (each by :meth:`number`) as a tuple of floats."""
        if not isinstance(value, (list, tuple)):
            raise self.err(fieldname, f"must be a list of {length} numbers, got {got(value)}")
        if len(value) != length:
            raise self.err(fieldname, f"must have {length} components, got {len(value)}")
        plain = _plain_floats(value, length)
        if plain is not None:
            return plain
        return tuple([self.number(v, f"{fieldname}[{i}]") for i, v in enumerate(value)])

    def vector(self, value: Any, fieldname: str, length: int) -> np.ndarray:
        """:meth:`floats` as an array (length,)."""
        return np.array(self.floats(value, fieldname, length))

    def direction(self, value: Any, fieldname: str) -> tuple[float, float, float]:
        """A nonzero 3-vector, normalised (:func:`_unit`)."""
        unit, norm = _unit(self.floats(value, fieldname, 3))
        if unit is None or norm < 1e-9:
            raise self.err(fieldname, "is zero: a normal must point into the object")
        if abs(norm - 1.0) > 1e-6:
            self.warn(fieldname, f"not a unit vector (norm {norm:g}); normalised")
        return unit

    def choice(self, value: Any, fieldname: str, choices: tuple[str, ...]) -> str:
        """One of the strings ``choices`` (a did-you-mean hint otherwise)."""
        if not isinstance(value, str) or value not in choices:
            raise self.err(fieldname, f"must be {one_of(choices)}, got {got(value)}", suggest(value, choices))
        return value

    def wrench(self, m: dict, fieldname: str, origin: np.ndarray, *, required: bool = False) -> np.ndarray:
        """The wrench (6,) of a load mapping ``m`` (``load:``, a ``history:`` event): ``wrench: [6]``, or
        ``force`` applied ``at`` (default: the object's origin) plus ``moment``, moments about ``origin``.

        ``required``: one of ``force``, ``moment``, ``wrench`` must be given (else the zero wrench).
        """
        if "wrench" in m:
            if any(k in m for k in ("force", "at", "moment")):
                raise self.err(fieldname, "give either 'wrench' or 'force' (+ 'at', 'moment'), not both")
            return self.vector(m["wrench"], f"{fieldname}.wrench", 6)
        if required and not any(k in m for k in ("force", "moment")):
            raise self.err(fieldname, "missing the load: give 'force' (+ 'at'), 'moment' or 'wrench'")
        zero = (0.0, 0.0, 0.0)
        fx, fy, fz = self.floats(m["force"], f"{fieldname}.force", 3) if "force" in m else zero
        ox, oy, oz = np.asarray(origin, dtype=float).tolist()
        ax, ay, az = self.floats(m["at"], f"{fieldname}.at", 3) if "at" in m else (ox, oy, oz)
        mx, my, mz = self.floats(m["moment"], f"{fieldname}.moment", 3) if "moment" in m else zero
        rx, ry, rz = ax - ox, ay - oy, az - oz
        # (f, r x f + moment): np.cross's products and differences in its order, on floats (the same bits)
        return np.array([fx, fy, fz, (ry * fz - rz * fy) + mx, (rz * fx - rx * fz) + my, (rx * fy - ry * fx) + mz])

    def stiffness(self, value: Any, fieldname: str, model: str = POINT, mu_torsion: float | None = None) -> np.ndarray:
        """The k x k stiffness of a contact of ``model`` (k: its components, :data:`~powergrasp.contact_models.MODELS`):
        a number s (s on every linear axis; a soft contact's torsional stiffness s mu_torsion^2, that of a pad of
        radius mu_torsion), k numbers (the diagonal) or a k x k symmetric positive definite matrix. A frictionless
        contact's is one number (along its normal)."""
        k = MODELS[model]
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            s = self.number(value, fieldname, positive=True)
            if model == SOFT:
                t = s * (mu_torsion if mu_torsion is not None else 1.0) ** 2
                return np.diag(np.array([s, s, s, t]))
            return s * np.eye(k)
        if model == FRICTIONLESS:
            raise self.err(fieldname, f"a frictionless contact's stiffness is one number > 0 (along its normal), got "
                           f"{got(value)}")
        if isinstance(value, (list, tuple)) and len(value) == k and all(not isinstance(v, (list, tuple)) for v in value):
            d = self.vector(value, fieldname, k)
            if np.any(d <= 0):
                raise self.err(fieldname, "diagonal stiffness must be > 0 in every axis", f"a {k}-vector gives the diagonal")
            return np.diag(d)
        if isinstance(value, (list, tuple)) and len(value) == k:
            M = np.vstack([self.vector(r, f"{fieldname}[{i}]", k) for i, r in enumerate(value)])
            if k == 3:
                scale = max(np.abs(M).max(), 1e-300)
                if not np.allclose(M, M.T, atol=1e-9 * scale, rtol=0):
                    raise self.err(fieldname, "3x3 stiffness must be symmetric")
                if np.linalg.eigvalsh(M / scale).min() <= 1e-12:
                    raise self.err(fieldname, "3x3 stiffness must be positive definite")
            else:  # force/length and force*length/rad together: judged unit-free, D^-1/2 M D^-1/2 (D: its diagonal)
                d = np.diag(M).copy()
                if np.any(d <= 0):
                    raise self.err(fieldname, f"{k}x{k} stiffness must be positive definite (its diagonal is not > 0)")
                C = M / np.sqrt(np.outer(d, d))
                if not np.allclose(C, C.T, atol=1e-9, rtol=0):
                    raise self.err(fieldname, f"{k}x{k} stiffness must be symmetric")
                if np.linalg.eigvalsh(0.5 * (C + C.T)).min() <= 1e-12:
                    raise self.err(fieldname, f"{k}x{k} stiffness must be positive definite")
            return 0.5 * (M + M.T)
        hint = "model: soft takes 4 (x, y, z, torsion)" if model == POINT else None
        raise self.err(fieldname, f"must be a number, a {k}-vector or a {k}x{k} matrix for a {model} contact "
                       f"({_STIFFNESS_AXES[model]}), got {got(value)}", hint)

    def model(self, value: Any, fieldname: str) -> str:
        """A contact model's name (:data:`~powergrasp.contact_models.MODELS`; the message quotes at most 40
        characters of another value)."""
        if isinstance(value, str) and value in MODELS:
            return value
        text = excerpt(value, 40) if isinstance(value, str) else got(value)
        raise self.err(fieldname, f"must be {one_of(tuple(MODELS))}, got {text}", suggest(value, MODELS))

    def names(self, value: Any, fieldname: str, length: int | None = None, what: str = "name") -> tuple[str, ...]:
        if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
            raise self.err(fieldname, f"must be a list of {what}s")
        dup = [v for v, n in collections.Counter(value).items() if n > 1]
        if dup:
            raise self.err(fieldname, f"{what} listed twice: {excerpt(dup[0])}")
        if length is not None and len(value) != length:
            per = "row" if "joints" in fieldname else "column"
            raise self.err(fieldname, f"must have {length} names (one per {per} of the matrix), got {len(value)}")
        return tuple(value)

    def torque_limits(self, value: Any) -> str | dict[str, float]:
        """``torque_limits:``: ``urdf``, or a mapping joint (actuator) -> limit > 0 (the names are checked against the
        columns of D when the grasp is built, :mod:`powergrasp.loading`)."""
        f = "torque_limits"
        if isinstance(value, str):
            if value != "urdf":
                raise self.err(f, f"must be 'urdf' or a mapping joint: limit, got {got(value)}", suggest(value, ("urdf",)))
            return value
        if not isinstance(value, dict) or not value:
            raise self.err(f, f"must be 'urdf' or a non-empty mapping joint: limit, got {value_kind(value)}")
        lim = self.mapping(value, f, _AnyKey())
        return {str(k): self.number(v, f"{f}.{key_text(k)}", positive=True) for k, v in lim.items()}

    def transmission(self, value) -> TransmissionSpec:
        if isinstance(value, list):
            value = {"matrix": value}
        tr = self.mapping(value, "transmission", TRANSMISSION_KEYS)
        if "matrix" not in tr:
            raise self.err("transmission.matrix", "missing: a list of rows, one per joint, one column per actuator")
        rows = tr["matrix"]
        f = "transmission.matrix"
        if not isinstance(rows, list) or not rows:
            raise self.err(f, "must be a non-empty list of rows (joints x actuators)")
        if all(not isinstance(r, list) for r in rows):
            rows = [[r] for r in rows]  # a single actuator written as a flat list
        if not all(isinstance(r, list) for r in rows):
            raise self.err(f, "must be a list of rows (lists of numbers)")
        k = len(rows[0])
        if k == 0:
            raise self.err(f"{f}[0]", "is empty: each row needs one entry per actuator")
        for i, r in enumerate(rows):
            if len(r) != k:
                raise self.err(f"{f}[{i}]", f"has {len(r)} entries, row 0 has {k}: every row needs one per actuator")
        S = np.array([[self.number(v, f"{f}[{i}][{j}]") for j, v in enumerate(r)] for i, r in enumerate(rows)])
        joints = self.names(tr["joints"], "transmission.joints", S.shape[0]) if "joints" in tr else None
        acts = (
            self.names(tr["actuators"], "transmission.actuators", S.shape[1])
            if "actuators" in tr
            else tuple(f"s{j + 1}" for j in range(S.shape[1]))
        )
        S.setflags(write=False)
        return TransmissionSpec(S, joints, acts)

    def pose(self, value: Any, fieldname: str) -> tuple[float, float, float, float, float, float]:
        """A pose ``[x, y, z]`` or ``[x, y, z, roll, pitch, yaw]`` (URDF rpy, rad) as 6 numbers."""
        if not isinstance(value, (list, tuple)) or len(value) not in (3, 6):
            given = f"{len(value)}" if isinstance(value, (list, tuple)) else excerpt(value)
            raise self.err(fieldname, f"needs 3 (x, y, z) or 6 (x, y, z, roll, pitch, yaw) numbers, got {given}")
        v = list(self.floats(value, fieldname, len(value))) + [0.0] * (6 - len(value))
        return (v[0], v[1], v[2], v[3], v[4], v[5])

    def object_mesh(self, obj: dict, origin: np.ndarray, base: str | None) -> ObjectSpec:
        """``object.mesh/scale/pose``: a mesh file (relative to ``base``), its scale, its pose (default: origin)."""
        for k in ("shape", "size"):
            if k in obj:
                raise self.err(f"object.{k}", "not with 'mesh': give either a mesh or a primitive shape")
        path = obj["mesh"]
        if not isinstance(path, str) or not path.strip():
            raise self.err("object.mesh", f"must be a mesh file name, got {got(path)}")
        if base is not None and not os.path.isabs(path):
            path = os.path.join(base, path)
        scale_raw = obj.get("scale", 1.0)
        if isinstance(scale_raw, (list, tuple)):
            sc = self.vector(scale_raw, "object.scale", 3)
            if np.any(sc <= 0):
                raise self.err("object.scale", f"must be > 0 in every axis, got {excerpt(scale_raw)}")
            scale = (float(sc[0]), float(sc[1]), float(sc[2]))
        else:
            factor = self.number(scale_raw, "object.scale", positive=True)
            scale = (factor, factor, factor)
        pose = self.pose(obj["pose"], "object.pose") if "pose" in obj else (*map(float, origin), 0.0, 0.0, 0.0)
        return ObjectSpec("mesh", (), pose, mesh=path, scale=scale)  # type: ignore[arg-type]

    def object_shape(self, obj: dict, origin: np.ndarray, base: str | None = None) -> ObjectSpec | None:
        """``object.shape/size/pose`` or ``object.mesh/scale/pose`` (all absent: ``None``); the pose defaults to
        ``object.origin``, world axes."""
        if "mesh" in obj:
            return self.object_mesh(obj, origin, base)
        if "scale" in obj:
            raise self.err("object.scale", "scales a mesh: give 'mesh' too", "a primitive takes 'size'")
        if "shape" not in obj:
            extra = [k for k in ("size", "pose") if k in obj]
            if extra:
                raise self.err("object.shape", f"missing: '{extra[0]}' describes a shape", "shape: " + " | ".join(OBJECT_SIZES))
            return None
        shape = self.choice(obj["shape"], "object.shape", tuple(OBJECT_SIZES))
        parts = OBJECT_SIZES[shape]
        need = f"a {shape} needs {len(parts)} number{'s' if len(parts) > 1 else ''} ({', '.join(parts)})"
        if "size" not in obj:
            raise self.err("object.size", f"missing: {need}")
        size = obj["size"]
        if isinstance(size, (int, float, str)) and not isinstance(size, bool) and len(parts) == 1:
            size = [size]  # sphere: size: 0.04
        if not isinstance(size, (list, tuple)) or len(size) != len(parts):
            given = f"{len(size)}" if isinstance(size, (list, tuple)) else excerpt(size)
            raise self.err("object.size", f"{need}, got {given}")
        size = tuple(self.number(v, f"object.size[{i}]", positive=True) for i, v in enumerate(size))
        if "pose" in obj:
            pose = self.pose(obj["pose"], "object.pose")
        else:
            pose = (float(origin[0]), float(origin[1]), float(origin[2]), 0.0, 0.0, 0.0)
        return ObjectSpec(shape, size, pose)


def read_spec(path: str | os.PathLike[str]) -> GraspSpec:
    """Read and validate a contacts YAML file (UTF-8, at most :data:`powergrasp.yamlio.MAX_FILE_BYTES` bytes)."""
    src = str(path)
    return parse_spec(read_text(path, src), source=src, base=os.path.dirname(os.path.abspath(src)))


def read_configuration(path: str | os.PathLike[str]) -> dict[str, float]:
    """The joint values of a YAML file: a mapping ``joint: value``, or a contacts file's ``configuration:``.

    Read with the contacts file's rules (:mod:`powergrasp.yamlio`, :meth:`_Reader.number`).
    """
    src = str(path)
    doc = read_yaml(path, src)
    rd = _Reader(src)
    if isinstance(doc, dict) and isinstance(doc.get("configuration"), dict):
        doc = doc["configuration"]
    if not isinstance(doc, dict):
        raise InputError("must hold a mapping joint: value", file=src, field="--configuration")
    conf = rd.mapping(doc, "configuration", _AnyKey())
    return {k: rd.number(v, f"configuration.{key_text(k)}") for k, v in conf.items()}


def parse_spec(text: str, source: str = "<contacts>", base: str | None = None) -> GraspSpec:
    """Parse and validate the YAML text of a contacts file (each section by its own step, one reader).

    ``base``: the folder relative mesh paths (``object.mesh``) are resolved against (``None``: the current one).
    """
    return parse_document(_document(text, source), source, base)


def parse_document(doc: dict, source: str = "<contacts>", base: str | None = None, *,
                   contacts_required: bool = True, settings: GraspSpec | None = None) -> GraspSpec:
    """Validate a contacts document already read (a mapping: a YAML file's top level, a batch row merged with its
    settings). ``contacts_required=False`` accepts a document without ``contacts:`` (``contacts`` is then ``()``:
    they are found from the object).

    ``settings``: the spec of a document already validated whose ``actuated``, ``root``, ``transmission``,
    ``torque_limits`` and ``hand`` ``doc`` shares (a batch row merged with its settings): those are taken from it,
    not read again."""
    rd = _Reader(source)
    rd.mapping(doc, "", TOP_KEYS)
    conf_raw = rd.mapping(doc.get("configuration"), "configuration", _AnyKey())
    configuration = rd.numbers(conf_raw, "configuration")
    if settings is None:
        actuated, root, transmission = _joints(rd, doc)
    else:
        actuated, root, transmission = settings.actuated, settings.root, settings.transmission
    obj = rd.mapping(doc.get("object"), "object", OBJECT_KEYS)
    origin = rd.vector(obj["origin"], "object.origin", 3) if "origin" in obj else np.zeros(3)
    object_spec = rd.object_shape(obj, origin, base)
    hand_pose = rd.pose(doc["hand_pose"], "hand_pose") if doc.get("hand_pose") is not None else None
    torque_limits: str | Mapping[str, float] | None
    if settings is None:
        torque_limits = rd.torque_limits(doc["torque_limits"]) if doc.get("torque_limits") is not None else None
    else:
        torque_limits = settings.torque_limits
    dflt, k_default = _defaults(rd, doc.get("defaults"))
    if contacts_required or doc.get("contacts") is not None:
        contacts = _contacts(rd, doc.get("contacts"), dflt, k_default)
    else:
        contacts = ()
    load = None
    if doc.get("load") is not None:
        load = rd.wrench(rd.mapping(doc["load"], "load", LOAD_KEYS), "load", origin)
    hand = _hand_stamp(rd, doc.get("hand")) if settings is None else settings.hand
    return GraspSpec(
        source=source,
        contacts=contacts,
        configuration=configuration,
        actuated=actuated,
        origin=(float(origin[0]), float(origin[1]), float(origin[2])),
        load=load,
        warnings=tuple(rd.warnings),
        raw=doc,
        root=root,
        transmission=transmission,
        object=object_spec,
        hand_pose=hand_pose,
        hand=hand,
        torque_limits=torque_limits,
    )


def with_contacts(spec: GraspSpec, doc: dict) -> GraspSpec:
    """``spec`` (:func:`parse_document` of ``doc`` without contacts) with ``doc["contacts"]`` read: the spec a full
    :func:`parse_document` of ``doc`` gives (its other sections are those ``spec`` read; the contacts take the
    defaults of ``doc``), without reading them again (a batch row whose contacts were found from its object)."""
    from dataclasses import replace

    rd = _Reader(spec.source)
    dflt, k_default = _defaults(rd, doc.get("defaults"))
    contacts = _contacts(rd, doc.get("contacts"), dflt, k_default)
    return replace(spec, contacts=contacts, warnings=spec.warnings + tuple(rd.warnings), raw=doc)


def _hand_stamp(rd: _Reader, raw: Any) -> dict[str, str] | None:
    """``hand: {name, fingerprint}`` (non-empty strings), or ``None`` when absent."""
    if raw is None:
        return None
    hm = rd.mapping(raw, "hand", HAND_KEYS)
    for key, v in hm.items():
        if not isinstance(v, str) or not v:
            raise rd.err(f"hand.{key}", f"must be a non-empty string, got {got(v)}")
    return {str(key): v for key, v in hm.items()}


def _document(text: str, source: str) -> dict:
    """The file's top-level mapping (:func:`~powergrasp.yamlio.load_yaml`); a URDF given in its place is named."""
    if text.lstrip().startswith("<"):
        raise InputError(
            "looks like XML (a URDF?), not a contacts YAML file",
            file=source,
            hint="the arguments are HAND CONTACTS, in this order",
        )
    doc = load_yaml(text, source)
    if not isinstance(doc, dict):
        raise InputError("top level must be a mapping with a 'contacts' list", file=source)
    return doc


def _joints(rd: _Reader, doc: dict) -> tuple[tuple[str, ...] | None, str | None, TransmissionSpec | None]:
    """(``actuated``, ``root``, ``transmission``): which joints are the columns of D, and how they are driven."""
    actuated = doc.get("actuated")
    if actuated is not None:
        actuated = rd.names(actuated, "actuated", what="joint name")
    root = doc.get("root")
    if root is not None and (not isinstance(root, str) or not root):
        raise rd.err("root", f"must be a link name, got {got(root)}")
    transmission = rd.transmission(doc["transmission"]) if doc.get("transmission") is not None else None
    if transmission is not None and transmission.joints is not None and actuated is not None:
        if tuple(transmission.joints) != tuple(actuated):
            raise rd.err("transmission.joints", "must equal 'actuated' when both are given (or drop one of them)")
    return actuated, root, transmission


def _defaults(rd: _Reader, raw: Any) -> tuple[dict[str, Any], dict[str, np.ndarray | float]]:
    """(``defaults:`` over :data:`DEFAULTS`: mu, f_min, f_max, ``model`` and ``mu_torsion`` (``None`` when not given);
    the default stiffness of each contact model it fits, k x k).

    ``defaults.stiffness``: a number fits every model (s I: the same number on each axis, a soft contact's torsion
    too; a frictionless contact's normal stiffness); 3 values or a 3x3 only point contacts, 4 values or a 4x4 only
    soft ones (a contact of another model then needs its own ``stiffness``, :func:`_contact`)."""
    dflt_raw = rd.mapping(raw, "defaults", DEFAULT_KEYS)
    dflt: dict[str, Any] = dict(DEFAULTS)
    for key in ("mu", "f_min", "f_max"):
        if key in dflt_raw:
            dflt[key] = rd.number(dflt_raw[key], f"defaults.{key}", nonneg=True)
    dflt["model"] = rd.model(dflt_raw["model"], "defaults.model") if "model" in dflt_raw else DEFAULT_MODEL
    dflt["mu_torsion"] = (rd.number(dflt_raw["mu_torsion"], "defaults.mu_torsion", positive=True)
                          if "mu_torsion" in dflt_raw else None)
    value = dflt_raw.get("stiffness", DEFAULTS["stiffness"])
    k_default: dict[str, np.ndarray | float]
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        s = rd.number(value, "defaults.stiffness", positive=True)
        k_default = {POINT: s * np.eye(3), SOFT: s, FRICTIONLESS: np.array([[s]])}  # (soft: the number, see _contact)
    elif isinstance(value, (list, tuple)) and len(value) in (3, 4):
        k_default = {SOFT: rd.stiffness(value, "defaults.stiffness", SOFT)} if len(value) == 4 else {
            POINT: rd.stiffness(value, "defaults.stiffness", POINT)}
    else:
        raise rd.err("defaults.stiffness", "must be a number, 3 or 4 numbers (a diagonal), or a 3x3 or 4x4 matrix, got "
                     f"{got(value)}", "3 axes: point contacts (x, y, z); 4: soft ones (x, y, z, torsion)")
    if dflt["f_min"] > dflt["f_max"]:
        raise rd.err("defaults.f_min", f"f_min ({dflt['f_min']:g}) exceeds f_max ({dflt['f_max']:g})")
    return dflt, k_default


def _contacts(rd: _Reader, raw: Any, dflt: dict[str, Any], k_default: dict[str, np.ndarray | float]) -> tuple[ContactSpec, ...]:
    """The ``contacts:`` list (1 to :data:`MAX_CONTACTS`, unique names): each contact by :func:`_plain_contact` when
    it is plain, else by :func:`_contact`."""
    if raw is None:
        raise rd.err("contacts", "missing: the file must list at least one contact")
    if not isinstance(raw, list) or not raw:
        raise rd.err("contacts", "must be a non-empty list of contacts")
    if len(raw) > MAX_CONTACTS:
        raise rd.err("contacts", f"lists {len(raw)} contacts; at most {MAX_CONTACTS} are supported")
    seen: dict[str, int] = {}
    shared: list[dict[str, Any] | None] = []  # the defaulted fields of the plain contacts (found at the first one)
    out = []
    for i, c in enumerate(raw):
        spec = _plain_contact(rd.source, c, i, seen, dflt, k_default, shared)
        out.append(_contact(rd, c, i, seen, dflt, k_default) if spec is None else spec)
    return tuple(out)


def _contact(rd: _Reader, item: Any, i: int, seen: dict[str, int], dflt: dict[str, Any],
             k_default: dict[str, np.ndarray | float]) -> ContactSpec:
    """``contacts[i]``; its name is recorded in ``seen`` (name -> index)."""
    f = f"contacts[{i}]"
    c = rd.mapping(item, f, CONTACT_KEYS)
    name = c.get("name", f"c{i + 1}")
    if not isinstance(name, (str, int)) or isinstance(name, bool):
        raise rd.err(f"{f}.name", f"must be a string, got {got(name)}")
    name = str(name)
    if name in seen:
        raise rd.err(f"{f}.name", f"duplicate contact name {excerpt(name)} (also contacts[{seen[name]}])")
    seen[name] = i
    for key in ("link", "point", "normal"):
        if key not in c:
            raise rd.err(f"{f}.{key}", "missing")
    link = c["link"]
    if not isinstance(link, str) or not link:
        raise rd.err(f"{f}.link", f"must be a link name, got {got(link)}")
    point = rd.floats(c["point"], f"{f}.point", 3)
    normal = rd.direction(c["normal"], f"{f}.normal")
    frame = rd.choice(c.get("frame", "link"), f"{f}.frame", ("link", "world"))
    return _record(name, link, point, normal, frame, i, _defaulted(rd, c, f, dflt, k_default))


def _defaulted(rd: _Reader, c: dict, f: str, dflt: dict[str, Any], k_default: dict[str, np.ndarray | float]) -> dict[str, Any]:
    """The fields of contact ``c`` (``contacts[i]``: ``f``) that ``defaults:`` gives when it does not: ``model``, ``mu``,
    ``f_min``, ``f_max``, ``mu_torsion``, ``stiffness``, ``snap``."""
    model = rd.model(c["model"], f"{f}.model") if "model" in c else dflt["model"]
    mu = rd.number(c["mu"], f"{f}.mu", nonneg=True) if "mu" in c else dflt["mu"]
    fmin = rd.number(c["f_min"], f"{f}.f_min", nonneg=True) if "f_min" in c else dflt["f_min"]
    fmax = rd.number(c["f_max"], f"{f}.f_max", nonneg=True) if "f_max" in c else dflt["f_max"]
    if fmin > fmax:
        raise rd.err(f"{f}.f_min", f"f_min ({fmin:g}) exceeds f_max ({fmax:g})")
    mu_torsion = None
    if model != POINT:
        mu, mu_torsion = _model_friction(rd, c, f, model, mu, dflt)
    elif "mu_torsion" in c:
        rd.number(c["mu_torsion"], f"{f}.mu_torsion", positive=True)
        rd.warn(f"{f}.mu_torsion", "ignored: only a soft contact (model: soft) has a torsional friction coefficient")
    if "stiffness" in c:
        K = rd.stiffness(c["stiffness"], f"{f}.stiffness", model, mu_torsion)
    elif model in k_default:
        Kd = k_default[model]  # a number in defaults.stiffness, on a soft contact: its torsion by its mu_torsion
        K = Kd if isinstance(Kd, np.ndarray) else rd.stiffness(Kd, "defaults.stiffness", SOFT, mu_torsion)
    else:
        raise _default_stiffness_error(rd, f, model, k_default)
    snap = c.get("snap", False)
    if not isinstance(snap, bool):
        raise rd.err(f"{f}.snap", f"must be true or false, got {got(snap)}")
    return {"model": model, "mu": mu, "f_min": fmin, "f_max": fmax, "mu_torsion": mu_torsion, "stiffness": K,
            "snap": snap}


def _record(name: str, link: str, point: tuple[float, ...], normal: tuple[float, ...], frame: str, i: int,
            d: dict[str, Any]) -> ContactSpec:
    """The :class:`ContactSpec` of checked fields (``d``: :func:`_defaulted`'s)."""
    return frozen_record(ContactSpec, {  # (a few microseconds of every contact of every batch row)
        "name": name, "link": link, "point": point, "normal": normal, "frame": frame, "mu": d["mu"], "f_min": d["f_min"],
        "f_max": d["f_max"], "stiffness": d["stiffness"], "index": i, "snap": d["snap"], "model": d["model"],
        "mu_torsion": d["mu_torsion"]})


_PLAIN_KEYS = frozenset(("name", "link", "point", "normal", "frame"))
"""The keys of a plain contact (:func:`_plain_contact`; its other fields are the defaults')."""


def _plain_contact(source: str, c: Any, i: int, seen: dict[str, int], dflt: dict[str, Any],
                   k_default: dict[str, np.ndarray | float], shared: list[dict[str, Any] | None]) -> ContactSpec | None:
    """``contacts[i]`` as :func:`_contact` reads it (the same object, bit for bit), without its step by step checks,
    when it is plain: a dict of :data:`_PLAIN_KEYS` only, its name (if any) a string not in ``seen``, its link a
    non-empty string, point and normal 3 plain floats within the number rule (:func:`_plain_floats`), the normal's
    length within 1e-6 of 1 (no warning), frame ``link`` or ``world`` (or none), and the defaults' fields of a contact
    without its own free of errors and warnings, the stiffness the default's own array: those are then the same for
    every plain contact (found once, kept in ``shared``; a contact search's contacts, a batch row's, are plain).

    ``None`` otherwise, nothing recorded: :func:`_contact` then reads it, with its messages and warnings."""
    if type(c) is not dict or not c.keys() <= _PLAIN_KEYS:
        return None
    name = c["name"] if "name" in c else f"c{i + 1}"
    link = c.get("link")
    frame = c.get("frame", "link")
    if (type(name) is not str or name in seen or type(link) is not str or not link or type(frame) is not str
            or (frame != "link" and frame != "world")):
        return None
    point = _plain_floats(c.get("point"), 3)
    v = _plain_floats(c.get("normal"), 3)
    if point is None or v is None:
        return None
    normal, norm = _unit(v)
    if normal is None or not abs(norm - 1.0) <= 1e-6:
        return None
    if not shared:
        shared.append(_shared_defaults(source, i, dflt, k_default))
    d = shared[0]
    if d is None:
        return None
    seen[name] = i
    return _record(name, link, point, normal, frame, i, d)


def _shared_defaults(source: str, i: int, dflt: dict[str, Any],
                     k_default: dict[str, np.ndarray | float]) -> dict[str, Any] | None:
    """:func:`_defaulted` of a contact that gives none of its fields, when it is the same for every such contact:
    no error, no warning, the stiffness ``k_default``'s own array (a soft contact's from a number is made for each
    contact); else ``None``."""
    rd = _Reader(source)
    try:
        d = _defaulted(rd, {}, f"contacts[{i}]", dflt, k_default)
    except InputError:
        return None
    return d if not rd.warnings and d["stiffness"] is k_default.get(d["model"]) else None


def _model_friction(rd: _Reader, c: dict, f: str, model: str, mu: float,
                    dflt: dict[str, Any]) -> tuple[float, float | None]:
    """(mu, mu_torsion) of a soft or frictionless contact ``c`` (``contacts[i]``: ``f``): a soft contact's
    ``mu_torsion`` from the contact or ``defaults:`` (required); a frictionless contact has neither (mu = 0; a
    ``mu`` or ``mu_torsion`` it gives is ignored with a warning)."""
    if model == SOFT:
        if "mu_torsion" in c:
            return mu, rd.number(c["mu_torsion"], f"{f}.mu_torsion", positive=True)
        if dflt["mu_torsion"] is None:
            raise rd.err(f"{f}.mu_torsion", "missing: a soft contact needs its torsional friction coefficient (a "
                         "length > 0), here or in defaults.mu_torsion")
        return mu, dflt["mu_torsion"]
    if "mu_torsion" in c:
        rd.number(c["mu_torsion"], f"{f}.mu_torsion", positive=True)
    for key in ("mu", "mu_torsion"):  # (mu was read by the caller)
        if key in c:
            rd.warn(f"{f}.{key}", "ignored: a frictionless contact pushes along its normal only (no friction)")
    return 0.0, None


def _default_stiffness_error(rd: _Reader, f: str, model: str, k_default: dict[str, np.ndarray | float]) -> InputError:
    """The error for a contact of ``model`` without ``stiffness`` whose ``defaults.stiffness`` does not fit it."""
    given = np.shape(next(iter(k_default.values())))[0]
    need = {POINT: "3 values or a 3x3", SOFT: "4 values (x, y, z, torsion) or a 4x4",
            FRICTIONLESS: "one number (along its normal)"}[model]
    axes = _STIFFNESS_AXES[POINT if given == 3 else SOFT]
    return rd.err(f"{f}.stiffness", f"missing: defaults.stiffness has {given} axes ({axes}), a {model} contact's "
                  f"stiffness is {need}: give it here or make defaults.stiffness a number")


class _AnyKey:
    """'Allowed keys' that accepts any string key (joint names)."""

    def __contains__(self, k: object) -> bool:
        return isinstance(k, str)

    def __iter__(self) -> Any:
        return iter(())
