"""Goal-conditioned conservative Q-learning, CQL(H) (Kumar et al., 2020), on the offline walk.

The paper trains CQL on the random-policy dataset with a sparse reward (§4.2, Table 1). Ours is
the SAC-based variant of the CQL paper, written compactly so that it runs on a CPU core:

* **goals by hindsight relabelling** of the walk: for a transition ``(x_t, a_t, x_{t+1})`` the
  goal is ``x_{t+1}`` itself (share ``relabel_next``), a later state ``x_{t+k}`` with
  ``k ~ Geometric(1 − γ)`` (``relabel_future``) or a random state of the walk (the rest); the
  reward is the maze's sparse reward ``1[‖x_{t+1} − g‖ < 0.03]``, which also ends the episode;
* **critics**: twin ``Q(x, g, a)`` with Polyak-averaged targets and the Bellman target
  ``r + γ (1 − done) min_i Q̄_i(x', g, a')``, ``a' ~ π(·|x', g)``. SAC's soft target also adds
  ``−α log π(a'|x', g)``; ours leaves it out by default (``entropy_in_target``), as the CQL
  authors' ``ConservativeSAC`` does. With it, our critics learned that *not* reaching the goal
  pays: a near-uniform policy earns about ``α · 1.3`` per step, which over the ``1/(1 − γ)``
  = 100-step horizon is worth far more than the goal's reward of 1, after which the episode
  ends, so the critics come to value wandering above arriving (the README's Deviations table
  gives the measured values; notebook 06's "try this" re-runs the comparison);
* **the conservative term** per critic: ``w · (log Σ_a exp Q(x, g, a) − Q(x, g, a_data))``, the
  log-sum-exp estimated by importance sampling from uniform actions and from π at ``x`` and
  ``x'`` (``conservative_samples`` each);
* **actor**: a tanh-squashed Gaussian maximising ``min_i Q_i − α log π``, with α tuned to an
  entropy of −2 (minus the action dimension).

The networks see the pair (current, goal) through one :class:`PairFeatures` encoder: learned on
the raw images for the ``image`` row (by the critics' loss; the actor reads it detached, as in
DrQ), a frozen ACRO or PCLaSt table otherwise.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from pclast_lite.baselines.agent import LearningCurve, Policy, Scorer, checkpoints
from pclast_lite.baselines.features import PairFeatures, PixelAdam
from pclast_lite.core.config.baselines import CQLConfig
from pclast_lite.core.device import DEVICE, gradient_step, with_threads
from pclast_lite.core.progress import progress
from pclast_lite.core.seeding import seed_everything
from pclast_lite.data.maze import TransitionDataset
from pclast_lite.envs.maze import MAX_ACTION
from pclast_lite.envs.observation import position_to_index
from pclast_lite.envs.point_maze import SUCCESS_DISTANCE
from pclast_lite.evaluation.harness import EvaluationSet

LOG_STD_RANGE = (-5.0, 2.0)
"""Clamp of the actor's log standard deviation."""


@dataclass(frozen=True)
class GoalBatch:
    """Relabelled transitions: pixel indices, actions in ``[-1, 1]²`` and the sparse reward.

    The reward also marks the end of an episode: reaching the goal terminates it.
    """

    current: torch.Tensor
    action: torch.Tensor
    following: torch.Tensor
    goal: torch.Tensor
    reward: torch.Tensor


class RelabelledWalk:
    """Samples goal-conditioned transitions from a :class:`TransitionDataset` (see module doc)."""

    def __init__(
        self, dataset: TransitionDataset, config: CQLConfig, index: np.ndarray | None = None
    ) -> None:
        self.states = dataset.states
        # The row of each state in the features table: its pixel for one-hot images, or (for
        # the exogenous-noise maze, whose observations are not one pixel) its own row.
        self.index = position_to_index(dataset.states) if index is None else np.asarray(index)
        self.actions = (dataset.actions / MAX_ACTION).astype(np.float32)
        self.config = config

    def __len__(self) -> int:
        return len(self.actions)

    def sample(self, batch: int, rng: np.random.Generator) -> GoalBatch:
        """``batch`` relabelled transitions as tensors."""
        n = len(self)
        t = rng.integers(0, n, size=batch)
        source = rng.uniform(size=batch)
        future = np.minimum(t + rng.geometric(1.0 - self.config.gamma, size=batch), n)
        goal_t = rng.integers(0, n + 1, size=batch)
        goal_t = np.where(
            source < self.config.relabel_next + self.config.relabel_future, future, goal_t
        )
        goal_t = np.where(source < self.config.relabel_next, t + 1, goal_t)
        distance = np.linalg.norm(self.states[t + 1] - self.states[goal_t], axis=1)
        reward = (distance < SUCCESS_DISTANCE).astype(np.float32)
        return GoalBatch(
            current=torch.as_tensor(self.index[t], device=DEVICE),
            action=torch.as_tensor(self.actions[t], device=DEVICE),
            following=torch.as_tensor(self.index[t + 1], device=DEVICE),
            goal=torch.as_tensor(self.index[goal_t], device=DEVICE),
            reward=torch.as_tensor(reward, device=DEVICE),
        )


