"""What a picture of a grasp is, whatever draws it: the glyph model shared by the meshcat scene and the PNG.

One computation, :func:`grasp_glyphs`, turns a loaded grasp (plus, optionally, a force solution, a controller
history and the analysis) into a :class:`GraspGlyphs`: the scene's extent and size (:class:`Layout`), each
contact's point, normal and friction cone (:class:`ContactGlyph`), each force arrow with its slip margin and colour
(:class:`ForceGlyph`), the load's arrow, the uncontrollable modes (:class:`ModeGlyph`), the object and the
legend's text. :mod:`powergrasp.view.meshcat_scene` writes it as meshcat commands and
:mod:`powergrasp.view.pictures` draws it with matplotlib, so both show the same scales and colours.

Scales (``L`` = the scene size, the diagonal of the box around the contacts, the hand's visual shapes and the
object): cones ``CONE_FRACTION * L`` high, normals ``NORMAL_FRACTION * L`` long, forces ``|p| * force_scale``
with a round ``force_scale`` making the largest force (or load) ``FORCE_FRACTION * L`` long, uncontrollable
modes ``MODE_FRACTION * L`` per unit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from ..visual import DEFAULT_MAX_FACES

from .shapes import HandGeometry, hand_geometry, object_corners

if TYPE_CHECKING:
    from ..analysis import Analysis
    from ..control import History
    from ..loading import LoadedGrasp
    from ..optimize import ForceSolution
    from ..spec import ObjectSpec

__all__ = [
    "CONE_COLOR", "CONE_FRACTION", "DEFAULT_OPTIONS", "FORCE_FRACTION", "LOAD_COLOR", "MODE_COLORS", "MODE_FRACTION",
    "NORMAL_COLOR", "NORMAL_FRACTION", "OBJECT_COLOR", "OBJECT_EDGE_COLOR", "OBJECT_OPACITY", "POINT_COLOR",
    "SERIES_COLORS", "SLIP_COLOR", "ContactGlyph", "ForceGlyph", "GraspGlyphs", "Layout", "LoadGlyph", "ModeGlyph",
    "SceneOptions", "Timeline", "css", "grasp_glyphs", "hex_color", "layout", "margin_color", "nice_scale",
    "slip_margin", "timeline",
]

MODE_COLORS = (0x8E44AD, 0xE67E22, 0x16A085, 0xC0392B, 0x2C3E50, 0xD35400)
"""Colours of the uncontrollable modes u1, u2, ..."""

SERIES_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")
"""Line colours of the contacts in the legend's margin-over-time chart."""

NORMAL_COLOR = 0x1F4FBF
CONE_COLOR = 0x3FA9F5
POINT_COLOR = 0xFFFFFF
LOAD_COLOR = 0x555555
SLIP_COLOR = (0.85, 0.0, 0.85)
OBJECT_COLOR = 0xD2B48C
"""The grasped object: a light sand colour, neutral against the hand's greys and the glyphs' colours."""
OBJECT_OPACITY = 0.4
OBJECT_EDGE_COLOR = 0x6B5A3E

FORCE_FRACTION = 0.3
"""The largest force (or load) is drawn this fraction of the scene size long (rounded scale)."""
CONE_FRACTION = 0.18
"""Default height of the friction cones, as a fraction of the scene size."""
NORMAL_FRACTION = 0.12
"""Length of the normal arrows, as a fraction of the scene size."""
MODE_FRACTION = 0.3
"""Length of a unit uncontrollable mode's part at a contact, as a fraction of the scene size."""
MODE_MIN_PART = 1e-6
"""A mode's part at a contact shorter than this (the basis is orthonormal) is not drawn."""


