"""The planning harness: evaluation pairs, SPL on hand-computed paths, episodes, summaries."""

import math

import numpy as np
import pytest

import pclast_lite as pl
from pclast_lite import evaluation
from pclast_lite.config import AbstractionConfig, EvalConfig, PlannerConfig
from pclast_lite.envs.maze import HALLWAY, Maze
from pclast_lite.envs.observation import pixel_center
from pclast_lite.evaluation import (
    PLANNER_ROWS,
    Episode,
    evaluate,
    evaluation_set,
    mean_and_standard_error,
    run_episode,
    spl,
    summarize,
)
from pclast_lite.hierarchy import build_hierarchy
from pclast_lite.planner import Planner

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_spl_on_hand_computed_paths():
    # Episode 1: success on the optimal path (1). Episode 2: success on a path twice as long
    # (0.5). Episode 3: failure (0). Episode 4: success, path shorter than the geodesic
    # (it stopped within the success radius): capped at 1.
    success = np.array([True, True, False, True])
    optimal = np.array([0.5, 0.4, 0.3, 0.2])
    taken = np.array([0.5, 0.8, 0.1, 0.18])
    assert spl(success, optimal, taken) == pytest.approx((1 + 0.5 + 0 + 1) / 4)


def test_spl_validates_its_inputs():
    with pytest.raises(ValueError, match="equal length"):
        spl(np.ones(2), np.ones(3), np.ones(2))
    with pytest.raises(ValueError, match="positive"):
        spl(np.ones(2), np.array([1.0, 0.0]), np.ones(2))


def test_mean_and_standard_error():
    assert mean_and_standard_error([3.0]) == (3.0, 0.0)
    mean, se = mean_and_standard_error([1.0, 2.0, 3.0, 4.0])
    assert mean == 2.5
    assert se == pytest.approx(np.std([1, 2, 3, 4], ddof=1) / 2)
    with pytest.raises(ValueError, match="at least one"):
        mean_and_standard_error([])


def test_evaluation_set_is_fixed_valid_and_budgeted():
    config = EvalConfig(pairs=30, training_seeds=(0,))
    a, b = evaluation_set("rooms", config), evaluation_set("rooms", config)
    np.testing.assert_array_equal(a.starts, b.starts)
    np.testing.assert_array_equal(a.goals, b.goals)
    assert a.starts.shape == a.goals.shape == (30, 2)
    assert np.all(a.maze.is_free(a.starts)) and np.all(a.maze.is_free(a.goals))
    assert np.all(np.linalg.norm(a.starts - a.goals, axis=1) >= 0.03)
    np.testing.assert_array_equal(a.budgets, np.ceil(2.0 * a.optimal_steps).astype(int) + 10)
    assert np.all(a.optimal_length >= np.linalg.norm(a.starts - a.goals, axis=1) - 1e-9)
    other = evaluation_set("rooms", EvalConfig(pairs=30, training_seeds=(0,), pair_seed=1))
    assert not np.array_equal(other.starts, a.starts)


class StraightLine:
    """A scripted agent: reads its pixel and the goal's pixel and moves straight at the goal."""

    def __init__(self) -> None:
        self.high_level_seconds: list[float] = []
        self.low_level_seconds: list[float] = []

    @staticmethod
    def _where(image: np.ndarray) -> np.ndarray:
        row, col = np.argwhere(image[0])[0]
        return pixel_center(np.array([row]), np.array([col]))[0]

    def reset(self, goal_image: np.ndarray) -> None:
        self.goal = self._where(goal_image)

    def act(self, observation: np.ndarray) -> np.ndarray:
        self.high_level_seconds.append(0.0)
        self.low_level_seconds.append(0.001)
        return np.clip(self.goal - self._where(observation), -0.2, 0.2)


OPEN = Maze(walls=[], name="open")


def test_run_episode_reaches_a_goal_in_open_space():
    episode = run_episode(StraightLine(), OPEN, np.array([0.1, 0.1]), np.array([0.7, 0.4]), 20)
    assert episode.success
    # Clipped moves (0.2, 0.2), (0.2, 0.1), (0.2, 0.0), up to the pixel centres' half pixel.
    assert episode.steps == 3
    assert episode.path_length == pytest.approx(
        0.2 * np.sqrt(2) + np.hypot(0.2, 0.1) + 0.2, abs=0.01
    )
    assert len(episode.low_level_seconds) == 3


def test_run_episode_stops_at_the_budget():
    episode = run_episode(StraightLine(), OPEN, np.array([0.1, 0.1]), np.array([0.9, 0.9]), 2)
    assert not episode.success
    assert episode.steps == 2


def test_straight_line_fails_behind_a_wall_and_the_summary_says_so():
    pairs = evaluation_set(HALLWAY, EvalConfig(pairs=40, training_seeds=(0,)))
    episodes = [
        run_episode(StraightLine(), pairs.maze, s, g, b)
        for s, g, b in zip(pairs.starts, pairs.goals, pairs.budgets, strict=True)
    ]
    summary = summarize(episodes, pairs)
    assert 0 < summary["success_rate"] < 100
    # Stuck at a wall still counts as near when the wall is within 0.1 of the goal.
    assert summary["success_rate"] <= summary["near_rate"] <= 100
    assert 0 < summary["spl"] < summary["success_rate"] / 100
    assert summary["low_level_ms"] == pytest.approx(1.0)
    assert summary["mean_steps"] >= summary["mean_optimal_steps"]


