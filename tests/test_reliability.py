"""Regression tests for bad input, stale caches and file handling (one test per known defect)."""

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch

import pclast_lite as pl
from pclast_lite.core import io
from pclast_lite.data import maze as data
from pclast_lite.experiments import runner, table1
from pclast_lite.representation.training import TrainResult, load_model, save_model

# -- 1. a cached dataset must be the one requested ----------------------------------------------


def test_cached_dataset_of_another_size_or_seed_is_refused(tmp_cache):
    wrong = pl.collect("hallway", 500, 1)
    pl.save(wrong, data.dataset_path(pl.HALLWAY, 100_000, 0))
    with pytest.raises(ValueError, match=r"500 transitions.*seed 1"):
        pl.get_dataset("hallway", pl.DataConfig(100_000))


def _rewrite_meta(path, edit):
    with np.load(path) as archive:
        arrays = {k: archive[k] for k in archive.files}
    meta = json.loads(str(arrays["meta"]))
    edit(meta)
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez_compressed(path, **arrays)


def test_edited_dataset_meta_is_refused(tmp_path):
    path = pl.save(pl.collect("hallway", 200, 0), tmp_path / "walk.npz")

    def set_seed(meta):
        meta["seed"] = 7

    _rewrite_meta(path, set_seed)
    with pytest.raises(ValueError, match="checksum"):
        pl.load(path)


# -- 2. a sweep record must belong to its run --------------------------------------------------


def _fake_record(run, folder, profile="quick"):
    record = runner._new_record(run, profile)
    record.update(status="ok", seconds=1.0, config={"any": 1})
    record["metrics"] = {"success_rate": 50.0}
    return runner._write_record(record, folder)


def test_copied_record_does_not_finish_another_seed(tmp_path, monkeypatch):
    monkeypatch.setattr(table1, "run_config", lambda run, settings, sha: {"any": 1})
    quick, full = pl.Settings.for_profile("quick"), pl.Settings.for_profile("full")
    s0 = table1.Run("ppo", "image", "dense", "hallway", 0)
    s1 = table1.Run("ppo", "image", "dense", "hallway", 1)
    _fake_record(s0, tmp_path)
    assert runner.is_finished(s0, quick, tmp_path, "sha")
    shutil.copy(tmp_path / f"{s0.run_id}.json", tmp_path / f"{s1.run_id}.json")
    assert not runner.is_finished(s1, quick, tmp_path, "sha")
    # a record of another profile does not count either
    assert not runner.is_finished(s0, full, tmp_path, "sha")


def test_record_with_malformed_metrics_is_refused(tmp_path):
    run = table1.Run("ppo", "image", "dense", "hallway", 0)
    record = _fake_record(run, tmp_path)
    record["metrics"] = "fifty"
    record["sha256"] = runner._checksum(record)
    (tmp_path / f"{run.run_id}.json").write_text(json.dumps(record))
    with pytest.raises(ValueError, match="metrics"):
        runner.load_record(tmp_path / f"{run.run_id}.json", table1.Run)


def test_undecodable_record_names_its_path(tmp_path):
    path = tmp_path / "ppo-image-dense-hallway-s0.json"
    path.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ValueError, match=r"ppo-image-dense-hallway-s0\.json"):
        runner.load_record(path, table1.Run)


# -- 3 and 11. Maze.step validates its input ---------------------------------------------------


@pytest.mark.parametrize(
    ("position", "action", "match"),
    [
        ((0.1, 0.5), (float("nan"), 0.0), "finite"),
        ((0.1, 0.5), (0.1,), "shape"),
        ((0.1, 0.5), (0.3, 0.0), r"\[-0.2, 0.2\]"),
        ((0.1, 0.5), (1 + 1j, 0.0), "real"),
        ((0.1, 0.5), (True, False), "real"),
        ((1.5, 0.5), (0.1, 0.0), "free position"),
        ((0.25, 0.5), (0.1, 0.0), "free position"),
        ((float("inf"), 0.5), (0.1, 0.0), "finite"),
        ((0.1,), (0.1, 0.0), "shape"),
    ],
)
def test_maze_step_rejects_bad_input(position, action, match):
    with pytest.raises(ValueError, match=match):
        pl.HALLWAY.step(position, action)


def test_env_step_rejects_complex_and_boolean_actions():
    env = pl.PointMazeEnv("hallway")
    env.reset(seed=0)
    for action in ((1 + 1j, 0.0), np.array([True, False])):
        with pytest.raises(ValueError, match="real"):
            env.step(action)


@pytest.mark.parametrize(
    ("walls", "match"),
    [
        ([("0.5", "0", "0.5", "1")], "numbers"),
        (np.zeros((0, 3)), "shape"),
        ([(0.5, 0.0, 0.5, 1.0 + 1j)], "numbers"),
    ],
)
def test_maze_rejects_malformed_walls(walls, match):
    with pytest.raises(ValueError, match=match):
        pl.Maze(walls=walls)


