import json
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import pytest
import torch

import pclast_lite.experiments.runner as runner
import pclast_lite.experiments.table1 as table1
from pclast_lite.__main__ import COMMANDS
from pclast_lite.__main__ import main as command_line
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.device import run_parallel
from pclast_lite.experiments.runner import RECORD_KEYS, is_finished, load_record, run_one, run_sweep
from pclast_lite.experiments.table1 import TABLE1_ROWS, Run, results_folder, run_config, table1_runs


@pytest.fixture
def fake_execute(monkeypatch):
    """Replace training with a cheap stand-in that counts calls and can be told to fail."""
    calls = []
    failing = set()

    def execute(run, settings, dataset):
        calls.append(run.run_id)
        if run.run_id in failing:
            raise RuntimeError(f"boom in {run.run_id}")
        return {
            "metrics": {"success_rate": 10.0 * run.seed, "spl": float("nan")},
            "curve": {"steps": [1, 2], "success_rate": [0.0, 5.0]},
            "curve_unit": "environment steps",
        }

    monkeypatch.setattr(table1, "execute", execute)
    monkeypatch.setattr(table1, "get_dataset", _stub_walk)
    return calls, failing


def _stub_walk(maze, config):
    return SimpleNamespace(maze=maze, sha256=f"sha-of-{maze}")


QUICK, FULL = Settings.for_profile("quick"), Settings.for_profile("full")


def test_table1_has_the_papers_rows():
    assert len(TABLE1_ROWS) == 12
    assert {m for m, _, _ in TABLE1_ROWS.values()} == {"ppo", "cql", "rig"}
    assert sum(1 for m, _, r in TABLE1_ROWS.values() if m == "ppo" and r == "dense") == 3


def test_run_validation_and_ids():
    run = Run("ppo", "pclast", "dense", "hallway", 2)
    assert run.run_id == "ppo-pclast-dense-hallway-s2"
    assert run.row == "PPO + PCLaSt (dense)"
    with pytest.raises(ValueError, match="not a Table 1 row"):
        Run("cql", "image", "dense", "hallway", 0)
    with pytest.raises(ValueError, match="seed"):
        Run("rig", "vae", "none", "hallway", -1)
    # One spelling per maze, so that a run never gets two records.
    for maze in ("Hallway", "corridor"):
        with pytest.raises(ValueError, match="maze must be one of"):
            Run("ppo", "image", "dense", maze, 0)


def test_table1_runs_grid_and_filters():
    full = table1_runs(FULL)
    assert len(full) == 12 * 3 * 3 + 12 * len(FULL.arm.baseline_seeds)
    assert len({r.run_id for r in full}) == len(full)
    assert len(table1_runs(QUICK)) == 12
    ppo = table1_runs(FULL, methods=["ppo"], mazes=["rooms"], seeds=[0])
    assert [r.row for r in ppo] == [k for k in TABLE1_ROWS if k.startswith("PPO")]
    assert len(table1_runs(FULL, representations=["vae"])) == 9 + len(FULL.arm.baseline_seeds)
    with pytest.raises(ValueError, match="no run"):
        table1_runs(FULL, methods=["cql"], rewards=["dense"])
    with pytest.raises(ValueError, match="no run"):
        table1_runs(FULL, mazes=[])


def test_results_folder_per_profile(tmp_path, monkeypatch):
    monkeypatch.setenv("PCLAST_OUTPUT_DIR", str(tmp_path))
    assert results_folder(FULL) == tmp_path / "results" / "table1"
    assert results_folder(QUICK) == tmp_path / "results" / "quick" / "table1"


def test_a_run_finished_by_another_sweep_while_this_one_waited_is_not_run_again(
    tmp_path, fake_execute
):
    calls, _ = fake_execute
    done, fresh = (
        Run("cql", "acro", "sparse", "hallway", 1),
        Run("cql", "pclast", "sparse", "hallway", 1),
    )
    run_one(done, QUICK, tmp_path)  # the other sweep's record, written while this one waited
    for run in (done, fresh):
        runner._claim_and_run(run, QUICK, tmp_path, "sha-of-hallway")
    assert calls == [done.run_id, fresh.run_id]
    assert is_finished(fresh, QUICK, tmp_path, "sha-of-hallway")


