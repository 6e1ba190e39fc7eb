"""powergrasp: analysis and control of power grasps.

Implements A. Bicchi, "Analysis and Control of Power Grasping": which internal
forces a hand with kinematically defective links can control (E, h), which it
cannot, the optimal grasp forces and the grasp-force controller.
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"
"""The package version: the one source (pyproject.toml reads it from here)."""

# Public names -> the submodule that defines them. They are imported on first use, so that
# `import powergrasp` stays light (the analysis, the optimiser, the viewer each pull in numpy/scipy
# parts, Pinocchio or matplotlib only when asked for).
_LAZY = {
    "DEFAULT_TOL": "analysis", "Analysis": "analysis", "ContactShare": "analysis", "analyze": "analysis",
    "stiffness_right_inverse": "analysis",
    "History": "control", "simulate": "control",
    "ForceCost": "cost", "Weights": "cost",
    "InfeasibleError": "errors", "InputError": "errors", "PowerGraspError": "errors",
    "Grasp": "grasp", "grasp_matrix": "grasp", "wrench_from_force": "grasp",
    "Hand": "hand",
    "LoadedGrasp": "loading", "build_grasp": "loading", "load_grasp": "loading",
    "ForceSolution": "optimize", "Robustness": "optimize", "optimize": "optimize", "robustness": "optimize",
    "Quality": "quality", "quality": "quality",
    "Controller": "controller", "LoadEvent": "controller", "LoadHistory": "controller",
    "GraspSpec": "spec", "parse_spec": "spec", "read_spec": "spec",
}

if TYPE_CHECKING:  # the type checker sees the eager imports
    from .analysis import DEFAULT_TOL, Analysis, ContactShare, analyze, stiffness_right_inverse
    from .control import History, simulate
    from .cost import ForceCost, Weights
    from .errors import InfeasibleError, InputError, PowerGraspError
    from .grasp import Grasp, grasp_matrix, wrench_from_force
    from .hand import Hand
    from .loading import LoadedGrasp, build_grasp, load_grasp
    from .optimize import ForceSolution, Robustness, optimize, robustness
    from .quality import Quality, quality
    from .controller import Controller, LoadEvent, LoadHistory
    from .spec import GraspSpec, parse_spec, read_spec


class _Package(types.ModuleType):
    """The package's module type: a public name that is also a submodule's name (``optimize``) stays the public
    object when the submodule is imported later (the import system would otherwise rebind it to the module,
    as it cannot for an eager ``from .optimize import optimize``)."""

    def __setattr__(self, name: str, value: Any) -> None:
        if isinstance(value, types.ModuleType) and _LAZY.get(name) == name:
            return  # the submodule stays importable (sys.modules); the attribute stays the function
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def __getattr__(name: str) -> Any:
    """Import a public name's submodule on first use (PEP 562)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'powergrasp' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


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
    "Quality",
    "quality",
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
