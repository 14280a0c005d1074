"""Notebook 05's planner rows as a grid (pclast_lite.experiments.planner_grid)."""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

import pclast_lite as pl
from pclast_lite.__main__ import main as command_line
from pclast_lite.core.config.planning import (
    PLANNER_ROWS,
    AbstractionConfig,
    EvalConfig,
    PlannerConfig,
)
from pclast_lite.core.config.settings import Settings
from pclast_lite.experiments import planner_grid
from pclast_lite.experiments.planner_grid import PlannerGridRun
from pclast_lite.experiments.runner import read_record, run_sweep
from pclast_lite.representation.networks import ForwardModel, InverseModel, RefinedNetworks

FULL = Settings.for_profile("full")
QUICK = Settings.for_profile("quick")


def test_the_grid_is_every_planner_maze_and_seed_of_the_harness():
    runs = planner_grid.planner_grid_runs(FULL)
    assert len(runs) == 6 * len(FULL.eval.mazes) * len(FULL.eval.training_seeds)
    assert len({run.run_id for run in runs}) == len(runs)
    assert runs[0].run_id == "paper-hallway-s0"
    assert runs[0].rows(FULL) == list(PLANNER_ROWS)
    state = PlannerGridRun("state-waypoints", "spiral", 2)
    assert state.rows(FULL) == ["2-level + PCLaSt", "5-level + PCLaSt"]
    one_level = dataclasses.replace(FULL, abstraction=AbstractionConfig(clusters=(16,)))
    assert state.rows(one_level) == ["2-level + PCLaSt"]  # the rows the levels allow
    assert planner_grid.planner_settings("paper", FULL).planner == PlannerConfig.paper()
    assert planner_grid.planner_settings("default", FULL) == FULL
    assert planner_grid.planner_settings("state-waypoints", FULL).planner.waypoints == "state"
    for planner, change in (
        ("no-finish", {"finish": "none"}),
        ("phi-target-finish", {"finish": "phi_target"}),
        ("cem-mean", {"sample_output": False}),
    ):
        expected = dataclasses.replace(FULL.planner, **change)
        assert planner_grid.planner_settings(planner, FULL).planner == expected != FULL.planner
        assert PlannerGridRun(planner, "rooms", 1).rows(FULL) == ["2-level + PCLaSt"]


def test_a_bad_run_is_refused_with_what_is_accepted():
    with pytest.raises(ValueError, match="planner must be one of"):
        PlannerGridRun("greedy", "hallway", 0)
    with pytest.raises(ValueError, match="planner must be one of"):
        planner_grid.planner_settings("greedy", FULL)
    with pytest.raises(ValueError, match="maze"):
        PlannerGridRun("paper", "labyrinth", 0)
    with pytest.raises(ValueError, match="seed"):
        PlannerGridRun("paper", "hallway", -1)
    with pytest.raises(ValueError, match="select no run"):
        planner_grid.planner_grid_runs(FULL, seeds=[])


def _refined(model):
    config = model.config
    return RefinedNetworks(
        ForwardModel(config.latent_dim, config.forward_hidden),
        InverseModel(config.latent_dim, 1, config.k_embedding, config.inverse_hidden),
    )


@pytest.fixture
def tiny_setup(tiny_model, monkeypatch):
    """A tiny untrained model stands in for every planning model, on a short Hallway walk and a
    3-pair harness; the walk and the settings."""
    monkeypatch.setattr(
        planner_grid,
        "planner_networks",
        lambda maze, seed, settings, data: (tiny_model, _refined(tiny_model)),
    )
    walk = pl.collect("hallway", 500, 0)
    monkeypatch.setattr(PlannerGridRun, "walk", lambda self, settings: walk)
    settings = dataclasses.replace(
        QUICK,
        eval=EvalConfig(pairs=3, training_seeds=(0,), mazes=("hallway",), budget_extra=1),
        planner=PlannerConfig(horizon=1, iterations=1, samples=4, elites=2),
        abstraction=AbstractionConfig(clusters=(4,)),
    )
    return walk, settings


def test_a_run_records_every_row_and_the_pairs_it_solved(tiny_setup, tmp_output):
    # the record is under test, not the model
    _, settings = tiny_setup
    run = PlannerGridRun("default", "hallway", 0)
    run_sweep([run], settings)
    record = read_record(run, settings)
    assert record["status"] == "ok", record["error"]
    rows = record["metrics"]["rows"]
    # the record's keys are sorted; its configuration keeps the rows' order
    order = ["low-level + ACRO cost", "low-level + PCLaSt", "2-level + PCLaSt"]
    assert record["config"]["rows"] == order and sorted(rows) == sorted(order)
    for summary in rows.values():
        assert len(summary["solved"]) == 3 and set(summary["solved"]) <= {0, 1}
        assert summary["success_rate"] == pytest.approx(100 * sum(summary["solved"]) / 3)
    assert record["metrics"]["success_rate"] == rows["2-level + PCLaSt"]["success_rate"]


