"""What a picture of a grasp is, whatever draws it: the glyph model shared by the meshcat scene and the PNG.

One computation, :func:`grasp_glyphs`, turns a loaded grasp (plus, optionally, a force solution, a controller
history and the analysis) into a :class:`GraspGlyphs`: the scene's extent and size (:class:`Layout`), each
contact's point, normal and friction cone (:class:`ContactGlyph`), each force arrow with its slip margin and colour
(:class:`ForceGlyph`), each soft contact's torsional moment as an arc about its normal (:class:`ArcGlyph`), the
load's arrow, the uncontrollable modes (:class:`ModeGlyph`), the object and the legend's text.
:mod:`powergrasp.view.meshcat_scene` writes it as meshcat commands and :mod:`powergrasp.view.pictures` draws it
with matplotlib, so both show the same scales and colours.

Scales (``L`` = the scene size, the diagonal of the box around the contacts, the hand's visual shapes and the
object): cones ``CONE_FRACTION * L`` high, normals ``NORMAL_FRACTION * L`` long, forces ``|p| * force_scale``
with a round ``force_scale`` making the largest force (or load) ``FORCE_FRACTION * L`` long, uncontrollable
modes ``MODE_FRACTION * L`` per unit.

Contact models (:mod:`powergrasp.contact_models`):

* a soft contact's torsional moment m_n (about its normal n_i) is an arc of TORSION_SWEEP (3/4 of a turn) with an
  arrow head, centred at c_i in the plane normal to n_i, turning by the right-hand rule about n_i when m_n > 0 and
  the other way when m_n < 0, of radius ``ARC_BASE_FRACTION * L + |m_n| / mu_torsion_i * force_scale``
  (no arc for m_n = 0). The second term is the length of the force arrow of the tangential
  force that uses as much of the friction limit (``sqrt(|f_t|^2 + (m_n/mu_torsion)^2) <= mu f_n``), so on a
  feasible contact it is never longer than mu times the force arrow; the first keeps a small moment visible around
  the contact's sphere. The arc has the colour of that contact's force arrow. The uncontrollable modes' torsional
  parts are arcs of radius ``ARC_BASE_FRACTION * L + |m_n| * MODE_FRACTION * L`` (a mode's parts are in the
  components' own units, as its force parts are);
* a soft contact's slip margin counts its torsion (:func:`slip_margin`); a frictionless contact has no friction
  cone and cannot slip: its colour is its normal force's margin to its bounds (:func:`bound_margin`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from ..contact_models import FRICTIONLESS, POINT, SOFT, force_part
from ..visual import DEFAULT_MAX_FACES

from .shapes import HandGeometry, hand_geometry, object_corners
from .three import frame_y

if TYPE_CHECKING:
    from ..analysis import Analysis
    from ..control import History
    from ..grasp import Grasp
    from ..loading import LoadedGrasp
    from ..optimize import ForceSolution
    from ..spec import ObjectSpec

__all__ = [
    "ARC_BASE_FRACTION", "ARC_HEAD_FRACTION", "CONE_COLOR", "CONE_FRACTION", "DEFAULT_OPTIONS", "FORCE_FRACTION", "LOAD_COLOR",
    "MODE_COLORS", "MODE_FRACTION", "NORMAL_COLOR", "NORMAL_FRACTION", "OBJECT_COLOR", "OBJECT_EDGE_COLOR",
    "OBJECT_OPACITY", "POINT_COLOR", "SERIES_COLORS", "SLIP_COLOR", "TORSION_SWEEP", "ArcGlyph", "ContactGlyph",
    "ForceGlyph", "GraspGlyphs", "Layout", "LoadGlyph", "ModeGlyph", "SceneOptions", "Timeline", "arc_local",
    "arc_points", "arc_rotation", "arc_scale", "bound_margin", "contact_margin", "css", "grasp_glyphs", "hex_color",
    "layout", "margin_color", "nice_scale", "slip_margin", "timeline",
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
TORSION_SWEEP = 1.5 * math.pi
"""The angle an arc of a torsional moment sweeps (3/4 of a turn; its size shows in its radius)."""
ARC_HEAD_FRACTION = 0.045
"""Length of an arc's arrow head, as a fraction of the scene size (the force arrows' head length), at most
ARC_HEAD_RADII times the arc's radius."""
ARC_HEAD_RADII = 0.6
ARC_BASE_FRACTION = 0.03
"""An arc's radius starts at this fraction of the scene size (about twice the contact spheres' radius, so that a
small moment stays visible) and grows in proportion to its moment from there; a zero moment draws no arc."""
ARC_SEGMENTS = 36
"""Straight pieces an arc is drawn with."""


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