@dataclass(frozen=True)
class SceneOptions:
    """What to draw and at which scale (the meshcat scene and the PNG alike).

    Attributes:
        force_scale: Arrow length per unit of force [length/force]; ``None``
            picks a round number making the largest force about 30 % of the
            scene size.
        cone_height: Height of the friction cones [length]; ``None``: 18 % of
            the scene size.
        uncontrollable: Draw the uncontrollable internal-force modes.
        hand: Draw the hand's visual geometry.
        max_faces: Face budget of one mesh (larger meshes are decimated).
        animation_seconds: Playing time of a history; ``None``: 1 s per 30
            samples, between 4 and 20 s.
        max_frames: Largest number of key frames of an animation (the history
            is subsampled evenly, keeping its last sample).
        view_dir: Direction from the scene's centre to the initial camera
            position (world axes).
        object: Draw the grasped object when the contacts file describes
            its shape (``object: {shape, size, pose}``).
    """

    force_scale: float | None = None
    cone_height: float | None = None
    uncontrollable: bool = False
    hand: bool = True
    max_faces: int = DEFAULT_MAX_FACES
    animation_seconds: float | None = None
    max_frames: int = 300
    view_dir: tuple[float, ...] = (1.0, -0.7, 0.8)
    object: bool = True


DEFAULT_OPTIONS = SceneOptions()
"""What is drawn when no options are given."""


# ----------------------------------------------------------------------------- margins, colours, round scales


def slip_margin(force: Any, normal: Any, mu: float) -> float:
    """Margin to slipping of one contact force: ``1 - angle(p, n) / atan(mu)``.

    1 when p is along the normal, 0 on the friction cone, negative outside it
    (slipping); ``-inf`` for a zero force or ``mu = 0`` with a tangential part.
    """
    p = np.asarray(force, dtype=float)
    n = np.asarray(normal, dtype=float)
    pn = float(np.linalg.norm(p))
    if pn == 0:
        return -math.inf
    ang = math.acos(max(-1.0, min(1.0, float(p @ n) / (pn * np.linalg.norm(n)))))
    half = math.atan(mu)
    if half == 0:
        return 1.0 if ang < 1e-12 else -math.inf
    return 1.0 - ang / half


def margin_color(margin: float) -> tuple[float, float, float]:
    """RGB in [0, 1]: red (0) - yellow (0.5) - green (1); magenta below 0 (slipping)."""
    if not margin >= 0:
        return SLIP_COLOR
    m = min(1.0, float(margin))
    red, yellow, green = np.array([0.9, 0.1, 0.1]), np.array([0.95, 0.85, 0.1]), np.array([0.1, 0.75, 0.2])
    c = red + (yellow - red) * (m / 0.5) if m < 0.5 else yellow + (green - yellow) * ((m - 0.5) / 0.5)
    return (float(c[0]), float(c[1]), float(c[2]))


def hex_color(rgb: Any) -> int:
    """``0xRRGGBB`` of an RGB(A) triple in [0, 1] (clipped)."""
    r, g, b = (int(round(255 * max(0.0, min(1.0, x)))) for x in rgb[:3])
    return (r << 16) | (g << 8) | b


def css(color: int) -> str:
    """``#rrggbb`` of ``0xRRGGBB``."""
    return "#%06x" % color


def nice_scale(x: float) -> float:
    """Largest 1, 2 or 5 times a power of ten not above ``x`` (x > 0)."""
    e = math.floor(math.log10(x))
    for m in (5.0, 2.0, 1.0):
        if m * 10**e <= x * (1 + 1e-12):
            return m * 10**e
    return 10 ** (e - 1) * 5


# ----------------------------------------------------------------------------- the glyph model


@dataclass(frozen=True)
class Layout:
    """Where the picture is and how large its glyphs are [length].

    Attributes:
        lo, hi: Corners of the box around the contacts, the hand's shapes and the object.
        center: Its centre.
        size: Its diagonal (1 when it is empty): the scene size L all glyphs scale with.
        display_scale: The power of ten bringing the scene to a few units across (meshcat's camera).
        cone_height: Height of the friction cones.
        normal_length: Length of the normal arrows.
        mode_length: Length of a unit uncontrollable mode's part.
    """

    lo: np.ndarray
    hi: np.ndarray
    center: np.ndarray
    size: float
    display_scale: float
    cone_height: float
    normal_length: float
    mode_length: float


