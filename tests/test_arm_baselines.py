"""The Table 1 baselines on the planar arm: inputs, environments, learners and sweep runs."""

import math
from dataclasses import replace

import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

from pclast_lite.baselines.agent import PolicyAgent
from pclast_lite.baselines.arm import (
    ArmLatentGoalEnv,
    ArmPairEnv,
    GoalVectorExtractor,
    LinearPairExtractor,
)
from pclast_lite.baselines.arm_inputs import (
    POOLED_DIM,
    ArmInputs,
    ArmVAE,
    pooled_pixels,
    train_arm_vae,
)
from pclast_lite.baselines.cql import CQL
from pclast_lite.baselines.features import PairFeatures
from pclast_lite.core.config.settings import Settings
from pclast_lite.data.arm import collect_arm
from pclast_lite.envs.arm import PlanarArm
from pclast_lite.envs.arm_reach import ArmReachEnv
from pclast_lite.envs.arm_render import render_arm
from pclast_lite.experiments import runner, table1
from pclast_lite.experiments.ablations import AblationRun

ARM = PlanarArm()
QUICK, FULL = Settings.for_profile("quick"), Settings.for_profile("full")


@pytest.fixture(scope="module")
def walk():
    return collect_arm(ARM, 600, seed=0)


@pytest.fixture(scope="module")
def inputs(walk):
    return ArmInputs("image", pooled_pixels, walk, seed=0)


def test_pooled_pixels_are_block_means_of_the_image():
    images = np.random.default_rng(0).integers(0, 256, size=(2, 3, 84, 84), dtype=np.uint8)
    pooled = pooled_pixels(images)
    assert pooled.shape == (2, POOLED_DIM) and pooled.dtype == np.float32
    block = images[1, 2, 8:12, 20:24].astype(np.float64).mean() / 255.0
    # Channel 2, block row 2, block column 5 of the 21 × 21 grid.
    assert math.isclose(pooled[1, 2 * 441 + 2 * 21 + 5], block, rel_tol=1e-6)
    with pytest.raises(ValueError, match="arm images"):
        pooled_pixels(np.zeros((2, 1, 100, 100), np.uint8))


def test_inputs_are_standardised_on_the_walk(walk, inputs):
    rows = inputs.walk_rows(walk)
    assert rows.shape == (len(walk) + 1, POOLED_DIM) and rows.dtype == np.float32
    assert inputs.learned and inputs.dim == POOLED_DIM
    # The walk is shorter than the standardisation sample, so every state is in it.
    assert np.allclose(rows.mean(axis=0), 0.0, atol=1e-4)
    assert math.isclose(float(np.mean(np.sum(rows**2, axis=1))) / rows.shape[1], 1.0, rel_tol=1e-3)
    np.testing.assert_allclose(inputs(walk.observations([5]))[0], rows[5], atol=1e-6)
    assert inputs.mean_distance > 0
    acro = ArmInputs("acro", lambda images: pooled_pixels(images)[:, :4], walk, seed=0)
    assert not acro.learned and acro.dim == 4


def test_pair_env_observes_both_images_and_rewards_as_the_arm_env(inputs):
    env = ArmPairEnv(inputs, "dense", 30)
    check_env(env, skip_render_check=True)
    reference = ArmReachEnv("dense", 30)
    observation, _ = env.reset(seed=3)
    expected, reference_info = reference.reset(seed=3)
    goal = inputs(reference_info["goal_image"][None])[0]
    np.testing.assert_allclose(observation[POOLED_DIM:], goal, atol=1e-6)
    np.testing.assert_allclose(
        observation[:POOLED_DIM], inputs(expected["observation"][None])[0], atol=1e-6
    )
    for action in np.random.default_rng(0).uniform(-1, 1, size=(30, 2)):
        observation, reward, terminated, truncated, _ = env.step(action)
        expected, reward_ref, term_ref, trunc_ref, _ = reference.step(0.2 * action)
        assert (reward, terminated, truncated) == (reward_ref, term_ref, trunc_ref)
        np.testing.assert_allclose(
            observation[:POOLED_DIM], inputs(expected["observation"][None])[0], atol=1e-6
        )
        if terminated or truncated:
            break


