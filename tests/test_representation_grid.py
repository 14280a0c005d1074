"""Notebook 07's representation grid: the runs, a real tiny run per kind, records read back
without running again, the compact cluster labels, the command line and the committed records."""

import dataclasses
import json

import numpy as np
import pytest

import pclast_lite as pl
from pclast_lite.__main__ import main as command_line
from pclast_lite.experiments import representation_grid, runner
from pclast_lite.experiments.exo_study import clustered_states
from pclast_lite.experiments.representation_grid import (
    CONTROLS,
    NOISE,
    PROBE_METRICS,
    RepresentationRun,
)
from pclast_lite.representation.registry import REPRESENTATIONS

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture
def tiny_settings(tiny_exo_settings):
    return tiny_exo_settings


def test_the_grid_is_every_representation_then_the_controls():
    settings = pl.Settings.for_profile("full")
    runs = representation_grid.representation_runs(settings)
    assert [(r.representation, r.noise) for r in runs] == [
        *((name, "noisy") for name in REPRESENTATIONS),
        *((name, "noise-free") for name in CONTROLS),
    ]
    assert len({r.run_id for r in runs}) == 8 and {r.seed for r in runs} == {settings.exo.seed}
    assert len(representation_grid.representation_runs(settings, [0, 1, 2])) == 24
    with pytest.raises(ValueError, match="select no run"):
        representation_grid.representation_runs(settings, [])
    # PCLaSt reads ACRO's model: the sweep trains ACRO first.
    ranks = {r.representation: r.cost_rank for r in runs}
    assert ranks["acro"] < ranks["pclast"]


@pytest.mark.parametrize(
    "args, error",
    [
        (("vae",), "representation must be one of"),
        (("acro", "quiet"), "noise must be one of"),
        (("curl", "noise-free"), "noise-free control"),
        (("acro", "noisy", -1), "non-negative int"),
    ],
)
def test_a_bad_run_is_refused(args, error):
    with pytest.raises(ValueError, match=error):
        RepresentationRun(*args)


def test_a_tiny_grid_measures_each_kind_of_run_and_reads_it_back(tiny_settings, monkeypatch):
    runs = [
        RepresentationRun("pclast", "noisy"),
        RepresentationRun("acro", "noise-free"),
        RepresentationRun("curl", "noisy"),
    ]
    assert all(isinstance(run, runner.RunSpec) for run in runs)
    records = runner.run_sweep(runs, tiny_settings)
    folder = RepresentationRun.folder(tiny_settings)
    assert folder.parts[-3:] == ("results", "quick", "07_representations")
    walk = runs[0].walk(tiny_settings)
    picked = clustered_states(walk, tiny_settings.exo, 0)
    for run, record in zip(runs, records, strict=True):
        assert record["status"] == "ok", record["error"]
        metrics = record["metrics"]
        assert metrics["agent_px"] > 0 and metrics["training_seconds"] > 0
        assert 0.0 <= metrics["fragmentation"] <= 1.0
        labels = representation_grid.decode_labels(metrics["clusters"]["labels"])
        assert len(labels) == len(picked) and set(labels.tolist()) <= set(range(4))
        noisy = run.noise == "noisy"
        assert ("distractor_share_of_chance" in metrics) is noisy
        assert ("explorer" in metrics) is noisy and ("planner" in metrics) is (
            run.representation == "pclast"
        )
        assert set(representation_grid.probe_metrics(metrics)) <= set(PROBE_METRICS)
    explorer = records[0]["metrics"]["explorer"]
    assert explorer["states"] == explorer["states"][:200] and len(explorer["on"][0]) == 2
    assert 0 <= records[0]["metrics"]["planner"]["success_rate"] <= 100
    # The noise-free control trains on the same walk with the agent's tile alone.
    assert records[1]["config"]["dataset_sha256"] == runs[1].walk(tiny_settings).sha256
    assert records[1]["config"]["dataset_sha256"] != walk.sha256

    def must_not_run(*args):
        raise AssertionError("a finished run was run again")

    monkeypatch.setattr(runner, "run_one", must_not_run)
    assert runner.run_sweep(runs, tiny_settings) == records


def test_summaries_come_from_the_records(tiny_settings, monkeypatch):
    calls = []

    def fake_records(runs, settings, n_jobs, rebuild_walks=True):
        calls.append((len(runs), n_jobs))
        return [{"metrics": {"agent_px": float(i)}} for i, _ in enumerate(runs)]

    monkeypatch.setattr(representation_grid, "ok_records", fake_records)
    summaries = representation_grid.representation_summaries(tiny_settings, n_jobs=2)
    assert calls == [(8, 2)]
    assert list(summaries)[:2] == [("acro", "noisy"), ("pclast", "noisy")]
    assert summaries["pclast", "noise-free"] == {"agent_px": 7.0}


def test_cluster_labels_round_trip_and_bad_labels_are_refused():
    labels = np.array([0, 9, 10, 35, 3])
    text = representation_grid.encode_labels(labels)
    assert text == "09az3"
    assert np.array_equal(representation_grid.decode_labels(text), labels)
    with pytest.raises(ValueError, match=r"labels must lie in \[0, 36\)"):
        representation_grid.encode_labels(np.array([36]))
    with pytest.raises(ValueError, match="cluster labels are characters"):
        representation_grid.decode_labels("0A")


@pytest.mark.parametrize(
    "argv",
    [
        ["status", "--representations", "vae"],
        ["status", "--noise", "loud"],
        ["status", "--seeds", "-1"],
        ["status", "--representations", "curl", "--noise", "noise-free"],
    ],
)
def test_the_command_line_exits_2_on_usage_errors(argv, capsys):
    with pytest.raises(SystemExit) as exit_info:
        command_line(["representation-grid", *argv])
    assert exit_info.value.code == 2
    assert "usage" in capsys.readouterr().err


def test_status_reads_the_records_without_building_anything(tmp_output, capsys, monkeypatch):
    monkeypatch.setattr(representation_grid, "walk_of", lambda *a: pytest.fail("built a walk"))
    argv = ["representation-grid", "status", "--profile", "quick", "--noise", "noise-free"]
    assert command_line(argv) == 0
    out = capsys.readouterr().out
    assert "pclast noise-free" in out and "missing" in out and "curl" not in out


def test_the_committed_records_are_current_runner_records():
    full = pl.Settings.for_profile("full")
    for run in representation_grid.representation_runs(full):
        record = runner.read_record(run, full)
        assert record["status"] == "ok" and record["run"] == dataclasses.asdict(run)
        expected = run.record_config(full, record["config"]["dataset_sha256"])
        assert record["config"] == json.loads(json.dumps(expected))
    acro = runner.read_record(RepresentationRun("acro"), full)
    pclast = runner.read_record(RepresentationRun("pclast"), full)
    # One model gives both: the same checkpoint, the same training.
    assert acro["checkpoints"] == pclast["checkpoints"]


def test_the_command_line_offers_exactly_the_grids_names():
    # The parser keeps its own copies (it imports nothing heavy); they must not drift.
    import argparse

    from pclast_lite.experiments import cli

    parser = argparse.ArgumentParser()
    cli._representation_filters(parser)
    choices = {a.dest: tuple(a.choices) for a in parser._actions if a.choices}
    assert choices == {"representations": REPRESENTATIONS, "noise": NOISE}
