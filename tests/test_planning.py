"""The planner rows: an untrained model through every row, repeatability, the grid."""

import dataclasses

import numpy as np
import pytest
import torch

import pclast_lite as pl
from pclast_lite.baselines.features import pixel_positions
from pclast_lite.core.config.planning import AbstractionConfig, EvalConfig, PlannerConfig
from pclast_lite.core.config.representation import ModelConfig
from pclast_lite.core.config.settings import Settings
from pclast_lite.envs.maze import HALLWAY
from pclast_lite.evaluation.harness import evaluate, evaluation_set, run_episode
from pclast_lite.experiments import planner_rows
from pclast_lite.experiments.planner_rows import PLANNER_ROWS
from pclast_lite.planning.hierarchy import build_hierarchy
from pclast_lite.planning.planner import Planner
from pclast_lite.representation.networks import (
    ForwardModel,
    InverseModel,
    PclastModel,
    RefinedNetworks,
)

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _refined(model):
    """Untrained refined networks of the tiny model's sizes: for plumbing, not for skill."""
    config = model.config
    return RefinedNetworks(
        ForwardModel(config.latent_dim, 8),
        InverseModel(config.latent_dim, 1, config.k_embedding, 8, config.action_bins),
    )


def test_planner_rows_run_end_to_end_on_an_untrained_model(tiny_model):
    model = tiny_model
    rng = np.random.default_rng(0)
    walk = rng.uniform(0, 1, (400, 2))
    hierarchy = build_hierarchy(
        model.map_latents(model.encode_positions(walk)), AbstractionConfig(clusters=(8, 4, 3, 2))
    )
    pairs = evaluation_set(HALLWAY, EvalConfig(pairs=2, training_seeds=(0,), budget_extra=1))
    small = {"horizon": 2, "iterations": 2, "samples": 10, "elites": 2}
    configs = [
        PlannerConfig.paper(**small),
        PlannerConfig(**small),
        PlannerConfig(**small, finish="phi_target", waypoints="state", refinement="paper"),
        PlannerConfig.paper(**small, search="table", sample_output=False),
    ]
    for config in configs:
        for cost, levels in PLANNER_ROWS.values():
            planner = Planner(model, config, hierarchy, levels, cost, 0, refined=_refined(model))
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
    refined = _refined(model)
    runs = [evaluate(Planner(model, config, seed=3, refined=refined), pairs)[0] for _ in range(2)]
    for a, b in zip(*runs, strict=True):
        np.testing.assert_array_equal(a.positions, b.positions)


def test_planner_rejects_bad_combinations(tiny_model):
    model = tiny_model
    with pytest.raises(ValueError, match="needs the refined networks"):
        Planner(model, PlannerConfig())
    with pytest.raises(ValueError, match="needs a hierarchy"):
        Planner(model, PlannerConfig.paper(finish="phi_target"))
    config = PlannerConfig.paper()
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
    assert (full.long_budget, full.long_rate_key) == (100, "success_rate_100")
    assert (quick.long_budget, quick.long_rate_key) == (30, "success_rate_30")
    # The full profile's records and cache keys were written before the field existed.
    assert "long_budget" not in full.to_dict() and quick.to_dict()["long_budget"] == 30


def test_long_budget_sets_how_far_a_row_runs_and_which_rate_it_reports(
    tiny_model, monkeypatch, tmp_cache
):
    monkeypatch.setattr(planner_rows, "get_dataset", lambda maze, config: pl.collect(maze, 500, 0))
    dataset = pl.collect(HALLWAY, 500, 0)
    for long_budget in (30, 45):
        settings = dataclasses.replace(
            Settings.for_profile("quick"),
            eval=EvalConfig(pairs=3, mazes=("hallway",), long_budget=long_budget),
            planner=PlannerConfig(horizon=1, iterations=1, samples=4, elites=2),
            abstraction=AbstractionConfig(clusters=(4,)),
        )
        results = planner_rows.score_rows(
            tiny_model, _refined(tiny_model), dataset, ["low-level + PCLaSt"], settings, 0
        )
        _, summary = results["low-level + PCLaSt"]
        rates = sorted(k for k in summary if k.startswith("success_rate_"))
        assert rates == sorted({"success_rate_30", f"success_rate_{long_budget}"})
        assert summary["success_rate"] <= summary[settings.eval.long_rate_key]
    with pytest.raises(ValueError, match="long_budget must be an int in \\[30, 10000\\]"):
        EvalConfig(long_budget=29)


