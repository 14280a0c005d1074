"""What the representation objectives share: the InfoNCE loss and the embedding size."""

from __future__ import annotations

import torch
from torch.nn import functional as F

EMBEDDING = 128
"""Size of the contrastive heads' embeddings (DRIML)."""


def info_nce(logits: torch.Tensor) -> torch.Tensor:
    """InfoNCE with the diagonal as positives: ``−mean_i log softmax(logits_i)_i`` for
    ``logits`` ``(B, B)`` of query ``i`` against key ``j``."""
    if logits.ndim != 2 or logits.shape[0] != logits.shape[1]:
        raise ValueError(f"logits must be a square (B, B) matrix; got {tuple(logits.shape)}")
    return F.cross_entropy(logits, torch.arange(len(logits), device=logits.device))
