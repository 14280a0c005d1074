"""The model-free rows of Table 1 on the planar arm (notebook 08's Sawyer-Reach stand-in).

On a maze an observation is one lit pixel, so the baselines pass pixel indices around and look
features up in per-pixel tables (:mod:`pclast_lite.baselines.features`). The arm's observation
is an RGB scene whose pixels all depend on the pose, so here every baseline sees a vector
computed from the image itself, by one of Table 1's four inputs (:class:`ArmInputs`):

* ``image``: the image average-pooled by 4 (:func:`pooled_pixels`: 3 × 21 × 21 = 1323 values,
  the fine grid of φ's :class:`~pclast_lite.representation.networks.PooledEncoder`), read by a first
  layer the learner trains, as the mazes' image rows learn theirs on the raw one-hot image. A layer
  on the full 21,168 values would cost 16 times as much per update;
* ``acro``: φ(x) and ``pclast``: ψ(φ(x)) of the arm's model (:func:`arm_model
  <pclast_lite.representation.training.arm_model>`, the model of the planner rows);
* ``vae``: the posterior mean of RIG's VAE (:class:`ArmVAE`) fitted to the walk's pooled images.

Each is standardised on the walk's images (:class:`~pclast_lite.baselines.features.Standardiser`).
The learners are the mazes': PPO on :class:`ArmPairEnv` (``[input(x), input(x_goal)]`` and the
arm's dense or sparse reward), CQL on the walk with one feature row per walk state, RIG's SAC
with hindsight goals on :class:`ArmLatentGoalEnv`. All are scored by the harness on notebook
08's start and goal poses (:func:`arm_pairs
<pclast_lite.evaluation.harness.arm_pairs>`), the pairs of the planner rows, with the same
budgets and success radius.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn
from torch.nn import functional as F

from pclast_lite.baselines.agent import CURVE_PAIRS, LearningCurve, Policy, Scorer
from pclast_lite.baselines.cql import RelabelledWalk, train_cql
from pclast_lite.baselines.features import Standardiser
from pclast_lite.baselines.goal_env import scaled_action
from pclast_lite.baselines.ppo import fit_ppo
from pclast_lite.baselines.rig import fit_rig
from pclast_lite.baselines.vae import sample_and_kl
from pclast_lite.core.config.baselines import RIGConfig
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.device import DEVICE, with_threads
from pclast_lite.core.progress import progress
from pclast_lite.core.seeding import seed_everything
from pclast_lite.data.arm import ArmDataset
from pclast_lite.envs.arm import IMAGE_SIZE
from pclast_lite.envs.arm_reach import ArmReachEnv
from pclast_lite.evaluation.harness import EvaluationSet, arm_env, arm_pairs
from pclast_lite.representation.training import arm_model

POOL = 4
"""Side of the pixel blocks the ``image`` input averages (84 → 21)."""

POOLED_DIM = 3 * (IMAGE_SIZE // POOL) ** 2
"""Length of the ``image`` input: 1323."""

STANDARDISE_STATES = 20_000
"""Walk states (at most) whose inputs fix each input's standardisation and RIG's reward scale."""

VAE_STATES = 100_000
"""Walk states (at most) whose pooled images the VAE is fitted to."""

BATCH = 4096
"""Images rendered and encoded at a time."""


def pooled_pixels(images: np.ndarray) -> np.ndarray:
    """``uint8`` images ``(n, 3, 84, 84)`` averaged over 4 × 4 blocks, in ``[0, 1]``:
    ``(n, 1323)`` float32."""
    images = np.asarray(images)
    if images.ndim != 4 or images.shape[1:] != (3, IMAGE_SIZE, IMAGE_SIZE):
        raise ValueError(f"expected arm images (n, 3, 84, 84); got shape {images.shape}")
    pooled = F.avg_pool2d(torch.as_tensor(images).float(), POOL) / 255.0
    return pooled.reshape(len(images), POOLED_DIM).numpy()


def _in_batches(encode: Callable[[np.ndarray], np.ndarray], dataset: ArmDataset, index: np.ndarray):
    parts = [
        encode(dataset.observations(index[i : i + BATCH])) for i in range(0, len(index), BATCH)
    ]
    return np.concatenate(parts).astype(np.float32)


class ArmInputs:
    """What a baseline sees of arm images: one Table 1 input, standardised on the walk.

    ``encode`` maps ``uint8`` images ``(n, 3, 84, 84)`` to raw features ``(n, d)``; calling the
    object returns them standardised, float32. ``learned`` marks the ``image`` input, which the
    learners read through a trained first layer rather than as it is.
    """

    def __init__(
        self,
        representation: str,
        encode: Callable[[np.ndarray], np.ndarray],
        dataset: ArmDataset,
        seed: int,
    ) -> None:
        self.representation = representation
        self.encode = encode
        self.learned = representation == "image"
        rng = np.random.default_rng(seed)
        count = min(STANDARDISE_STATES, len(dataset.states))
        picks = np.sort(rng.choice(len(dataset.states), count, replace=False))
        features = _in_batches(encode, dataset, picks)
        self.standardise = Standardiser(features)
        self.dim = features.shape[1]
        # RIG's reward unit: the mean input distance between two random walk states.
        pairs = rng.integers(0, len(picks), size=(2, 4096))
        scaled = self.standardise(features)
        self.mean_distance = float(
            np.linalg.norm(scaled[pairs[0]] - scaled[pairs[1]], axis=1).mean()
        )
        if not self.mean_distance > 0:
            raise ValueError(f"the {representation} input is constant over the walk")

    def __call__(self, images: np.ndarray) -> np.ndarray:
        """Standardised inputs ``(n, d)`` of images ``(n, 3, 84, 84)``."""
        return self.standardise(self.encode(np.asarray(images)))

    def walk_rows(self, dataset: ArmDataset) -> np.ndarray:
        """The inputs of every walk state, ``(len(dataset) + 1, d)``: CQL's feature table."""
        return _in_batches(self, dataset, np.arange(len(dataset.states)))


