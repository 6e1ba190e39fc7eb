"""Grasp quality: classic force closure and Ferrari-Canny epsilon, and what the hand's own actuation can resist.

Classic metrics (rigid point contacts with Coulomb friction, every force in the cones available; soft and
frictionless contacts by their own primitive wrenches, :func:`edge_wrenches`):

* each friction cone is linearised by ``N`` edges (:func:`cone_edges`) with unit normal component,
  ``e_ik = n_i + mu_i (cos(2 pi k / N) t1_i + sin(2 pi k / N) t2_i)``, k = 0 .. N-1, where ``t1_i`` is the world
  axis least aligned with ``n_i`` (x before y before z on ties) projected onto the tangent plane and normalised, and
  ``t2_i = n_i x t1_i`` (:func:`tangent_basis`): the first edge leans from the normal towards that axis;
* the edge wrenches are ``w_ik = (e_ik, (c_i - o) x e_ik / L)`` with o the grasp origin (``object.origin``) and L
  the torque length (default :func:`torque_length`: the largest distance of a contact from o);
* ``force_closure``: the origin lies strictly inside the convex hull of the edge wrenches;
* ``epsilon_l1``: radius of the largest ball about the origin inside the convex hull of the union of the edge
  wrenches (Ferrari & Canny 1992, as GraspIt! and Dex-Net compute it);
* ``epsilon_linf``: the same for the Minkowski sum of the per-contact hulls ``conv{0, w_i1 .. w_iN}`` (every
  contact's normal force at most 1), computed by expanding an inner polytope with support points until its nearest
  facet supports the sum (:func:`epsilon_linf`: exact to round-off).

Hand-aware metrics, in the scaled wrench space ``(f, m / L)`` (a unit direction u is the load ``(u_f, L u_m)``):

* ``max_load_hand(u)``: the largest s such that the grasp's load w0 plus s u is resisted by forces
  ``t_hat(w) + E y`` within every constraint kind of the grasp (:func:`powergrasp.optimize.robustness`, the conic
  program of ``optimize --max-load``);
* ``max_load_full(u)``: the same with E replaced by a basis of ALL internal forces (N(G)) and no torque limits;
* ``epsilon_hand`` / ``epsilon_full``: their smallest values over the directions, ``actuation_ratio`` their ratio.

Default directions (:func:`default_directions`): the 12 +- axis directions of force and moment, then ``K`` points
of the unscrambled 6-D Halton sequence (bases 2, 3, 5, 7, 11, 13; its first point, 0, skipped) mapped to
normal deviates by the inverse normal CDF and normalised: quasi-uniform on the unit sphere of ``(f, m / L)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .analysis import Analysis, analyze
from .contact_models import FRICTIONLESS, POINT
from .errors import InputError
from .geometry import tangent_basis
from .grasp import Grasp
from .linalg import rank_split

__all__ = [
    "CONE_EDGES", "QUASI_UNIFORM", "EPS_TOL", "Classic", "Worst", "Quality", "PolarPlane", "ForceSet",
    "tangent_basis", "cone_edges", "torque_length", "edge_wrenches", "epsilon_l1", "epsilon_linf", "classic",
    "axis_directions", "quasi_uniform_directions", "default_directions", "max_loads", "full_analysis", "quality",
    "polar_loads", "force_set", "PLANES",
]

CONE_EDGES = 8
"""Default number of edges of a linearised friction cone (``--cone-edges``)."""
QUASI_UNIFORM = 52
"""Default number of quasi-uniform load directions on the 6-D sphere (``--directions``; 64 with the 12 axes)."""
EPS_TOL = 1e-9
"""The origin is strictly inside a wrench hull when its distance to every facet exceeds EPS_TOL x the largest
edge wrench's norm; the expanding polytope of :func:`epsilon_linf` stops at this relative gap too."""
NEAR = 48
""":func:`epsilon_linf` adds the support points along the normals of this many nearest facets per round."""
AXES = ("fx", "fy", "fz", "mx", "my", "mz")
PLANES = (("fx", "fy"), ("fy", "fz"), ("fz", "fx"), ("mx", "my"), ("my", "mz"), ("mz", "mx"))
"""The planes of the polar plots (:func:`polar_loads`): three force planes and three moment planes."""


