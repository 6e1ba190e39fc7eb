"""Shared fixtures-in-functions of the viewer tests (paths, a stand-in force solution)."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np

from powergrasp.resources import example_robot_data_dir

ROOT = Path(__file__).resolve().parents[1]
FIG1 = (ROOT / "urdf" / "fig1_gripper.urdf", ROOT / "contacts" / "fig1.yaml")
FIG6 = (ROOT / "urdf" / "fig6_two_fingers.urdf", ROOT / "contacts" / "fig6.yaml")
ARTIFACTS = ROOT / "test-artifacts"


def allegro_urdf() -> Path | None:
    d = example_robot_data_dir()
    if d is None:
        return None
    p = d / "allegro_hand_description" / "urdf" / "allegro_right_hand.urdf"
    return p if p.is_file() else None


ALLEGRO_CONTACTS = ROOT / "contacts" / "allegro_power.yaml"  # the bundled power grasp (12 contacts, thumb, load)


def standin_solution(analysis, y=None):
    """Forces t = -G_K^R w + E y (any y gives an equilibrium); NOT the optimiser's answer."""
    g = analysis.grasp
    t = analysis.particular_forces if analysis.particular_forces is not None else np.zeros(3 * g.n)
    if y is None:
        y = np.linspace(1.0, 2.0, analysis.h)
    t = t + analysis.E @ y
    return SimpleNamespace(forces=t.reshape(g.n, 3), load=g.load)


def standin_history(analysis, T=25):
    """A made-up controller history with the shape of powergrasp.control.History."""
    g = analysis.grasp
    times = np.linspace(0.0, 2.0, T)
    ys = np.outer(np.linspace(0.0, 3.0, T), np.ones(analysis.h))
    base = analysis.particular_forces if analysis.particular_forces is not None else np.zeros(3 * g.n)
    forces = np.array([(base + analysis.E @ y).reshape(g.n, 3) for y in ys])
    loads = np.tile(g.load if g.load is not None else np.zeros(6), (T, 1))
    return SimpleNamespace(times=times, forces=forces, loads=loads, events=("start",))
