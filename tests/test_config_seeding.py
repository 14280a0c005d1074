import dataclasses
import random

import numpy as np
import pytest
import torch

from pclast_lite import PointMazeEnv
from pclast_lite.core.config.representation import DataConfig
from pclast_lite.core.config.settings import PROFILES, Settings, current_profile
from pclast_lite.core.progress import progress, quiet
from pclast_lite.core.seeding import seed_everything


def test_profile_set_by_conftest():
    assert current_profile() == "quick"


@pytest.mark.parametrize(
    ("value", "expected"), [("quick", "quick"), ("full", "full"), (" QUICK ", "quick")]
)
def test_current_profile_reads_env(monkeypatch, value, expected):
    monkeypatch.setenv("PCLAST_PROFILE", value)
    assert current_profile() == expected


def test_current_profile_default_full(monkeypatch):
    monkeypatch.delenv("PCLAST_PROFILE")
    assert current_profile() == "full"
    assert Settings.for_profile().data.num_transitions == 500_000


@pytest.mark.parametrize("value", ["fast", "quickly", "0"])
def test_current_profile_invalid(monkeypatch, value):
    monkeypatch.setenv("PCLAST_PROFILE", value)
    with pytest.raises(ValueError) as error:
        current_profile()
    assert all(name in str(error.value) for name in PROFILES)
    assert value in str(error.value)


def test_settings_for_profile(monkeypatch):
    assert PROFILES == ("full", "quick")
    full, quick = Settings.for_profile("full"), Settings.for_profile("quick")
    # The models are the paper's in both profiles: quick loads the shipped ones.
    assert full.data.num_transitions == 500_000 and (quick.data, quick.train) == (
        full.data,
        full.train,
    )
    assert Settings.for_profile().profile == "quick"  # conftest
    monkeypatch.setenv("PCLAST_PROFILE", "full")
    assert Settings.for_profile() == full
    assert quick.data.seed == 0
    with pytest.raises(ValueError, match="full"):
        Settings.for_profile("medium")


def test_a_profile_changes_sizes_only():
    full, quick = Settings.for_profile("full"), Settings.for_profile("quick")
    # The model and every setting not in the profile table are the same in both profiles.
    assert full.model == quick.model and full.planner == quick.planner
    assert full.abstraction == quick.abstraction
    assert (full.planning_data, full.planning_train) == (quick.planning_data, quick.planning_train)
    assert (full.data, full.train) == (quick.data, quick.train)
    differ = {}
    for item in dataclasses.fields(Settings):
        if item.name != "profile":
            a, b = getattr(full, item.name).to_dict(), getattr(quick, item.name).to_dict()
            differ.update({(item.name, k): a[k] for k in a if a[k] != b[k]})
    # Sizes, counts and selections (of mazes, seeds, rows) differ; no switch of behaviour does.
    assert differ and all(
        isinstance(v, int | float | tuple | list) and not isinstance(v, bool)
        for v in differ.values()
    ), differ
    assert ("planner", "solver") not in differ and ("model", "encoder") not in differ
    assert full.output_subfolder == "" and quick.output_subfolder == "quick"
    assert full.planning_train_for(2).seed == 2 and full.planning_train.seed == 0


@pytest.mark.parametrize(
    "kwargs",
    [
        {"num_transitions": 0},
        {"num_transitions": -3},
        {"num_transitions": 10.0},
        {"num_transitions": "10"},
        {"num_transitions": 10, "seed": -1},
        {"num_transitions": 10, "seed": 1.5},
        {"num_transitions": 10, "seed": None},
    ],
)
def test_data_config_invalid(kwargs):
    with pytest.raises(ValueError):
        DataConfig(**kwargs)


def test_data_config_frozen_and_dict():
    config = DataConfig(num_transitions=10, seed=2)
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.num_transitions = 20
    assert config.to_dict() == {"num_transitions": 10, "seed": 2}
    assert config == DataConfig(10, 2)