def test_evaluate_rows_rejects_unknown_rows():
    with pytest.raises(ValueError, match="unknown planner rows"):
        planner_rows.evaluate_rows(HALLWAY, 0, ["7-level"], Settings.for_profile("quick"))


# --- the inverse-model finish, on a model whose parts are known exactly -------------------------


class _Position(torch.nn.Module):
    """φ that reads the pixel centre off a one-hot image: an exact, hand-made encoder."""

    def forward(self, images):
        flat = images.reshape(len(images), -1).float()
        return flat @ torch.as_tensor(pixel_positions(), dtype=torch.float32)


class _Displacement(torch.nn.Module):
    """A perfect one-step inverse model: the action is the displacement between the latents."""

    def forward(self, s_t, s_next, k):
        return s_next - s_t, torch.zeros(len(s_t), 2, 20)


def _exact_model():
    model = PclastModel(ModelConfig(latent_dim=2, map_dim=2, map_hidden=4, forward_hidden=4))
    model.encoder = _Position()
    model.map.net = torch.nn.Identity()
    with torch.no_grad():  # P(reachable) > 1/2 exactly within 0.2 of each other
        model.map.alpha.fill_(np.log(0.04))
        model.map.beta.zero_()
    return model


def test_inverse_finish_lands_within_the_radius_on_an_open_move():
    model = _exact_model()
    refined = RefinedNetworks(ForwardModel(2, 4), _Displacement())
    config = PlannerConfig(networks="refined", finish="inverse", samples=10, elites=2)
    open_maze = pl.Maze(walls=[], name="open")
    planner = Planner(model, config, levels=1, refined=refined)
    start, goal = np.array([0.31, 0.42]), np.array([0.44, 0.35])
    episode = run_episode(planner, open_maze, start, goal, budget=1)
    assert episode.success and episode.steps == 1
    # the goal 0.2 + away in x: ψ says unreachable in one step, so CEM moves first
    far = run_episode(planner, open_maze, np.array([0.1, 0.5]), np.array([0.45, 0.5]), 1)
    assert not far.success


def test_a_new_wall_layout_end_to_end(tmp_cache):
    # Any maze, from its walls to an evaluated planner, through the public calls only.
    maze = pl.Maze(walls=[(0.3, 0.0, 0.3, 0.7), (0.6, 0.3, 0.6, 1.0)], name="zigzag")
    settings = dataclasses.replace(
        Settings.for_profile("quick"),
        model=ModelConfig(latent_dim=16, inverse_hidden=16, map_hidden=16, forward_hidden=16),
        planning_data=pl.DataConfig(5000),
        planning_train=pl.TrainConfig(steps=60, batch_size=64),
        refine=pl.RefineConfig(forward_steps=40, inverse_steps=40, forward_hidden=16),
        eval=EvalConfig(pairs=3, training_seeds=(0,), mazes=("zigzag",)),
        abstraction=AbstractionConfig(clusters=(8, 4)),
        planner=PlannerConfig(samples=10, elites=2),
    )
    rows = ["low-level + PCLaSt", "2-level + PCLaSt", "3-level + PCLaSt"]
    results = planner_rows.evaluate_rows(maze, 0, rows, settings)
    assert list(results) == rows
    for episodes, summary in results.values():
        assert len(episodes) == 3 and 0.0 <= summary["success_rate"] <= 100.0
        assert all(maze.is_free(e.positions).all() for e in episodes)
    files = [p for p in tmp_cache.rglob("zigzag-*") if p.suffix != ".lock"]
    # one walk, one model, the refitted δ and f₁ in a file each and the pairs' optimal steps
    names = sorted(p.parent.name for p in files)
    assert names == ["datasets", "models", "pairs", "refined", "refined"]


@pytest.mark.parametrize(
    ("field", "value"),
    [("networks", "mixed"), ("finish", "teleport"), ("waypoints", "edges"), ("search", "bfs")],
)
def test_planner_options_are_checked(field, value):
    with pytest.raises(ValueError, match=field):
        PlannerConfig(**{field: value})


def test_the_papers_planner_configuration():
    paper = PlannerConfig.paper()
    assert (paper.networks, paper.finish, paper.waypoints) == ("joint", "none", "centroid")
    assert (paper.refinement, paper.search, paper.sample_output) == ("paper", "dijkstra", True)
    assert PlannerConfig.paper(solver="adam").solver == "adam"
    assert PlannerConfig().networks == "refined"