# -- 4. a maze without free space --------------------------------------------------------------


def test_maze_without_free_space_is_an_error():
    walls = [(x / 100, 0.0, x / 100, 1.0) for x in range(1, 100)]
    with pytest.raises(ValueError, match="free space"):
        pl.Maze(walls=walls, name="solid")


# -- 5. maze names are file-name safe ----------------------------------------------------------


@pytest.mark.parametrize("name", ["../escaped", "sub/dir", "", ".hidden", "a b", "x" * 65])
def test_maze_name_must_be_file_name_safe(name):
    with pytest.raises(ValueError, match="name"):
        pl.Maze(walls=[], name=name)


# -- 6 and 7. settings and argument types ------------------------------------------------------


@pytest.mark.parametrize(
    "make",
    [
        lambda: pl.ModelConfig(mse_weight=float("nan")),
        lambda: pl.ModelConfig(mse_weight=-1.0),
        lambda: pl.ModelConfig(ce_weight="x"),
        lambda: pl.ModelConfig(ce_weight=float("inf")),
        lambda: pl.TrainConfig(steps=10, lr=float("inf")),
        lambda: pl.TrainConfig(steps=10, lr=float("nan")),
        lambda: pl.ProbeConfig(steps=10, lr=float("inf")),
        lambda: pl.PlannerConfig(init_std=float("nan")),
    ],
)
def test_nonsense_float_settings_are_refused(make):
    with pytest.raises(ValueError):
        make()


def test_wrong_config_types_fail_before_any_file_is_written(tmp_cache):
    for kwargs in (
        {"model_config": "x"},
        {"train_config": pl.ModelConfig()},
        {"data_config": 5},
    ):
        with pytest.raises(TypeError, match="Config"):
            pl.get_model("hallway", **kwargs)
    assert not tmp_cache.exists() or not any(tmp_cache.rglob("*.npz"))


def test_training_that_diverges_is_not_saved(tmp_cache, monkeypatch):
    from pclast_lite.representation import training

    def poisoned(model, dataset, batch):
        loss, log = original(model, dataset, batch)
        return loss * float("nan"), log

    original = training.training_step
    monkeypatch.setattr(training, "training_step", poisoned)
    with pytest.raises(FloatingPointError, match="not finite"):
        pl.get_model(
            "hallway",
            pl.ModelConfig(latent_dim=8, inverse_hidden=8, map_hidden=8, forward_hidden=8),
            pl.TrainConfig(steps=3, batch_size=16),
            pl.DataConfig(2000),
        )
    assert not any((tmp_cache / "models").glob("*.pt")) if (tmp_cache / "models").exists() else True


# -- 8. checkpoints are checked as a whole -----------------------------------------------------


def _tiny_checkpoint(path, tiny_model):
    result = TrainResult(model=tiny_model, log=[{"step": 1, "loss": 1.0}], seconds=1.0)
    return save_model(result, path, {"maze": "x"})


def _edit_checkpoint(path, edit):
    payload = torch.load(path, weights_only=True)
    meta = json.loads(payload["meta"])
    edit(meta)
    payload["meta"] = json.dumps(meta)
    torch.save(payload, path)


def test_edited_loss_log_is_refused(tmp_path, tiny_model):
    path = _tiny_checkpoint(tmp_path / "m.pt", tiny_model)
    load_model(path)

    def edit(meta):
        meta["log"][0]["loss"] = 0.0

    _edit_checkpoint(path, edit)
    with pytest.raises(ValueError, match="checksum"):
        load_model(path)


@pytest.mark.parametrize(
    "payload",
    [
        {"meta": "[]", "state_dict": {}},
        {"meta": "{}", "state_dict": {}},
        {"meta": "not json", "state_dict": {}},
        {"state_dict": {}},
        [1, 2, 3],
    ],
)
def test_malformed_checkpoint_is_a_value_error(tmp_path, payload):
    path = tmp_path / "bad.pt"
    torch.save(payload, path)
    with pytest.raises(ValueError):
        load_model(path)


# -- 9 and 10. atomic writes: no orphans, the umask honoured ------------------------------------


_KILLED_WRITER = textwrap.dedent(
    """
    import os, signal, sys
    from pclast_lite.core import io
    def write(handle):
        handle.write(b"x" * 1000)
        handle.flush()
        os.kill(os.getpid(), signal.SIGKILL)

    io.atomic_write(sys.argv[1], write)
    """
)


def test_temporary_file_of_a_killed_writer_is_cleaned_up(tmp_path):
    target = tmp_path / "result.json"
    done = subprocess.run([sys.executable, "-c", _KILLED_WRITER, str(target)], check=False)
    assert done.returncode == -signal.SIGKILL
    orphans = [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    assert len(orphans) == 1
    io.write_json(target, {"ok": True})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.json"]


def test_written_files_honour_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        path = io.write_json(tmp_path / "shared.json", {"a": 1})
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == 0o644
