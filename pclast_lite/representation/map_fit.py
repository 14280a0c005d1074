"""Maps ψ refitted on a trained, frozen φ: the map's own design choices, compared cheaply.

The paper's ψ only ever sees ``φ(·).detach()`` (eq. 6), so a map can be fitted afterwards on
the final φ without touching φ, f_AC or δ; the planner then runs unchanged with the new ψ
(:func:`with_map`). Two objectives:

* **contrastive** (paper eq. 3-6): positives x_{t+d} with d ~ U(1, d_m), negatives ``random``
  (x_r, r uniform over the walk; the paper) or ``hard`` (of a few random states, the one ψ
  currently places closest: what hard-negative mining would pick);
* **quasimetric** (beyond the paper, after QRL, Wang et al. 2023): ``d(a, b) = ‖ψ(a) − ψ(b)‖``
  must be at most 1 for every transition of the walk, and random pairs are pushed apart. The
  largest distances that obey the constraint are shortest-path step counts, so d learns the
  number of steps between two states, not just "within d_m steps or not". The constraint
  ``E[relu(d(x_t, x_{t+1}) − 1)²] ≤ ε²`` is enforced with a Lagrange multiplier λ ≥ 0 learnt
  by gradient ascent on the same optimizer. QRL learns an asymmetric quasimetric; this d is
  Euclidean, hence symmetric (a metric is a quasimetric), because the mazes' moves are
  reversible and the planner's clusters and costs are Euclidean in ψ's space.

After a quasimetric fit α = β = 0, so eq. (3)'s logit ``1 − d²`` rates a goal reachable exactly
when it is less than one step away (the planner's ``finish = "inverse"`` trigger).

As in :mod:`pclast_lite.representation.refine`, φ takes one value per observation pixel, so fitting
reads a table of φ for the 10,000 pixels indexed by the walk's pixels: no image is rendered.
"""

from __future__ import annotations

import copy
import time
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F

from pclast_lite.core.cache import checkpoint_path
from pclast_lite.core.config.base import expect_type
from pclast_lite.core.config.representation import MapFitConfig
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.device import DEVICE, gradient_step, with_threads
from pclast_lite.core.progress import progress
from pclast_lite.data.maze import TransitionDataset, get_dataset
from pclast_lite.envs.maze import Maze, get_maze
from pclast_lite.envs.observation import position_to_index
from pclast_lite.representation.losses import contrastive_loss
from pclast_lite.representation.networks import PclastMap, PclastModel
from pclast_lite.representation.refine import cached_network, pixel_latents
from pclast_lite.representation.training import frozen_model_key, planning_model

# ---------------------------------------------------------------------------------------------
# The objectives
# ---------------------------------------------------------------------------------------------


def hard_negatives(psi: PclastMap, s_t: torch.Tensor, candidates: torch.Tensor) -> torch.Tensor:
    """For each anchor ``s_t`` ``(B, d)``, the candidate of ``candidates`` ``(B, m, d)`` that ψ
    places closest (the highest reachability logit), ``(B, d)``; chosen without gradient."""
    with torch.no_grad():
        m_t = psi(s_t)
        m_c = psi(candidates.flatten(0, 1)).view(*candidates.shape[:2], -1)
        squared = (m_c - m_t[:, None]).pow(2).sum(dim=2)
        closest = squared.argmin(dim=1)
    return candidates[torch.arange(len(s_t)), closest]


def quasimetric_loss(
    psi: PclastMap,
    multiplier: torch.Tensor,
    s_t: torch.Tensor,
    s_next: torch.Tensor,
    s_a: torch.Tensor,
    s_b: torch.Tensor,
    config: MapFitConfig,
) -> tuple[torch.Tensor, dict[str, float]]:
    """The quasimetric map's Lagrangian for transitions ``(s_t, s_next)`` and random pairs
    ``(s_a, s_b)``.

    ``softplus(offset − d(a, b))`` pushes random pairs apart (its slope fades beyond
    ``offset`` steps); ``λ · E[relu(d(x_t, x_{t+1}) − 1)²]`` holds each transition within one
    step. ``multiplier`` is λ's log (λ = exp(raw), so Adam's steps of about one learning rate
    scale λ by a constant factor and it reaches large values in few steps); its gradient is that
    of ``−λ · (violation − ε²)``, so a descent step raises λ while the constraint is violated.
    """
    push = F.softplus(config.offset - (psi(s_a) - psi(s_b)).norm(dim=1)).mean()
    local = (psi(s_t) - psi(s_next)).norm(dim=1)
    violation = F.relu(local - 1.0).pow(2).mean()
    lam = multiplier.exp()
    bound = config.tolerance**2
    loss = push + lam.detach() * violation - lam * (violation.detach() - bound)
    return loss, {
        "push": push.item(),
        "violation": violation.item(),
        "multiplier": lam.item(),
        "step_distance": local.mean().item(),
    }


# ---------------------------------------------------------------------------------------------
# Fitting ψ on the frozen φ
# ---------------------------------------------------------------------------------------------


