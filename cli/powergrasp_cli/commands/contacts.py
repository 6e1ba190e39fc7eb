"""``powergrasp contacts``: place an object primitive in the hand and write the contacts it touches."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import typer

from powergrasp.contact_regions import MAX_PATCH_CORNERS
from powergrasp.contact_search import (
    OBJECT_SIZES, Primitive, contact_names, contacts_document, find_contacts, pose_matrix,
)
from powergrasp.errors import InputError, excerpt
from powergrasp.loading import load_hand, missing_meshes
from powergrasp.output import write_output

from ..common import HAND_HELP, STDIN, check_output, err, print_json, timed, warn_all
from ._args import JSON, QUIET, VERBOSE, finite


def register(app: typer.Typer) -> None:
    app.command("contacts")(contacts_cmd)


def _numbers(text: str, field: str, counts) -> list[float]:
    parts = [p for p in re.split(r"[,\s]+", text.strip()) if p]
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise InputError(f"must be numbers separated by spaces or commas, got {text!r}", field=field) from None
    if len(vals) not in counts:
        raise InputError(f"needs {' or '.join(map(str, counts))} numbers, got {len(vals)}", field=field)
    if not all(np.isfinite(vals)):
        raise InputError(f"must be finite, got {text!r}", field=field)
    return vals


def _configuration(text: str | None) -> dict[str, float]:
    """``joint=value,joint=value`` or a YAML file with a mapping (or a contacts file's ``configuration:``)."""
    if not text:
        return {}
    p = Path(text)
    try:
        is_file = p.is_file()
    except OSError:  # e.g. a long joint=value list is "File name too long" as a path
        is_file = False
    if is_file:  # the contacts file's reader: same YAML rules, same number rule
        from powergrasp.spec import read_configuration

        return read_configuration(text)
    else:
        items = []
        for part in [s for s in re.split(r"[,\s]+", text.strip()) if s]:
            name, eq, value = part.partition("=")
            if not eq or not name:
                raise InputError(f"expected joint=value, got {part!r}", field="--configuration")
            items.append((name, value))
    out = {}
    for name, value in items:
        try:
            x = float(value)
        except (TypeError, ValueError, OverflowError):
            raise InputError(f"joint {name}: not a number: {excerpt(value)}", field="--configuration") from None
        if not np.isfinite(x):
            raise InputError(f"joint {name}: must be finite", field="--configuration")
        out[str(name)] = x
    return out


def _json_contact(c, name: str) -> dict:
    out = {"name": name, "link": c.link, "point": c.point, "normal": c.normal, "gap": c.distance}
    if c.region is not None:
        out["region"] = {"kind": c.region.kind, "index": c.index, "of": len(c.region.points),
                         "extents": list(c.region.extents), "length": c.region.length, "area": c.region.area}
    return out


def contacts_cmd(
    hand: str = typer.Argument(..., help=HAND_HELP),
    obj: str = typer.Option(..., "--object", help="Object primitive (cylinder, sphere, box) or a mesh file (OBJ, STL, ...)."),
    size: str = typer.Option(
        None, "--size",
        help="cylinder: 'radius length' (axis = object z); sphere: 'radius'; box: 'x y z'. URDF length unit."
    ),
    scale: str = typer.Option("1", "--scale", help="Mesh scale: 's' or 'sx sy sz', about the mesh origin."),
    pose: str = typer.Option("0 0 0", "--pose", help="Object pose in the world: 'x y z' or 'x y z roll pitch yaw' (rad)."),
    hand_pose: str = typer.Option(
        None, "--hand-pose",
        help="Where the hand's root link is in the world: 'x y z' or 'x y z roll pitch yaw' (rad; a dataset's wrist "
             "pose). Written as 'hand_pose:'. Default: the identity."
    ),
    configuration: str = typer.Option(None, "--configuration", help="Joint positions: 'joint=value,...' or a YAML file."),
    tol: float = typer.Option(
        1e-4, "--tol", callback=finite,
        help="Largest link-object gap counted as contact (URDF length unit)."
    ),
    links: str = typer.Option(None, "--links", help="Only these links (comma-separated)."),
    root: str = typer.Option(None, "--root", help="Write 'root: LINK' (hand on an arm)."),
    one_point: bool = typer.Option(
        False, "--one-point",
        help="One contact per touching link shape (its point nearest to the object). Default: the points of each "
             "shape's whole touching region: 1 for a point-like region, the 2 ends of a line (a phalanx along a "
             f"cylinder), up to {MAX_PATCH_CORNERS} corners of a patch."
    ),
    output: str = typer.Option(..., "-o", "--output", help="Contacts YAML file to write ('-': standard output)."),
    overwrite: bool = typer.Option(False, "--overwrite", "--force", help="Overwrite the output file if it exists."),
    json_out: bool = JSON,
    quiet: bool = QUIET,
    verbose: bool = VERBOSE,
) -> None:
    """Find the links touching an object (primitive or mesh) and write a contacts file (points, inward normals, links).

    Each touching link shape gives the points of its touching region (within --tol): one point, the two ends of a
    line, or the corners of a patch, named LINK#k when several; --one-point gives one point per shape.
    """
    from powergrasp.mesh import MESH_SUFFIXES

    is_mesh = Path(obj).suffix.lower() in MESH_SUFFIXES
    if is_mesh:
        sc = _numbers(scale, "--scale", (1, 3))
        if any(s <= 0 for s in sc):
            raise InputError(f"must be > 0, got {scale!r}", field="--scale")
    else:
        if size is None:
            raise InputError("missing: the primitive's size", field="--size")
        if obj not in OBJECT_SIZES:
            raise InputError(f"must be one of {', '.join(OBJECT_SIZES)} or a mesh file ({', '.join(MESH_SUFFIXES)}), "
                             f"got {obj!r}", field="--object")
        sz = _numbers(size, "--size", (len(OBJECT_SIZES[obj]),))
        if any(s <= 0 for s in sz):
            raise InputError(f"must be > 0 ({' '.join(OBJECT_SIZES[obj])}), got {size!r}", field="--size")
    ps = _numbers(pose, "--pose", (3, 6))
    hp = None if hand_pose is None else (_numbers(hand_pose, "--hand-pose", (3, 6)) + [0.0, 0.0, 0.0])[:6]
    if not (np.isfinite(tol) and tol >= 0):
        raise InputError(f"must be >= 0, got {tol:g}", field="--tol")
    to_stdout = output == STDIN
    if to_stdout and json_out:
        raise InputError("'-o -' writes the contacts file on standard output, where --json would write too",
                         field="--json", hint="give -o FILE.yaml with --json")
    if not to_stdout:
        check_output(output, "-o", overwrite, suffix=(".yaml", ".yml"))
    conf = _configuration(configuration)
    h = load_hand(hand)
    warn_all(list(h.warnings) + missing_meshes(h))
    q, warnings = h.configuration(conf, source="--configuration")
    link_list = None
    if links:
        link_list = [s for s in re.split(r"[,\s]+", links) if s]
        for lk in link_list:
            h.check_link(lk, field="--links")
    if root:
        h.check_link(root, field="--root")
        below = set(h.links_below(root))
        link_list = [lk for lk in (link_list or h.links) if lk in below]
    if is_mesh:  # exact distances to the mesh's triangles, normals of its surface
        from powergrasp.mesh import MeshObject, mesh_shape

        shape = mesh_shape(obj, sc[0] if len(sc) == 1 else sc, field="--object")
        warn_all(shape.warnings)
        target: Primitive | MeshObject = MeshObject(shape, pose_matrix(ps))
        what = f"--scale '{scale}'"
        described = f"mesh {obj} x {scale}"
    else:
        target = Primitive(obj, tuple(sz), pose_matrix(ps))
        what = f"--size '{size}'"
        described = f"{obj} {dict(zip(OBJECT_SIZES[obj], sz))}"
    with timed("contact search"):
        found, w2, nearest = find_contacts(h, q, target, tol, links=link_list, tol_name="--tol", regions=not one_point,
                                           hand_pose=None if hp is None else pose_matrix(hp))
    warn_all(warnings + w2)
    if not found:
        where = f" (nearest: link {nearest[0]} at {nearest[1]:.4g})" if nearest else ""
        raise InputError(f"no link surface within {tol:g} of the object{where}", field="--pose",
                         hint="move the object or raise --tol")
    placed = "" if hand_pose is None else f" --hand-pose '{hand_pose}'"
    header = (
        f"Written by: powergrasp contacts {hand} --object {obj} {what} --pose '{pose}'{placed} --tol {tol:g}"
        f"{' --one-point' if one_point else ''}\n"
        f"Object: {described}, pose {ps}. Normals point into the object."
    )
    text = contacts_document(found, target, conf, root=root, header=header, hand=h.stamp(), hand_pose=hp)
    names = contact_names(found)
    if to_stdout:
        import sys

        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        write_output(output, text, option="-o", overwrite=overwrite)
    if json_out:
        print_json({"written": output, "contacts": [_json_contact(c, nm) for c, nm in zip(found, names)],
                    "warnings": list(h.warnings) + missing_meshes(h) + list(warnings) + list(w2)})
    else:
        err.print(f"{len(found)} contacts written to {'standard output' if to_stdout else output}: "
                  + ", ".join(names))

