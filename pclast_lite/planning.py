"""The planning experiments: the planner rows of paper Table 1 over mazes and training seeds.

A row is a low-level cost and a number of levels n (paper §4.4: n = 1 is the low-level planner
alone). :func:`evaluate_rows` builds one trained model's abstraction and scores every row on the
harness's pairs; :func:`evaluate_grid` does that for every maze and seed of the settings, in
worker processes.
"""

from __future__ import annotations

from pclast_lite.config import Settings
from pclast_lite.data import get_dataset
from pclast_lite.device import run_parallel
from pclast_lite.envs.maze import Maze, get_maze
from pclast_lite.harness import Episode, evaluate, evaluation_set
from pclast_lite.hierarchy import build_hierarchy, mapped_walk
from pclast_lite.planner import Planner
from pclast_lite.training import planning_model

PLANNER_ROWS: dict[str, tuple[str, int]] = {
    "low-level + ACRO cost": ("acro", 1),
    "low-level + PCLaSt": ("pclast", 1),
    "2-level + PCLaSt": ("pclast", 2),
    "3-level + PCLaSt": ("pclast", 3),
    "4-level + PCLaSt": ("pclast", 4),
    "5-level + PCLaSt": ("pclast", 5),
}
"""The planner rows of paper Table 1 and §4.4: name -> (cost, levels n)."""

RowResults = dict[str, tuple[list[Episode], dict[str, float]]]
"""Per row name: the episodes and the harness's summary."""


def evaluate_rows(
    maze: Maze, training_seed: int, rows: list[str], settings: Settings
) -> RowResults:
    """Evaluate the planner ``rows`` (names of :data:`PLANNER_ROWS`) with one trained model.

    The model is :func:`~pclast_lite.training.planning_model` for ``training_seed`` (trained
    and cached if missing); the hierarchy (``settings.abstraction``) is built over its walk;
    every row runs on the same :func:`~pclast_lite.harness.evaluation_set` with
    ``settings.planner`` and is seeded with ``training_seed``.
    """
    unknown = [row for row in rows if row not in PLANNER_ROWS]
    if unknown:
        raise ValueError(f"unknown planner rows {unknown}; accepted: {list(PLANNER_ROWS)}")
    dataset = get_dataset(maze, settings.planning_data)
    model = planning_model(maze, training_seed, settings, dataset)
    hierarchy = build_hierarchy(mapped_walk(model, dataset), settings.abstraction)
    pairs = evaluation_set(maze, settings.eval)
    results = {}
    for row in rows:
        cost, levels = PLANNER_ROWS[row]
        planner = Planner(model, settings.planner, hierarchy, levels, cost, seed=training_seed)
        results[row] = evaluate(planner, pairs)
    return results


def evaluate_grid(
    rows: list[str], settings: Settings, n_jobs: int = 1
) -> dict[tuple[str, int], RowResults]:
    """:func:`evaluate_rows` for every maze and training seed of ``settings.eval``.

    Keys are ``(maze name, seed)``. ``n_jobs > 1`` runs the tasks in that many joblib worker
    processes, each single-threaded; the results do not depend on ``n_jobs``.
    """
    tasks = [(name, seed) for name in settings.eval.mazes for seed in settings.eval.training_seeds]
    args = [(get_maze(name), seed, rows, settings) for name, seed in tasks]
    outputs = run_parallel(evaluate_rows, args, n_jobs)
    return dict(zip(tasks, outputs, strict=True))
