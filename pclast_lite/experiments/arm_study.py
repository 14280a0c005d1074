"""Notebook 08's pipeline on the planar arm: model, probe, clusters and the planner rows.

Everything the mazes' notebooks do, on RGB images of the arm: φ, f_AC, ψ and δ trained jointly
on the random walk (:func:`arm_model`); a probe of the end-effector on frozen φ
(:func:`probe_effector`); the encoders' seconds per training step, timed side by side
(:func:`encoder_step_seconds`); k-means on ψ, compared in end-effector and joint space
(:func:`cluster_purity`); the hierarchy over the mapped walk and the planner rows of Table 1 on
seeded start and goal poses (:func:`arm_pairs`, :func:`evaluate_arm_rows`).

The arm has no walls, so the optimal step count of a pair is the straight end-effector move at
the largest per-step displacement (0.1 per coordinate): a lower bound, since joint limits and
the folded elbow can force a detour. Budgets are the mazes' ⌈2 · optimal⌉ + 10.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from pclast_lite.core.config.planning import LONG_BUDGET, PlannerConfig
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.config.studies import ArmConfig
from pclast_lite.data.arm import ArmDataset
from pclast_lite.envs.maze import MAX_ACTION
from pclast_lite.evaluation.harness import (
    Episode,
    EvaluationSet,
    arm_env,
    evaluate,
    summarize,
    truncate,
)
from pclast_lite.evaluation.metrics import fit_probe, kmeans, probe_rmse
from pclast_lite.experiments.planner_rows import PLANNER_ROWS, budget_rates, extended
from pclast_lite.planning.hierarchy import Hierarchy, build_hierarchy
from pclast_lite.planning.planner import Planner
from pclast_lite.representation.networks import PclastModel
from pclast_lite.representation.training import train

ARM_PLANNERS: dict[str, PlannerConfig] = {
    "paper": PlannerConfig.paper(),
    "default": PlannerConfig(networks="joint"),
}
"""The two planner configurations run on the arm: the paper's, and the repository's default
with the joint networks (the refitted δ and inverse model of notebook 04 are fitted on a maze's
pixel table and are not built for RGB encoders)."""


def encoder_step_seconds(
    encoders: tuple[str, ...],
    config: ArmConfig,
    dataset: ArmDataset,
    settings: Settings,
    seed: int = 0,
    steps: int = 10,
    rounds: int = 3,
) -> dict[str, float]:
    """Seconds per joint training step of each of ``encoders`` on the arm's walk, timed here.

    The encoders take turns for ``rounds`` rounds of ``steps`` steps each, and each keeps its
    fastest round, so that the machine's load falls on all of them alike.
    """
    if not encoders or rounds < 1:
        raise ValueError(f"give at least one encoder and one round; got {encoders!r}, {rounds!r}")
    train_config = dataclasses.replace(config.train(seed), steps=steps)
    best = {encoder: float("inf") for encoder in encoders}
    for _ in range(rounds):
        for encoder in encoders:
            model_config = dataclasses.replace(settings.model, encoder=encoder)
            # A fresh, uncached training run: a shipped model's seconds are another machine's.
            seconds = train(dataset, model_config, train_config).seconds / steps
            best[encoder] = min(best[encoder], seconds)
    return best


def probe_effector(
    model: PclastModel, dataset: ArmDataset, config: ArmConfig, seed: int = 0
) -> dict[str, float]:
    """RMSE of a probe fitted on frozen φ for the end-effector position, on held-out states.

    Returns the RMSE in table units and in % of the workspace width (the table's side), and the
    chance level (predicting the mean position).
    """
    rng = np.random.default_rng(seed)
    picks = rng.choice(len(dataset.states), size=config.probe_states, replace=False)
    split = int(0.8 * len(picks))
    latents = model.encode_dataset(dataset, picks)
    probe = fit_probe(latents[:split], dataset.states[picks[:split]], config.probe)
    with torch.no_grad():
        predicted = probe(torch.as_tensor(latents[split:], dtype=torch.float32)).double().numpy()
    truth = dataset.states[picks[split:]]
    chance = np.broadcast_to(dataset.states[picks[:split]].mean(axis=0), truth.shape)
    # probe_rmse reports maze pixels (0.01 of the unit square); the table is the unit square.
    rmse = probe_rmse(predicted, truth) / 100.0
    return {
        "rmse": rmse,
        "rmse_percent_of_width": 100.0 * rmse,
        "chance_rmse": probe_rmse(chance, truth) / 100.0,
    }


def mapped_states(model: PclastModel, dataset: ArmDataset, index: np.ndarray) -> np.ndarray:
    """ψ(φ(x)) of the walk's observations at ``index``."""
    return model.map_latents(model.encode_dataset(dataset, index))


def cluster_purity(labels: np.ndarray, values: np.ndarray, k: int) -> float:
    """Share of the variance of ``values`` ``(n, d)`` that the clusters ``labels`` explain
    (1 − within-cluster / total sum of squares): how tightly clusters sit in that space."""
    values = np.asarray(values, dtype=np.float64)
    total = np.sum((values - values.mean(axis=0)) ** 2)
    within = 0.0
    for c in range(k):
        members = values[labels == c]
        if len(members):
            within += np.sum((members - members.mean(axis=0)) ** 2)
    return float(1.0 - within / total)


def cluster_walk(
    model: PclastModel, dataset: ArmDataset, k: int, states: int, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """k-means labels of ψ on ``states`` walk states drawn with ``seed``, and their indices."""
    index = np.sort(np.random.default_rng(seed).choice(len(dataset.states), states, replace=False))
    labels, _ = kmeans(mapped_states(model, dataset, index), k, seed)
    return labels, index


def arm_hierarchy(model: PclastModel, dataset: ArmDataset, settings: Settings) -> Hierarchy:
    """The abstraction levels (``settings.abstraction``) over ψ of the whole walk."""
    walk = mapped_states(model, dataset, np.arange(len(dataset.states)))
    return build_hierarchy(walk, settings.abstraction)


class RandomAgent:
    """Uniformly random actions, seeded: the yardstick of the planner rows."""

    def __init__(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)

    def reset(self, goal_image: np.ndarray) -> None:
        """Nothing to prepare: the goal is ignored."""

    def act(self, observation: np.ndarray) -> np.ndarray:
        """A uniform action in ``[-0.2, 0.2]²``."""
        return self.rng.uniform(-MAX_ACTION, MAX_ACTION, size=2)


def evaluate_arm_rows(
    model: PclastModel,
    hierarchy: Hierarchy,
    pairs: EvaluationSet,
    rows: list[str],
    planner_config: PlannerConfig,
    seed: int = 0,
) -> dict[str, tuple[list[Episode], dict[str, float]]]:
    """Run the planner ``rows`` (names of :data:`PLANNER_ROWS`) on the arm's ``pairs``.

    As for the mazes, each row runs once with a budget of at least 100 steps and is scored at
    the pairs' budgets, at 30 and at 100 steps.
    """
    unknown = [row for row in rows if row not in PLANNER_ROWS]
    if unknown:
        raise ValueError(f"unknown planner rows {unknown}; accepted: {list(PLANNER_ROWS)}")
    long = extended(pairs, LONG_BUDGET)
    results = {}
    for row in rows:
        cost, levels = PLANNER_ROWS[row]
        planner = Planner(model, planner_config, hierarchy, levels, cost, seed=seed)
        episodes, timing = evaluate(planner, long, make_env=arm_env)
        standard = [truncate(e, int(b)) for e, b in zip(episodes, pairs.budgets, strict=True)]
        summary = summarize(standard, pairs) | budget_rates(episodes, LONG_BUDGET)
        summary["seconds"] = timing["seconds"]
        results[row] = (standard, summary)
    return results
