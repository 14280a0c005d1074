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
    "AbstractionConfig": "pclast_lite.config",
    "CQLConfig": "pclast_lite.config",
    "DEFAULT_PROFILE": "pclast_lite.config",
    "DataConfig": "pclast_lite.config",
    "EvalConfig": "pclast_lite.config",
    "ModelConfig": "pclast_lite.config",
    "PPOConfig": "pclast_lite.config",
    "PROFILES": "pclast_lite.config",
    "PlannerConfig": "pclast_lite.config",
    "ProbeConfig": "pclast_lite.config",
    "RIGConfig": "pclast_lite.config",
    "RefineConfig": "pclast_lite.config",
    "Settings": "pclast_lite.config",
    "TrainConfig": "pclast_lite.config",
    "current_profile": "pclast_lite.config",
    "TransitionDataset": "pclast_lite.data",
    "collect": "pclast_lite.data",
    "get_dataset": "pclast_lite.data",
    "load": "pclast_lite.data",
    "save": "pclast_lite.data",
    "GeodesicOracle": "pclast_lite.geometry",
    "Agent": "pclast_lite.harness",
    "Episode": "pclast_lite.harness",
    "EvaluationSet": "pclast_lite.harness",
    "evaluate": "pclast_lite.harness",
    "evaluation_set": "pclast_lite.harness",
    "build_hierarchy": "pclast_lite.hierarchy",
    "mapped_walk": "pclast_lite.hierarchy",
    "kmeans": "pclast_lite.metrics",
    "PclastModel": "pclast_lite.models",
    "Planner": "pclast_lite.planner",
    "seed_everything": "pclast_lite.seeding",
    "TrainResult": "pclast_lite.training",
    "get_model": "pclast_lite.training",
    "planning_model": "pclast_lite.training",
}
"""Public names imported on first access, and the module each comes from."""

if TYPE_CHECKING:  # for type checkers and editors, which do not run __getattr__
    from pclast_lite.config import (
        DEFAULT_PROFILE,
        PROFILES,
        AbstractionConfig,
        CQLConfig,
        DataConfig,
        EvalConfig,
        ModelConfig,
        PlannerConfig,
        PPOConfig,
        ProbeConfig,
        RefineConfig,
        RIGConfig,
        Settings,
        TrainConfig,
        current_profile,
    )
    from pclast_lite.data import (
        TransitionDataset,
        collect,
        get_dataset,
        load,
        save,
    )
    from pclast_lite.geometry import (
        GeodesicOracle,
    )
    from pclast_lite.harness import (
        Agent,
        Episode,
        EvaluationSet,
        evaluate,
        evaluation_set,
    )
    from pclast_lite.hierarchy import (
        build_hierarchy,
        mapped_walk,
    )
    from pclast_lite.metrics import (
        kmeans,
    )
    from pclast_lite.models import (
        PclastModel,
    )
    from pclast_lite.planner import (
        Planner,
    )
    from pclast_lite.seeding import (
        seed_everything,
    )
    from pclast_lite.training import (
        TrainResult,
        get_model,
        planning_model,
    )


def __getattr__(name: str) -> Any:
    """Import a public name, or a submodule (``pclast_lite.data``), on first access."""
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