class ArmVAE(nn.Module):
    """RIG's VAE on the arm's pooled images: an MLP encoder to a diagonal Gaussian ``q(z | x)``
    and an MLP decoder to the mean of a unit-variance Gaussian ``p(x | z)`` over the 1323
    standardised pooled pixels; the loss is ``−log p(x | z) + β · KL(q ‖ N(0, I))``."""

    def __init__(self, latent: int, hidden: int) -> None:
        super().__init__()
        self.encoder = nn.Sequential(
            nn.Linear(POOLED_DIM, hidden), nn.LeakyReLU(), nn.Linear(hidden, 2 * latent)
        )
        self.decoder = nn.Sequential(
            nn.Linear(latent, hidden), nn.ReLU(), nn.Linear(hidden, POOLED_DIM)
        )

    def posterior(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and log-variance ``(B, latent)`` of ``q(z | x)`` for inputs ``(B, 1323)``."""
        mean, log_var = self.encoder(x).chunk(2, dim=1)
        return mean, log_var.clamp(-10.0, 10.0)

    def loss(self, x: torch.Tensor, beta: float) -> tuple[torch.Tensor, dict[str, float]]:
        """The β-weighted negative ELBO (nats, without the constant) averaged over the batch."""
        z, kl = sample_and_kl(*self.posterior(x))
        reconstruction = 0.5 * ((self.decoder(z) - x) ** 2).sum(dim=1).mean()
        parts = {"reconstruction": reconstruction.item(), "kl": kl.item()}
        return reconstruction + beta * kl, parts


@with_threads
def train_arm_vae(
    dataset: ArmDataset, config: RIGConfig, seed: int
) -> tuple[Callable[[np.ndarray], np.ndarray], dict[str, float]]:
    """Fit :class:`ArmVAE` to the pooled images of :data:`VAE_STATES` walk states; return its
    encoder (images → posterior mean) and the last losses."""
    rng = seed_everything(seed)
    count = min(VAE_STATES, len(dataset.states))
    picks = np.sort(rng.choice(len(dataset.states), count, replace=False))
    pixels = _in_batches(pooled_pixels, dataset, picks)
    standardise = Standardiser(pixels)
    data = torch.as_tensor(standardise(pixels), device=DEVICE)
    vae = ArmVAE(config.vae_latent, config.vae_hidden).to(DEVICE)
    optimizer = torch.optim.Adam(vae.parameters(), lr=config.vae_lr)
    parts: dict[str, float] = {}
    for _ in progress(range(config.vae_steps), config.vae_steps, "VAE"):
        batch = data[torch.as_tensor(rng.integers(0, len(data), size=config.vae_batch))]
        loss, parts = vae.loss(batch, config.vae_beta)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    vae.eval()

    @torch.no_grad()
    def encode(images: np.ndarray) -> np.ndarray:
        x = torch.as_tensor(standardise(pooled_pixels(images)), device=DEVICE)
        return vae.posterior(x)[0].cpu().numpy()

    return encode, parts


def arm_inputs(
    representation: str, dataset: ArmDataset, settings: Settings, seed: int
) -> tuple[ArmInputs, dict[str, Any]]:
    """The Table 1 input ``representation`` on the arm (see the module docstring), with what
    building it recorded (the VAE's last losses)."""
    extra: dict[str, Any] = {}
    if representation == "image":
        encode = pooled_pixels
    elif representation in ("acro", "pclast"):
        model = arm_model(settings.arm, dataset, settings, seed).model
        # Frozen copies in evaluation mode: the learners call them once per environment step,
        # where switching the whole model's mode (PclastModel.encode_images) cost 3x the forward.
        encoder = copy.deepcopy(model.encoder).eval()
        mapping = copy.deepcopy(model.map).eval() if representation == "pclast" else nn.Identity()

        @torch.no_grad()
        def encode(images: np.ndarray) -> np.ndarray:
            return mapping(encoder(torch.as_tensor(images, device=DEVICE))).cpu().numpy()

    elif representation == "vae":
        encode, extra["vae_losses"] = train_arm_vae(dataset, settings.rig, seed)
    else:
        raise ValueError(
            f"representation must be one of image, acro, pclast, vae; got {representation!r}"
        )
    return ArmInputs(representation, encode, dataset, seed), extra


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
        policy, curve, extra["env_steps"] = fit_ppo(
            lambda: ArmPairEnv(inputs, reward, config.episode_steps, obstacles),
            kwargs,
            steps,
            config,
            seed,
            score,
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
