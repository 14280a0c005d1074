"""The planner rows: an untrained model through every row, repeatability, the grid."""

import dataclasses

import numpy as np
import pytest

import pclast_lite as pl
from pclast_lite import planning
from pclast_lite.config import AbstractionConfig, EvalConfig, PlannerConfig, Settings
from pclast_lite.envs.maze import HALLWAY
from pclast_lite.harness import evaluate, evaluation_set
from pclast_lite.hierarchy import build_hierarchy
from pclast_lite.planner import Planner
from pclast_lite.planning import PLANNER_ROWS

pytestmark = pytest.mark.usefixtures("one_torch_thread")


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
        assert set(summary) >= {"success_rate", "spl", "encode_ms", "search_ms", "solve_ms"}
        assert all(len(e.parts["solve"]) == e.steps for e in episodes)
        if levels == 1:
            assert summary["search_ms"] < 0.05, summary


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


def test_eval_settings_of_the_profiles():
    full, quick = Settings.for_profile("full").eval, Settings.for_profile("quick").eval
    assert (full.pairs, full.training_seeds) == (100, (0, 1, 2))
    assert full.mazes == ("hallway", "rooms", "spiral")
    assert (quick.training_seeds, quick.mazes) == ((0,), ("hallway",))


def test_evaluate_rows_rejects_unknown_rows():
    with pytest.raises(ValueError, match="unknown planner rows"):
        planning.evaluate_rows(HALLWAY, 0, ["7-level"], Settings.for_profile("quick"))


def test_evaluate_grid_covers_every_maze_and_seed(tiny_model, monkeypatch, tmp_cache):
    # A tiny untrained model stands in for the full-profile one; the grid's bookkeeping is
    # what is under test.
    monkeypatch.setattr(planning, "planning_model", lambda maze, seed, settings, data: tiny_model)
    monkeypatch.setattr(planning, "get_dataset", lambda maze, config: pl.collect(maze, 500, 0))
    settings = dataclasses.replace(
        Settings.for_profile("quick"),
        eval=EvalConfig(pairs=2, training_seeds=(0, 1), mazes=("hallway", "rooms"), budget_extra=1),
        planner=PlannerConfig(horizon=1, iterations=1, samples=4, elites=2),
        abstraction=AbstractionConfig(clusters=(4,)),
    )
    rows = ["low-level + PCLaSt", "2-level + PCLaSt"]
    grid = planning.evaluate_grid(rows, settings)
    assert set(grid) == {("hallway", 0), ("hallway", 1), ("rooms", 0), ("rooms", 1)}
    for results in grid.values():
        assert list(results) == rows
        assert all(len(episodes) == 2 for episodes, _ in results.values())
