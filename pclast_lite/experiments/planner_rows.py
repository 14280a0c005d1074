"""The planning experiments: the planner rows of paper Table 1 over mazes and training seeds.

A row is a low-level cost and a number of levels n (paper §4.4: n = 1 is the low-level planner
alone). :func:`evaluate_rows` builds one trained model's abstraction and scores every row on the
harness's pairs; :mod:`pclast_lite.experiments.planner_grid` does that for every maze and seed
of the settings, as a grid of records. Each row runs once with a step budget of at least
``EvalConfig.long_budget`` (100 steps in the full profile), and its success is read off the same
episodes at three budgets: the harness's ⌈2 · optimal⌉ + 10 (the headline numbers), 30 steps and
the long budget. Every
failed episode is sorted by :func:`~pclast_lite.evaluation.harness.outcome`, plus ``no path``
when the abstract graph (the nucleus filter) leaves no path from the start's cluster to the
goal's.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from pclast_lite.core.config.base import expect_type
from pclast_lite.core.config.planning import FIXED_BUDGET, LONG_BUDGET, PLANNER_ROWS
from pclast_lite.core.config.settings import Settings
from pclast_lite.data.maze import TransitionDataset, get_dataset
from pclast_lite.envs.maze import Maze, get_maze
from pclast_lite.evaluation.harness import (
    Episode,
    EvaluationSet,
    evaluate,
    evaluation_set,
    outcome,
    summarize,
    truncate,
)
from pclast_lite.planning.hierarchy import Hierarchy, build_hierarchy, mapped_walk
from pclast_lite.planning.planner import Planner
from pclast_lite.representation.landing import get_landing
from pclast_lite.representation.networks import PclastModel, RefinedNetworks
from pclast_lite.representation.refine import get_refined
from pclast_lite.representation.training import planning_model

OUTCOME_KEYS = ("no path", "near miss", "pinned", "detour")
"""The failure classes counted in every row's summary (as ``<class>_rate``, % of episodes)."""

RowResults = dict[str, tuple[list[Episode], dict[str, float]]]
"""Per row name: the episodes (at the harness budget) and the summary."""


def planner_networks(
    maze: Maze, training_seed: int, settings: Settings, dataset: TransitionDataset
) -> tuple[PclastModel, RefinedNetworks | None]:
    """The model of ``training_seed`` and, if ``settings.planner`` plans with them, the
    networks refitted on its φ, with the landing model if it finishes with one (each trained
    and cached on first use)."""
    if settings.planner.networks != "refined":
        return planning_model(maze, training_seed, settings, dataset), None
    model, refined = get_refined(maze, training_seed, settings, dataset)
    if settings.planner.finish == "landing":
        landing = get_landing(maze, training_seed, settings, dataset)
        refined = dataclasses.replace(refined, landing=landing)
    return model, refined


def failure_classes(
    episodes: list[Episode],
    pairs: EvaluationSet,
    model: PclastModel,
    hierarchy: Hierarchy | None,
) -> list[str]:
    """The outcome of each episode, with ``no path`` where the finest abstract graph has no
    path from the start's cluster to the goal's (only asked of failed episodes)."""
    classes = []
    finest = hierarchy.levels[0] if hierarchy is not None else None
    mapped = model.map_latents(model.encode_positions(np.concatenate([pairs.starts, pairs.goals])))
    n = len(pairs.starts)
    for i, episode in enumerate(episodes):
        label = outcome(episode, pairs.goals[i], pairs.maze)
        if label != "success" and finest is not None:
            start, goal = finest.assign(mapped[[i, n + i]])
            if finest.next_hops[start, goal] < 0:
                label = "no path"
        classes.append(label)
    return classes


def extended(pairs: EvaluationSet, long_budget: int) -> EvaluationSet:
    """``pairs`` with every budget raised to at least ``long_budget`` steps, so that success at
    the shorter budgets can be read off the same episodes (:func:`budget_rates`)."""
    return dataclasses.replace(pairs, budgets=np.maximum(pairs.budgets, long_budget))


def budget_rates(episodes: list[Episode], long_budget: int) -> dict[str, float]:
    """Success (%) of ``episodes`` (run with a budget of at least ``long_budget``) read at
    :data:`~pclast_lite.core.config.planning.FIXED_BUDGET` and at ``long_budget`` steps, as
    ``success_rate_<budget>``."""
    rates = {}
    for budget in sorted({FIXED_BUDGET, long_budget}):
        wins = [truncate(e, budget).success for e in episodes]
        rates[f"success_rate_{budget}"] = 100.0 * float(np.mean(wins))
    return rates


