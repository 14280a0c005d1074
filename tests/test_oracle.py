"""The planner with parts replaced by the truth, and the decomposition study that scores it."""

import dataclasses

import numpy as np
import pytest
import torch

import pclast_lite as pl
from pclast_lite.__main__ import main as command_line
from pclast_lite.core.config.planning import AbstractionConfig, EvalConfig, PlannerConfig
from pclast_lite.core.config.representation import LandingConfig
from pclast_lite.core.config.settings import Settings
from pclast_lite.data.maze import collect
from pclast_lite.envs.geometry import oracle
from pclast_lite.envs.maze import HALLWAY, MAX_ACTION
from pclast_lite.envs.observation import render_observations
from pclast_lite.evaluation.harness import evaluate, evaluation_set, run_episode
from pclast_lite.experiments import decomposition
from pclast_lite.planning.hierarchy import build_hierarchy
from pclast_lite.planning.low_level import PclastCost
from pclast_lite.planning.oracle import (
    TRUTHS,
    GeodesicAgent,
    OraclePlanner,
    PixelTable,
    check_truths,
)
from pclast_lite.representation.landing import LandingModel
from pclast_lite.representation.networks import ForwardModel, InverseModel, RefinedNetworks

pytestmark = pytest.mark.usefixtures("one_torch_thread")

SMALL = PlannerConfig(samples=10, elites=2, iterations=2)
OPEN = pl.Maze(walls=[], name="open")


def _refined(model):
    config = model.config
    return RefinedNetworks(
        ForwardModel(config.latent_dim, 8),
        InverseModel(config.latent_dim, 1, config.k_embedding, 8, config.action_bins),
        landing=LandingModel(LandingConfig(latent_dim=4, hidden_dim=4, head_hidden=4)),
    )


def _hierarchy(model, rng):
    walk = HALLWAY.sample_free(rng, 400)
    mapped = model.map_latents(model.encode_positions(walk))
    return build_hierarchy(mapped, AbstractionConfig(clusters=(6, 3)))


def test_a_goal_tree_path_is_free_and_ends_at_the_goal():
    geodesic = oracle(HALLWAY)
    rng = np.random.default_rng(0)
    for _ in range(5):
        start, goal = HALLWAY.sample_free(rng, 2)
        path = geodesic.goal_tree(goal).path(start)
        np.testing.assert_array_equal(path[0], start)
        np.testing.assert_array_equal(path[-1], goal)
        assert HALLWAY.is_free(path).all()
        length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
        # the grid path is the geodesic, up to the grid's error and the two links
        assert length == pytest.approx(geodesic.distance(start, goal)[0], abs=0.03)


def test_reach_is_the_goal_once_it_is_one_action_away():
    geodesic = oracle(HALLWAY)
    tree = geodesic.goal_tree(np.array([0.3, 0.3]))
    np.testing.assert_array_equal(tree.reach(np.array([0.4, 0.35])), [0.3, 0.3])
    start = np.array([0.8, 0.3])
    far = tree.reach(start)
    assert geodesic.one_step(start, far)[0] and not np.array_equal(far, [0.3, 0.3])
    # the farthest reachable point: the path's next point is beyond one action
    path = tree.path(start)
    index = next(i for i, p in enumerate(path) if np.array_equal(p, far))
    assert not geodesic.one_step(start, path[index + 1])[0]


def test_the_oracle_agent_solves_every_pair_within_the_budget():
    pairs = evaluation_set(HALLWAY, EvalConfig(pairs=12, budget_factor=1.0, budget_extra=8))
    episodes, summary = evaluate(GeodesicAgent(HALLWAY), pairs)
    assert summary["success_rate"] == 100.0, [e.steps for e in episodes]
    assert summary["spl"] > 0.9


def test_true_reach_and_last_step_land_within_the_radius_from_a_tenth_away(tiny_model):
    # An untrained model cannot plan; with the true goal test and last step, a goal 0.1 away
    # is one exact action.
    planner = OraclePlanner(
        tiny_model, SMALL, OPEN, ("reach", "last_step"), refined=_refined(tiny_model)
    )
    start, goal = np.array([0.3, 0.4]), np.array([0.37, 0.47])
    episode = run_episode(planner, OPEN, start, goal, budget=1)
    assert episode.success and episode.steps == 1
    np.testing.assert_allclose(episode.positions[-1], goal, atol=1e-12)


