"""The representation stages' configurations: the walk (:class:`DataConfig`), the networks
(:class:`ModelConfig`), their joint training (:class:`TrainConfig`), the probe
(:class:`ProbeConfig`), δ and f₁ refitted on a frozen φ (:class:`RefineConfig`), the landing
model of the planner's last step (:class:`LandingConfig`) and ψ refitted (:class:`MapFitConfig`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from pclast_lite.core.config.base import (
    _Config,
    _non_negative_float,
    _non_negative_int,
    _positive_float,
    _positive_int,
)

ENCODER_NAMES = ("compact", "mixer", "pooled", "cnn")
"""The accepted :attr:`ModelConfig.encoder` values."""


CONTRASTIVE_TARGETS = ("psi", "phi")
"""The accepted :attr:`ModelConfig.contrastive_on` values."""


@dataclass(frozen=True)
class DataConfig(_Config):
    """How the offline dataset of random-policy transitions is collected (paper §4.1)."""

    num_transitions: int = 500_000
    """Length of the single random walk: 500K in the paper."""

    seed: int = 0
    """Seed of the walk's start and actions."""

    def __post_init__(self) -> None:
        _positive_int("num_transitions", self.num_transitions)
        _non_negative_int("seed", self.seed)


@dataclass(frozen=True)
class ModelConfig(_Config):
    """Architecture and loss weights of φ, f_AC, ψ, δ and the probe (paper Appendix)."""

    ADDED_LATER: ClassVar[tuple[str, ...]] = ("contrastive_on", "vq_codes", "vq_commitment")

    encoder: str = "compact"
    """For the mazes' one-hot images ``compact`` (linear first layer; fast on CPU) or ``mixer``
    (the paper's MLP-Mixer); for the arm's RGB images ``pooled`` or ``cnn``."""

    latent_dim: int = 256
    """Size of the latent state ŝ = φ(x)."""

    k_max: int = 10
    """Largest look-ahead k of the multi-step inverse model; k ~ U(1, k_max) (paper eq. 2)."""

    k_embedding: int = 45
    """Size of the embedding of k fed to f_AC."""

    inverse_hidden: int = 256
    """Width of f_AC's first layer and residual unit."""

    action_bins: int = 20
    """Bins per action coordinate of f_AC's categorical head."""

    mse_weight: float = 10.0
    """Weight of f_AC's continuous-action squared error (paper eq. 1)."""

    ce_weight: float = 0.01
    """Weight of f_AC's categorical cross-entropy."""

    map_hidden: int = 512
    """Width of the two hidden layers of ψ."""

    map_dim: int = 32
    """Size of the PCLaSt state s̄ = ψ(ŝ)."""

    d_m: int = 2
    """Positives are x_{t+d} with d ~ U(1, d_m) (paper eq. 5)."""

    contrastive_on: str = "psi"
    """``psi``: PCLaSt, eq. (5) fits a separate map ψ on φ(·).detach(); ``phi``: the paper's
    Table 2 ablation, eq. (5) applied to φ itself (ψ is the identity and the loss reaches φ)."""

    forward_hidden: int = 512
    """Width of the three hidden layers of δ."""

    vq_codes: int = 0
    """Beyond the paper: ``0`` (the default) leaves ŝ = φ(x) continuous; ``K > 0`` quantises it
    to the nearest of ``K`` learned codes (a vector-quantisation bottleneck, van den Oord et al.,
    2017, as the official PCLaSt code has), so that only what moves the code reaches f_AC, ψ, δ
    and every reader of φ. The ``compact`` encoder only."""

    vq_commitment: float = 0.25
    """Weight β of the commitment term ‖φ(x) − sg(e)‖² of the quantiser's loss (with
    :attr:`vq_codes`); it pulls φ's output towards its code, so variation that the code does not
    carry (a distractor's, when codes follow the agent) is trained away."""

    def __post_init__(self) -> None:
        if self.encoder not in ENCODER_NAMES:
            raise ValueError(f"encoder must be one of {ENCODER_NAMES}; got {self.encoder!r}")
        if self.contrastive_on not in CONTRASTIVE_TARGETS:
            raise ValueError(
                f"contrastive_on must be one of {CONTRASTIVE_TARGETS}; got {self.contrastive_on!r}"
            )
        for name in ("latent_dim", "k_max", "k_embedding", "inverse_hidden", "action_bins"):
            _positive_int(name, getattr(self, name))
        for name in ("map_hidden", "map_dim", "d_m", "forward_hidden"):
            _positive_int(name, getattr(self, name))
        for name in ("mse_weight", "ce_weight"):
            _non_negative_float(name, getattr(self, name))
        _non_negative_int("vq_codes", self.vq_codes)
        _non_negative_float("vq_commitment", self.vq_commitment)
        if self.vq_codes and self.encoder != "compact":
            raise ValueError(
                "vq_codes needs the 'compact' encoder (the quantiser wraps it); got "
                f"{self.encoder!r}"
            )


