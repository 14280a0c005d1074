"""The default planner on notebook 07's noisy maze: the runs, a real tiny run read back without
running again, the refits cached under φ and the walk, and the command line."""

import dataclasses

import pytest

from pclast_lite.__main__ import main as command_line
from pclast_lite.experiments import noisy_planner, runner
from pclast_lite.experiments.exo_study import walk_latents
from pclast_lite.experiments.noisy_planner import PLANNERS, NoisyPlannerRun
from pclast_lite.representation import refine
from pclast_lite.representation.registry import get_representation

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture
def tiny_settings(tiny_exo_settings):
    refits = dataclasses.replace(
        tiny_exo_settings.refine, forward_steps=4, inverse_steps=4, batch_size=16, log_every=2
    )
    return dataclasses.replace(tiny_exo_settings, refine=refits)


def test_the_grid_is_each_seeds_noisy_walk_then_its_control():
    from pclast_lite.core.config.settings import Settings

    full = Settings.for_profile("full")
    runs = noisy_planner.noisy_planner_runs(full, [0, 1])
    assert [r.run_id for r in runs] == ["noisy-s0", "noise-free-s0", "noisy-s1", "noise-free-s1"]
    assert all(isinstance(run, runner.RunSpec) for run in runs)
    with pytest.raises(ValueError, match="select no run"):
        noisy_planner.noisy_planner_runs(full, [])
    with pytest.raises(ValueError, match="noise must be one of"):
        NoisyPlannerRun("loud")
    with pytest.raises(ValueError, match="non-negative int"):
        NoisyPlannerRun("noisy", -1)


def test_a_tiny_run_scores_both_planners_and_reads_back(tiny_settings, monkeypatch):
    runs = noisy_planner.noisy_planner_runs(tiny_settings)
    records = runner.run_sweep(runs, tiny_settings)
    for record in records:
        assert record["status"] == "ok", record["error"]
        metrics = record["metrics"]
        assert set(metrics["planners"]) == set(PLANNERS)
        for summary in metrics["planners"].values():
            assert 0 <= summary["success_rate"] <= 100 and 0 <= summary["near_rate"] <= 100
        assert metrics["success_rate"] == metrics["planners"]["default"]["success_rate"]
        assert record["config"]["planner"]["networks"] == "refined"

    def must_not_run(*args):
        raise AssertionError("a finished run was run again")

    monkeypatch.setattr(runner, "run_one", must_not_run)
    summaries = noisy_planner.planner_summaries(tiny_settings)
    assert list(summaries) == [(n, p) for n in ("noisy", "noise-free") for p in PLANNERS]
    assert summaries["noisy", "default"] == records[0]["metrics"]["planners"]["default"]


def test_refits_are_cached_under_phi_and_the_walk(tiny_settings, monkeypatch):
    walks = {
        run.noise: run.walk(tiny_settings)
        for run in noisy_planner.noisy_planner_runs(tiny_settings)
    }
    fitted = {}
    for noise, walk in walks.items():
        model = get_representation("pclast", walk, tiny_settings.exo).model
        latents = walk_latents(model, walk)
        # φ of each step's own observation: one row per state of the walk.
        assert latents.shape == (len(walk.states), model.config.latent_dim)
        fitted[noise] = (
            model,
            latents,
            noisy_planner.noisy_refits(model, walk, tiny_settings, latents),
        )

    def must_not_fit(*args):
        raise AssertionError("a cached network was fitted again")

    monkeypatch.setattr(refine, "fit_forward_model", must_not_fit)
    monkeypatch.setattr(refine, "fit_one_step_inverse", must_not_fit)
    for noise, (model, latents, first) in fitted.items():
        again = noisy_planner.noisy_refits(model, walks[noise], tiny_settings, latents)
        for name in ("forward_model", "one_step_inverse"):
            before, after = getattr(first, name).state_dict(), getattr(again, name).state_dict()
            assert all((before[k] == after[k]).all() for k in before), (noise, name)
    # The two walks' φ differ, and so do their refits.
    noisy, clean = (fitted[n][2].forward_model.state_dict() for n in ("noisy", "noise-free"))
    assert any((noisy[k] != clean[k]).any() for k in noisy)


def test_the_command_line_counts_and_refuses_bad_filters(tmp_output, capsys):
    assert command_line(["noisy-planner", "status", "--profile", "quick"]) == 0
    assert "noisy" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit_info:
        command_line(["noisy-planner", "status", "--noise", "loud"])
    assert exit_info.value.code == 2


def test_the_committed_records_are_current_and_match_the_representation_grid():
    import json

    from pclast_lite.core.config.settings import Settings
    from pclast_lite.experiments.representation_grid import RepresentationRun

    full = Settings.for_profile("full")
    for run in noisy_planner.noisy_planner_runs(full, list(full.eval.training_seeds)):
        record = runner.read_record(run, full)
        assert record["status"] == "ok" and record["run"] == dataclasses.asdict(run)
        expected = run.record_config(full, record["config"]["dataset_sha256"])
        assert record["config"] == json.loads(json.dumps(expected))
        # The paper's planner is the representation grid's, on the same model and pairs (its
        # outcomes; the times differ between runs).
        grid = runner.read_record(RepresentationRun("pclast", run.noise, run.seed), full)
        outcomes = ("success_rate", "near_rate", "spl", "mean_steps", "mean_optimal_steps")
        paper_row, recorded = record["metrics"]["planners"]["paper"], grid["metrics"]["planner"]
        assert {k: paper_row[k] for k in outcomes} == {k: recorded[k] for k in outcomes}, run
