"""Pictures of a grasp: the meshcat scene, its offline HTML file, and the matplotlib pictures.

Modules, from what a picture is to how it is written:

* :mod:`.glyphs`: the glyph model, one computation shared by every picture (scene size, cone height, force
  scale, slip margins and their colours, the uncontrollable modes, the load, the animation's key frames);
  :class:`SceneOptions`;
* :mod:`.shapes`: the object's outline and extent, the hand's visual shapes placed at the configuration;
* :mod:`.legend`: the legend's text (title, notes, per-contact rows, colour scale, scales, margin chart);
* :mod:`.three`: meshcat's wire format (three.js geometries, materials, transforms, arrows);
* :mod:`.meshcat_scene`: :func:`build_scene`, the glyph model as meshcat commands (a :class:`Scene`);
* :mod:`.animation`: a controller history as meshcat key-frame tracks;
* :mod:`.html`: the self-contained offline HTML page (:meth:`Scene.save_html`);
* :mod:`.pictures`: :func:`plot_grasp` (``view --png``) and :func:`plot_simulation` (``simulate --plot``).
"""

from __future__ import annotations

from .glyphs import MODE_COLORS, OBJECT_COLOR, SceneOptions, margin_color, slip_margin
from .meshcat_scene import ROOT, Scene, build_scene
from .pictures import FORMATS, plain_text, plot_grasp, plot_simulation, save_figure
from .shapes import object_corners, object_description, object_edges

__all__ = [
    "FORMATS", "MODE_COLORS", "OBJECT_COLOR", "ROOT", "Scene", "SceneOptions", "build_scene", "margin_color",
    "object_corners", "object_description", "object_edges", "plain_text", "plot_grasp", "plot_simulation",
    "save_figure", "slip_margin",
]
