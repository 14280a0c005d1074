"""The VAE of RIG (Nair et al., 2018): the representation RIG learns from images alone.

RIG first explores with a simple policy, then fits a VAE to the images it saw and plans in the
VAE's latent space. Ours is fitted to the offline random walk (the same exploration data the
other representations get), on one-hot images:

* encoder ``q(z | x)``: φ's architecture
  (:class:`~pclast_lite.representation.encoders.CompactEncoder`: the image sum-pooled to five grids,
  a linear map each, LeakyReLU, a linear layer) with the mean and log-variance of a diagonal
  Gaussian as output, so that the representations of Table 1 differ in their training objective, not
  in their network;
* decoder ``p(x | z)``: a hidden layer, then logits on the same five grids, upsampled and summed
  into 10,000 logits of a categorical over the lit pixel (the exact likelihood of a one-hot
  image, where a per-pixel Bernoulli would learn "all dark"). The shared coarse grids give both
  halves the spatial bias a convolutional VAE would have;
* loss: ``−log p(x | z) + β · KL(q(z | x) ‖ N(0, I))``, a β-VAE with ``β = 0.1``. The plain
  ELBO (``β = 1``) gains nothing from a code here: with ``N`` equally likely free pixels the best
  ELBO is ``−log N`` both for a perfect code (reconstruction 0, KL ``log N``) and for none
  (reconstruction ``log N``, KL 0), and on Hallway the β = 1 fit collapsed to the second (KL
  0.06 nats after 3000 steps). At ``β = 0.1`` the code identifies the pixel (reconstruction
  0.27 nats), which is what RIG needs from it.

The representation is the posterior mean, tabulated for all pixels. The paper's RIG keeps
fine-tuning the VAE on its own rollouts; ours stays frozen after this fit (README, "Deviations").
:func:`get_vae_table` caches that table (10,000 × 16 numbers, where the VAE itself holds 7M
weights), so notebook 06's landscapes load it, shipped for Hallway's seed 0, instead of training.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from pclast_lite.baselines.features import PIXELS, normalise_table
from pclast_lite.core.cache import checkpoint_path, load_or_build, read_checkpoint, write_checkpoint
from pclast_lite.core.config.baselines import RIGConfig
from pclast_lite.core.device import DEVICE, gradient_step, with_threads
from pclast_lite.core.progress import progress
from pclast_lite.core.seeding import seed_everything
from pclast_lite.data.maze import TransitionDataset
from pclast_lite.envs.observation import GRID_SIZE, position_to_index
from pclast_lite.representation.encoders import POOL_FACTORS, CompactEncoder

SCHEMA_VERSION = 1
"""Version of a cached VAE table's record."""

VAE_FIELDS = ("vae_latent", "vae_hidden", "vae_lr", "vae_steps", "vae_batch", "vae_beta")
"""The fields of :class:`RIGConfig` the VAE's fit reads (its cache key); RIG's agent reads the
others."""