def layout(points: list[np.ndarray], options: SceneOptions) -> Layout:
    """The :class:`Layout` of a scene spanning ``points`` (arrays of world points (k, 3))."""
    P = np.vstack(points) if points else np.zeros((1, 3))
    lo, hi = P.min(axis=0), P.max(axis=0)
    size = float(np.linalg.norm(hi - lo))
    if not size > 0:
        size = 1.0
    k = 1.0 if 0.5 <= size <= 20 else 10.0 ** (-round(math.log10(size / 3.0)))
    cone_h = float(options.cone_height) if options.cone_height is not None else CONE_FRACTION * size
    return Layout(lo, hi, (lo + hi) / 2, size, k, cone_h, NORMAL_FRACTION * size, MODE_FRACTION * size)


@dataclass(frozen=True)
class ContactGlyph:
    """One contact: point c_i, unit normal n_i (into the object), friction cone of half-angle atan(mu_i)."""

    name: str
    point: np.ndarray
    normal: np.ndarray
    mu: float
    cone_radius: float


@dataclass(frozen=True)
class ForceGlyph:
    """The force p_i the hand applies at a contact, drawn as ``vector = p_i * force_scale`` from the point."""

    contact: str
    point: np.ndarray
    force: np.ndarray
    vector: np.ndarray
    margin: float
    color: tuple[float, float, float]


@dataclass(frozen=True)
class LoadGlyph:
    """The load's force at the moment origin, drawn as ``vector = force * force_scale`` (its moment is not drawn).

    ``still``: the solution's or the grasp's load; otherwise the last sample of a history's (time-varying) load.
    """

    origin: np.ndarray
    force: np.ndarray
    vector: np.ndarray
    still: bool


@dataclass(frozen=True)
class ModeGlyph:
    """One uncontrollable internal-force mode: its parts ``(contact, point, vector)`` longer than MODE_MIN_PART."""

    label: str
    color: int
    arrows: tuple[tuple[str, np.ndarray, np.ndarray], ...]


@dataclass(frozen=True)
class Timeline:
    """The key frames of a history's animation.

    Attributes:
        samples: T, the history's length.
        frames: Indices of the key frames (evenly spaced, at most ``options.max_frames``, the last one kept).
        key_times: Playing time of each key frame [s], from 0 to ``seconds``.
        seconds: Playing time of the whole history.
        t0, t1: First and last time of the history (its time units).
        margins: Slip margin of each contact at each key frame, (n lists of len(frames)).
    """

    samples: int
    frames: np.ndarray
    key_times: list[float]
    seconds: float
    t0: float
    t1: float
    margins: tuple[tuple[float, ...], ...]


def timeline(loaded: LoadedGrasp, history: History, forces: np.ndarray, options: SceneOptions) -> Timeline | None:
    """The :class:`Timeline` of ``history`` (forces (T, n, 3)); ``None`` for an empty history."""
    grasp = loaded.grasp
    times = np.asarray(history.times, dtype=float).ravel()
    T = len(times)
    if T == 0:
        return None
    idx = np.unique(np.linspace(0, T - 1, min(T, options.max_frames)).round().astype(int))
    t0, t1 = float(times[0]), float(times[-1])
    span = t1 - t0
    dur = options.animation_seconds
    if dur is None:
        dur = min(max(T / 30.0, 4.0), 20.0)
    keyt = [float((times[j] - t0) / span * dur) if span > 0 else float(dur * q / max(len(idx) - 1, 1))
            for q, j in enumerate(idx)]
    margins = tuple(tuple(slip_margin(forces[j, i], grasp.normals[i], float(grasp.mu[i])) for j in idx)
                    for i in range(grasp.n))
    return Timeline(T, idx, keyt, float(dur), t0, t1, margins)


