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

Two encoders for the mazes' one-hot images: :class:`CompactEncoder` (the default; a linear
first layer that, on one-hot images, is an embedding lookup) and :class:`MixerEncoder` (the
paper's 2-layer MLP-Mixer); two for the arm's RGB images: :class:`PooledEncoder` (the compact
encoder's idea on pooled colour images) and :class:`ConvEncoder` (a small CNN).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import pairwise
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from pclast_lite.core.config.representation import ModelConfig
from pclast_lite.core.device import DEVICE, torch_threads
from pclast_lite.envs.observation import GRID_SIZE, position_to_index, render_observations

IMAGE_PIXELS = GRID_SIZE * GRID_SIZE


def _mlp(sizes: list[int], activation: type[nn.Module] = nn.LeakyReLU) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (n_in, n_out) in enumerate(pairwise(sizes)):
        layers.append(nn.Linear(n_in, n_out))
        if i < len(sizes) - 2:
            layers.append(activation())
    return nn.Sequential(*layers)


POOL_FACTORS = (1, 2, 4, 10, 20)
"""Sum-pooling factors of :class:`CompactEncoder`: grids of 100², 50², 25², 10² and 5² cells."""


class CompactEncoder(nn.Module):
    """φ for CPUs: a multi-resolution linear first layer, LeakyReLU, ``Linear(hidden, latent)``.

    The image is sum-pooled to grids of 100², 50², 25², 10² and 5² cells and each grid gets its
    own linear map; the first layer is their sum. That is still one linear map of the image,
    but neighbouring pixels share the coarse weights, so φ learns a smooth code of the
    position in far fewer steps than with a free weight per pixel.

    :meth:`forward` takes any image batch ``(B, 1, 100, 100)``. :meth:`forward_indices` takes the
    flat pixel index of one-hot images and computes exactly the same function by row lookups,
    which skips the 10000-wide matrix products.
    """

    def __init__(self, latent_dim: int = 256, hidden_dim: int = 256) -> None:
        super().__init__()
        self.tables = nn.ParameterList(
            nn.Parameter(torch.randn((GRID_SIZE // f) ** 2, hidden_dim) * 0.05)
            for f in POOL_FACTORS
        )
        self.bias = nn.Parameter(torch.zeros(hidden_dim))
        self.rest = nn.Sequential(nn.LeakyReLU(), nn.Linear(hidden_dim, latent_dim))

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """Encode images ``(B, 1, 100, 100)`` of any content into latents ``(B, latent)``."""
        x = images.float().reshape(-1, GRID_SIZE, GRID_SIZE)
        hidden = self.bias
        for factor, table in zip(POOL_FACTORS, self.tables, strict=True):
            side = GRID_SIZE // factor
            pooled = x.reshape(-1, side, factor, side, factor).sum(dim=(2, 4)).flatten(1)
            hidden = hidden + pooled @ table
        return self.rest(hidden)

    def forward_indices(self, index: torch.Tensor) -> torch.Tensor:
        """Encode images given by their lit pixels: flat indices ``(B,)`` of one-hot images, or
        ``(B, m)`` for images with ``m`` pixels set (the exogenous-noise maze); the first layer
        is linear, so an image's hidden units are the sum of its pixels' rows."""
        row, col = index // GRID_SIZE, index % GRID_SIZE
        hidden = self.bias
        for factor, table in zip(POOL_FACTORS, self.tables, strict=True):
            cell = (row // factor) * (GRID_SIZE // factor) + col // factor
            rows = F.embedding(cell, table)
            hidden = hidden + (rows.sum(dim=1) if index.ndim == 2 else rows)
        return self.rest(hidden)


RGB_POOL_FACTORS = (4, 12)
"""Average-pooling factors of :class:`PooledEncoder`: grids of 21² and 7² cells of 84²."""


class PooledEncoder(nn.Module):
    """φ for RGB images ``(B, 3, 84, 84)``: average-pooled to 21² and 7² cells per channel, one
    linear map per grid, summed, LeakyReLU, ``Linear(hidden, latent)``.

    :class:`CompactEncoder`'s multi-resolution first layer for colour images: the coarse grid
    shares weights between neighbouring cells, the fine one resolves a 4-pixel cell. The input
    is centred on ``mean_image`` (:meth:`PclastModel.centre_inputs` sets it from the data):
    uncentred, the constant table dominates every first-layer unit, and f_AC's error stayed at
    chance in our trial runs; notebook 08's "try this" repeats the experiment.
    """

    def __init__(self, latent_dim: int = 256, hidden_dim: int = 256, side: int = 84) -> None:
        super().__init__()
        fine, coarse = RGB_POOL_FACTORS
        if side % coarse or coarse % fine:
            raise ValueError(f"the image side {side} must be divisible by {RGB_POOL_FACTORS}")
        self.maps = nn.ModuleList(
            nn.Linear(3 * (side // f) ** 2, hidden_dim, bias=i == 0)
            for i, f in enumerate(RGB_POOL_FACTORS)
        )
        self.rest = nn.Sequential(nn.LeakyReLU(), nn.Linear(hidden_dim, latent_dim))
        self.register_buffer("mean_image", torch.zeros(3, side, side))

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """Encode ``uint8`` images ``(B, 3, 84, 84)`` into latents ``(B, latent)``."""
        # Pooling is linear, so the image is pooled first and centred after, on the small grid;
        # the coarse grid is the fine one pooled again (an average of aligned block averages).
        fine, coarse = RGB_POOL_FACTORS
        mean = F.avg_pool2d(self.mean_image[None], fine)
        cells = (F.avg_pool2d(images.float(), fine) - mean) / 255.0
        hidden = self.maps[0](cells.flatten(1))
        hidden = hidden + self.maps[1](F.avg_pool2d(cells, coarse // fine).flatten(1))
        return self.rest(hidden)


class ConvEncoder(nn.Module):
    """φ for RGB images ``(B, 3, 84, 84)``: two strided convolutions (16 × 8², stride 4; 32 × 4²,
    stride 2) with ReLU, then ``Linear(2592, hidden)``, LeakyReLU, ``Linear(hidden, latent)``;
    the input is centred on ``mean_image`` as in :class:`PooledEncoder`."""

    def __init__(self, latent_dim: int = 256, hidden_dim: int = 256, side: int = 84) -> None:
        super().__init__()
        self.conv = nn.Sequential(
            nn.Conv2d(3, 16, 8, stride=4), nn.ReLU(), nn.Conv2d(16, 32, 4, stride=2), nn.ReLU()
        )
        out = ((side - 8) // 4 + 1 - 4) // 2 + 1
        self.head = nn.Sequential(
            nn.Flatten(),
            nn.Linear(32 * out * out, hidden_dim),
            nn.LeakyReLU(),
            nn.Linear(hidden_dim, latent_dim),
        )
        self.register_buffer("mean_image", torch.zeros(3, side, side))

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """Encode ``uint8`` images ``(B, 3, 84, 84)`` into latents ``(B, latent)``."""
        x = images.float().sub_(self.mean_image).div_(255.0)
        return self.head(self.conv(x))


RGB_ENCODERS = ("pooled", "cnn")
"""The encoders of RGB images (the arm's)."""

RGB_SIDE = 84
"""Side of the RGB images the RGB encoders read (the arm's observation)."""

ENCODERS: dict[str, type[nn.Module]] = {
    "compact": CompactEncoder,
    "pooled": PooledEncoder,
    "cnn": ConvEncoder,
}
"""The encoders by :attr:`ModelConfig.encoder` name, besides ``mixer`` (the paper's)."""


class _MixerBlock(nn.Module):
    def __init__(self, tokens: int, channels: int, token_hidden: int, channel_hidden: int) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(channels)
        self.token_mlp = nn.Sequential(
            nn.Linear(tokens, token_hidden), nn.GELU(), nn.Linear(token_hidden, tokens)
        )
        self.norm2 = nn.LayerNorm(channels)
        self.channel_mlp = nn.Sequential(
            nn.Linear(channels, channel_hidden), nn.GELU(), nn.Linear(channel_hidden, channels)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x + self.token_mlp(self.norm1(x).transpose(1, 2)).transpose(1, 2)
        return x + self.channel_mlp(self.norm2(x))


class MixerEncoder(nn.Module):
    """The paper's φ: 2-layer MLP-Mixer (patch 10) -> BatchNorm -> GroupNorm -> 2-layer MLP."""

    def __init__(self, latent_dim: int = 256, channels: int = 64, patch: int = 10) -> None:
        super().__init__()
        if GRID_SIZE % patch:
            raise ValueError(f"patch must divide {GRID_SIZE}; got {patch}")
        self.patch = patch
        tokens = (GRID_SIZE // patch) ** 2
        self.embed = nn.Linear(patch * patch, channels)
        self.blocks = nn.Sequential(
            *[_MixerBlock(tokens, channels, channels, 2 * channels) for _ in range(2)]
        )
        self.batch_norm = nn.BatchNorm1d(tokens)
        self.group_norm = nn.GroupNorm(4, tokens)
        self.head = _mlp([tokens * channels, latent_dim, latent_dim])

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """Encode images ``(B, 1, 100, 100)`` into latents ``(B, latent)``."""
        b, p = images.shape[0], self.patch
        patches = images.float().reshape(b, GRID_SIZE // p, p, GRID_SIZE // p, p)
        patches = patches.permute(0, 1, 3, 2, 4).reshape(b, -1, p * p)
        x = self.blocks(self.embed(patches))
        x = self.group_norm(self.batch_norm(x))
        return self.head(x.flatten(1))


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
        self.net = (
            nn.Identity() if identity else _mlp([latent_dim, hidden_dim, hidden_dim, out_dim])
        )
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
        self.net = _mlp([latent_dim + 2, hidden_dim, hidden_dim, hidden_dim, 2 * latent_dim])

    def forward(self, s: torch.Tensor, a: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and log standard deviation of ŝ_{t+1}, each ``(B, latent)``."""
        out, log_std = self.net(torch.cat([s, a], dim=1)).chunk(2, dim=1)
        return (s + out if self.residual else out), log_std.clamp(-6.0, 2.0)


class Probe(nn.Module):
    """A 2-layer MLP regressing the true position from φ, trained on detached latents."""

    def __init__(self, latent_dim: int = 256, hidden_dim: int = 256) -> None:
        super().__init__()
        self.net = _mlp([latent_dim, hidden_dim, 2])

    def forward(self, s: torch.Tensor) -> torch.Tensor:
        """Predicted positions ``(B, 2)``."""
        return self.net(s)


def _float32(array: np.ndarray) -> torch.Tensor:
    # Latents from NumPy or scikit-learn (k-means centres) are often float64; the nets are not.
    return torch.as_tensor(np.asarray(array, dtype=np.float32), device=DEVICE)


class PclastModel(nn.Module):
    """φ, f_AC, ψ, δ and the probe for one maze, with NumPy conveniences for analysis.

    The torch modules are the attributes ``encoder``, ``inverse``, ``map``, ``forward_model``
    and ``probe``; the methods below run them in evaluation mode without gradients.
    """

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        if config.encoder == "mixer":
            self.encoder: nn.Module = MixerEncoder(config.latent_dim)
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