def _batch_loss(
    psi: PclastMap,
    multiplier: torch.Tensor,
    table: torch.Tensor,
    pixels: torch.Tensor,
    t: torch.Tensor,
    config: MapFitConfig,
    generator: torch.Generator,
) -> tuple[torch.Tensor, dict[str, float]]:
    """The objective of ``config`` on the batch of anchors ``t``, drawing its partners."""
    n = len(pixels) - 1
    batch = len(t)
    if config.objective == "quasimetric":
        a, b = torch.randint(0, n + 1, (2, batch), generator=generator)
        return quasimetric_loss(
            psi,
            multiplier,
            table[pixels[t]],
            table[pixels[t + 1]],
            table[pixels[a]],
            table[pixels[b]],
            config,
        )
    d = torch.randint(1, config.d_m + 1, (batch,), generator=generator)
    draws = 1 if config.negatives == "random" else config.hard_candidates
    r = torch.randint(0, n + 1, (batch, draws), generator=generator)
    s_t = table[pixels[t]]
    if config.negatives == "hard":
        s_neg = hard_negatives(psi, s_t, table[pixels[r]])
    else:
        s_neg = table[pixels[r[:, 0]]]
    return contrastive_loss(psi, s_t, table[pixels[t + d]], s_neg)


def fit_map(
    table: torch.Tensor,
    pixels: torch.Tensor,
    config: MapFitConfig,
    hidden: int = 512,
    out_dim: int = 32,
) -> tuple[PclastMap, list[dict[str, float]]]:
    """A fresh ψ (``hidden``-wide, ``out_dim``-d) fitted with ``config`` on the walk ``pixels``
    ``(n + 1,)`` (flat pixel indices of its states) through the frozen φ ``table``
    ``(10000, latent)``."""
    if table.ndim != 2 or pixels.ndim != 1:
        raise ValueError(
            f"table must be (pixels, latent) and pixels (n + 1,); got {tuple(table.shape)} and "
            f"{tuple(pixels.shape)}"
        )
    n = len(pixels) - 1
    if n <= config.d_m:
        raise ValueError(f"the walk ({n} steps) must be longer than d_m={config.d_m}")
    generator = torch.Generator(device=DEVICE).manual_seed(config.seed)
    with torch.random.fork_rng(devices=[]):  # the result depends on this config alone
        torch.manual_seed(config.seed)
        psi = PclastMap(table.shape[1], hidden, out_dim).to(DEVICE)
    multiplier = torch.zeros((), device=DEVICE, requires_grad=True)
    parameters = list(psi.parameters())
    if config.objective == "quasimetric":
        # α and β are unused by the quasimetric objective and set after it (module docstring).
        parameters = [*psi.net.parameters(), multiplier]
    optimizer = torch.optim.Adam(parameters, lr=config.lr)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, config.steps)
    batch, log, window, start = config.batch_size, [], [], time.perf_counter()
    for step in progress(range(1, config.steps + 1), total=config.steps, desc="fit ψ"):
        t = torch.randint(0, n - config.d_m + 1, (batch,), generator=generator)
        loss, parts = _batch_loss(psi, multiplier, table, pixels, t, config, generator)
        gradient_step(optimizer, loss, schedule)
        window.append(parts)
        if step % config.log_every == 0 or step == config.steps:
            entry = {key: float(np.mean([w[key] for w in window])) for key in window[0]}
            log.append({**entry, "step": step, "seconds": time.perf_counter() - start})
            window = []
    if config.objective == "quasimetric":
        with torch.no_grad():
            psi.alpha.zero_()
            psi.beta.zero_()
    return psi.eval(), log


def with_map(model: PclastModel, psi: PclastMap) -> PclastModel:
    """A copy of ``model`` whose ψ is ``psi`` (φ, f_AC, δ and the probe unchanged)."""
    first = psi.net[0] if isinstance(psi.net, torch.nn.Sequential) else None
    reads = first.in_features if isinstance(first, torch.nn.Linear) else model.config.latent_dim
    if reads != model.config.latent_dim:
        raise ValueError(
            f"psi reads {reads}-d latents; the model's φ gives {model.config.latent_dim}"
        )
    copied = copy.deepcopy(model)
    copied.map = copy.deepcopy(psi)
    return copied.eval()


def get_fitted_map(
    maze: Maze | str,
    training_seed: int,
    config: MapFitConfig,
    settings: Settings,
    dataset: TransitionDataset | None = None,
) -> tuple[PclastModel, list[dict[str, float]], float]:
    """The planning model of ``training_seed`` with a ψ fitted by ``config``, cached.

    Returns the model (with the new ψ), the fit's loss log and the seconds it took (as
    recorded). The cache key covers the planning model's maze, walk, configs and seed and all
    of ``config``.
    """
    maze = get_maze(maze)
    expect_type("settings", settings, Settings)
    expect_type("config", config, MapFitConfig)
    dataset = get_dataset(maze, settings.planning_data) if dataset is None else dataset
    model = planning_model(maze, training_seed, settings, dataset)
    cfg = model.config
    expect = {
        **frozen_model_key(model, dataset, settings.planning_train_for(training_seed)),
        "map_fit": config.to_dict(),
    }
    path: Path = checkpoint_path("maps", maze.name, expect)
    empty = PclastMap(cfg.latent_dim, cfg.map_hidden, cfg.map_dim).to(DEVICE)

    @with_threads
    def fit() -> tuple[PclastMap, list[dict[str, float]]]:
        with torch.no_grad():
            table = pixel_latents(model)
        pixels = torch.as_tensor(position_to_index(dataset.states), device=DEVICE)
        return fit_map(table, pixels, config, cfg.map_hidden, cfg.map_dim)

    psi, log, seconds = cached_network(path, expect, empty, fit)
    return with_map(model, psi), log, seconds
