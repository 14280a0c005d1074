"""The arm's RGB encoders, input centring, training, planner plumbing and notebook 08's helpers."""

import numpy as np
import pytest
import torch
from torch.nn import functional as F

import pclast_lite as pl
from pclast_lite.core.config.representation import ModelConfig, TrainConfig
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.config.studies import ArmConfig
from pclast_lite.data.arm import collect_arm
from pclast_lite.envs.arm import PlanarArm
from pclast_lite.envs.arm_kinematics import end_effector
from pclast_lite.envs.arm_render import render_arm
from pclast_lite.evaluation.harness import arm_env, arm_pairs
from pclast_lite.experiments import arm_study
from pclast_lite.representation.encoders import ConvEncoder, PooledEncoder
from pclast_lite.representation.networks import PclastModel
from pclast_lite.representation.training import TrainResult, train

ARM = PlanarArm()
TINY = {"latent_dim": 8, "inverse_hidden": 8, "map_hidden": 8, "map_dim": 3, "forward_hidden": 8}


@pytest.fixture(scope="module")
def walk():
    return collect_arm(ARM, 400, seed=0)


def test_pooled_encoder_is_two_pooled_linear_maps_of_the_centred_image():
    torch.manual_seed(0)
    encoder = PooledEncoder(latent_dim=4, hidden_dim=6)
    encoder.mean_image.uniform_(0, 255)
    images = torch.randint(0, 256, (3, 3, 84, 84), dtype=torch.uint8)
    x = (images.float() - encoder.mean_image) / 255.0
    hidden = encoder.maps[0](F.avg_pool2d(x, 4).flatten(1))
    hidden = hidden + encoder.maps[1](F.avg_pool2d(x, 12).flatten(1))
    expected = encoder.rest(hidden)
    torch.testing.assert_close(encoder(images), expected, rtol=1e-4, atol=1e-5)


def test_conv_encoder_shape_and_centring():
    torch.manual_seed(0)
    encoder = ConvEncoder(latent_dim=5)
    images = torch.randint(0, 256, (2, 3, 84, 84), dtype=torch.uint8)
    assert encoder(images).shape == (2, 5)
    encoder.mean_image.copy_(images[0].float())
    centred = encoder(images[:1])
    zero = encoder.head(encoder.conv(torch.zeros(1, 3, 84, 84)))
    torch.testing.assert_close(centred, zero)


def test_centre_inputs_sets_the_mean_image_and_leaves_maze_models_alone(walk):
    model = PclastModel(ModelConfig(encoder="pooled", **TINY))
    model.centre_inputs(walk, np.random.default_rng(0), count=64)
    index = np.random.default_rng(0).integers(0, len(walk.states), size=64)
    expected = walk.observations(index).astype(np.float64).mean(axis=0)
    np.testing.assert_allclose(model.encoder.mean_image.numpy(), expected, atol=1e-3)
    maze_model = PclastModel(ModelConfig(**TINY))
    rng = np.random.default_rng(5)
    maze_model.centre_inputs(walk, rng)
    assert rng.integers(1 << 30) == np.random.default_rng(5).integers(1 << 30)


def test_observation_shape_follows_the_encoder():
    assert PclastModel(ModelConfig(**TINY)).observation_shape == (1, 100, 100)
    assert PclastModel(ModelConfig(encoder="cnn", **TINY)).observation_shape == (3, 84, 84)
    with pytest.raises(ValueError, match="encoder must be one of"):
        ModelConfig(encoder="resnet")
    with pytest.raises(ValueError, match="RGB encoders"):
        ArmConfig(encoder="compact")


def test_training_on_the_arm_is_seeded(walk, one_torch_thread):
    config = ModelConfig(encoder="pooled", **TINY)
    first = train(walk, config, TrainConfig(steps=3, batch_size=16, seed=1))
    again = train(walk, config, TrainConfig(steps=3, batch_size=16, seed=1))
    for (name, a), (_, b) in zip(
        first.model.state_dict().items(), again.model.state_dict().items(), strict=True
    ):
        assert torch.equal(a, b), name
    other = train(walk, config, TrainConfig(steps=3, batch_size=16, seed=2))
    assert not torch.equal(first.model.map.net[0].weight, other.model.map.net[0].weight)
    assert first.model.encoder.mean_image.abs().sum() > 0


