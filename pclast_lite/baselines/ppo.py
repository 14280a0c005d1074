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

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from pclast_lite.baselines.agent import CurveCallback, LearningCurve, Policy, checkpoints, learn
from pclast_lite.baselines.features import PairIndexExtractor, PixelAdam
from pclast_lite.baselines.goal_env import PairIndexEnv
from pclast_lite.config import PPOConfig
from pclast_lite.device import DEVICE, with_threads
from pclast_lite.envs.maze import Maze
from pclast_lite.harness import EvaluationSet


def ppo_policy(model: PPO) -> Policy:
    """The deterministic policy (the Gaussian's mean) of a trained PPO model."""

    def policy(current: int, goal: int) -> np.ndarray:
        action, _ = model.predict(np.array([current, goal], np.float32), deterministic=True)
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
    envs = DummyVecEnv(
        [
            lambda: PairIndexEnv(maze, reward_type, config.episode_steps)
            for _ in range(config.n_envs)
        ]
    )
    hidden = config.hidden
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
        policy_kwargs={
            "features_extractor_class": PairIndexExtractor,
            "features_extractor_kwargs": {"table": table, "hidden": hidden},
            # Image features are already one hidden layer (the lookup plus ReLU).
            "net_arch": [hidden] if table is None else [hidden, hidden],
            "activation_fn": torch.nn.ReLU,
            # The image rows' first layer has 5M weights; PixelAdam updates only the rows of the
            # pixels in each minibatch. eps is stable-baselines3's PPO default.
            "optimizer_class": PixelAdam,
            "optimizer_kwargs": {"eps": 1e-5},
        },
    )
    rollout = config.n_envs * config.n_steps
    total = -(-steps // rollout) * rollout
    curve = LearningCurve()
    # The last mark is measured after learn() returns: the callback runs before each update.
    marks = checkpoints(total, config.curve_points)[:-1]
    learn(model, total, CurveCallback(marks, curve, pairs, ppo_policy), "PPO")
    curve.record(model.num_timesteps, ppo_policy(model), pairs)
    return ppo_policy(model), curve, int(model.num_timesteps)


def ppo_steps(table: np.ndarray | None, config: PPOConfig) -> int:
    """The paper's budget: ``image_steps`` for image inputs, else ``representation_steps``."""
    return config.image_steps if table is None else config.representation_steps
