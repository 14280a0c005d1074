"""DRIML-style temporal InfoNCE (Mazoure et al., 2020): tell the real next observation apart.

With ``q_t = g(φ(x_t), a_t)`` and ``k_j = h(φ(x_{j+1}))`` for the transitions ``j`` of a batch,
both L2-normalised,

    L_DRIML = −E_t log [ exp(q_tᵀ k_t / τ) / Σ_j exp(q_tᵀ k_j / τ) ],

the InfoNCE bound on the mutual information of (x_t, a_t) and x_{t+1}. It rewards φ for
whatever makes x_{t+1} predictable from x_t, and the distractors are predictable too (they move
by at most 0.2 per step), so nothing in the loss asks φ to drop them (paper §2: temporal
contrastive methods "are still not invariant to exogenous information").
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from pclast_lite.core.device import DEVICE
from pclast_lite.data.maze import TransitionDataset
from pclast_lite.representation.encoders import CompactEncoder
from pclast_lite.representation.objectives.common import EMBEDDING, encode, info_nce


class DrimlObjective(nn.Module):
    """The query head g(ŝ, a) and key head h(ŝ') of L_DRIML."""

    def __init__(self, latent_dim: int, temperature: float) -> None:
        super().__init__()
        self.query = nn.Sequential(
            nn.Linear(latent_dim + 2, latent_dim), nn.LeakyReLU(), nn.Linear(latent_dim, EMBEDDING)
        )
        self.key = nn.Linear(latent_dim, EMBEDDING)
        self.temperature = temperature

    def loss(
        self,
        encoder: CompactEncoder,
        dataset: TransitionDataset,
        t: np.ndarray,
        rng: np.random.Generator,
    ) -> torch.Tensor:
        """L_DRIML over the transitions at ``t`` (the batch is its own set of negatives)."""
        s_t, s_next = encode(encoder, dataset, t), encode(encoder, dataset, t + 1)
        a_t = torch.as_tensor(dataset.actions[t], dtype=torch.float32, device=DEVICE)
        q = F.normalize(self.query(torch.cat([s_t, a_t], dim=1)), dim=1)
        k = F.normalize(self.key(s_next), dim=1)
        return info_nce(q @ k.T / self.temperature)
