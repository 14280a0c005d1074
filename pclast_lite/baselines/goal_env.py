"""The mazes as the model-free baselines train in them.

Both environments wrap :class:`~pclast_lite.envs.PointMazeEnv` (same dynamics, same uniform
start and goal sampling, same success radius) and differ only in what the agent sees and earns:

* :class:`PairIndexEnv` (PPO): the observation is ``[current pixel, goal pixel]``, from which
  the policy network builds its features (:mod:`pclast_lite.baselines.features`); the reward is
  the maze's sparse or dense reward and an episode ends at the goal.
* :class:`LatentGoalEnv` (RIG): a goal dictionary for hindsight relabelling, with the reward
  ``−‖z(x) − z(x_goal)‖`` in a representation ``z`` and no external signal, so an episode always
  runs its full length (Nair et al., 2018).

Actions are in ``[-1, 1]²`` and scaled to the maze's ``[-0.2, 0.2]²``, the range
stable-baselines3's policies expect.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pclast_lite.baselines.features import PIXELS, check_table, pixel_positions, position_index
from pclast_lite.envs.maze import MAX_ACTION, Maze
from pclast_lite.envs.point_maze import PointMazeEnv


def _index_space() -> spaces.Box:
    return spaces.Box(0.0, float(PIXELS - 1), shape=(1,), dtype=np.float32)


def _action_space() -> spaces.Box:
    # One space per environment: seeding one must not reseed another.
    return spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)


def scaled_action(action: Any) -> np.ndarray:
    """An action of ``[-1, 1]²`` (clipped) in the environments' units, ``[-0.2, 0.2]²``."""
    return np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0) * MAX_ACTION


class PairIndexEnv(gym.Env):
    """Goal-conditioned maze with observation ``[current pixel, goal pixel]`` (float32)."""

    def __init__(self, maze: Maze, reward_type: str, episode_steps: int) -> None:
        self.maze_env = PointMazeEnv(maze, reward_type, max_episode_steps=episode_steps)
        self.observation_space = spaces.Box(0.0, float(PIXELS - 1), shape=(2,), dtype=np.float32)
        self.action_space = _action_space()

    def _observe(self) -> np.ndarray:
        env = self.maze_env
        return np.array([position_index(env.position), position_index(env.goal)], np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw a start and a goal (or take them from ``options``) as the maze env does."""
        super().reset(seed=seed)
        _, info = self.maze_env.reset(seed=seed, options=options)
        return self._observe(), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Move by ``0.2 · action``; reward, termination and truncation are the maze env's."""
        _, reward, terminated, truncated, info = self.maze_env.step(scaled_action(action))
        return self._observe(), reward, terminated, truncated, info


class LatentGoalEnv(gym.Env):
    """Reward-free goal-conditioned maze for RIG with hindsight goals.

    Observation, achieved goal and desired goal are pixel indices ``(1,)``; ``table`` ``(10000, d)``
    is the representation ``z`` in which :meth:`compute_reward` measures ``−‖z_a − z_d‖``, in
    units of the mean distance between two random free pixels, so that every representation
    pays rewards of the same scale whatever its dimension. ``info["is_success"]`` reports the
    true success for logging only; it never ends an episode.
    """

    def __init__(self, maze: Maze, table: np.ndarray, episode_steps: int) -> None:
        table = check_table(table).astype(np.float64)
        if not isinstance(episode_steps, int) or episode_steps < 1:
            raise ValueError(f"episode_steps must be a positive int; got {episode_steps!r}")
        self.episode_steps = episode_steps
        # The maze env's own truncation is pushed out of the way: this class counts the steps.
        self.maze_env = PointMazeEnv(maze, "sparse", max_episode_steps=10**9)
        free = np.flatnonzero(self.maze_env.maze.is_free(pixel_positions()))
        pairs = np.random.default_rng(0).choice(free, size=(2, 4096))
        scale = float(np.linalg.norm(table[pairs[0]] - table[pairs[1]], axis=1).mean())
        if not scale > 0:
            raise ValueError("the representation is constant over the maze; it gives no reward")
        self.table = table / scale
        self.observation_space = spaces.Dict(
            {
                "observation": _index_space(),
                "achieved_goal": _index_space(),
                "desired_goal": _index_space(),
            }
        )
        self.action_space = _action_space()
        self._steps = 0

    def _observe(self) -> dict[str, np.ndarray]:
        here = np.array([position_index(self.maze_env.position)], np.float32)
        goal = np.array([position_index(self.maze_env.goal)], np.float32)
        return {"observation": here, "achieved_goal": here.copy(), "desired_goal": goal}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Draw a start and a goal (or take them from ``options``) as the maze env does."""
        super().reset(seed=seed)
        _, info = self.maze_env.reset(seed=seed, options=options)
        self._steps = 0
        return self._observe(), info

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Move by ``0.2 · action``; reward the latent distance; never end before the step limit."""
        _, _, _, _, info = self.maze_env.step(scaled_action(action))
        self._steps += 1
        observation = self._observe()
        reward = float(
            self.compute_reward(observation["achieved_goal"], observation["desired_goal"], info)
        )
        return observation, reward, False, self._steps >= self.episode_steps, info

    def compute_reward(self, achieved_goal: Any, desired_goal: Any, info: Any) -> np.ndarray:
        """``−‖z(achieved) − z(desired)‖`` for index arrays ``(..., 1)``, as HER calls it."""
        achieved = np.rint(np.asarray(achieved_goal)).astype(np.int64)[..., 0]
        desired = np.rint(np.asarray(desired_goal)).astype(np.int64)[..., 0]
        return -np.linalg.norm(self.table[achieved] - self.table[desired], axis=-1)
