"""The matplotlib pictures of a grasp: a thin re-export of :mod:`powergrasp.view` (kept for
``powergrasp.plot.plot_grasp``; the code lives in :mod:`powergrasp.view.pictures`)."""

from __future__ import annotations

from .view import FORMATS, plain_text, plot_grasp, plot_simulation, save_figure

__all__ = ["FORMATS", "plain_text", "plot_grasp", "plot_simulation", "save_figure"]