def test_the_true_reach_test_takes_the_inverse_models_step_only_within_reach(tiny_model):
    planner = OraclePlanner(tiny_model, SMALL, OPEN, ("reach",), refined=_refined(tiny_model))
    near, far = np.array([0.37, 0.47]), np.array([0.8, 0.9])
    for goal, finishes in ((near, True), (far, False)):
        image = render_observations(goal[None])[0]
        planner.reset(image)
        planner.observe_state(np.array([0.3, 0.4]), goal)
        here = render_observations(np.array([[0.3, 0.4]]))[0]
        action = planner.act(here)
        # the finish branch skips the graph search and its action is f₁'s
        assert (planner.step_parts["search"] == 0.0) == finishes
        if finishes:
            expected = planner._inverse_action(planner._encode(here))
            np.testing.assert_array_equal(action, expected)


def test_true_dynamics_score_the_simulated_next_observation(tiny_model):
    planner = OraclePlanner(tiny_model, SMALL, HALLWAY, ("dynamics",), refined=_refined(tiny_model))
    position, goal = np.array([0.2, 0.5]), np.array([0.7, 0.2])
    planner.reset(render_observations(goal[None])[0])
    planner.observe_state(position, goal)
    target = torch.randn(tiny_model.config.map_dim)
    cost = PclastCost(tiny_model, target)
    # two steps each, so that the walk must chain them (the second starts where the first ended)
    actions = torch.tensor(
        [[[0.2, 0.0], [0.2, 0.1]], [[-0.1, 0.05], [0.0, 0.2]], [[0.0, -0.2], [0.2, -0.2]]]
    )
    got = planner._objective(torch.zeros(tiny_model.config.latent_dim), cost)(actions)
    moves = np.clip(actions.double().numpy(), -MAX_ACTION, MAX_ACTION)
    visited = []
    for first, second in moves:
        after = HALLWAY.step(position, first)
        visited.append([after, HALLWAY.step(after, second)])
    latents = tiny_model.encode_positions(np.array(visited).reshape(-1, 2))
    torch.testing.assert_close(got, cost(torch.as_tensor(latents).float().view(3, 2, -1)))


def test_the_true_geodesic_waypoint_is_one_action_along_the_path(tiny_model):
    rng = np.random.default_rng(0)
    hierarchy = _hierarchy(tiny_model, rng)
    planner = OraclePlanner(
        tiny_model, SMALL, HALLWAY, ("geodesic",), hierarchy, 3, refined=_refined(tiny_model)
    )
    position, goal = np.array([0.1, 0.1]), np.array([0.9, 0.9])
    planner.reset(render_observations(goal[None])[0])
    planner.observe_state(position, goal)
    point = oracle(HALLWAY).goal_tree(goal).reach(position)
    expected = PixelTable(tiny_model).mapped_at(point)
    np.testing.assert_array_equal(planner._waypoint(np.zeros(3)), expected)


def test_the_pixel_table_is_the_model_on_each_pixel(tiny_model):
    table = PixelTable(tiny_model)
    points = HALLWAY.sample_free(np.random.default_rng(1), 4)
    expected = tiny_model.map_latents(tiny_model.encode_positions(points))
    for point, mapped in zip(points, expected, strict=True):
        np.testing.assert_allclose(table.mapped_at(point), mapped, rtol=1e-5, atol=1e-6)


def test_bad_truths_and_a_missing_state_are_refused(tiny_model):
    assert check_truths(["geodesic", "dynamics"]) == ("dynamics", "geodesic")
    assert check_truths(TRUTHS) == TRUTHS
    with pytest.raises(ValueError, match="unknown truths"):
        check_truths(["dynamics", "telepathy"])
    with pytest.raises(ValueError, match="collection"):
        check_truths("dynamics")
    with pytest.raises(ValueError, match="collection"):
        check_truths(None)
    with pytest.raises(ValueError, match="finish='inverse'"):
        OraclePlanner(tiny_model, PlannerConfig.paper(), OPEN, ["last_step"])
    with pytest.raises(ValueError, match="solver='cem'"):
        OraclePlanner(tiny_model, PlannerConfig.paper(solver="adam"), OPEN, ["dynamics"])
    planner = OraclePlanner(tiny_model, SMALL, OPEN, ["reach"], refined=_refined(tiny_model))
    image = render_observations(np.array([[0.5, 0.5]]))[0]
    planner.reset(image)
    with pytest.raises(RuntimeError, match="observe_state"):
        planner.act(image)
    with pytest.raises(RuntimeError, match="observe_state"):
        GeodesicAgent(OPEN).act(image)


def test_every_decomposition_row_runs_and_the_oracle_row_succeeds(tiny_model):
    dataset = collect(HALLWAY, 2000, seed=0)
    settings = dataclasses.replace(
        Settings.for_profile("quick"),
        eval=EvalConfig(pairs=3, training_seeds=(0,), budget_extra=2),
        abstraction=AbstractionConfig(clusters=(6, 3)),
        planner=dataclasses.replace(SMALL, networks="refined"),
    )
    out = decomposition.score_decomposition(
        tiny_model, _refined(tiny_model), dataset, settings, seed=0
    )
    assert list(out) == [*decomposition.ROWS, *decomposition.FIX_ROWS]
    for row in out.values():
        assert set(row) >= set(decomposition.SUMMARY_KEYS) | {"closest_px", "final_px"}
        assert len(row["closest_px"]) == len(row["final_px"])
        assert all(1.0 <= d < 10.0 for d in row["closest_px"])
    assert out["oracle"]["success_rate"] == 100.0


