"""pclast_lite: a teaching re-implementation of *PcLast: Discovering Plannable Continuous
Latent States* (ICML 2024).

Importing the package registers the maze environments with Gymnasium (see
:mod:`pclast_lite.envs`). The public API is re-exported here; see the README section
"Using pclast_lite".
"""

from pclast_lite.config import (
    PROFILES,
    AbstractionConfig,
    DataConfig,
    EvalConfig,
    ModelConfig,
    PlannerConfig,
    ProbeConfig,
    TrainConfig,
    current_profile,
)
from pclast_lite.data import TransitionDataset, collect, get_dataset, load, save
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
from pclast_lite.evaluation import evaluate, evaluation_set, planning_model
from pclast_lite.geometry import GeodesicOracle
from pclast_lite.hierarchy import build_hierarchy, mapped_walk
from pclast_lite.metrics import kmeans
from pclast_lite.planner import Planner
from pclast_lite.seeding import seed_everything
from pclast_lite.training import PclastModel, TrainResult, get_model

__version__ = "0.1.0"

__all__ = [
    "ENV_IDS",
    "HALLWAY",
    "MAX_ACTION",
    "PRESETS",
    "PROFILES",
    "ROOMS",
    "SPIRAL",
    "SUCCESS_DISTANCE",
    "AbstractionConfig",
    "DataConfig",
    "EvalConfig",
    "GeodesicOracle",
    "Maze",
    "ModelConfig",
    "PclastModel",
    "Planner",
    "PlannerConfig",
    "PointMazeEnv",
    "ProbeConfig",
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