def test_a_second_sweep_waits_for_the_first_one_and_reads_its_record(tmp_path, fake_execute):
    import threading

    from pclast_lite.core.cache import exclusive

    calls, _ = fake_execute
    run = Run("cql", "acro", "sparse", "hallway", 1)
    args = (run, QUICK, tmp_path, "sha-of-hallway")
    with exclusive(tmp_path / f"{run.run_id}.json"):  # the first sweep is computing the run
        second = threading.Thread(target=runner._claim_and_run, args=args)
        second.start()
        second.join(timeout=0.5)
        assert second.is_alive()  # blocked on the lock, not computing
        run_one(run, QUICK, tmp_path)
    second.join(timeout=30)
    assert not second.is_alive() and calls == [run.run_id]


def test_record_schema_and_validation(tmp_path, fake_execute):
    run = Run("cql", "acro", "sparse", "hallway", 1)
    record = run_one(run, QUICK, tmp_path)
    path = tmp_path / f"{run.run_id}.json"
    assert set(RECORD_KEYS) <= set(record)
    assert record["status"] == "ok" and record["error"] is None
    assert record["metrics"]["spl"] is None  # NaN is stored as JSON null
    assert record["config"]["method"]["gradient_steps"] == QUICK.cql.gradient_steps == 100
    assert record["config"]["dataset_sha256"] == "sha-of-hallway"
    assert "stable-baselines3" in record["versions"]
    assert record["versions"]["torch_threads"] == "1"  # what the run used, not the caller's
    assert load_record(path, Run) == record
    assert "training_seeds" not in record["config"]["eval"]
    text = json.loads(path.read_text())
    text["metrics"]["success_rate"] = 99.0
    path.write_text(json.dumps(text))
    with pytest.raises(ValueError, match="checksum"):
        load_record(path, Run)
    text["schema_version"] = 99
    path.write_text(json.dumps(text))
    with pytest.raises(ValueError, match="schema version"):
        load_record(path, Run)
    path.write_text("{not json")
    with pytest.raises(ValueError, match="not a readable JSON"):
        load_record(path, Run)
    assert not is_finished(run, QUICK, tmp_path, "sha-of-hallway")


def test_resume_skips_finished_runs(tmp_path, fake_execute):
    calls, _ = fake_execute
    runs = table1_runs(QUICK, methods=["cql"])
    first = run_sweep(runs, QUICK, tmp_path)
    assert len(calls) == 3 and all(r["status"] == "ok" for r in first)
    second = run_sweep(runs, QUICK, tmp_path)
    assert len(calls) == 3
    assert second == first
    assert sorted(p.stem for p in tmp_path.glob("*.json")) == sorted(r.run_id for r in runs)


def test_a_failed_run_is_isolated_and_retried(tmp_path, fake_execute):
    calls, failing = fake_execute
    runs = table1_runs(QUICK, methods=["rig"])
    failing.add(runs[1].run_id)
    records = run_sweep(runs, QUICK, tmp_path)
    assert [r["status"] for r in records] == ["ok", "failed", "ok"]
    assert "boom in" in records[1]["error"] and "RuntimeError" in records[1]["error"]
    failing.clear()
    again = run_sweep(runs, QUICK, tmp_path)
    assert calls[-1] == runs[1].run_id and len(calls) == 4
    assert [r["status"] for r in again] == ["ok", "ok", "ok"]


def test_a_changed_config_reruns(tmp_path, fake_execute, monkeypatch):
    calls, _ = fake_execute
    runs = table1_runs(QUICK, methods=["cql"], representations=["image"])
    run_sweep(runs, QUICK, tmp_path)
    monkeypatch.setattr(
        table1, "get_dataset", lambda maze, config: SimpleNamespace(maze=maze, sha256="other")
    )
    assert not is_finished(runs[0], QUICK, tmp_path, "other")
    run_sweep(runs, QUICK, tmp_path)
    assert len(calls) == 2


