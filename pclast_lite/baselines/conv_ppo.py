"""Goal-conditioned PPO that reads images through a convolutional network (paper §4.2's image rows,
as the paper's PPO reads them).

Table 1's image rows give PPO a learned linear first layer: on a maze a lookup of the lit pixel
(:mod:`pclast_lite.baselines.ppo`), on the arm a layer on the image average-pooled by 4
(:mod:`pclast_lite.baselines.arm`). Here the policy and the value network share
stable-baselines3's ``NatureCNN`` (Mnih et al., 2015: convolutions 8 × 8 / 4, 4 × 4 / 2 and
3 × 3 / 1 with 32, 64 and 64 channels, then 512 units), stable-baselines3's ``CnnPolicy``, over
the current and the goal image stacked along the channels:

* on a maze, the two 100 × 100 one-hot images (2 channels, :class:`MazeImagePairEnv`);
* on the arm, the two 84 × 84 RGB images (6 channels, :class:`ArmImagePairEnv`).

Rewards, actions and episodes are those of the Table 1 rows (:class:`~pclast_lite.baselines.
goal_env.PairIndexEnv`, :class:`~pclast_lite.baselines.arm.ArmPairEnv`), and so are PPO's
hyperparameters (``PPOConfig``); only the encoder differs. :func:`fit_conv_ppo` trains it and
returns a policy that the harness scores through :func:`image_observer`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.torch_layers import NatureCNN

from pclast_lite.baselines.agent import LearningCurve, Observe, Policy, Scorer
from pclast_lite.baselines.goal_env import PairIndexEnv, scaled_action
from pclast_lite.baselines.ppo import fit_ppo
from pclast_lite.core.config.baselines import PPOConfig
from pclast_lite.core.device import with_threads
from pclast_lite.envs.arm import IMAGE_SIZE as ARM_SIDE
from pclast_lite.envs.arm_reach import ArmReachEnv
from pclast_lite.envs.maze import Maze
from pclast_lite.envs.observation import GRID_SIZE, render_observations


def _image_space(channels: int, side: int) -> spaces.Box:
    return spaces.Box(0, 255, shape=(channels, side, side), dtype=np.uint8)


class MazeImagePairEnv(gym.Env):
    """A maze for the convolutional PPO: observation ``(2, 100, 100)`` ``uint8``, the current and
    the goal one-hot image; actions, reward and episodes are :class:`PairIndexEnv`'s."""

    def __init__(self, maze: Maze, reward_type: str, episode_steps: int) -> None:
        self.pair_env = PairIndexEnv(maze, reward_type, episode_steps)
        self.observation_space = _image_space(2, GRID_SIZE)
        self.action_space = self.pair_env.action_space

    def _images(self) -> np.ndarray:
        # The renderer the harness's images come from, so the policy sees what training showed.
        maze_env = self.pair_env.maze_env
        images = render_observations(np.stack([maze_env.position, maze_env.goal]))
        return images[:, 0] * np.uint8(255)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw a start and a goal (or take them from ``options``) as the maze env does."""
        super().reset(seed=seed)
        _, info = self.pair_env.reset(seed=seed, options=options)
        return self._images(), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Move by ``0.2 · action``, as :class:`PairIndexEnv`."""
        _, reward, terminated, truncated, info = self.pair_env.step(action)
        return self._images(), reward, terminated, truncated, info


class ArmImagePairEnv(gym.Env):
    """The arm for the convolutional PPO: observation ``(6, 84, 84)`` ``uint8``, the current and
    the goal RGB image; actions, reward and episodes are :class:`ArmPairEnv`'s."""

    def __init__(
        self,
        reward_type: str,
        episode_steps: int,
        obstacles: tuple[tuple[float, float, float, float], ...] = (),
    ) -> None:
        self.arm_env = ArmReachEnv(reward_type, episode_steps, obstacles=obstacles)
        self.observation_space = _image_space(6, ARM_SIDE)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._goal = np.zeros((3, ARM_SIDE, ARM_SIDE), np.uint8)

    def _observe(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate([observation["observation"], self._goal])

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw start and goal poses (or take them from ``options``) as the arm env does."""
        super().reset(seed=seed)
        observation, info = self.arm_env.reset(seed=seed, options=options)
        self._goal = np.asarray(info["goal_image"], np.uint8)
        return self._observe(observation), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Move the end-effector by ``0.1 · action``, as :class:`ArmPairEnv`."""
        observation, reward, terminated, truncated, info = self.arm_env.step(scaled_action(action))
        return self._observe(observation), reward, terminated, truncated, info


def image_observer(arm: bool) -> Observe:
    """What the convolutional policy reads of the harness's images: the arm's ``uint8`` RGB
    images as they are, a maze's 0/1 images ``(n, 1, 100, 100)`` scaled to 0/255, as its
    environment shows them; any other image is a ValueError (a silent cast would feed the CNN
    zeros or wrapped values)."""

    def observe(images: np.ndarray) -> np.ndarray:
        images = np.asarray(images)
        if arm:
            if images.dtype != np.uint8:
                raise ValueError(f"the arm's images must be uint8 RGB; got {images.dtype}")
            return images
        if not np.isin(images, (0, 1)).all():
            raise ValueError("a maze's images must be one-hot 0/1 images")
        return (images * 255).astype(np.uint8)

    return observe


@with_threads
def fit_conv_ppo(
    make_env: Callable[[], gym.Env], steps: int, config: PPOConfig, seed: int, score: Scorer
) -> tuple[Policy, LearningCurve, int]:
    """PPO with the ``NatureCNN`` encoder on ``make_env()`` (a :class:`MazeImagePairEnv` or an
    :class:`ArmImagePairEnv`) for ``steps`` environment steps: the policy, its curve on
    ``score``'s pairs and the steps done. The policy and value heads are linear on the CNN's 512
    features, as in stable-baselines3's ``CnnPolicy``."""
    if not isinstance(steps, int) or steps < 1:
        raise ValueError(f"steps must be a positive int; got {steps!r}")
    kwargs = {"features_extractor_class": NatureCNN, "net_arch": []}
    return fit_ppo(make_env, kwargs, steps, config, seed, score)
