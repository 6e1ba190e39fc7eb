"""The meshcat scene of a grasp: a thin re-export of :mod:`powergrasp.view` (kept for ``from powergrasp.scene
import build_scene, SceneOptions``; the code lives in :mod:`powergrasp.view.meshcat_scene` and
:mod:`powergrasp.view.glyphs`)."""

from __future__ import annotations

from .view import MODE_COLORS, OBJECT_COLOR, ROOT, Scene, SceneOptions, build_scene, margin_color, object_corners, slip_margin

__all__ = ["MODE_COLORS", "OBJECT_COLOR", "ROOT", "Scene", "SceneOptions", "build_scene", "margin_color",
           "object_corners", "slip_margin"]