def test_a_field_added_later_is_recorded_only_away_from_its_default():
    # ModelConfig.contrastive_on came after the committed records and caches: at its default
    # (the behaviour they were made with) to_dict leaves it out, so their keys stay valid
    from pclast_lite.core.config.representation import ModelConfig

    default, ablation = ModelConfig(), ModelConfig(contrastive_on="phi")
    assert "contrastive_on" not in default.to_dict()
    assert ablation.to_dict()["contrastive_on"] == "phi"
    assert ModelConfig(**default.to_dict()) == default
    assert ModelConfig(**ablation.to_dict()) == ablation
    assert default.to_dict() != ablation.to_dict()


def _draws(seed, env=None):
    generator = seed_everything(seed, env)
    out = {
        "random": random.random(),
        "numpy": np.random.rand(),
        "torch": torch.rand(3).tolist(),
        "generator": generator.random(4).tolist(),
    }
    if env is not None:
        obs, _ = env.reset()
        out["obs"] = (obs["achieved_goal"].tolist(), obs["desired_goal"].tolist())
        out["action"] = env.action_space.sample().tolist()
    return out


def test_seed_everything_repeatable():
    first = _draws(5, PointMazeEnv("spiral"))
    second = _draws(5, PointMazeEnv("spiral"))
    assert first == second
    other = _draws(6, PointMazeEnv("spiral"))
    for key in first:
        assert first[key] != other[key], key


def test_seed_everything_without_env_and_numpy_int():
    assert _draws(np.int64(3)) == _draws(3)
    assert _draws(2**40)["numpy"] == _draws(2**40)["numpy"]


@pytest.mark.parametrize("seed", [-1, 1.5, "3", True, None])
def test_seed_everything_rejects_bad_seed(seed):
    with pytest.raises(ValueError):
        seed_everything(seed)


@pytest.mark.parametrize(
    ("value", "expected"), [("1", True), ("yes", True), ("0", False), ("", False)]
)
def test_quiet(monkeypatch, value, expected):
    monkeypatch.setenv("PCLAST_QUIET", value)
    assert quiet() is expected


def test_quiet_unset_and_progress(monkeypatch, capsys):
    monkeypatch.delenv("PCLAST_QUIET")
    assert quiet() is False
    monkeypatch.setenv("PCLAST_QUIET", "1")
    assert list(progress(range(5), total=5, desc="x")) == [0, 1, 2, 3, 4]
    captured = capsys.readouterr()
    assert captured.err == ""
    assert captured.out == ""


def _thread_count_and_square(x):
    import torch

    return torch.get_num_threads(), x * x


def _pid_and_threads(x):
    import os

    import torch

    return os.getpid(), torch.get_num_threads(), x


def test_run_parallel_in_order_and_single_threaded(monkeypatch):
    from pclast_lite.core.device import run_parallel

    monkeypatch.delenv("PCLAST_JOBS", raising=False)  # the test command sets it (conftest)

    assert [r[1] for r in run_parallel(_thread_count_and_square, [(1,), (2,), (3,)], 1)] == [
        1,
        4,
        9,
    ]
    results = run_parallel(_thread_count_and_square, [(i,) for i in range(4)], 2)
    assert [r[1] for r in results] == [0, 1, 4, 9]
    assert all(threads == 1 for threads, _ in results)


def test_pclast_jobs_caps_the_workers(monkeypatch):
    import os

    import torch

    from pclast_lite.core import device

    monkeypatch.setenv("PCLAST_JOBS", "1")
    with device.torch_threads(2):
        results = device.run_parallel(_pid_and_threads, [(i,) for i in range(3)], 2)
        assert torch.get_num_threads() == 2
    # Capped at one: in this process, one thread each (as a worker runs them), in order.
    assert results == [(os.getpid(), 1, i) for i in range(3)]
    monkeypatch.setenv("PCLAST_JOBS", "2")
    assert device.job_limit() == 2
    monkeypatch.delenv("PCLAST_JOBS")
    assert device.job_limit() is None
    for bad in ("0", "two", "-1", "1.5"):
        monkeypatch.setenv("PCLAST_JOBS", bad)
        with pytest.raises(ValueError, match="PCLAST_JOBS must be a positive integer"):
            device.run_parallel(_pid_and_threads, [(0,), (1,)], 2)
