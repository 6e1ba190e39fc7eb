"""The tutorial notebook (examples/tutorial.ipynb) runs from top to bottom, and what it prints is right.

It is executed with nbclient in a Jupyter kernel of this interpreter (ipykernel), from the repository's root,
with the numpy kernels (no numba compilation). Its printed numbers are compared with the library called here.
"""

from __future__ import annotations

import os
import re
from typing import Any

import numpy as np
import pytest

from conftest import ROOT

NOTEBOOK = ROOT / "examples" / "tutorial.ipynb"


@pytest.fixture(scope="module")
def executed() -> Any:
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert not any(c.get("outputs") for c in nb.cells if c.cell_type == "code"), "the notebook is stored without outputs"
    old = os.environ.get("POWERGRASP_BACKEND")
    os.environ["POWERGRASP_BACKEND"] = "numpy"  # inherited by the kernel
    try:
        client = nbclient.NotebookClient(nb, timeout=120, kernel_name="python3",
                                         resources={"metadata": {"path": str(ROOT)}})
        client.execute()
    finally:
        if old is None:
            os.environ.pop("POWERGRASP_BACKEND", None)
        else:
            os.environ["POWERGRASP_BACKEND"] = old
    return nb


def _text(nb: Any) -> str:
    out = []
    for c in nb.cells:
        for o in c.get("outputs", []):
            assert o.get("output_type") != "error", f"{o.get('ename')}: {o.get('evalue')}"
            if o.get("output_type") == "stream":
                out.append(o["text"])
    return "".join(out)


def _html(nb: Any) -> list[str]:
    return [o["data"]["text/html"] for c in nb.cells for o in c.get("outputs", []) if "text/html" in o.get("data", {})]


def test_notebook_runs_and_prints_the_analysis_and_optimum(executed: Any) -> None:
    import powergrasp as pg

    text = _text(executed)
    loaded = pg.load_grasp("allegro_right_hand", ROOT / "contacts" / "allegro_power.yaml")
    a = pg.analyze(loaded.grasp)
    sol = pg.optimize(loaded.grasp, a, backend="numpy")
    assert f"rank G = {a.rank_G}, g = {a.g}, q = {a.q}, h = {a.h}" in text
    assert (a.g, a.h) == (30, 16)  # the documented structure of the bundled power grasp
    assert f"V = {sol.V:.3f}" in text
    share = float(re.search(r"total share: ([0-9.]+)", text).group(1))
    assert share == pytest.approx(1.0, abs=1e-3)
    r = pg.robustness(loaded.grasp, loaded.grasp.load, a)
    assert f"s_max = {r.s_max:.3f}" in text
    assert "always > 0: True" in text
    assert np.isfinite(sol.V)


def test_notebook_shows_the_analysis_and_the_scene_inline(executed: Any) -> None:
    html = _html(executed)
    assert any("powergrasp Analysis" in h for h in html), "the Analysis summary"
    scene = [h for h in html if "<iframe" in h]
    assert scene, "the 3-D scene inline"
    assert len(max(scene, key=len)) > 100_000  # the viewer and the hand's meshes are embedded, not fetched
    assert not re.search(r"""src=["']https?://""", max(scene, key=len))
