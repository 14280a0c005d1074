"""The six representations of the exogenous-noise study (notebook 07), trained alike.

* ``acro``: φ of the multi-step inverse model (paper eq. 1-2,
  :mod:`pclast_lite.representation.training`);
* ``pclast``: ψ∘φ, the PCLaSt map trained on φ.detach() (eq. 3-6), from the same model;
* ``inverse``: φ of a 1-step inverse model (Pathak et al., 2017): eq. 1-2 with K_max = 1;
* ``driml``: temporal InfoNCE (:mod:`~pclast_lite.representation.objectives.driml`);
* ``homer``: real-vs-imposter transition classification (:mod:`~.homer`);
* ``curl``: augmentation contrast with a momentum key encoder (:mod:`~.curl`).

Every one has the same encoder (:class:`~pclast_lite.representation.encoders.CompactEncoder`,
256-d), data (the exogenous-noise random walk), steps, batch size and learning rate.
:func:`get_representation` trains one or loads it from the cache. ``ExoConfig``'s remedies for
kept distractors (weight decay, group lasso, vector quantisation) apply to the three
inverse-model representations, :data:`INVERSE_MODELS`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pclast_lite.core.cache import checkpoint_path, load_or_build, read_checkpoint, write_checkpoint
from pclast_lite.core.config.base import expect_type
from pclast_lite.core.config.representation import ModelConfig, TrainConfig
from pclast_lite.core.config.studies import ExoConfig
from pclast_lite.core.device import DEVICE, gradient_step, torch_threads, with_threads
from pclast_lite.core.progress import progress
from pclast_lite.core.seeding import seed_everything
from pclast_lite.data.maze import TransitionDataset
from pclast_lite.representation.encoders import CompactEncoder
from pclast_lite.representation.networks import PclastMap, PclastModel
from pclast_lite.representation.objectives.curl import CurlObjective
from pclast_lite.representation.objectives.driml import DrimlObjective
from pclast_lite.representation.objectives.homer import HomerObjective
from pclast_lite.representation.training import TrainResult, get_trained

REPRESENTATIONS = ("acro", "pclast", "inverse", "driml", "homer", "curl")
"""The representations, in the order of the paper's Fig. 7 legend (PcLast second)."""

OBJECTIVES = ("driml", "homer", "curl")
"""The representations trained by a contrastive objective of this package."""

SCHEMA_VERSION = 1
"""Version of the contrastive representations' checkpoint layout."""


@dataclass
class Representation:
    """A trained representation: φ (and ψ for ``pclast``), with its training log and time."""

    name: str
    encoder: CompactEncoder
    map: PclastMap | None = None
    model: PclastModel | None = None
    """The whole PCLaSt model (δ, f_AC, probe) when the representation comes from one."""
    log: list[dict[str, float]] = field(default_factory=list)
    seconds: float = 0.0

    @torch.no_grad()
    def features(self, index: np.ndarray, batch: int = 8192) -> np.ndarray:
        """Features ``(n, d)`` of observations given by their lit pixels ``(n, m)``."""
        index = np.asarray(index, dtype=np.int64)
        self.encoder.eval()
        parts = []
        with torch_threads():
            for start in range(0, len(index), batch):
                chunk = torch.as_tensor(index[start : start + batch], device=DEVICE)
                latent = self.encoder.forward_indices(chunk)
                parts.append(self.map(latent) if self.map is not None else latent)
        return torch.cat(parts).cpu().numpy()

    @torch.no_grad()
    def image_features(self, images: np.ndarray) -> np.ndarray:
        """Features ``(n, d)`` of observation images ``(n, 1, 100, 100)``."""
        latent = self.encoder(torch.as_tensor(np.asarray(images), device=DEVICE))
        return (self.map(latent) if self.map is not None else latent).cpu().numpy()


def _objective(name: str, latent_dim: int, config: ExoConfig) -> torch.nn.Module:
    if name == "driml":
        return DrimlObjective(latent_dim, config.temperature)
    if name == "homer":
        return HomerObjective(latent_dim)
    return CurlObjective(latent_dim, config.curl_shift, config.curl_momentum)


