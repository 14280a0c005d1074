"""Notebook 07's offline-RL grid: the runs, a real tiny fit per cell, records read back without
fitting again, failures named, the command line and the committed records."""

import dataclasses
import json

import pytest

import pclast_lite as pl
from pclast_lite.__main__ import main as command_line
from pclast_lite.experiments import offline_grid, runner
from pclast_lite.experiments.offline_grid import OFFLINE_QUALITIES, OfflineRun
from pclast_lite.representation.registry import REPRESENTATIONS

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture
def tiny_settings(tiny_exo_settings):
    return tiny_exo_settings


def test_the_grid_is_every_quality_by_every_representation():
    settings = pl.Settings.for_profile("full")
    runs = offline_grid.offline_runs(settings)
    assert [(r.quality, r.representation) for r in runs[:2]] == [
        ("medium", "acro"),
        ("medium", "pclast"),
    ]
    assert len(runs) == len(OFFLINE_QUALITIES) * len(REPRESENTATIONS) == 18
    assert {r.seed for r in runs} == {settings.exo.seed}
    assert len({r.run_id for r in runs}) == 18
    assert len(offline_grid.offline_runs(settings, [0, 1, 2])) == 54
    with pytest.raises(ValueError, match="select no run"):
        offline_grid.offline_runs(settings, [])


@pytest.mark.parametrize(
    "args, error",
    [
        (("random", "acro"), "quality must be one of"),
        (("expert", "vae"), "representation must be one of"),
        (("expert", "acro", -1), "non-negative int"),
        (("expert", "acro", True), "non-negative int"),
    ],
)
def test_a_bad_run_is_refused(args, error):
    with pytest.raises(ValueError, match=error):
        OfflineRun(*args)


def test_a_tiny_grid_records_each_cell_and_reads_it_back(tiny_settings, monkeypatch):
    runs = [OfflineRun("expert", "acro"), OfflineRun("expert", "curl")]
    assert all(isinstance(run, runner.RunSpec) for run in runs)
    records = runner.run_sweep(runs, tiny_settings)
    folder = OfflineRun.folder(tiny_settings)
    assert folder.parts[-3:] == ("results", "quick", "07_offline_rl")
    for run, record in zip(runs, records, strict=True):
        assert record["status"] == "ok", record["error"]
        assert 0 <= record["metrics"]["success_rate"] <= 100
        assert record["config"]["cql"]["gradient_steps"] == tiny_settings.exo.cql_steps
        assert record["config"]["eval"]["pairs"] == tiny_settings.exo.pairs
        # The representation the fit used is named, so a retrained one makes the record stale:
        # ACRO is φ of an inverse model, CURL a representation of its own objective.
        kind = {"acro": "models/", "curl": "representations/"}[run.representation]
        assert [c["file"] for c in record["checkpoints"] if c["file"].startswith(kind)]

    def must_not_run(*args):
        raise AssertionError("a finished run was run again")

    monkeypatch.setattr(runner, "run_one", must_not_run)
    assert runner.run_sweep(runs, tiny_settings) == records


def test_summaries_come_from_the_records(tiny_settings, monkeypatch):
    calls = []

    def fake_records(runs, settings, n_jobs, rebuild_walks):
        calls.append((len(runs), n_jobs, rebuild_walks))
        return [{"metrics": {"success_rate": float(i)}} for i, _ in enumerate(runs)]

    monkeypatch.setattr(offline_grid, "ok_records", fake_records)
    summaries = offline_grid.offline_summaries(tiny_settings, n_jobs=2)
    assert calls == [(18, 2, False)]
    assert list(summaries)[:2] == [("medium", "acro"), ("medium", "pclast")]
    assert summaries["expert", "curl"] == {"success_rate": 17.0}


def test_current_records_are_read_without_collecting_a_dataset(tiny_settings, monkeypatch):
    runs = [OfflineRun("expert", "acro")]
    monkeypatch.setattr(offline_grid, "offline_runs", lambda s, seeds: runs)
    first = offline_grid.offline_summaries(tiny_settings)

    def collect(*args):
        raise RuntimeError("collected a dataset")

    monkeypatch.setattr(offline_grid, "get_exo_dataset", collect)
    assert offline_grid.offline_summaries(tiny_settings) == first
    # A changed setting leaves no current record: that run goes through the sweep, which
    # collects its dataset to compare the checksum.
    longer = dataclasses.replace(tiny_settings.exo, cql_steps=4)
    changed = dataclasses.replace(tiny_settings, exo=longer)
    with pytest.raises(RuntimeError, match="collected a dataset"):
        offline_grid.offline_summaries(changed)
    # So does a record whose weights are no longer the cache's.
    path = OfflineRun.folder(tiny_settings) / "expert-acro-s0.json"
    record = json.loads(path.read_text())
    record["checkpoints"][0]["weights_sha256"] = "0" * 64
    record["sha256"] = runner._checksum(record)
    path.write_text(json.dumps(record))
    with pytest.raises(RuntimeError, match="collected a dataset"):
        offline_grid.offline_summaries(tiny_settings)


def test_a_failed_fit_is_named(tiny_settings, monkeypatch):
    def broken(*args):
        raise RuntimeError("boom")

    monkeypatch.setattr(offline_grid, "offline_rl", broken)
    monkeypatch.setattr(
        offline_grid, "offline_runs", lambda s, seeds: [OfflineRun("medium", "homer")]
    )
    with pytest.raises(RuntimeError, match="medium-homer-s0"):
        offline_grid.offline_summaries(tiny_settings)
    path = OfflineRun.folder(tiny_settings) / "medium-homer-s0.json"
    assert "boom" in json.loads(path.read_text())["error"]


@pytest.mark.parametrize(
    "argv",
    [
        ["status", "--qualities", "random"],
        ["status", "--representations", "vae"],
        ["status", "--seeds", "-1"],
        ["status", "--qualities", "expert", "expert"],
    ],
)
def test_the_command_line_exits_2_on_usage_errors(argv, capsys):
    with pytest.raises(SystemExit) as exit_info:
        command_line(["offline-grid", *argv])
    assert exit_info.value.code == 2
    assert "usage" in capsys.readouterr().err


def test_status_reads_the_records_without_building_anything(tmp_output, capsys, monkeypatch):
    monkeypatch.setattr(offline_grid, "get_exo_dataset", lambda *a: pytest.fail("built a walk"))
    argv = ["offline-grid", "status", "--profile", "quick", "--qualities", "expert"]
    assert command_line(argv) == 0
    out = capsys.readouterr().out
    assert "curl" in out and "missing" in out


def test_the_committed_records_are_current_runner_records():
    full = pl.Settings.for_profile("full")
    for run in offline_grid.offline_runs(full):
        record = runner.read_record(run, full)
        assert record["status"] == "ok" and record["run"] == dataclasses.asdict(run)
        expected = run.record_config(full, record["config"]["dataset_sha256"])
        assert record["config"] == json.loads(json.dumps(expected))


def test_the_command_line_offers_exactly_the_grids_names():
    # The parser keeps its own copies (it imports nothing heavy); they must not drift.
    import argparse

    from pclast_lite.experiments import cli, planner_grid

    def choices(filters, option):
        parser = argparse.ArgumentParser()
        filters(parser)
        (action,) = [a for a in parser._actions if option in a.option_strings]
        return tuple(action.choices)

    assert choices(cli._offline_filters, "--qualities") == OFFLINE_QUALITIES
    assert choices(cli._offline_filters, "--representations") == REPRESENTATIONS
    assert choices(cli._planner_grid_filters, "--planners") == tuple(planner_grid.PLANNERS)