@dataclass(frozen=True)
class GraspGlyphs:
    """Everything a picture of the grasp shows, in world coordinates.

    Attributes:
        layout: Extent and glyph sizes.
        contacts: One glyph per contact.
        forces: One arrow per contact (the solution's forces, else the history's last), or none.
        force_scale: Length per force unit of the arrows (``None`` without forces).
        load: The load's force arrow at the moment origin, or ``None``.
        modes: The uncontrollable modes (with ``options.uncontrollable``).
        n_modes: ``g - h`` (with ``options.uncontrollable``, else 0).
        object: The object drawn (``None``: none described, or not asked for).
        hand: The hand's placed visuals (``None`` with ``options.hand`` false).
        history_forces: The history's forces (T, n, 3), when a history is given.
        history_loads: The history's loads (T, 6), when a history with loads is given.
        timeline: The animation's key frames and margins over time (a non-empty history), else ``None``.
        legend: Title, notes, per-contact rows, colour scale, modes, scales, object (see :mod:`.legend`).
    """

    layout: Layout
    contacts: tuple[ContactGlyph, ...]
    forces: tuple[ForceGlyph, ...]
    force_scale: float | None
    load: LoadGlyph | None
    modes: tuple[ModeGlyph, ...]
    n_modes: int
    object: ObjectSpec | None
    hand: HandGeometry | None
    history_forces: np.ndarray | None = None
    history_loads: np.ndarray | None = None
    timeline: Timeline | None = None
    legend: dict[str, Any] = field(default_factory=dict)


def _force_scale(forces: np.ndarray, loads: list[np.ndarray], size: float, options: SceneOptions) -> float:
    """``options.force_scale``, or the round scale drawing the largest force or load FORCE_FRACTION * size long."""
    if options.force_scale is not None:
        return float(options.force_scale)
    fmax = float(np.max(np.linalg.norm(forces, axis=-1))) if forces.size else 0.0
    for w in loads:
        w = np.asarray(w, dtype=float).reshape(-1, 6)
        fmax = max(fmax, float(np.max(np.linalg.norm(w[:, :3], axis=1))))
    return nice_scale(FORCE_FRACTION * size / fmax) if fmax > 0 else 1.0


def _force_glyphs(loaded: LoadedGrasp, solution: ForceSolution | None, history: History | None,
                  size: float, options: SceneOptions) -> tuple[tuple[ForceGlyph, ...], float | None, np.ndarray | None]:
    """The force arrows (solution's forces, else the history's last), their scale, and the history's forces."""
    grasp = loaded.grasp
    n = grasp.n
    forces = None if solution is None else np.asarray(solution.forces, dtype=float).reshape(n, 3)
    hist_forces = None if history is None else np.asarray(history.forces, dtype=float).reshape(-1, n, 3)
    if forces is None and hist_forces is not None:
        forces = hist_forces[-1]
    if forces is None:
        return (), None, hist_forces
    all_f = forces if hist_forces is None else np.concatenate([forces[None], hist_forces])
    loads = [w for w in (grasp.load, None if solution is None else solution.load,
                         None if history is None else history.loads) if w is not None]
    fscale = _force_scale(all_f, loads, size, options)
    glyphs = []
    for i in range(n):
        p = forces[i]
        m = slip_margin(p, grasp.normals[i], float(grasp.mu[i]))
        glyphs.append(ForceGlyph(grasp.contact_names[i], np.asarray(grasp.points[i], dtype=float), p, p * fscale, m,
                                 margin_color(m)))
    return tuple(glyphs), fscale, hist_forces


def _still_load(loaded: LoadedGrasp, solution: ForceSolution | None) -> np.ndarray | None:
    """The load shown still: the solution's, else the grasp's (6,), or ``None``."""
    if solution is not None and solution.load is not None:
        return np.asarray(solution.load, dtype=float)
    if loaded.grasp.load is not None:
        return np.asarray(loaded.grasp.load, dtype=float)
    return None