# ----------------------------------------------------------------------------------------------- classic metrics


def cone_edges(normals, mu, count: int = CONE_EDGES) -> np.ndarray:
    """Edges ``n_i + mu_i (cos(2 pi k/N) t1_i + sin(2 pi k/N) t2_i)`` (n, N, 3), unit normal component."""
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 3:
        raise InputError(f"must be an integer >= 3, got {count!r}", field="--cone-edges")
    N = np.asarray(normals, dtype=float).reshape(-1, 3)
    N = N / np.linalg.norm(N, axis=1)[:, None]
    t1, t2 = tangent_basis(N)
    th = 2.0 * np.pi * np.arange(int(count)) / int(count)
    T = np.cos(th)[None, :, None] * t1[:, None, :] + np.sin(th)[None, :, None] * t2[:, None, :]
    return N[:, None, :] + np.asarray(mu, dtype=float).reshape(-1)[:, None, None] * T


def torque_length(grasp: Grasp) -> float:
    """Default torque length L: the largest distance of a contact point from the grasp origin (1 without one)."""
    if grasp.n == 0:
        return 1.0
    r = float(np.linalg.norm(grasp.points - grasp.origin, axis=1).max())
    return r if r > 0 else 1.0


def edge_wrenches(grasp: Grasp, count: int = CONE_EDGES, length: float | None = None) -> np.ndarray:
    """The edge wrenches ``(e_ik, ((c_i - o) x e_ik + m_ik n_i) / L)``, shape (n, N', 6): N' = N for point contacts.

    With other contact models every contact has the same number N' = 3N + 2 of primitive wrenches (unit normal
    force; a contact with fewer repeats its own, which leaves every hull unchanged): a point contact's N cone edges;
    a frictionless contact's normal force alone; a soft contact's points of its elliptic limit surface
    ``|(f_t, m_n / mu_torsion)| = mu`` (:mod:`powergrasp.contact_models`): the N edges (no moment), two rings of N
    at 45 degrees (``f_t`` scaled by cos 45, ``m_n = +-mu mu_torsion sin 45``) and the two pure twists
    ``m_n = +-mu mu_torsion``. Points on the surface: the hull is inside the true set, as the point cone's is."""
    L = torque_length(grasp) if length is None else float(length)
    F = cone_edges(grasp.normals, grasp.mu, count)
    r = (grasp.points - grasp.origin)[:, None, :]
    if not grasp.models:
        return np.concatenate([F, np.cross(np.broadcast_to(r, F.shape), F) / L], axis=2)
    N = np.asarray(grasp.normals, dtype=float)
    N = N / np.linalg.norm(N, axis=1)[:, None]
    T = F - N[:, None, :]  # mu_i times the unit tangential directions of the edges
    c45 = np.sqrt(0.5)
    ring = N[:, None, :] + c45 * T
    Fs = np.concatenate([F, ring, ring, np.repeat(N[:, None, :], 2, axis=1)], axis=1)  # (n, 3N + 2, 3)
    tw = np.asarray(grasp.mu, dtype=float) * (0.0 if grasp.mu_torsion is None else np.asarray(grasp.mu_torsion))
    on_ring = c45 * np.outer(tw, np.ones(int(count)))
    Ms = np.concatenate([0.0 * on_ring, on_ring, -on_ring, np.stack([tw, -tw], axis=1)], axis=1)  # (n, 3N + 2)
    for i, model in enumerate(grasp.models):
        if model == POINT:  # its N edges, repeated (the hull is theirs)
            Fs[i], Ms[i] = np.resize(F[i], Fs[i].shape), 0.0
        elif model == FRICTIONLESS:  # the normal force alone
            Fs[i], Ms[i] = N[i], 0.0
    moments = np.cross(np.broadcast_to(r, Fs.shape), Fs) + Ms[:, :, None] * N[:, None, :]
    return np.concatenate([Fs, moments / L], axis=2)


