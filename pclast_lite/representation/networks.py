"""The networks of PCLaSt (paper §3.2-3.4 and Appendix "Network Architecture").

* encoder φ: observation image -> latent state ŝ (256-d); trained only by the inverse loss;
* multi-step inverse model f_AC(ŝ_t, ŝ_{t+k}; k) -> a_t (paper eq. 1-2);
* PCLaSt map ψ: ŝ -> s̄, with the learnable scalars α, β of the contrastive likelihood
  (paper eq. 3-6);
* forward model δ(ŝ_t, a_t) -> Gaussian over ŝ_{t+1} (paper §3.4);
* probe: ŝ -> true position, to measure what φ knows (paper Appendix, "Latent Representation
  Quality").

:class:`PclastModel` holds all five for one maze, with NumPy conveniences for analysis;
:mod:`pclast_lite.representation.training` trains and caches it.

The encoders φ can be are in :mod:`pclast_lite.representation.encoders`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from pclast_lite.core.config.base import expect_type
from pclast_lite.core.config.representation import ModelConfig
from pclast_lite.core.device import DEVICE, torch_threads
from pclast_lite.envs.observation import GRID_SIZE, position_to_index, render_observations
from pclast_lite.representation.encoders import (
    ENCODERS,
    IMAGE_PIXELS,
    RGB_ENCODERS,
    RGB_SIDE,
    CompactEncoder,
    MixerEncoder,
    mlp,
)


class InverseModel(nn.Module):
    """Multi-step inverse model f_AC(ŝ_t, ŝ_{t+k}; k) (paper eq. 1; Appendix architecture).

    ``k`` is embedded (size 45) and concatenated with both latents; a first linear layer (256)
    feeds a 2-layer residual unit with GELU; two heads give the continuous action and, per
    action coordinate, logits over ``bins`` equal bins of ``[-max_action, max_action]``.
    """

    def __init__(
        self,
        latent_dim: int = 256,
        k_max: int = 10,
        k_embedding: int = 45,
        hidden_dim: int = 256,
        bins: int = 20,
    ) -> None:
        super().__init__()
        self.bins = bins
        self.k_embedding = nn.Embedding(k_max + 1, k_embedding)
        self.input = nn.Linear(2 * latent_dim + k_embedding, hidden_dim)
        self.residual = nn.Sequential(
            nn.Linear(hidden_dim, hidden_dim), nn.GELU(), nn.Linear(hidden_dim, hidden_dim)
        )
        self.action_head = nn.Linear(hidden_dim, 2)
        self.bin_head = nn.Linear(hidden_dim, 2 * bins)

    def forward(
        self, s_t: torch.Tensor, s_tk: torch.Tensor, k: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Predicted action ``(B, 2)`` and bin logits ``(B, 2, bins)``."""
        h = F.gelu(self.input(torch.cat([s_t, s_tk, self.k_embedding(k)], dim=1)))
        h = F.gelu(h + self.residual(h))
        return self.action_head(h), self.bin_head(h).view(-1, 2, self.bins)


class PclastMap(nn.Module):
    """The PCLaSt map ψ: a 3-layer MLP with LeakyReLU, hidden 512 (paper Appendix), or the
    identity (``identity=True``, :attr:`ModelConfig.contrastive_on` ``= "phi"``).

    Also holds α and β of the contrastive likelihood
    P(y = 1 | ŝ_A, ŝ_B) = σ(e^α − e^β ‖ψ(ŝ_A) − ψ(ŝ_B)‖²) (paper eq. 3-4).
    """

    def __init__(
        self,
        latent_dim: int = 256,
        hidden_dim: int = 512,
        out_dim: int = 32,
        identity: bool = False,
    ) -> None:
        super().__init__()
        # identity: Table 2's "φ + contrastive", where φ's own latents are the mapped states.
        self.net = nn.Identity() if identity else mlp([latent_dim, hidden_dim, hidden_dim, out_dim])
        self.alpha = nn.Parameter(torch.zeros(()))
        self.beta = nn.Parameter(torch.zeros(()))

    def forward(self, s: torch.Tensor) -> torch.Tensor:
        """Map latents ``(B, latent)`` to PCLaSt states ``(B, out_dim)``."""
        return self.net(s)

    def logit(self, m_a: torch.Tensor, m_b: torch.Tensor) -> torch.Tensor:
        """The logit e^α − e^β ‖s̄_A − s̄_B‖² of "B is reachable from A" for mapped s̄ = ψ(ŝ)."""
        squared = (m_a - m_b).pow(2).sum(dim=1)
        return self.alpha.exp() - self.beta.exp() * squared


