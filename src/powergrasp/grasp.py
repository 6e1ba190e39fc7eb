"""The grasp as plain arrays: contact points, normals, hand Jacobian D, stiffness K.

A :class:`Grasp` knows nothing of URDF or Pinocchio, so the paper's printed
matrices and random test grasps go straight into the analysis and the
optimiser. Units are whatever the user chose, used consistently (the bundled
fig. 1 model is in metres and newtons, fig. 6 in centimetres and newtons).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Sequence

import numpy as np

from .contact_models import SOFT, Layout, layout_of, wrench_basis
from .linalg import skew, stiffness_blocks

__all__ = ["Grasp", "grasp_matrix", "wrench_from_force"]


def grasp_matrix(points: np.ndarray, origin: np.ndarray | Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Grasp matrix G (6 x 3n): ``G = [I ... I; S(c_1 - o) ... S(c_n - o)]``.

    ``G t`` is the wrench (force; moment about ``o``) of the contact forces ``t``.
    """
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    o = np.asarray(origin, dtype=float).reshape(3)
    n = P.shape[0]
    G = np.zeros((6, 3 * n))
    for k in range(3):  # the identity blocks (np.tile of eye(3) costs tens of microseconds)
        G[k, k::3] = 1.0
    G[3:] = skew(P - o).transpose(1, 0, 2).reshape(3, 3 * n)
    return G


def wrench_from_force(force: Sequence[float], at: Sequence[float], origin: Sequence[float] = (0, 0, 0)) -> np.ndarray:
    """Wrench (f, m) of a force ``force`` applied at ``at``, moments about ``origin``."""
    f = np.asarray(force, dtype=float).reshape(3)
    r = np.asarray(at, dtype=float).reshape(3) - np.asarray(origin, dtype=float).reshape(3)
    return np.concatenate([f, np.cross(r, f)])


def _frozen(a, shape=None) -> np.ndarray:
    a = np.array(a, dtype=float)
    if shape is not None:
        a = a.reshape(shape)
    a.setflags(write=False)
    return a


def _per_contact(value, n: int, name: str) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have one value per contact ({n}), got shape {a.shape}")
    return a


def _points_normals(points, normals) -> tuple[np.ndarray, np.ndarray]:
    """The contact points c_i (n, 3) and the unit normals n_i (n, 3) (normalised; a zero normal is refused)."""
    P = np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3:
        raise ValueError(f"points must have shape (n, 3), got {P.shape}")
    n = P.shape[0]
    N = np.asarray(normals, dtype=float)
    if N.shape != (n, 3):
        raise ValueError(f"normals must have shape ({n}, 3), got {N.shape}")
    norms = np.linalg.norm(N, axis=1)
    if np.any(norms < 1e-12):
        raise ValueError("a normal is (nearly) zero")
    return P, N / norms[:, None]


def _torque_limits(tau_max, m: int) -> np.ndarray | None:
    """The torque limits (m,) (a scalar: the same for every column of D): each > 0, ``inf`` = unlimited; ``None``
    when no joint is limited."""
    if tau_max is None:
        return None
    a = np.asarray(tau_max, dtype=float)
    if a.ndim == 0:
        a = np.full(m, float(a))
    if a.shape != (m,):
        raise ValueError(f"tau_max must be a scalar or have one value per column of D ({m}), got shape {a.shape}")
    if np.any(np.isnan(a)) or np.any(a <= 0):
        raise ValueError("tau_max must be > 0 (inf: no limit) for every column of D")
    return _frozen(a) if np.any(np.isfinite(a)) else None


def _rows_name(layout: Layout) -> str:
    """How the messages name the number of rows c of D and K: ``3n = 6`` for point contacts, else ``c = 7``."""
    return f"3n = {layout.c}" if layout.uniform else f"c = {layout.c} (the contacts' components)"