def test_cli_status_and_run(tmp_path, fake_execute, monkeypatch, capsys):
    monkeypatch.setenv("PCLAST_OUTPUT_DIR", str(tmp_path))
    argv = ["--profile", "quick", "--methods", "ppo", "--representations", "acro"]
    assert command_line(["table1", "status", *argv]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split() == ["row", "ok", "failed", "invalid", "missing"]
    assert lines[2].split()[-4:] == ["0", "0", "0", "1"] and lines[2].startswith("PPO + ACRO")
    assert lines[-1].split() == ["total", "0", "0", "0", "2"]
    assert command_line(["table1", "run", *argv]) == 0
    assert "2 of 2 runs ok" in capsys.readouterr().out
    command_line(["table1", "status", *argv])
    assert capsys.readouterr().out.splitlines()[-1].split() == ["total", "2", "0", "0", "0"]
    _, failing = fake_execute
    failing.add("ppo-acro-sparse-hallway-s0")
    (results_folder(QUICK) / "ppo-acro-sparse-hallway-s0.json").unlink()
    assert command_line(["table1", "run", *argv]) == 1
    assert "failed: ppo-acro-sparse-hallway-s0" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "--jobs", "0"], "--jobs must be at least 1"),
        (["status", "--seeds", "-1"], "seed must be a non-negative int"),
        (["status", "--seeds", "0", "0"], "--seeds lists a value twice"),
        (["status", "--mazes", "arm", "--profile", "quick"], "the filters select no run"),
        (["status", "--methods", "dqn"], "invalid choice"),
        (["walk"], "invalid choice"),
    ],
)
def test_cli_usage_errors_exit_2_with_one_line(argv, message, capsys):
    with pytest.raises(SystemExit) as stop:
        command_line(["table1", *argv])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert message in err.splitlines()[-1] and "Traceback" not in err


def test_one_command_line_dispatches_and_answers_help_at_once():
    import subprocess
    import sys
    import time

    start = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-m", "pclast_lite", "--help"], capture_output=True, text=True
    )
    assert out.returncode == 0 and time.perf_counter() - start < 5.0
    assert all(name in out.stdout for name in ("table1", "ablations", "reproduce", "bench"))
    for argv in ["--help"] + [f"{name} --help" for name in COMMANDS]:
        loaded = subprocess.run(
            [
                sys.executable,
                "-c",
                f"import sys, runpy; sys.argv = ['x', *{argv.split()!r}]\n"
                "try:\n    runpy.run_module('pclast_lite', run_name='__main__')\n"
                "except SystemExit:\n    pass\nprint(' '.join(sys.modules), file=sys.stderr)",
            ],
            capture_output=True,
            text=True,
            check=True,
        ).stderr.split()
        assert "torch" not in loaded and "sklearn" not in loaded, argv
    for argv, code in (([], 2), (["sweep"], 2), (["table1", "--help"], 0)):
        done = subprocess.run([sys.executable, "-m", "pclast_lite", *argv], capture_output=True)
        assert done.returncode == code, (argv, done.stderr)


def test_the_runner_takes_runspec_runs_only(tmp_path):
    with pytest.raises(TypeError, match="RunSpec"):
        run_sweep([object()], QUICK, tmp_path)
    with pytest.raises(TypeError, match="list of RunSpec"):
        run_sweep("ppo-acro-dense-hallway-s0", QUICK, tmp_path)
    assert isinstance(Run("ppo", "acro", "dense", "hallway", 0), runner.RunSpec)


def _resign(path, record):
    record["sha256"] = runner._checksum(record)
    path.write_text(json.dumps(record))


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda r: r.pop("metrics"), "lacks the keys"),
        (lambda r: r.update(status="running"), "status must be"),
        (lambda r: r["curve"].update(steps=[1]), "equally long"),
        (lambda r: r["curve"].pop("success_rate"), "equally long"),
        (lambda r: r.update(curve=[1, 2]), "equally long"),
    ],
)
def test_load_record_rejects_malformed_records(tmp_path, fake_execute, change, match):
    run = Run("ppo", "image", "sparse", "rooms", 0)
    record = run_one(run, QUICK, tmp_path)
    path = tmp_path / f"{run.run_id}.json"
    change(record)
    _resign(path, record)  # a valid checksum, so the check under test is the one that fires
    with pytest.raises(ValueError, match=match):
        load_record(path, Run)
    assert not is_finished(run, QUICK, tmp_path, "sha-of-hallway")


