"""Pictures of a grasp's quality (issue 11): the polar plots of ``quality --plot`` and the resistible force sets of
``view --quality``.

* :func:`plot_quality`: one polar plot per plane of :data:`powergrasp.quality.PLANES` (three force planes, three
  moment planes at the object origin): max_load_hand (filled, blue) and max_load_full (line, grey) against the
  direction in the plane, the weakest direction of each curve marked;
* :func:`add_force_sets`: the hand's resistible force set (pure forces at the object origin, on top of the grasp's
  load) as a translucent surface about the object origin, the full set (every internal force available) as a
  wireframe, appended to a :class:`~powergrasp.view.Scene` (radii drawn at the scene's force scale).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import three
from .pictures import _agg_figure, plain_text, save_figure

if TYPE_CHECKING:
    from ..quality import ForceSet, PolarPlane, Quality
    from .meshcat_scene import Scene

__all__ = ["plot_quality", "add_force_sets", "HAND_SET_COLOR", "FULL_SET_COLOR", "SET_OPACITY"]

HAND_SET_COLOR = 0x2f7fd0
"""The hand's resistible force set (surface) and max_load_hand curve."""
FULL_SET_COLOR = 0x606060
"""The full set (wireframe) and max_load_full curve."""
SET_OPACITY = 0.3


def _closed(theta: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.append(theta, theta[:1] + 2 * np.pi), np.append(r, r[:1])


def plot_quality(path: str | Path, planes: list[PolarPlane], result: Quality, *, overwrite: bool = False,
                 option: str | None = "--plot", dpi: int = 110) -> int:
    """The polar plots of max_load_hand and max_load_full, written atomically; returns the file size in bytes."""
    fig = _agg_figure((12, 8.2))
    axes = [fig.add_subplot(2, 3, k + 1, projection="polar") for k in range(len(planes))]
    for ax, p in zip(axes, planes):
        hand = np.where(np.isfinite(p.hand), p.hand, np.nan)
        full = np.where(np.isfinite(p.full), p.full, np.nan)
        t, rh = _closed(p.theta, hand)
        _, rf = _closed(p.theta, full)
        ax.plot(t, rf, color="#606060", lw=1.2, label="max_load_full")
        ax.plot(t, rh, color="#2f7fd0", lw=1.6, label="max_load_hand")
        ax.fill(t, np.nan_to_num(rh), color="#2f7fd0", alpha=0.15)
        for r, colour, marker in ((hand, "#2f7fd0", "o"), (full, "#606060", "s")):
            if np.any(np.isfinite(r)):
                k = int(np.nanargmin(r))
                ax.plot([p.theta[k]], [r[k]], marker, color=colour, ms=7, mfc="none", mew=1.8)
        a, b = p.axes
        moment = a.startswith("m")
        ax.set_title(f"{'moment' if moment else 'force'} plane {a}-{b}" + (" (m / L)" if moment else ""), fontsize=10)
        ax.set_xticks(np.deg2rad([0, 90, 180, 270]))
        ax.set_xticklabels([f"+{a}", f"+{b}", f"-{a}", f"-{b}"], fontsize=8)
        ax.tick_params(axis="y", labelsize=7)
    plain_text(axes[0].legend(loc="lower left", bbox_to_anchor=(-0.35, -0.25), fontsize=8))
    ratio = result.actuation_ratio
    fig.suptitle(
        f"max load along each direction of (f, m/L), L = {result.torque_length:.4g}, on top of the grasp's load\n"
        f"epsilon_hand = {result.epsilon_hand:.4g}, epsilon_full = {result.epsilon_full:.4g}, "
        f"actuation_ratio = {ratio:.3g} (markers: weakest direction in the plane)", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    return save_figure(fig, path, option=option, overwrite=overwrite, dpi=dpi)


def _scale(scene: Scene, fs: ForceSet) -> float:
    """Length per force unit: the scene's force scale, else the one drawing the largest finite radius 40% of the scene."""
    k = scene.info.get("force_scale")
    if k:
        return float(k)
    r = np.concatenate([fs.hand, fs.full])
    r = r[np.isfinite(r)]
    big = float(r.max()) if r.size else 0.0
    return 0.4 * float(scene.info["scene_size"]) / big if big > 0 else 1.0


def add_force_sets(scene: Scene, fs: ForceSet, origin: Any, *, root: str | None = None) -> dict[str, Any]:
    """Append the two resistible force sets to ``scene`` (module doc); returns what was drawn (also in
    ``scene.info["quality"]``). Unbounded radii are drawn at the largest finite one."""
    from .meshcat_scene import ROOT

    root = ROOT if root is None else root
    k = _scale(scene, fs)
    o = np.asarray(origin, dtype=float).reshape(3)
    b = three.Builder()
    b.glyphs_transparent = True
    info: dict[str, Any] = {"force_scale": k, "vertices": int(len(fs.directions))}
    for name, r, colour, wire in (("hand", fs.hand, HAND_SET_COLOR, False), ("full", fs.full, FULL_SET_COLOR, True)):
        finite = r[np.isfinite(r)]
        cap = float(finite.max()) if finite.size else 0.0
        radius = np.where(np.isfinite(r), r, cap)
        V = o + k * radius[:, None] * fs.directions
        mat = b.material(colour, 1.0 if wire else SET_OPACITY, depthWrite=wire)
        if wire:
            mat["wireframe"] = True
        b.mesh_object(f"{root}/quality/{name}_force_set", three.buffer(V, fs.faces), mat, render_order=5)
        info[f"{name}_max"] = cap
        info[f"{name}_min"] = float(np.min(r)) if r.size else float("nan")
    scene.commands.extend(b.commands)
    scene.info["quality"] = info
    notes = scene.legend.setdefault("notes", [])
    if isinstance(notes, list):
        notes.append(f"blue surface: the pure forces at the object origin this hand can resist on top of the load "
                     f"(largest {info['hand_max']:.3g}); grey wireframe: the same with every internal force "
                     f"available (largest {info['full_max']:.3g}); 1 force unit = {k:.3g} length units")
    return info
