"""What the arm's baselines read (notebook 08's Table 1 rows): one vector per RGB scene, by
one of Table 1's four inputs (:class:`ArmInputs`): the pooled image (:func:`pooled_pixels`), φ
or ψ∘φ of the arm's model, or the posterior mean of RIG's VAE (:class:`ArmVAE`,
:func:`train_arm_vae`), each standardised on the walk's images (:func:`arm_inputs`).
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from pclast_lite.baselines.features import Standardiser
from pclast_lite.baselines.vae import sample_and_kl
from pclast_lite.core.config.baselines import RIGConfig
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.device import DEVICE, gradient_step, with_threads
from pclast_lite.core.progress import progress
from pclast_lite.core.seeding import seed_everything
from pclast_lite.data.arm import ArmDataset
from pclast_lite.envs.arm import IMAGE_SIZE
from pclast_lite.representation.training import arm_model

POOL = 4
"""Side of the pixel blocks the ``image`` input averages (84 → 21)."""

POOLED_DIM = 3 * (IMAGE_SIZE // POOL) ** 2
"""Length of the ``image`` input: 1323."""

STANDARDISE_STATES = 20_000
"""Walk states (at most) whose inputs fix each input's standardisation and RIG's reward scale."""

VAE_STATES = 100_000
"""Walk states (at most) whose pooled images the VAE is fitted to."""

BATCH = 4096
"""Images rendered and encoded at a time."""


def pooled_pixels(images: np.ndarray) -> np.ndarray:
    """``uint8`` images ``(n, 3, 84, 84)`` averaged over 4 × 4 blocks, in ``[0, 1]``:
    ``(n, 1323)`` float32."""
    images = np.asarray(images)
    if images.ndim != 4 or images.shape[1:] != (3, IMAGE_SIZE, IMAGE_SIZE):
        raise ValueError(f"expected arm images (n, 3, 84, 84); got shape {images.shape}")
    pooled = F.avg_pool2d(torch.as_tensor(images).float(), POOL) / 255.0
    return pooled.reshape(len(images), POOLED_DIM).numpy()


def _in_batches(encode: Callable[[np.ndarray], np.ndarray], dataset: ArmDataset, index: np.ndarray):
    parts = [
        encode(dataset.observations(index[i : i + BATCH])) for i in range(0, len(index), BATCH)
    ]
    return np.concatenate(parts).astype(np.float32)


class ArmInputs:
    """What a baseline sees of arm images: one Table 1 input, standardised on the walk.

    ``encode`` maps ``uint8`` images ``(n, 3, 84, 84)`` to raw features ``(n, d)``; calling the
    object returns them standardised, float32. ``learned`` marks the ``image`` input, which the
    learners read through a trained first layer rather than as it is.
    """

    def __init__(
        self,
        representation: str,
        encode: Callable[[np.ndarray], np.ndarray],
        dataset: ArmDataset,
        seed: int,
    ) -> None:
        self.representation = representation
        self.encode = encode
        self.learned = representation == "image"
        rng = np.random.default_rng(seed)
        count = min(STANDARDISE_STATES, len(dataset.states))
        picks = np.sort(rng.choice(len(dataset.states), count, replace=False))
        features = _in_batches(encode, dataset, picks)
        self.standardise = Standardiser(features)
        self.dim = features.shape[1]
        # RIG's reward unit: the mean input distance between two random walk states.
        pairs = rng.integers(0, len(picks), size=(2, 4096))
        scaled = self.standardise(features)
        self.mean_distance = float(
            np.linalg.norm(scaled[pairs[0]] - scaled[pairs[1]], axis=1).mean()
        )
        if not self.mean_distance > 0:
            raise ValueError(f"the {representation} input is constant over the walk")

    def __call__(self, images: np.ndarray) -> np.ndarray:
        """Standardised inputs ``(n, d)`` of images ``(n, 3, 84, 84)``."""
        return self.standardise(self.encode(np.asarray(images)))

    def walk_rows(self, dataset: ArmDataset) -> np.ndarray:
        """The inputs of every walk state, ``(len(dataset) + 1, d)``: CQL's feature table."""
        return _in_batches(self, dataset, np.arange(len(dataset.states)))


