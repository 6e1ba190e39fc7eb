"""powergrasp: analysis and control of power grasps.

Implements A. Bicchi, "Analysis and Control of Power Grasping": which internal
forces a hand with kinematically defective links can control (E, h), which it
cannot, the optimal grasp forces and the grasp-force controller.
"""

from .analysis import DEFAULT_TOL, Analysis, ContactShare, analyze, stiffness_right_inverse
from .control import History, simulate
from .cost import ForceCost, Weights
from .errors import InfeasibleError, InputError, PowerGraspError
from .grasp import Grasp, grasp_matrix, wrench_from_force
from .hand import Hand
from .loading import LoadedGrasp, build_grasp, load_grasp
from .optimize import ForceSolution, Robustness, optimize, robustness
from .scenario import Controller, LoadEvent, LoadHistory
from .spec import GraspSpec, parse_spec, read_spec

__version__ = "0.1.0"

__all__ = [
    "Analysis",
    "Controller",
    "ForceCost",
    "ForceSolution",
    "History",
    "LoadEvent",
    "LoadHistory",
    "Robustness",
    "Weights",
    "optimize",
    "robustness",
    "simulate",
    "ContactShare",
    "DEFAULT_TOL",
    "Grasp",
    "GraspSpec",
    "Hand",
    "InfeasibleError",
    "InputError",
    "LoadedGrasp",
    "PowerGraspError",
    "analyze",
    "build_grasp",
    "grasp_matrix",
    "load_grasp",
    "parse_spec",
    "read_spec",
    "stiffness_right_inverse",
    "wrench_from_force",
]
