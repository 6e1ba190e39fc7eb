"""``powergrasp view``: the grasp as an offline HTML scene (meshcat), a PNG, or a live meshcat viewer."""

from __future__ import annotations

import os
import sys
from typing import Any

import typer

from powergrasp.errors import InputError
from powergrasp.controller import MAX_STEPS

from ..common import HAND_HELP, check_outputs, load, out, print_json, require, timed, warn_all
from ..live import DEFAULT_HOST
from ._args import QUIET, VERBOSE, finite, parse_vector


def register(app: typer.Typer) -> None:
    app.command("view")(view_cmd)


def _parse_dir(text: str) -> tuple[float, float, float]:
    """``"x,y,z"``: three finite numbers, not all zero, scaled so the largest is 1 (no overflow downstream)."""
    v = parse_vector(text, "--view-dir", 3)
    big = max(abs(x) for x in v)
    if big == 0:
        raise InputError("must be three numbers 'x,y,z', not all zero", field="--view-dir")
    return (v[0] / big, v[1] / big, v[2] / big)


def view_cmd(
    hand: str = typer.Argument(..., help=HAND_HELP),
    contacts: str = typer.Argument(..., help="Contacts YAML file ('-': read it from standard input)."),
    html: str = typer.Option(None, "--html", help="Write one self-contained, offline HTML file (meshcat scene)."),
    png: str = typer.Option(None, "--png", help="Write a matplotlib 3-D picture (contacts, normals, cones, forces, link boxes)."),
    serve: bool = typer.Option(False, "--serve", help="Open a live meshcat viewer (starts a local server; Ctrl-C stops it)."),
    host: str = typer.Option(
        DEFAULT_HOST, "--host",
        help="With --serve: the address to listen on (default 127.0.0.1, this machine only; 0.0.0.0 exposes it to the "
        "network)."
    ),
    port: int = typer.Option(
        None, "--port",
        help="With --serve: the web port (default: the first free port from 7000; 0: any free port)."
    ),
    solve: bool = typer.Option(False, "--solve", help="Draw the optimal contact forces (powergrasp.optimize)."),
    simulate: bool = typer.Option(False, "--simulate", help="Add the controller history as an animation (powergrasp.control)."),
    max_steps: int = typer.Option(MAX_STEPS, "--max-steps", help="With --simulate: the most time steps (duration / dt)."),
    uncontrollable: bool = typer.Option(False, "--uncontrollable", help="Draw the uncontrollable internal-force modes."),
    force_scale: float = typer.Option(
        None, "--force-scale", callback=finite,
        help="Arrow length per force unit, in length units per force unit (default: automatic)."
    ),
    cone_height: float = typer.Option(
        None, "--cone-height", callback=finite,
        help="Height of the friction cones, in length units (default: 18% of the scene size)."
    ),
    max_faces: int = typer.Option(4000, "--max-faces", help="Face budget per mesh; larger meshes are decimated."),
    view_dir: str = typer.Option("1,-0.7,0.8", "--view-dir", help="Initial camera direction from the scene centre, 'x,y,z'."),
    links: bool = typer.Option(True, "--links/--no-links", help="In the PNG, draw each link's bounding box."),
    show_object: bool = typer.Option(
        True, "--object/--no-object",
        help="Draw the object when the contacts file describes its shape (object: shape, size, pose)."
    ),
    quality: bool = typer.Option(
        False, "--quality",
        help="In the scene, draw the pure forces at the object origin this hand can resist (surface) and those "
        "every internal force could (wireframe), on top of the file's load (see 'powergrasp quality')."
    ),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace existing output files."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object on stdout: the files written, the warnings."),
    quiet: bool = QUIET,
    verbose: bool = VERBOSE,
) -> None:
    """Show a grasp: hand, contacts, normals, friction cones and (with --solve) the optimal forces."""
    from powergrasp.analysis import analyze
    from powergrasp.view import SceneOptions, build_scene

    if html is None and png is None and not serve:
        raise InputError("nothing to do", field="view", hint="give --html OUT.html, --png OUT.png or --serve")
    if force_scale is not None and not force_scale > 0:
        raise InputError(f"must be > 0, got {force_scale:g}", field="--force-scale")
    if cone_height is not None and not cone_height > 0:
        raise InputError(f"must be > 0, got {cone_height:g}", field="--cone-height")
    if max_faces < 12:
        raise InputError(f"must be at least 12, got {max_faces}", field="--max-faces")
    vdir = _parse_dir(view_dir)
    if quality and html is None and not serve:
        raise InputError("draws in the meshcat scene only", field="--quality", hint="add --html OUT.html or --serve")
    check_outputs([(html, "--html", (".html", ".htm")), (png, "--png", ".png")], overwrite)
    for needed, option, wanted in (("meshcat", "--html", html), ("meshcat", "--serve", serve),
                                   ("umsgpack", "--html", html or serve), ("matplotlib", "--png", png)):
        if wanted:
            require(needed, option)
    if not serve and (host != DEFAULT_HOST or port is not None):
        raise InputError("only with --serve", field="--host" if host != DEFAULT_HOST else "--port")
    if port is not None and not 0 <= port <= 65535:
        raise InputError(f"must be a port number 0..65535, got {port}", field="--port")

    loaded = load(hand, contacts, mesh_warnings=False)  # the scene names each missing mesh itself
    warnings = list(loaded.warnings)  # for --json; each is also printed on stderr where it arises
    written: list[dict[str, Any]] = []
    analysis = analyze(loaded.grasp)
    solution = history = None
    if solve:
        from powergrasp.optimize import optimize

        solution = optimize(loaded.grasp, analysis)
    if simulate:
        from powergrasp.control import simulate as run_simulation
        from powergrasp.scenario import scenario_from_spec, scenario_warnings

        # the run of `powergrasp simulate` on this file: its history: and controller: sections
        if max_steps < 1:
            raise InputError(f"must be at least 1, got {max_steps}", field="--max-steps")
        hist, ctrl = scenario_from_spec(loaded.spec, analysis.h, max_steps=max_steps)
        sw = list(scenario_warnings(hist, ctrl, contacts))
        warn_all(sw)
        warnings += sw
        history = run_simulation(loaded.grasp, analysis, history=hist, controller=ctrl)
    opts = SceneOptions(
        force_scale=force_scale, cone_height=cone_height, uncontrollable=uncontrollable, max_faces=max_faces, view_dir=vdir,
        object=show_object,
    )
    scene = None
    if html or serve:
        with timed("scene"):
            scene = build_scene(loaded, solution, history, analysis, options=opts)
        if quality:
            from powergrasp.quality import force_set
            from powergrasp.view.quality import add_force_sets

            add_force_sets(scene, force_set(loaded.grasp, analysis), loaded.grasp.origin)
        warn_all(scene.warnings)
        warnings += list(scene.warnings)
    if html:
        size = scene.save_html(html, overwrite=overwrite, option="--html")
        i = scene.info
        extra = f", {i['meshes_stored']} meshes stored for {i['mesh_instances']} uses" if i["mesh_instances"] else ""
        anim = f", animation of {i['animation']['samples']} samples" if i.get("animation") else ""
        written.append({"path": html, "kind": "html", "bytes": size, "contacts": i["contacts"],
                        "meshes_stored": i["meshes_stored"], "mesh_instances": i["mesh_instances"],
                        "animation_samples": (i.get("animation") or {}).get("samples"),
                        "scales": list(scene.legend.get("scales", []))})
        if not json_out:
            out.print(f"wrote {html} ({size / 1e6:.2f} MB; {i['contacts']} contacts{extra}{anim})")
            for line in scene.legend.get("scales", []):
                out.print(f"  {line}")
    if png:
        from powergrasp.view import plot_grasp

        r = plot_grasp(loaded, png, solution, analysis, history=history, options=opts, links=links, overwrite=overwrite,
                       option="--png")
        if scene is None:
            warn_all(r["warnings"])
            warnings += list(r["warnings"])
        written.append({"path": png, "kind": "png", "bytes": os.path.getsize(png), "force_scale": r["force_scale"]})
        if not json_out:
            out.print(f"wrote {png}" + (f" (1 force unit = {r['force_scale']:g} length units)" if r["force_scale"] else ""))
    if history is not None and history.stopped:  # as `powergrasp simulate`: the run up to the stop is shown, exit 3
        from powergrasp.errors import InfeasibleError

        stop = InfeasibleError(history.message, file=contacts, field="history")
        if not serve:
            if json_out:
                print_json({"written": written, "warnings": warnings, "error": stop.one_line()})
            raise stop
        warn_all([f"{stop.one_line()}; the animation ends there"])
        warnings.append(f"{stop.one_line()}; the animation ends there")
    if serve:
        _serve(scene, host, port, {"written": written, "warnings": warnings} if json_out else None)
    elif json_out:
        print_json({"written": written, "warnings": warnings})


def _serve(scene: Any, host: str, port: int | None, report: dict[str, Any] | None = None) -> None:
    """Serve the scene in a live meshcat viewer on ``host`` only, until Ctrl-C or SIGTERM.

    ``report``: with ``--json``, the object printed (with the viewer's address added) instead of the text line.
    """
    import signal
    import time

    from ..live import LiveViewer, is_loopback

    def _stop(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)  # also when started in the background (SIGINT ignored)
    with LiveViewer(host, port) as live:
        try:
            scene.send(live.visualizer())
            bound = ", ".join(f"[{a}]:{p}" if ":" in a else f"{a}:{p}" for a, p in live.addresses)
            reach = "this machine only" if all(is_loopback(a) for a, _ in live.addresses) else "REACHABLE FROM THE NETWORK"
            if report is not None:
                print_json({**report, "serving": {"url": live.url, "bound": [list(a) for a in live.addresses],
                                                  "loopback_only": all(is_loopback(a) for a, _ in live.addresses)}})
            else:
                out.print(f"meshcat viewer listening at {live.url} (bound to {bound}: {reach}; Ctrl-C to stop)")
            sys.stdout.flush()
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            out.print("stopped")
