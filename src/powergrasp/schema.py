"""The JSON Schema of the contacts file, built from its one reader.

The keys come from the reader itself (:mod:`powergrasp.spec`'s ``*_KEYS`` tuples, the
``history:``/``controller:`` keys of :mod:`powergrasp.scenario`, the weights of
:data:`powergrasp.cost.WEIGHT_KINDS`): :data:`SECTIONS` names, for each mapping of the file, the tuple
its reader accepts. This module adds only what a tuple cannot say: for each key, its JSON type and one
line of description (:data:`PROPERTIES`). A key the reader accepts and :data:`PROPERTIES` does not
describe makes :func:`contacts_schema` raise :class:`SchemaGap` naming it (and the tests fail), so
adding a key to the reader means adding one entry here.

The schema is for editors and other programs (``# yaml-language-server: $schema=...``, the first line
``powergrasp contacts`` writes): it accepts every file the reader accepts and refuses unknown keys,
wrong types and wrong vector lengths. The reader stays the authority: cross-field rules (``f_min <=
f_max``, a non-zero normal, a symmetric positive definite stiffness, ``wrench`` or ``force``) are only
described.

``python -m powergrasp.schema`` prints the schema (the file shipped as :data:`SCHEMA_FILE`);
``--markdown`` prints the key tables of the documentation.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from . import scenario, spec
from .controller import COMPENSATIONS, EVENT_KINDS, MAX_EVENTS, METHODS
from .contact_models import MODELS
from .cost import WEIGHT_KINDS

__all__ = ["SECTIONS", "PROPERTIES", "SCHEMA_FILE", "SchemaGap", "contacts_schema", "schema_text", "schema_uri",
           "markdown_tables", "schema_comment"]

SCHEMA_FILE = Path(__file__).with_name("contacts.schema.json")
"""The generated schema shipped with the package (``python -m powergrasp.schema`` writes its text)."""

SECTIONS: dict[str, tuple[str, ...]] = {
    "": spec.TOP_KEYS,
    "object": spec.OBJECT_KEYS,
    "defaults": spec.DEFAULT_KEYS,
    "contacts[]": spec.CONTACT_KEYS,
    "transmission": spec.TRANSMISSION_KEYS,
    "load": spec.LOAD_KEYS,
    "hand": spec.HAND_KEYS,
    "history[]": scenario._EVENT_KEYS,
    "controller": scenario._CONTROLLER_KEYS,
    "controller.weights": WEIGHT_KINDS,
}
"""Each mapping of the contacts file (``""``: the top level; ``[]``: an item of a list) -> the keys its reader accepts."""

_BOUND = spec.MAX_NUMBER
NUMBER: dict[str, Any] = {"type": "number", "minimum": -_BOUND, "maximum": _BOUND}
NONNEG: dict[str, Any] = {"type": "number", "minimum": 0, "maximum": _BOUND}
POSITIVE: dict[str, Any] = {"type": "number", "exclusiveMinimum": 0, "maximum": _BOUND}
NAME: dict[str, Any] = {"type": "string", "minLength": 1}


def vector(n: int, item: dict[str, Any] | None = None) -> dict[str, Any]:
    """An array of exactly ``n`` numbers (``item``: the schema of each, default :data:`NUMBER`)."""
    return {"type": "array", "items": item or NUMBER, "minItems": n, "maxItems": n}


def pose() -> dict[str, Any]:
    """``[x, y, z]`` or ``[x, y, z, roll, pitch, yaw]`` (URDF rpy, rad)."""
    return {"title": "3 or 6 numbers", "oneOf": [vector(3), vector(6)]}


def names(what: str) -> dict[str, Any]:
    return {"type": "array", "items": NAME, "uniqueItems": True, "description": f"a list of distinct {what} names"}


def ref(section: str) -> dict[str, Any]:
    return {"$ref": f"#/$defs/{_def_name(section)}"}


def _def_name(section: str) -> str:
    return section.replace("[]", "_item").replace(".", "_") or "file"


_STIFFNESS = {"oneOf": [POSITIVE, vector(3, POSITIVE), {"type": "array", "items": vector(3), "minItems": 3, "maxItems": 3},
                       vector(4, POSITIVE), {"type": "array", "items": vector(4), "minItems": 4, "maxItems": 4}]}
_MODEL = {"enum": list(MODELS)}
_MODELS_TEXT = ("point (3 force components, Coulomb friction), soft (also the torsional moment about the normal, "
                "needs `mu_torsion`) or frictionless (the normal force only)")
_MATRIX = {"title": "a matrix (list of rows)", "type": "array", "minItems": 1,
           "items": {"oneOf": [{"type": "array", "items": NUMBER, "minItems": 1}, NUMBER]}}

PROPERTIES: dict[str, dict[str, dict[str, Any]]] = {
    "": {
        "configuration": {"type": "object", "additionalProperties": NUMBER,
                          "description": "joint positions by joint name (rad or length); absent joints at neutral"},
        "actuated": names("joint") | {"description": "the columns of D, in this order (default: every 1-DOF joint "
                                                     "below `root`, in model order)"},
        "root": NAME | {"description": "the hand's root link: only joints below it are columns of D; the joints above "
                                       "stay fixed at `configuration`"},
        "transmission": {"oneOf": [_MATRIX, ref("transmission")],
                         "description": "joints x actuators coupling S (synergies, tendons): D becomes D S; "
                                        "a matrix, or {matrix, joints, actuators}"},
        "object": ref("object") | {"description": "the reference point of moments and, for the pictures, the "
                                                  "object's shape"},
        "defaults": ref("defaults") | {"description": "values of every contact that does not give its own"},
        "contacts": {"type": "array", "minItems": 1, "maxItems": spec.MAX_CONTACTS, "items": ref("contacts[]"),
                     "description": f"the contacts (1 to {spec.MAX_CONTACTS}, unique names)"},
        "load": ref("load") | {"description": "the external wrench w on the object (world axes, moments about "
                                              "`object.origin`)"},
        "history": {"type": "array", "maxItems": MAX_EVENTS, "items": ref("history[]"),
                    "description": "load events added to `load` over time (`powergrasp simulate`)"},
        "controller": ref("controller") | {"description": "the settings of the grasp-force controller "
                                                          "(`powergrasp simulate`)"},
        "hand_pose": pose() | {"description": "x y z [roll pitch yaw] of the URDF's root link in the world (default: "
                                              "the identity); points, normals, object and load are in that world"},
        "torque_limits": {"title": "`urdf` or a mapping", "oneOf": [
            {"const": "urdf"}, {"type": "object", "minProperties": 1, "additionalProperties": POSITIVE}],
            "description": "|tau_k| <= limit for tau = D^T t: `urdf` (the URDF's effort limits) or {joint (actuator "
                           "under `transmission`): limit > 0}"},
        "hand": ref("hand") | {"description": "the hand this file was written for (`powergrasp contacts` writes it); "
                                              "using the file on a hand with another fingerprint warns"},
    },
    "object": {
        "origin": vector(3) | {"description": "the reference point o of moments (world); default the origin"},
        "shape": {"enum": list(spec.OBJECT_SIZES), "description": "for the pictures only (the analysis uses the "
                                                                    "contacts)"},
        "size": {"oneOf": [POSITIVE, {"type": "array", "items": POSITIVE, "minItems": 1, "maxItems": 3}],
                 "description": "cylinder: [radius, length along the object's z]; sphere: [radius]; box: full "
                                "[x, y, z]"},
        "pose": pose() | {"description": "x y z [roll pitch yaw] of the object's frame (world, rad, URDF rpy); "
                                         "default: centred at `origin`, world axes"},
        "mesh": NAME | {"description": "instead of `shape`/`size`: a mesh file of the object (a relative path is "
                                       "relative to the contacts file's folder)"},
        "scale": {"oneOf": [POSITIVE, vector(3, POSITIVE)], "description": "the mesh's scale: one number or x y z "
                                                                           "(default 1)"},
    },
    "defaults": {
        "model": _MODEL | {"description": f"contact model: {_MODELS_TEXT} (default {spec.DEFAULT_MODEL})"},
        "mu_torsion": POSITIVE | {"description": "torsional friction coefficient of soft contacts, a length (no "
                                                  "default: required when a contact is soft)"},
        "mu": NONNEG | {"description": f"friction coefficient (default {spec.DEFAULTS['mu']:g})"},
        "f_min": NONNEG | {"description": f"smallest normal force (default {spec.DEFAULTS['f_min']:g})"},
        "f_max": NONNEG | {"description": f"largest force magnitude (default {spec.DEFAULTS['f_max']:g})"},
        "stiffness": _STIFFNESS | {"description": "contact stiffness: a number (every linear axis; a soft contact's "
                                                  "torsion: it times mu_torsion^2), a 3-vector (diagonal, world "
                                                  "axes) or a symmetric positive definite 3x3 (point contacts), "
                                                  "4 values or a 4x4 (soft: x, y, z, torsion) (default "
                                                  f"{spec.DEFAULTS['stiffness']:g})"},
    },
    "contacts[]": {
        "name": {"type": ["string", "integer"], "description": "unique; default c1, c2, ..."},
        "link": NAME | {"description": "the link the contact is on (the palm/base link is allowed: zero rows of D)"},
        "point": vector(3) | {"description": "the contact point, in `frame`"},
        "normal": vector(3) | {"description": "points INTO the object, in `frame`; normalised with a warning if "
                                              "not unit; zero is an error"},
        "frame": {"enum": ["link", "world"], "description": "frame of point and normal (default link)"},
        "model": _MODEL | {"description": f"contact model: {_MODELS_TEXT} (default: `defaults.model`)"},
        "mu": NONNEG | {"description": "friction coefficient (default: `defaults.mu`; a frictionless contact "
                                       "ignores it)"},
        "mu_torsion": POSITIVE | {"description": "a soft contact's torsional friction coefficient, a length "
                                                 "(default: `defaults.mu_torsion`)"},
        "f_min": NONNEG | {"description": "smallest normal force (default: `defaults.f_min`)"},
        "f_max": NONNEG | {"description": "largest force magnitude (default: `defaults.f_max`)"},
        "stiffness": _STIFFNESS | {"description": "as `defaults.stiffness`: 3 axes (point), 4 (soft: x, y, z, torsion "
                                                  "[force x length/rad]), a number (frictionless: along the normal)"},
        "snap": {"type": "boolean", "description": "move the point onto the link's surface and take its normal"},
    },
    "transmission": {
        "matrix": _MATRIX | {"description": "rows: joints, columns: actuators"},
        "joints": names("joint") | {"description": "the rows (default: `actuated`)"},
        "actuators": names("actuator") | {"description": "the columns (default s1, s2, ...)"},
    },
    "hand": {
        "name": {"type": "string", "minLength": 1, "description": "the hand's name (its URDF/MJCF model name)"},
        "fingerprint": {"type": "string", "minLength": 1, "description": "a digest of the kinematics (joint names, "
                                                                         "types, axes, link placements)"},
    },
    "load": {
        "force": vector(3) | {"description": "force on the object"},
        "at": vector(3) | {"description": "point of application of `force` (default `object.origin`)"},
        "moment": vector(3) | {"description": "a moment added to that of `force`"},
        "wrench": vector(6) | {"description": "[fx, fy, fz, mx, my, mz] instead of force/at/moment"},
    },
    "history[]": {
        "kind": {"enum": list(EVENT_KINDS), "description": "step: from `time` on; ramp: 0 at `start` to full at "
                                                           "`end`, then held; sine: from `start` to `end`"},
        "time": NUMBER | {"description": "step: when it starts [s]"},
        "start": NUMBER | {"description": "ramp, sine: when it starts [s]"},
        "end": NUMBER | {"description": "ramp, sine: when it ends [s] (sine: default never)"},
        "period": POSITIVE | {"description": "sine: period [s]"},
        "phase": NUMBER | {"description": "sine: phase [rad]"},
        "force": vector(3) | {"description": "as in `load`"},
        "at": vector(3) | {"description": "as in `load`"},
        "moment": vector(3) | {"description": "as in `load`"},
        "wrench": vector(6) | {"description": "as in `load`"},
    },
    "controller": {
        "method": {"enum": list(METHODS), "description": "newton (eq. 34) or gradient (eq. 31)"},
        "zeta": POSITIVE | {"description": "gain [1/s]"},
        "Z": {"oneOf": [POSITIVE, {"type": "array", "items": {"oneOf": [NUMBER, {"type": "array", "items": NUMBER}]}}],
              "description": "gradient metric: a number, h diagonal values or an h x h symmetric positive definite "
                             "matrix"},
        "dt": POSITIVE | {"description": "time step [s]"},
        "duration": POSITIVE | {"description": "length of the run [s]"},
        "y0": {"oneOf": [{"const": "auto"}, {"type": "array", "items": NUMBER}],
               "description": "start: auto (the phase-1 point) or h numbers"},
        "compensation": {"enum": list(COMPENSATIONS), "description": "servo (hybrid scheme, fig. 3) or measured "
                                                                     "(fig. 2)"},
        "delay": NONNEG | {"description": "sensor delay of the measured load [s] (measured only)"},
        "weights": ref("controller.weights") | {"description": "weights of the constraint kinds in V"},
    },
    "controller.weights": {
        c: POSITIVE | {"description": f"weight of the {c} terms of V (default 1)"} for c in WEIGHT_KINDS
    },
}
"""Section -> key -> its JSON Schema (with a ``description``): the one table to extend when the reader gains a key."""

_REQUIRED = {"": ("contacts",), "contacts[]": ("link", "point", "normal"), "history[]": ("kind",),
             "transmission": ("matrix",)}


class SchemaGap(LookupError):
    """Keys the reader accepts without an entry in :data:`PROPERTIES` (or entries for keys it does not accept).

    Attributes:
        missing: Section -> the keys the reader accepts there without a schema entry.
        stale: Section -> the keys described there that the reader does not accept.
    """

    def __init__(self, missing: dict[str, tuple[str, ...]], stale: dict[str, tuple[str, ...]]):
        self.missing, self.stale = missing, stale
        parts = [f"{s or 'top level'}: {', '.join(k)}" for s, k in missing.items()]
        text = "keys accepted by the contacts reader without an entry in powergrasp.schema.PROPERTIES: " + "; ".join(parts)
        if stale:
            text += "; entries for keys the reader does not accept: " + "; ".join(
                f"{s or 'top level'}: {', '.join(k)}" for s, k in stale.items())
        super().__init__(text)


def _check() -> None:
    """Raise :class:`SchemaGap` unless :data:`PROPERTIES` describes exactly the keys of :data:`SECTIONS`."""
    missing = {s: tuple(k for k in keys if k not in PROPERTIES.get(s, {})) for s, keys in SECTIONS.items()}
    stale = {s: tuple(k for k in PROPERTIES.get(s, {}) if k not in keys) for s, keys in SECTIONS.items()}
    missing = {s: k for s, k in missing.items() if k}
    stale = {s: k for s, k in stale.items() if k}
    if missing or stale:
        raise SchemaGap(missing, stale)


_NULL = {"type": "null"}


def _nullable(p: dict[str, Any]) -> dict[str, Any]:
    """``p`` or ``null``: a top-level section written empty (``load:``) counts as absent, as the reader reads it."""
    inner = {k: v for k, v in p.items() if k not in ("description", "title")}
    out = {"anyOf": [inner, _NULL]}
    out.update({k: p[k] for k in ("title", "description") if k in p})
    return out


def _section(section: str) -> dict[str, Any]:
    keys = SECTIONS[section]
    table = PROPERTIES[section]
    props = {k: table[k] for k in keys}
    if section == "":
        props = {k: p if k in _REQUIRED[""] else _nullable(p) for k, p in props.items()}
    out: dict[str, Any] = {"type": "object", "additionalProperties": False, "properties": props}
    if _REQUIRED.get(section):
        out["required"] = list(_REQUIRED[section])
    return out


def contacts_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of the contacts file. Raises :class:`SchemaGap` when the table lags the reader."""
    _check()
    top = _section("")
    defs = {_def_name(s): _section(s) for s in SECTIONS if s}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "powergrasp contacts file",
        "description": "A hand's contacts with an object, its configuration and the load (see the documentation, "
                       "'The contacts file'). Generated from powergrasp.spec by powergrasp.schema.",
        **top,
        "$defs": defs,
    }


