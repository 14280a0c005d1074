"""The baselines' configurations, Table 1's model-free rows: :class:`PPOConfig`,
:class:`CQLConfig` and :class:`RIGConfig`.
"""

from __future__ import annotations

from dataclasses import dataclass

from pclast_lite.core.config.base import (
    _Config,
    _non_negative_float,
    _non_negative_int,
    _positive_float,
    _positive_int,
    _unit_interval,
)


@dataclass(frozen=True)
class PPOConfig(_Config):
    """Goal-conditioned PPO (stable-baselines3) for the PPO rows of paper Table 1."""

    image_steps: int = 1_000_000
    """Environment steps of PPO on images (paper §4.2: 1M)."""

    representation_steps: int = 100_000
    """Environment steps of PPO on a frozen ACRO or PCLaSt representation (paper: 100K)."""

    n_envs: int = 8
    """Environments stepped together; each update uses ``n_envs · n_steps`` transitions."""

    n_steps: int = 256
    """Steps per environment between updates."""

    batch_size: int = 256
    """Minibatch size of the PPO update."""

    epochs: int = 10
    """Passes over each rollout."""

    learning_rate: float = 3e-4
    """Adam's learning rate."""

    gamma: float = 0.99
    """Discount factor."""

    hidden: int = 256
    """Width of the two hidden layers of the policy and the value network."""

    episode_steps: int = 100
    """Length of a training episode (the environment's default truncation)."""

    curve_points: int = 10
    """Evaluations along training that make the learning curve."""

    def __post_init__(self) -> None:
        for name in ("image_steps", "representation_steps", "n_envs", "n_steps"):
            _positive_int(name, getattr(self, name))
        for name in ("batch_size", "epochs", "hidden", "episode_steps", "curve_points"):
            _positive_int(name, getattr(self, name))
        _positive_float("learning_rate", self.learning_rate)
        _unit_interval("gamma", self.gamma)
        if self.batch_size > self.n_envs * self.n_steps:
            raise ValueError(
                f"batch_size must be at most n_envs · n_steps, the transitions of one rollout; "
                f"got {self.batch_size} > {self.n_envs} · {self.n_steps}"
            )


@dataclass(frozen=True)
class CQLConfig(_Config):
    """Goal-conditioned conservative Q-learning (Kumar et al., 2020) on the offline walk."""

    gradient_steps: int = 20_000
    """Updates of the critics and the actor."""

    batch_size: int = 256
    """Transitions per update."""

    hidden: int = 128
    """Width of the two hidden layers of the actor and of each critic (the CQL paper: 256)."""

    critic_lr: float = 3e-4
    """Adam's learning rate of the twin critics."""

    actor_lr: float = 1e-4
    """Adam's learning rate of the actor and of the entropy temperature."""

    gamma: float = 0.99
    """Discount factor."""

    tau: float = 0.005
    """Polyak rate of the target critics."""

    conservative_weight: float = 5.0
    """Weight of the CQL(H) term ``logsumexp_a Q(s, a) − Q(s, a_data)``; 0 gives offline SAC."""

    conservative_samples: int = 4
    """Actions per state, per source (uniform, π at s, π at s'), in the log-sum-exp (paper: 10)."""

    entropy_in_target: bool = False
    """Back up SAC's entropy bonus ``−α log π`` in the Bellman target. Off by default, as in the
    CQL authors' ``ConservativeSAC``: with a reward of 1 that ends the episode, the bonus earned
    on every step of the ``1 / (1 − γ)``-step horizon outweighs reaching the goal."""

    relabel_next: float = 0.2
    """Share of goals set to the transition's own next state (reward 1)."""

    relabel_future: float = 0.5
    """Share of goals set to a later state of the walk, ``k ~ Geometric(1 − gamma)`` ahead."""

    curve_points: int = 10
    """Evaluations along training that make the learning curve."""

    def __post_init__(self) -> None:
        for name in ("gradient_steps", "batch_size", "hidden", "conservative_samples"):
            _positive_int(name, getattr(self, name))
        _positive_int("curve_points", self.curve_points)
        for name in ("critic_lr", "actor_lr"):
            _positive_float(name, getattr(self, name))
        # 0 is allowed: CQL without its conservative term is plain offline SAC, the ablation.
        _non_negative_float("conservative_weight", self.conservative_weight)
        for name in ("gamma", "tau"):
            _unit_interval(name, getattr(self, name))
        if not isinstance(self.entropy_in_target, bool):
            value = self.entropy_in_target
            raise ValueError(f"entropy_in_target must be True or False; got {value!r}")
        for name in ("relabel_next", "relabel_future"):
            value = getattr(self, name)
            if not isinstance(value, float) or not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be a float in [0, 1]; got {value!r}")
        if self.relabel_next + self.relabel_future > 1.0:
            raise ValueError(
                "relabel_next + relabel_future must be at most 1 (the rest are random goals); "
                f"got {self.relabel_next} + {self.relabel_future}"
            )


@dataclass(frozen=True)
class RIGConfig(_Config):
    """RL with Imagined Goals (Nair et al., 2018): SAC with hindsight goals in a latent space."""

    env_steps: int = 50_000
    """Environment steps of SAC."""

    learning_starts: int = 1000
    """Random-action steps before the first update."""

    update_every: int = 2
    """Environment steps per SAC update (stable-baselines3's ``train_freq``)."""

    batch_size: int = 256
    """Transitions per SAC update."""

    hidden: int = 256
    """Width of the two hidden layers of the actor and the critics."""

    learning_rate: float = 3e-4
    """Adam's learning rate of SAC."""

    gamma: float = 0.98
    """Discount factor (shorter than PPO's: the episodes are 50 steps)."""

    relabelled_goals: int = 4
    """Hindsight goals per real one (HER's ``future`` strategy)."""

    episode_steps: int = 50
    """Length of a training episode; RIG has no reward signal to end one earlier."""

    vae_latent: int = 16
    """Size of the VAE's latent code (the RIG row's representation)."""

    vae_steps: int = 3000
    """Training steps of the VAE on images of the offline walk."""

    vae_batch: int = 256
    """Images per VAE step."""

    vae_hidden: int = 256
    """Width of the VAE's encoder and decoder hidden layers (φ's encoder width)."""

    vae_lr: float = 1e-3
    """Adam's learning rate of the VAE."""

    vae_beta: float = 0.1
    """Weight of the VAE's KL term. Not 1: for a one-hot image the ELBO is −log(free pixels)
    with or without a code, so at 1 nothing rewards a code that identifies the pixel and the
    VAE can collapse to the marginal, keeping no position."""

    curve_points: int = 10
    """Evaluations along training that make the learning curve."""

    def __post_init__(self) -> None:
        for name in ("env_steps", "update_every", "batch_size", "hidden", "relabelled_goals"):
            _positive_int(name, getattr(self, name))
        for name in ("episode_steps", "vae_latent", "vae_steps", "vae_batch", "curve_points"):
            _positive_int(name, getattr(self, name))
        _positive_int("vae_hidden", self.vae_hidden)
        _positive_float("vae_lr", self.vae_lr)
        _non_negative_int("learning_starts", self.learning_starts)
        _positive_float("learning_rate", self.learning_rate)
        if self.learning_starts < self.episode_steps:
            raise ValueError(
                "learning_starts must be at least episode_steps: hindsight goals come from "
                f"finished episodes; got {self.learning_starts} < {self.episode_steps}"
            )
        _positive_float("vae_beta", self.vae_beta)
        _unit_interval("gamma", self.gamma)
