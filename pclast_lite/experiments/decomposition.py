"""Where the planner's last points go: the default n-level planner with parts replaced by the truth.

``python -m pclast_lite decomposition run --profile full`` scores, for every maze and training
seed of ``Settings.eval``, the rows of :data:`ROWS` and :data:`FIX_ROWS` on the harness's pairs
with the same step budgets as notebook 05's planner rows; ``... status`` counts the records.
Each row of :data:`ROWS` is the default n-level planner (``Settings.planner``, every level of
``Settings.abstraction``) with the parts it names taken from the truth
(:mod:`pclast_lite.planning.oracle`), except ``oracle``, which has no learned part at all: a
row's success minus the default's is what that part costs, against the truth's version of it
(the true geodesic's waypoint is one action ahead, where the abstract graph's is a cluster
ahead, so that row also measures how far ahead a waypoint should be). :data:`FIX_ROWS` are learned
changes to the default measured beside them (the landing model of
:mod:`pclast_lite.representation.landing`).

Every record also keeps, per row, the closest approach and the final distance (pixels) of each
near miss, which notebook 10 draws. Records, resumption and failure isolation are
:mod:`pclast_lite.experiments.runner`'s; one run (a maze and a seed) writes
``results/10_decomposition/<run-id>.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from pclast_lite.core.config.settings import Settings
from pclast_lite.core.outputs import results_dir
from pclast_lite.core.seeding import seed_everything
from pclast_lite.data.maze import TransitionDataset, get_dataset
from pclast_lite.envs.maze import PRESETS, Maze
from pclast_lite.evaluation.harness import (
    Agent,
    Episode,
    EvaluationSet,
    evaluate,
    evaluation_set,
    mean_and_standard_error,
)
from pclast_lite.experiments.planner_rows import (
    OUTCOME_KEYS,
    extended,
    failure_classes,
    planner_networks,
    summarize_row,
)
from pclast_lite.experiments.runner import check_maze_and_seed
from pclast_lite.planning.hierarchy import Hierarchy, build_hierarchy, mapped_walk
from pclast_lite.planning.oracle import GeodesicAgent, OraclePlanner
from pclast_lite.representation.networks import PclastModel, RefinedNetworks

ROWS: dict[str, tuple[str, ...] | None] = {
    "default": (),
    "true dynamics": ("dynamics",),
    "true reach test": ("reach",),
    "true last step": ("last_step",),
    "true reach test + last step": ("reach", "last_step"),
    "true geodesic": ("geodesic",),
    "all four true": ("dynamics", "reach", "last_step", "geodesic"),
    "oracle": None,
}
"""Row name -> the truths it takes (:data:`~pclast_lite.planning.oracle.TRUTHS`); ``None`` is
:class:`~pclast_lite.planning.oracle.GeodesicAgent`."""

FIX_ROWS: dict[str, dict[str, str]] = {"landing model": {"finish": "landing"}}
"""Learned fixes scored beside :data:`ROWS`: row name -> the ``PlannerConfig`` fields it changes
in the default planner (no truth)."""

SUMMARY_KEYS = (
    "success_rate",
    "spl",
    "near_rate",
    "mean_optimal_steps",
    "step_ms",
    *(f"{key.replace(' ', '_')}_rate" for key in OUTCOME_KEYS),
)
"""The summary keys a record keeps per row, beside success at the long budget
(``EvalConfig.long_rate_key``: ``success_rate_100`` in the full profile)."""


@dataclass(frozen=True)
class DecompositionRun:
    """One run of the decomposition: every row with one maze's model of one seed."""

    headline_metric: ClassVar[str] = "success_rate"

    maze: str
    """Preset maze name."""

    seed: int
    """Training seed of the planning model (and seed of the planners)."""

    def __post_init__(self) -> None:
        check_maze_and_seed(self.maze, self.seed)

    @property
    def run_id(self) -> str:
        """File-name-safe identifier, e.g. ``spiral-s1``."""
        return f"{self.maze}-s{self.seed}"

    @property
    def row(self) -> str:
        """The maze: :func:`~pclast_lite.experiments.grid_report.status` counts its seeds."""
        return self.maze

    @property
    def walk_key(self) -> str:
        """The maze's walk: every run of a maze trains on it."""
        return self.maze

    @property
    def cost_rank(self) -> int:
        """All runs cost about the same."""
        return 0

    @staticmethod
    def folder(settings: Settings) -> Path:
        """Where the records live: ``<results>/10_decomposition``."""
        return results_dir(settings) / "10_decomposition"

    def walk(self, settings: Settings) -> TransitionDataset:
        """The planning models' walk of the run's maze (``settings.planning_data``)."""
        return get_dataset(self.maze, settings.planning_data)

    def record_config(self, settings: Settings, dataset_sha256: str) -> dict[str, Any]:
        """The planning model, its refits, the planner, the abstraction and the harness."""
        evaluation = settings.eval.to_dict()
        for grid_field in ("mazes", "training_seeds"):
            evaluation.pop(grid_field)
        return {
            "model": settings.model.to_dict(),
            "train": settings.planning_train_for(self.seed).to_dict(),
            "data": settings.planning_data.to_dict(),
            "dataset_sha256": dataset_sha256,
            "refine": settings.refine.to_dict(),
            "planner": settings.planner.to_dict(),
            "abstraction": settings.abstraction.to_dict(),
            "eval": evaluation,
            "landing": settings.landing.to_dict(),
            "rows": {name: None if t is None else list(t) for name, t in ROWS.items()},
            "fix_rows": FIX_ROWS,
        }

    def execute(self, settings: Settings, dataset: TransitionDataset) -> dict[str, Any]:
        """Score every row (:func:`score_decomposition`); the record's metrics: ``rows`` (per
        row) and ``success_rate`` (the default's)."""
        seed_everything(self.seed)
        model, refined = networks(dataset, self.seed, settings)
        rows = score_decomposition(model, refined, dataset, settings, self.seed)
        # The runner's records carry a headline success rate: the default planner's.
        return {"metrics": {"success_rate": rows["default"]["success_rate"], "rows": rows}}


