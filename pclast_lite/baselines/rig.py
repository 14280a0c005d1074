"""RL with Imagined Goals (Nair et al., 2018) in a VAE, ACRO or PCLaSt latent space (paper §4.2).

RIG needs no reward from the environment: it rewards ``−‖z(x) − z(x_goal)‖`` in a learned
representation ``z`` and relabels goals in hindsight with states the agent reached later in the
episode (HER's ``future`` strategy), so every episode teaches something. The learner is
stable-baselines3's SAC with its ``HerReplayBuffer`` on
:class:`~pclast_lite.baselines.goal_env.LatentGoalEnv`; ``z`` is the VAE of
:mod:`pclast_lite.baselines.vae` for the RIG row, or the frozen ACRO or PCLaSt table.
Success is never seen in training; it is measured by the harness as for every other row.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3 import SAC, HerReplayBuffer

from pclast_lite.baselines.agent import (
    CurveCallback,
    LearningCurve,
    Policy,
    Scorer,
    checkpoints,
    learn,
)
from pclast_lite.baselines.features import GoalDictExtractor
from pclast_lite.baselines.goal_env import LatentGoalEnv
from pclast_lite.core.config.baselines import RIGConfig
from pclast_lite.core.device import DEVICE, with_threads
from pclast_lite.envs.maze import Maze
from pclast_lite.evaluation.harness import EvaluationSet


def sac_policy(model: SAC) -> Policy:
    """The deterministic policy (the squashed Gaussian's mean) of a trained SAC model."""

    def policy(current: Any, goal: Any) -> np.ndarray:
        here = np.atleast_1d(np.asarray(current, np.float32))
        observation = {
            "observation": here,
            "achieved_goal": here,
            "desired_goal": np.atleast_1d(np.asarray(goal, np.float32)),
        }
        action, _ = model.predict(observation, deterministic=True)
        return action

    return policy


@with_threads
def train_rig(
    maze: Maze, table: np.ndarray, config: RIGConfig, seed: int, pairs: EvaluationSet
) -> tuple[Policy, LearningCurve]:
    """Train SAC with hindsight goals for ``config.env_steps`` steps in the latent ``table``."""
    env = LatentGoalEnv(maze, table, config.episode_steps)
    extractor = {
        "features_extractor_class": GoalDictExtractor,
        "features_extractor_kwargs": {"table": table},
    }
    return fit_rig(env, extractor, config, seed, Scorer(pairs))


def fit_rig(
    env: gym.Env, extractor: dict[str, Any], config: RIGConfig, seed: int, score: Scorer
) -> tuple[Policy, LearningCurve]:
    """SAC with HER's ``future`` goals on the goal environment ``env`` for ``config.env_steps``
    steps, its networks reading the observations through ``extractor`` (stable-baselines3's
    ``features_extractor_*`` policy arguments); the curve is ``score`` at the checkpoints.
    :func:`train_rig` is the mazes' use of it."""
    model = SAC(
        "MultiInputPolicy",
        env,
        learning_rate=config.learning_rate,
        learning_starts=config.learning_starts,
        train_freq=config.update_every,
        batch_size=config.batch_size,
        gamma=config.gamma,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={
            "n_sampled_goal": config.relabelled_goals,
            "goal_selection_strategy": "future",
        },
        policy_kwargs={**extractor, "net_arch": [config.hidden, config.hidden]},
        seed=seed,
        device=DEVICE,
    )
    curve = LearningCurve()
    # The last mark is measured after learn() returns: the callback runs before each update.
    marks = checkpoints(config.env_steps, config.curve_points)[:-1]
    learn(model, config.env_steps, CurveCallback(marks, curve, score, sac_policy), "RIG")
    curve.record(model.num_timesteps, sac_policy(model), score)
    return sac_policy(model), curve