def test_latent_goal_env_pays_the_input_distance_and_never_ends_early(inputs):
    env = ArmLatentGoalEnv(inputs, episode_steps=7)
    check_env(env, skip_render_check=True)
    observation, _ = env.reset(seed=1)
    here, goal = observation["achieved_goal"], observation["desired_goal"]
    expected = -np.linalg.norm(here - goal) / inputs.mean_distance
    assert math.isclose(float(env.compute_reward(here, goal, None)), expected, rel_tol=1e-6)
    assert env.compute_reward(goal, goal, None) == 0.0
    batch = env.compute_reward(np.stack([here, goal]), np.stack([goal, goal]), None)
    assert batch.shape == (2,) and batch[1] == 0.0
    ends = [env.step(np.zeros(2))[2:4] for _ in range(7)]
    assert ends == [(False, False)] * 6 + [(False, True)]
    with pytest.raises(ValueError, match="episode_steps"):
        ArmLatentGoalEnv(inputs, episode_steps=0)


def test_extractors_read_the_pair():
    from gymnasium import spaces

    box = spaces.Box(-np.inf, np.inf, shape=(6,), dtype=np.float32)
    linear = LinearPairExtractor(box, hidden=5)
    assert linear(torch.ones(2, 6)).shape == (2, 5)
    vector = spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float32)
    goal = GoalVectorExtractor(
        spaces.Dict({"observation": vector, "achieved_goal": vector, "desired_goal": vector})
    )
    out = goal(
        {
            "observation": torch.ones(1, 3),
            "achieved_goal": torch.zeros(1, 3),
            "desired_goal": torch.full((1, 3), 2.0),
        }
    )
    assert out.tolist() == [[1.0, 1.0, 1.0, 2.0, 2.0, 2.0]]


def test_pair_features_learned_on_rows_let_gradient_reach_the_layer():
    table = np.random.default_rng(0).normal(size=(10, 4)).astype(np.float32)
    features = PairFeatures(table, hidden=6, learned=True)
    assert features.out_dim == 6
    out = features(torch.tensor([1, 2]), torch.tensor([3, 4]))
    out.sum().backward()
    assert features.layer.weight.grad.abs().sum() > 0
    rows = features.rows(torch.as_tensor(table[[1, 2]]), torch.as_tensor(table[[3, 4]]))
    torch.testing.assert_close(rows, out)
    frozen = PairFeatures(table)
    assert frozen.out_dim == 8 and not list(frozen.parameters())
    with pytest.raises(ValueError, match="hidden"):
        PairFeatures(table, learned=True)
    with pytest.raises(ValueError, match="pixel indices"):
        PairFeatures(None, hidden=3).rows(torch.zeros(1, 2), torch.zeros(1, 2))


@pytest.mark.parametrize("learned", [False, True])
def test_cql_acts_the_same_on_a_row_and_on_its_index(learned):
    table = np.random.default_rng(1).normal(size=(10, 4)).astype(np.float32)
    torch.manual_seed(0)
    learner = CQL(table, replace(QUICK.cql, hidden=8), learned)
    np.testing.assert_allclose(learner.act(table[3], table[7]), learner.act(3, 7), atol=1e-6)
    # The target encoder shares the frozen table instead of copying it.
    assert learner.target_encoder.table.data_ptr() == learner.encoder.table.data_ptr()


def test_policy_agent_sees_the_arm_through_its_inputs(inputs):
    seen = []

    def policy(current, goal):
        seen.append((current.shape, goal.shape))
        return np.array([5.0, -0.5])

    agent = PolicyAgent(policy, inputs)
    agent.reset(render_arm(ARM, ARM.sample_valid(np.random.default_rng(0), 1))[0])
    action = agent.act(render_arm(ARM, ARM.sample_valid(np.random.default_rng(1), 1))[0])
    np.testing.assert_allclose(action, [0.2, -0.1])
    assert seen == [((POOLED_DIM,), (POOLED_DIM,))]


