"""Planning networks refitted on the final, frozen φ (beyond the paper).

The paper trains δ jointly with φ (§3.4, "we jointly optimize all of our architecture
components"), so δ chases a target that moves at every step and is still far from it when
training stops; notebook 04 measures what that costs the planner. Once φ is trained, two small
networks are refitted on it, from the same offline walk and nothing else:

* **δ**, the forward model, with §3.4's squared error ``‖φ(x_{t+1}) − δ(φ(x_t), a_t)‖²``;
* **f₁**, a one-step inverse model: ACRO's eq. (1) with ``k = 1`` only, ``f₁(φ(x_t), φ(x_{t+1}))
  ≈ a_t``, which the planner's last step uses (``PlannerConfig.finish = "inverse"``).

φ takes one value per observation pixel, so both are trained on a table of φ for the 10,000
pixels, indexed by the walk's pixels: no image is rendered and φ gets no gradient.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pclast_lite.checkpoint import load_or_build, read_checkpoint, write_checkpoint
from pclast_lite.config import RefineConfig, Settings, expect_type
from pclast_lite.data import TransitionDataset, cache_dir, get_dataset
from pclast_lite.device import DEVICE, with_threads
from pclast_lite.envs.maze import Maze, get_maze
from pclast_lite.envs.observation import GRID_SIZE, pixel_center, position_to_index
from pclast_lite.io import json_sha256
from pclast_lite.models import ForwardModel, InverseModel, PclastModel, RefinedNetworks
from pclast_lite.progress import progress
from pclast_lite.seeding import seed_everything
from pclast_lite.training import inverse_loss, planning_model

SCHEMA_VERSION = 1
"""Version of the refined-networks file layout."""


def pixel_latents(model: PclastModel) -> torch.Tensor:
    """φ of the one-hot observation of every pixel, in flat-index order, ``(10000, latent)``."""
    rows, cols = np.divmod(np.arange(GRID_SIZE * GRID_SIZE), GRID_SIZE)
    return torch.as_tensor(model.encode_positions(pixel_center(rows, cols)), device=DEVICE)


def _log_entry(step: int, values: list[float], start: float) -> dict[str, float]:
    return {"step": step, "loss": float(np.mean(values)), "seconds": time.perf_counter() - start}


def fit_forward_model(
    table: torch.Tensor, pixels: torch.Tensor, actions: torch.Tensor, config: RefineConfig
) -> tuple[ForwardModel, list[dict[str, float]]]:
    """δ with the squared error of §3.4 on ``(φ(x_t), a_t) → φ(x_{t+1})`` of the walk."""
    generator = torch.Generator(device=DEVICE).manual_seed(config.seed)
    delta = ForwardModel(table.shape[1], config.forward_hidden).to(DEVICE)
    optimizer = torch.optim.Adam(delta.parameters(), lr=config.lr)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, config.forward_steps)
    log, window, start = [], [], time.perf_counter()
    steps = range(1, config.forward_steps + 1)
    for step in progress(steps, total=config.forward_steps, desc="refine δ"):
        t = torch.randint(0, len(actions), (config.batch_size,), generator=generator)
        mean, _ = delta(table[pixels[t]], actions[t])
        loss = (table[pixels[t + 1]] - mean).pow(2).sum(dim=1).mean()
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        schedule.step()
        window.append(loss.item())
        if step % config.log_every == 0 or step == config.forward_steps:
            log.append(_log_entry(step, window, start))
            window = []
    return delta.eval(), log


def fit_one_step_inverse(
    model: PclastModel,
    table: torch.Tensor,
    pixels: torch.Tensor,
    actions: torch.Tensor,
    config: RefineConfig,
) -> tuple[InverseModel, list[dict[str, float]]]:
    """f₁: eq. (1) with ``k = 1`` on every transition of the walk, φ frozen."""
    generator = torch.Generator(device=DEVICE).manual_seed(config.seed + 1)
    cfg = model.config
    one_step = InverseModel(
        cfg.latent_dim, 1, cfg.k_embedding, cfg.inverse_hidden, cfg.action_bins
    ).to(DEVICE)
    optimizer = torch.optim.Adam(one_step.parameters(), lr=config.lr)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, config.inverse_steps)
    ones = torch.ones(config.batch_size, dtype=torch.long, device=DEVICE)
    log, window, start = [], [], time.perf_counter()
    steps = range(1, config.inverse_steps + 1)
    for step in progress(steps, total=config.inverse_steps, desc="refine f1"):
        t = torch.randint(0, len(actions), (config.batch_size,), generator=generator)
        s_t, s_next = table[pixels[t]], table[pixels[t + 1]]
        loss, _ = inverse_loss(one_step, cfg, s_t, s_next, ones, actions[t])
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        schedule.step()
        window.append(loss.item())
        if step % config.log_every == 0 or step == config.inverse_steps:
            log.append(_log_entry(step, window, start))
            window = []
    return one_step.eval(), log


@with_threads
def refine(model: PclastModel, dataset: TransitionDataset, config: RefineConfig) -> RefinedNetworks:
    """Refit δ and f₁ on ``model``'s frozen φ over the walk ``dataset``."""
    seed_everything(config.seed)
    start = time.perf_counter()
    with torch.no_grad():
        table = pixel_latents(model)
    pixels = torch.as_tensor(position_to_index(dataset.states), device=DEVICE)
    actions = torch.as_tensor(dataset.actions, dtype=torch.float32, device=DEVICE)
    delta, forward_log = fit_forward_model(table, pixels, actions, config)
    one_step, inverse_log = fit_one_step_inverse(model, table, pixels, actions, config)
    return RefinedNetworks(
        forward_model=delta,
        one_step_inverse=one_step,
        log={"forward": forward_log, "inverse": inverse_log},
        seconds=time.perf_counter() - start,
    )


