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
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pclast_lite.core.cache import checkpoint_path, load_or_build, read_checkpoint, write_checkpoint
from pclast_lite.core.config.base import expect_type
from pclast_lite.core.config.representation import RefineConfig
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.device import DEVICE, gradient_step, with_threads
from pclast_lite.core.progress import progress
from pclast_lite.data.maze import TransitionDataset, get_dataset
from pclast_lite.envs.maze import MAX_ACTION, Maze, get_maze
from pclast_lite.envs.observation import GRID_SIZE, pixel_center, position_to_index
from pclast_lite.representation.losses import gaussian_nll, inverse_loss
from pclast_lite.representation.networks import (
    ForwardModel,
    InverseModel,
    PclastModel,
    RefinedNetworks,
)
from pclast_lite.representation.training import frozen_model_key, planning_model

SCHEMA_VERSION = 1
"""Version of the file layout of networks fitted on a frozen φ (here and in
:mod:`pclast_lite.representation.map_fit`)."""


def pixel_latents(model: PclastModel) -> torch.Tensor:
    """φ of the one-hot observation of every pixel, in flat-index order, ``(10000, latent)``."""
    rows, cols = np.divmod(np.arange(GRID_SIZE * GRID_SIZE), GRID_SIZE)
    return torch.as_tensor(model.encode_positions(pixel_center(rows, cols)), device=DEVICE)


def _log_entry(step: int, values: list[float], start: float) -> dict[str, float]:
    return {"step": step, "loss": float(np.mean(values)), "seconds": time.perf_counter() - start}


def fit_forward_model(
    table: torch.Tensor, pixels: torch.Tensor, actions: torch.Tensor, config: RefineConfig
) -> tuple[ForwardModel, list[dict[str, float]]]:
    """δ on ``(φ(x_t), a_t) → φ(x_{t+1})`` of the walk: §3.4's squared error by default.

    ``config.forward_horizon = H > 1`` rolls δ forward on its own predictions along H walk
    actions and sums the H errors; ``forward_loss = "nll"`` is the Gaussian likelihood instead.
    """
    generator = torch.Generator(device=DEVICE).manual_seed(config.seed)
    with torch.random.fork_rng(devices=[]):  # the result depends on this config alone
        torch.manual_seed(config.seed)
        delta = ForwardModel(table.shape[1], config.forward_hidden, config.forward_residual)
    delta = delta.to(DEVICE)
    optimizer = torch.optim.Adam(delta.parameters(), lr=config.lr)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, config.forward_steps)
    horizon = config.forward_horizon
    log, window, start = [], [], time.perf_counter()
    steps = range(1, config.forward_steps + 1)
    for step in progress(steps, total=config.forward_steps, desc="refine δ"):
        t = torch.randint(0, len(actions) - horizon + 1, (config.batch_size,), generator=generator)
        state, loss = table[pixels[t]], torch.zeros((), device=DEVICE)
        for ahead in range(horizon):
            mean, log_std = delta(state, actions[t + ahead])
            target = table[pixels[t + ahead + 1]]
            if config.forward_loss == "nll":
                error = gaussian_nll(target, mean, log_std)
            else:
                error = (target - mean).pow(2)
            loss = loss + error.sum(dim=1).mean()
            state = mean
        gradient_step(optimizer, loss, schedule)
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
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(config.seed + 1)
        one_step = InverseModel(
            cfg.latent_dim, 1, cfg.k_embedding, cfg.inverse_hidden, cfg.action_bins
        )
    one_step = one_step.to(DEVICE)
    optimizer = torch.optim.Adam(one_step.parameters(), lr=config.lr)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, config.inverse_steps)
    ones = torch.ones(config.batch_size, dtype=torch.long, device=DEVICE)
    log, window, start = [], [], time.perf_counter()
    steps = range(1, config.inverse_steps + 1)
    for step in progress(steps, total=config.inverse_steps, desc="refine f1"):
        t = torch.randint(0, len(actions), (config.batch_size,), generator=generator)
        s_t, s_next = table[pixels[t]], table[pixels[t + 1]]
        loss, _ = inverse_loss(one_step, cfg, s_t, s_next, ones, actions[t])
        gradient_step(optimizer, loss, schedule)
        window.append(loss.item())
        if step % config.log_every == 0 or step == config.inverse_steps:
            log.append(_log_entry(step, window, start))
            window = []
    return one_step.eval(), log


WalkArrays = tuple[torch.Tensor, torch.Tensor, torch.Tensor]
"""What the two fits read of a walk: a table of φ, the walk's rows of it, its actions."""


class _Walk:
    """The walk as refitting reads it: φ of every pixel, the walk's pixels and its actions."""

    def __init__(self, model: PclastModel, dataset: TransitionDataset) -> None:
        with torch.no_grad():
            self.table = pixel_latents(model)
        self.pixels = torch.as_tensor(position_to_index(dataset.states), device=DEVICE)
        self.actions = torch.as_tensor(dataset.actions, dtype=torch.float32, device=DEVICE)

    def arrays(self) -> WalkArrays:
        """``(table, pixels, actions)``, the arguments of the two fitting functions."""
        return self.table, self.pixels, self.actions


