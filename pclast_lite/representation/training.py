"""Joint training of φ, f_AC, ψ, δ and the probe, with cached, validated checkpoints.

Every step draws one batch of time indices t from the walk and uses it for all four losses
(paper §3.2-3.4: "we jointly optimize all of our architecture components"):

* inverse (paper eq. 1-2): ``k ~ U(1, K_max)``; ``10 · ‖a_t − f_AC(φ(x_t), φ(x_{t+k}); k)‖²``
  plus ``0.01 ·`` cross-entropy of the binned action. The only loss whose gradient reaches φ.
* contrastive map (paper eq. 3-6): positive ``x_{t+d}``, ``d ~ U(1, d_m)``, negative ``x_r``
  with ``r`` uniform over the walk; ψ sees ``φ(·).detach()``. (The paper's Table 2 ablation,
  ``ModelConfig.contrastive_on = "phi"``, applies it to φ itself instead, so it reaches φ.)
* forward model (§3.4 and Appendix): Gaussian negative log-likelihood of
  ``φ(x_{t+1}).detach()`` under ``δ(φ(x_t).detach(), a_t)``.
* probe: squared error of the true position from ``φ(x_t).detach()``.

Each loss is one function of :mod:`pclast_lite.representation.losses`, named after its
equation.

Trained models are cached as :mod:`pclast_lite.core.cache` files: tensors and a JSON record
(configs and loss log included) with a schema version and checksums.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pclast_lite.core.cache import (
    checkpoint_path,
    load_or_build,
    read_checkpoint,
    weights_sha256,
    write_checkpoint,
)
from pclast_lite.core.config.base import expect_type
from pclast_lite.core.config.representation import DataConfig, ModelConfig, TrainConfig
from pclast_lite.core.config.settings import DEFAULT_PROFILE, Settings
from pclast_lite.core.config.studies import ArmConfig
from pclast_lite.core.device import DEVICE, gradient_step, with_threads
from pclast_lite.core.progress import progress
from pclast_lite.core.seeding import seed_everything
from pclast_lite.data.arm import ArmDataset
from pclast_lite.data.maze import TransitionDataset, get_dataset
from pclast_lite.envs.maze import Maze, get_maze
from pclast_lite.representation.encoders import CompactEncoder
from pclast_lite.representation.losses import (
    forward_loss,
    group_lasso_step,
    inverse_objective,
    map_objective,
)
from pclast_lite.representation.networks import PclastModel, QuantizedEncoder

SCHEMA_VERSION = 2
"""Version of the checkpoint layout; :func:`load_model` refuses any other."""

_RECORD_KEYS = ("model_config", "log", "seconds")


# ---------------------------------------------------------------------------------------------
# Batches and the training loop
# ---------------------------------------------------------------------------------------------


@dataclass
class Batch:
    """Indices into the walk's states for one step of the joint objective."""

    t: np.ndarray
    k: np.ndarray
    d: np.ndarray
    r: np.ndarray


def sample_batch(
    n_transitions: int, config: ModelConfig, batch_size: int, rng: np.random.Generator
) -> Batch:
    """The samples of eq. (2) and (6): t, k ~ U(1, K_max), d ~ U(1, d_m), r uniform.

    One ``t`` serves every loss (the paper trains all networks jointly); it is drawn from
    ``U(0, n − H)`` with ``H = max(K_max, d_m)``, so that x_{t+k} and x_{t+d} lie inside the walk.
    """
    horizon = max(config.k_max, config.d_m)
    if n_transitions <= horizon:
        raise ValueError(
            f"the walk ({n_transitions} steps) must be longer than max(k_max, d_m)={horizon}"
        )
    return Batch(
        t=rng.integers(0, n_transitions - horizon + 1, size=batch_size),
        k=rng.integers(1, config.k_max + 1, size=batch_size),
        d=rng.integers(1, config.d_m + 1, size=batch_size),
        r=rng.integers(0, n_transitions + 1, size=batch_size),
    )


def training_step(
    model: PclastModel, dataset: TransitionDataset, batch: Batch
) -> tuple[torch.Tensor, dict[str, float]]:
    """The joint loss of one batch (eq. 2 + eq. 6 + L_δ + probe); only eq. 2 reaches φ, and
    eq. 6 too under Table 2's ``contrastive_on = "phi"``."""
    inv, s_t, log = inverse_objective(model, dataset, batch.t, batch.k)
    anchor = s_t.detach()
    map_anchor = s_t if model.config.contrastive_on == "phi" else anchor
    ctr, log_map = map_objective(model, dataset, map_anchor, batch.t, batch.d, batch.r)
    with torch.no_grad():
        s_next = model.encode_at(dataset, batch.t + 1)
    a_t = torch.as_tensor(dataset.actions[batch.t], dtype=torch.float32, device=DEVICE)
    fwd, log_fwd = forward_loss(model.forward_model, anchor, a_t, s_next)
    true = torch.as_tensor(dataset.states[batch.t], dtype=torch.float32, device=DEVICE)
    probe = (model.probe(anchor) - true).pow(2).sum(dim=1).mean()
    log.update(log_map, **log_fwd, probe_mse=probe.item())
    if isinstance(model.encoder, QuantizedEncoder):
        # ModelConfig.vq_codes: the quantiser's codebook and commitment terms of this batch.
        vq = model.encoder.quantizer.take_loss()
        log["vq_loss"] = vq.item()
        return inv + ctr + fwd + probe + vq, log
    return inv + ctr + fwd + probe, log


