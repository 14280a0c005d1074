"""Checking committed records by training their runs again (pclast_lite.experiments.verify)."""

import json
import os
from types import SimpleNamespace

import pytest

import pclast_lite.experiments.table1 as table1
from pclast_lite.__main__ import main as command_line
from pclast_lite.core.config.settings import Settings
from pclast_lite.experiments.runner import read_record, run_sweep
from pclast_lite.experiments.verify import checks_path, compare_records, is_rounding, verify_runs

QUICK = Settings.for_profile("quick")


def _execute(run, settings, dataset):
    return {"metrics": {"success_rate": 10.0 * run.seed, "spl": None}}


@pytest.fixture
def grid(tmp_path, monkeypatch):
    """Two committed quick-profile records of a cheap stand-in for training."""
    monkeypatch.setenv("PCLAST_OUTPUT_DIR", str(tmp_path / "out"))
    monkeypatch.setenv("PCLAST_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("PCLAST_PRETRAINED", raising=False)
    monkeypatch.setattr(table1, "execute", _execute)
    monkeypatch.setattr(
        table1, "get_dataset", lambda maze, config: SimpleNamespace(maze=maze, sha256="sha")
    )
    runs = table1.table1_runs(QUICK, methods=["ppo"], representations=["acro"])
    run_sweep(runs, QUICK)
    return runs


def test_a_reproduced_record_is_identical_and_nothing_committed_changes(grid, monkeypatch):
    before = {run.run_id: read_record(run, QUICK) for run in grid}
    seen = {}

    def spy(run, settings, dataset):  # the run executes in a scratch cache, shipped models off
        seen[run.run_id] = (os.environ["PCLAST_CACHE_DIR"], os.environ["PCLAST_PRETRAINED"])
        return _execute(run, settings, dataset)

    monkeypatch.setattr(table1, "execute", spy)
    reports = verify_runs(grid, QUICK)
    assert [r["metrics_identical"] for r in reports] == [True, True]
    assert all(pretrained == "off" for _, pretrained in seen.values())
    assert len({cache for cache, _ in seen.values()}) == 1  # one scratch cache for every run
    assert {run.run_id: read_record(run, QUICK) for run in grid} == before
    assert os.environ.get("PCLAST_PRETRAINED") is None  # restored after the check


def test_a_changed_metric_weight_or_host_is_named(grid):
    committed = read_record(grid[0], QUICK)
    # a capability unlike the one this host recorded, so the check holds on every CPU
    other = "AVX2" if committed["versions"]["cpu_capability"] == "AVX512" else "AVX512"
    committed["checkpoints"] = [{"file": "models/a.pt", "weights_sha256": "1" * 64}]
    again = {
        **committed,
        "metrics": {**committed["metrics"], "success_rate": 99.0},
        "checkpoints": [{"file": "models/a.pt", "weights_sha256": "2" * 64}],
        "versions": {**committed["versions"], "cpu_capability": other},
    }
    report = compare_records(committed, again)
    timed = {**committed, "metrics": {**committed["metrics"], "search_ms": 0.5}}
    slower = {**timed, "metrics": {**timed["metrics"], "search_ms": 1.0}}
    assert compare_records(timed, slower)["changed_times"] == {"search_ms": (0.5, 1.0)}
    assert compare_records(timed, slower)["metrics_identical"]  # times are never compared
    assert not report["metrics_identical"]
    assert report["changed_metrics"] == {"success_rate": (0.0, 99.0)}
    assert report["weights_identical"] == {"models/a.pt": False}
    assert report["host_differences"]["cpu_capability"][1] == other
    old = {k: v for k, v in committed.items() if k != "checkpoints"}
    assert compare_records(old, committed)["weights_identical"] is None


def test_a_metric_summed_in_another_order_is_rounding_not_a_change(grid):
    committed = read_record(grid[0], QUICK)
    spl = 0.31947618435780284  # a mean over 100 episodes, and the same mean summed the other way
    committed["metrics"] = {**committed["metrics"], "spl": spl, "success_rate": 60.0}
    again = {**committed, "metrics": {**committed["metrics"], "spl": 0.3194761843578028}}
    report = compare_records(committed, again)
    assert report["metrics_identical"]
    assert report["rounded_metrics"] == {"spl": (spl, 0.3194761843578028)}
    assert report["changed_metrics"] == {}
    further = {**committed, "metrics": {**committed["metrics"], "spl": spl * (1 + 1e-9)}}
    assert compare_records(committed, further)["changed_metrics"] == {
        "spl": (spl, spl * (1 + 1e-9))
    }
    assert not is_rounding(60.0, 61.0)
    assert not is_rounding(float("nan"), float("nan"))
    assert not is_rounding(1, 1.0000000000000002)  # an integer count is never rounded


def test_verify_of_a_run_without_a_record_is_a_usage_error(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PCLAST_OUTPUT_DIR", str(tmp_path))
    argv = ["verify", "--profile", "quick", "--methods", "ppo", "--representations", "acro"]
    with pytest.raises(SystemExit) as stop:
        command_line(["table1", *argv])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "verify compares committed records" in err.splitlines()[-1] and "Traceback" not in err


def test_ids_narrow_the_grid_and_unknown_ids_are_usage_errors(grid, capsys):
    argv = ["status", "--profile", "quick", "--methods", "ppo", "--representations", "acro"]
    assert command_line(["table1", *argv, "--ids", grid[0].run_id]) == 0
    assert capsys.readouterr().out.splitlines()[-1].split() == ["total", "1", "0", "0", "0"]
    with pytest.raises(SystemExit) as stop:
        command_line(["table1", *argv, "--ids", "ppo-acro-dense-rooms-s7"])
    assert stop.value.code == 2
    assert "do not select" in capsys.readouterr().err


def test_the_verify_command_reports_and_keeps_the_latest_check_of_each_record(grid, capsys):
    argv = ["verify", "--profile", "quick", "--methods", "ppo", "--representations", "acro"]
    assert command_line(["table1", *argv, "--ids", grid[0].run_id]) == 0
    assert f"{grid[0].run_id}: reproduced" in capsys.readouterr().out
    assert command_line(["table1", *argv]) == 0
    checks = json.loads(checks_path(QUICK).read_text())
    assert checks["profile"] == "quick" and sorted(checks["checks"]) == sorted(
        run.run_id for run in grid
    )
    assert all(c["metrics_identical"] and "cpu" in c["versions"] for c in checks["checks"].values())
