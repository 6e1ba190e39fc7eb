"""Contact models: what each contact transmits, and where its components sit in the contact forces t.

The paper writes every contact as a point contact with friction (t_i: a force, 3 components). Other contacts
transmit a different set of components, each given by the contact's *wrench basis* (the columns of G that belong
to it) and the matching rows of D (how the hand moves the contact along those components). Nothing else of the
paper's analysis changes: G, D and K keep their roles, with ``c = sum_i k_i`` rows instead of 3n (see
``docs/contact-models.md``).

============  ===  =========================================  =================================  ===================
model         k_i  components of t_i                          columns of G (moments about o)     rows of D
============  ===  =========================================  =================================  ===================
point         3    f (world x, y, z)                          ``[I; S(c_i - o)]``                ``J_v``
soft          4    f (3), then m_n: the moment about n_i      ``[I, 0; S(c_i - o), n_i]``        ``[J_v; n_i^T J_w]``
frictionless  1    f_n: the force along n_i                   ``[n_i; (c_i - o) x n_i]``         ``n_i^T J_v``
============  ===  =========================================  =================================  ===================

``J_v`` (3 x m) is the Jacobian of the contact point on its link and ``J_w`` (3 x m) the link's angular Jacobian,
both in world axes (Pinocchio's ``LOCAL_WORLD_ALIGNED``); n_i points into the object. The torsional moment m_n is
in force x length, so a soft contact's row of D is dimensionless (rad/rad) and its stiffness torsional
(force x length / rad).

:class:`Layout` is the one description of where each contact's components are; :func:`wrench_basis` (G),
:func:`force_part` (the force each component vector exerts) and :func:`jacobian_rows` (D) are the only places the
models' formulas are written.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Sequence

import numpy as np

from .linalg import skew

__all__ = ["MODELS", "POINT", "SOFT", "FRICTIONLESS", "COMPONENTS", "Layout", "layout_of", "wrench_basis",
           "force_part", "block_width", "kernel_blocks", "jacobian_rows"]

POINT = "point"
SOFT = "soft"
FRICTIONLESS = "frictionless"
MODELS: dict[str, int] = {POINT: 3, SOFT: 4, FRICTIONLESS: 1}
"""The contact models and their number of components k_i."""
COMPONENTS: dict[str, tuple[str, ...]] = {
    POINT: ("f_x", "f_y", "f_z"),
    SOFT: ("f_x", "f_y", "f_z", "m_n"),
    FRICTIONLESS: ("f_n",),
}
"""The names of each model's components, in their order in t (``f_*``: world axes; ``m_n``, ``f_n``: along n_i)."""


@dataclass(frozen=True, eq=False)
class Layout:
    """Where each contact's components sit in t (and in the rows of D and K, the columns of G).

    Attributes:
        models: The model of each contact (:data:`MODELS`), in contact order.
    """

    models: tuple[str, ...]

    @cached_property
    def sizes(self) -> np.ndarray:
        """k_i, the number of components of each contact (n,)."""
        return np.array([MODELS[m] for m in self.models], dtype=np.intp)

    @cached_property
    def offsets(self) -> np.ndarray:
        """(n + 1,): contact i's components are rows ``offsets[i]:offsets[i + 1]`` of t."""
        return np.concatenate([[0], np.cumsum(self.sizes)]).astype(np.intp)

    @property
    def n(self) -> int:
        """Number of contacts."""
        return len(self.models)

    @property
    def c(self) -> int:
        """Number of components of t, ``sum_i k_i`` (3n when every contact is a point contact)."""
        return int(self.offsets[-1])

    @cached_property
    def uniform(self) -> bool:
        """Whether every contact is a point contact (t in (n, 3) blocks, the paper's layout)."""
        return all(m == POINT for m in self.models)

    def rows(self, i: int) -> slice:
        """The rows of contact i in t."""
        return slice(int(self.offsets[i]), int(self.offsets[i + 1]))

    def rows_of(self, order: Sequence[int]) -> np.ndarray:
        """The rows of t for the contacts ``order`` (in that order): how a permutation of contacts moves rows."""
        if not len(order):
            return np.zeros(0, dtype=np.intp)
        return np.concatenate([np.arange(self.offsets[i], self.offsets[i + 1]) for i in order]).astype(np.intp)

    def components(self, i: int) -> tuple[str, ...]:
        """The names of contact i's components (:data:`COMPONENTS`)."""
        return COMPONENTS[self.models[i]]

    def count(self, model: str) -> int:
        """How many contacts have this model."""
        return sum(1 for m in self.models if m == model)

    def describe(self, names: Sequence[str]) -> list[dict]:
        """The layout as plain JSON: per contact its name, model and the rows ``[first, last + 1)`` of t with the
        components' names (what ``powergrasp analyze --json`` prints as ``layout``)."""
        return [{"contact": names[i], "model": self.models[i], "rows": [int(self.offsets[i]), int(self.offsets[i + 1])],
                 "components": list(self.components(i))} for i in range(self.n)]


_POINT_LAYOUTS: dict[int, Layout] = {}