@dataclass
class TrainResult:
    """A trained model with its loss log and the seconds training took."""

    model: PclastModel
    log: list[dict[str, float]] = field(default_factory=list)
    seconds: float = 0.0


Monitor = Callable[[PclastModel], dict[str, float]]
"""Extra entries of the loss log, read from the model being trained (e.g. weight norms)."""


def initial_model(model_config: ModelConfig, seed: int) -> tuple[PclastModel, np.random.Generator]:
    """The untrained model :func:`train` starts from with ``seed``, and the generator it then
    draws its batches from (so a study can measure the weights at initialisation)."""
    rng = seed_everything(seed)
    return PclastModel(model_config).to(DEVICE), rng


def _optimizer(model: PclastModel, config: TrainConfig) -> torch.optim.Optimizer:
    """Adam (the paper's), or AdamW with decay on φ alone under ``encoder_weight_decay``."""
    if not config.encoder_weight_decay:
        return torch.optim.Adam(model.parameters(), lr=config.lr, fused=True)
    # φ's own weights; a quantiser's codebook follows φ's outputs and is not decayed with them.
    decayed = [p for n, p in model.encoder.named_parameters() if not n.startswith("quantizer.")]
    chosen = {id(p) for p in decayed}
    rest = [p for p in model.parameters() if id(p) not in chosen]
    groups = [
        {"params": decayed, "weight_decay": config.encoder_weight_decay},
        {"params": rest, "weight_decay": 0.0},
    ]
    return torch.optim.AdamW(groups, lr=config.lr, fused=True)


def _log_entry(
    window: list[dict[str, float]], step: int, model: PclastModel, seconds: float
) -> dict[str, float]:
    """The window's mean losses, with the step, the map's α and β, and the seconds so far."""
    entry = {key: float(np.mean([w[key] for w in window])) for key in window[0]}
    entry.update(step=step, alpha=model.map.alpha.item(), beta=model.map.beta.item())
    entry["seconds"] = seconds
    return entry


@with_threads
def train(
    dataset: TransitionDataset,
    model_config: ModelConfig,
    train_config: TrainConfig,
    monitor: Monitor | None = None,
) -> TrainResult:
    """Train all networks jointly on ``dataset`` with Adam (paper Appendix).

    ``monitor``, if given, adds its entries to every entry of the loss log (its own time is not
    counted in the log's and the result's seconds). The remedies of :class:`TrainConfig` (weight
    decay on φ, a group lasso on φ's first layer) apply when set.
    """
    model, rng = initial_model(model_config, train_config.seed)
    if train_config.first_layer_group_lasso and not isinstance(model.encoder, CompactEncoder):
        raise ValueError(
            "first_layer_group_lasso needs the 'compact' encoder (its first layer has a row per "
            f"pixel or cell); got {model_config.encoder!r}"
        )
    model.centre_inputs(dataset, rng)
    model.train()
    optimizer = _optimizer(model, train_config)
    shrink = train_config.lr * train_config.first_layer_group_lasso
    log: list[dict[str, float]] = []
    start = time.perf_counter()
    monitored = 0.0
    window: list[dict[str, float]] = []
    for step in progress(range(1, train_config.steps + 1), total=train_config.steps, desc="train"):
        batch = sample_batch(len(dataset), model_config, train_config.batch_size, rng)
        loss, parts = training_step(model, dataset, batch)
        if not torch.isfinite(loss):
            raise FloatingPointError(
                f"the joint loss is not finite at step {step} ({parts}); lower the learning rate "
                "or check the loss weights. Nothing is saved."
            )
        gradient_step(optimizer, loss)
        if shrink:
            group_lasso_step(model.encoder, shrink)
        window.append(parts)
        if step % train_config.log_every == 0 or step == train_config.steps:
            entry = _log_entry(window, step, model, time.perf_counter() - start - monitored)
            if monitor is not None:
                before = time.perf_counter()
                entry.update(monitor(model))
                monitored += time.perf_counter() - before
            log.append(entry)
            window = []
    model.eval()
    return TrainResult(model=model, log=log, seconds=time.perf_counter() - start - monitored)


# ---------------------------------------------------------------------------------------------
# Checkpoints and the cache
# ---------------------------------------------------------------------------------------------


def save_model(result: TrainResult, path: str | Path, meta: dict[str, Any]) -> Path:
    """Write the model's state dict, configs and loss log to ``path`` atomically."""
    record = {
        "schema_version": SCHEMA_VERSION,
        "model_config": result.model.config.to_dict(),
        "log": result.log,
        "seconds": result.seconds,
        **meta,
    }
    return write_checkpoint(path, record, result.model.state_dict())


