"""pclast_lite: a teaching re-implementation of *PcLast: Discovering Plannable Continuous
Latent States* (ICML 2024).

Importing the package registers the maze environments with Gymnasium (see
:mod:`pclast_lite.envs`). The public API is re-exported here (see the README section "Using
pclast_lite"); everything but the environments is imported on first use, so that light
commands such as ``python -m pclast_lite.reproduce --help`` never wait for torch.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from pclast_lite.envs import (
    ENV_IDS,
    HALLWAY,
    MAX_ACTION,
    PRESETS,
    ROOMS,
    SPIRAL,
    SUCCESS_DISTANCE,
    Maze,
    PointMazeEnv,
    get_maze,
    position_to_index,
    position_to_pixel,
    render_observations,
)

_LAZY: dict[str, str] = {
    "AbstractionConfig": "pclast_lite.core.config.planning",
    "CQLConfig": "pclast_lite.core.config.baselines",
    "DEFAULT_PROFILE": "pclast_lite.core.config.settings",
    "DataConfig": "pclast_lite.core.config.representation",
    "EvalConfig": "pclast_lite.core.config.planning",
    "ModelConfig": "pclast_lite.core.config.representation",
    "PPOConfig": "pclast_lite.core.config.baselines",
    "PROFILES": "pclast_lite.core.config.settings",
    "PlannerConfig": "pclast_lite.core.config.planning",
    "ProbeConfig": "pclast_lite.core.config.representation",
    "RIGConfig": "pclast_lite.core.config.baselines",
    "RefineConfig": "pclast_lite.core.config.representation",
    "Settings": "pclast_lite.core.config.settings",
    "TrainConfig": "pclast_lite.core.config.representation",
    "current_profile": "pclast_lite.core.config.settings",
    "TransitionDataset": "pclast_lite.data.maze",
    "collect": "pclast_lite.data.maze",
    "get_dataset": "pclast_lite.data.maze",
    "load": "pclast_lite.data.maze",
    "save": "pclast_lite.data.maze",
    "GeodesicOracle": "pclast_lite.envs.geometry",
    "Agent": "pclast_lite.evaluation.harness",
    "Episode": "pclast_lite.evaluation.harness",
    "EvaluationSet": "pclast_lite.evaluation.harness",
    "evaluate": "pclast_lite.evaluation.harness",
    "evaluation_set": "pclast_lite.evaluation.harness",
    "build_hierarchy": "pclast_lite.planning.hierarchy",
    "mapped_walk": "pclast_lite.planning.hierarchy",
    "kmeans": "pclast_lite.evaluation.metrics",
    "PclastModel": "pclast_lite.representation.networks",
    "Planner": "pclast_lite.planning.planner",
    "seed_everything": "pclast_lite.core.seeding",
    "TrainResult": "pclast_lite.representation.training",
    "get_model": "pclast_lite.representation.training",
    "planning_model": "pclast_lite.representation.training",
}
"""Public names imported on first access, and the module each comes from."""

if TYPE_CHECKING:  # for type checkers and editors, which do not run __getattr__
    from pclast_lite.core.config.baselines import CQLConfig, PPOConfig, RIGConfig
    from pclast_lite.core.config.planning import AbstractionConfig, EvalConfig, PlannerConfig
    from pclast_lite.core.config.representation import (
        DataConfig,
        ModelConfig,
        ProbeConfig,
        RefineConfig,
        TrainConfig,
    )
    from pclast_lite.core.config.settings import (
        DEFAULT_PROFILE,
        PROFILES,
        Settings,
        current_profile,
    )
    from pclast_lite.core.seeding import (
        seed_everything,
    )
    from pclast_lite.data.maze import (
        TransitionDataset,
        collect,
        get_dataset,
        load,
        save,
    )
    from pclast_lite.envs.geometry import (
        GeodesicOracle,
    )
    from pclast_lite.evaluation.harness import (
        Agent,
        Episode,
        EvaluationSet,
        evaluate,
        evaluation_set,
    )
    from pclast_lite.evaluation.metrics import (
        kmeans,
    )
    from pclast_lite.planning.hierarchy import (
        build_hierarchy,
        mapped_walk,
    )
    from pclast_lite.planning.planner import (
        Planner,
    )
    from pclast_lite.representation.networks import (
        PclastModel,
    )
    from pclast_lite.representation.training import (
        TrainResult,
        get_model,
        planning_model,
    )


def __getattr__(name: str) -> Any:
    """Import a public name, or a submodule (``pclast_lite.data.maze``), on first access."""
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    try:
        return importlib.import_module(f"{__name__}.{name}")
    except ModuleNotFoundError as error:
        if error.name != f"{__name__}.{name}":
            raise
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__version__ = "0.1.0"

__all__ = [
    "DEFAULT_PROFILE",
    "ENV_IDS",
    "HALLWAY",
    "MAX_ACTION",
    "PRESETS",
    "PROFILES",
    "ROOMS",
    "SPIRAL",
    "SUCCESS_DISTANCE",
    "AbstractionConfig",
    "Agent",
    "CQLConfig",
    "DataConfig",
    "Episode",
    "EvalConfig",
    "EvaluationSet",
    "GeodesicOracle",
    "Maze",
    "ModelConfig",
    "PPOConfig",
    "PclastModel",
    "Planner",
    "PlannerConfig",
    "PointMazeEnv",
    "ProbeConfig",
    "RIGConfig",
    "RefineConfig",
    "Settings",
    "TrainConfig",
    "TrainResult",
    "TransitionDataset",
    "build_hierarchy",
    "collect",
    "current_profile",
    "evaluate",
    "evaluation_set",
    "get_dataset",
    "get_maze",
    "get_model",
    "kmeans",
    "load",
    "mapped_walk",
    "planning_model",
    "position_to_index",
    "position_to_pixel",
    "render_observations",
    "save",
    "seed_everything",
]
