"""The mazes, their observations and their Gymnasium environments.

Importing :mod:`pclast_lite` registers, for each preset layout, a sparse and a dense id:
``pclast_lite/Hallway-v0``, ``pclast_lite/HallwayDense-v0``, ``pclast_lite/Rooms-v0``,
``pclast_lite/RoomsDense-v0``, ``pclast_lite/Spiral-v0`` and ``pclast_lite/SpiralDense-v0``;
and the planar arm's ``pclast_lite/ArmReach-v0`` and ``pclast_lite/ArmReachDense-v0``.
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


EXO_ENV_IDS: dict[tuple[str, str], str] = {
    (name, reward): f"pclast_lite/{name.capitalize()}Exo{'Dense' if reward == 'dense' else ''}-v0"
    for name in PRESETS
    for reward in ("sparse", "dense")
}
"""Registered id of the exogenous-noise maze (4 x 4 tiles, 3 distractors by default) for each
(preset name, reward type); ``gym.make(id, grid=..., distractors=...)`` changes the layout."""


ARM_ENV_IDS: dict[str, str] = {
    reward: f"pclast_lite/ArmReach{'Dense' if reward == 'dense' else ''}-v0"
    for reward in ("sparse", "dense")
}
"""Registered id of the planar arm's reaching task for each reward type
(:class:`pclast_lite.envs.arm_reach.ArmReachEnv`, imported when an id is made)."""


def _register() -> None:
    for ids, entry in ((ENV_IDS, "point_maze:PointMazeEnv"), (EXO_ENV_IDS, "exo_maze:ExoMazeEnv")):
        for (name, reward), env_id in ids.items():
            if env_id not in gym.registry:
                gym.register(
                    id=env_id,
                    entry_point=f"pclast_lite.envs.{entry}",
                    kwargs={"maze": name, "reward_type": reward},
                )

    for reward, env_id in ARM_ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="pclast_lite.envs.arm_reach:ArmReachEnv",
                kwargs={"reward_type": reward},
            )


_register()

__all__ = [
    "ARM_ENV_IDS",
    "DEFAULT_MAX_EPISODE_STEPS",
    "ENV_IDS",
    "EXO_ENV_IDS",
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