def slip_margin(force: Any, normal: Any, mu: float, torsion: float = 0.0, mu_torsion: float = 0.0) -> float:
    """Margin to slipping of one contact force: ``1 - angle(p, n) / atan(mu)``.

    1 when p is along the normal, 0 on the friction cone, negative outside it
    (slipping); ``-inf`` for a zero force or ``mu = 0`` with a tangential part.

    With a torsional moment ``torsion`` (m_n, about n; a soft contact of torsional coefficient ``mu_torsion``, a
    length) the angle is that of the friction's whole load: ``1 - atan2(r, f_n) / atan(mu)`` with
    ``r = sqrt(|f_t|^2 + (m_n / mu_torsion)^2)``, 0 on the soft-finger limit surface ``r = mu f_n``
    (:mod:`powergrasp.contact_models`); the same as above when m_n = 0; ``-inf`` for a moment with
    ``mu_torsion = 0`` or ``mu = 0``.
    """
    p = np.asarray(force, dtype=float)
    n = np.asarray(normal, dtype=float)
    if torsion:
        if not mu_torsion > 0 or not mu > 0:
            return -math.inf
        u = n / np.linalg.norm(n)
        fn = float(p @ u)
        r = math.hypot(float(np.linalg.norm(p - fn * u)), float(torsion) / float(mu_torsion))
        return 1.0 - math.atan2(r, fn) / math.atan(mu)
    pn = float(np.linalg.norm(p))
    if pn == 0:
        return -math.inf
    ang = math.acos(max(-1.0, min(1.0, float(p @ n) / (pn * np.linalg.norm(n)))))
    half = math.atan(mu)
    if half == 0:
        return 1.0 if ang < 1e-12 else -math.inf
    return 1.0 - ang / half


def bound_margin(normal_force: float, f_min: float, f_max: float) -> float:
    """The margin of a frictionless contact (it cannot slip: its force is ``f_n n_i``) to its normal-force bounds
    ``f_min <= f_n <= f_max``: ``2 min(f_n - f_min, f_max - f_n) / (f_max - f_min)``.

    1 halfway between the bounds, 0 on one, negative outside them; with ``f_max`` infinite, 1 above ``f_min``
    (nothing to approach above it); with ``f_min = f_max``, 0 on it; ``-inf`` below a bound in both cases.
    """
    fn, lo, hi = float(normal_force), float(f_min), float(f_max)
    d = min(fn - lo, hi - fn)
    if not math.isfinite(hi):
        return 1.0 if fn > lo else (0.0 if fn == lo else -math.inf)
    if not hi > lo:
        return 0.0 if d >= 0 else -math.inf
    return 2.0 * d / (hi - lo)


def contact_margin(grasp: Grasp, i: int, force: Any, torsion: float = 0.0) -> float:
    """The margin the colour of contact i shows for its force p_i (and torsional moment m_n): by its model,
    :func:`slip_margin` (point: without torsion; soft: with it) or :func:`bound_margin` (frictionless)."""
    model = grasp.layout.models[i]
    normal = grasp.normals[i]
    if model == FRICTIONLESS:
        return bound_margin(float(np.asarray(force, dtype=float) @ normal), float(grasp.f_min[i]), float(grasp.f_max[i]))
    if model == SOFT and grasp.mu_torsion is not None:
        return slip_margin(force, normal, float(grasp.mu[i]), float(torsion), float(grasp.mu_torsion[i]))
    return slip_margin(force, normal, float(grasp.mu[i]))


def _arc_radius(moment: float, per_moment: float, base: float) -> float:
    """An arc's radius: ``base + |moment| per_moment``, 0 for a zero moment (:class:`ArcGlyph`)."""
    m = abs(float(moment))
    return float(base) + m * float(per_moment) if m > 0 else 0.0


def arc_rotation(normal: Any, moment: float) -> np.ndarray:
    """The rotation taking an arc's own axes to the world: its axis (three.js' y) along n, the arc in its x-z plane
    from +z towards +x (turning positively about y); half a turn about its z axis when ``moment < 0`` (turning the
    other way about n)."""
    R = frame_y(normal)
    return R if moment >= 0 else R @ np.diag([-1.0, -1.0, 1.0])


def arc_local(radius: float, k: int = ARC_SEGMENTS + 1) -> np.ndarray:
    """The arc in its own axes (k, 3): ``radius (sin theta, 0, cos theta)``, theta from 0 to TORSION_SWEEP."""
    th = np.linspace(0.0, TORSION_SWEEP, k)
    return float(radius) * np.column_stack([np.sin(th), np.zeros(k), np.cos(th)])


