"""The Table 1 sweep on a real Ray cluster: a head and a worker node started as `ray start` does.

Two small quick-profile runs go through Ray's joblib backend into one shared results folder; their
records must equal those of the default backend, and a second sweep must skip them. Ray is
installed from ``requirements-ray.txt`` (``make setup`` and CI do it); CI sets
``PCLAST_REQUIRE_RAY=1`` so that this test can never be skipped there.
"""

import dataclasses
import os
import shutil
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import joblib
import pytest

from pclast_lite.core.config.settings import Settings
from pclast_lite.experiments import runner, table1

if os.environ.get("PCLAST_REQUIRE_RAY") == "1":
    import ray
    from ray.util.joblib import register_ray
else:
    ray = pytest.importorskip("ray")
    from ray.util.joblib import register_ray

QUICK = Settings.for_profile("quick")
# The test is about the backend, not the learners: the smallest budgets that still train, score
# and record every stage of both runs (the quick profile's took two minutes beside a busy worker).
TINY = dataclasses.replace(
    QUICK,
    eval=dataclasses.replace(QUICK.eval, pairs=10),
    ppo=dataclasses.replace(QUICK.ppo, image_steps=2048, epochs=2),
    cql=dataclasses.replace(QUICK.cql, gradient_steps=20),
)
RUNS = [
    table1.Run("cql", "image", "sparse", "hallway", 0),
    table1.Run("ppo", "image", "sparse", "hallway", 0),
]
# What may differ between two records of the same run: when it ran and how long things took.
VOLATILE = {"seconds", "sha256", "versions"}


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


# The `ray` command of this interpreter's environment, whatever PATH says.
RAY_CLI = str(Path(sys.executable).with_name("ray"))


def _ray(*args: str, env: dict[str, str]) -> None:
    assert Path(RAY_CLI).is_file(), f"{RAY_CLI} is missing: pip install -r requirements-ray.txt"
    subprocess.run([RAY_CLI, *args], env=env, check=True, capture_output=True, timeout=180)


@pytest.fixture
def cluster(tmp_cache):
    """A head node and one worker node on this machine, one CPU each, stopped afterwards."""
    # Ray's sockets live under its temp folder, whose path must stay short.
    temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")
    port = _free_port()
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "PCLAST_CACHE_DIR": str(tmp_cache)}
    common = ["--num-cpus=1", "--object-store-memory=100000000", "--disable-usage-stats"]
    try:
        _ray(
            "start",
            "--head",
            f"--port={port}",
            f"--temp-dir={temp}",
            "--include-dashboard=false",
            *common,
            env=env,
        )
        _ray("start", f"--address=127.0.0.1:{port}", *common, env=env)
        ray.init(address=f"127.0.0.1:{port}")
        yield ray.nodes()
    finally:
        ray.shutdown()
        subprocess.run(
            [RAY_CLI, "stop", "--force"],
            env=env,
            check=False,
            capture_output=True,
        )
        shutil.rmtree(temp, ignore_errors=True)


def _stable(record: dict) -> dict:
    stable = {k: v for k, v in record.items() if k not in VOLATILE}
    stable["metrics"] = {
        k: v for k, v in record["metrics"].items() if k != "seconds" and not k.endswith("_ms")
    }
    return stable


def test_sweep_on_a_ray_cluster_matches_the_default_backend(cluster, tmp_path, monkeypatch):
    # The test command caps a sweep's workers at one (conftest); here they must be Ray's two.
    monkeypatch.delenv("PCLAST_JOBS", raising=False)
    alive = [node for node in cluster if node["Alive"]]
    assert len(alive) == 2, "the head and the worker node must both be up"
    shared, local = tmp_path / "shared", tmp_path / "local"
    # The default backend first: it fills the cache that the cluster shares (the evaluation
    # pairs take about 10 s to compute), so that the two Ray workers do not both compute them.
    by_default = runner.run_sweep(RUNS, TINY, local, n_jobs=1)
    register_ray()
    with joblib.parallel_config(backend="ray"):
        on_ray = runner.run_sweep(RUNS, TINY, shared, n_jobs=2)
    assert [r["status"] for r in on_ray] == ["ok", "ok"], [r["error"] for r in on_ray]
    assert [_stable(r) for r in on_ray] == [_stable(r) for r in by_default]
    # The records were written by the cluster's worker processes, into the shared folder.
    assert sorted(p.name for p in Path(shared).glob("*.json")) == sorted(
        f"{run.run_id}.json" for run in RUNS
    )
    stamps = {p.name: p.stat().st_mtime_ns for p in Path(shared).glob("*.json")}
    with joblib.parallel_config(backend="ray"):
        again = runner.run_sweep(RUNS, TINY, shared, n_jobs=2)
    assert again == on_ray
    assert stamps == {p.name: p.stat().st_mtime_ns for p in Path(shared).glob("*.json")}