def networks(
    dataset: TransitionDataset, seed: int, settings: Settings
) -> tuple[PclastModel, RefinedNetworks | None]:
    """The planning model of ``seed`` and its refitted networks, with everything the rows of
    :data:`FIX_ROWS` plan with (trained and cached on first use)."""
    model, refined = planner_networks(dataset.maze, seed, settings, dataset)
    for row in FIX_ROWS:
        _, extra = planner_networks(dataset.maze, seed, row_settings(row, settings), dataset)
        if refined is not None and extra is not None and extra.landing is not None:
            refined = dataclasses.replace(refined, landing=extra.landing)
    return model, refined


def row_settings(row: str, settings: Settings) -> Settings:
    """``settings`` with the planner of ``row``: a :data:`FIX_ROWS` row changes it."""
    if row not in ROWS and row not in FIX_ROWS:
        raise ValueError(
            f"unknown decomposition row {row!r}; accepted: {list(ROWS) + list(FIX_ROWS)}"
        )
    planner = dataclasses.replace(settings.planner, **FIX_ROWS.get(row, {}))
    return dataclasses.replace(settings, planner=planner)


def row_agent(
    row: str,
    model: PclastModel,
    refined: RefinedNetworks | None,
    hierarchy: Hierarchy,
    maze: Maze,
    settings: Settings,
    seed: int,
) -> Agent:
    """The agent of one row: the default n-level planner with the row's truths (:data:`ROWS`)
    or its change (:data:`FIX_ROWS`), or the oracle."""
    planner = row_settings(row, settings).planner
    truths = ROWS.get(row, ())
    if truths is None:
        return GeodesicAgent(maze)
    levels = len(hierarchy.levels) + 1
    return OraclePlanner(
        model, planner, maze, truths, hierarchy, levels, seed=seed, refined=refined
    )


def near_miss_distances(
    episodes: list[Episode], pairs: EvaluationSet, classes: list[str]
) -> dict[str, list[float]]:
    """Closest approach and final distance to the goal (pixels) of each near miss."""
    closest, final = [], []
    for episode, goal, label in zip(episodes, pairs.goals, classes, strict=True):
        if label != "near miss":
            continue
        distance = 100.0 * np.linalg.norm(episode.positions - goal, axis=1)
        closest.append(round(float(distance.min()), 3))
        final.append(round(float(distance[-1]), 3))
    return {"closest_px": closest, "final_px": final}