@dataclass(frozen=True)
class _Hull:
    """Facets ``a.x <= b`` (unit a) of a convex hull; ``b`` is the facet's distance from the origin (signed)."""

    a: np.ndarray
    b: np.ndarray
    vertices: np.ndarray


def _hull(points: np.ndarray) -> _Hull:
    from scipy.spatial import ConvexHull

    h = ConvexHull(points)
    return _Hull(h.equations[:, :-1], -h.equations[:, -1], h.points[h.vertices])


def _qhull_error() -> type[Exception]:
    from scipy.spatial import QhullError

    return QhullError


@dataclass(frozen=True)
class _Eps:
    value: float
    direction: np.ndarray  # the weakest LOAD direction (minus the nearest facet's normal), unit, scaled space
    note: str = ""


def _rank_note(W: np.ndarray) -> tuple[int, str]:
    """The rank of the edge wrenches (rows of W) and a note when it is below 6."""
    r = rank_split(W, EPS_TOL)[3].rank if W.size else 0
    if r < 6:
        return r, (f"the contact wrenches span only {r} of the 6 wrench dimensions: some loads cannot be resisted "
                   "by any contact forces (no force closure, epsilon = 0)")
    return r, ""


_OUTSIDE = ("the origin is not strictly inside the grasp wrench space: some loads cannot be resisted by any contact "
            "forces (no force closure, epsilon = 0)")


def epsilon_l1(W) -> _Eps:
    """Ferrari-Canny epsilon of the union: the largest ball about 0 in ``conv(rows of W)`` (W: (k, 6))."""
    W = np.asarray(W, dtype=float).reshape(-1, 6)
    rank, note = _rank_note(W)
    if note:
        return _Eps(0.0, np.full(6, np.nan), note)
    scale = float(np.linalg.norm(W, axis=1).max())
    try:
        H = _hull(np.unique(W, axis=0))
    except _qhull_error() as exc:  # precision trouble in a nearly flat hull: a note, never a traceback
        return _Eps(float("nan"), np.full(6, np.nan), f"qhull could not build the wrench hull ({_first_line(exc)})")
    k = int(np.argmin(H.b))
    if H.b[k] <= EPS_TOL * scale:
        return _Eps(0.0, -H.a[k], _OUTSIDE)
    return _Eps(float(H.b[k]), -H.a[k])


def _first_line(exc: BaseException) -> str:
    lines = [s.strip() for s in str(exc).splitlines() if s.strip()]
    return lines[0][:160] if lines else type(exc).__name__


