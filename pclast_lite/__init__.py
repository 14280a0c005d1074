"""pclast_lite: a teaching re-implementation of *PcLast: Discovering Plannable Continuous
Latent States* (ICML 2024).

Importing the package registers the maze environments with Gymnasium (see
:mod:`pclast_lite.envs`). The public API is re-exported here (see the README section "Using
pclast_lite"); everything but the environments is imported on first use, so that light
commands such as ``python -m pclast_lite.reproduce --help`` never wait for torch.
"""

from __future__ import annotations

import importlib
from typing import Any

import pclast_lite.envs  # registers the environments with Gymnasium

_ENVS_LIBRARY_ONLY = {
    "ARM_ENV_IDS",
    "DEFAULT_MAX_EPISODE_STEPS",
    "EXO_ENV_IDS",
    "GRID_SIZE",
    "pixel_center",
}
"""Public names of :mod:`pclast_lite.envs` that only the library needs, so not re-exported."""

_LAZY: dict[str, tuple[str, ...]] = {
    "pclast_lite.envs": tuple(n for n in pclast_lite.envs.__all__ if n not in _ENVS_LIBRARY_ONLY),
    "pclast_lite.core.config.settings": (
        "DEFAULT_PROFILE",
        "PROFILES",
        "Settings",
        "current_profile",
    ),
    "pclast_lite.core.config.representation": (
        "DataConfig",
        "ModelConfig",
        "ProbeConfig",
        "RefineConfig",
        "TrainConfig",
    ),
    "pclast_lite.core.config.planning": ("AbstractionConfig", "EvalConfig", "PlannerConfig"),
    "pclast_lite.core.config.baselines": ("CQLConfig", "PPOConfig", "RIGConfig"),
    "pclast_lite.core.seeding": ("seed_everything",),
    "pclast_lite.data.maze": ("TransitionDataset", "collect", "get_dataset", "load", "save"),
    "pclast_lite.envs.geometry": ("GeodesicOracle",),
    "pclast_lite.representation.networks": ("PclastModel",),
    "pclast_lite.representation.training": ("TrainResult", "get_model", "planning_model"),
    "pclast_lite.evaluation.harness": (
        "Agent",
        "Episode",
        "EvaluationSet",
        "evaluate",
        "evaluation_set",
    ),
    "pclast_lite.evaluation.metrics": ("kmeans",),
    "pclast_lite.planning.hierarchy": ("build_hierarchy", "mapped_walk"),
    "pclast_lite.planning.planner": ("Planner",),
}
"""The public names imported on first access, by the module each comes from (the one list of
them: :data:`__all__` and ``dir(pclast_lite)`` are built from it)."""

_ORIGIN = {name: module for module, names in _LAZY.items() for name in names}


def __getattr__(name: str) -> Any:
    """Import a public name, or a submodule (``pclast_lite.data.maze``), on first access."""
    if name in _ORIGIN:
        value = getattr(importlib.import_module(_ORIGIN[name]), name)
        globals()[name] = value
        return value
    try:
        return importlib.import_module(f"{__name__}.{name}")
    except ModuleNotFoundError as error:
        if error.name != f"{__name__}.{name}":
            raise
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_ORIGIN))


__version__ = "0.1.0"

__all__ = sorted(_ORIGIN)