_PARTS = ("forward_model", "one_step_inverse")


def save_refined(networks: RefinedNetworks, path: Path, meta: dict[str, Any]) -> Path:
    """Write both networks, their logs and ``meta`` to ``path`` atomically."""
    state = {
        f"{name}.{key}": value
        for name in _PARTS
        for key, value in getattr(networks, name).state_dict().items()
    }
    record = {"schema_version": SCHEMA_VERSION, "log": networks.log, "seconds": networks.seconds}
    return write_checkpoint(path, {**record, **meta}, state)


def load_refined(path: Path, model: PclastModel, expect: dict[str, Any]) -> RefinedNetworks:
    """Read and validate refined networks written by :func:`save_refined` for ``model``."""
    required = ("log", "seconds", "refine_config")
    record, state = read_checkpoint(path, SCHEMA_VERSION, required, expect)
    config, cfg = RefineConfig(**record["refine_config"]), model.config
    networks = RefinedNetworks(
        forward_model=ForwardModel(cfg.latent_dim, config.forward_hidden).to(DEVICE),
        one_step_inverse=InverseModel(
            cfg.latent_dim, 1, cfg.k_embedding, cfg.inverse_hidden, cfg.action_bins
        ).to(DEVICE),
        log=record["log"],
        seconds=float(record["seconds"]),
    )
    try:
        for name in _PARTS:
            prefix = f"{name}."
            part = {k[len(prefix) :]: v for k, v in state.items() if k.startswith(prefix)}
            getattr(networks, name).load_state_dict(part)
    except RuntimeError as error:
        raise ValueError(f"{path}: the weights do not fit the recorded sizes: {error}") from error
    networks.forward_model.eval()
    networks.one_step_inverse.eval()
    return networks


def get_refined(
    maze: Maze | str,
    training_seed: int,
    settings: Settings | None = None,
    dataset: TransitionDataset | None = None,
) -> tuple[PclastModel, RefinedNetworks]:
    """The planning model of ``training_seed`` and its refined δ and f₁, trained once and cached.

    The cache key covers the planning model's own (maze, walk, configs, seed) and
    ``settings.refine``.
    """
    maze = get_maze(maze)
    settings = Settings.for_profile() if settings is None else settings
    expect_type("settings", settings, Settings)
    dataset = get_dataset(maze, settings.planning_data) if dataset is None else dataset
    model = planning_model(maze, training_seed, settings, dataset)
    expect = {
        "maze": maze.to_dict(),
        "dataset_sha256": dataset.sha256,
        "model_config": model.config.to_dict(),
        "train_config": settings.planning_train_for(training_seed).to_dict(),
        "refine_config": settings.refine.to_dict(),
    }
    path = cache_dir() / "refined" / f"{maze.name}-{json_sha256(expect)[:16]}.pt"

    def build() -> RefinedNetworks:
        networks = refine(model, dataset, settings.refine)
        save_refined(networks, path, expect)
        return networks

    return model, load_or_build(path, lambda: load_refined(path, model, expect), build)
