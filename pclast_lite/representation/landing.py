"""The landing model: a one-step inverse model with its own encoder, for the planner's last step.

The gap decomposition (notebook 10) finds most of the default planner's missing points in its
last step: with the true last action, taken when ψ's own test (eq. 3) says the goal is
reachable, most near misses finish. The refitted f₁ (:mod:`pclast_lite.representation.refine`)
reads φ, and φ does not resolve the last few pixels (0.01 each; the goal radius is 3): near the
goal f₁ can answer "no move", and the episode stalls there, or overshoot back and forth.

The landing model keeps every learned piece but learns its own code of the image for this one
job: an encoder ``e`` (the compact encoder, smaller) and a head ``g`` trained end to end on the
same offline walk with ACRO's inverse objective at ``k = 1`` only, as a regression,

    minimise  E_t ‖g(e(x_t), e(x_{t+1})) − a_t‖²,

so that nothing but the one-step displacement shapes ``e``. It sees only observations and
actions, like every other network here. ``PlannerConfig(finish="landing")`` takes its action
for the last step, when ψ rates the goal reachable.
"""

from __future__ import annotations

import time

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from pclast_lite.core.cache import checkpoint_path
from pclast_lite.core.config.base import expect_type
from pclast_lite.core.config.representation import LandingConfig
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.device import DEVICE, gradient_step, with_threads
from pclast_lite.core.progress import progress
from pclast_lite.data.maze import TransitionDataset, get_dataset
from pclast_lite.envs.maze import MAX_ACTION, Maze, get_maze
from pclast_lite.envs.observation import GRID_SIZE, pixel_center, position_to_index
from pclast_lite.representation.encoders import CompactEncoder
from pclast_lite.representation.networks import PclastModel, RefinedNetworks
from pclast_lite.representation.refine import cached_network


class LandingModel(nn.Module):
    """``g(e(x), e(x'))``: the action that moves from observation ``x`` to ``x'`` in one step."""

    def __init__(self, config: LandingConfig) -> None:
        super().__init__()
        self.encoder = CompactEncoder(config.latent_dim, config.hidden_dim)
        self.head = nn.Sequential(
            nn.Linear(2 * config.latent_dim, config.head_hidden),
            nn.GELU(),
            nn.Linear(config.head_hidden, config.head_hidden),
            nn.GELU(),
            nn.Linear(config.head_hidden, 2),
        )

    def forward(self, images: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        """Actions ``(B, 2)`` from observation images ``(B, 1, 100, 100)`` to goal images."""
        return self.head(torch.cat([self.encoder(images), self.encoder(goals)], dim=1))

    def forward_indices(self, pixels: torch.Tensor, goal_pixels: torch.Tensor) -> torch.Tensor:
        """The same function on one-hot images given by their flat pixel indices ``(B,)``."""
        encode = self.encoder.forward_indices
        return self.head(torch.cat([encode(pixels), encode(goal_pixels)], dim=1))


def fit_landing(
    dataset: TransitionDataset, config: LandingConfig, seed: int
) -> tuple[LandingModel, list[dict[str, float]]]:
    """Train a :class:`LandingModel` on ``dataset``'s transitions (the regression above)."""
    expect_type("config", config, LandingConfig)
    pixels = torch.as_tensor(position_to_index(dataset.states), device=DEVICE)
    actions = torch.as_tensor(dataset.actions, dtype=torch.float32, device=DEVICE)
    generator = torch.Generator(device=DEVICE).manual_seed(seed)
    with torch.random.fork_rng(devices=[]):  # the result depends on the config and seed alone
        torch.manual_seed(seed)
        model = LandingModel(config).to(DEVICE)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, config.steps)
    log, window, start = [], [], time.perf_counter()
    for step in progress(range(1, config.steps + 1), total=config.steps, desc="landing"):
        t = torch.randint(0, len(actions), (config.batch_size,), generator=generator)
        loss = F.mse_loss(model.forward_indices(pixels[t], pixels[t + 1]), actions[t])
        gradient_step(optimizer, loss, schedule)
        window.append(loss.item())
        if step % config.log_every == 0 or step == config.steps:
            seconds = time.perf_counter() - start
            log.append({"step": step, "loss": float(np.mean(window)), "seconds": seconds})
            window = []
    return model.eval(), log


def get_landing(
    maze: Maze | str,
    training_seed: int,
    settings: Settings,
    dataset: TransitionDataset | None = None,
) -> LandingModel:
    """The landing model of ``training_seed`` on the planning walk, trained once and cached.

    It does not read φ, so its cache key is the walk, ``settings.landing`` and the seed.
    """
    maze = get_maze(maze)
    expect_type("settings", settings, Settings)
    if isinstance(training_seed, bool) or not isinstance(training_seed, int) or training_seed < 0:
        raise ValueError(f"training_seed must be a non-negative int; got {training_seed!r}")
    dataset = get_dataset(maze, settings.planning_data) if dataset is None else dataset
    expect = {
        "maze": maze.to_dict(),
        "dataset_sha256": dataset.sha256,
        "landing": settings.landing.to_dict(),
        "seed": training_seed,
    }
    path = checkpoint_path("refined", f"{maze.name}-landing", expect)
    fit = with_threads(lambda: fit_landing(dataset, settings.landing, training_seed))
    network, _, _ = cached_network(path, expect, LandingModel(settings.landing).to(DEVICE), fit)
    return network


def action_errors(
    maze: Maze | str,
    model: PclastModel,
    refined: RefinedNetworks,
    moves: int,
    seed: int,
) -> dict[str, np.ndarray]:
    """How far each last-step model's action is from the true one, in pixels, on ``moves`` fresh
    free moves (uniform starts and actions that hit no wall).

    ``f1`` is the refitted one-step inverse model on φ, ``landing`` the landing model (if
    ``refined`` carries one) and ``pixels`` the displacement between the two pixels' centres: the
    best any model that sees only the one-hot images can do. Also ``size``, each move's length.
    """
    maze = get_maze(maze)
    rng = np.random.default_rng(seed)
    starts = maze.sample_free(rng, moves)
    actions = rng.uniform(-MAX_ACTION, MAX_ACTION, (moves, 2))
    ends = np.stack([maze.step(s, a) for s, a in zip(starts, actions, strict=True)])
    free = np.all(np.abs(ends - starts - actions) < 1e-9, axis=1)
    starts, ends, actions = starts[free], ends[free], actions[free]
    here, there = position_to_index(starts), position_to_index(ends)
    centre = pixel_center(*np.divmod(np.concatenate([here, there]), GRID_SIZE))
    predicted = {"pixels": centre[len(here) :] - centre[: len(here)]}
    with torch.no_grad():
        latents = torch.as_tensor(model.encode_positions(np.concatenate([starts, ends])))
        ones = torch.ones(len(starts), dtype=torch.long)
        f1, _ = refined.one_step_inverse(latents[: len(starts)], latents[len(starts) :], ones)
        predicted["f1"] = f1.double().numpy()
        if refined.landing is not None:
            pair = torch.as_tensor(here), torch.as_tensor(there)
            predicted["landing"] = refined.landing.forward_indices(*pair).double().numpy()
    clipped = {k: np.clip(v, -MAX_ACTION, MAX_ACTION) for k, v in predicted.items()}
    out = {k: GRID_SIZE * np.linalg.norm(v - actions, axis=1) for k, v in clipped.items()}
    out["size"] = GRID_SIZE * np.linalg.norm(actions, axis=1)
    return out
