import argparse
import dataclasses
import json

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.torch_layers import NatureCNN
from stable_baselines3.common.vec_env import DummyVecEnv

import pclast_lite as pl
from pclast_lite.baselines.agent import PolicyAgent
from pclast_lite.baselines.conv_ppo import (
    ArmImagePairEnv,
    MazeImagePairEnv,
    image_observer,
)
from pclast_lite.baselines.features import position_index
from pclast_lite.baselines.ppo import ppo_policy
from pclast_lite.envs.maze import MAX_ACTION
from pclast_lite.envs.point_maze import PointMazeEnv
from pclast_lite.evaluation import harness
from pclast_lite.experiments import conv_ppo, runner
from pclast_lite.experiments.conv_ppo import ConvPPORun

QUICK, FULL = pl.Settings.for_profile("quick"), pl.Settings.for_profile("full")


def test_the_maze_env_shows_the_current_and_the_goal_pixel():
    env = MazeImagePairEnv(pl.HALLWAY, "dense", 20)
    observation, _ = env.reset(seed=3)
    assert observation.shape == (2, 100, 100) and observation.dtype == np.uint8
    assert env.observation_space.contains(observation)
    maze_env = env.pair_env.maze_env
    flat = observation.reshape(2, -1)
    assert (flat.max(axis=1) == 255).all() and ((flat > 0).sum(axis=1) == 1).all()
    assert flat.argmax(axis=1).tolist() == [
        position_index(maze_env.position),
        position_index(maze_env.goal),
    ]
    moved, *_ = env.step(np.array([1.0, 0.0], np.float32))
    assert (moved[1] == observation[1]).all()  # the goal stays
    assert position_index(maze_env.position) == moved[0].reshape(-1).argmax()


def test_the_arm_env_stacks_the_current_and_the_goal_image():
    env = ArmImagePairEnv("sparse", 10)
    observation, info = env.reset(seed=1)
    assert observation.shape == (6, 84, 84) and observation.dtype == np.uint8
    assert env.observation_space.contains(observation)
    assert (observation[3:] == info["goal_image"]).all()
    moved, *_ = env.step(np.array([1.0, -1.0], np.float32))
    assert (moved[3:] == observation[3:]).all() and not (moved[:3] == observation[:3]).all()


@pytest.mark.parametrize(
    "env", [MazeImagePairEnv(pl.HALLWAY, "dense", 5), ArmImagePairEnv("dense", 5)]
)
def test_the_cnn_extractor_reads_both_image_sizes(env):
    extractor = NatureCNN(env.observation_space, features_dim=512)
    batch = torch.as_tensor(np.stack([env.reset(seed=s)[0] for s in range(4)]), dtype=torch.float32)
    features = extractor(batch / 255)
    assert features.shape == (4, 512) and torch.isfinite(features).all()


def _untrained_model(env):
    kwargs = {"features_extractor_class": NatureCNN, "net_arch": []}
    vec = DummyVecEnv([lambda: env])
    return PPO(
        "MlpPolicy", vec, n_steps=8, batch_size=8, seed=0, device="cpu", policy_kwargs=kwargs
    )


@pytest.mark.parametrize("arm", [False, True])
def test_the_harness_feeds_the_policy_what_training_showed_it(arm):
    # The same start and goal through the training env, then through the harness's images and
    # image_observer: the CNN must get the same input and so act alike.
    train_env = ArmImagePairEnv("dense", 5) if arm else MazeImagePairEnv(pl.HALLWAY, "dense", 5)
    start, goal = np.array([0.1, 0.1]), np.array([0.9, 0.9])  # positions on the maze
    if arm:  # valid joint poses, as the arm env draws them
        train_env.reset(seed=3)
        start, goal = train_env.arm_env._pose.copy(), train_env.arm_env._goal_pose.copy()
    model = _untrained_model(train_env)
    seen, _ = train_env.reset(options={"start": start, "goal": goal})
    expected, _ = model.predict(seen, deterministic=True)
    if arm:
        harness_env = harness.arm_env(train_env.arm_env.arm, 5)
    else:
        harness_env = PointMazeEnv(pl.HALLWAY, max_episode_steps=5)
    observation, info = harness_env.reset(options={"start": start, "goal": goal})
    agent = PolicyAgent(ppo_policy(model), image_observer(arm))
    agent.reset(info["goal_image"])
    action = agent.act(observation["observation"])
    assert np.allclose(action, np.clip(expected, -1, 1) * MAX_ACTION, atol=1e-6)


