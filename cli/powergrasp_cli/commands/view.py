"""``powergrasp view``: the grasp as an offline HTML scene (meshcat), a PNG, or a live meshcat viewer."""

from __future__ import annotations

import sys

import typer

from powergrasp.errors import InputError

from ..common import HAND_HELP, check_output, load, out


def register(app: typer.Typer) -> None:
    app.command("view")(view_cmd)


def _parse_dir(text: str) -> tuple[float, float, float]:
    try:
        v = tuple(float(x) for x in text.split(","))
    except ValueError:
        v = ()
    if len(v) != 3 or not any(v):
        raise InputError(f"must be three numbers 'x,y,z', not all zero, got {text!r}", field="--view-dir")
    return v


def view_cmd(
    hand: str = typer.Argument(..., help=HAND_HELP),
    contacts: str = typer.Argument(..., help="Contacts YAML file."),
    html: str = typer.Option(None, "--html", help="Write one self-contained, offline HTML file (meshcat scene)."),
    png: str = typer.Option(None, "--png", help="Write a matplotlib 3-D picture (contacts, normals, cones, forces, link boxes)."),
    serve: bool = typer.Option(False, "--serve", help="Open a live meshcat viewer (starts a local server; Ctrl-C stops it)."),
    solve: bool = typer.Option(False, "--solve", help="Draw the optimal contact forces (powergrasp.optimize)."),
    simulate: bool = typer.Option(False, "--simulate", help="Add the controller history as an animation (powergrasp.control)."),
    uncontrollable: bool = typer.Option(False, "--uncontrollable", help="Draw the uncontrollable internal-force modes."),
    force_scale: float = typer.Option(None, "--force-scale", help="Arrow length per force unit, in length units per force unit (default: automatic)."),
    cone_height: float = typer.Option(None, "--cone-height", help="Height of the friction cones, in length units (default: 18% of the scene size)."),
    max_faces: int = typer.Option(4000, "--max-faces", help="Face budget per mesh; larger meshes are decimated."),
    view_dir: str = typer.Option("1,-0.7,0.8", "--view-dir", help="Initial camera direction from the scene centre, 'x,y,z'."),
    links: bool = typer.Option(True, "--links/--no-links", help="In the PNG, draw each link's bounding box."),
    show_object: bool = typer.Option(True, "--object/--no-object", help="Draw the object when the contacts file describes its shape (object: shape, size, pose)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace existing output files."),
) -> None:
    """Show a grasp: hand, contacts, normals, friction cones and (with --solve) the optimal forces."""
    from powergrasp.analysis import analyze
    from powergrasp.scene import SceneOptions, build_scene

    if not (html or png or serve):
        raise InputError("nothing to do", field="view", hint="give --html OUT.html, --png OUT.png or --serve")
    if force_scale is not None and not force_scale > 0:
        raise InputError(f"must be > 0, got {force_scale:g}", field="--force-scale")
    if cone_height is not None and not cone_height > 0:
        raise InputError(f"must be > 0, got {cone_height:g}", field="--cone-height")
    if max_faces < 12:
        raise InputError(f"must be at least 12, got {max_faces}", field="--max-faces")
    vdir = _parse_dir(view_dir)
    check_output(html, "--html", overwrite)
    check_output(png, "--png", overwrite)

    loaded = load(hand, contacts, mesh_warnings=False)  # the scene names each missing mesh itself
    analysis = analyze(loaded.grasp)
    solution = history = None
    if solve:
        try:
            from powergrasp.optimize import optimize
        except ImportError:
            raise InputError("needs powergrasp.optimize, missing from this installation", field="--solve") from None
        solution = optimize(loaded.grasp, analysis)
    if simulate:
        try:
            from powergrasp.control import simulate as run_simulation
        except ImportError:
            raise InputError("needs powergrasp.control, missing from this installation", field="--simulate") from None
        history = run_simulation(loaded.grasp, analysis)
    opts = SceneOptions(
        force_scale=force_scale, cone_height=cone_height, uncontrollable=uncontrollable, max_faces=max_faces, view_dir=vdir,
        object=show_object,
    )
    scene = None
    if html or serve:
        scene = build_scene(loaded, solution, history, analysis, options=opts)
        for w in scene.warnings:
            print(f"powergrasp: warning: {w}", file=sys.stderr)
    if html:
        size = scene.save_html(html, overwrite=overwrite)
        i = scene.info
        extra = f", {i['meshes_stored']} meshes stored for {i['mesh_instances']} uses" if i["mesh_instances"] else ""
        anim = f", animation of {i['animation']['samples']} samples" if i.get("animation") else ""
        out.print(f"wrote {html} ({size / 1e6:.2f} MB; {i['contacts']} contacts{extra}{anim})")
        for line in scene.legend.get("scales", []):
            out.print(f"  {line}")
    if png:
        from powergrasp.plot import plot_grasp

        r = plot_grasp(loaded, png, solution, analysis, options=opts, links=links, overwrite=overwrite)
        if scene is None:
            for w in r["warnings"]:
                print(f"powergrasp: warning: {w}", file=sys.stderr)
        out.print(f"wrote {png}" + (f" (1 force unit = {r['force_scale']:g} length units)" if r["force_scale"] else ""))
    if serve:
        _serve(scene)


def _serve(scene) -> None:
    """Send the scene to a live meshcat server and keep it running until Ctrl-C."""
    import signal
    import time

    import meshcat

    def _stop(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _stop)
    vis = meshcat.Visualizer()
    try:
        scene.send(vis)
        out.print(f"meshcat viewer listening at {vis.url()} (Ctrl-C to stop)")
        sys.stdout.flush()
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        out.print("stopped")
    finally:
        proc = getattr(vis.window, "server_proc", None)
        if proc is not None and proc.poll() is None:  # the meshcat server this command started
            proc.terminate()
            proc.wait(timeout=10)