def arc_scale(radius: float, reference_radius: float) -> float:
    """The uniform scale of an arc (and its head) drawn at ``reference_radius`` that gives it ``radius`` (1e-9 for
    a zero radius: three.js needs an invertible matrix)."""
    return max(float(radius) / float(reference_radius), 1e-9) if reference_radius > 0 else 1e-9


ARC_END_TANGENT = np.array([0.0, 0.0, 1.0])
"""The arc's direction at its end (theta = TORSION_SWEEP), in its own axes."""


def arc_points(center: Any, normal: Any, radius: float, moment: float, k: int = ARC_SEGMENTS + 1) -> np.ndarray:
    """World points (k, 3) of the arc of a moment about ``normal`` at ``center`` (:func:`arc_rotation`)."""
    return np.asarray(center, dtype=float) + arc_local(radius, k) @ arc_rotation(normal, moment).T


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
    """One contact: point c_i, unit normal n_i (into the object), friction cone of half-angle atan(mu_i) (none for a
    frictionless contact: :attr:`cone`), its contact model."""

    name: str
    point: np.ndarray
    normal: np.ndarray
    mu: float
    cone_radius: float
    model: str = POINT

    @property
    def cone(self) -> bool:
        """Whether a friction cone is drawn (not for a frictionless contact)."""
        return self.model != FRICTIONLESS


@dataclass(frozen=True)
class ForceGlyph:
    """The force p_i the hand applies at a contact, drawn as ``vector = p_i * force_scale`` from the point."""

    contact: str
    point: np.ndarray
    force: np.ndarray
    vector: np.ndarray
    margin: float
    color: tuple[float, float, float]
    torsion: float = 0.0
    model: str = POINT


@dataclass(frozen=True)
class ArcGlyph:
    """A moment about a contact's normal (a soft contact's torsional moment m_n, or a mode's torsional part).

    Drawn as the arc of a circle of ``radius`` centred at ``point`` in the plane normal to ``normal``, sweeping
    TORSION_SWEEP, turning by the right-hand rule about the normal when ``moment > 0`` (the other way when < 0),
    with an arrow head ``head_length`` long at its end. ``reference_radius`` (>= radius): the largest radius the
    arc takes in the picture (an animation scales the arc drawn at that radius); the radius of a moment m is
    ``base_radius + |m| per_moment`` (0 for m = 0; ``per_moment`` in length / (force x length)).
    """

    contact: str
    point: np.ndarray
    normal: np.ndarray
    moment: float
    radius: float
    color: tuple[float, float, float]
    head_length: float
    reference_radius: float
    per_moment: float
    base_radius: float

    def radius_of(self, moment: float) -> float:
        """The radius of this arc for another value of its moment (an animation's frame)."""
        return _arc_radius(moment, self.per_moment, self.base_radius)

    @property
    def scale(self) -> float:
        """:func:`arc_scale` of this arc: how much the arc drawn at ``reference_radius`` is scaled."""
        return arc_scale(self.radius, self.reference_radius)

    @property
    def rotation(self) -> np.ndarray:
        """:func:`arc_rotation` of this arc."""
        return arc_rotation(self.normal, self.moment)

    def points(self, k: int = ARC_SEGMENTS + 1) -> np.ndarray:
        """World points (k, 3) along the arc, from its start to its end (where the head is)."""
        return arc_points(self.point, self.normal, self.radius, self.moment, k)

    def head(self) -> tuple[np.ndarray, np.ndarray]:
        """``(base, direction)``: the end of the arc and the unit direction the head points to (the turning)."""
        return self.points()[-1], self.rotation @ ARC_END_TANGENT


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
    arcs: tuple[ArcGlyph, ...] = ()


@dataclass(frozen=True)
class Timeline:
    """The key frames of a history's animation.

    Attributes:
        samples: T, the history's length.
        frames: Indices of the key frames (evenly spaced, at most ``options.max_frames``, the last one kept).
        key_times: Playing time of each key frame [s], from 0 to ``seconds``.
        seconds: Playing time of the whole history.
        t0, t1: First and last time of the history (its time units).
        margins: The margin of each contact at each key frame (:func:`contact_margin`), (n lists of len(frames)).
    """

    samples: int
    frames: np.ndarray
    key_times: list[float]
    seconds: float
    t0: float
    t1: float
    margins: tuple[tuple[float, ...], ...]