FORWARD_FIELDS = (
    "forward_steps",
    "forward_hidden",
    "forward_loss",
    "forward_residual",
    "forward_horizon",
    "batch_size",
    "lr",
    "seed",
    "log_every",
)
"""The :class:`RefineConfig` fields δ depends on (its cache key)."""

INVERSE_FIELDS = ("inverse_steps", "batch_size", "lr", "seed", "log_every")
"""The :class:`RefineConfig` fields f₁ depends on (its cache key)."""


def cached_network(
    path: Path,
    expect: dict[str, Any],
    empty: torch.nn.Module,
    fit: Callable[[], tuple[torch.nn.Module, list[dict[str, float]]]],
) -> tuple[torch.nn.Module, list[dict[str, float]], float]:
    """The network at ``path`` if its record matches ``expect``, else ``fit()``, saved there.

    Returns the network, its training log and the seconds its fit took (as recorded).
    """

    def load(found: Path) -> tuple[torch.nn.Module, list[dict[str, float]], float]:
        record, state = read_checkpoint(found, SCHEMA_VERSION, ("log", "seconds"), expect)
        try:
            empty.load_state_dict(state)
        except RuntimeError as error:
            raise ValueError(
                f"{found}: the weights do not fit the recorded sizes: {error}"
            ) from error
        return empty.eval(), record["log"], float(record["seconds"])

    def build() -> tuple[torch.nn.Module, list[dict[str, float]], float]:
        start = time.perf_counter()
        network, log = fit()
        seconds = time.perf_counter() - start
        record = {"schema_version": SCHEMA_VERSION, "log": log, "seconds": seconds}
        write_checkpoint(path, {**record, **expect}, network.state_dict())
        return network, log, seconds

    return load_or_build(path, load, build)


def cached_refits(
    maze: Maze,
    model: PclastModel,
    read_walk: Callable[[], WalkArrays],
    base: dict[str, Any],
    config: RefineConfig,
) -> RefinedNetworks:
    """δ and f₁ of ``model`` from the cache, each fitted first if missing; ``base`` is the
    frozen model's cache key, to which each network adds the fields it depends on.

    ``read_walk()`` gives the fits' arrays (called once, and only if a network must be trained):
    for a maze's one-hot walk φ of every pixel and the walk's pixels; for a walk whose
    observations light several pixels (notebook 07's noisy maze) φ of every step and the steps.
    """
    cfg = model.config
    walk: list[WalkArrays] = []

    def arrays() -> WalkArrays:
        if not walk:
            walk.append(read_walk())
        return walk[0]

    networks = {}
    for name, fields, empty, fit in (
        (
            "forward",
            FORWARD_FIELDS,
            ForwardModel(cfg.latent_dim, config.forward_hidden, config.forward_residual),
            lambda: fit_forward_model(*arrays(), config),
        ),
        (
            "inverse",
            INVERSE_FIELDS,
            InverseModel(cfg.latent_dim, 1, cfg.k_embedding, cfg.inverse_hidden, cfg.action_bins),
            lambda: fit_one_step_inverse(model, *arrays(), config),
        ),
    ):
        expect = {**base, name: {field: getattr(config, field) for field in fields}}
        path = checkpoint_path("refined", f"{maze.name}-{name}", expect)
        networks[name] = cached_network(path, expect, empty.to(DEVICE), with_threads(fit))
    (delta, forward_log, forward_s), (one_step, inverse_log, inverse_s) = (
        networks["forward"],
        networks["inverse"],
    )
    return RefinedNetworks(
        forward_model=delta,
        one_step_inverse=one_step,
        log={"forward": forward_log, "inverse": inverse_log},
        seconds=forward_s + inverse_s,
    )


def get_refined(
    maze: Maze | str,
    training_seed: int,
    settings: Settings,
    dataset: TransitionDataset | None = None,
) -> tuple[PclastModel, RefinedNetworks]:
    """The planning model of ``training_seed`` and its refined δ and f₁, trained once and cached.

    Each network is cached under the planning model's own key (maze, walk, configs, seed) and
    the :class:`RefineConfig` fields it depends on (:data:`FORWARD_FIELDS`,
    :data:`INVERSE_FIELDS`), so that variants of δ share one f₁.
    """
    maze = get_maze(maze)
    expect_type("settings", settings, Settings)
    dataset = get_dataset(maze, settings.planning_data) if dataset is None else dataset
    model = planning_model(maze, training_seed, settings, dataset)
    base = frozen_model_key(model, dataset, settings.planning_train_for(training_seed))
    return model, cached_refits(
        maze, model, lambda: _Walk(model, dataset).arrays(), base, settings.refine
    )


