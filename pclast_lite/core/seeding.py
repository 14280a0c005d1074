"""The one seeding helper: ``random``, NumPy, torch and (optionally) an environment."""

from __future__ import annotations

import random

import gymnasium as gym
import numpy as np
import torch


def seed_everything(seed: int, env: gym.Env | None = None) -> np.random.Generator:
    """Seed ``random``, NumPy's global state, torch and ``env``; return a fresh NumPy generator.

    Library code takes explicit generators; the global seeds make notebook cells that use
    ``np.random`` or torch's default generator repeatable too.
    """
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed must be a non-negative int; got {seed!r}")
    seed = int(seed)
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)
    if env is not None:
        env.reset(seed=seed)
        env.action_space.seed(seed)
        env.observation_space.seed(seed)
    return np.random.default_rng(seed)