def test_summarize_wants_one_episode_per_pair():
    pairs = evaluation_set(HALLWAY, EvalConfig(pairs=3, training_seeds=(0,)))
    with pytest.raises(ValueError, match="one per pair"):
        summarize([Episode(np.zeros((1, 2)), False)], pairs)


def test_summary_of_all_failures_has_nan_steps():
    pairs = evaluation_set(HALLWAY, EvalConfig(pairs=2, training_seeds=(0,)))
    episodes = [Episode(np.stack([s, s]), False, [0.0], [0.0]) for s in pairs.starts]
    summary = summarize(episodes, pairs)
    assert summary["success_rate"] == 0.0 and summary["spl"] == 0.0
    assert math.isnan(summary["mean_steps"])


def test_planner_rows_run_end_to_end_on_an_untrained_model(tiny_model):
    model = tiny_model
    rng = np.random.default_rng(0)
    walk = rng.uniform(0, 1, (400, 2))
    hierarchy = build_hierarchy(
        model.map_latents(model.encode_positions(walk)), AbstractionConfig(clusters=(8, 4, 3, 2))
    )
    pairs = evaluation_set(HALLWAY, EvalConfig(pairs=2, training_seeds=(0,), budget_extra=1))
    config = PlannerConfig(horizon=2, iterations=2, samples=10, elites=2)
    for cost, levels in PLANNER_ROWS.values():
        planner = Planner(model, config, hierarchy, levels, cost, seed=0)
        episodes, summary = evaluate(planner, pairs)
        assert len(episodes) == 2
        assert set(summary) >= {"success_rate", "spl", "high_level_ms", "low_level_ms", "seconds"}
        assert all(len(e.low_level_seconds) == e.steps for e in episodes)


def test_planner_is_repeatable(tiny_model):
    model = tiny_model
    pairs = evaluation_set(HALLWAY, EvalConfig(pairs=2, training_seeds=(0,), budget_extra=2))
    config = PlannerConfig(horizon=2, iterations=2, samples=10, elites=2)
    runs = [evaluate(Planner(model, config, seed=3), pairs)[0] for _ in range(2)]
    for a, b in zip(*runs, strict=True):
        np.testing.assert_array_equal(a.positions, b.positions)


def test_planner_rejects_bad_combinations(tiny_model):
    model = tiny_model
    config = PlannerConfig()
    with pytest.raises(ValueError, match="cost must be one of"):
        Planner(model, config, cost="l1")
    with pytest.raises(ValueError, match="levels must be a positive int"):
        Planner(model, config, levels=0)
    with pytest.raises(ValueError, match="needs a hierarchy"):
        Planner(model, config, levels=2)
    hierarchy = build_hierarchy(
        np.random.default_rng(0).normal(size=(50, 3)), AbstractionConfig(clusters=(4,))
    )
    with pytest.raises(ValueError, match="use cost='pclast'"):
        Planner(model, config, hierarchy, levels=2, cost="acro")
    with pytest.raises(ValueError, match=r"levels must be in \[1, 2\]"):
        Planner(model, config, hierarchy, levels=3)
    planner = Planner(model, config)
    with pytest.raises(RuntimeError, match="reset"):
        planner.act(np.zeros((1, 100, 100), dtype=np.uint8))
    with pytest.raises(ValueError, match=r"\(1, 100, 100\)"):
        planner.reset(np.zeros((100, 100)))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"pairs": 0}, "pairs must be a positive int"),
        ({"training_seeds": ()}, "at least one seed"),
        ({"budget_factor": 0.5}, "budget_factor"),
        ({"budget_extra": -1}, "budget_extra"),
        ({"mazes": ()}, "mazes must name"),
    ],
)
def test_eval_config_validates(kwargs, match):
    fields = {"pairs": 5, "training_seeds": (0,)} | kwargs
    with pytest.raises(ValueError, match=match):
        EvalConfig(**fields)


def test_eval_config_profiles():
    assert EvalConfig.for_profile("full").pairs == 100
    assert EvalConfig.for_profile("full").training_seeds == (0, 1, 2)
    assert EvalConfig.for_profile("full").mazes == ("hallway", "rooms", "spiral")
    assert EvalConfig.for_profile("quick").training_seeds == (0,)
    assert EvalConfig.for_profile("quick").mazes == ("hallway",)


def test_evaluate_rows_rejects_unknown_rows():
    with pytest.raises(ValueError, match="unknown planner rows"):
        evaluation.evaluate_rows(
            "hallway",
            0,
            ["7-level"],
            EvalConfig(pairs=1, training_seeds=(0,)),
            PlannerConfig(),
            AbstractionConfig(),
        )


def test_evaluate_grid_covers_every_maze_and_seed(tiny_model, monkeypatch, tmp_cache):
    # A tiny untrained model stands in for the full-profile one; the grid's bookkeeping is
    # what is under test.
    monkeypatch.setattr(evaluation, "planning_model", lambda maze, seed: tiny_model)
    monkeypatch.setattr(
        evaluation, "get_dataset", lambda maze, config: pl.collect(maze, 500, seed=0)
    )
    config = EvalConfig(pairs=2, training_seeds=(0, 1), mazes=("hallway", "rooms"), budget_extra=1)
    planner = PlannerConfig(horizon=1, iterations=1, samples=4, elites=2)
    rows = ["low-level + PCLaSt", "2-level + PCLaSt"]
    grid = evaluation.evaluate_grid(rows, config, planner, AbstractionConfig(clusters=(4,)))
    assert set(grid) == {("hallway", 0), ("hallway", 1), ("rooms", 0), ("rooms", 1)}
    for results in grid.values():
        assert list(results) == rows
        assert all(len(episodes) == 2 for episodes, _ in results.values())
