"""The planning harness: fixed evaluation pairs, episodes, success, SPL and timing.

* Pairs: starts and goals drawn uniformly from the maze's free space with a fixed seed (paper:
  "we randomize the start and goal states from across the maze"), at least the success radius
  apart; the same pairs serve every planner, model and baseline.
* Success: the agent comes closer than 0.03 to the goal (paper Appendix) within
  ``ceil(budget_factor · optimal) + budget_extra`` steps, where ``optimal`` is the fewest
  steps the true dynamics need (:meth:`GeodesicOracle.optimal_steps`).
* SPL (Anderson et al., 2018): ``mean_i S_i · ℓ_i / max(p_i, ℓ_i)`` with ``ℓ_i`` the geodesic
  distance from start to goal and ``p_i`` the length of the path the agent took.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from pclast_lite.config import (
    AbstractionConfig,
    DataConfig,
    EvalConfig,
    ModelConfig,
    PlannerConfig,
    TrainConfig,
)
from pclast_lite.data import get_dataset
from pclast_lite.device import run_parallel
from pclast_lite.envs.maze import Maze, get_maze
from pclast_lite.envs.point_maze import SUCCESS_DISTANCE, PointMazeEnv
from pclast_lite.geometry import GeodesicOracle
from pclast_lite.hierarchy import build_hierarchy, mapped_walk
from pclast_lite.planner import Planner
from pclast_lite.progress import progress
from pclast_lite.training import PclastModel, get_model

PLANNER_ROWS: dict[str, tuple[str, int]] = {
    "low-level + ACRO cost": ("acro", 1),
    "low-level + PCLaSt": ("pclast", 1),
    "2-level + PCLaSt": ("pclast", 2),
    "3-level + PCLaSt": ("pclast", 3),
    "4-level + PCLaSt": ("pclast", 4),
    "5-level + PCLaSt": ("pclast", 5),
}
"""The planner rows of paper Table 1 and §4.4: name -> (cost, levels n)."""


@lru_cache(maxsize=8)
def _oracle(maze: Maze) -> GeodesicOracle:
    # Building the step graph takes seconds; notebooks and tests ask for the same maze often.
    return GeodesicOracle(maze)


NEAR_DISTANCE = 0.1
"""The goal's neighbourhood for ``near_rate``: the paper's outermost dense-reward band."""


@dataclass
class EvaluationSet:
    """Start/goal pairs of one maze with their optimal step counts and geodesic lengths."""

    maze: Maze
    starts: np.ndarray
    goals: np.ndarray
    optimal_steps: np.ndarray
    optimal_length: np.ndarray
    budgets: np.ndarray


def evaluation_set(
    maze: Maze | str, config: EvalConfig, oracle: GeodesicOracle | None = None
) -> EvaluationSet:
    """The fixed, seeded pairs of ``maze`` for ``config`` (the oracle is built if not given)."""
    maze = get_maze(maze)
    oracle = oracle or _oracle(maze)
    rng = np.random.default_rng(config.pair_seed)
    starts, goals = np.empty((0, 2)), np.empty((0, 2))
    while len(starts) < config.pairs:
        a, b = maze.sample_free(rng, config.pairs), maze.sample_free(rng, config.pairs)
        far = np.linalg.norm(a - b, axis=1) >= SUCCESS_DISTANCE
        starts, goals = np.concatenate([starts, a[far]]), np.concatenate([goals, b[far]])
    starts, goals = starts[: config.pairs], goals[: config.pairs]
    optimal = oracle.optimal_steps(starts, goals)
    budgets = np.ceil(config.budget_factor * optimal).astype(np.int64) + config.budget_extra
    return EvaluationSet(maze, starts, goals, optimal, oracle.distance(starts, goals), budgets)


@dataclass
class Episode:
    """One executed episode: the positions visited and the seconds each step planned."""

    positions: np.ndarray
    success: bool
    high_level_seconds: list[float] = field(default_factory=list)
    low_level_seconds: list[float] = field(default_factory=list)

    @property
    def steps(self) -> int:
        """Environment steps taken."""
        return len(self.positions) - 1

    @property
    def path_length(self) -> float:
        """Length of the path the agent moved along."""
        return float(np.linalg.norm(np.diff(self.positions, axis=0), axis=1).sum())


def run_episode(
    planner: Planner, maze: Maze, start: np.ndarray, goal: np.ndarray, budget: int
) -> Episode:
    """Run ``planner`` from ``start`` towards ``goal`` for at most ``budget`` steps."""
    env = PointMazeEnv(maze, max_episode_steps=int(budget))
    observation, info = env.reset(options={"start": start, "goal": goal})
    planner.reset(info["goal_image"])
    first_high, first_low = len(planner.high_level_seconds), len(planner.low_level_seconds)
    positions = [env.position]
    terminated = truncated = False
    while not (terminated or truncated):
        action = planner.act(observation["observation"])
        observation, _, terminated, truncated, _ = env.step(action)
        positions.append(env.position)
    return Episode(
        positions=np.array(positions),
        success=bool(terminated),
        high_level_seconds=planner.high_level_seconds[first_high:],
        low_level_seconds=planner.low_level_seconds[first_low:],
    )


def spl(success: np.ndarray, optimal_length: np.ndarray, path_length: np.ndarray) -> float:
    """Success weighted by path length: ``mean_i S_i · ℓ_i / max(p_i, ℓ_i)``."""
    success = np.asarray(success, dtype=np.float64)
    optimal_length = np.asarray(optimal_length, dtype=np.float64)
    path_length = np.asarray(path_length, dtype=np.float64)
    if not success.shape == optimal_length.shape == path_length.shape or success.ndim != 1:
        raise ValueError("success, optimal_length and path_length must be 1-d of equal length")
    if np.any(optimal_length <= 0):
        raise ValueError("optimal lengths must be positive (start and goal must differ)")
    return float(np.mean(success * optimal_length / np.maximum(path_length, optimal_length)))


def summarize(episodes: list[Episode], pairs: EvaluationSet) -> dict[str, float]:
    """Success rate (%), SPL, mean steps of successful episodes and per-step planning time.

    ``near_rate`` is the percentage of episodes that came within :data:`NEAR_DISTANCE` of the
    goal at some step: it separates getting to the goal's neighbourhood from the final approach.
    """
    if len(episodes) != len(pairs.starts):
        raise ValueError(
            f"expected {len(pairs.starts)} episodes, one per pair; got {len(episodes)}"
        )
    success = np.array([e.success for e in episodes])
    lengths = np.array([e.path_length for e in episodes])
    high = np.concatenate([e.high_level_seconds for e in episodes])
    low = np.concatenate([e.low_level_seconds for e in episodes])
    steps = [e.steps for e in episodes if e.success]
    closest = np.array(
        [
            np.linalg.norm(e.positions - g, axis=1).min()
            for e, g in zip(episodes, pairs.goals, strict=True)
        ]
    )
    return {
        "success_rate": 100.0 * float(success.mean()),
        "near_rate": 100.0 * float((closest < NEAR_DISTANCE).mean()),
        "spl": spl(success, pairs.optimal_length, lengths),
        "mean_steps": float(np.mean(steps)) if steps else math.nan,
        "mean_optimal_steps": float(pairs.optimal_steps[success].mean()) if steps else math.nan,
        "high_level_ms": 1e3 * float(high.mean()),
        "low_level_ms": 1e3 * float(low.mean()),
    }


def evaluate(planner: Planner, pairs: EvaluationSet) -> tuple[list[Episode], dict[str, float]]:
    """Run one episode per pair and summarise; the summary also has the wall ``seconds``."""
    start = time.perf_counter()
    triples = zip(pairs.starts, pairs.goals, pairs.budgets, strict=True)
    episodes = [
        run_episode(planner, pairs.maze, s, g, b)
        for s, g, b in progress(triples, total=len(pairs.starts), desc="episodes")
    ]
    summary = summarize(episodes, pairs)
    summary["seconds"] = time.perf_counter() - start
    return episodes, summary


def mean_and_standard_error(values: list[float] | np.ndarray) -> tuple[float, float]:
    """Mean and standard error (``std / sqrt(n)``, ``ddof = 1``; 0 for a single value)."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        raise ValueError("need at least one value")
    if values.size == 1:
        return float(values[0]), 0.0
    return float(values.mean()), float(values.std(ddof=1) / math.sqrt(values.size))