def schema_text() -> str:
    """The text of :data:`SCHEMA_FILE`: :func:`contacts_schema` as indented JSON, one final newline."""
    return json.dumps(contacts_schema(), indent=2, ensure_ascii=False) + "\n"


def schema_uri() -> str:
    """The ``file:`` URI of the installed :data:`SCHEMA_FILE` (what editors read)."""
    return SCHEMA_FILE.resolve().as_uri()


def schema_comment() -> str:
    """The first line of a contacts file that tells YAML editors (yaml-language-server) its schema."""
    return f"# yaml-language-server: $schema={schema_uri()}"


def _type_text(s: dict[str, Any]) -> str:
    """A short human reading of a property's schema for the documentation's tables."""
    if "title" in s:
        return str(s["title"])
    if "$ref" in s:
        return "mapping (below)"
    if "enum" in s:
        return " \\| ".join(f"`{v}`" for v in s["enum"])
    if "oneOf" in s:
        return " or ".join(_type_text(o) for o in s["oneOf"])
    if "const" in s:
        return f"`{s['const']}`"
    t = s.get("type")
    if isinstance(t, list):
        return " or ".join(t)
    if t == "array":
        n = s.get("minItems")
        inner = _type_text(s.get("items", {})) if s.get("items") else "value"
        if n is not None and n == s.get("maxItems"):
            return f"{n} x {inner}"
        return f"list of {inner}"
    if t == "number":
        if "exclusiveMinimum" in s:
            return "number > 0"
        if s.get("minimum") == 0:
            return "number >= 0"
        return "number"
    if t == "object":
        return "mapping"
    return str(t)


def markdown_tables() -> str:
    """One Markdown table per section (key, type, meaning), in the reader's key order: the documentation's key list."""
    _check()
    out = ["<!-- generated by `python -m powergrasp.schema --markdown`; do not edit -->", ""]
    for section, keys in SECTIONS.items():
        title = "top level" if not section else f"`{section.replace('[]', '[i]')}`"
        out += [f"#### {title}", "", "| key | type | meaning |", "| --- | --- | --- |"]
        req = _REQUIRED.get(section, ())
        for k in keys:
            p = PROPERTIES[section][k]
            desc = p.get("description", "").replace("|", "\\|")
            out.append(f"| `{k}`{' (required)' if k in req else ''} | {_type_text(p)} | {desc} |")
        out.append("")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if args not in ([], ["--markdown"]):
        print("usage: python -m powergrasp.schema [--markdown]", file=sys.stderr)
        return 2
    sys.stdout.write(markdown_tables() if args else schema_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