def test_planner_acts_on_arm_images_and_rejects_maze_images(walk):
    torch.manual_seed(0)
    model = PclastModel(ModelConfig(encoder="pooled", **TINY)).eval()
    planner = pl.Planner(model, pl.PlannerConfig.paper(), cost="pclast")
    images = walk.observations(np.array([0, 5]))
    planner.reset(images[1])
    action = planner.act(images[0])
    assert action.shape == (2,) and np.all(np.abs(action) <= 0.2 + 1e-6)
    with pytest.raises(ValueError, match=r"\(3, 84, 84\)"):
        planner.act(np.zeros((1, 100, 100), dtype=np.uint8))


def test_arm_pairs_are_seeded_and_budgeted():
    settings = Settings.for_profile("quick")
    config = ArmConfig(pairs=6)
    pairs = arm_pairs(ARM, config, settings)
    again = arm_pairs(ARM, config, settings)
    assert np.array_equal(pairs.poses[0], again.poses[0])
    np.testing.assert_allclose(pairs.goals, end_effector(pairs.poses[1]))
    moves = np.abs(pairs.goals - pairs.starts).max(axis=1)
    assert np.all(pairs.optimal_steps * 0.1 >= moves - 1e-12)
    assert np.all(pairs.budgets == np.ceil(2 * pairs.optimal_steps) + 10)
    assert all(ARM.is_valid(p) for p in pairs.poses[0])


def test_evaluate_runs_arm_episodes_from_the_poses():
    settings = Settings.for_profile("quick")
    pairs = arm_pairs(ARM, ArmConfig(pairs=2), settings)

    class Still:
        def reset(self, goal_image):
            assert goal_image.shape == (3, 84, 84)

        def act(self, observation):
            return np.zeros(2)

    episodes, summary = pl.evaluate(Still(), pairs, make_env=arm_env)
    for episode, start in zip(episodes, pairs.starts, strict=True):
        np.testing.assert_allclose(episode.positions[0], start)
    assert summary["success_rate"] == 0.0


def test_cluster_purity_known_answers():
    values = np.array([[0.0, 0.0], [0.0, 0.1], [1.0, 1.0], [1.0, 1.1]])
    assert arm_study.cluster_purity(np.array([0, 0, 1, 1]), values, 2) > 0.99
    assert arm_study.cluster_purity(np.zeros(4, dtype=int), values, 1) == pytest.approx(0.0)


def test_goal_image_of_the_pairs_matches_rendering():
    settings = Settings.for_profile("quick")
    pairs = arm_pairs(ARM, ArmConfig(pairs=1), settings)
    env = arm_env(ARM, 10)
    _, info = env.reset(options={"start": pairs.poses[0][0], "goal": pairs.poses[1][0]})
    assert np.array_equal(info["goal_image"], render_arm(ARM, pairs.poses[1][0])[0])


def test_encoder_step_seconds_times_the_encoders_in_turns_and_keeps_each_ones_best(
    walk, monkeypatch, one_torch_thread
):
    import dataclasses

    settings = dataclasses.replace(Settings.for_profile("quick"), model=ModelConfig(**TINY))
    config = ArmConfig(batch_size=16)
    measured = arm_study.encoder_step_seconds(("pooled", "cnn"), config, walk, settings, steps=2)
    assert set(measured) == {"pooled", "cnn"} and all(0 < s < 60 for s in measured.values())
    calls = []
    times = iter([3.0, 5.0, 1.0, 6.0, 2.0, 4.0])

    def fake(dataset, model_config, train_config):
        calls.append((model_config.encoder, train_config.steps))
        return TrainResult(model=None, seconds=10 * next(times))

    monkeypatch.setattr(arm_study, "train", fake)
    best = arm_study.encoder_step_seconds(("pooled", "cnn"), config, walk, settings)
    assert calls == [("pooled", 10), ("cnn", 10)] * 3 and best == {"pooled": 1.0, "cnn": 4.0}
    with pytest.raises(ValueError, match="at least one encoder"):
        arm_study.encoder_step_seconds((), config, walk, settings)
