"""What the representation objectives share: encoding a batch, InfoNCE, the embedding size."""

from __future__ import annotations

import numpy as np
import torch
from torch.nn import functional as F

from pclast_lite.core.device import DEVICE
from pclast_lite.data.maze import TransitionDataset
from pclast_lite.representation.encoders import CompactEncoder

EMBEDDING = 128
"""Size of the contrastive heads' embeddings (DRIML)."""


def info_nce(logits: torch.Tensor) -> torch.Tensor:
    """InfoNCE with the diagonal as positives: ``−mean_i log softmax(logits_i)_i`` for
    ``logits`` ``(B, B)`` of query ``i`` against key ``j``."""
    if logits.ndim != 2 or logits.shape[0] != logits.shape[1]:
        raise ValueError(f"logits must be a square (B, B) matrix; got {tuple(logits.shape)}")
    return F.cross_entropy(logits, torch.arange(len(logits), device=logits.device))


def encode(encoder: CompactEncoder, dataset: TransitionDataset, t: np.ndarray) -> torch.Tensor:
    """φ (with gradients) of the observations at ``t`` of ``dataset``, from their lit pixels."""
    return encoder.forward_indices(torch.as_tensor(dataset.observation_index(t), device=DEVICE))