def planning_model(maze: Maze | str, training_seed: int) -> PclastModel:
    """The model the planning harness uses: full-profile data and training, in every profile.

    The quick profile trims mazes, seeds and pairs but not the model: a 1000-step model cannot
    plan (measured on Hallway: 5 % success for every planner row, against 55-70 % for the
    2-level planner with the 5000-step model).
    """
    train_config = replace(TrainConfig.for_profile("full"), seed=training_seed)
    return get_model(maze, ModelConfig(), train_config, DataConfig.for_profile("full")).model


def evaluate_rows(
    maze: Maze | str,
    training_seed: int,
    rows: list[str],
    eval_config: EvalConfig,
    planner_config: PlannerConfig,
    abstraction_config: AbstractionConfig,
) -> dict[str, tuple[list[Episode], dict[str, float]]]:
    """Evaluate the planner ``rows`` (names of :data:`PLANNER_ROWS`) with one trained model.

    The model is :func:`planning_model` for ``training_seed`` (trained and cached if missing);
    the hierarchy is built over its dataset; every row runs on the same :func:`evaluation_set`
    and its planner is seeded with ``training_seed``.
    """
    unknown = [row for row in rows if row not in PLANNER_ROWS]
    if unknown:
        raise ValueError(f"unknown planner rows {unknown}; accepted: {list(PLANNER_ROWS)}")
    maze = get_maze(maze)
    model = planning_model(maze, training_seed)
    dataset = get_dataset(maze, DataConfig.for_profile("full"))
    hierarchy = build_hierarchy(mapped_walk(model, dataset), abstraction_config)
    pairs = evaluation_set(maze, eval_config)
    results = {}
    for row in rows:
        cost, levels = PLANNER_ROWS[row]
        planner = Planner(model, planner_config, hierarchy, levels, cost, seed=training_seed)
        results[row] = evaluate(planner, pairs)
    return results


def evaluate_grid(
    rows: list[str],
    eval_config: EvalConfig,
    planner_config: PlannerConfig,
    abstraction_config: AbstractionConfig,
    n_jobs: int = 1,
) -> dict[tuple[str, int], dict[str, tuple[list[Episode], dict[str, float]]]]:
    """:func:`evaluate_rows` for every maze and training seed of ``eval_config``.

    ``n_jobs > 1`` runs the (maze, seed) tasks in that many joblib worker processes, each
    single-threaded; the results do not depend on ``n_jobs``.
    """
    tasks = [(maze, seed) for maze in eval_config.mazes for seed in eval_config.training_seeds]
    args = [
        (maze, seed, rows, eval_config, planner_config, abstraction_config) for maze, seed in tasks
    ]
    outputs = run_parallel(evaluate_rows, args, n_jobs)
    return dict(zip(tasks, outputs, strict=True))