def _jacobian(D, layout: Layout) -> np.ndarray:
    """The hand Jacobian D (c, m) (c = 3n for point contacts; a (c,) vector is one column)."""
    D = np.asarray(D, dtype=float)
    c = layout.c
    if D.ndim == 1 and D.size == c:
        D = D.reshape(c, 1)
    if D.ndim != 2 or D.shape[0] != c:
        raise ValueError(f"D must have {_rows_name(layout)} rows, got shape {D.shape}")
    return D


def _stiffness(K, layout: Layout) -> np.ndarray:
    """The contact stiffness K (c, c), symmetric positive definite, from ``None`` (identity), a scalar, a (c,)
    diagonal or a matrix."""
    c = layout.c
    if K is None:
        K = np.eye(c)
    K = np.asarray(K, dtype=float)
    if K.ndim == 0:
        K = float(K) * np.eye(c)
    elif K.ndim == 1:
        K = np.diag(K)
    if K.shape != (c, c):
        raise ValueError(f"K must have shape ({c}, {c}), got {K.shape}")
    # a block-diagonal K (every file's) is symmetric and positive definite iff its 3 x 3 blocks are: O(n), not O(n^3)
    blocks = stiffness_blocks(K) if c and layout.uniform else None
    S, ST = (K, K.T) if blocks is None else (blocks, blocks.transpose(0, 2, 1))
    if not np.allclose(S, ST, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(S).max() if S.size else 0.0)):
        raise ValueError("K must be symmetric")
    if c and np.linalg.eigvalsh(0.5 * (S + ST)).min() <= 0:
        raise ValueError("K must be positive definite")
    return K


def _torsion(mu_torsion, layout: Layout) -> np.ndarray | None:
    """The torsional friction coefficients (n,) [length] when some contact is soft (each soft contact's > 0 and
    finite; the other contacts' are 0), else None."""
    n_soft = layout.count(SOFT)
    if not n_soft:
        return None
    if mu_torsion is None:
        raise ValueError("soft contacts need mu_torsion (a length > 0: the torsional friction coefficient)")
    a = _per_contact(mu_torsion, layout.n, "mu_torsion")
    soft = np.array([m == SOFT for m in layout.models])
    bad = soft & ~(np.isfinite(a) & (a > 0))
    if np.any(bad):
        raise ValueError(f"mu_torsion of soft contact {int(np.flatnonzero(bad)[0]) + 1} must be a finite length > 0")
    return _frozen(np.where(soft, a, 0.0))


