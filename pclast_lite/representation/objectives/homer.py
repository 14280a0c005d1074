"""HOMER-style contrastive transition classification (Misra et al., 2020).

A classifier ``c`` learns whether ``(x, a, x')`` is a real transition (``x' = x_{t+1}``, label
1) or an imposter (``x'`` an observation drawn at random from the walk, label 0):

    L_HOMER = −E [ y log σ(c(φ(x_t), a_t, φ(x'))) + (1 − y) log (1 − σ(c(φ(x_t), a_t, φ(x')))) ].

Half of every batch is real and half imposter. A distractor's position changes little in one
step, so matching the distractors of x_t and x' is as good a cue as matching the agent: the
loss is happy to keep them.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from pclast_lite.core.device import DEVICE
from pclast_lite.data.maze import TransitionDataset
from pclast_lite.representation.encoders import CompactEncoder
from pclast_lite.representation.objectives.common import encode


class HomerObjective(nn.Module):
    """The transition classifier c(ŝ, a, ŝ') of L_HOMER."""

    def __init__(self, latent_dim: int) -> None:
        super().__init__()
        self.classifier = nn.Sequential(
            nn.Linear(2 * latent_dim + 2, latent_dim), nn.LeakyReLU(), nn.Linear(latent_dim, 1)
        )

    def logits(self, s: torch.Tensor, a: torch.Tensor, s_other: torch.Tensor) -> torch.Tensor:
        """c's logits ``(B,)`` that ``(s, a, s_other)`` is a real transition."""
        return self.classifier(torch.cat([s, a, s_other], dim=1)).squeeze(1)

    def loss(
        self,
        encoder: CompactEncoder,
        dataset: TransitionDataset,
        t: np.ndarray,
        rng: np.random.Generator,
    ) -> torch.Tensor:
        """L_HOMER over ``t``: the first half paired with x_{t+1}, the rest with random x."""
        real = np.arange(len(t)) < len(t) // 2
        other = np.where(real, t + 1, rng.integers(0, len(dataset) + 1, size=len(t)))
        s_t, s_other = encode(encoder, dataset, t), encode(encoder, dataset, other)
        a_t = torch.as_tensor(dataset.actions[t], dtype=torch.float32, device=DEVICE)
        labels = torch.as_tensor(real, dtype=torch.float32, device=DEVICE)
        return F.binary_cross_entropy_with_logits(self.logits(s_t, a_t, s_other), labels)
