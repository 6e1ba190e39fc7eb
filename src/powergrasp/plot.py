"""A static picture of a grasp: matplotlib (Agg) 3-D view of contacts, normals, cones, forces.

For a quick look in a terminal workflow (``powergrasp view ... --png OUT.png``).
The picture uses the same conventions and scales as :mod:`powergrasp.scene`:
normals n_i in blue, friction cones as translucent wire cones of height
``cone_height``, forces p_i (applied by the hand to the object) as arrows of
length ``|p_i| * force_scale`` coloured by the margin to slipping, the
uncontrollable modes optionally, the links as boxes (the bounding box of
each link's visual geometry) when the hand's visuals are given, and the
grasped object (when the contacts file describes its shape) as a light
translucent surface with its outline.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .scene import (
    MODE_COLORS, OBJECT_COLOR, OBJECT_EDGE_COLOR, SceneOptions, _nice, margin_color, object_corners, object_description,
    object_edges, slip_margin,
)

__all__ = ["plot_grasp", "FORMATS", "plain_text", "save_figure"]

FORMATS = (".png", ".svg", ".pdf")
"""The picture formats :func:`plot_grasp` writes (from the file's extension)."""


def plain_text(*items) -> None:
    """Draw these texts (``Text`` objects, or legends: all their texts) as typed, without mathtext.

    Names (contacts, joints, files) are free text: a ``$`` in them must not start matplotlib's
    mathtext (``c$$1`` would fail to draw). Tick labels keep their own mathtext (``10^-2``).
    """
    for item in items:
        if item is None:
            continue
        texts = item.get_texts() if hasattr(item, "get_texts") else [item]
        for t in texts:
            t.set_parse_math(False)


def save_figure(fig, path, *, option: str | None = None, overwrite: bool = False, dpi: int = 110) -> int:
    """Save a matplotlib figure to ``path`` atomically (:mod:`powergrasp.output`), format from the extension.

    Returns the file size in bytes.
    """
    from .output import write_output

    fmt = Path(path).suffix.lower().lstrip(".") or "png"
    return write_output(path, lambda fh: fig.savefig(fh, format=fmt, dpi=dpi), option=option, overwrite=overwrite)


def _cone_lines(c, n, mu, h, k=12):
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


def _box_edges(lo, hi, T):
    C = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    W = C @ T[:3, :3].T + T[:3, 3]
    edges = []
    for a in range(8):
        for b in range(a + 1, 8):
            if bin(a ^ b).count("1") == 1:
                edges.append(W[[a, b]])
    return edges


def _object_surfaces(obj, k: int = 32) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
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
        h = np.asarray(obj.size, dtype=float) / 2
        a, b = np.meshgrid([-1.0, 1.0], [-1.0, 1.0])
        for ax in range(3):
            for sgn in (-1.0, 1.0):
                P: list[np.ndarray] = [a, a, a]
                o1, o2 = [i for i in range(3) if i != ax]
                P[ax], P[o1], P[o2] = np.full_like(a, sgn * h[ax]), a * h[o1], b * h[o2]
                grids.append((P[0], P[1], P[2]))
    out = []
    for X, Y, Z in grids:
        W = np.stack([X, Y, Z], axis=-1) @ M[:3, :3].T + M[:3, 3]
        out.append((W[..., 0], W[..., 1], W[..., 2]))
    return out


def plot_grasp(
    loaded,
    path,
    solution=None,
    analysis=None,
    *,
    options: SceneOptions | None = None,
    links: bool = True,
    overwrite: bool = False,
    dpi: int = 110,
    option: str | None = None,
) -> dict:
    """Draw the grasp and save it as a PNG.

    Args:
        loaded: A :class:`~powergrasp.loading.LoadedGrasp`.
        path: Output picture: ``.png`` (or ``.svg``, ``.pdf``), checked before any drawing and
            written atomically (:mod:`powergrasp.output`).
        solution: Optional object with ``forces`` (n, 3) (a ForceSolution).
        analysis: Optional :class:`~powergrasp.analysis.Analysis` (for the
            uncontrollable modes when ``options.uncontrollable``).
        options: Scales and what to draw (as for the HTML scene; default ``SceneOptions()``).
        links: Draw each link's visual bounding box (from the URDF).
        overwrite: Replace an existing file.
        option: The option that named ``path`` (``--png``), for error messages.

    Returns:
        ``{"force_scale", "cone_height", "size", "warnings"}``: the scales
        used and the problems met (missing meshes).

    Raises:
        FileExistsError: ``path`` exists (or appears while drawing) and ``overwrite`` is false (an
            :class:`~powergrasp.output.OutputExistsError`, also an InputError).
        InputError: ``path`` cannot be written or has another extension than :data:`FORMATS`.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d import Axes3D  # noqa: F401  (registers the 3-D projection)

    from .output import check_output

    check_output(path, option, overwrite, suffix=FORMATS)
    options = options if options is not None else SceneOptions()
    g = loaded.grasp
    P = np.asarray(g.points, float)
    boxes = []
    warnings: list[str] = []
    if links:
        from .scene import _shape_corners
        from .visual import link_placements, load_visuals

        vis = load_visuals(loaded.hand.source, max_faces=options.max_faces)
        warnings += list(vis.warnings)
        known = set(loaded.hand.links)
        pl = link_placements(loaded.hand, loaded.q, [lk for lk in vis.links if lk in known])
        for lk, T in pl.items():
            pts = np.vstack([_shape_corners(s, np.eye(4), vis) for s in vis.shapes if s.link == lk])
            boxes.append(_box_edges(pts.min(axis=0), pts.max(axis=0), T))
    obj = getattr(getattr(loaded, "spec", None), "object", None) if options.object else None
    allpts = [P] + [np.vstack(b) for b in boxes] + ([object_corners(obj)] if obj is not None else [])
    Q = np.vstack(allpts)
    lo, hi = Q.min(axis=0), Q.max(axis=0)
    size = float(np.linalg.norm(hi - lo)) or 1.0
    cone_h = options.cone_height if options.cone_height is not None else 0.18 * size

    fig = Figure(figsize=(7, 6))
    FigureCanvasAgg(fig)  # Agg, whatever pyplot's backend is (no window, works in notebooks and CI)
    ax = fig.add_subplot(projection="3d")
    for edges in boxes:
        for e in edges:
            ax.plot(*e.T, color="0.55", lw=0.8)
    if obj is not None:
        face, edge = "#%06x" % OBJECT_COLOR, "#%06x" % OBJECT_EDGE_COLOR
        for X, Y, Z in _object_surfaces(obj):
            ax.plot_surface(X, Y, Z, color=face, alpha=0.18, linewidth=0, shade=False)
        M = obj.matrix
        for e in object_edges(obj):
            ax.plot(*(e @ M[:3, :3].T + M[:3, 3]).T, color=edge, lw=0.9, alpha=0.9)
    for i in range(g.n):
        rim, spokes = _cone_lines(P[i], g.normals[i], float(g.mu[i]), cone_h)
        ax.plot(*rim.T, color="#3fa9f5", lw=0.7, alpha=0.8)
        for s in spokes:
            ax.plot(*s.T, color="#3fa9f5", lw=0.5, alpha=0.5)
        ax.quiver(*P[i], *(0.12 * size * g.normals[i]), color="#1f4fbf", lw=1.5)
        ax.scatter(*P[i], color="k", s=14)
        ax.text(*P[i], " " + g.contact_names[i], fontsize=8, parse_math=False)
    fscale = None
    title = f"{Path(loaded.hand.source).name} + {Path(loaded.spec.source).name}"
    if solution is not None:
        F = np.asarray(solution.forces, float).reshape(g.n, 3)
        fmax = float(np.max(np.linalg.norm(F, axis=1))) if g.n else 0.0
        fscale = options.force_scale if options.force_scale is not None else (_nice(0.3 * size / fmax) if fmax > 0 else 1.0)
        for i in range(g.n):
            m = slip_margin(F[i], g.normals[i], float(g.mu[i]))
            ax.quiver(*P[i], *(F[i] * fscale), color=margin_color(m), lw=2.5, arrow_length_ratio=0.2)
        title += f"\nforces: 1 force unit = {fscale:g} length units; colour = slip margin (green 1, red 0, magenta < 0)"
    if options.uncontrollable:
        if analysis is None:
            from .analysis import analyze

            analysis = analyze(g)
        U = np.asarray(analysis.uncontrollable, float)
        for k in range(U.shape[1]):
            col = "#%06x" % MODE_COLORS[k % len(MODE_COLORS)]
            for i in range(g.n):
                v = U[3 * i : 3 * i + 3, k]
                if np.linalg.norm(v) > 1e-6:
                    ax.quiver(*P[i], *(v * 0.3 * size), color=col, lw=1.2, linestyle="--")
        if U.shape[1]:
            title += f"\nuncontrollable modes u1..u{U.shape[1]} (dashed, sign arbitrary)"
    title += f"\ncones: height {cone_h:.3g}, half-angle atan(mu)"
    if obj is not None:
        title += f"\nobject (sand): {object_description(obj)}"
    ax.set_title(title, fontsize=8, parse_math=False)
    c = (lo + hi) / 2
    r = max(float(np.max(hi - lo)) / 2, 1e-9) * 1.1
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    try:
        ax.set_box_aspect((1, 1, 1))
    except Exception:  # old matplotlib
        pass
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    fig.tight_layout()
    save_figure(fig, path, option=option, overwrite=overwrite, dpi=dpi)
    return {"force_scale": fscale, "cone_height": float(cone_h), "size": size, "warnings": tuple(warnings),
            "object": None if obj is None else obj.shape}