class ArmVAE(nn.Module):
    """RIG's VAE on the arm's pooled images: an MLP encoder to a diagonal Gaussian ``q(z | x)``
    and an MLP decoder to the mean of a unit-variance Gaussian ``p(x | z)`` over the 1323
    standardised pooled pixels; the loss is ``−log p(x | z) + β · KL(q ‖ N(0, I))``."""

    def __init__(self, latent: int, hidden: int) -> None:
        super().__init__()
        self.encoder = nn.Sequential(
            nn.Linear(POOLED_DIM, hidden), nn.LeakyReLU(), nn.Linear(hidden, 2 * latent)
        )
        self.decoder = nn.Sequential(
            nn.Linear(latent, hidden), nn.ReLU(), nn.Linear(hidden, POOLED_DIM)
        )

    def posterior(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and log-variance ``(B, latent)`` of ``q(z | x)`` for inputs ``(B, 1323)``."""
        mean, log_var = self.encoder(x).chunk(2, dim=1)
        return mean, log_var.clamp(-10.0, 10.0)

    def loss(self, x: torch.Tensor, beta: float) -> tuple[torch.Tensor, dict[str, float]]:
        """The β-weighted negative ELBO (nats, without the constant) averaged over the batch."""
        z, kl = sample_and_kl(*self.posterior(x))
        reconstruction = 0.5 * ((self.decoder(z) - x) ** 2).sum(dim=1).mean()
        parts = {"reconstruction": reconstruction.item(), "kl": kl.item()}
        return reconstruction + beta * kl, parts


@with_threads
def train_arm_vae(
    dataset: ArmDataset, config: RIGConfig, seed: int
) -> tuple[Callable[[np.ndarray], np.ndarray], dict[str, float]]:
    """Fit :class:`ArmVAE` to the pooled images of :data:`VAE_STATES` walk states; return its
    encoder (images → posterior mean) and the last losses."""
    rng = seed_everything(seed)
    count = min(VAE_STATES, len(dataset.states))
    picks = np.sort(rng.choice(len(dataset.states), count, replace=False))
    pixels = _in_batches(pooled_pixels, dataset, picks)
    standardise = Standardiser(pixels)
    data = torch.as_tensor(standardise(pixels), device=DEVICE)
    vae = ArmVAE(config.vae_latent, config.vae_hidden).to(DEVICE)
    optimizer = torch.optim.Adam(vae.parameters(), lr=config.vae_lr)
    parts: dict[str, float] = {}
    for _ in progress(range(config.vae_steps), config.vae_steps, "VAE"):
        batch = data[torch.as_tensor(rng.integers(0, len(data), size=config.vae_batch))]
        loss, parts = vae.loss(batch, config.vae_beta)
        gradient_step(optimizer, loss)
    vae.eval()

    @torch.no_grad()
    def encode(images: np.ndarray) -> np.ndarray:
        x = torch.as_tensor(standardise(pooled_pixels(images)), device=DEVICE)
        return vae.posterior(x)[0].cpu().numpy()

    return encode, parts


def arm_inputs(
    representation: str, dataset: ArmDataset, settings: Settings, seed: int
) -> tuple[ArmInputs, dict[str, Any]]:
    """The Table 1 input ``representation`` on the arm (see the module docstring), with what
    building it recorded (the VAE's last losses)."""
    extra: dict[str, Any] = {}
    if representation == "image":
        encode = pooled_pixels
    elif representation in ("acro", "pclast"):
        model = arm_model(settings.arm, dataset, settings, seed).model
        # Frozen copies in evaluation mode: the learners call them once per environment step,
        # where switching the whole model's mode (PclastModel.encode_images) cost 3x the forward.
        encoder = copy.deepcopy(model.encoder).eval()
        mapping = copy.deepcopy(model.map).eval() if representation == "pclast" else nn.Identity()

        @torch.no_grad()
        def encode(images: np.ndarray) -> np.ndarray:
            return mapping(encoder(torch.as_tensor(images, device=DEVICE))).cpu().numpy()

    elif representation == "vae":
        encode, extra["vae_losses"] = train_arm_vae(dataset, settings.rig, seed)
    else:
        raise ValueError(
            f"representation must be one of image, acro, pclast, vae; got {representation!r}"
        )
    return ArmInputs(representation, encode, dataset, seed), extra