def timeline(loaded: LoadedGrasp, history: History, forces: np.ndarray, options: SceneOptions,
             torsion: np.ndarray | None = None) -> Timeline | None:
    """The :class:`Timeline` of ``history`` (forces (T, n, 3), torsional moments (T, n) or ``None``: none);
    ``None`` for an empty history."""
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
    margins = tuple(tuple(contact_margin(grasp, i, forces[j, i], 0.0 if torsion is None else float(torsion[j, i]))
                          for j in idx) for i in range(grasp.n))
    return Timeline(T, idx, keyt, float(dur), t0, t1, margins)


@dataclass(frozen=True)
class GraspGlyphs:
    """Everything a picture of the grasp shows, in world coordinates.

    Attributes:
        layout: Extent and glyph sizes.
        contacts: One glyph per contact.
        forces: One arrow per contact (the solution's forces, else the history's last), or none.
        force_scale: Length per force unit of the arrows (``None`` without forces).
        torsions: One arc per soft contact whose torsional moment (the drawn one, or one of the history's) is not
            zero, in contact order, coloured like its force arrow.
        load: The load's force arrow at the moment origin, or ``None``.
        modes: The uncontrollable modes (with ``options.uncontrollable``).
        n_modes: ``g - h`` (with ``options.uncontrollable``, else 0).
        object: The object drawn (``None``: none described, or not asked for).
        hand: The hand's placed visuals (``None`` with ``options.hand`` false).
        history_forces: The history's forces (T, n, 3), when a history is given.
        history_torsion: The history's torsional moments (T, n), when a history with soft contacts is given.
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
    torsions: tuple[ArcGlyph, ...] = ()
    history_torsion: np.ndarray | None = None


def _force_scale(forces: np.ndarray, loads: list[np.ndarray], size: float, options: SceneOptions) -> float:
    """``options.force_scale``, or the round scale drawing the largest force or load FORCE_FRACTION * size long."""
    if options.force_scale is not None:
        return float(options.force_scale)
    fmax = float(np.max(np.linalg.norm(forces, axis=-1))) if forces.size else 0.0
    for w in loads:
        w = np.asarray(w, dtype=float).reshape(-1, 6)
        fmax = max(fmax, float(np.max(np.linalg.norm(w[:, :3], axis=1))))
    return nice_scale(FORCE_FRACTION * size / fmax) if fmax > 0 else 1.0


@dataclass(frozen=True)
class _Drawn:
    """The forces (and torsional moments) drawn: still (n, 3), (n,) and the history's (T, n, 3), (T, n)."""

    forces: np.ndarray | None
    torsion: np.ndarray
    history_forces: np.ndarray | None
    history_torsion: np.ndarray | None


def _drawn(grasp: Grasp, solution: ForceSolution | None, history: History | None) -> _Drawn:
    """The solution's forces and torsional moments, else the history's last; the history's (moments: ``None``
    without a soft contact, zeros where the solution or history carries none)."""
    n = grasp.n
    soft = grasp.layout.count(SOFT) > 0
    forces = None if solution is None else np.asarray(solution.forces, dtype=float).reshape(n, 3)
    torsion = np.zeros(n)
    if solution is not None and soft and solution.torsion is not None:
        torsion = np.asarray(solution.torsion, dtype=float).reshape(n)
    hist_forces = hist_torsion = None
    if history is not None:
        hist_forces = np.asarray(history.forces, dtype=float).reshape(-1, n, 3)
        if soft:
            ht = history.torsion
            hist_torsion = (np.zeros(hist_forces.shape[:2]) if ht is None
                            else np.asarray(ht, dtype=float).reshape(hist_forces.shape[:2]))
    if forces is None and hist_forces is not None and len(hist_forces):
        forces = hist_forces[-1]
        if hist_torsion is not None:
            torsion = hist_torsion[-1]
    return _Drawn(forces, torsion, hist_forces, hist_torsion)


def _force_glyphs(loaded: LoadedGrasp, drawn: _Drawn, solution: ForceSolution | None, history: History | None,
                  size: float, options: SceneOptions) -> tuple[tuple[ForceGlyph, ...], float | None]:
    """The force arrows (solution's forces, else the history's last) and their scale."""
    grasp = loaded.grasp
    forces, hist_forces = drawn.forces, drawn.history_forces
    if forces is None:
        return (), None
    all_f = forces if hist_forces is None else np.concatenate([forces[None], hist_forces])
    loads = [w for w in (grasp.load, None if solution is None else solution.load,
                         None if history is None else history.loads) if w is not None]
    fscale = _force_scale(all_f, loads, size, options)
    models = grasp.layout.models
    glyphs = []
    for i in range(grasp.n):
        p = forces[i]
        m = contact_margin(grasp, i, p, float(drawn.torsion[i]))
        glyphs.append(ForceGlyph(grasp.contact_names[i], np.asarray(grasp.points[i], dtype=float), p, p * fscale, m,
                                 margin_color(m), float(drawn.torsion[i]), models[i]))
    return tuple(glyphs), fscale