def _stand_in(monkeypatch, fail=()):
    def execute(self, settings, dataset):
        if self.maze in fail:
            raise RuntimeError("no path")
        rows = {
            row: {"success_rate": 10.0 * self.seed, "solved": [1]} for row in self.rows(settings)
        }
        return {"metrics": {"success_rate": 10.0 * self.seed, "rows": rows}}

    monkeypatch.setattr(PlannerGridRun, "walk", lambda self, s: SimpleNamespace(sha256="sha"))
    monkeypatch.setattr(PlannerGridRun, "execute", execute)


def test_summaries_come_from_the_records_by_maze_and_seed(tmp_output, monkeypatch):
    _stand_in(monkeypatch)
    settings = dataclasses.replace(
        QUICK,
        eval=dataclasses.replace(QUICK.eval, mazes=("hallway", "spiral"), training_seeds=(0, 1)),
    )
    summaries = planner_grid.grid_summaries("paper", settings)
    assert set(summaries) == {("hallway", 0), ("hallway", 1), ("spiral", 0), ("spiral", 1)}
    assert summaries["spiral", 1]["5-level + PCLaSt"]["success_rate"] == 10.0
    ran = []
    monkeypatch.setattr(PlannerGridRun, "execute", lambda self, s, d: ran.append(self))
    assert planner_grid.grid_summaries("paper", settings) == summaries  # nothing runs again
    assert ran == []
    one_seed = planner_grid.grid_summaries("paper", settings, seeds=[1])
    assert one_seed == {key: summaries[key] for key in (("hallway", 1), ("spiral", 1))}


def test_a_failed_run_stops_the_summaries_with_its_record_named(tmp_output, monkeypatch):
    _stand_in(monkeypatch, fail=("hallway",))
    with pytest.raises(RuntimeError, match="default-hallway-s0"):
        planner_grid.grid_summaries("default", QUICK)


def test_the_command_line_counts_records_and_refuses_bad_flags(capsys):
    assert command_line(["planner-grid", "status", "--profile", "full"]) == 0
    out = capsys.readouterr().out
    assert "05_planner_grid" in out and "state-waypoints" in out
    bad = (["status", "--planners", "greedy"], ["status", "--mazes", "arm"], ["nope"])
    for argv in bad:
        with pytest.raises(SystemExit) as stop:
            command_line(["planner-grid", *argv])
        assert stop.value.code == 2, argv


def test_a_pair_replays_afresh_with_the_rows_planner(tiny_setup, tiny_model):
    from pclast_lite.planning.hierarchy import build_hierarchy, mapped_walk

    walk, settings = tiny_setup
    hierarchy = build_hierarchy(mapped_walk(tiny_model, walk), settings.abstraction)
    run = PlannerGridRun("paper", "hallway", 0)
    pairs = pl.evaluation_set("hallway", settings.eval)
    episode = planner_grid.replay(run, "2-level + PCLaSt", 1, hierarchy, settings)
    np.testing.assert_allclose(episode.positions[0], pairs.starts[1])
    assert len(episode.positions) <= pairs.budgets[1] + 1
    again = planner_grid.replay(run, "2-level + PCLaSt", 1, hierarchy, settings)
    np.testing.assert_array_equal(again.positions, episode.positions)  # seeded by the run
    with pytest.raises(ValueError, match="row must be one of"):
        planner_grid.replay(
            PlannerGridRun("state-waypoints", "hallway", 0),
            "low-level + PCLaSt",
            0,
            hierarchy,
            settings,
        )
    with pytest.raises(ValueError, match="index must be in"):
        planner_grid.replay(run, "2-level + PCLaSt", 3, hierarchy, settings)


def test_committed_planner_grid_records_are_current():
    # Notebooks 05 and 06 read them through run_sweep: a record that no longer counts as
    # finished (another configuration, or a checkpoint it lists now holding other weights)
    # would be run again there, with its seed's model trained where it is not shipped.
    from pathlib import Path

    from pclast_lite.experiments import runner

    folder = Path(__file__).resolve().parents[1] / "results" / "05_planner_grid"
    committed = {path.stem for path in folder.glob("*.json")}
    runs = [r for r in planner_grid.planner_grid_runs(FULL) if r.run_id in committed]
    assert len(runs) == len(committed), "a record in results/05_planner_grid is not a grid run"
    checksums = runner.walk_checksums(runs, FULL) if runs else {}
    stale = [
        r.run_id for r in runs if not runner.is_finished(r, FULL, folder, checksums[r.walk_key])
    ]
    assert not stale, stale
