"""The mazes, their observations and their Gymnasium environments.

Importing :mod:`pclast_lite` registers, for each preset layout, a sparse and a dense id:
``pclast_lite/Hallway-v0``, ``pclast_lite/HallwayDense-v0``, ``pclast_lite/Rooms-v0``,
``pclast_lite/RoomsDense-v0``, ``pclast_lite/Spiral-v0`` and ``pclast_lite/SpiralDense-v0``.
"""

from __future__ import annotations

import gymnasium as gym

from pclast_lite.envs.maze import HALLWAY, MAX_ACTION, PRESETS, ROOMS, SPIRAL, Maze, get_maze
from pclast_lite.envs.observation import (
    GRID_SIZE,
    pixel_center,
    position_to_index,
    position_to_pixel,
    render_observations,
)
from pclast_lite.envs.point_maze import (
    DEFAULT_MAX_EPISODE_STEPS,
    SUCCESS_DISTANCE,
    PointMazeEnv,
)

ENV_IDS: dict[tuple[str, str], str] = {
    (name, reward): f"pclast_lite/{name.capitalize()}{'Dense' if reward == 'dense' else ''}-v0"
    for name in PRESETS
    for reward in ("sparse", "dense")
}
"""Registered Gymnasium id for each (preset name, reward type)."""


def _register() -> None:
    for (name, reward), env_id in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="pclast_lite.envs.point_maze:PointMazeEnv",
                kwargs={"maze": name, "reward_type": reward},
            )


_register()

__all__ = [
    "DEFAULT_MAX_EPISODE_STEPS",
    "ENV_IDS",
    "GRID_SIZE",
    "HALLWAY",
    "MAX_ACTION",
    "PRESETS",
    "ROOMS",
    "SPIRAL",
    "SUCCESS_DISTANCE",
    "Maze",
    "PointMazeEnv",
    "get_maze",
    "pixel_center",
    "position_to_index",
    "position_to_pixel",
    "render_observations",
]