def sample_and_kl(mean: torch.Tensor, log_var: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """A reparameterised sample ``z`` of ``q(z | x) = N(mean, exp(log_var))`` and
    ``KL(q ‖ N(0, I))`` averaged over the batch: the two parts of a VAE's loss besides the
    reconstruction."""
    z = mean + torch.randn_like(mean) * (0.5 * log_var).exp()
    kl = 0.5 * (mean**2 + log_var.exp() - 1.0 - log_var).sum(dim=1).mean()
    return z, kl


class PixelVAE(nn.Module):
    """A VAE over one-hot images given by their pixel index (see the module docstring)."""

    def __init__(self, latent: int, hidden: int) -> None:
        super().__init__()
        self.encoder = CompactEncoder(latent_dim=2 * latent, hidden_dim=hidden)
        self.decoder_hidden = nn.Sequential(nn.Linear(latent, hidden), nn.ReLU())
        self.decoder_grids = nn.ModuleList(
            nn.Linear(hidden, (GRID_SIZE // f) ** 2) for f in POOL_FACTORS
        )

    def posterior(self, index: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and log-variance ``(B, latent)`` of ``q(z | x)`` for pixel indices ``(B,)``."""
        mean, log_var = self.encoder.forward_indices(index).chunk(2, dim=1)
        return mean, log_var.clamp(-10.0, 10.0)

    def logits(self, z: torch.Tensor) -> torch.Tensor:
        """Logits ``(B, 10000)`` of ``p(x | z)`` over the lit pixel."""
        hidden = self.decoder_hidden(z)
        total = torch.zeros(z.shape[0], GRID_SIZE, GRID_SIZE, device=z.device)
        for factor, layer in zip(POOL_FACTORS, self.decoder_grids, strict=True):
            side = GRID_SIZE // factor
            grid = layer(hidden).reshape(-1, side, side)
            total = total + grid.repeat_interleave(factor, 1).repeat_interleave(factor, 2)
        return total.reshape(-1, PIXELS)

    def loss(self, index: torch.Tensor, beta: float) -> tuple[torch.Tensor, dict[str, float]]:
        """The β-weighted negative ELBO averaged over the batch, with its two parts."""
        z, kl = sample_and_kl(*self.posterior(index))
        reconstruction = F.cross_entropy(self.logits(z), index)
        parts = {"reconstruction": reconstruction.item(), "kl": kl.item()}
        return reconstruction + beta * kl, parts


@with_threads
def train_vae(
    dataset: TransitionDataset, config: RIGConfig, seed: int
) -> tuple[np.ndarray, dict[str, float]]:
    """Fit the VAE to the walk's images; return the normalised mean-code table and last losses."""
    rng = seed_everything(seed)
    index = position_to_index(dataset.states)
    vae = PixelVAE(config.vae_latent, config.vae_hidden).to(DEVICE)
    # Fused: the encoder's and decoder's grid layers hold 7M weights between them.
    optimizer = torch.optim.Adam(vae.parameters(), lr=config.vae_lr, fused=True)
    parts: dict[str, float] = {}
    for _ in progress(range(config.vae_steps), config.vae_steps, "VAE"):
        sample = index[rng.integers(0, len(index), size=config.vae_batch)]
        batch = torch.as_tensor(sample, device=DEVICE)
        loss, parts = vae.loss(batch, config.vae_beta)
        gradient_step(optimizer, loss)
    with torch.no_grad():
        mean, _ = vae.posterior(torch.arange(PIXELS, device=DEVICE))
    return normalise_table(mean.cpu().numpy(), dataset.maze), parts


def get_vae_table(
    dataset: TransitionDataset, config: RIGConfig, seed: int
) -> tuple[np.ndarray, dict[str, float]]:
    """:func:`train_vae`'s table and last losses, fitted once and cached under the walk, the
    VAE's fields of ``config`` and ``seed`` (a shipped table is loaded where one matches)."""
    if not isinstance(config, RIGConfig):
        raise TypeError(f"config must be a RIGConfig; got {type(config).__name__}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be a non-negative int; got {seed!r}")
    expect = {
        "maze": dataset.maze.to_dict(),
        "dataset_sha256": dataset.sha256,
        "vae": {name: getattr(config, name) for name in VAE_FIELDS},
        "seed": seed,
    }
    path = checkpoint_path("baselines", f"{dataset.maze.name}-vae-table", expect)

    def load(found: Path) -> tuple[np.ndarray, dict[str, float]]:
        record, state = read_checkpoint(found, SCHEMA_VERSION, ("losses", "seconds"), expect)
        table = state.get("table")
        if table is None or tuple(table.shape) != (PIXELS, config.vae_latent):
            got = None if table is None else tuple(table.shape)
            raise ValueError(
                f"{found}: expected a 'table' of shape ({PIXELS}, {config.vae_latent}); got {got}"
            )
        return table.float().cpu().numpy(), record["losses"]

    def build() -> tuple[np.ndarray, dict[str, float]]:
        start = time.perf_counter()
        table, losses = train_vae(dataset, config, seed)
        record = {"schema_version": SCHEMA_VERSION, "losses": losses}
        record["seconds"] = time.perf_counter() - start
        write_checkpoint(path, {**record, **expect}, {"table": torch.from_numpy(table)})
        return table, losses

    return load_or_build(path, load, build)
