"""CURL-style augmentation contrast (Laskin et al., 2020): two views of one observation agree.

Each observation is randomly translated twice (every lit pixel moved by the same offset of at
most ``curl_shift`` pixels per axis, clamped at the image border: the pad-and-crop of CURL on
our images). With the query ``q = φ(aug₁(x))``, the key ``k = φ̄(aug₂(x))`` from a momentum copy
φ̄ of the encoder, and a learned bilinear ``W``,

    L_CURL = −E log [ exp(q_iᵀ W k_i) / Σ_j exp(q_iᵀ W k_j) ],

the other observations of the batch being the negatives. Nothing here looks at actions or time:
the distractors are as much part of "the same observation" as the agent.
"""

from __future__ import annotations

import copy

import numpy as np
import torch
from torch import nn

from pclast_lite.core.device import DEVICE
from pclast_lite.data.maze import TransitionDataset
from pclast_lite.envs.observation import GRID_SIZE
from pclast_lite.representation.encoders import CompactEncoder
from pclast_lite.representation.objectives.common import info_nce


def shift_index(index: np.ndarray, shifts: np.ndarray) -> np.ndarray:
    """Lit pixels ``(B, m)`` moved by ``shifts`` ``(B, 2)`` (rows, columns), clamped at the edge."""
    row, col = np.divmod(np.asarray(index, dtype=np.int64), GRID_SIZE)
    row = np.clip(row + shifts[:, :1], 0, GRID_SIZE - 1)
    col = np.clip(col + shifts[:, 1:], 0, GRID_SIZE - 1)
    return row * GRID_SIZE + col


class CurlObjective(nn.Module):
    """The bilinear ``W`` of L_CURL and the momentum key encoder φ̄."""

    def __init__(self, latent_dim: int, shift: int, momentum: float) -> None:
        super().__init__()
        self.bilinear = nn.Parameter(torch.eye(latent_dim))
        self.shift = shift
        self.momentum = momentum
        self.key_encoder: CompactEncoder | None = None

    def loss(
        self,
        encoder: CompactEncoder,
        dataset: TransitionDataset,
        t: np.ndarray,
        rng: np.random.Generator,
    ) -> torch.Tensor:
        """L_CURL over the observations at ``t``."""
        if self.key_encoder is None:
            self.key_encoder = copy.deepcopy(encoder).requires_grad_(False)
        index = dataset.observation_index(t)
        views = [
            shift_index(index, rng.integers(-self.shift, self.shift + 1, size=(len(t), 2)))
            for _ in range(2)
        ]
        q = encoder.forward_indices(torch.as_tensor(views[0], device=DEVICE))
        with torch.no_grad():
            k = self.key_encoder.forward_indices(torch.as_tensor(views[1], device=DEVICE))
        logits = q @ self.bilinear @ k.T
        # CURL subtracts each row's maximum for numerical stability; softmax is unchanged by it.
        return info_nce(logits - logits.max(dim=1, keepdim=True).values.detach())

    @torch.no_grad()
    def after_step(self, encoder: CompactEncoder) -> None:
        """Move φ̄ towards φ: ``φ̄ ← m φ̄ + (1 − m) φ``."""
        if self.key_encoder is None:
            return
        for key, online in zip(self.key_encoder.parameters(), encoder.parameters(), strict=True):
            key.lerp_(online, 1.0 - self.momentum)