def test_arm_vae_fits_the_pooled_images(walk, one_torch_thread):
    config = replace(QUICK.rig, vae_steps=150, vae_batch=64, vae_hidden=32, vae_latent=4)
    encode, losses = train_arm_vae(walk, config, seed=0)
    codes = encode(walk.observations(np.arange(50)))
    assert codes.shape == (50, 4) and np.all(np.isfinite(codes))
    # A decoder that knows nothing predicts the mean: 0.5 · 1323 nats on standardised pixels
    # (unit mean square per pixel on the walk, which here is the whole fitting set).
    know_nothing = 0.5 * POOLED_DIM
    assert losses["reconstruction"] < 0.75 * know_nothing, losses
    again, _ = train_arm_vae(walk, config, seed=0)
    np.testing.assert_array_equal(again(walk.observations(np.arange(5))), codes[:5])
    assert ArmVAE(4, 8).posterior(torch.zeros(2, POOLED_DIM))[0].shape == (2, 4)


def test_arm_runs_join_the_table1_grid():
    arm = table1.table1_runs(FULL, mazes=["arm"])
    assert len(arm) == 12 * len(FULL.arm.baseline_seeds)
    assert {r.seed for r in arm} == set(FULL.arm.baseline_seeds)
    assert {r.maze for r in table1.table1_runs(FULL)} == {"hallway", "rooms", "spiral", "arm"}
    assert "arm" not in {r.maze for r in table1.table1_runs(QUICK)}
    assert table1.Run("ppo", "image", "dense", "arm", 0).run_id == "ppo-image-dense-arm-s0"
    with pytest.raises(ValueError, match="maze must be one of"):
        AblationRun("kmax", "10", "arm", 0)
    config = table1.run_config(table1.Run("cql", "pclast", "sparse", "arm", 0), FULL, "sha")
    assert config["data"]["walk_transitions"] == FULL.arm.walk_transitions
    assert "planner_rows" not in config["data"] and "representation_model" in config


TINY_ARM = {"walk_transitions": 1500, "train_steps": 4, "batch_size": 16, "pairs": 3}


def _tiny(settings):
    """Settings whose arm runs take seconds: a short walk, a 4-step model, tiny learners."""
    return replace(
        settings,
        arm=replace(settings.arm, **TINY_ARM),
        ppo=replace(
            settings.ppo,
            representation_steps=64,
            image_steps=64,
            n_envs=2,
            n_steps=32,
            batch_size=32,
            epochs=1,
            hidden=8,
            curve_points=1,
        ),
        cql=replace(settings.cql, gradient_steps=5, batch_size=16, hidden=8, curve_points=1),
        rig=replace(
            settings.rig,
            env_steps=60,
            learning_starts=20,
            episode_steps=10,
            batch_size=16,
            hidden=8,
            vae_steps=3,
            vae_batch=16,
            vae_hidden=8,
            vae_latent=2,
            curve_points=1,
        ),
    )


@pytest.mark.parametrize(
    "row", [("ppo", "pclast", "dense"), ("cql", "image", "sparse"), ("rig", "vae", "none")]
)
def test_an_arm_run_records_and_repeats(row, tmp_path, tmp_cache, one_torch_thread):
    settings = _tiny(QUICK)
    run = table1.Run(*row, "arm", 0)
    first = runner.run_one(run, settings, tmp_path / "a")
    assert first["status"] == "ok", first["error"]
    again = runner.run_one(run, settings, tmp_path / "b")
    timing = {"seconds"}.union(k for k in first["metrics"] if k.endswith("_ms"))
    same = {k: v for k, v in first["metrics"].items() if k not in timing}
    assert same == {k: v for k, v in again["metrics"].items() if k not in timing}
    assert first["curve"] == again["curve"]
    assert len(first["curve"]["steps"]) == 1
    assert runner.is_finished(run, settings, tmp_path / "a", run.walk(settings).sha256)