@dataclass(frozen=True)
class TrainConfig(_Config):
    """How φ, f_AC, ψ, δ and the probe are trained, jointly (paper Appendix)."""

    ADDED_LATER: ClassVar[tuple[str, ...]] = ("encoder_weight_decay", "first_layer_group_lasso")

    steps: int = 5000
    """Gradient steps of the joint objective."""

    batch_size: int = 512
    """Transitions per step (paper: 512)."""

    lr: float = 1e-3
    """Adam learning rate (paper: 1e-3)."""

    seed: int = 0
    """Seed of initialisation and batch sampling."""

    log_every: int = 50
    """Steps between two entries of the loss log."""

    encoder_weight_decay: float = 0.0
    """Beyond the paper: decoupled weight decay λ (AdamW) on φ's weights, the other networks
    undecayed; ``0`` (the default) is plain Adam. Each step multiplies φ's weights by
    ``1 − lr · λ``, so a weight that gets no consistent gradient (a distractor pixel's) shrinks
    towards zero, while the inverse loss holds up the weights it uses."""

    first_layer_group_lasso: float = 0.0
    """Beyond the paper: group-lasso strength λ on the rows of the compact encoder's first layer
    (one row per pixel or pooled cell), applied as its proximal step after each Adam step: every
    row's norm shrinks by ``lr · λ`` (to exactly zero at most). A row the inverse loss does not
    hold up, such as that of a pixel only a distractor lights, goes to zero; ``0`` (the
    default) applies nothing."""

    def __post_init__(self) -> None:
        for name in ("steps", "batch_size", "log_every"):
            _positive_int(name, getattr(self, name))
        _non_negative_int("seed", self.seed)
        _positive_float("lr", self.lr)
        for name in ("encoder_weight_decay", "first_layer_group_lasso"):
            _non_negative_float(name, getattr(self, name))


@dataclass(frozen=True)
class ProbeConfig(_Config):
    """A probe fitted after training on frozen φ, to measure what φ knows about the position."""

    steps: int = 8000
    """Adam steps, with a cosine-decaying learning rate."""

    batch_size: int = 1024
    """Latents per step."""

    lr: float = 3e-3
    """Initial learning rate."""

    seed: int = 0
    """Seed of initialisation and batch sampling."""

    def __post_init__(self) -> None:
        _positive_int("steps", self.steps)
        _positive_int("batch_size", self.batch_size)
        _non_negative_int("seed", self.seed)
        _positive_float("lr", self.lr)


@dataclass(frozen=True)
class RefineConfig(_Config):
    """δ and a one-step inverse model refitted on the trained, frozen φ (beyond the paper)."""

    forward_steps: int = 20_000
    """Adam steps of δ (notebook 04 measures 5K, 20K and 50K)."""

    inverse_steps: int = 5000
    """Adam steps of the one-step inverse model (eq. 1 with k = 1)."""

    batch_size: int = 512
    """Transitions per step (the joint training's)."""

    lr: float = 1e-3
    """Initial learning rate; it decays to 0 on a cosine."""

    forward_hidden: int = 512
    """Width of δ's hidden layers (the paper's δ)."""

    forward_loss: str = "mse"
    """``mse``: §3.4's squared error; ``nll``: the Gaussian likelihood of the joint training."""

    forward_residual: bool = True
    """Predict φ(x_{t+1}) as φ(x_t) + Δ (the joint δ's form) or directly."""

    forward_horizon: int = 1
    """Steps of δ's own rollout the loss covers: 1 is one-step prediction; H > 1 feeds δ its
    predictions along H consecutive walk actions and sums the errors, so that it learns what
    planning asks of it (a multi-step rollout loss)."""

    seed: int = 0
    """Seed of initialisation and batch sampling."""

    log_every: int = 500
    """Steps between two entries of the loss logs."""

    def __post_init__(self) -> None:
        for name in ("forward_steps", "inverse_steps", "batch_size", "forward_hidden"):
            _positive_int(name, getattr(self, name))
        _positive_int("forward_horizon", self.forward_horizon)
        if self.forward_loss not in ("mse", "nll"):
            raise ValueError(f"forward_loss must be 'mse' or 'nll'; got {self.forward_loss!r}")
        if not isinstance(self.forward_residual, bool):
            raise ValueError(
                f"forward_residual must be True or False; got {self.forward_residual!r}"
            )
        _positive_int("log_every", self.log_every)
        _non_negative_int("seed", self.seed)
        _positive_float("lr", self.lr)


