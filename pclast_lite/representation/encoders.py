"""The encoders φ: observation image -> latent state ŝ (paper Appendix, "Network Architecture").

Two for the mazes' one-hot images: :class:`CompactEncoder` (the default; a linear first layer
that, on one-hot images, is an embedding lookup) and :class:`MixerEncoder` (the paper's 2-layer
MLP-Mixer); two for the arm's RGB images: :class:`PooledEncoder` (the compact encoder's idea on
pooled color images) and :class:`ConvEncoder` (a small CNN).
"""

from __future__ import annotations

from itertools import pairwise

import torch
from torch import nn
from torch.nn import functional as F

from pclast_lite.envs.observation import GRID_SIZE


def mlp(sizes: list[int], activation: type[nn.Module] = nn.LeakyReLU) -> nn.Sequential:
    """Linear layers of ``sizes`` with ``activation`` between them (none after the last)."""
    layers: list[nn.Module] = []
    for i, (n_in, n_out) in enumerate(pairwise(sizes)):
        layers.append(nn.Linear(n_in, n_out))
        if i < len(sizes) - 2:
            layers.append(activation())
    return nn.Sequential(*layers)


IMAGE_PIXELS = GRID_SIZE * GRID_SIZE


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

    :class:`CompactEncoder`'s multi-resolution first layer for color images: the coarse grid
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
        self.head = mlp([tokens * channels, latent_dim, latent_dim])

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """Encode images ``(B, 1, 100, 100)`` into latents ``(B, latent)``."""
        b, p = images.shape[0], self.patch
        patches = images.float().reshape(b, GRID_SIZE // p, p, GRID_SIZE // p, p)
        patches = patches.permute(0, 1, 3, 2, 4).reshape(b, -1, p * p)
        x = self.blocks(self.embed(patches))
        x = self.group_norm(self.batch_norm(x))
        return self.head(x.flatten(1))