def layout_of(models: str | Sequence[str] | None, n: int) -> Layout:
    """The :class:`Layout` of n contacts from one model for all (a string; ``None``: point) or one per contact.

    Raises ValueError on an unknown model name or a wrong count (naming the contact)."""
    if models is None or isinstance(models, str):
        name = POINT if models is None else models
        if name not in MODELS:
            raise ValueError(f"unknown contact model {name[:40]!r}: expected one of {', '.join(MODELS)}")
        if name == POINT:
            lay = _POINT_LAYOUTS.get(n)
            if lay is None:
                lay = _POINT_LAYOUTS[n] = Layout((POINT,) * n)
            return lay
        return Layout((name,) * n)
    ms = tuple(models)
    if len(ms) != n:
        raise ValueError(f"models must be one name or one per contact ({n}), got {len(ms)}")
    for i, m in enumerate(ms):
        if m not in MODELS:
            raise ValueError(f"contact {i + 1}: unknown contact model {str(m)[:40]!r}: expected one of {', '.join(MODELS)}")
    if all(m == POINT for m in ms):
        return layout_of(POINT, n)
    return Layout(ms)


def wrench_basis(layout: Layout, points: np.ndarray, normals: np.ndarray,
                 origin: np.ndarray | Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """The grasp matrix G (6 x c) of any layout: each contact's columns are the wrenches (force; moment about o)
    of its unit components (the table of :mod:`powergrasp.contact_models`)."""
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    N = np.asarray(normals, dtype=float).reshape(-1, 3)
    o = np.asarray(origin, dtype=float).reshape(3)
    G = np.zeros((6, layout.c))
    S = skew(P - o) if P.shape[0] else np.zeros((0, 3, 3))
    for i, model in enumerate(layout.models):
        a = int(layout.offsets[i])
        if model == FRICTIONLESS:
            G[:3, a] = N[i]
            G[3:, a] = S[i] @ N[i]
            continue
        G[:3, a : a + 3] = np.eye(3)
        G[3:, a : a + 3] = S[i]
        if model == SOFT:
            G[3:, a + 3] = N[i]
    return G


def force_part(layout: Layout, normals: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(F (n, 3, k), M (n, k))``: the force each contact exerts and its moment about the normal for the
    component vectors X (c, k) (a point contact's components are its force; a frictionless contact's force is
    ``n_i f_n``; a soft contact's moment is m_n, every other contact's 0)."""
    X = np.asarray(X, dtype=float)
    X2 = X.reshape(X.shape[0], -1)
    n, k = layout.n, X2.shape[1]
    if layout.uniform:
        return X2.reshape(n, 3, k), np.zeros((n, k))
    F = np.zeros((n, 3, k))
    M = np.zeros((n, k))
    N = np.asarray(normals, dtype=float).reshape(n, 3)
    for i, model in enumerate(layout.models):
        a = int(layout.offsets[i])
        if model == FRICTIONLESS:
            F[i] = N[i][:, None] * X2[a]
        else:
            F[i] = X2[a : a + 3]
            if model == SOFT:
                M[i] = X2[a + 3]
    return F, M


def jacobian_rows(layout: Layout, normals: np.ndarray, Jv: np.ndarray, Jw: np.ndarray | None = None) -> np.ndarray:
    """D (c x m) from the contact points' Jacobians ``Jv`` (3n x m) and, when some contact is soft, the links'
    angular Jacobians ``Jw`` (3n x m, world axes): the rows of the table of :mod:`powergrasp.contact_models`."""
    Jv = np.asarray(Jv, dtype=float)
    if layout.uniform:
        return Jv
    n, m = layout.n, Jv.shape[1]
    N = np.asarray(normals, dtype=float).reshape(n, 3)
    if layout.count(SOFT) and Jw is None:
        raise ValueError("a soft contact needs the angular Jacobian Jw of its link")
    D = np.zeros((layout.c, m))
    for i, model in enumerate(layout.models):
        a = int(layout.offsets[i])
        Jvi = Jv[3 * i : 3 * i + 3]
        if model == FRICTIONLESS:
            D[a] = N[i] @ Jvi
        else:
            D[a : a + 3] = Jvi
            if model == SOFT:
                D[a + 3] = N[i] @ np.asarray(Jw)[3 * i : 3 * i + 3]
    return D


def block_width(layout: Layout) -> int:
    """b, the width of the kernels' per-contact blocks: 4 when some contact is soft, else 3."""
    return 4 if layout.count(SOFT) else 3


def kernel_blocks(layout: Layout, normals: np.ndarray, X: np.ndarray, mu_torsion: np.ndarray | None = None, *,
                  rows_of_D: bool = False) -> np.ndarray:
    """The component vectors X (c, k) as the kernels' contact blocks (n, b, k) (:class:`powergrasp.kernels.Packed`):
    each contact's force (:func:`force_part`) and, when b = 4 (some contact soft), its torsional moment divided by
    its ``mu_torsion`` (n,) (the scaled moment z = m_n / mu_torsion the friction constraint reads, in force units);
    with ``rows_of_D`` (X = D) multiplied by it instead, so that the joint torques ``D^T t`` are those of the blocks.

    The one map from t to what the kernels read: E, G_K^R and D go through it in :class:`powergrasp.cost.ForceCost`.
    """
    F, M = force_part(layout, normals, X)
    if block_width(layout) == 3:
        return F
    n, _, k = F.shape
    mu = np.asarray(mu_torsion, dtype=float).reshape(n)
    soft = mu > 0
    scale = mu if rows_of_D else np.where(soft, 1.0 / np.where(soft, mu, 1.0), 0.0)
    B = np.zeros((n, 4, k))
    B[:, :3] = F
    B[:, 3] = M * scale[:, None]
    return B
