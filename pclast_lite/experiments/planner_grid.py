"""The planner rows of notebooks 04 and 05 as a resumable grid: every maze, seed and planner.

``python -m pclast_lite planner-grid run --profile full`` scores the planner rows
(:func:`~pclast_lite.experiments.planner_rows.score_rows`) of each planner of :data:`PLANNERS`
with the planning model of every maze and training seed of ``Settings.eval``; ``... status``
counts the records. A run is one planner on one maze and seed: its record keeps every row's
summary and which of the harness's pairs it solved, one
``results/05_planner_grid/<run-id>.json`` per run. Records, resumption and failure isolation are
:mod:`pclast_lite.experiments.runner`'s.

In the full profile a run needs the planning model and refits of its seed (about 24 minutes on
one core where they are not shipped: seeds 1 and 2) and scores 100 pairs per row, so a notebook
reads the committed records (:func:`grid_summaries`) and runs only what has none.
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from pclast_lite.core.config.planning import PLANNER_ROWS, PlannerConfig
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.outputs import results_dir
from pclast_lite.core.seeding import seed_everything
from pclast_lite.data.maze import TransitionDataset, get_dataset
from pclast_lite.envs.maze import get_maze
from pclast_lite.evaluation.harness import Episode, evaluation_set, run_episode
from pclast_lite.experiments.planner_rows import planner_networks, score_rows
from pclast_lite.experiments.runner import check_maze_and_seed, ok_records
from pclast_lite.planning.hierarchy import Hierarchy
from pclast_lite.planning.planner import Planner

RowSummaries = dict[str, dict[str, Any]]
"""Per planner row: its summary (the harness's and :func:`planner_rows.summarize_row`'s keys,
its ``seconds``) and ``solved``, one 0/1 per pair of the harness."""

PLANNERS: dict[str, tuple[str, ...]] = {
    "paper": tuple(PLANNER_ROWS),
    "default": tuple(PLANNER_ROWS),
    "state-waypoints": ("2-level + PCLaSt", "5-level + PCLaSt"),
    "no-finish": ("2-level + PCLaSt",),
    "phi-target-finish": ("2-level + PCLaSt",),
    "cem-mean": ("2-level + PCLaSt",),
}
"""Planner name -> the rows it scores: the paper's settings (:meth:`PlannerConfig.paper`) and
the default (``Settings.planner``), notebook 05's; the default with walk states instead of
cluster centres as waypoints (``waypoints="state"``), also 05's; and notebook 04's last-step
rules, the default with one change each: no finish (``finish="none"``), the φ-space target
(``finish="phi_target"``), CEM's mean instead of a sample (``sample_output=False``)."""

_CHANGES: dict[str, dict[str, Any]] = {
    "state-waypoints": {"waypoints": "state"},
    "no-finish": {"finish": "none"},
    "phi-target-finish": {"finish": "phi_target"},
    "cem-mean": {"sample_output": False},
}


def planner_settings(planner: str, settings: Settings) -> Settings:
    """``settings`` with the planner named ``planner`` (:data:`PLANNERS`)."""
    if planner not in PLANNERS:
        raise ValueError(f"planner must be one of {list(PLANNERS)}; got {planner!r}")
    if planner == "paper":
        return dataclasses.replace(settings, planner=PlannerConfig.paper())
    config = dataclasses.replace(settings.planner, **_CHANGES.get(planner, {}))
    return dataclasses.replace(settings, planner=config)


