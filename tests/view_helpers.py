"""Shared fixtures-in-functions of the viewer tests (paths, a stand-in force solution and history)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from powergrasp.analysis import Analysis
from powergrasp.control import History
from powergrasp.cost import ForceCost
from powergrasp.optimize import ForceSolution
from powergrasp.resources import example_robot_data_dir

from conftest import ARTIFACTS, FIG1, FIG6, ROOT  # noqa: F401  (the paths are defined once, in conftest)


def allegro_urdf() -> Path | None:
    d = example_robot_data_dir()
    if d is None:
        return None
    p = d / "allegro_hand_description" / "urdf" / "allegro_right_hand.urdf"
    return p if p.is_file() else None


ALLEGRO_CONTACTS = ROOT / "contacts" / "allegro_power.yaml"  # the bundled power grasp (12 contacts, thumb, load)


def standin_solution(analysis: Analysis, y: np.ndarray | None = None) -> ForceSolution:
    """A ForceSolution at t = -G_K^R w + E y (any y gives an equilibrium); NOT the optimiser's answer
    (``iterations = 0``, not converged; its sigma and V are those of these forces)."""
    g = analysis.grasp
    t = analysis.particular_forces if analysis.particular_forces is not None else np.zeros(3 * g.n)
    y = np.linspace(1.0, 2.0, analysis.h) if y is None else np.asarray(y, dtype=float)
    forces = (t + analysis.E @ y).reshape(g.n, 3)
    sigma, V = ForceCost(g, analysis).forces_state(forces)
    return ForceSolution(
        feasible=bool(np.all(sigma < 0)), converged=False, iterations=0, grad_norm=float("nan"), V=float(V[0]), y=y,
        forces=forces, torques=g.D.T @ forces.ravel(), margins=sigma[0],
        hessian=np.full((analysis.h, analysis.h), np.nan),
        message="stand-in forces (not optimised)", load=g.load if g.load is not None else np.zeros(6),
    )


def standin_history(analysis: Analysis, T: int = 25) -> History:
    """A made-up controller History: y rising linearly from 0 to 3, a constant load (sigma and V of its forces)."""
    g = analysis.grasp
    times = np.linspace(0.0, 2.0, T)
    ys = np.outer(np.linspace(0.0, 3.0, T), np.ones(analysis.h))
    base = analysis.particular_forces if analysis.particular_forces is not None else np.zeros(3 * g.n)
    forces = np.array([(base + analysis.E @ y).reshape(g.n, 3) for y in ys])
    loads = np.tile(g.load if g.load is not None else np.zeros(6), (T, 1))
    sigma, V = ForceCost(g, analysis).forces_state(forces)
    torques = forces.reshape(T, -1) @ g.D
    return History(times=times, loads=loads, y=ys, torques=torques, forces=forces, V=V, margins=sigma, events=("start",),
                   contact_names=g.contact_names, joint_names=g.joint_names)