def test_run_config_holds_only_what_the_run_reads(fake_execute):
    image = run_config(Run("cql", "image", "sparse", "hallway", 0), FULL, "x")
    acro = run_config(Run("rig", "acro", "none", "hallway", 0), FULL, "x")
    vae = run_config(Run("rig", "vae", "none", "hallway", 0), FULL, "x")
    assert "representation_model" not in image and "representation_model" in acro
    assert not any(k.startswith("vae_") for k in acro["method"])
    assert vae["method"]["vae_beta"] == 0.1 and "representation_model" not in vae
    for config in (image, acro, vae):
        assert {"training_seeds", "mazes"}.isdisjoint(config["eval"])
        assert config["eval"]["pairs"] == 100


def test_a_vae_change_reruns_the_vae_row_only(tmp_path, fake_execute, monkeypatch):
    calls, _ = fake_execute
    runs = table1_runs(QUICK, methods=["rig"])
    run_sweep(runs, QUICK, tmp_path)
    changed = replace(QUICK, rig=replace(QUICK.rig, vae_steps=7))
    finished = [is_finished(r, changed, tmp_path, "sha-of-hallway") for r in runs]
    assert finished == [False, True, True]
    run_sweep(runs, changed, tmp_path)
    assert calls[3:] == ["rig-vae-none-hallway-s0"]


def test_a_dead_worker_leaves_failed_records(tmp_path, fake_execute, monkeypatch):
    calls, _ = fake_execute
    runs = table1_runs(QUICK, methods=["cql"])

    def dying_pool(function, calls_args, n_jobs):
        function(*calls_args[0])
        raise RuntimeError("A worker process managed by the executor was unexpectedly terminated")

    monkeypatch.setattr(runner, "run_parallel", dying_pool)
    records = run_sweep(runs, QUICK, tmp_path, n_jobs=2)
    assert [r["status"] for r in records].count("ok") == 1
    dead = [r for r in records if r["status"] == "failed"]
    assert len(dead) == 2 and all("unexpectedly terminated" in r["error"] for r in dead)
    assert len(calls) == 1
    monkeypatch.setattr(runner, "run_parallel", run_parallel)
    again = run_sweep(runs, QUICK, tmp_path)  # the next call retries the two
    assert [r["status"] for r in again] == ["ok"] * 3 and len(calls) == 3


def test_runs_are_single_threaded_wherever_they_run(tmp_path, fake_execute, monkeypatch):
    seen = []

    def execute(run, settings, dataset):
        seen.append(torch.get_num_threads())
        return {"metrics": {}, "curve": {"steps": [], "success_rate": []}, "curve_unit": ""}

    monkeypatch.setattr(table1, "execute", execute)
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        run_one(Run("cql", "pclast", "sparse", "hallway", 0), QUICK, tmp_path)
        assert seen == [1] and torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def test_committed_table1_records_are_current():
    # The 108 committed full-profile records must count as finished under today's code: a
    # change to what a run's configuration holds would silently schedule the 16.5-core-hour
    # sweep again. The walks are collected (a few seconds each) if the cache lacks them.
    folder = Path(__file__).resolve().parents[1] / "results" / "table1"
    runs = table1_runs(FULL)
    checksums = runner.walk_checksums(runs, FULL)
    stale = [r.run_id for r in runs if not is_finished(r, FULL, folder, checksums[r.walk_key])]
    assert not stale, stale


def test_a_run_another_process_holds_is_taken_last(tmp_path, fake_execute):
    import fcntl
    import threading
    import time

    calls, _ = fake_execute
    runs = table1_runs(QUICK, methods=["cql"])
    held = runs[0]
    # Another sweep computing the first run: it holds the run's lock until this sweep has
    # done the other two, then writes its record and lets go.
    with open(tmp_path / f"{held.run_id}.json.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)

        def other_sweep():
            # A sweep that waits for the held run first would never get there: give up after
            # 30 s, so that the order below fails instead of the test hanging.
            deadline = time.monotonic() + 30
            while len(calls) < 2 and time.monotonic() < deadline:
                time.sleep(0.01)
            run_one(held, QUICK, tmp_path)
            fcntl.flock(lock, fcntl.LOCK_UN)

        other = threading.Thread(target=other_sweep)
        other.start()
        records = run_sweep(runs, QUICK, tmp_path)
        other.join()
    assert calls == [runs[1].run_id, runs[2].run_id, held.run_id]  # the last one is the other's
    assert [r["status"] for r in records] == ["ok"] * 3