@dataclass(frozen=True)
class LandingConfig(_Config):
    """The landing model of the planner's last step (:mod:`pclast_lite.representation.landing`):
    its own compact encoder and an inverse head, trained on the planning walk (beyond the paper).
    """

    steps: int = 5000
    """Adam steps on the walk's transitions."""

    batch_size: int = 512
    """Transitions per step."""

    lr: float = 1e-3
    """Initial learning rate; it decays to 0 on a cosine."""

    latent_dim: int = 64
    """Width of the landing encoder's code (φ's is 256)."""

    hidden_dim: int = 128
    """Width of the landing encoder's first layer."""

    head_hidden: int = 256
    """Width of the inverse head's two hidden layers."""

    log_every: int = 500
    """Steps between two entries of the loss log."""

    def __post_init__(self) -> None:
        for name in ("steps", "batch_size", "latent_dim", "hidden_dim", "head_hidden", "log_every"):
            _positive_int(name, getattr(self, name))
        _positive_float("lr", self.lr)


MAP_OBJECTIVES = ("contrastive", "quasimetric")
"""The accepted :attr:`MapFitConfig.objective` values."""


NEGATIVES = ("random", "hard")
"""The accepted :attr:`MapFitConfig.negatives` values."""


@dataclass(frozen=True)
class MapFitConfig(_Config):
    """A map ψ refitted on a trained, frozen φ (:mod:`pclast_lite.representation.map_fit`; the
    ablations)."""

    steps: int = 5000
    """Adam steps (the joint training's ψ gets 5000)."""

    objective: str = "contrastive"
    """``contrastive``: the paper's eq. (3)-(6); ``quasimetric``: distances of at most one per
    transition with random pairs pushed apart (beyond the paper, after QRL)."""

    d_m: int = 2
    """Contrastive positives are x_{t+d} with d ~ U(1, d_m) (paper eq. 5)."""

    negatives: str = "random"
    """Contrastive negatives: ``random`` (x_r, r uniform over the walk; the paper) or ``hard``
    (of :attr:`hard_candidates` random states, the one ψ currently places closest)."""

    hard_candidates: int = 8
    """Random states a hard negative is chosen from."""

    offset: float = 40.0
    """Quasimetric: distances (in steps) beyond which random pairs are no longer pushed apart;
    well above the longest shortest path of the mazes (about 11, 8 and 15 steps of 0.2 in
    Hallway, Rooms and Spiral), so no true distance saturates."""

    tolerance: float = 0.25
    """Quasimetric: the constraint E[relu(d(x_t, x_{t+1}) − 1)²] ≤ tolerance² (QRL's ε)."""

    batch_size: int = 512
    """Anchors per step (the joint training's)."""

    lr: float = 1e-3
    """Initial learning rate; it decays to 0 on a cosine."""

    seed: int = 0
    """Seed of initialisation and batch sampling."""

    log_every: int = 500
    """Steps between two entries of the loss log."""

    def __post_init__(self) -> None:
        for name in ("steps", "d_m", "hard_candidates", "batch_size", "log_every"):
            _positive_int(name, getattr(self, name))
        if self.objective not in MAP_OBJECTIVES:
            raise ValueError(f"objective must be one of {MAP_OBJECTIVES}; got {self.objective!r}")
        if self.negatives not in NEGATIVES:
            raise ValueError(f"negatives must be one of {NEGATIVES}; got {self.negatives!r}")
        for name in ("offset", "tolerance", "lr"):
            _positive_float(name, getattr(self, name))
        _non_negative_int("seed", self.seed)