def test_decomposition_runs_are_checked():
    assert decomposition.DecompositionRun("spiral", 1).run_id == "spiral-s1"
    with pytest.raises(ValueError, match="maze"):
        decomposition.DecompositionRun("labyrinth", 0)
    settings = Settings.for_profile("quick")
    runs = decomposition.decomposition_runs(settings)
    assert [r.run_id for r in runs] == ["hallway-s0"]


def test_a_longer_lookahead_puts_the_waypoint_farther_along_the_path(tiny_model):
    position, goal = np.array([0.1, 0.1]), np.array([0.9, 0.9])
    tree = oracle(HALLWAY).goal_tree(goal)
    one, two = tree.reach(position), tree.reach(tree.reach(position))
    planner = OraclePlanner(
        tiny_model, SMALL, HALLWAY, ("geodesic",), refined=_refined(tiny_model), lookahead=2
    )
    planner.reset(render_observations(goal[None])[0])
    planner.observe_state(position, goal)
    table = PixelTable(tiny_model)
    np.testing.assert_array_equal(planner._waypoint(np.zeros(3)), table.mapped_at(two))
    geodesic = oracle(HALLWAY)
    assert geodesic.distance(two, goal)[0] < geodesic.distance(one, goal)[0]
    with pytest.raises(ValueError, match="lookahead"):
        OraclePlanner(tiny_model, SMALL, HALLWAY, (), refined=_refined(tiny_model), lookahead=0)


def test_the_table_averages_seeds_and_pairs_each_row_with_its_seeds_default():
    rows = [*decomposition.ROWS, *decomposition.FIX_ROWS]

    def run(default, oracle):
        cells = {row: {"success_rate": 50.0, "near_miss_rate": 2.0, "spl": 0.5} for row in rows}
        cells["default"] = {"success_rate": default, "near_miss_rate": 4.0, "spl": 0.6}
        cells["oracle"] = {"success_rate": oracle, "near_miss_rate": 0.0, "spl": 1.0}
        return cells

    metrics = {("hallway", 0): run(80.0, 100.0), ("hallway", 1): run(90.0, 100.0)}
    table = decomposition.decomposition_table(metrics)
    assert set(table) == {(row, "hallway") for row in rows}
    assert table["default", "hallway"]["success_rate"] == (85.0, 5.0)
    assert table["oracle", "hallway"]["points"] == (15.0, 5.0)
    assert table["default", "hallway"]["points"] == (0.0, 0.0)
    assert table["true dynamics", "hallway"]["points"] == (-35.0, 5.0)


def test_the_command_line_counts_records_and_refuses_bad_flags(capsys):
    assert command_line(["decomposition", "status", "--profile", "full"]) == 0
    out = capsys.readouterr().out
    assert "10_decomposition" in out and "hallway" in out
    for argv in (["status", "--seeds", "-1"], ["status", "--mazes", "arm"], ["nope"]):
        with pytest.raises(SystemExit) as stop:
            command_line(["decomposition", *argv])
        assert stop.value.code == 2, argv


def test_near_misses_are_pooled_over_every_record():
    metrics = {
        ("hallway", 0): {"default": {"closest_px": [3.5], "final_px": [4.0]}},
        ("rooms", 1): {"default": {"closest_px": [5.0, 6.0], "final_px": [5.0, 9.0]}},
    }
    pooled = decomposition.pooled_near_misses(metrics, "default")
    np.testing.assert_array_equal(pooled["closest_px"], [3.5, 5.0, 6.0])
    np.testing.assert_array_equal(pooled["final_px"], [4.0, 5.0, 9.0])


def test_committed_decomposition_records_are_current():
    # Notebook 10 runs its grid before it reads it: a record that no longer counts as finished
    # (another configuration, or a checkpoint it lists now holding other weights, such as a
    # model shipped since) would be run again there.
    from pathlib import Path

    from pclast_lite.experiments import runner

    full = Settings.for_profile("full")
    folder = Path(__file__).resolve().parents[1] / "results" / "10_decomposition"
    runs = decomposition.decomposition_runs(full)
    checksums = runner.walk_checksums(runs, full)
    stale = [
        r.run_id for r in runs if not runner.is_finished(r, full, folder, checksums[r.walk_key])
    ]
    assert not stale, stale
