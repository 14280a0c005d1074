"""Notebook 04's study of the refitted δ as a grid (pclast_lite.experiments.forward_study)."""

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from pclast_lite.__main__ import main as command_line
from pclast_lite.core.config.settings import Settings
from pclast_lite.experiments import forward_study, runner
from pclast_lite.experiments.forward_study import ForwardStudyRun
from pclast_lite.representation.refine import ForwardErrors

FULL = Settings.for_profile("full")
QUICK = Settings.for_profile("quick")


def test_the_runs_are_the_ladder_of_lengths_then_the_designs():
    runs = forward_study.forward_study_runs(FULL)
    assert [run.label(FULL) for run in runs] == [
        "5000 steps",
        "20000 steps (default)",
        "50000 steps",
        "Gaussian likelihood",
        "direct mean",
        "two-step rollout loss",
    ]
    configs = {run.label(FULL): run.refine_config(FULL) for run in runs}
    assert configs["20000 steps (default)"] == FULL.refine
    designs = runs[len(FULL.forward_study.lengths) :]
    assert {run.steps for run in designs} == {FULL.forward_study.design_steps}
    assert configs["Gaussian likelihood"].forward_loss == "nll"
    assert not configs["direct mean"].forward_residual
    assert configs["two-step rollout loss"].forward_horizon == 2
    assert {(run.maze, run.seed) for run in runs} == {("hallway", 0)}
    assert len({run.run_id for run in runs}) == len(runs)
    assert runs[0].run_id == "residual-5000-hallway-s0"
    # the quick profile's ladder has its own lengths; its default is still the shipped refit
    quick = forward_study.forward_study_runs(QUICK)
    assert [run.label(QUICK) for run in quick][:2] == ["100 steps", "20000 steps (default)"]


def test_a_bad_run_is_refused_with_what_is_accepted():
    with pytest.raises(ValueError, match="design must be one of"):
        ForwardStudyRun("cubic", 100, "hallway", 0)
    for steps in (0, -5, 1.5, True):
        with pytest.raises(ValueError, match="steps must be a positive int"):
            ForwardStudyRun("residual", steps, "hallway", 0)
    with pytest.raises(ValueError, match="maze"):
        ForwardStudyRun("residual", 100, "Hallway", 0)
    with pytest.raises(ValueError, match="select no run"):
        forward_study.forward_study_runs(FULL, mazes=[])


def test_a_record_keeps_every_array_the_notebook_draws():
    rng = np.random.default_rng(0)
    errors = ForwardErrors(
        open_loop=rng.uniform(2, 5, 10),
        probe_floor=rng.uniform(1, 2, 10),
        no_motion=rng.uniform(5, 9, 10),
        wall_predicted=rng.normal(size=(7, 2)),
        wall_true=rng.normal(size=(7, 2)),
    )
    metrics = forward_study.error_metrics(errors)
    assert metrics["one_step_px"] == errors.open_loop[0]
    assert metrics["ten_step_px"] == errors.open_loop[-1]
    again = forward_study.errors_from_metrics(metrics)
    for name in forward_study.ARRAYS:
        np.testing.assert_array_equal(getattr(again, name), getattr(errors, name))
    assert again.wall_error == metrics["wall_error_px"]


def _stand_in(monkeypatch, fail=()):
    """Cheap stand-ins for the walk and the refit: each run's one-step error is its steps."""

    def execute(self, settings, dataset):
        if self.design in fail:
            raise RuntimeError("refit diverged")
        errors = ForwardErrors(
            open_loop=np.full(10, float(self.steps)),
            probe_floor=np.ones(10),
            no_motion=np.full(10, 9.0),
            wall_predicted=np.zeros((3, 2)),
            wall_true=np.ones((3, 2)),
        )
        return {"metrics": {**forward_study.error_metrics(errors), "training_minutes": 1.5}}

    monkeypatch.setattr(ForwardStudyRun, "walk", lambda self, s: SimpleNamespace(sha256="sha"))
    monkeypatch.setattr(ForwardStudyRun, "execute", execute)


def test_the_study_reads_its_records_by_label_and_runs_only_the_missing(tmp_output, monkeypatch):
    _stand_in(monkeypatch)
    errors, minutes = forward_study.study_errors("hallway", 0, QUICK)
    labels = [run.label(QUICK) for run in forward_study.forward_study_runs(QUICK)]
    assert list(errors) == labels == list(minutes)
    assert errors["100 steps"].open_loop[0] == 100.0
    assert set(minutes.values()) == {1.5}
    ran = []
    monkeypatch.setattr(ForwardStudyRun, "execute", lambda self, s, d: ran.append(self))
    again, _ = forward_study.study_errors("hallway", 0, QUICK)  # every record is current
    assert ran == []
    assert again["direct mean"].wall_error == errors["direct mean"].wall_error


def test_a_failed_refit_stops_the_study_with_its_record_named(tmp_output, monkeypatch):
    _stand_in(monkeypatch, fail=("direct-mean",))
    with pytest.raises(RuntimeError, match="direct-mean-100-hallway-s0"):
        forward_study.study_errors("hallway", 0, QUICK)


def test_the_command_line_counts_records_and_refuses_bad_flags(capsys):
    assert command_line(["forward-study", "status", "--profile", "full"]) == 0
    out = capsys.readouterr().out
    assert "04_forward_study" in out and "residual 50000" in out
    for argv in (["status", "--seeds", "-1"], ["status", "--mazes", "arm"], ["nope"]):
        with pytest.raises(SystemExit) as stop:
            command_line(["forward-study", *argv])
        assert stop.value.code == 2, argv


def test_committed_forward_study_records_are_current():
    # Notebook 04 reads them through run_sweep: a record that no longer counts as finished (a
    # changed setting, or a checkpoint it lists now holding other weights) would be refitted
    # there, for up to 40 minutes.
    folder = Path(__file__).resolve().parents[1] / "results" / "04_forward_study"
    runs = forward_study.forward_study_runs(FULL)
    checksums = runner.walk_checksums(runs, FULL)
    stale = [
        r.run_id for r in runs if not runner.is_finished(r, FULL, folder, checksums[r.walk_key])
    ]
    assert not stale, stale