def _arc_glyph(grasp: Grasp, i: int, moment: float, largest: float, color: tuple[float, float, float],
               per_moment: float, size: float) -> ArcGlyph:
    """The arc of moment ``moment`` about contact i's normal, drawn at the radius of the largest |moment| it takes."""
    base = ARC_BASE_FRACTION * size
    ref = _arc_radius(largest, per_moment, base)
    return ArcGlyph(grasp.contact_names[i], np.asarray(grasp.points[i], dtype=float),
                    np.asarray(grasp.normals[i], dtype=float), float(moment), _arc_radius(moment, per_moment, base),
                    color, min(ARC_HEAD_FRACTION * size, ARC_HEAD_RADII * ref), ref, per_moment, base)


def _torsion_glyphs(grasp: Grasp, drawn: _Drawn, forces: tuple[ForceGlyph, ...], fscale: float | None,
                    size: float) -> tuple[ArcGlyph, ...]:
    """One arc per soft contact whose drawn or history torsional moment is not zero: radius
    ``ARC_BASE_FRACTION * size + |m_n| / mu_torsion * force_scale``."""
    if fscale is None or grasp.mu_torsion is None:
        return ()
    arcs = []
    for i, model in enumerate(grasp.layout.models):
        if model != SOFT:
            continue
        mu_t = float(grasp.mu_torsion[i])
        ms = np.abs(drawn.torsion[i : i + 1])
        if drawn.history_torsion is not None:
            ms = np.concatenate([ms, np.abs(drawn.history_torsion[:, i])])
        if not np.any(ms > 0):
            continue
        arcs.append(_arc_glyph(grasp, i, float(drawn.torsion[i]), float(ms.max()), forces[i].color, fscale / mu_t,
                               size))
    return tuple(arcs)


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
    F, M = force_part(grasp.layout, grasp.normals, U)  # each contact's force and torsional part of each mode
    unit = MODE_FRACTION * size
    modes = []
    for k in range(U.shape[1]):
        color = MODE_COLORS[k % len(MODE_COLORS)]
        rgb = tuple(((color >> s) & 0xFF) / 255.0 for s in (16, 8, 0))
        arrows, arcs = [], []
        for i in range(grasp.n):
            v = F[i, :, k]
            point = np.asarray(grasp.points[i], dtype=float)
            if np.linalg.norm(v) >= MODE_MIN_PART:
                arrows.append((grasp.contact_names[i], point, v * unit))
            m = float(M[i, k])
            if abs(m) >= MODE_MIN_PART:
                arcs.append(_arc_glyph(grasp, i, m, abs(m), (rgb[0], rgb[1], rgb[2]), unit, size))
        modes.append(ModeGlyph(f"u{k + 1}", color, tuple(arrows), tuple(arcs)))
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
    models = grasp.layout.models
    contacts = tuple(
        ContactGlyph(grasp.contact_names[i], np.asarray(grasp.points[i], dtype=float),
                     np.asarray(grasp.normals[i], dtype=float), float(grasp.mu[i]),
                     lay.cone_height * float(grasp.mu[i]) if models[i] != FRICTIONLESS else 0.0, models[i])
        for i in range(grasp.n)
    )
    drawn = _drawn(grasp, solution, history)
    hist_forces = drawn.history_forces
    forces, fscale = _force_glyphs(loaded, drawn, solution, history, lay.size, options)
    torsions = _torsion_glyphs(grasp, drawn, forces, fscale, lay.size)
    modes, n_modes = _mode_glyphs(loaded, analysis, lay.size) if options.uncontrollable else ((), 0)
    times = hist_loads = None
    if history is not None and hist_forces is not None:
        times = timeline(loaded, history, hist_forces, options, drawn.history_torsion)
        if times is not None and np.asarray(history.loads).size:
            hist_loads = np.asarray(history.loads, dtype=float).reshape(times.samples, 6)
    model = GraspGlyphs(lay, contacts, forces, fscale, _load_glyph(loaded, solution, hist_loads, fscale), modes,
                        n_modes, obj, hand, hist_forces, hist_loads, times, torsions=torsions,
                        history_torsion=drawn.history_torsion)
    return replace(model, legend=legend(model, loaded, solution, history, options))
