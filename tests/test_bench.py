import json
import os
import time

import psutil
import pytest
import torch

from pclast_lite import benchmarks
from pclast_lite.bench import main
from pclast_lite.benchmarks import bench_cql, bench_env, bench_threads


def test_bench_env_times_the_collection_it_reports(monkeypatch):
    real_collect = benchmarks.collect

    def slow_collect(*args, **kwargs):
        time.sleep(0.2)
        return real_collect(*args, **kwargs)

    monkeypatch.setattr(benchmarks, "collect", slow_collect)
    rows = bench_env(num_transitions=2000)
    assert [r["maze"] for r in rows] == ["hallway", "rooms", "spiral"]
    for row in rows:
        assert 0.2 <= row["dataset_s"] < 5.0, row
        assert row["maze_steps_per_s"] == pytest.approx(2000 / row["dataset_s"])
        assert row["env_steps_per_s"] > 1000 and row["renders_per_s"] > 10_000, row


def test_bench_cql_reports_milliseconds_per_update(monkeypatch, capsys, tmp_path):
    monkeypatch.setenv("PCLAST_OUTPUT_DIR", str(tmp_path))

    def update(self, batch):
        time.sleep(0.01)
        return {}

    monkeypatch.setattr(benchmarks.CQL, "update", update)
    threads = torch.get_num_threads()
    rows = bench_cql(updates=3)
    assert len(rows) == 4
    # 10 ms of sleep per update, plus the sampling of a batch
    assert all(10.0 <= r["ms_per_update"] < 60.0 for r in rows), rows
    assert torch.get_num_threads() == threads
    assert main(["cql", "--updates", "1"]) == 0
    assert capsys.readouterr().out.count("ms per update") == 4
    record = json.loads((tmp_path / "results" / "bench" / "cql.json").read_text())
    assert record["name"] == "bench_cql" and record["cpu_count"] == os.cpu_count()
    assert [r["setting"] for r in record["rows"]] == [r["setting"] for r in rows]
    assert all(10.0 <= r["ms_per_update"] < 60.0 for r in record["rows"])


def test_bench_threads_runs_each_workload_alone_and_beside_a_busy_process(monkeypatch):
    seen = []
    # under xdist this worker may already have children (a notebook's kernel): ignore them
    before = {child.pid for child in psutil.Process().children()}

    def probe():
        children = [c for c in psutil.Process().children() if c.pid not in before]
        seen.append((torch.get_num_threads(), any(c.is_running() for c in children)))
        time.sleep(0.01)

    monkeypatch.setattr(benchmarks, "_workloads", lambda repeats: {"probe": probe})
    (row,) = bench_threads(repeats=1, cores=2)
    # warm-up and timed call, for 1 and 2 threads, alone then loaded
    assert seen == [(1, False)] * 2 + [(2, False)] * 2 + [(1, True)] * 2 + [(2, True)] * 2
    assert set(row) == {
        "workload",
        "1_threads_alone_ms",
        "2_threads_alone_ms",
        "1_threads_loaded_ms",
        "2_threads_loaded_ms",
    }
    assert all(10.0 <= row[k] < 200.0 for k in row if k != "workload"), row
    assert {c.pid for c in psutil.Process().children()} <= before  # the busy process is gone


def test_bench_threads_workloads_run():
    workloads = benchmarks._workloads(repeats=1)
    assert set(workloads) == {"training step", "planning step", "sweep update"}
    for work in workloads.values():
        work()


def test_bench_exo_times_rendering_it_reports(monkeypatch, capsys, tmp_path):
    monkeypatch.setenv("PCLAST_OUTPUT_DIR", str(tmp_path))
    real_render = benchmarks.render_exo

    def slow_render(*args):
        time.sleep(0.002)
        return real_render(*args)

    monkeypatch.setattr(benchmarks, "render_exo", slow_render)
    rows = benchmarks.bench_exo(repeats=5)
    assert [r["workload"] for r in rows] == [
        "render 512 observations (images)",
        "render 512 observations (indices)",
        "ExoMazeEnv.step",
    ]
    assert rows[0]["ms"] >= 2.0 and rows[0]["ms"] > rows[1]["ms"]
    assert 0 < rows[2]["ms"] < 5.0
    assert main(["exo"]) == 0
    record = json.loads((tmp_path / "results" / "bench" / "exo.json").read_text())
    assert [r["workload"] for r in record["rows"]] == [r["workload"] for r in rows]


def test_bench_arm_times_the_walk_it_reports(monkeypatch, capsys, tmp_path):
    monkeypatch.setenv("PCLAST_OUTPUT_DIR", str(tmp_path))
    real_collect = benchmarks.collect_arm

    def slow_collect(*args, **kwargs):
        time.sleep(0.05)
        return real_collect(*args, **kwargs)

    monkeypatch.setattr(benchmarks, "collect_arm", slow_collect)
    rows = benchmarks.bench_arm(num_transitions=500, steps=200)
    assert [r["workload"] for r in rows] == [
        "arm walk of 500 transitions (s)",
        "PlanarArm kinematic step (us/step)",
        "pymunk motors, 5 sub-steps (us/step)",
        "pymunk motors, 5 sub-steps (max error)",
        "pymunk motors, 20 sub-steps (us/step)",
        "pymunk motors, 20 sub-steps (max error)",
        "ArmReachEnv.step with rendering (steps/s)",
        "render_arm, batch of 2048 (us/image)",
        "PointMazeEnv.step, same run (steps/s)",
    ]
    assert rows[0]["value"] >= 0.05
    assert all(r["value"] > 0 for r in rows)
    # more sub-steps track the kinematic poses more closely, at a higher cost
    assert rows[5]["value"] < rows[3]["value"] and rows[4]["value"] > rows[2]["value"]
    assert main(["arm", "--transitions", "500", "--steps", "100"]) == 0
    assert "ArmReachEnv.step" in capsys.readouterr().out
    record = json.loads((tmp_path / "results" / "bench" / "arm.json").read_text())
    assert [r["workload"] for r in record["rows"]] == [r["workload"] for r in rows]
