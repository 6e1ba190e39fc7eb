"""The matplotlib pictures: a still 3-D picture of a grasp (``view --png``) and the simulation's plot
(``simulate --plot``, figs. 4, 5, 7 of the paper).

:func:`plot_grasp` draws the glyph model of :mod:`powergrasp.view.glyphs`, the one the meshcat scene draws: the
same scene size, cone height, force scale, slip-margin colours and mode colours. Normals n_i in blue, friction
cones as translucent wire cones (none for a frictionless contact), forces p_i (applied by the hand to the object)
as arrows coloured by the margin to slipping, soft contacts' torsional moments as arcs about their normals (with an
arrow head, in their force arrow's colour), the load's force in grey, the uncontrollable modes (dashed) optionally,
each link as the box around its visual shapes, and the grasped object (when the contacts file describes its shape)
as a light translucent surface with its outline.

Both pictures draw on a bare Agg :class:`~matplotlib.figure.Figure` (no pyplot: no global state, no window) and
are written by :func:`save_figure`, atomically (:mod:`powergrasp.output`). Names (contacts, joints, files) are
free text: no ``$`` in them starts matplotlib's mathtext (:func:`plain_text`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .glyphs import (
    CONE_COLOR, DEFAULT_OPTIONS, LOAD_COLOR, NORMAL_COLOR, OBJECT_COLOR, OBJECT_EDGE_COLOR, ArcGlyph, GraspGlyphs,
    SceneOptions, css, grasp_glyphs,
)
from .shapes import object_description, object_edges

if TYPE_CHECKING:
    from matplotlib.figure import Figure
    from matplotlib.legend import Legend
    from matplotlib.text import Text

    from ..analysis import Analysis
    from ..control import History
    from ..loading import LoadedGrasp
    from ..optimize import ForceSolution
    from ..spec import ObjectSpec

__all__ = ["FORMATS", "plain_text", "plot_grasp", "plot_simulation", "save_figure"]

FORMATS = (".png", ".svg", ".pdf")
"""The picture formats :func:`plot_grasp` writes (from the file's extension)."""


def plain_text(*items: Text | Legend | None) -> None:
    """Draw these texts (``Text`` objects, or legends: all their texts) as typed, without mathtext.

    Names (contacts, joints, files) are free text: a ``$`` in them must not start matplotlib's
    mathtext (``c$$1`` would fail to draw). Tick labels keep their own mathtext (``10^-2``).
    """
    from matplotlib.legend import Legend

    for item in items:
        if item is None:
            continue
        for t in item.get_texts() if isinstance(item, Legend) else [item]:
            t.set_parse_math(False)


def save_figure(fig: Figure, path: str | Path, *, option: str | None = None, overwrite: bool = False,
                dpi: int = 110) -> int:
    """Save a matplotlib figure to ``path`` atomically (:mod:`powergrasp.output`), format from the extension.

    Returns the file size in bytes.
    """
    from ..output import write_output

    fmt = Path(path).suffix.lower().lstrip(".") or "png"
    return write_output(path, lambda fh: fig.savefig(fh, format=fmt, dpi=dpi), option=option, overwrite=overwrite)


def _agg_figure(size: tuple[float, float]) -> Figure:
    """A figure drawn by Agg, whatever pyplot's backend is (no window, works in notebooks and CI)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    return fig


# ----------------------------------------------------------------------------- the grasp picture's parts


def _cone_lines(c: np.ndarray, n: np.ndarray, mu: float, h: float, k: int = 12) -> tuple[np.ndarray, list[np.ndarray]]:
    """Wire lines of a cone: apex c, axis n, half-angle atan(mu), height h."""
    n = np.asarray(n, float) / np.linalg.norm(n)
    a = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 0, 1.0])
    u = np.cross(n, a)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    th = np.linspace(0, 2 * np.pi, 48)
    rim = c + h * n + h * mu * (np.outer(np.cos(th), u) + np.outer(np.sin(th), v))
    spokes = [np.vstack([c, rim[j]]) for j in range(0, 48, 48 // k)]
    return rim, spokes


def _box_corners(lo: np.ndarray, hi: np.ndarray, T: np.ndarray) -> np.ndarray:
    C = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return C @ T[:3, :3].T + T[:3, 3]


def _box_edges(W: np.ndarray) -> list[np.ndarray]:
    """The 12 edges of a box given by its 8 corners (as :func:`_box_corners` orders them)."""
    return [W[[a, b]] for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]


def _object_surfaces(obj: ObjectSpec, k: int = 32) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """World (X, Y, Z) grids of the object's surface, for ``plot_surface``."""
    M = obj.matrix
    u = np.linspace(0, 2 * np.pi, k + 1)
    grids = []
    if obj.shape == "cylinder":
        r, h = obj.size[0], obj.size[1] / 2
        U, Z = np.meshgrid(u, [-h, h])
        grids.append((r * np.cos(U), r * np.sin(U), Z))
        for z in (-h, h):  # caps
            U, Rr = np.meshgrid(u, [0.0, r])
            grids.append((Rr * np.cos(U), Rr * np.sin(U), np.full_like(U, z)))
    elif obj.shape == "sphere":
        r = obj.size[0]
        U, V = np.meshgrid(u, np.linspace(0, np.pi, k // 2 + 1))
        grids.append((r * np.cos(U) * np.sin(V), r * np.sin(U) * np.sin(V), r * np.cos(V)))
    else:
        half = np.asarray(obj.size, dtype=float) / 2
        a, b = np.meshgrid([-1.0, 1.0], [-1.0, 1.0])
        for ax in range(3):
            for sgn in (-1.0, 1.0):
                P: list[np.ndarray] = [a, a, a]
                o1, o2 = [i for i in range(3) if i != ax]
                P[ax], P[o1], P[o2] = np.full_like(a, sgn * half[ax]), a * half[o1], b * half[o2]
                grids.append((P[0], P[1], P[2]))
    out = []
    for X, Y, Z in grids:
        W = np.stack([X, Y, Z], axis=-1) @ M[:3, :3].T + M[:3, 3]
        out.append((W[..., 0], W[..., 1], W[..., 2]))
    return out


def _draw_object(ax: Any, obj: ObjectSpec) -> None:
    face, edge = css(OBJECT_COLOR), css(OBJECT_EDGE_COLOR)
    if obj.shape == "mesh":
        from .shapes import object_mesh

        V, F = object_mesh(obj)
        M = obj.matrix
        W = V @ M[:3, :3].T + M[:3, 3]
        ax.plot_trisurf(W[:, 0], W[:, 1], W[:, 2], triangles=F, color=face, alpha=0.18, linewidth=0, shade=False)
        return
    for X, Y, Z in _object_surfaces(obj):
        ax.plot_surface(X, Y, Z, color=face, alpha=0.18, linewidth=0, shade=False)
    M = obj.matrix
    for e in object_edges(obj):
        ax.plot(*(e @ M[:3, :3].T + M[:3, 3]).T, color=edge, lw=0.9, alpha=0.9)


def _draw_contacts(ax: Any, model: GraspGlyphs) -> None:
    lay = model.layout
    for c in model.contacts:
        if c.cone:
            rim, spokes = _cone_lines(c.point, c.normal, c.mu, lay.cone_height)
            ax.plot(*rim.T, color=css(CONE_COLOR), lw=0.7, alpha=0.8)
            for s in spokes:
                ax.plot(*s.T, color=css(CONE_COLOR), lw=0.5, alpha=0.5)
        ax.quiver(*c.point, *(lay.normal_length * c.normal), color=css(NORMAL_COLOR), lw=1.5)
        ax.scatter(*c.point, color="k", s=14)
        ax.text(*c.point, " " + c.name, fontsize=8, parse_math=False)


ARC_LW = 2.0
"""Line width of the arcs (torsional moments) in the PNG."""


def arc_head_lines(arc: ArcGlyph) -> list[np.ndarray]:
    """The arrow head of an arc as two lines (2, 3) from its tip back to either side of the arc's end."""
    end, d = arc.head()
    h = arc.head_length * arc.scale
    side = (end - arc.point) / max(float(np.linalg.norm(end - arc.point)), 1e-300)  # radial, in the arc's plane
    tip = end + h * d
    return [np.vstack([tip, end + 0.35 * h * side]), np.vstack([tip, end - 0.35 * h * side])]


def _draw_arc(ax: Any, arc: ArcGlyph, color: Any, **kw: Any) -> None:
    if not arc.radius > 0:
        return
    ax.plot(*arc.points().T, color=color, lw=ARC_LW, **kw)
    for seg in arc_head_lines(arc):
        ax.plot(*seg.T, color=color, lw=ARC_LW, **kw)


def _draw_forces(ax: Any, model: GraspGlyphs) -> list[str]:
    """The force arrows, the torsion arcs, the load's and the modes; returns the caption's lines about them."""
    lines = []
    for f in model.forces:
        ax.quiver(*f.point, *f.vector, color=f.color, lw=2.5, arrow_length_ratio=0.2)
    for a in model.torsions:
        _draw_arc(ax, a, a.color)
    if model.force_scale is not None:
        lines.append(f"forces: 1 force unit = {model.force_scale:g} length units; colour = slip margin "
                     "(green 1, red 0, magenta < 0)")
    if model.torsions:
        lines.append(f"arcs: torsional moments m_n about n_i (right-hand rule), radius "
                     f"{model.torsions[0].base_radius:.3g} + |m_n| / mu_torsion x {model.force_scale:g}")
    if any(not c.cone for c in model.contacts):
        lines.append("frictionless contacts: no cone; colour = normal-force margin to its bounds")
    if model.load is not None:
        ax.quiver(*model.load.origin, *model.load.vector, color=css(LOAD_COLOR), lw=2.0, arrow_length_ratio=0.2)
        lines.append("grey: the load's force at the moment origin, same scale")
    for m in model.modes:
        for _, point, vec in m.arrows:
            ax.quiver(*point, *vec, color=css(m.color), lw=1.2, linestyle="--")
        for a in m.arcs:
            _draw_arc(ax, a, css(m.color), linestyle="--")
    if model.n_modes:
        lines.append(f"uncontrollable modes u1..u{model.n_modes} (dashed, sign arbitrary)")
    return lines


def _frame(ax: Any, lo: np.ndarray, hi: np.ndarray) -> None:
    """Equal axes around the box [lo, hi], 10 % margin."""
    c = (lo + hi) / 2
    r = max(float(np.max(hi - lo)) / 2, 1e-9) * 1.1
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")


def plot_grasp(
    loaded: LoadedGrasp,
    path: str | Path,
    solution: ForceSolution | None = None,
    analysis: Analysis | None = None,
    *,
    history: History | None = None,
    options: SceneOptions | None = None,
    links: bool = True,
    overwrite: bool = False,
    dpi: int = 110,
    option: str | None = None,
) -> dict[str, Any]:
    """Draw the grasp and save it as a PNG (or SVG, PDF).

    Args:
        loaded: A :class:`~powergrasp.loading.LoadedGrasp`.
        path: Output picture: ``.png`` (or ``.svg``, ``.pdf``), checked before any drawing and
            written atomically (:mod:`powergrasp.output`).
        solution: Optional :class:`~powergrasp.optimize.ForceSolution` (its forces are drawn).
        analysis: Optional :class:`~powergrasp.analysis.Analysis` (for the
            uncontrollable modes when ``options.uncontrollable``).
        history: Optional :class:`~powergrasp.control.History`: its last forces are drawn when no solution is
            given, and its forces and loads count for the force scale (as in the meshcat scene).
        options: Scales and what to draw (as for the HTML scene; default ``SceneOptions()``).
        links: Draw each link's visual bounding box (from the URDF; also needs ``options.hand``).
        overwrite: Replace an existing file.
        option: The option that named ``path`` (``--png``), for error messages.

    Returns:
        ``{"force_scale", "cone_height", "size", "warnings", "object"}``: the scales
        used (those of the meshcat scene of the same grasp) and the problems met (missing meshes).

    Raises:
        FileExistsError: ``path`` exists (or appears while drawing) and ``overwrite`` is false (an
            :class:`~powergrasp.output.OutputExistsError`, also an InputError).
        InputError: ``path`` cannot be written or has another extension than :data:`FORMATS`.
    """
    from mpl_toolkits.mplot3d import Axes3D  # noqa: F401  (registers the 3-D projection)

    from ..output import check_output

    check_output(path, option, overwrite, suffix=FORMATS)
    options = options if options is not None else DEFAULT_OPTIONS
    model = grasp_glyphs(loaded, solution, history, analysis, replace(options, hand=options.hand and links))
    lay = model.layout
    fig = _agg_figure((7, 6))
    ax = fig.add_subplot(projection="3d")
    corners = [lay.lo[None], lay.hi[None]]
    for lo, hi, T in model.hand.link_boxes() if model.hand is not None else []:
        W = _box_corners(lo, hi, T)
        corners.append(W)
        for e in _box_edges(W):
            ax.plot(*e.T, color="0.55", lw=0.8)
    if model.object is not None:
        _draw_object(ax, model.object)
    _draw_contacts(ax, model)
    caption = [model.legend["title"]] + _draw_forces(ax, model)
    caption.append(f"cones: height {lay.cone_height:.3g}, half-angle atan(mu)")
    if model.object is not None:
        caption.append(f"object (sand): {object_description(model.object)}")
    ax.set_title("\n".join(caption), fontsize=8, parse_math=False)
    P = np.vstack(corners)
    _frame(ax, P.min(axis=0), P.max(axis=0))
    fig.tight_layout()
    save_figure(fig, path, option=option, overwrite=overwrite, dpi=dpi)
    return {"force_scale": model.force_scale, "cone_height": float(lay.cone_height), "size": lay.size,
            "warnings": () if model.hand is None else model.hand.warnings,
            "object": None if model.object is None else model.object.shape}


# ----------------------------------------------------------------------------- the simulation's plot


def plot_simulation(path: str | Path, runs: Sequence[History], optimum: ForceSolution | None = None,
                    reference: History | None = None, *, overwrite: bool = False, option: str | None = "--plot",
                    dpi: int = 110) -> int:
    """Figs. 4, 5, 7 of the paper: torque histories; plus y, V and the smallest margin (written atomically).

    Args:
        path: Output picture (its extension gives the format).
        runs: One or more runs of the same grasp (one line style each).
        optimum: The optimal solution for the final load (its torques drawn as dotted lines).
        reference: A run to compare the smallest margin with (the servo without delay), or ``None``.
        overwrite, option: As for :func:`save_figure`.

    Returns:
        The file size in bytes.
    """
    fig = _agg_figure((11, 7))
    axes = fig.subplots(2, 2, sharex=True)
    ax_t, ax_y, ax_v, ax_m = axes.ravel()
    styles = ["-", "--", ":", "-."]
    for r, H in enumerate(runs):
        ls = styles[r % len(styles)]
        lab = f" (run {r + 1})" if len(runs) > 1 else ""
        for k, j in enumerate(H.joint_names):
            ax_t.plot(H.times, H.torques[:, k], ls, label=f"{j}{lab}")
        for k in range(H.y.shape[1]):
            ax_y.plot(H.times, H.y[:, k], ls, label=f"y{k + 1}{lab}")
        V = np.where(np.isfinite(H.V), H.V, np.nan)
        ax_v.semilogy(H.times, V, ls, label=f"V{lab}")
        ax_m.plot(H.times, H.min_margin, ls, label=f"smallest margin{lab}")
    if reference is not None:
        ax_m.plot(reference.times, reference.min_margin, "k:", label="servo, no delay")
    if optimum is not None:
        for v in optimum.torques:
            ax_t.axhline(v, color="0.6", lw=0.8, ls=":")
    ax_m.axhline(0, color="r", lw=0.8)
    ctrl = runs[0].controller
    if ctrl is not None:
        ax_t.set_title(f"joint torques ({ctrl.method} law, zeta = {ctrl.zeta:g})")
    ax_y.set_title("grasp variables y")
    ax_v.set_title("cost V")
    ax_m.set_title("smallest margin min(-sigma) [force]")
    for ax in axes.ravel():
        ax.grid(True, alpha=0.3)
        plain_text(ax.legend(fontsize=7, loc="best"))  # joint names are free text (a '$' is no mathtext)
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    fig.tight_layout()
    return save_figure(fig, path, option=option, overwrite=overwrite, dpi=dpi)