def _support(W3: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Support values and points of the Minkowski sum of ``conv{0, W3[i]}`` along the rows of V (k, 6)."""
    vals = np.einsum("ike,me->mik", W3, V)  # (m, n, N)
    kbest = np.argmax(vals, axis=2)
    best = np.take_along_axis(vals, kbest[:, :, None], axis=2)[:, :, 0]
    use = best > 0
    pts = np.einsum("mi,mie->me", use, W3[np.arange(W3.shape[0])[None, :], kbest])
    return np.where(use, best, 0.0).sum(axis=1), pts


def epsilon_linf(W3, max_rounds: int = 400) -> _Eps:
    """epsilon of the Minkowski sum of the per-contact hulls ``conv{0, w_i1 .. w_iN}`` (W3: (n, N, 6)).

    An inner polytope Q (the union's edge wrenches and support points of the sum) grows by the support points of
    the sum along the normals of its :data:`NEAR` nearest facets until the nearest facet supports the sum: then
    the distance of that facet is the sum's epsilon (Q inside the sum gives ``eps >= dist``, the supporting
    hyperplane at the same distance gives ``eps <= dist``).
    """
    W3 = np.asarray(W3, dtype=float)
    flat = W3.reshape(-1, 6)
    rank, note = _rank_note(flat)
    if note:
        return _Eps(0.0, np.full(6, np.nan), note)
    scale = float(np.linalg.norm(flat, axis=1).max())
    tol = EPS_TOL * scale
    seeds = np.vstack([axis_directions(), quasi_uniform_directions(64)])
    pts = np.vstack([flat, _support(W3, seeds)[1]])
    ub, best = np.inf, np.full(6, np.nan)  # the smallest support value found, and its normal
    try:
        for _ in range(max_rounds):
            H = _hull(np.unique(pts, axis=0))
            order = np.argsort(H.b)
            lb = float(H.b[order[0]])
            if lb <= tol:
                return _Eps(0.0, -H.a[order[0]], _OUTSIDE)
            # the facets nearest the origin: at least NEAR, and every one tied with the nearest (symmetric grasps)
            near = order[:max(NEAR, int(np.searchsorted(H.b[order], lb * (1 + 1e-6) + tol)))]
            hv, sp = _support(W3, H.a[near])
            k = int(np.argmin(hv))
            if hv[k] < ub:
                ub, best = float(hv[k]), H.a[near[k]]
            if ub - lb <= tol:  # lb <= eps (Q inside the sum) and eps <= ub (a supporting hyperplane at ub)
                return _Eps(lb, -best)
            gap = hv - H.b[near]
            pts = np.vstack([H.vertices, sp[gap > tol]])  # points inside Q never matter again
    except _qhull_error() as exc:
        return _Eps(float("nan"), np.full(6, np.nan), f"qhull could not build the wrench hull ({_first_line(exc)})")
    return _Eps(float("nan"), np.full(6, np.nan), f"the Minkowski-sum hull did not settle in {max_rounds} rounds")


@dataclass(frozen=True)
class Classic:
    """The classic metrics of a grasp (:func:`classic`).

    Attributes:
        force_closure: The origin lies strictly inside the grasp wrench space.
        epsilon_l1: Ferrari-Canny epsilon of the union of the edge wrenches [dimensionless: per unit normal force].
        epsilon_linf: epsilon of the Minkowski sum of the per-contact hulls.
        worst_l1, worst_linf: The weakest load direction of each (unit, in ``(f, m / L)``; nan without closure).
        cone_edges: Edges per cone. torque_length: L [length]. rank: Rank of the edge wrenches.
        notes: Why epsilon is 0 (or nan), in words.
    """

    force_closure: bool
    epsilon_l1: float
    epsilon_linf: float
    worst_l1: np.ndarray
    worst_linf: np.ndarray
    cone_edges: int
    torque_length: float
    rank: int
    notes: tuple[str, ...] = ()


def _check_length(length: float | None) -> float | None:
    if length is None:
        return None
    L = float(length)
    if not (np.isfinite(L) and L > 0):
        raise InputError(f"must be a finite number > 0, got {length!r}", field="--torque-length")
    return L


def classic(grasp: Grasp, *, cone_edges: int = CONE_EDGES, torque_length: float | None = None) -> Classic:
    """Force closure, epsilon_l1 and epsilon_linf of a grasp (module doc)."""
    L = _check_length(torque_length)
    L = _default_length(grasp) if L is None else L
    W3 = edge_wrenches(grasp, cone_edges, L)
    e1 = epsilon_l1(W3.reshape(-1, 6))
    einf = epsilon_linf(W3) if e1.value > 0 else _Eps(e1.value, np.full(6, np.nan), e1.note)
    rank = _rank_note(W3.reshape(-1, 6))[0]
    notes = tuple(dict.fromkeys(x for x in (e1.note, einf.note) if x))
    return Classic(bool(e1.value > 0 and einf.value > 0), e1.value, einf.value, e1.direction, einf.direction,
                   int(cone_edges), L, rank, notes)


def _default_length(grasp: Grasp) -> float:
    """:func:`torque_length`, for the functions whose ``torque_length`` argument hides it."""
    return torque_length(grasp)


# ----------------------------------------------------------------------------------------------- load directions


def axis_directions() -> np.ndarray:
    """The 12 +- axis directions of (f, m / L): +fx, -fx, +fy, ..., -mz (12, 6)."""
    return np.vstack([s * np.eye(6)[k] for k in range(6) for s in (1.0, -1.0)]) + 0.0  # no -0.0


def _halton(count: int, bases: tuple[int, ...] = (2, 3, 5, 7, 11, 13)) -> np.ndarray:
    """Points 1 .. count of the unscrambled Halton sequence (count, len(bases)): radical inverses of 1 .. count."""
    out = np.zeros((count, len(bases)))
    for j, b in enumerate(bases):
        i = np.arange(1, count + 1)
        f = 1.0 / b
        while np.any(i > 0):
            out[:, j] += f * (i % b)
            i //= b
            f /= b
    return out


def quasi_uniform_directions(count: int) -> np.ndarray:
    """``count`` quasi-uniform unit 6-vectors: the 6-D Halton points 1 .. count (unscrambled, bases 2 .. 13), mapped
    through the inverse normal CDF and normalised (module doc)."""
    from scipy.special import ndtri

    if count <= 0:
        return np.zeros((0, 6))
    Z = ndtri(_halton(int(count)))
    return Z / np.linalg.norm(Z, axis=1)[:, None]


def default_directions(count: int = QUASI_UNIFORM) -> np.ndarray:
    """The 12 axis directions then ``count`` quasi-uniform ones (12 + count, 6)."""
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 0:
        raise InputError(f"must be an integer >= 0, got {count!r}", field="--directions")
    return np.vstack([axis_directions(), quasi_uniform_directions(int(count))])


# ----------------------------------------------------------------------------------------------- max loads


def full_analysis(analysis: Analysis) -> Analysis:
    """The analysis of the same grasp with every internal force controllable: E = a basis of N(G) (h = g)."""
    return replace(analysis, E=analysis.A, h=analysis.g, E_check=analysis.A,
                   uncontrollable=np.zeros((analysis.A.shape[0], 0)))


def _without_torque_limits(grasp: Grasp) -> Grasp:
    """The grasp without joint torque limits (for max_load_full)."""
    return grasp if grasp.tau_max is None else grasp.with_torque_limits(None)


def _torque_limits(grasp: Grasp) -> dict[str, float]:
    """joint -> limit of the grasp's torque limits (empty without them)."""
    return {j: float(x) for j, x in zip(grasp.joint_names, grasp.torque_limits) if np.isfinite(x)}


@dataclass(frozen=True)
class _Loads:
    values: np.ndarray
    limiting: tuple[tuple[str, ...], ...]
    notes: tuple[str, ...]


def _wrench(U: np.ndarray, L: float) -> np.ndarray:
    D = np.array(U, dtype=float).reshape(-1, 6)
    D[:, 3:] *= L
    return D


def max_loads(grasp: Grasp, directions, analysis: Analysis | None = None, *, length: float | None = None,
              base=None, full: bool = False) -> tuple[np.ndarray, tuple[tuple[str, ...], ...], tuple[str, ...]]:
    """``(s (k,), limiting, notes)``: the largest s with ``base + s (u_f, L u_m)`` resistible, per direction u.

    ``full=False``: by this hand (forces ``t_hat + E y``, every constraint kind: :func:`powergrasp.optimize.robustness`);
    ``full=True``: with every internal force available (:func:`full_analysis`, no torque limits). s is 0 where the
    direction is not resistible at all (not in R(G)), ``inf`` where it is unbounded. ``limiting[k]``: the
    ``contact.constraint`` names that bound s_k.
    """
    a = analysis if analysis is not None else analyze(grasp)
    L = _default_length(grasp) if length is None else float(length)
    g = grasp
    if full:
        g = _without_torque_limits(grasp)
        a = full_analysis(a if g is grasp else analyze(g, a.tol))
    w0 = np.zeros(6) if base is None else np.asarray(base, dtype=float).reshape(6)
    out = _loads(g, a, _wrench(np.asarray(directions, dtype=float), L), w0)
    return out.values, out.limiting, out.notes


def _loads(grasp: Grasp, analysis: Analysis, D: np.ndarray, w0: np.ndarray) -> _Loads:
    from .optimize import robustness_many  # lazily, as this module's other uses of optimize

    vals = np.empty(len(D))
    lim: list[tuple[str, ...]] = []
    notes: list[str] = []
    for k, r in enumerate(robustness_many(grasp, D, analysis, base=w0)):  # one strictly feasible start for all
        s = float(r.s_max)
        names: tuple[str, ...] = tuple(f"{c}.{kind}" for c, kind in r.limiting)
        if np.isnan(s):
            if "DualInfeasible" in r.message:
                s, names = float("inf"), ()
            else:
                notes.append(f"direction {k}: {r.message}")
        elif s == 0.0 and not r.limiting:
            names = ("equilibrium (not in R(G))",)
        vals[k] = max(s, 0.0) if np.isfinite(s) else s
        lim.append(names)
    return _Loads(vals, tuple(lim), tuple(notes))


# ----------------------------------------------------------------------------------------------- the result


@dataclass(frozen=True)
class Worst:
    """The weakest load direction of a set of max loads.

    Attributes:
        direction: Unit direction u (6,) in ``(f, m / L)``.
        value: The max load along it [force].
        limiting: ``contact.constraint`` names that bound it.
    """

    direction: np.ndarray
    value: float
    limiting: tuple[str, ...]

    def to_dict(self) -> dict[str, Any]:
        return {"direction": self.direction, "value": self.value, "limiting": list(self.limiting)}


@dataclass(frozen=True)
class Quality:
    """Result of :func:`quality` (the fields of ``powergrasp quality --json``).

    Attributes:
        force_closure, epsilon_l1, epsilon_linf, cone_edges, torque_length: The classic metrics (:class:`Classic`).
        directions: Unit load directions u (k, 6) in ``(f, m / L)``.
        max_load_hand: Largest s with ``w0 + s (u_f, L u_m)`` resistible by this hand, per direction (k,) [force];
            0 where not resistible, inf where unbounded.
        max_load_full: The same with every internal force available and no torque limits (k,).
        epsilon_hand, epsilon_full: Their smallest values; actuation_ratio: epsilon_hand / epsilon_full (nan when
            epsilon_full is 0 or unbounded).
        worst_hand, worst_full: The weakest directions (:class:`Worst`).
        torque_limits: joint -> limit, when the grasp has torque limits.
        load: w0 (6,), the grasp's own load (zero if none).
        limiting_hand, limiting_full: Per direction, the constraints that bound it.
        worst_l1, worst_linf: The weakest load directions of the classic epsilons.
        rank: Rank of the edge wrenches; notes: What is degenerate or could not be computed.
    """

    force_closure: bool
    epsilon_l1: float
    epsilon_linf: float
    cone_edges: int
    torque_length: float
    directions: np.ndarray
    max_load_hand: np.ndarray
    max_load_full: np.ndarray
    epsilon_hand: float
    epsilon_full: float
    actuation_ratio: float
    worst_hand: Worst
    worst_full: Worst
    torque_limits: dict[str, float] = field(default_factory=dict)
    load: np.ndarray = field(default_factory=lambda: np.zeros(6))
    limiting_hand: tuple[tuple[str, ...], ...] = ()
    limiting_full: tuple[tuple[str, ...], ...] = ()
    worst_l1: np.ndarray = field(default_factory=lambda: np.full(6, np.nan))
    worst_linf: np.ndarray = field(default_factory=lambda: np.full(6, np.nan))
    rank: int = 6
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (numpy arrays and non-finite numbers are left to the writer: inf/nan -> null)."""
        return {
            "force_closure": self.force_closure,
            "epsilon_l1": self.epsilon_l1,
            "epsilon_linf": self.epsilon_linf,
            "cone_edges": self.cone_edges,
            "torque_length": self.torque_length,
            "directions": self.directions,
            "max_load_hand": self.max_load_hand,
            "max_load_full": self.max_load_full,
            "epsilon_hand": self.epsilon_hand,
            "epsilon_full": self.epsilon_full,
            "actuation_ratio": self.actuation_ratio,
            "worst_hand": self.worst_hand.to_dict(),
            "worst_full": self.worst_full.to_dict(),
            "torque_limits": dict(self.torque_limits),
            "load": self.load,
            "limiting_hand": [list(x) for x in self.limiting_hand],
            "limiting_full": [list(x) for x in self.limiting_full],
            "worst_l1": self.worst_l1,
            "worst_linf": self.worst_linf,
            "rank": self.rank,
            "notes": list(self.notes),
        }


def _worst(U: np.ndarray, s: np.ndarray, lim: tuple[tuple[str, ...], ...]) -> Worst:
    if len(s) == 0 or np.all(np.isnan(s)):
        return Worst(np.full(6, np.nan), float("nan"), ())
    k = int(np.nanargmin(s))
    return Worst(U[k].copy(), float(s[k]), lim[k])


def _unit_directions(directions) -> np.ndarray:
    if directions is None:
        return default_directions()
    if isinstance(directions, (int, np.integer)) and not isinstance(directions, bool):
        return default_directions(int(directions))
    U = np.asarray(directions, dtype=float)
    if U.ndim != 2 or U.shape[1] != 6 or not np.all(np.isfinite(U)):
        raise InputError("must be finite 6-vectors (k, 6)", field="directions")
    n = np.linalg.norm(U, axis=1)
    if np.any(n == 0):
        raise InputError("a direction is zero", field="directions")
    return U / n[:, None]


def check_base(grasp: Grasp, analysis: Analysis, w0: np.ndarray) -> None:
    """InfeasibleError (naming the conflicting constraints) unless this hand resists the grasp's own load w0."""
    from .cost import cost_for
    from .optimize import feasible_start

    feasible_start(cost_for(grasp, analysis), w0, phase1="clarabel")


def quality(grasp: Grasp, analysis: Analysis | None = None, *, cone_edges: int = CONE_EDGES,
            torque_length: float | None = None, directions=None) -> Quality:
    """Classic and hand-aware quality of a grasp (module doc).

    Args:
        grasp: The grasp; its load (if any) is w0, always present.
        analysis: Its analysis (computed when ``None``).
        cone_edges: Edges per linearised friction cone (>= 3).
        torque_length: L of the scaled wrench (f, m / L) [length]; default :func:`torque_length`.
        directions: Unit load directions (k, 6) in (f, m / L), or the number K of quasi-uniform ones added to the
            12 axis directions (default :data:`QUASI_UNIFORM`).

    Raises:
        InfeasibleError: The hand cannot resist the grasp's own load w0 (no strictly feasible forces).
    """
    a = analysis if analysis is not None else analyze(grasp)
    c = classic(grasp, cone_edges=cone_edges, torque_length=torque_length)
    U = _unit_directions(directions)
    w0 = np.zeros(6) if grasp.load is None else np.asarray(grasp.load, dtype=float)
    check_base(grasp, a, w0)
    sh, lh, nh = max_loads(grasp, U, a, length=c.torque_length, base=w0)
    sf, lf, nf = max_loads(grasp, U, a, length=c.torque_length, base=w0, full=True)
    wh, wf = _worst(U, sh, lh), _worst(U, sf, lf)
    ratio = wh.value / wf.value if (wf.value > 0 and np.isfinite(wf.value)) else float("nan")
    notes = list(c.notes) + [f"hand: {x}" for x in nh] + [f"full: {x}" for x in nf]
    if not ratio == ratio:
        notes.append("actuation_ratio undefined: epsilon_full is 0 (a direction no contact force can resist) "
                     "or unbounded")
    return Quality(
        force_closure=c.force_closure, epsilon_l1=c.epsilon_l1, epsilon_linf=c.epsilon_linf, cone_edges=c.cone_edges,
        torque_length=c.torque_length, directions=U, max_load_hand=sh, max_load_full=sf, epsilon_hand=wh.value,
        epsilon_full=wf.value, actuation_ratio=float(ratio), worst_hand=wh, worst_full=wf,
        torque_limits=_torque_limits(grasp), load=w0, limiting_hand=lh, limiting_full=lf, worst_l1=c.worst_l1,
        worst_linf=c.worst_linf, rank=c.rank, notes=tuple(notes),
    )


# ----------------------------------------------------------------------------------------------- pictures' data


@dataclass(frozen=True)
class PolarPlane:
    """Max loads along the directions ``cos(theta) e_a + sin(theta) e_b`` of one plane (:data:`PLANES`)."""

    axes: tuple[str, str]
    theta: np.ndarray
    hand: np.ndarray
    full: np.ndarray
    limiting_hand: tuple[tuple[str, ...], ...]
    limiting_full: tuple[tuple[str, ...], ...]


def polar_loads(grasp: Grasp, result: Quality, analysis: Analysis | None = None,
                samples: int = 24) -> list[PolarPlane]:
    """The data of the polar plots: max_load_hand and max_load_full in each plane of :data:`PLANES`."""
    a = analysis if analysis is not None else analyze(grasp)
    th = 2.0 * np.pi * np.arange(samples) / samples
    planes = []
    for pa, pb in PLANES:
        U = np.zeros((samples, 6))
        U[:, AXES.index(pa)] = np.cos(th)
        U[:, AXES.index(pb)] = np.sin(th)
        sh, lh, _ = max_loads(grasp, U, a, length=result.torque_length, base=result.load)
        sf, lf, _ = max_loads(grasp, U, a, length=result.torque_length, base=result.load, full=True)
        planes.append(PolarPlane((pa, pb), th, sh, sf, lh, lf))
    return planes


@dataclass(frozen=True)
class ForceSet:
    """The resistible pure forces (at the grasp origin, on top of w0) as radial surfaces over a unit sphere mesh.

    Attributes:
        directions: Unit force directions (k, 3) (the sphere mesh's vertices). faces: Triangles (f, 3).
        hand, full: The largest force along each direction by the hand and by every internal force (k,) [force].
    """

    directions: np.ndarray
    faces: np.ndarray
    hand: np.ndarray
    full: np.ndarray


def _icosphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (unit) and faces of a subdivided icosahedron."""
    p = (1 + 5 ** 0.5) / 2
    V = [(-1, p, 0), (1, p, 0), (-1, -p, 0), (1, -p, 0), (0, -1, p), (0, 1, p), (0, -1, -p), (0, 1, -p),
         (p, 0, -1), (p, 0, 1), (-p, 0, -1), (-p, 0, 1)]
    F = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6),
         (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10),
         (8, 6, 7), (9, 8, 1)]
    verts = [np.array(v, dtype=float) / np.linalg.norm(v) for v in V]
    faces = list(F)
    for _ in range(subdivisions):
        mid: dict[tuple[int, int], int] = {}
        new = []
        for tri in faces:
            ids = []
            for i, j in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
                key = (min(i, j), max(i, j))
                if key not in mid:
                    m = verts[i] + verts[j]
                    verts.append(m / np.linalg.norm(m))
                    mid[key] = len(verts) - 1
                ids.append(mid[key])
            a, b, c = ids
            new += [(tri[0], a, c), (tri[1], b, a), (tri[2], c, b), (a, b, c)]
        faces = new
    return np.array(verts), np.array(faces, dtype=np.int64)


def force_set(grasp: Grasp, analysis: Analysis | None = None, subdivisions: int = 2) -> ForceSet:
    """The hand's and the full resistible force sets (pure forces at the origin on top of the grasp's load w0), for
    ``view --quality`` (the torque length does not matter: the moment part is zero). InfeasibleError when the hand
    cannot resist w0 itself."""
    a = analysis if analysis is not None else analyze(grasp)
    w0 = np.zeros(6) if grasp.load is None else np.asarray(grasp.load, dtype=float)
    check_base(grasp, a, w0)
    V, F = _icosphere(subdivisions)
    U = np.hstack([V, np.zeros_like(V)])
    sh = max_loads(grasp, U, a, length=1.0, base=w0)[0]
    sf = max_loads(grasp, U, a, length=1.0, base=w0, full=True)[0]
    return ForceSet(V, F, sh, sf)
