"""The ablation sweep: its grid, what each run changes, its records, and every study end to end."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import torch

import pclast_lite as pl
from pclast_lite.__main__ import main as command_line
from pclast_lite.core import cache
from pclast_lite.core.cache import write_checkpoint
from pclast_lite.core.config.planning import AbstractionConfig, EvalConfig, PlannerConfig
from pclast_lite.core.config.representation import MapFitConfig, ModelConfig, ProbeConfig
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.config.studies import MAP_VARIANTS, AblationConfig
from pclast_lite.evaluation import metrics
from pclast_lite.experiments import ablations, runner, table1
from pclast_lite.experiments.ablations import AblationRun, ablation_runs, run_config, run_settings

pytestmark = pytest.mark.usefixtures("one_torch_thread")

QUICK, FULL = Settings.for_profile("quick"), Settings.for_profile("full")


def test_the_full_grid_is_the_papers_values_on_every_maze():
    runs = ablation_runs(FULL)
    assert len(runs) == ((6 + 6 + 2) * 3 + len(MAP_VARIANTS)) * 3
    assert len({r.run_id for r in runs}) == len(runs)
    seeds = {s: sorted({r.seed for r in runs if r.study == s}) for s in ablations.STUDY_ROWS}
    assert seeds == {"clusters": [0, 1, 2], "kmax": [0, 1, 2], "table2": [0, 1, 2], "maps": [0]}
    assert AblationConfig().seeds == (0, 1, 2)  # the paper's three, which the full profile runs
    assert AblationConfig().one_seed_studies == ("maps",)
    chosen = ablation_runs(FULL, studies=["maps", "kmax"], mazes=["rooms"], seeds=[2])
    assert {r.seed for r in chosen} == {2} and len(chosen) == len(MAP_VARIANTS) + 6
    values = {s: sorted({r.value for r in runs if r.study == s}) for s in ablations.STUDY_ROWS}
    assert values["clusters"] == sorted(["8", "16", "32", "64", "128", "256"])
    assert values["kmax"] == sorted(["1", "2", "5", "10", "20", "50"])
    assert values["table2"] == ["phi", "psi"]
    assert {r.maze for r in runs} == {"hallway", "rooms", "spiral"}
    assert AblationRun("kmax", "20", "spiral", 0).run_id == "kmax-20-spiral-s0"
    quick = ablation_runs(QUICK, studies=["maps"])
    assert [r.value for r in quick] == ["joint"]
    with pytest.raises(ValueError, match="select no run"):
        ablation_runs(QUICK, mazes=[])


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (("depth", "1", "hallway", 0), "study must be one of"),
        (("maps", "dm3", "hallway", 0), "not a value of study 'maps'"),
        (("kmax", "0", "hallway", 0), "not a value of study 'kmax'"),
        (("clusters", "1", "hallway", 0), "not a value of study 'clusters'"),
        (("table2", "both", "hallway", 0), "not a value of study 'table2'"),
        (("kmax", "5", "Hallway", 0), "maze must be one of"),
        (("kmax", "5", "hallway", -1), "seed must be"),
    ],
)
def test_runs_are_validated(args, match):
    with pytest.raises(ValueError, match=match):
        AblationRun(*args)


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"studies": ("depth",)}, "studies must be taken from"),
        ({"map_variants": ("dm3",)}, "map_variants must be taken from"),
        ({"cluster_counts": (1,)}, "cluster_counts must be ints >= 2"),
        ({"k_max_values": (0,)}, "k_max_values entry must be a positive int"),
        ({"contrastive_targets": ("both",)}, "contrastive_targets must be taken from"),
        ({"local_radius": 0.0}, "local_radius"),
        ({"seeds": ()}, "seeds must be a non-empty tuple"),
        ({"one_seed_studies": ("depth",)}, "one_seed_studies must be taken from"),
        ({"trained_planner": "mine"}, "trained_planner must be"),
    ],
)
def test_ablation_config_is_validated(changes, match):
    with pytest.raises(ValueError, match=match):
        AblationConfig(**changes)


def test_each_run_changes_only_what_its_study_is_about():
    base = FULL
    kmax = run_settings(AblationRun("kmax", "50", "hallway", 0), base)
    assert kmax.model == dataclasses.replace(base.model, k_max=50)
    # a trained model is scored with the paper's planner (joint networks) unless told otherwise
    assert kmax.planner == PlannerConfig.paper() and kmax.planner.networks == "joint"
    own = dataclasses.replace(
        base, ablation=dataclasses.replace(base.ablation, trained_planner="default")
    )
    assert run_settings(AblationRun("kmax", "50", "hallway", 0), own).planner == base.planner
    phi = run_settings(AblationRun("table2", "phi", "hallway", 0), base)
    assert phi.model.contrastive_on == "phi" and phi.abstraction == base.abstraction
    clusters = run_settings(AblationRun("clusters", "128", "hallway", 0), base)
    assert clusters.abstraction == dataclasses.replace(base.abstraction, clusters=(128,))
    assert clusters.model == base.model
    assert run_settings(AblationRun("maps", "dm8", "hallway", 0), base) == base
    assert ablations.map_fit_config("joint", base, 0) is None
    assert ablations.map_fit_config("dm8", base, 2) == dataclasses.replace(
        base.map_fit, d_m=8, seed=2
    )
    assert ablations.map_fit_config("quasimetric", base, 0).objective == "quasimetric"


def test_the_default_values_share_the_planning_model_and_the_grid_does_not_enter_a_config():
    def config(run, settings=FULL):
        return run_config(run, settings, "sha")

    base_model = {"model": FULL.model.to_dict(), "train": FULL.planning_train_for(0).to_dict()}
    for run in (AblationRun("kmax", "10", "rooms", 0), AblationRun("table2", "psi", "rooms", 0)):
        assert {k: config(run)[k] for k in ("model", "train")} == base_model
    assert config(AblationRun("kmax", "5", "rooms", 0))["model"]["k_max"] == 5
    assert config(AblationRun("table2", "phi", "rooms", 0))["model"]["contrastive_on"] == "phi"
    smaller_grid = dataclasses.replace(
        FULL, ablation=dataclasses.replace(FULL.ablation, cluster_counts=(8,), seeds=(0, 1))
    )
    run = AblationRun("clusters", "8", "rooms", 0)
    assert config(run, smaller_grid) == config(run)
    more_pairs = dataclasses.replace(
        FULL, ablation=dataclasses.replace(FULL.ablation, random_pairs=10)
    )
    assert config(run, more_pairs) != config(run)
    assert config(AblationRun("maps", "dm4", "rooms", 0))["map_fit"]["d_m"] == 4
    assert config(AblationRun("maps", "joint", "rooms", 0))["map_fit"] is None
    assert "refine" in config(run) and "refine" not in config(AblationRun("kmax", "5", "rooms", 0))


def test_local_pairs_are_within_the_geodesic_radius():
    maze = pl.get_maze("spiral")
    oracle = pl.GeodesicOracle(maze)
    a, b = metrics.local_pairs(maze, oracle, np.random.default_rng(0), 300, 0.3)
    assert a.shape == b.shape == (300, 2)
    assert maze.is_free(a).all() and maze.is_free(b).all()
    assert (oracle.distance(a, b) <= 0.3).all()


TINY = dataclasses.replace(
    QUICK,
    model=ModelConfig(
        latent_dim=16, inverse_hidden=16, map_hidden=16, map_dim=4, forward_hidden=16
    ),
    planning_data=pl.DataConfig(4000),
    planning_train=pl.TrainConfig(steps=30, batch_size=64),
    refine=pl.RefineConfig(forward_steps=30, inverse_steps=30, forward_hidden=16),
    map_fit=MapFitConfig(steps=20, batch_size=64, log_every=10),
    probe=ProbeConfig(steps=20),
    eval=EvalConfig(pairs=3, training_seeds=(0,), mazes=("hallway",)),
    abstraction=AbstractionConfig(clusters=(8, 6, 4, 2)),
    planner=PlannerConfig(samples=10, elites=2),
    ablation=AblationConfig(
        mazes=("hallway",),
        seeds=(0,),
        cluster_counts=(4, 8),
        map_variants=("joint", "dm2-hard", "quasimetric"),
        k_max_values=(1, 10),
        random_pairs=50,
        local_pairs=50,
        wall_pairs=20,
        fragmentation_states=2000,
        fragmentation_clusters=4,
    ),
)

TIMINGS = ("search_ms", "fit_seconds")


def test_every_study_runs_end_to_end_and_resumes(tmp_cache, tmp_path, monkeypatch):
    runs = ablation_runs(TINY)
    assert len(runs) == 2 + 3 + 2 + 2
    records = runner.run_sweep(runs, TINY, tmp_path / "records")
    assert [r["status"] for r in records] == ["ok"] * len(runs), [r["error"] for r in records]
    by_id = {r["run_id"]: r for r in records}
    for record in records:
        assert 0.0 <= record["metrics"]["success_rate"] <= 100.0
        assert set(ablations.PLANNER_KEYS) <= set(record["metrics"])
    for run_id in ("maps-joint-hallway-s0", "kmax-1-hallway-s0", "table2-phi-hallway-s0"):
        measured = by_id[run_id]["metrics"]
        assert {"spearman_random", "spearman_local", "spearman_wall", "fragmentation"} <= set(
            measured
        )
        assert -1.0 <= measured["spearman_random"] <= 1.0
    assert "probe_rmse_px" in by_id["kmax-1-hallway-s0"]["metrics"]
    assert "probe_rmse_px" not in by_id["maps-joint-hallway-s0"]["metrics"]
    assert "spearman_random" not in by_id["clusters-4-hallway-s0"]["metrics"]
    assert by_id["maps-quasimetric-hallway-s0"]["metrics"]["fit_seconds"] > 0
    # the default values reuse the planning model: one model per distinct (K_max, target)
    models = [p for p in (tmp_cache / "models").glob("hallway-*.pt")]
    assert len(models) == 3  # K_max 10 (shared by table2 psi), K_max 1, table2 phi
    # resumable: nothing reruns, and loading validates the records as the grid's
    called = []
    monkeypatch.setattr(ablations, "execute", lambda *a: called.append(a) or {})
    again = runner.run_sweep(runs, TINY, tmp_path / "records")
    assert called == [] and again == records
    path = tmp_path / "records" / "kmax-1-hallway-s0.json"
    assert runner.load_record(path, AblationRun) == by_id["kmax-1-hallway-s0"]
    with pytest.raises(ValueError, match="malformed"):
        runner.load_record(path, table1.Run)  # not a Table 1 run


def test_a_run_is_repeatable(tmp_cache, tmp_path):
    run = AblationRun("maps", "dm2-hard", "hallway", 0)
    first = runner.run_one(run, TINY, tmp_path / "a")
    second = runner.run_one(run, TINY, tmp_path / "b")
    assert first["status"] == second["status"] == "ok", first["error"]
    same = {k: v for k, v in first["metrics"].items() if k not in TIMINGS}
    again = {k: v for k, v in second["metrics"].items() if k not in TIMINGS}
    same["fit_last"].pop("seconds")
    again["fit_last"].pop("seconds")
    assert same == again and first["config"] == second["config"]
    # Each record names the checkpoints it used: trained by the first run, cached for the second.
    assert {c["file"].split("/")[0] for c in first["checkpoints"]} == {"models", "refined", "maps"}
    assert {c["source"] for c in first["checkpoints"]} == {"built"}
    assert {c["source"] for c in second["checkpoints"]} == {"cache"}
    digests = [(c["file"], c["weights_sha256"]) for c in first["checkpoints"]]
    assert digests == [(c["file"], c["weights_sha256"]) for c in second["checkpoints"]]


def test_a_record_is_stale_once_its_model_is_trained_again(tmp_cache, tmp_path):
    # The configuration names what was trained, not the weights it came out with: a model
    # replaced in the cache (trained again on another host or by changed code) must rerun.
    run = AblationRun("maps", "dm2-hard", "hallway", 0)
    record = runner.run_one(run, TINY, tmp_path)
    assert record["status"] == "ok", record["error"]
    sha = run.walk(TINY).sha256
    assert runner.is_finished(run, TINY, tmp_path, sha)
    model_file = next(c["file"] for c in record["checkpoints"] if c["file"].startswith("models/"))
    path = tmp_cache / model_file
    payload = torch.load(path, weights_only=True)
    meta, state = json.loads(payload["meta"]), payload["state_dict"]
    meta.pop("weights_sha256"), meta.pop("record_sha256")
    name = next(iter(state))
    write_checkpoint(path, meta, {**state, name: state[name] + 1e-3})
    assert cache.stale_checkpoints(record["checkpoints"]) == [model_file]
    assert not runner.is_finished(run, TINY, tmp_path, sha)
    write_checkpoint(path, meta, state)  # the same weights again: current once more
    assert runner.is_finished(run, TINY, tmp_path, sha)
    path.unlink()  # a model this cache never had (another machine's): nothing to compare
    assert runner.is_finished(run, TINY, tmp_path, sha)


def test_cli_status(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PCLAST_OUTPUT_DIR", str(tmp_path))
    assert command_line(["ablations", "status", "--profile", "quick", "--studies", "clusters"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"records in {ablations.results_folder(QUICK)}"
    assert [line.split()[:2] for line in lines[2:3]] == [["clusters", "8"]]
    assert lines[-1].split() == ["total", "0", "0", "0", "1"]
    with pytest.raises(SystemExit):
        command_line(["ablations", "run", "--jobs", "0"])


def test_committed_ablation_records_are_current():
    # Notebook 09 runs the full grid before it reads it: a record that no longer counts as
    # finished (a change to what a run's configuration holds) would retrain its model there.
    folder = Path(__file__).resolve().parents[1] / "results" / "ablations"
    runs = ablation_runs(FULL)
    checksums = runner.walk_checksums(runs, FULL)
    stale = [
        r.run_id for r in runs if not runner.is_finished(r, FULL, folder, checksums[r.walk_key])
    ]
    assert not stale, stale