def _load_glyph(loaded: LoadedGrasp, solution: ForceSolution | None, history_loads: np.ndarray | None,
                fscale: float | None) -> LoadGlyph | None:
    """The load's force arrow: the still load's, else (with a history whose load has a force) its last sample."""
    if fscale is None:
        return None
    origin = np.asarray(loaded.grasp.origin, dtype=float)
    load = _still_load(loaded, solution)
    if load is not None and np.linalg.norm(load[:3]) > 0:
        return LoadGlyph(origin, load[:3], load[:3] * fscale, still=True)
    if history_loads is not None and np.any(np.linalg.norm(history_loads[:, :3], axis=1) > 0):
        return LoadGlyph(origin, history_loads[-1, :3], history_loads[-1, :3] * fscale, still=False)
    return None


def _mode_glyphs(loaded: LoadedGrasp, analysis: Analysis | None, size: float) -> tuple[tuple[ModeGlyph, ...], int]:
    """The uncontrollable modes (columns of ``analysis.uncontrollable``) and their count g - h."""
    grasp = loaded.grasp
    if analysis is None:
        from ..analysis import analyze

        analysis = analyze(grasp)
    U = np.asarray(analysis.uncontrollable, dtype=float)
    modes = []
    for k in range(U.shape[1]):
        arrows = []
        for i in range(grasp.n):
            v = U[3 * i : 3 * i + 3, k]
            if np.linalg.norm(v) >= MODE_MIN_PART:
                arrows.append((grasp.contact_names[i], np.asarray(grasp.points[i], dtype=float), v * MODE_FRACTION * size))
        modes.append(ModeGlyph(f"u{k + 1}", MODE_COLORS[k % len(MODE_COLORS)], tuple(arrows)))
    return tuple(modes), int(U.shape[1])


def grasp_glyphs(
    loaded: LoadedGrasp,
    solution: ForceSolution | None = None,
    history: History | None = None,
    analysis: Analysis | None = None,
    options: SceneOptions = DEFAULT_OPTIONS,
    *,
    hand: HandGeometry | None = None,
) -> GraspGlyphs:
    """The glyph model of a grasp: one computation of every scale, colour and legend text.

    Args:
        loaded: The grasp, hand and configuration.
        solution: The optimal forces (drawn as arrows).
        history: A controller run (its last forces are drawn when no solution is given; its forces and loads
            count for the force scale).
        analysis: The grasp's analysis (computed for the uncontrollable modes when needed and not given).
        options: Scales and what to draw.
        hand: The hand's placed visuals (read from the URDF when ``options.hand`` and not given).
    """
    from .legend import legend

    grasp = loaded.grasp
    if options.hand and hand is None:
        hand = hand_geometry(loaded, options.max_faces)
    if not options.hand:
        hand = None
    obj = loaded.spec.object if options.object else None
    pts = [np.asarray(grasp.points, dtype=float)]
    if hand is not None and hand.visuals.shapes:
        pts.append(hand.corners())
    if obj is not None:
        pts.append(object_corners(obj))
    lay = layout(pts, options)
    contacts = tuple(
        ContactGlyph(grasp.contact_names[i], np.asarray(grasp.points[i], dtype=float),
                     np.asarray(grasp.normals[i], dtype=float), float(grasp.mu[i]), lay.cone_height * float(grasp.mu[i]))
        for i in range(grasp.n)
    )
    forces, fscale, hist_forces = _force_glyphs(loaded, solution, history, lay.size, options)
    modes, n_modes = _mode_glyphs(loaded, analysis, lay.size) if options.uncontrollable else ((), 0)
    times = hist_loads = None
    if history is not None and hist_forces is not None:
        times = timeline(loaded, history, hist_forces, options)
        if times is not None and np.asarray(history.loads).size:
            hist_loads = np.asarray(history.loads, dtype=float).reshape(times.samples, 6)
    model = GraspGlyphs(lay, contacts, forces, fscale, _load_glyph(loaded, solution, hist_loads, fscale), modes,
                        n_modes, obj, hand, hist_forces, hist_loads, times)
    return replace(model, legend=legend(model, loaded, solution, history, options))
