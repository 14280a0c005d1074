"""The model-free rows of Table 1 on the planar arm (notebook 08's Sawyer-Reach stand-in).

On a maze an observation is one lit pixel, so the baselines pass pixel indices around and look
features up in per-pixel tables (:mod:`pclast_lite.baselines.features`). The arm's observation is an
RGB scene whose pixels all depend on the pose, so here every baseline sees a vector computed from
the image itself, by one of Table 1's four inputs (:mod:`pclast_lite.baselines.arm_inputs`):

* ``image``: the image average-pooled by 4 (3 × 21 × 21 = 1323 values, the fine grid of φ's
  :class:`~pclast_lite.representation.encoders.PooledEncoder`), read by a first layer the learner
  trains, as the mazes' image rows learn theirs on the raw one-hot image. A layer on the full 21,168
  values would cost 16 times as much per update;
* ``acro``: φ(x) and ``pclast``: ψ(φ(x)) of the arm's model (:func:`arm_model
  <pclast_lite.representation.training.arm_model>`, the model of the planner rows);
* ``vae``: the posterior mean of RIG's VAE fitted to the walk's pooled images.

Each is standardised on the walk's images (:class:`~pclast_lite.baselines.features.Standardiser`).
The learners are the mazes': PPO on :class:`ArmPairEnv` (``[input(x), input(x_goal)]`` and the arm's
dense or sparse reward), CQL on the walk with one feature row per walk state, RIG's SAC with
hindsight goals on :class:`ArmLatentGoalEnv`. All are scored by the harness on notebook 08's start
and goal poses (:func:`arm_pairs <pclast_lite.evaluation.harness.arm_pairs>`), the pairs of the
planner rows, with the same budgets and success radius.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from pclast_lite.baselines.agent import CURVE_PAIRS, LearningCurve, Policy, Scorer
from pclast_lite.baselines.arm_inputs import ArmInputs, arm_inputs
from pclast_lite.baselines.cql import RelabelledWalk, train_cql
from pclast_lite.baselines.goal_env import scaled_action
from pclast_lite.baselines.ppo import fit_ppo
from pclast_lite.baselines.rig import fit_rig
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.device import with_threads
from pclast_lite.core.seeding import seed_everything
from pclast_lite.data.arm import ArmDataset
from pclast_lite.envs.arm_reach import ArmReachEnv
from pclast_lite.evaluation.harness import EvaluationSet, arm_env, arm_pairs


def _vector_space(dim: int) -> spaces.Box:
    return spaces.Box(-np.inf, np.inf, shape=(dim,), dtype=np.float32)


class ArmPairEnv(gym.Env):
    """The arm for PPO: observation ``[input(x), input(x_goal)]`` (float32), actions in
    ``[-1, 1]²`` scaled to ``[-0.2, 0.2]²``; reward, termination and truncation are
    :class:`~pclast_lite.envs.arm_reach.ArmReachEnv`'s."""

    def __init__(
        self,
        inputs: ArmInputs,
        reward_type: str,
        episode_steps: int,
        obstacles: tuple[tuple[float, float, float, float], ...] = (),
    ) -> None:
        self.inputs = inputs
        self.arm_env = ArmReachEnv(reward_type, episode_steps, obstacles=obstacles)
        self.observation_space = _vector_space(2 * inputs.dim)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._goal = np.zeros(inputs.dim, np.float32)

    def _observe(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate([self.inputs(observation["observation"][None])[0], self._goal])

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw start and goal poses (or take them from ``options``) as the arm env does."""
        super().reset(seed=seed)
        observation, info = self.arm_env.reset(seed=seed, options=options)
        self._goal = self.inputs(info["goal_image"][None])[0]
        return self._observe(observation), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Move the end-effector by ``0.1 · action`` (the arm's ``0.5 · 0.2 · action``)."""
        observation, reward, terminated, truncated, info = self.arm_env.step(scaled_action(action))
        return self._observe(observation), reward, terminated, truncated, info


class ArmLatentGoalEnv(gym.Env):
    """The arm for RIG: observation, achieved and desired goal are inputs ``(d,)``; the reward is
    ``−‖z_a − z_d‖`` in units of the mean distance between two random walk states, with no
    external signal, so an episode always runs ``episode_steps`` steps (as
    :class:`~pclast_lite.baselines.goal_env.LatentGoalEnv` on the mazes)."""

    def __init__(
        self,
        inputs: ArmInputs,
        episode_steps: int,
        obstacles: tuple[tuple[float, float, float, float], ...] = (),
    ) -> None:
        if not isinstance(episode_steps, int) or episode_steps < 1:
            raise ValueError(f"episode_steps must be a positive int; got {episode_steps!r}")
        self.inputs = inputs
        self.episode_steps = episode_steps
        # The arm env's own truncation is pushed out of the way: this class counts the steps.
        self.arm_env = ArmReachEnv("sparse", 10**9, obstacles=obstacles)
        vector = _vector_space(inputs.dim)
        self.observation_space = spaces.Dict(
            {"observation": vector, "achieved_goal": vector, "desired_goal": vector}
        )
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._goal = np.zeros(inputs.dim, np.float32)
        self._steps = 0

    def _observe(self, observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        here = self.inputs(observation["observation"][None])[0]
        return {
            "observation": here,
            "achieved_goal": here.copy(),
            "desired_goal": self._goal.copy(),
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Draw start and goal poses (or take them from ``options``) as the arm env does."""
        super().reset(seed=seed)
        observation, info = self.arm_env.reset(seed=seed, options=options)
        self._goal = self.inputs(info["goal_image"][None])[0]
        self._steps = 0
        return self._observe(observation), info

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Move by ``0.1 · action``; reward the input distance; never end before the step limit."""
        observation, _, _, _, info = self.arm_env.step(scaled_action(action))
        self._steps += 1
        seen = self._observe(observation)
        reward = float(self.compute_reward(seen["achieved_goal"], seen["desired_goal"], info))
        return seen, reward, False, self._steps >= self.episode_steps, info

    def compute_reward(self, achieved_goal: Any, desired_goal: Any, info: Any) -> np.ndarray:
        """``−‖achieved − desired‖ / mean distance`` for input arrays ``(..., d)``, as HER calls
        it."""
        gap = np.asarray(achieved_goal, np.float64) - np.asarray(desired_goal, np.float64)
        return -np.linalg.norm(gap, axis=-1) / self.inputs.mean_distance


class LinearPairExtractor(BaseFeaturesExtractor):
    """stable-baselines3 features extractor for the ``image`` input: ``ReLU(W [x, x_goal] + b)``,
    the first hidden layer, shared by the policy and the value network as on the mazes."""

    def __init__(self, observation_space: spaces.Box, hidden: int) -> None:
        super().__init__(observation_space, hidden)
        self.layer = nn.Linear(int(observation_space.shape[0]), hidden)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        """Features ``(B, hidden)`` of observations ``(B, 2d)``."""
        return torch.relu(self.layer(observations))


class GoalVectorExtractor(BaseFeaturesExtractor):
    """stable-baselines3 features extractor for :class:`ArmLatentGoalEnv`: ``[z, z_goal]``
    (``achieved_goal`` is the observation again and is left out, as on the mazes)."""

    def __init__(self, observation_space: spaces.Dict) -> None:
        dim = int(observation_space["observation"].shape[0])
        super().__init__(observation_space, 2 * dim)

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        """Features ``(B, 2d)``."""
        return torch.cat([observations["observation"], observations["desired_goal"]], dim=1)


def curve_pairs(dataset: ArmDataset, settings: Settings) -> EvaluationSet:
    """The learning-curve poses: :data:`CURVE_PAIRS` pairs drawn with the next pair seed."""
    evaluation = dataclasses.replace(settings.eval, pair_seed=settings.eval.pair_seed + 1)
    config = dataclasses.replace(settings.arm, pairs=CURVE_PAIRS)
    return arm_pairs(dataset.arm, config, dataclasses.replace(settings, eval=evaluation))


@with_threads
def _fit_arm_ppo(
    inputs: ArmInputs,
    reward: str,
    obstacles: Any,
    settings: Settings,
    seed: int,
    score: Scorer,
) -> tuple[Policy, LearningCurve, int]:
    """PPO on the arm reading ``inputs`` with ``reward``: the policy, its curve, its steps."""
    config = settings.ppo
    hidden = config.hidden
    steps = config.image_steps if inputs.learned else config.representation_steps
    kwargs: dict[str, Any] = {"net_arch": [hidden, hidden]}
    if inputs.learned:
        # The learned layer is the first hidden layer, as for the mazes' image rows.
        kwargs = {
            "features_extractor_class": LinearPairExtractor,
            "features_extractor_kwargs": {"hidden": hidden},
            "net_arch": [hidden],
        }
    return fit_ppo(
        lambda: ArmPairEnv(inputs, reward, config.episode_steps, obstacles),
        kwargs,
        steps,
        config,
        seed,
        score,
    )


def train_arm_baseline(
    method: str,
    representation: str,
    reward: str,
    dataset: ArmDataset,
    settings: Settings,
    seed: int,
) -> tuple[Policy, ArmInputs, LearningCurve, dict[str, Any]]:
    """Train one Table 1 row on the arm: the policy, the inputs it reads, its learning curve
    (on :func:`curve_pairs`) and what the learner recorded (steps, losses)."""
    seed_everything(seed)
    inputs, extra = arm_inputs(representation, dataset, settings, seed)
    score = Scorer(curve_pairs(dataset, settings), inputs, arm_env)
    obstacles = dataset.arm.obstacles
    if method == "ppo":
        policy, curve, extra["env_steps"] = _fit_arm_ppo(
            inputs, reward, obstacles, settings, seed, score
        )
    elif method == "cql":
        walk = RelabelledWalk(dataset, settings.cql, index=np.arange(len(dataset.states)))
        policy, curve, extra["losses"] = train_cql(
            dataset,
            inputs.walk_rows(dataset),
            settings.cql,
            seed,
            score,
            walk=walk,
            learned=inputs.learned,
        )
    elif method == "rig":
        config = settings.rig
        env = ArmLatentGoalEnv(inputs, config.episode_steps, obstacles)
        policy, curve = fit_rig(
            env, {"features_extractor_class": GoalVectorExtractor}, config, seed, score
        )
        extra["env_steps"] = config.env_steps
    else:
        raise ValueError(f"method must be ppo, cql or rig; got {method!r}")
    return policy, inputs, curve, extra