def load_model(path: str | Path, expect: dict[str, Any] | None = None) -> TrainResult:
    """Read and validate a checkpoint; ``expect`` lists meta entries that must match exactly."""
    path = Path(path)
    record, state = read_checkpoint(path, SCHEMA_VERSION, _RECORD_KEYS, expect or {})
    try:
        model = PclastModel(ModelConfig(**record["model_config"])).to(DEVICE)
        model.load_state_dict(state)
    except (TypeError, ValueError, RuntimeError) as error:
        raise ValueError(
            f"{path}: the weights do not fit the recorded architecture: {error}"
        ) from error
    model.eval()
    return TrainResult(model=model, log=record["log"], seconds=float(record["seconds"]))


def get_model(
    maze: Maze | str,
    model_config: ModelConfig | None = None,
    train_config: TrainConfig | None = None,
    data_config: DataConfig | None = None,
    root: Path | None = None,
    dataset: TransitionDataset | None = None,
) -> TrainResult:
    """Load the cached model for these settings, or train and cache it.

    Configurations left out are the paper's (those of :data:`DEFAULT_PROFILE`, in any profile);
    pass ``Settings.for_profile(...).model``, ``.train`` and ``.data`` for a profile's.
    ``dataset`` is the walk of ``data_config`` if the caller has loaded it already (it is checked,
    not trusted); otherwise it is loaded or collected. The cache key covers the maze, the dataset's
    checksum, both configs and the seed, so a changed setting trains a new model instead of
    reusing (or overwriting) another one.
    """
    maze = get_maze(maze)
    paper = Settings.for_profile(DEFAULT_PROFILE)
    model_config = paper.model if model_config is None else model_config
    train_config = paper.train if train_config is None else train_config
    data_config = paper.data if data_config is None else data_config
    for name, value, kind in (
        ("model_config", model_config, ModelConfig),
        ("train_config", train_config, TrainConfig),
        ("data_config", data_config, DataConfig),
    ):
        expect_type(name, value, kind)
    if dataset is None:
        dataset = get_dataset(maze, data_config, root)
    elif (dataset.maze, len(dataset), dataset.seed) != (
        maze,
        data_config.num_transitions,
        data_config.seed,
    ):
        raise ValueError(
            f"dataset ({dataset.maze.name!r}, {len(dataset)} transitions, seed {dataset.seed}) "
            f"is not the walk of {maze.name!r} that {data_config} describes"
        )
    return get_trained(dataset, model_config, train_config, root)


def get_trained(
    dataset: TransitionDataset,
    model_config: ModelConfig,
    train_config: TrainConfig,
    root: Path | None = None,
    monitor: Monitor | None = None,
) -> TrainResult:
    """Load the cached model trained on ``dataset`` (any walk, the exogenous-noise ones
    included) with these configs, or train and cache it; the key covers the dataset's checksum.

    ``monitor`` is :func:`train`'s, used only if the model is trained now (a cached model's log
    has the entries it was trained with)."""
    expect = {
        **dataset.source,
        "dataset_sha256": dataset.sha256,
        "model_config": model_config.to_dict(),
        "train_config": train_config.to_dict(),
    }
    name = dataset.source_name
    path = checkpoint_path("models", name, expect, root)

    def build() -> TrainResult:
        result = train(dataset, model_config, train_config, monitor)
        save_model(result, path, {k: v for k, v in expect.items() if k != "model_config"})
        return result

    return load_or_build(path, lambda found: load_model(found, expect), build)


def planning_model(
    maze: Maze | str,
    training_seed: int,
    settings: Settings,
    dataset: TransitionDataset | None = None,
) -> PclastModel:
    """The model the planners and the baselines use: ``settings.planning_*`` with this seed.

    These are the full-profile data and training in every profile (see
    :func:`pclast_lite.core.config.settings._quick`).
    ``dataset``, if given, must be the walk of ``settings.planning_data``.
    """
    expect_type("settings", settings, Settings)
    train_config = settings.planning_train_for(training_seed)
    result = get_model(maze, settings.model, train_config, settings.planning_data, dataset=dataset)
    return result.model


def frozen_model_key(
    model: PclastModel, dataset: TransitionDataset, train_config: TrainConfig
) -> dict[str, Any]:
    """The cache key of anything fitted on ``model``'s frozen φ (refitted δ and f₁, maps): the
    model's walk and configs, and the digest of its weights, so that a network fitted on the
    shipped (float16-rounded) model is never reused for a retrained one, or the other way."""
    return {
        "maze": dataset.maze.to_dict(),
        "dataset_sha256": dataset.sha256,
        "model_config": model.config.to_dict(),
        "train_config": train_config.to_dict(),
        "model_weights_sha256": weights_sha256(model.state_dict()),
    }


def arm_model(config: ArmConfig, dataset: ArmDataset, settings: Settings, seed: int) -> TrainResult:
    """φ, f_AC, ψ, δ and the joint probe trained on the arm's walk (cached), with the mazes'
    networks and losses and ``config``'s encoder, steps and batch size."""
    model_config = replace(settings.model, encoder=config.encoder)
    return get_trained(dataset, model_config, config.train(seed))
