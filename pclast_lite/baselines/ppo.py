"""Goal-conditioned PPO (Schulman et al., 2017) with image, ACRO or PCLaSt inputs (paper §4.2).

The policy and value networks see the current and the goal observation. With ``image`` inputs
the first layer is learned on the raw one-hot images (``W_c x + W_g x_goal``, by lookup); with
``acro`` or ``pclast`` the frozen representation of both is concatenated. Either way the
networks have two hidden layers of ``hidden`` units: for images the first is that learned
layer, for a representation both follow the concatenation. Training runs stable-baselines3's PPO on
:class:`~pclast_lite.baselines.goal_env.PairIndexEnv` for ``image_steps`` (paper: 1M) or
``representation_steps`` (paper: 100K) environment steps, with the maze's sparse or dense reward.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from pclast_lite.baselines.agent import (
    CurveCallback,
    LearningCurve,
    Policy,
    Scorer,
    checkpoints,
    learn,
)
from pclast_lite.baselines.features import PairIndexExtractor, PixelAdam
from pclast_lite.baselines.goal_env import PairIndexEnv
from pclast_lite.core.config.baselines import PPOConfig
from pclast_lite.core.device import DEVICE, with_threads
from pclast_lite.envs.maze import Maze
from pclast_lite.evaluation.harness import EvaluationSet


def ppo_policy(model: PPO) -> Policy:
    """The deterministic policy (the Gaussian's mean) of a trained PPO model."""

    def policy(current: Any, goal: Any) -> np.ndarray:
        observation = np.concatenate([np.atleast_1d(current), np.atleast_1d(goal)])
        action, _ = model.predict(observation.astype(np.float32), deterministic=True)
        return action

    return policy


@with_threads
def train_ppo(
    maze: Maze,
    table: np.ndarray | None,
    reward_type: str,
    steps: int,
    config: PPOConfig,
    seed: int,
    pairs: EvaluationSet,
) -> tuple[Policy, LearningCurve, int]:
    """Train PPO for ``steps`` environment steps; return the policy, its curve and steps done.

    ``table`` is the frozen representation ``(10000, d)`` or ``None`` for image inputs; the curve
    is measured on ``pairs`` at ``config.curve_points`` checkpoints. stable-baselines3 collects
    whole rollouts, so the steps done are ``steps`` rounded up to ``n_envs · n_steps``.
    """
    hidden = config.hidden
    policy_kwargs = {
        "features_extractor_class": PairIndexExtractor,
        "features_extractor_kwargs": {"table": table, "hidden": hidden},
        # Image features are already one hidden layer (the lookup plus ReLU).
        "net_arch": [hidden] if table is None else [hidden, hidden],
        # The image rows' first layer has 5M weights; PixelAdam updates only the rows of the
        # pixels in each minibatch.
        "optimizer_class": PixelAdam,
    }
    return fit_ppo(
        lambda: PairIndexEnv(maze, reward_type, config.episode_steps),
        policy_kwargs,
        steps,
        config,
        seed,
        Scorer(pairs),
    )


def fit_ppo(
    make_env: Callable[[], gym.Env],
    policy_kwargs: dict[str, Any],
    steps: int,
    config: PPOConfig,
    seed: int,
    score: Scorer,
) -> tuple[Policy, LearningCurve, int]:
    """PPO on ``config.n_envs`` copies of ``make_env()`` with ReLU networks and
    ``policy_kwargs`` (features extractor, ``net_arch``, optimizer); the curve is ``score`` at
    ``config.curve_points`` checkpoints. :func:`train_ppo` is the mazes' use of it."""
    envs = DummyVecEnv([make_env for _ in range(config.n_envs)])
    # eps is stable-baselines3's PPO default.
    kwargs = {"activation_fn": torch.nn.ReLU, "optimizer_kwargs": {"eps": 1e-5}, **policy_kwargs}
    model = PPO(
        "MlpPolicy",
        envs,
        learning_rate=config.learning_rate,
        n_steps=config.n_steps,
        batch_size=config.batch_size,
        n_epochs=config.epochs,
        gamma=config.gamma,
        seed=seed,
        device=DEVICE,
        policy_kwargs=kwargs,
    )
    rollout = config.n_envs * config.n_steps
    total = -(-steps // rollout) * rollout
    curve = LearningCurve()
    # The last mark is measured after learn() returns: the callback runs before each update.
    marks = checkpoints(total, config.curve_points)[:-1]
    learn(model, total, CurveCallback(marks, curve, score, ppo_policy), "PPO")
    curve.record(model.num_timesteps, ppo_policy(model), score)
    return ppo_policy(model), curve, int(model.num_timesteps)


def ppo_steps(table: np.ndarray | None, config: PPOConfig) -> int:
    """The paper's budget: ``image_steps`` for image inputs, else ``representation_steps``."""
    return config.image_steps if table is None else config.representation_steps