def summarize_row(
    episodes: list[Episode],
    pairs: EvaluationSet,
    model: PclastModel,
    hierarchy: Hierarchy | None,
    long_budget: int = LONG_BUDGET,
) -> tuple[list[Episode], dict[str, float]]:
    """Episodes run with a budget of ``long_budget`` steps (or more), scored at the harness
    budget, at :data:`~pclast_lite.core.config.planning.FIXED_BUDGET` and at ``long_budget``.

    The summary is the harness's at its own budget plus ``success_rate_30``,
    ``success_rate_<long_budget>`` and the ``<failure class>_rate`` of :data:`OUTCOME_KEYS`.
    """
    standard = [truncate(e, int(b)) for e, b in zip(episodes, pairs.budgets, strict=True)]
    summary = summarize(standard, pairs) | budget_rates(episodes, long_budget)
    classes = failure_classes(standard, pairs, model, hierarchy)
    for key in OUTCOME_KEYS:
        summary[f"{key.replace(' ', '_')}_rate"] = 100.0 * float(
            np.mean([c == key for c in classes])
        )
    return standard, summary


def check_rows(rows: Any, settings: Any) -> None:
    """Refuse, before any work, planner ``rows`` that are not a non-empty list of distinct
    :data:`PLANNER_ROWS` names whose levels ``settings.abstraction`` provides, or ``settings``
    that are not a :class:`Settings`."""
    expect_type("settings", settings, Settings)
    if isinstance(rows, str) or not isinstance(rows, list | tuple) or not rows:
        raise ValueError(f"rows must be a non-empty list of {list(PLANNER_ROWS)}; got {rows!r}")
    unknown = [row for row in rows if row not in PLANNER_ROWS]
    if unknown:
        raise ValueError(f"unknown planner rows {unknown}; accepted: {list(PLANNER_ROWS)}")
    if len(set(rows)) != len(rows):
        raise ValueError(f"rows lists a row twice: {list(rows)}")
    deepest = len(settings.abstraction.clusters) + 1
    deep = [row for row in rows if PLANNER_ROWS[row][1] > deepest]
    if deep:
        raise ValueError(
            f"rows {deep} need more levels than the {deepest} that settings.abstraction "
            f"(clusters {settings.abstraction.clusters}) provides"
        )


def evaluate_rows(
    maze: Maze | str, training_seed: int, rows: list[str], settings: Settings
) -> RowResults:
    """Evaluate the planner ``rows`` (names of :data:`PLANNER_ROWS`) with one trained model.

    The model is the planning model of ``training_seed`` (with ``settings.planner``'s networks,
    trained and cached if missing); the hierarchy (``settings.abstraction``) is built over its
    walk; every row runs on the same :func:`~pclast_lite.evaluation.harness.evaluation_set` with
    ``settings.planner`` and is seeded with ``training_seed``.
    """
    check_rows(rows, settings)
    maze = get_maze(maze)
    if isinstance(training_seed, bool) or not isinstance(training_seed, int) or training_seed < 0:
        raise ValueError(f"training_seed must be a non-negative int; got {training_seed!r}")
    dataset = get_dataset(maze, settings.planning_data)
    model, refined = planner_networks(maze, training_seed, settings, dataset)
    return score_rows(model, refined, dataset, rows, settings, training_seed)


def score_rows(
    model: PclastModel,
    refined: RefinedNetworks | None,
    dataset: TransitionDataset,
    rows: list[str],
    settings: Settings,
    seed: int,
) -> RowResults:
    """Score the planner ``rows`` of a given ``model`` (and its ``refined`` networks, if
    ``settings.planner`` plans with them) on the harness's pairs of ``dataset``'s maze: the
    hierarchy (``settings.abstraction``) is built over ψ of its walk and every row is seeded
    with ``seed``. :func:`evaluate_rows` with the planning model; the ablations with others."""
    check_rows(rows, settings)
    maze = dataset.maze
    hierarchy = build_hierarchy(mapped_walk(model, dataset), settings.abstraction)
    pairs = evaluation_set(maze, settings.eval)
    long_budget = settings.eval.long_budget
    long = extended(pairs, long_budget)
    results = {}
    for row in rows:
        cost, levels = PLANNER_ROWS[row]
        planner = Planner(
            model, settings.planner, hierarchy, levels, cost, seed=seed, refined=refined
        )
        episodes, timing = evaluate(planner, long)
        graph = hierarchy if levels > 1 else None
        standard, summary = summarize_row(episodes, pairs, model, graph, long_budget)
        summary["seconds"] = timing["seconds"]
        results[row] = (standard, summary)
    return results