def score_decomposition(
    model: PclastModel,
    refined: RefinedNetworks | None,
    dataset: TransitionDataset,
    settings: Settings,
    seed: int,
) -> dict[str, dict[str, Any]]:
    """Every row of :data:`ROWS` and :data:`FIX_ROWS` on the harness's pairs of ``dataset``'s
    maze: per row the :data:`SUMMARY_KEYS` and its near misses' distances
    (:func:`near_miss_distances`). ``refined`` must carry what the fixes need (the landing
    model: :func:`networks`)."""
    maze = dataset.maze
    hierarchy = build_hierarchy(mapped_walk(model, dataset), settings.abstraction)
    pairs = evaluation_set(maze, settings.eval)
    long_budget = settings.eval.long_budget
    long = extended(pairs, long_budget)
    keys = (*SUMMARY_KEYS, settings.eval.long_rate_key)
    out = {}
    for row in (*ROWS, *FIX_ROWS):
        agent = row_agent(row, model, refined, hierarchy, maze, settings, seed)
        episodes, timing = evaluate(agent, long)
        truths = ROWS.get(row, ())
        graph = hierarchy if truths is not None and "geodesic" not in truths else None
        standard, summary = summarize_row(episodes, pairs, model, graph, long_budget)
        # The classes near_miss_rate counts, so that the distances are of the same episodes.
        classes = failure_classes(standard, pairs, model, graph)
        out[row] = {key: summary[key] for key in keys}
        out[row]["seconds"] = timing["seconds"]
        out[row].update(near_miss_distances(standard, pairs, classes))
    return out


def decomposition_runs(
    settings: Settings, mazes: list[str] | None = None, seeds: list[int] | None = None
) -> list[DecompositionRun]:
    """The runs of ``settings.eval``'s mazes and training seeds, optionally restricted."""
    runs = [
        DecompositionRun(maze, seed)
        for maze in (settings.eval.mazes if mazes is None else mazes)
        for seed in (settings.eval.training_seeds if seeds is None else seeds)
    ]
    if not runs:
        raise ValueError("the filters select no run; see `python -m pclast_lite decomposition -h`")
    return runs


def grid_runs(settings: Settings, args: argparse.Namespace) -> list[DecompositionRun]:
    """The runs that ``python -m pclast_lite decomposition``'s filters select (see
    :mod:`pclast_lite.experiments.cli`)."""
    return decomposition_runs(settings, args.mazes, args.seeds)


TABLE_KEYS = ("success_rate", "near_miss_rate", "spl")
"""The metrics :func:`decomposition_table` averages over seeds."""


def decomposition_table(
    metrics: dict[tuple[str, int], dict[str, dict[str, Any]]],
) -> dict[tuple[str, str], dict[str, tuple[float, float]]]:
    """Per (row, maze), from the records' ``rows`` keyed by (maze, seed): the mean and standard
    error over seeds of :data:`TABLE_KEYS` and of ``points``, the row's success minus the
    default's on the same seed (the points that part costs)."""
    mazes = sorted({maze for maze, _ in metrics}, key=list(PRESETS).index)
    by_maze = {
        maze: [m for (name, _), m in sorted(metrics.items()) if name == maze] for maze in mazes
    }
    out = {}
    for row in (*ROWS, *FIX_ROWS):
        for maze, runs in by_maze.items():
            cell = {key: mean_and_standard_error([r[row][key] for r in runs]) for key in TABLE_KEYS}
            gains = [r[row]["success_rate"] - r["default"]["success_rate"] for r in runs]
            cell["points"] = mean_and_standard_error(gains)
            out[row, maze] = cell
    return out


def pooled_near_misses(
    metrics: dict[tuple[str, int], dict[str, dict[str, Any]]], row: str
) -> dict[str, np.ndarray]:
    """The closest approach and final distance (pixels) of every near miss of ``row``, pooled
    over the records' ``rows`` keyed by (maze, seed)."""
    return {
        kind: np.concatenate([rows[row][kind] for rows in metrics.values()])
        for kind in ("closest_px", "final_px")
    }