@with_threads
def train_objective(
    name: str, dataset: TransitionDataset, config: ExoConfig
) -> tuple[CompactEncoder, list[dict[str, float]], float]:
    """Train φ with the objective ``name`` (one of :data:`OBJECTIVES`) on ``dataset``."""
    if name not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}; got {name!r}")
    rng = seed_everything(config.seed)
    latent_dim = ModelConfig().latent_dim
    encoder = CompactEncoder(latent_dim).to(DEVICE)
    objective = _objective(name, latent_dim, config).to(DEVICE)
    optimizer = torch.optim.Adam([*encoder.parameters(), *objective.parameters()], lr=config.lr)
    log: list[dict[str, float]] = []
    start = time.perf_counter()
    steps = config.representation_steps
    for step in progress(range(1, steps + 1), total=steps, desc=name):
        t = rng.integers(0, len(dataset), size=config.batch_size)
        loss = objective.loss(encoder, dataset, t, rng)
        if not torch.isfinite(loss):
            raise FloatingPointError(f"the {name} loss is not finite at step {step}")
        gradient_step(optimizer, loss)
        if isinstance(objective, CurlObjective):
            objective.after_step(encoder)
        if step % 50 == 0 or step == steps:
            log.append({"step": step, "loss": loss.item(), "seconds": time.perf_counter() - start})
    encoder.eval()
    return encoder, log, time.perf_counter() - start


INVERSE_MODELS = ("acro", "pclast", "inverse")
"""The representations read from a jointly trained PCLaSt model (the others: :data:`OBJECTIVES`)."""


def inverse_model_configs(name: str, config: ExoConfig) -> tuple[ModelConfig, TrainConfig]:
    """The :class:`ModelConfig` and :class:`TrainConfig` of the model that the representation
    ``name`` (one of :data:`INVERSE_MODELS`) comes from, with ``config``'s budget and remedies."""
    if name not in INVERSE_MODELS:
        raise ValueError(f"name must be one of {INVERSE_MODELS}; got {name!r}")
    expect_type("config", config, ExoConfig)
    model_config = ModelConfig(vq_codes=config.vq_codes)
    if name == "inverse":
        model_config = replace(model_config, k_max=1)
    train_config = TrainConfig(
        steps=config.representation_steps,
        batch_size=config.batch_size,
        lr=config.lr,
        seed=config.seed,
        encoder_weight_decay=config.encoder_weight_decay,
        first_layer_group_lasso=config.group_lasso,
    )
    return model_config, train_config


def model_representation(name: str, result: TrainResult) -> Representation:
    """The representation ``name`` (one of :data:`INVERSE_MODELS`) of a trained model: φ, or
    ψ∘φ for ``pclast``."""
    if name not in INVERSE_MODELS:
        raise ValueError(f"name must be one of {INVERSE_MODELS}; got {name!r}")
    expect_type("result", result, TrainResult)
    model = result.model
    return Representation(
        name=name,
        encoder=model.encoder,
        map=model.map if name == "pclast" else None,
        model=model,
        log=result.log,
        seconds=result.seconds,
    )


def get_representation(
    name: str, dataset: TransitionDataset, config: ExoConfig, root: Path | None = None
) -> Representation:
    """The representation ``name`` trained on ``dataset`` with ``config``'s budget (cached)."""
    if name not in REPRESENTATIONS:
        raise ValueError(f"representation must be one of {REPRESENTATIONS}; got {name!r}")
    expect_type("config", config, ExoConfig)
    if name in INVERSE_MODELS:
        model_config, train_config = inverse_model_configs(name, config)
        return model_representation(name, get_trained(dataset, model_config, train_config, root))
    if config.remedies:
        raise ValueError(
            f"the remedies {sorted(config.remedies)} apply to {INVERSE_MODELS} only; "
            f"{name!r} is trained by its own objective"
        )
    settings = {
        "name": name,
        "dataset_sha256": dataset.sha256,
        "exo_config": {
            key: value
            for key, value in config.to_dict().items()
            if key not in ("quality_transitions", "cql_steps", "probe_steps", "pairs", "clusters")
        },
    }
    path = checkpoint_path("representations", name, settings, root)

    def load(found: Path) -> Representation:
        record, state = read_checkpoint(found, SCHEMA_VERSION, ("log", "seconds"), settings)
        encoder = CompactEncoder(ModelConfig().latent_dim).to(DEVICE)
        encoder.load_state_dict(state)
        return Representation(name, encoder.eval(), log=record["log"], seconds=record["seconds"])

    def build() -> Representation:
        encoder, log, seconds = train_objective(name, dataset, config)
        record: dict[str, Any] = {"schema_version": SCHEMA_VERSION, "log": log, **settings}
        record["seconds"] = seconds
        write_checkpoint(path, record, encoder.state_dict())
        return Representation(name, encoder, log=log, seconds=seconds)

    return load_or_build(path, load, build)