# ---------------------------------------------------------------------------------------------
# Measuring δ against the true dynamics (notebook 04)
# ---------------------------------------------------------------------------------------------

PIXELS_PER_UNIT = GRID_SIZE
"""Errors are reported in observation pixels (1 px = 0.01)."""


@dataclass
class ForwardErrors:
    """δ against the truth, through the model's probe, in pixels."""

    open_loop: np.ndarray
    """Mean error of δ's open-loop rollout ``k = 1..H`` steps along walk stretches, ``(H,)``."""

    probe_floor: np.ndarray
    """The probe's own error on the true latents of the same states, ``(H,)``."""

    no_motion: np.ndarray
    """The error of predicting that the agent stays where it started, ``(H,)``."""

    wall_predicted: np.ndarray
    """Predicted displacement ``(n, 2)`` of moves into a wall from within 0.03 of it."""

    wall_true: np.ndarray
    """The true displacement ``(n, 2)`` of the same moves (the wall stops them short)."""

    @property
    def wall_error(self) -> float:
        """Mean error (px) of the predicted displacement of blocked moves."""
        gap = np.linalg.norm(self.wall_predicted - self.wall_true, axis=1)
        return float(PIXELS_PER_UNIT * gap.mean())


_MAX_ROUNDS = 100
"""Sampling rounds :func:`blocked_moves` tries before it gives up on a maze."""


def _check_count(name: str, value: object, least: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < least:
        raise ValueError(f"{name} must be an int of at least {least}; got {value!r}")


def blocked_moves(
    maze: Maze, rng: np.random.Generator, n: int, within: float = 0.03
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` starts within ``within`` of a wall's surface with actions the wall cuts short.

    Returns starts, actions and the true next positions (each ``(n, 2)``); a move counts as
    blocked when the wall takes more than half of it.
    """
    _check_count("n", n, 1)
    starts, actions, landed = [], [], []
    for _ in range(_MAX_ROUNDS):
        if sum(len(s) for s in starts) >= n:
            break
        candidates = maze.sample_free(rng, 20 * n)
        near = candidates[maze.wall_distance(candidates) - maze.radius < within]
        if not len(near):
            continue
        tries = rng.uniform(-MAX_ACTION, MAX_ACTION, size=near.shape)
        moved = np.array([maze.step(start, move) for start, move in zip(near, tries, strict=True)])
        cut = np.linalg.norm(moved - near, axis=1) < 0.5 * np.linalg.norm(tries, axis=1)
        starts.append(near[cut])
        actions.append(tries[cut])
        landed.append(moved[cut])
    else:
        found = sum(len(s) for s in starts)
        if found < n:
            raise ValueError(
                f"{maze.name}: found {found} of {n} blocked moves within {within} of a wall in "
                f"{_MAX_ROUNDS} rounds of sampling; use a maze with walls, or a larger `within`"
            )
    return tuple(np.concatenate(parts)[:n] for parts in (starts, actions, landed))


@torch.no_grad()
def forward_errors(
    model: PclastModel,
    forward_model: ForwardModel,
    dataset: TransitionDataset,
    rng: np.random.Generator,
    rollouts: int = 2000,
    horizon: int = 10,
) -> ForwardErrors:
    """Open-loop errors of ``forward_model`` on ``rollouts`` walk stretches of ``horizon`` steps,
    and on ``rollouts // 4`` blocked moves at walls (:func:`blocked_moves`)."""
    _check_count("rollouts", rollouts, 4)
    _check_count("horizon", horizon, 1)
    probe = model.probe
    t0 = rng.integers(0, len(dataset) - horizon, rollouts)
    latent = torch.as_tensor(model.encode_positions(dataset.states[t0]), device=DEVICE)
    predicted = []
    for k in range(horizon):
        action = torch.as_tensor(dataset.actions[t0 + k], dtype=torch.float32, device=DEVICE)
        latent = forward_model(latent, action)[0]
        predicted.append(probe(latent).cpu().numpy())
    true = np.stack([dataset.states[t0 + k + 1] for k in range(horizon)])
    floor = np.stack([model.probe_positions(model.encode_positions(p)) for p in true])

    def mean_px(estimate: np.ndarray) -> np.ndarray:
        return PIXELS_PER_UNIT * np.linalg.norm(estimate - true, axis=2).mean(axis=1)

    starts, actions, landed = blocked_moves(dataset.maze, rng, rollouts // 4)
    now = torch.as_tensor(model.encode_positions(starts), device=DEVICE)
    moves = torch.as_tensor(actions, dtype=torch.float32, device=DEVICE)
    here = probe(now).cpu().numpy()
    there = probe(forward_model(now, moves)[0]).cpu().numpy()
    return ForwardErrors(
        open_loop=mean_px(np.stack(predicted)),
        probe_floor=mean_px(floor),
        no_motion=mean_px(np.broadcast_to(dataset.states[t0], true.shape)),
        wall_predicted=there - here,
        wall_true=landed - starts,
    )