@dataclass(frozen=True, eq=False)
class Grasp:
    """A grasp: n contacts (point contacts with friction unless ``models`` says otherwise) on a hand with m
    actuated joints.

    Attributes:
        points: Contact points c_i, world frame, shape (n, 3) [length].
        normals: Unit normals n_i pointing into the object, shape (n, 3).
        D: Hand Jacobian, shape (c, m) (c = 3n for point contacts; the rows of each model:
            :mod:`powergrasp.contact_models`): ``delta c = D delta q``, ``tau = D^T t``
            [length/rad for revolute columns, 1 for prismatic].
        K: Contact stiffness, shape (c, c), symmetric positive definite
            [force/length].
        mu: Friction coefficients, shape (n,).
        f_min: Minimum normal force per contact, shape (n,) [force].
        f_max: Maximum force magnitude per contact, shape (n,) [force].
        origin: Reference point o of moments, shape (3,) [length].
        load: External wrench w on the object (force; moment about ``origin``),
            shape (6,), or ``None`` [force, force*length].
        contact_names: One name per contact.
        links: Link carrying each contact (informative only here).
        joint_names: Names of the columns of D.
        tau_max: Torque limit per column of D, ``|tau_k| <= tau_max,k`` with ``tau = D^T t``, shape (m,)
            (``inf``: that joint has no limit), or ``None``: no joint is limited
            [force*length for revolute columns, force for prismatic].
        models: The contact model of each contact (:data:`powergrasp.contact_models.MODELS`); ``()``: all point.
        mu_torsion: Torsional friction coefficient of each contact, shape (n,) [length] (0 for contacts that are not
            soft), or ``None`` when no contact is soft.
    """

    points: np.ndarray
    normals: np.ndarray
    D: np.ndarray
    K: np.ndarray
    mu: np.ndarray
    f_min: np.ndarray
    f_max: np.ndarray
    origin: np.ndarray
    load: np.ndarray | None = None
    contact_names: tuple[str, ...] = ()
    links: tuple[str, ...] = ()
    joint_names: tuple[str, ...] = ()
    meta: dict = field(default_factory=dict, repr=False)
    tau_max: np.ndarray | None = None
    models: tuple[str, ...] = ()
    mu_torsion: np.ndarray | None = None

    @classmethod
    def from_arrays(
        cls,
        points,
        normals,
        D,
        K=None,
        *,
        mu=0.7,
        f_min=0.1,
        f_max=10.0,
        origin=(0.0, 0.0, 0.0),
        load=None,
        contact_names: Sequence[str] | None = None,
        links: Sequence[str] | None = None,
        joint_names: Sequence[str] | None = None,
        meta: dict | None = None,
        tau_max=None,
        model: str | Sequence[str] | None = None,
        mu_torsion=None,
    ) -> "Grasp":
        """Build and validate a grasp from arrays.

        ``K`` may be ``None`` (identity), a scalar, a (c,) diagonal, or (c, c) (c = 3n for point contacts).
        ``tau_max``: ``None`` (no torque limit), a scalar or (m,) limits (``inf``: none for that column).
        ``model``: one contact model for all contacts or one per contact (``None``: point); ``mu_torsion``: the
        soft contacts' torsional friction coefficients (a scalar or (n,), lengths > 0).
        Normals are normalised. Raises ``ValueError`` on inconsistent shapes.
        """
        P, N = _points_normals(points, normals)
        lay = layout_of(model, P.shape[0])
        D = _jacobian(D, lay)
        K = _stiffness(K, lay)
        return cls._assemble(P, N, D, 0.5 * (K + K.T), mu=mu, f_min=f_min, f_max=f_max, origin=origin, load=load,
                             contact_names=contact_names, links=links, joint_names=joint_names, meta=meta,
                             tau_max=tau_max, layout=lay, mu_torsion=mu_torsion)

    @classmethod
    def _from_read(cls, points, normals, D, K, **fields) -> "Grasp":
        """:meth:`from_arrays` (the same keywords, all given) for a K its reader checked: the block diagonal of a
        contacts file's k x k stiffnesses (3 x 3, 4 x 4 or 1 x 1 by model; :func:`powergrasp.loading.build_grasp`), each
        symmetric positive definite
        and exactly symmetric (:meth:`powergrasp.spec._Reader.stiffness`), so ``0.5 (K + K^T)`` is K itself. K is
        taken as it is, of shape (c, c); every other argument is checked as :meth:`from_arrays` checks it
        (``model``, ``mu_torsion``: as there, default point contacts)."""
        P, N = _points_normals(points, normals)
        lay = layout_of(fields.pop("model", None), P.shape[0])
        D = _jacobian(D, lay)
        K = np.asarray(K, dtype=float)
        if K.shape != (lay.c, lay.c):
            raise ValueError(f"K must have shape ({lay.c}, {lay.c}), got {K.shape}")
        return cls._assemble(P, N, D, K, layout=lay, mu_torsion=fields.pop("mu_torsion", None), **fields)

    @classmethod
    def _assemble(cls, P: np.ndarray, N: np.ndarray, D: np.ndarray, K: np.ndarray, *, mu, f_min, f_max, origin, load,
                  contact_names, links, joint_names, meta, tau_max, layout: Layout, mu_torsion) -> "Grasp":
        """The grasp of checked points P, unit normals N, D and symmetric K of the contacts' ``layout``; the other
        fields checked here."""
        n, m = P.shape[0], D.shape[1]
        mu_a = _per_contact(mu, n, "mu")
        fmin = _per_contact(f_min, n, "f_min")
        fmax = _per_contact(f_max, n, "f_max")
        if np.any(mu_a < 0):
            raise ValueError("mu must be >= 0")
        if np.any(fmin > fmax):
            raise ValueError("f_min must not exceed f_max")
        w = None if load is None else _frozen(load, (6,))
        names = tuple(contact_names) if contact_names is not None else tuple(f"c{i + 1}" for i in range(n))
        if len(names) != n:
            raise ValueError("one contact name per contact")
        if len(set(names)) != n:
            raise ValueError("contact names must be unique")
        jn = tuple(joint_names) if joint_names is not None else tuple(f"q{j + 1}" for j in range(m))
        if len(jn) != m:
            raise ValueError("one joint name per column of D")
        tmax = _torque_limits(tau_max, m)
        return cls(
            points=_frozen(P),
            normals=_frozen(N),
            D=_frozen(D),
            K=_frozen(K),
            mu=_frozen(mu_a),
            f_min=_frozen(fmin),
            f_max=_frozen(fmax),
            origin=_frozen(origin, (3,)),
            load=w,
            contact_names=names,
            links=tuple(links) if links is not None else ("",) * n,
            joint_names=jn,
            meta=dict(meta or {}),
            tau_max=tmax,
            models=() if layout.uniform else layout.models,
            mu_torsion=_torsion(mu_torsion, layout),
        )

    @property
    def n(self) -> int:
        """Number of contacts."""
        return self.points.shape[0]

    @property
    def m(self) -> int:
        """Number of actuated joints (columns of D)."""
        return self.D.shape[1]

    @cached_property
    def layout(self) -> Layout:
        """Where each contact's components sit in t (:class:`powergrasp.contact_models.Layout`)."""
        return layout_of(self.models if self.models else None, self.n)

    @property
    def c(self) -> int:
        """Number of contact-force components, the rows of t, D and K (3n for point contacts)."""
        return self.D.shape[0]

    @property
    def G(self) -> np.ndarray:
        """Grasp matrix (6 x c; 6 x 3n for point contacts), moments about :attr:`origin`."""
        if not self.models:
            return grasp_matrix(self.points, self.origin)
        return wrench_basis(self.layout, self.points, self.normals, self.origin)

    @property
    def torque_limits(self) -> np.ndarray:
        """The torque limit of every column of D (m,), ``inf`` where there is none."""
        return np.full(self.m, np.inf) if self.tau_max is None else self.tau_max

    def with_torque_limits(self, tau_max) -> "Grasp":
        """A copy with other torque limits (``None``: none; a scalar or (m,), ``inf`` = unlimited)."""
        return replace(self, tau_max=_torque_limits(tau_max, self.m))

    def with_load(self, load) -> "Grasp":
        """A copy with another external wrench (or ``None``)."""
        return replace(self, load=None if load is None else _frozen(load, (6,)))

    def permuted(self, order: Sequence[int]) -> "Grasp":
        """A copy with the contacts reordered (``order[k]`` = old index of new contact k)."""
        idx = np.asarray(order, dtype=int)
        rows = (3 * idx[:, None] + np.arange(3)).ravel() if not self.models else self.layout.rows_of(idx.tolist())
        return replace(
            self,
            points=_frozen(self.points[idx]),
            normals=_frozen(self.normals[idx]),
            D=_frozen(self.D[rows]),
            K=_frozen(self.K[np.ix_(rows, rows)]),
            mu=_frozen(self.mu[idx]),
            f_min=_frozen(self.f_min[idx]),
            f_max=_frozen(self.f_max[idx]),
            contact_names=tuple(self.contact_names[i] for i in idx),
            links=tuple(self.links[i] for i in idx),
            models=tuple(self.models[i] for i in idx) if self.models else (),
            mu_torsion=None if self.mu_torsion is None else _frozen(self.mu_torsion[idx]),
        )