def _head(n_in: int, hidden: int, n_out: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Linear(n_in, hidden),
        nn.ReLU(),
        nn.Linear(hidden, hidden),
        nn.ReLU(),
        nn.Linear(hidden, n_out),
    )


class Actor(nn.Module):
    """A tanh-squashed Gaussian policy ``π(a | x, g)`` over ``[-1, 1]²`` on pair features."""

    def __init__(self, n_features: int, hidden: int) -> None:
        super().__init__()
        self.head = _head(n_features, hidden, 4)

    def forward(
        self, features: torch.Tensor, samples: int = 1
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``samples`` actions per state ``(B, samples, 2)`` with log-densities ``(B, samples)``."""
        mean, log_std = self.head(features).chunk(2, dim=1)
        log_std = log_std.clamp(*LOG_STD_RANGE)
        noise = torch.randn(mean.shape[0], samples, 2, device=mean.device)
        raw = mean[:, None] + log_std.exp()[:, None] * noise
        gaussian = -0.5 * noise**2 - log_std[:, None] - 0.5 * math.log(2 * math.pi)
        # Change of variables through tanh, in the numerically stable softplus form.
        jacobian = 2.0 * (math.log(2.0) - raw - F.softplus(-2.0 * raw))
        return torch.tanh(raw), (gaussian - jacobian).sum(dim=-1)

    def mean_action(self, features: torch.Tensor) -> torch.Tensor:
        """The deterministic actions ``tanh(mean)`` ``(B, 2)``."""
        return torch.tanh(self.head(features)[:, :2])


class CQL:
    """The learner: twin critics, targets, actor and temperature, updated by :meth:`update`.

    One pair encoder feeds both critics and is trained by the critic loss; the actor reads its
    output without gradients (as in DrQ), so the image rows learn one first layer, not three.
    """

    def __init__(self, table: np.ndarray | None, config: CQLConfig, learned: bool = False) -> None:
        self.config = config
        self.encoder = PairFeatures(table, config.hidden, learned).to(DEVICE)
        n = self.encoder.out_dim
        self.critics = nn.ModuleList([_head(n + 2, config.hidden, 1) for _ in range(2)]).to(DEVICE)
        # The frozen table is shared, not copied: the arm's image rows hold 2.6 GB.
        shared = {} if self.encoder.table is None else {id(self.encoder.table): self.encoder.table}
        self.target_encoder = copy.deepcopy(self.encoder, shared).requires_grad_(False)
        self.targets = copy.deepcopy(self.critics).requires_grad_(False)
        self.actor = Actor(n, config.hidden).to(DEVICE)
        self.log_alpha = torch.zeros((), device=DEVICE, requires_grad=True)
        critic_parameters = [*self.encoder.parameters(), *self.critics.parameters()]
        self.critic_optimizer = PixelAdam(critic_parameters, lr=config.critic_lr)
        self.actor_optimizer = torch.optim.Adam(
            self.actor.parameters(), lr=config.actor_lr, fused=True
        )
        self.alpha_optimizer = torch.optim.Adam([self.log_alpha], lr=config.actor_lr)

    @staticmethod
    def _q(heads: nn.ModuleList, features: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Q-values ``(2, B)`` of both heads for features ``(B, f)`` and actions ``(B, 2)``."""
        pair = torch.cat([features, action], dim=1)
        return torch.stack([head(pair).squeeze(1) for head in heads])

    def _conservative(
        self,
        features: torch.Tensor,
        here: torch.Tensor,
        there: torch.Tensor,
        data_q: torch.Tensor,
    ) -> torch.Tensor:
        """Mean over both critics of ``log-mean-exp_a Q(x, g, a) − Q(x, g, a_data)``."""
        n, b = self.config.conservative_samples, features.shape[0]
        with torch.no_grad():
            here_actions, here_logp = self.actor(here, n)
            there_actions, there_logp = self.actor(there, n)
        uniform = torch.rand(b, n, 2, device=features.device) * 2.0 - 1.0
        repeated = features[:, None].expand(b, n, features.shape[1]).reshape(b * n, -1)

        def q(actions: torch.Tensor) -> torch.Tensor:
            return self._q(self.critics, repeated, actions.reshape(b * n, 2)).reshape(2, b, n)

        # Importance weights: uniform density on [-1, 1]² is 1/4; π's are its log-densities.
        stacked = torch.cat(
            [
                q(uniform) + math.log(4.0),
                q(here_actions) - here_logp,
                q(there_actions) - there_logp,
            ],
            dim=2,
        )
        return (torch.logsumexp(stacked, dim=2) - math.log(3 * n) - data_q).mean()

    @torch.no_grad()
    def bellman_target(
        self, batch: GoalBatch, following_features: torch.Tensor, alpha: torch.Tensor
    ) -> torch.Tensor:
        """The critics' regression target ``(B,)`` for ``batch`` (see the module docstring)."""
        following, following_logp = self.actor(following_features)
        target_features = self.target_encoder(batch.following, batch.goal)
        next_q = self._q(self.targets, target_features, following[:, 0]).min(dim=0).values
        if self.config.entropy_in_target:
            next_q = next_q - alpha * following_logp[:, 0]
        # The sparse reward is 1 exactly at the goal, which also ends the episode.
        return batch.reward + self.config.gamma * (1.0 - batch.reward) * next_q

    def update(self, batch: GoalBatch) -> dict[str, float]:
        """One gradient step of critics, actor and temperature; returns the losses."""
        config = self.config
        alpha = self.log_alpha.exp().detach()
        with torch.no_grad():
            following_features = self.encoder(batch.following, batch.goal)
            y = self.bellman_target(batch, following_features, alpha)
        features = self.encoder(batch.current, batch.goal)
        data_q = self._q(self.critics, features, batch.action)
        bellman = F.mse_loss(data_q, y.expand_as(data_q))
        conservative = self._conservative(features, features.detach(), following_features, data_q)
        critic_loss = bellman + config.conservative_weight * conservative
        gradient_step(self.critic_optimizer, critic_loss)

        detached = features.detach()
        action, logp = self.actor(detached)
        q = self._q(self.critics, detached, action[:, 0]).min(dim=0).values
        actor_loss = (alpha * logp[:, 0] - q).mean()
        gradient_step(self.actor_optimizer, actor_loss)
        # Target entropy −2: minus the action dimension, as in SAC.
        alpha_loss = -(self.log_alpha * (logp.detach()[:, 0] - 2.0)).mean()
        gradient_step(self.alpha_optimizer, alpha_loss)

        with torch.no_grad():
            for online, target in (
                (self.encoder, self.target_encoder),
                (self.critics, self.targets),
            ):
                for p, p_target in zip(online.parameters(), target.parameters(), strict=True):
                    p_target.lerp_(p, config.tau)
        return {
            "bellman": bellman.item(),
            "conservative": conservative.item(),
            "actor": actor_loss.item(),
            "alpha": alpha.item(),
        }

    @torch.no_grad()
    def act(self, current: Any, goal: Any) -> np.ndarray:
        """The deterministic policy ``tanh(mean)`` for one pair of table rows given by their
        indices (ints), or by the rows themselves (vectors ``(d,)`` of an observation that is
        not in the table)."""
        if np.ndim(current) == 0:
            pair = torch.tensor([current], device=DEVICE), torch.tensor([goal], device=DEVICE)
            return self.actor.mean_action(self.encoder(*pair))[0].cpu().numpy()
        rows = (
            torch.as_tensor(np.asarray(v, np.float32)[None], device=DEVICE) for v in (current, goal)
        )
        return self.actor.mean_action(self.encoder.rows(*rows))[0].cpu().numpy()

    def policy(self) -> Policy:
        """The deterministic policy of the current actor."""
        return self.act


@with_threads
def train_cql(
    dataset: TransitionDataset,
    table: np.ndarray | None,
    config: CQLConfig,
    seed: int,
    pairs: EvaluationSet | Scorer,
    walk: RelabelledWalk | None = None,
    learned: bool = False,
) -> tuple[Policy, LearningCurve, dict[str, float]]:
    """Train CQL for ``config.gradient_steps`` updates; return the policy, curve and last losses.

    ``table`` is the frozen representation ``(10000, d)`` or ``None`` for image inputs. Critics
    need the exploration data only, never the environment; the curve is measured on ``pairs``
    (a maze's pairs, or any :class:`Scorer`). ``walk`` and ``learned`` are :func:`fit_cql`'s
    (default: the maze walk's pixels as table rows).
    """
    score = pairs if isinstance(pairs, Scorer) else Scorer(pairs)
    curve = LearningCurve()
    marks = set(checkpoints(config.gradient_steps, config.curve_points))

    def record(step: int, learner: CQL) -> None:
        if step in marks:
            curve.record(step, learner.policy(), score)

    walk = RelabelledWalk(dataset, config) if walk is None else walk
    learner, losses = fit_cql(walk, table, config, seed, record, learned)
    return learner.policy(), curve, losses


@with_threads
def fit_cql(
    walk: RelabelledWalk,
    table: np.ndarray | None,
    config: CQLConfig,
    seed: int,
    after_step: Callable[[int, CQL], None] | None = None,
    learned: bool = False,
) -> tuple[CQL, dict[str, float]]:
    """The CQL learner after ``config.gradient_steps`` updates on ``walk``, and its last losses.

    ``table`` holds a feature row for each index ``walk`` yields (``None``: a maze's one-hot
    images), frozen or (``learned``) read by a learned first layer (:class:`PairFeatures`);
    ``after_step(step, learner)`` runs after every update (learning curves).
    """
    rng = seed_everything(seed)
    learner = CQL(table, config, learned)
    losses: dict[str, float] = {}
    for step in progress(range(1, config.gradient_steps + 1), config.gradient_steps, "CQL"):
        losses = learner.update(walk.sample(config.batch_size, rng))
        if after_step is not None:
            after_step(step, learner)
    return learner, losses