@dataclass(frozen=True)
class PlannerGridRun:
    """One run of the grid: one planner's rows with one maze's planning model of one seed."""

    headline_metric: ClassVar[str] = "success_rate"

    planner: str
    """One of :data:`PLANNERS`."""

    maze: str
    """Preset maze name."""

    seed: int
    """Training seed of the planning model (and seed of the planners)."""

    def __post_init__(self) -> None:
        if self.planner not in PLANNERS:
            raise ValueError(f"planner must be one of {list(PLANNERS)}; got {self.planner!r}")
        check_maze_and_seed(self.maze, self.seed)

    @property
    def run_id(self) -> str:
        """File-name-safe identifier, e.g. ``paper-spiral-s1``."""
        return f"{self.planner}-{self.maze}-s{self.seed}"

    @property
    def row(self) -> str:
        """The planner: :func:`~pclast_lite.experiments.grid_report.status` counts its runs."""
        return self.planner

    @property
    def walk_key(self) -> str:
        """The maze's walk: every run of a maze plans on it."""
        return self.maze

    @property
    def cost_rank(self) -> int:
        """Smaller runs longer: a seed whose model is not shipped trains it first."""
        return -self.seed

    @staticmethod
    def folder(settings: Settings) -> Path:
        """Where the records live: ``<results>/05_planner_grid``."""
        return results_dir(settings) / "05_planner_grid"

    def walk(self, settings: Settings) -> TransitionDataset:
        """The planning models' walk of the run's maze (``settings.planning_data``)."""
        return get_dataset(self.maze, settings.planning_data)

    def rows(self, settings: Settings) -> list[str]:
        """The run's rows that ``settings.abstraction`` has the levels for."""
        deepest = len(settings.abstraction.clusters) + 1
        return [row for row in PLANNERS[self.planner] if PLANNER_ROWS[row][1] <= deepest]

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
            "planner": planner_settings(self.planner, settings).planner.to_dict(),
            "abstraction": settings.abstraction.to_dict(),
            "eval": evaluation,
            "rows": self.rows(settings),
        }

    def execute(self, settings: Settings, dataset: TransitionDataset) -> dict[str, Any]:
        """Score the run's rows; the record's metrics: ``rows`` (:data:`RowSummaries`) and
        ``success_rate``, its deepest row's."""
        seed_everything(self.seed)
        chosen = planner_settings(self.planner, settings)
        model, refined = planner_networks(dataset.maze, self.seed, chosen, dataset)
        rows = self.rows(settings)
        results = score_rows(model, refined, dataset, rows, chosen, self.seed)
        summaries = {
            row: {**summary, "solved": [int(e.success) for e in episodes]}
            for row, (episodes, summary) in results.items()
        }
        return {"metrics": {"success_rate": summaries[rows[-1]]["success_rate"], "rows": summaries}}


def planner_grid_runs(
    settings: Settings,
    planners: list[str] | None = None,
    mazes: list[str] | None = None,
    seeds: list[int] | None = None,
) -> list[PlannerGridRun]:
    """The runs of ``planners`` (default: all of :data:`PLANNERS`) on ``settings.eval``'s
    mazes and training seeds, optionally restricted."""
    runs = [
        PlannerGridRun(planner, maze, seed)
        for planner in (list(PLANNERS) if planners is None else planners)
        for maze in (settings.eval.mazes if mazes is None else mazes)
        for seed in (settings.eval.training_seeds if seeds is None else seeds)
    ]
    if not runs:
        raise ValueError("the filters select no run; see `python -m pclast_lite planner-grid -h`")
    return runs


def grid_summaries(
    planner: str, settings: Settings, n_jobs: int = 1, seeds: list[int] | None = None
) -> dict[tuple[str, int], RowSummaries]:
    """Every row summary of ``planner`` keyed by (maze, seed) over ``settings.eval`` (or only
    ``seeds``), from the grid's records: a run without a current record is run first, in
    ``n_jobs`` workers (:func:`~pclast_lite.experiments.runner.ok_records`)."""
    runs = planner_grid_runs(settings, [planner], seeds=seeds)
    records = ok_records(runs, settings, n_jobs)
    pairs = zip(runs, records, strict=True)
    return {(run.maze, run.seed): record["metrics"]["rows"] for run, record in pairs}


def replay(
    run: PlannerGridRun, row: str, index: int, hierarchy: Hierarchy, settings: Settings
) -> Episode:
    """Pair ``index`` of the harness run afresh by ``row`` of ``run``'s planner, with the
    abstraction ``hierarchy`` (the one ``settings.abstraction`` builds over the run's walk).

    The grid ran that pair after the pairs before it, with a random generator they had moved
    on, so the replay is another draw of the same planner: its path, and even its success, may
    differ from the record's.
    """
    if row not in PLANNERS[run.planner]:
        raise ValueError(f"row must be one of {list(PLANNERS[run.planner])}; got {row!r}")
    chosen = planner_settings(run.planner, settings)
    maze = get_maze(run.maze)
    model, refined = planner_networks(maze, run.seed, chosen, run.walk(settings))
    cost, levels = PLANNER_ROWS[row]
    agent = Planner(model, chosen.planner, hierarchy, levels, cost, seed=run.seed, refined=refined)
    pairs = evaluation_set(maze, settings.eval)
    if not 0 <= index < len(pairs.starts):
        raise ValueError(f"index must be in [0, {len(pairs.starts)}); got {index!r}")
    start, goal, budget = pairs.starts[index], pairs.goals[index], int(pairs.budgets[index])
    return run_episode(agent, maze, start, goal, budget)


def grid_runs(settings: Settings, args: argparse.Namespace) -> list[PlannerGridRun]:
    """The runs that ``python -m pclast_lite planner-grid``'s filters select (see
    :mod:`pclast_lite.experiments.cli`)."""
    return planner_grid_runs(settings, args.planners, args.mazes, args.seeds)