class ForwardModel(nn.Module):
    """Latent forward model δ(ŝ_t, a_t): a 4-layer MLP, hidden 512, Gaussian output (§3.4).

    The mean is predicted as ŝ_t + Δ, because a step moves the state a little and a residual
    keeps long rollouts stable (``residual=False`` predicts the mean directly, a design
    notebook 04 compares); the log standard deviation is clamped to ``[-6, 2]``.
    """

    def __init__(self, latent_dim: int = 256, hidden_dim: int = 512, residual: bool = True) -> None:
        super().__init__()
        self.residual = residual
        self.net = mlp([latent_dim + 2, hidden_dim, hidden_dim, hidden_dim, 2 * latent_dim])

    def forward(self, s: torch.Tensor, a: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and log standard deviation of ŝ_{t+1}, each ``(B, latent)``."""
        out, log_std = self.net(torch.cat([s, a], dim=1)).chunk(2, dim=1)
        return (s + out if self.residual else out), log_std.clamp(-6.0, 2.0)


class Probe(nn.Module):
    """A 2-layer MLP regressing the true position from φ, trained on detached latents."""

    def __init__(self, latent_dim: int = 256, hidden_dim: int = 256) -> None:
        super().__init__()
        self.net = mlp([latent_dim, hidden_dim, 2])

    def forward(self, s: torch.Tensor) -> torch.Tensor:
        """Predicted positions ``(B, 2)``."""
        return self.net(s)


class VectorQuantizer(nn.Module):
    """A vector-quantisation bottleneck (van den Oord et al., 2017): each latent is replaced by the
    nearest of ``codes`` learned vectors, with the straight-through gradient.

    Its loss, ``mean((sg(z) − e)²) + β mean((z − sg(e))²)`` (codebook and commitment terms, means
    over coordinates as well as latents, so that it does not outweigh the inverse loss by the
    latent's 256 dimensions: summed, it collapsed φ onto a single code in our first full-profile
    run), needs the latents before quantisation, which only the encoder sees: every forward pass
    that tracks gradients in training mode adds its value to :attr:`pending`, and the training
    step collects it with :meth:`take_loss`. The codebook starts as latents of the first training
    batch (random vectors far from φ's outputs would never be chosen), and a code that no latent
    has chosen for :attr:`patience` training passes restarts at a latent of the current batch.
    """

    patience: int = 100
    """Training passes (two per step: x_t and x_{t+k}) a code may go unchosen before it restarts."""

    def __init__(self, codes: int, dim: int, commitment: float = 0.25) -> None:
        super().__init__()
        if not isinstance(codes, int) or isinstance(codes, bool) or codes < 1:
            raise ValueError(f"codes must be a positive int; got {codes!r}")
        self.commitment = commitment
        self.codebook = nn.Parameter(torch.zeros(codes, dim))
        self.register_buffer("initialised", torch.zeros((), dtype=torch.bool))
        self.register_buffer("idle", torch.zeros(codes, dtype=torch.long))
        self.pending: list[torch.Tensor] = []

    def codes_of(self, z: torch.Tensor) -> torch.Tensor:
        """Index ``(B,)`` of the nearest code of each latent ``(B, dim)``."""
        distances = (
            z.pow(2).sum(dim=1, keepdim=True)
            - 2 * z @ self.codebook.t()
            + self.codebook.pow(2).sum(dim=1)[None]
        )
        return distances.argmin(dim=1)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        """Quantised latents ``(B, dim)``: the values of codes, the gradient of ``z``."""
        if self.training and not bool(self.initialised):
            with torch.no_grad():
                pick = torch.randint(0, len(z), (len(self.codebook),), device=z.device)
                self.codebook.copy_(z[pick])
                self.initialised.fill_(True)
        chosen = self.codes_of(z.detach())
        code = self.codebook[chosen]
        if self.training and torch.is_grad_enabled():
            codebook = (code - z.detach()).pow(2).mean()
            commitment = (z - code.detach()).pow(2).mean()
            self.pending.append(codebook + self.commitment * commitment)
            self._restart_idle(z.detach(), chosen)
        if not z.requires_grad:
            # Exactly the code: z + (e − z) would differ from e in the last bits, with z.
            return code.detach()
        return z + (code - z).detach()

    @torch.no_grad()
    def _restart_idle(self, z: torch.Tensor, chosen: torch.Tensor) -> None:
        """Count the passes each code went unchosen; move those idle too long onto latents of
        ``z`` (a dead code is otherwise never chosen again, and the bottleneck narrows)."""
        self.idle += 1
        self.idle[chosen] = 0
        dead = torch.nonzero(self.idle > self.patience).flatten()
        if len(dead):
            self.codebook[dead] = z[torch.randint(0, len(z), (len(dead),), device=z.device)]
            self.idle[dead] = 0

    def take_loss(self) -> torch.Tensor:
        """The sum of the pending losses (zero if none), which it clears."""
        total = sum(self.pending, torch.zeros((), device=self.codebook.device))
        self.pending = []
        return total


class QuantizedEncoder(CompactEncoder):
    """:class:`CompactEncoder` followed by a :class:`VectorQuantizer` (``ModelConfig.vq_codes``):
    both of its forward passes return quantised latents, so every reader of φ sees the codes."""

    def __init__(self, latent_dim: int, codes: int, commitment: float = 0.25) -> None:
        super().__init__(latent_dim)
        self.quantizer = VectorQuantizer(codes, latent_dim, commitment)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """Quantised latents ``(B, latent)`` of images ``(B, 1, 100, 100)``."""
        return self.quantizer(super().forward(images))

    def forward_indices(self, index: torch.Tensor) -> torch.Tensor:
        """Quantised latents ``(B, latent)`` of images given by their lit pixels."""
        return self.quantizer(super().forward_indices(index))


def _float32(array: np.ndarray) -> torch.Tensor:
    # Latents from NumPy or scikit-learn (k-means centres) are often float64; the nets are not.
    return torch.as_tensor(np.asarray(array, dtype=np.float32), device=DEVICE)


class PclastModel(nn.Module):
    """φ, f_AC, ψ, δ and the probe for one maze, with NumPy conveniences for analysis.

    The torch modules are the attributes ``encoder``, ``inverse``, ``map``, ``forward_model``
    and ``probe``; the methods below run them in evaluation mode without gradients.
    """

    def __init__(self, config: ModelConfig) -> None:
        expect_type("config", config, ModelConfig)
        super().__init__()
        self.config = config
        if config.encoder == "mixer":
            self.encoder: nn.Module = MixerEncoder(config.latent_dim)
        elif config.vq_codes:
            codes, commitment = config.vq_codes, config.vq_commitment
            self.encoder = QuantizedEncoder(config.latent_dim, codes, commitment)
        else:
            self.encoder = ENCODERS[config.encoder](config.latent_dim)
        self.inverse = InverseModel(
            config.latent_dim,
            config.k_max,
            config.k_embedding,
            config.inverse_hidden,
            config.action_bins,
        )
        self.map = PclastMap(
            config.latent_dim,
            config.map_hidden,
            config.map_dim,
            identity=config.contrastive_on == "phi",
        )
        self.forward_model = ForwardModel(config.latent_dim, config.forward_hidden)
        self.probe = Probe(config.latent_dim)

    @property
    def observation_shape(self) -> tuple[int, int, int]:
        """The image shape φ reads: ``(1, 100, 100)`` for the mazes' encoders, ``(3, 84, 84)``
        for the arm's RGB encoders."""
        if self.config.encoder in RGB_ENCODERS:
            return (3, RGB_SIDE, RGB_SIDE)
        return (1, GRID_SIZE, GRID_SIZE)

    def encode_batch(self, states: np.ndarray) -> torch.Tensor:
        """φ of the one-hot observations of positions ``(B, 2)``, as a tensor (with gradients)."""
        if isinstance(self.encoder, CompactEncoder):
            index = torch.as_tensor(position_to_index(states), device=DEVICE)
            return self.encoder.forward_indices(index)
        return self.encoder(torch.as_tensor(render_observations(states), device=DEVICE))

    def encode_index(self, index: np.ndarray) -> torch.Tensor:
        """φ of images given by their lit pixels ``(B, m)`` (``dataset.observation_index``), as a
        tensor with gradients."""
        index = np.asarray(index, dtype=np.int64)
        if isinstance(self.encoder, CompactEncoder):
            return self.encoder.forward_indices(torch.as_tensor(index, device=DEVICE))
        images = np.zeros((len(index), IMAGE_PIXELS), dtype=np.uint8)
        np.put_along_axis(images, index, 1, axis=1)
        images = images.reshape(-1, 1, GRID_SIZE, GRID_SIZE)
        return self.encoder(torch.as_tensor(images, device=DEVICE))

    @torch.no_grad()
    def centre_inputs(self, dataset: Any, rng: np.random.Generator, count: int = 2048) -> None:
        """Set an RGB encoder's ``mean_image`` to the mean of ``count`` random observations of
        the walk (an input statistic, like an observation normaliser; not trained)."""
        if not hasattr(self.encoder, "mean_image"):
            return
        index = rng.integers(0, len(dataset.states), size=count)
        images = torch.as_tensor(dataset.observations(index), device=DEVICE).float()
        self.encoder.mean_image.copy_(images.mean(dim=0))

    def encode_at(self, dataset: Any, t: np.ndarray) -> torch.Tensor:
        """φ of a dataset's observations at times ``t``, as a tensor with gradients: lit pixels
        for a one-hot-aware encoder on a maze walk, rendered images otherwise (the arm's)."""
        if isinstance(self.encoder, CompactEncoder):
            return self.encode_index(dataset.observation_index(t))
        return self.encoder(torch.as_tensor(dataset.observations(t), device=DEVICE))

    def encode_dataset(self, dataset: Any, t: np.ndarray) -> np.ndarray:
        """φ of a dataset's observations at times ``t``: latents ``(len(t), latent_dim)``."""
        return self._batched(lambda i: self.encode_at(dataset, i), np.asarray(t), batch=1024)

    def encode_observations(self, index: np.ndarray) -> np.ndarray:
        """φ of images given by their lit pixels ``(n, m)``: latents ``(n, latent_dim)``."""
        return self._batched(self.encode_index, np.asarray(index, dtype=np.int64))

    @torch.no_grad()
    def _batched(self, fn: Any, *arrays: np.ndarray, batch: int = 4096) -> np.ndarray:
        was_training = self.training
        self.eval()
        try:
            with torch_threads():
                parts = [
                    fn(*(a[i : i + batch] for a in arrays)) for i in range(0, len(arrays[0]), batch)
                ]
        finally:
            self.train(was_training)
        return torch.cat(parts).cpu().numpy()

    def encode_positions(self, positions: np.ndarray) -> np.ndarray:
        """φ of the observations of positions ``(n, 2)``: latents ``(n, latent_dim)``."""
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        return self._batched(self.encode_batch, positions)

    def encode_images(self, images: np.ndarray) -> np.ndarray:
        """φ of observation images ``(n, 1, 100, 100)`` of any content."""
        return self._batched(lambda x: self.encoder(torch.as_tensor(x, device=DEVICE)), images)

    def map_latents(self, latents: np.ndarray) -> np.ndarray:
        """ψ of latents ``(n, latent_dim)``: PCLaSt states ``(n, map_dim)``."""
        return self._batched(lambda s: self.map(_float32(s)), latents)

    def predict(self, latents: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Mean of δ's prediction of the next latent, ``(n, latent_dim)``."""
        return self._batched(
            lambda s, a: self.forward_model(_float32(s), _float32(a))[0], latents, actions
        )

    def probe_positions(self, latents: np.ndarray) -> np.ndarray:
        """The probe's estimate of the true position from latents, ``(n, 2)``."""
        return self._batched(lambda s: self.probe(_float32(s)), latents)


@dataclass
class RefinedNetworks:
    """δ and a one-step inverse model refitted on a trained model's frozen φ, with their logs.

    :mod:`pclast_lite.representation.refine` trains them; a
    :class:`~pclast_lite.planning.planner.Planner` with ``PlannerConfig.networks = "refined"`` plans
    with them instead of the joint δ and f_AC. ``seconds`` is the time the two fits took, as their
    checkpoints record it.
    """

    forward_model: ForwardModel
    one_step_inverse: InverseModel
    log: dict[str, list[dict[str, float]]] = field(default_factory=dict)
    seconds: float = 0.0
    landing: nn.Module | None = None
    """The landing model of ``PlannerConfig(finish="landing")``
    (:class:`~pclast_lite.representation.landing.LandingModel`), when the planner uses it."""