def test_the_observer_refuses_images_it_would_garble():
    with pytest.raises(ValueError, match="uint8"):
        image_observer(arm=True)(np.zeros((1, 3, 84, 84), np.float32))
    with pytest.raises(ValueError, match="0/1"):
        image_observer(arm=False)(np.full((1, 1, 100, 100), 2))


def test_the_observer_gives_the_policy_what_its_environment_showed():
    maze_image = np.zeros((1, 1, 100, 100))
    maze_image[0, 0, 5, 7] = 1
    seen = image_observer(arm=False)(maze_image)
    assert seen.dtype == np.uint8 and seen.max() == 255 and seen[0, 0, 5, 7] == 255
    arm_image = np.random.default_rng(0).integers(0, 256, (1, 3, 84, 84), dtype=np.uint8)
    assert (image_observer(arm=True)(arm_image) == arm_image).all()


def test_runs_validate_and_name_their_budget():
    assert ConvPPORun("arm", "dense").run_id == "ppo-cnn-dense-arm-100k-s0"
    assert ConvPPORun("hallway", "sparse", 2, 2048).run_id == "ppo-cnn-sparse-hallway-2048-s2"
    with pytest.raises(ValueError, match="reward"):
        ConvPPORun("arm", "none")
    with pytest.raises(ValueError, match="steps"):
        ConvPPORun("arm", "dense", 0, 0)
    with pytest.raises(ValueError, match="maze must be one of"):
        ConvPPORun("Hallway", "dense")
    assert len(conv_ppo.conv_ppo_runs()) == len(conv_ppo.ENVIRONMENTS) * len(conv_ppo.REWARDS)
    with pytest.raises(ValueError, match="no run"):
        conv_ppo.conv_ppo_runs(rewards=[])


def test_the_record_config_is_table1s_twin_with_the_encoder_and_budget():
    run = ConvPPORun("hallway", "dense", 0, 4096)
    config = run.record_config(FULL, "sha")
    twin = run.table1_twin().record_config(FULL, "sha")
    assert {k: v for k, v in config.items() if k not in ("encoder", "steps")} == twin
    assert config["encoder"] == "NatureCNN" and config["steps"] == 4096


def test_a_tiny_run_trains_scores_and_records_its_curve(tmp_path):
    ppo = dataclasses.replace(QUICK.ppo, n_envs=2, n_steps=32, batch_size=64, epochs=1)
    settings = dataclasses.replace(QUICK, ppo=ppo, eval=dataclasses.replace(QUICK.eval, pairs=3))
    run = ConvPPORun("hallway", "sparse", 0, 128)
    record = runner.run_one(run, settings, tmp_path)
    assert record["status"] == "ok", record["error"]
    metrics, curve = record["metrics"], record["curve"]
    assert metrics["env_steps"] == 128 and {"success_rate", "spl", "near_rate"} <= set(metrics)
    assert curve["steps"] == [64, 128] and len(curve["success_rate"]) == 2
    assert record["config"]["encoder"] == "NatureCNN" and record["config"]["steps"] == 128


def test_the_command_line_offers_exactly_the_grids_names():
    from pclast_lite.experiments import cli

    parser = argparse.ArgumentParser()
    cli._conv_ppo_filters(parser)
    choices = {a.dest: tuple(a.choices) for a in parser._actions if a.choices}
    assert choices["rewards"] == conv_ppo.REWARDS
    assert set(conv_ppo.ENVIRONMENTS) <= set(choices["environments"])
    assert parser.get_default("steps") == conv_ppo.STEPS


def test_the_committed_records_are_current_runner_records():
    for run in [*conv_ppo.conv_ppo_runs(), *conv_ppo.LONGER]:
        record = runner.read_record(run, FULL)
        assert record["status"] == "ok" and record["run"] == dataclasses.asdict(run)
        expected = run.record_config(FULL, record["config"]["dataset_sha256"])
        assert record["config"] == json.loads(json.dumps(expected))
        assert record["metrics"]["env_steps"] >= run.steps
