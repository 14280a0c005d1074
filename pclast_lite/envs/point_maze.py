"""The point-mass mazes' goal-conditioned Gymnasium environment (paper Appendix "Maze-2D").

The observation follows Gymnasium-Robotics' PointMaze: a ``Dict`` with ``observation`` (the
one-hot image, ``uint8`` 0/1, shape ``(1, 100, 100)``), ``achieved_goal`` (the position) and
``desired_goal`` (the goal position); the goal image is :attr:`PointMazeEnv.goal_image` and
``info["goal_image"]`` after ``reset``. Rewards (sparse 1 within 0.03 of the goal; dense bands
at 0.05 and 0.1 paid once), termination and truncation are the shared goal-reaching rules of
:mod:`pclast_lite.envs.goal_reach`, whose names this module re-exports.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from pclast_lite.envs.goal_reach import (
    DEFAULT_MAX_EPISODE_STEPS,
    DENSE_BANDS,
    REWARD_TYPES,
    SUCCESS_DISTANCE,
    GoalReachEnv,
    dense_level,
    goal_reward,
)
from pclast_lite.envs.maze import Maze, as_real_array, get_maze
from pclast_lite.envs.observation import GRID_SIZE, render_observations

RENDER_SIZE = 400
"""Side in pixels of the ``rgb_array`` frame."""

__all__ = [
    "DEFAULT_MAX_EPISODE_STEPS",
    "DENSE_BANDS",
    "RENDER_SIZE",
    "REWARD_TYPES",
    "SUCCESS_DISTANCE",
    "PointMazeEnv",
    "dense_level",
    "goal_reward",
]


class PointMazeEnv(GoalReachEnv):
    """A point mass in a maze that must reach a goal (:mod:`pclast_lite.envs.goal_reach`)."""

    def __init__(
        self,
        maze: Maze | str = "hallway",
        reward_type: str = "sparse",
        max_episode_steps: int = DEFAULT_MAX_EPISODE_STEPS,
        render_mode: str | None = None,
    ) -> None:
        """Build the environment for ``maze`` (a :class:`Maze` or a preset name)."""
        self.maze = get_maze(maze)
        image = spaces.Box(0, 1, shape=(1, GRID_SIZE, GRID_SIZE), dtype=np.uint8)
        super().__init__(image, reward_type, max_episode_steps, render_mode)
        self._background: np.ndarray | None = None
        self._pixel_centres: np.ndarray | None = None

    @property
    def goal_image(self) -> np.ndarray:
        """The goal as an observation image, shape ``(1, 100, 100)``."""
        return render_observations(self._goal)[0]

    def _sample_state(self) -> np.ndarray:
        return self.maze.sample_free(self.np_random, 1)[0]

    def _check_state(self, value: Any, what: str) -> np.ndarray:
        point = as_real_array(value, (2,), f"{what} (x, y)")
        if not self.maze.is_free(point)[0]:
            raise ValueError(
                f"{what} {tuple(point.tolist())} is inside a wall or outside the unit square; "
                f"it must be a free position of maze {self.maze.name!r}"
            )
        return point

    def _place(self, state: np.ndarray) -> None:
        self._position = state

    def _place_goal(self, state: np.ndarray) -> None:
        self._goal = state

    def _move(self, action: np.ndarray) -> None:
        # The position is always free here, so the checked Maze.step is not needed.
        self._position = np.array(self.maze._step(*self._position, *action))

    def _image(self) -> np.ndarray:
        return render_observations(self._position)[0]

    def render(self) -> np.ndarray | None:
        """An ``RGB`` frame (400x400): walls black, agent blue, goal red with its success circle."""
        if self.render_mode != "rgb_array":
            return None
        if self._background is None:
            centres = (np.arange(RENDER_SIZE) + 0.5) / RENDER_SIZE
            xs, ys = np.meshgrid(centres, centres[::-1])
            points = np.stack([xs.ravel(), ys.ravel()], axis=1)
            wall = self.maze.wall_distance(points) <= self.maze.radius
            frame = np.full((RENDER_SIZE * RENDER_SIZE, 3), 255, dtype=np.uint8)
            frame[wall] = (30, 30, 30)
            self._background = frame.reshape(RENDER_SIZE, RENDER_SIZE, 3)
            self._pixel_centres = np.stack([xs, ys], axis=-1)
        frame = self._background.copy()
        to_goal = np.linalg.norm(self._pixel_centres - self._goal, axis=-1)
        ring = np.abs(to_goal - SUCCESS_DISTANCE) < 1.5 / RENDER_SIZE
        frame[ring] = (220, 40, 40)
        frame[to_goal < 0.012] = (220, 40, 40)
        to_agent = np.linalg.norm(self._pixel_centres - self._position, axis=-1)
        frame[to_agent < 0.012] = (40, 90, 220)
        return frame
