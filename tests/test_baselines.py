import math
import tempfile
from dataclasses import replace

import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

from pclast_lite import EvalConfig, Maze, collect, render_observations
from pclast_lite.baselines import cql
from pclast_lite.baselines.agent import (
    CURVE_PAIRS,
    LearningCurve,
    PolicyAgent,
    Scorer,
    checkpoints,
    curve_pairs,
)
from pclast_lite.baselines.cql import CQL, Actor, RelabelledWalk, train_cql
from pclast_lite.baselines.features import (
    PIXELS,
    PairFeatures,
    PairIndexExtractor,
    PixelAdam,
    PixelLinear,
    image_index,
    normalise_table,
    pixel_positions,
    representation_table,
)
from pclast_lite.baselines.goal_env import LatentGoalEnv, PairIndexEnv
from pclast_lite.baselines.ppo import train_ppo
from pclast_lite.baselines.rig import train_rig
from pclast_lite.baselines.vae import PixelVAE, get_vae_table, train_vae
from pclast_lite.core.config.baselines import CQLConfig, PPOConfig, RIGConfig
from pclast_lite.core.config.settings import Settings
from pclast_lite.envs.maze import HALLWAY, MAX_ACTION
from pclast_lite.envs.observation import position_to_index
from pclast_lite.envs.point_maze import SUCCESS_DISTANCE, PointMazeEnv
from pclast_lite.evaluation.harness import Agent, evaluate, evaluation_set

OPEN = Maze(walls=[], name="open")
QUICK, FULL = Settings.for_profile("quick"), Settings.for_profile("full")
QUICK_EVAL = EvalConfig(pairs=10, training_seeds=(0,), mazes=("hallway",))


def _positions_table(maze=HALLWAY):
    """A representation that is the true position: the ideal features for sanity checks."""
    return normalise_table(np.repeat(pixel_positions(), 2, axis=1), maze)


def _greedy(current, goal):
    """Head straight for the goal pixel; optimal in a maze without walls."""
    here, there = pixel_positions()[[current, goal]]
    return np.clip((there - here) / MAX_ACTION, -1.0, 1.0)


# --- features --------------------------------------------------------------------------------


def test_pixel_positions_round_trip():
    positions = pixel_positions()
    assert positions.shape == (PIXELS, 2)
    np.testing.assert_array_equal(position_to_index(positions), np.arange(PIXELS))


def test_image_index():
    positions = np.array([[0.1, 0.2], [0.55, 0.9]])
    images = render_observations(positions)
    np.testing.assert_array_equal(image_index(images), position_to_index(positions))
    assert image_index(images[0])[0] == position_to_index(positions[:1])[0]
    with pytest.raises(ValueError, match="one-hot"):
        image_index(np.zeros((1, 1, 100, 100)))
    with pytest.raises(ValueError, match="expected one-hot images"):
        image_index(np.zeros((1, 100, 99)))


def test_pixel_linear_equals_dense_layer_on_one_hot_images():
    torch.manual_seed(0)
    lookup = PixelLinear(8)
    dense = torch.nn.Linear(PIXELS, 8)
    with torch.no_grad():
        dense.weight.copy_(lookup.weight.T)
        dense.bias.copy_(lookup.bias)
    index = torch.tensor([0, 17, 9999, 4242])
    images = torch.nn.functional.one_hot(index, PIXELS).float()
    torch.testing.assert_close(lookup(index), dense(images))


def _train_pixel_layer(optimizer_class, index_batches, **kwargs):
    torch.manual_seed(0)
    layer = PixelLinear(3)
    optimizer = optimizer_class(layer.parameters(), lr=0.01, **kwargs)
    for index in index_batches:
        optimizer.zero_grad()
        (layer(index) ** 2).sum().backward()
        optimizer.step()
    return layer


def test_pixel_adam_is_adam_when_every_row_has_a_gradient():
    every_pixel = [torch.arange(PIXELS)] * 5
    lazy = _train_pixel_layer(PixelAdam, every_pixel, eps=1e-5)
    dense = _train_pixel_layer(torch.optim.Adam, every_pixel, eps=1e-5)
    torch.testing.assert_close(lazy.weight, dense.weight)
    torch.testing.assert_close(lazy.bias, dense.bias)


def test_pixel_adam_leaves_untouched_rows_alone():
    torch.manual_seed(0)
    start = PixelLinear(3).weight.detach().clone()
    batches = [torch.tensor([1, 2]), torch.tensor([2, 5])]
    lazy = _train_pixel_layer(PixelAdam, batches).weight.detach()
    dense = _train_pixel_layer(torch.optim.Adam, batches).weight.detach()
    touched = torch.zeros(PIXELS, dtype=torch.bool)
    touched[[1, 2, 5]] = True
    torch.testing.assert_close(lazy[~touched], start[~touched], rtol=0, atol=0)
    assert (lazy[touched] != start[touched]).all()
    # Row 2 saw a gradient at both steps: both rules give it the same two Adam steps.
    torch.testing.assert_close(lazy[2], dense[2])
    # Row 1 saw one; dense Adam keeps moving it on momentum at the second step, the lazy rule not.
    assert not torch.allclose(lazy[1], dense[1])


def test_pixel_adam_refuses_a_closure():
    layer = PixelLinear(2)
    optimizer = PixelAdam(layer.parameters())
    with pytest.raises(ValueError, match="no closure"):
        optimizer.step(lambda: 0.0)


def test_pair_features_table_and_learned():
    table = np.arange(PIXELS * 3, dtype=np.float32).reshape(PIXELS, 3)
    features = PairFeatures(table, hidden=5)
    out = features(torch.tensor([2.0, 7.0]), torch.tensor([5.0, 1.0]))
    np.testing.assert_array_equal(out.numpy(), np.concatenate([table[[2, 7]], table[[5, 1]]], 1))
    learned = PairFeatures(None, hidden=5)
    assert learned.out_dim == 5 and learned(torch.tensor([3]), torch.tensor([4])).shape == (1, 5)
    assert not any(p.requires_grad for p in features.parameters())
    # Any number of rows: one per pixel, or one per observation of a walk (notebook 07).
    assert PairFeatures(np.zeros((10, 3)), hidden=5).out_dim == 6
    with pytest.raises(ValueError, match="table must be 2-d"):
        PairFeatures(np.zeros(10), hidden=5)
    with pytest.raises(ValueError, match="positive int hidden"):
        PairFeatures(None)


def test_normalise_table_keeps_geometry():
    rng = np.random.default_rng(0)
    raw = rng.normal(size=(PIXELS, 4)) * np.array([1.0, 2.0, 3.0, 4.0]) + 7.0
    table = normalise_table(raw, HALLWAY)
    free = table[HALLWAY.is_free(pixel_positions())]
    np.testing.assert_allclose(free.mean(axis=0), 0.0, atol=1e-5)
    assert np.mean(np.sum(free**2, axis=1)) / 4 == pytest.approx(1.0, rel=1e-4)
    # One scale for all dimensions: distance ratios are unchanged.
    d_raw = np.linalg.norm(raw[1] - raw[2]) / np.linalg.norm(raw[3] - raw[4])
    d_new = np.linalg.norm(table[1] - table[2]) / np.linalg.norm(table[3] - table[4])
    assert d_new == pytest.approx(d_raw, rel=1e-4)
    with pytest.raises(ValueError, match="constant"):
        normalise_table(np.ones((PIXELS, 2)), HALLWAY)


def test_representation_table(tiny_model):
    acro = representation_table(tiny_model, "acro", HALLWAY)
    pclast = representation_table(tiny_model, "pclast", HALLWAY)
    assert acro.shape == (PIXELS, tiny_model.config.latent_dim)
    assert pclast.shape == (PIXELS, tiny_model.config.map_dim)
    assert acro.dtype == pclast.dtype == np.float32
    with pytest.raises(ValueError, match="representation must be one of"):
        representation_table(tiny_model, "vae", HALLWAY)


# --- environments ----------------------------------------------------------------------------


def test_pair_index_env_matches_the_maze_env():
    env = PairIndexEnv(HALLWAY, "dense", episode_steps=100)
    check_env(env, skip_render_check=True)
    reference = PointMazeEnv("hallway", "dense")
    obs, _ = env.reset(seed=3)
    reference.reset(seed=3)
    assert obs.tolist() == [
        position_to_index(reference.position)[0],
        position_to_index(reference.goal)[0],
    ]
    for action in np.random.default_rng(0).uniform(-1, 1, size=(30, 2)):
        obs, reward, terminated, truncated, _ = env.step(action)
        _, expected, *_ = reference.step(action * MAX_ACTION)
        assert reward == expected
        np.testing.assert_array_equal(env.maze_env.position, reference.position)
        if terminated or truncated:
            break


def test_pair_index_env_scales_actions():
    env = PairIndexEnv(OPEN, "sparse", episode_steps=5)
    env.reset(options={"start": (0.5, 0.5), "goal": (0.9, 0.9)})
    env.step(np.array([1.0, -0.5]))
    np.testing.assert_allclose(env.maze_env.position, [0.7, 0.4])


def test_latent_goal_env_runs_its_full_length():
    table = _positions_table(OPEN)
    env = LatentGoalEnv(OPEN, table, episode_steps=4)
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(options={"start": (0.5, 0.5), "goal": (0.51, 0.5)})
    ends = []
    for _ in range(4):
        obs, reward, terminated, truncated, info = env.step(np.zeros(2))
        assert info["is_success"] and not terminated
        ends.append(truncated)
    assert ends == [False, False, False, True]
    expected = -np.linalg.norm(
        env.table[int(obs["observation"][0])] - env.table[int(obs["desired_goal"][0])]
    )
    assert reward == pytest.approx(expected)


def test_latent_goal_env_compute_reward_is_vectorised():
    table = _positions_table()
    env = LatentGoalEnv(HALLWAY, table, episode_steps=10)
    achieved = np.array([[0.0], [1234.0], [9999.0]])
    desired = np.array([[1.0], [1234.0], [0.0]])
    rewards = env.compute_reward(achieved, desired, [{}] * 3)
    expected = -np.linalg.norm(env.table[[0, 1234, 9999]] - env.table[[1, 1234, 0]], axis=1)
    np.testing.assert_allclose(rewards, expected, rtol=1e-6)
    with pytest.raises(ValueError, match="table must have shape"):
        LatentGoalEnv(HALLWAY, np.zeros((5, 2)), episode_steps=10)
    with pytest.raises(ValueError, match="constant"):
        LatentGoalEnv(HALLWAY, np.ones((PIXELS, 2)), episode_steps=10)


def test_latent_rewards_have_one_scale_for_every_dimension():
    rng = np.random.default_rng(0)
    free = np.flatnonzero(HALLWAY.is_free(pixel_positions()))
    pairs = rng.choice(free, size=(2, 2000))
    for d in (4, 256):
        env = LatentGoalEnv(HALLWAY, rng.normal(size=(PIXELS, d)) * 3.0, episode_steps=10)
        distance = np.linalg.norm(env.table[pairs[0]] - env.table[pairs[1]], axis=1).mean()
        assert distance == pytest.approx(1.0, rel=0.05), d


# --- agent and curves ------------------------------------------------------------------------


def test_policy_agent_in_the_harness():
    pairs = evaluation_set(OPEN, QUICK_EVAL)
    agent = PolicyAgent(_greedy)
    assert isinstance(agent, Agent)
    episodes, summary = evaluate(agent, pairs)
    assert summary["success_rate"] == 100.0
    assert summary["step_ms"] > 0.0 and all(e.parts == {} for e in episodes)
    with pytest.raises(RuntimeError, match="reset"):
        PolicyAgent(_greedy).act(render_observations(np.array([[0.5, 0.5]]))[0])


def test_agent_clips_and_scales():
    agent = PolicyAgent(lambda c, g: np.array([3.0, -0.5]))
    agent.reset(render_observations(np.array([[0.5, 0.5]]))[0])
    action = agent.act(render_observations(np.array([[0.2, 0.2]]))[0])
    np.testing.assert_allclose(action, [0.2, -0.1])


def test_checkpoints_and_curve():
    assert checkpoints(100, 4) == [25, 50, 75, 100]
    assert checkpoints(3, 10) == [1, 2, 3]
    with pytest.raises(ValueError):
        checkpoints(0, 3)
    pairs = curve_pairs(OPEN, QUICK_EVAL)
    assert len(pairs.starts) == CURVE_PAIRS
    assert not np.allclose(pairs.starts[:10], evaluation_set(OPEN, QUICK_EVAL).starts)
    curve = LearningCurve()
    curve.record(7, _greedy, Scorer(pairs))
    assert curve.to_dict() == {"steps": [7], "success_rate": [100.0]}


# --- CQL -------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def hallway_walk():
    return collect(HALLWAY, 5000, seed=0)


def test_relabelled_walk_rewards_and_shares(hallway_walk):
    rng = np.random.default_rng(0)
    centres = pixel_positions()

    def sample(next_share, future_share):
        config = CQLConfig(gradient_steps=1, relabel_next=next_share, relabel_future=future_share)
        return RelabelledWalk(hallway_walk, config).sample(2000, rng)

    own_next = sample(1.0, 0.0)
    assert torch.equal(own_next.goal, own_next.following) and torch.all(own_next.reward == 1.0)
    assert torch.all(own_next.action.abs() <= 1.0)
    future, random = sample(0.0, 1.0), sample(0.0, 0.0)
    # Later states of the walk are nearer than random ones, so they are reached more often.
    assert future.reward.mean() > 5 * random.reward.mean()
    for batch in (future, random):
        reached = batch.reward.numpy() == 1.0
        gap = np.linalg.norm(centres[batch.following] - centres[batch.goal], axis=1)
        # Rewards use true positions; pixel centres are at most one pixel diagonal off.
        assert np.all(gap[reached] < SUCCESS_DISTANCE + 0.015)
        assert np.all(gap[~reached] > SUCCESS_DISTANCE - 0.015)
    mixed = sample(0.3, 0.3)
    assert 0.25 < (mixed.goal == mixed.following).float().mean() < 0.45


def test_actor_log_density_matches_torch_distributions():
    torch.manual_seed(0)
    actor = Actor(n_features=6, hidden=16)
    features = torch.randn(2, 6)
    action, logp = actor(features, samples=3)
    mean, log_std = actor.head(features).chunk(2, dim=1)
    base = torch.distributions.Normal(mean[:, None], log_std.clamp(-5, 2).exp()[:, None])
    squashed = torch.distributions.TransformedDistribution(
        base, torch.distributions.transforms.TanhTransform()
    )
    expected = squashed.log_prob(action.clamp(-1 + 1e-6, 1 - 1e-6)).sum(-1)
    torch.testing.assert_close(logp, expected, atol=2e-3, rtol=1e-3)
    assert action.shape == (2, 3, 2) and torch.all(actor.mean_action(features).abs() <= 1.0)


def test_conservative_term_pushes_unseen_actions_down(hallway_walk):
    """CQL's point: Q of actions the data never took ends below Q of the data's actions."""
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    # Every logged action points right; the conservative term must rank that action first.
    walk = RelabelledWalk(hallway_walk, CQLConfig(gradient_steps=1))
    walk.actions = np.tile(np.array([[0.9, 0.0]], np.float32), (len(walk.actions), 1))
    learner = CQL(_positions_table(), CQLConfig(gradient_steps=1, hidden=64))
    for _ in range(300):
        learner.update(walk.sample(128, rng))
    batch = walk.sample(512, rng)
    with torch.no_grad():
        features = learner.encoder(batch.current, batch.goal)
        logged = learner._q(learner.critics, features, batch.action).mean()
        opposite = learner._q(learner.critics, features, -batch.action).mean()
    assert logged > opposite + 0.5


@pytest.mark.parametrize("entropy_in_target", [False, True])
def test_bellman_target(hallway_walk, entropy_in_target):
    """r + γ (1 − r) Q̄(x', g, a'), minus γ (1 − r) α log π(a') only if the entropy is backed up."""
    torch.manual_seed(0)
    config = CQLConfig(gradient_steps=1, hidden=16, entropy_in_target=entropy_in_target)
    learner = CQL(_positions_table(), config)
    for head in learner.targets:
        torch.nn.init.zeros_(head[-1].weight)
        torch.nn.init.constant_(head[-1].bias, 3.0)
    batch = RelabelledWalk(hallway_walk, config).sample(256, np.random.default_rng(0))
    assert 0 < batch.reward.sum() < len(batch.reward)
    features = learner.encoder(batch.following, batch.goal)
    alpha = torch.tensor(0.5)
    torch.manual_seed(1)
    target = learner.bellman_target(batch, features, alpha)
    torch.manual_seed(1)
    _, logp = learner.actor(features)
    bonus = -alpha * logp[:, 0] if entropy_in_target else torch.zeros_like(batch.reward)
    expected = batch.reward + config.gamma * (1.0 - batch.reward) * (3.0 + bonus)
    torch.testing.assert_close(target, expected)
    assert torch.all(target[batch.reward == 1.0] == 1.0)


def test_cql_image_rows_share_one_encoder(hallway_walk):
    learner = CQL(None, CQLConfig(gradient_steps=1, hidden=8))
    before = learner.encoder.current.weight.detach().clone()
    actor_before = [p.detach().clone() for p in learner.actor.parameters()]
    learner.update(
        RelabelledWalk(hallway_walk, learner.config).sample(16, np.random.default_rng(0))
    )
    assert not torch.equal(before, learner.encoder.current.weight)
    assert all(
        not torch.equal(a, b) for a, b in zip(actor_before, learner.actor.parameters(), strict=True)
    )
    learned = [p for p in learner.encoder.parameters() if p.requires_grad]
    assert len(learned) == 4  # two pixel tables and their biases, once


def test_train_cql_end_to_end(hallway_walk):
    config = CQLConfig(gradient_steps=20, batch_size=32, hidden=32, curve_points=2)
    pairs = curve_pairs(HALLWAY, QUICK_EVAL)
    policy, curve, losses = train_cql(hallway_walk, None, config, seed=0, pairs=pairs)
    assert curve.steps == [10, 20] and len(curve.success_rate) == 2
    assert set(losses) == {"bellman", "conservative", "actor", "alpha"}
    assert all(math.isfinite(v) for v in losses.values())
    assert policy(10, 20).shape == (2,)


def test_train_cql_is_repeatable(hallway_walk):
    config = CQLConfig(gradient_steps=5, batch_size=16, hidden=16, curve_points=1)
    pairs = curve_pairs(HALLWAY, QUICK_EVAL)
    first = train_cql(hallway_walk, _positions_table(), config, seed=3, pairs=pairs)
    second = train_cql(hallway_walk, _positions_table(), config, seed=3, pairs=pairs)
    assert first[2] == second[2]
    np.testing.assert_array_equal(first[0](5, 9000), second[0](5, 9000))


# --- VAE, PPO and RIG ------------------------------------------------------------------------


def test_vae_learns_the_pixel(hallway_walk):
    config = RIGConfig(env_steps=1, vae_steps=300, vae_batch=128, vae_latent=4)
    table, losses = train_vae(hallway_walk, config, seed=0)
    assert table.shape == (PIXELS, 4)
    # The walk visits 2678 pixels, log 2678 ≈ 7.9 nats: a collapsed VAE (as at β = 1, measured
    # 7.6 nats and KL 0.18) reconstructs at about that level and its code carries nothing.
    assert losses["reconstruction"] < 5.0, losses
    assert losses["kl"] > 2.0, losses
    # The code must know where the pixel is: neighbours are nearer than random pairs.
    rng = np.random.default_rng(1)
    visited = np.unique(position_to_index(hallway_walk.states))
    a = rng.choice(visited, 500)
    right = np.minimum(a + 1, PIXELS - 1)
    b = rng.choice(visited, 500)
    near = np.linalg.norm(table[a] - table[right], axis=1).mean()
    far = np.linalg.norm(table[a] - table[b], axis=1).mean()
    assert near < 0.5 * far, (near, far)
    vae = PixelVAE(latent=3, hidden=8)
    loss, parts = vae.loss(torch.tensor([1, 2]), beta=1.0)
    assert loss.item() == pytest.approx(parts["reconstruction"] + parts["kl"], rel=1e-5)


def test_ppo_image_extractor_is_a_linear_layer_on_images():
    from gymnasium import spaces

    extractor = PairIndexExtractor(spaces.Box(0, PIXELS - 1, (2,)), table=None, hidden=6)
    features = extractor.features
    pair = torch.tensor([[12.0, 3456.0]])
    images = torch.cat(
        [torch.nn.functional.one_hot(torch.tensor([i]), PIXELS).float() for i in (12, 3456)], 1
    )
    weight = torch.cat([features.current.weight, features.goal.weight], 0)
    expected = torch.relu(images @ weight + features.current.bias + features.goal.bias)
    torch.testing.assert_close(extractor(pair), expected)


@pytest.mark.parametrize("table", [None, "positions"])
def test_train_ppo_runs(table):
    config = replace(QUICK.ppo, n_envs=2, n_steps=64, batch_size=64, curve_points=2)
    pairs = curve_pairs(HALLWAY, QUICK_EVAL)
    features = None if table is None else _positions_table()
    policy, curve, steps = train_ppo(HALLWAY, features, "sparse", 200, config, seed=0, pairs=pairs)
    assert steps == 256  # whole rollouts of n_envs · n_steps
    assert curve.steps == [128, 256]
    assert np.all(np.abs(policy(10, 20)) <= 1.0)


def test_train_ppo_is_repeatable():
    config = replace(QUICK.ppo, n_envs=2, n_steps=64, batch_size=64, curve_points=1)
    pairs = curve_pairs(HALLWAY, QUICK_EVAL)
    runs = [train_ppo(HALLWAY, None, "dense", 128, config, seed=4, pairs=pairs) for _ in "ab"]
    for current, goal in ((10, 20), (5050, 9000)):
        np.testing.assert_array_equal(runs[0][0](current, goal), runs[1][0](current, goal))
    other = train_ppo(HALLWAY, None, "dense", 128, config, seed=5, pairs=pairs)
    assert not np.array_equal(runs[0][0](10, 20), other[0](10, 20))


def test_train_rig_is_repeatable():
    config = RIGConfig(
        env_steps=80, learning_starts=40, batch_size=16, hidden=16, curve_points=1, episode_steps=20
    )
    pairs = curve_pairs(HALLWAY, QUICK_EVAL)
    table = _positions_table()
    runs = [train_rig(HALLWAY, table, config, seed=2, pairs=pairs) for _ in "ab"]
    np.testing.assert_array_equal(runs[0][0](10, 20), runs[1][0](10, 20))
    assert runs[0][1].success_rate == runs[1][1].success_rate


def test_train_vae_is_repeatable(hallway_walk):
    config = RIGConfig(env_steps=1, vae_steps=5, vae_batch=16, vae_latent=2, vae_hidden=8)
    (first, first_losses), (second, second_losses) = (
        train_vae(hallway_walk, config, seed=1) for _ in "ab"
    )
    np.testing.assert_array_equal(first, second)
    assert first_losses == second_losses
    assert not np.array_equal(first, train_vae(hallway_walk, config, seed=2)[0])


def test_vae_table_is_fitted_once_then_loaded(hallway_walk, tmp_cache, monkeypatch):
    config = RIGConfig(env_steps=1, vae_steps=5, vae_batch=16, vae_latent=2, vae_hidden=8)
    table, losses = get_vae_table(hallway_walk, config, seed=1)
    np.testing.assert_array_equal(table, train_vae(hallway_walk, config, seed=1)[0])
    (cached,) = (tmp_cache / "baselines").glob("*.pt")
    fits = []
    monkeypatch.setattr("pclast_lite.baselines.vae.train_vae", lambda *a: fits.append(a))
    again, again_losses = get_vae_table(hallway_walk, config, seed=1)
    assert fits == [] and again_losses == losses
    np.testing.assert_array_equal(again, table)
    # RIG's agent fields are not part of the key; the VAE's are.
    get_vae_table(hallway_walk, replace(config, env_steps=7), seed=1)
    assert fits == []
    with pytest.raises(TypeError, match="RIGConfig"):
        get_vae_table(hallway_walk, QUICK.cql, seed=1)
    with pytest.raises(ValueError, match="non-negative int"):
        get_vae_table(hallway_walk, config, seed=-1)
    cached.write_bytes(cached.read_bytes()[:-40])
    with pytest.raises(ValueError, match=str(cached.name)):
        get_vae_table(hallway_walk, config, seed=1)


def test_sb3_training_writes_no_log_folders(tmp_path, monkeypatch):
    # stable-baselines3's default logger makes <tmp>/SB3-<date> at every learn() call.
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr(tempfile, "tempdir", None)
    config = replace(QUICK.ppo, n_envs=2, n_steps=64, batch_size=64, curve_points=1)
    train_ppo(
        HALLWAY, _positions_table(), "dense", 128, config, 0, curve_pairs(HALLWAY, QUICK_EVAL)
    )
    assert tempfile.gettempdir() == str(tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_train_rig_runs():
    config = RIGConfig(
        env_steps=120,
        learning_starts=60,
        batch_size=32,
        hidden=32,
        curve_points=1,
        episode_steps=20,
    )
    pairs = curve_pairs(HALLWAY, QUICK_EVAL)
    policy, curve = train_rig(HALLWAY, _positions_table(), config, seed=0, pairs=pairs)
    assert curve.steps == [120]
    assert policy(10, 20).shape == (2,)


# --- configs ---------------------------------------------------------------------------------


@pytest.mark.parametrize("stage", ["ppo", "cql", "rig"])
def test_baseline_configs_per_profile(stage):
    full, quick = getattr(FULL, stage), getattr(QUICK, stage)
    assert full != quick and full.to_dict()["curve_points"] == 10
    assert quick.to_dict()["curve_points"] < full.to_dict()["curve_points"]


def test_baseline_full_budgets():
    ppo = FULL.ppo
    assert (ppo.image_steps, ppo.representation_steps) == (1_000_000, 100_000)  # paper §4.2
    assert FULL.cql.gradient_steps == 20_000
    assert CQLConfig(gradient_steps=1, conservative_weight=0.0).conservative_weight == 0.0
    rig = FULL.rig
    assert (rig.env_steps, rig.vae_beta, rig.vae_hidden, rig.vae_lr) == (50_000, 0.1, 256, 1e-3)


@pytest.mark.parametrize(
    ("config", "kwargs", "match"),
    [
        (PPOConfig, {"image_steps": 0, "representation_steps": 1}, "image_steps"),
        (PPOConfig, {"image_steps": 1, "representation_steps": 1, "gamma": 1.0}, "gamma"),
        (PPOConfig, {"image_steps": 1, "representation_steps": 1, "learning_rate": 0}, "learning"),
        (CQLConfig, {"gradient_steps": 1, "relabel_next": 0.7, "relabel_future": 0.5}, "at most 1"),
        (CQLConfig, {"gradient_steps": 1, "relabel_next": 2.0}, "relabel_next"),
        (CQLConfig, {"gradient_steps": 1, "tau": 0.0}, "tau"),
        (CQLConfig, {"gradient_steps": -3}, "gradient_steps"),
        (CQLConfig, {"gradient_steps": 1, "conservative_weight": -1.0}, "conservative_weight"),
        (CQLConfig, {"gradient_steps": 1, "conservative_weight": 5}, "conservative_weight"),
        (CQLConfig, {"gradient_steps": 1, "entropy_in_target": 1}, "entropy_in_target"),
        (RIGConfig, {"env_steps": 1, "learning_starts": -1}, "learning_starts"),
        (RIGConfig, {"env_steps": 1, "vae_latent": 0}, "vae_latent"),
        (RIGConfig, {"env_steps": 1.5}, "env_steps"),
        (RIGConfig, {"env_steps": 1, "learning_starts": 10, "episode_steps": 20}, "at least"),
        (RIGConfig, {"env_steps": 1, "learning_starts": True}, "learning_starts"),
        (RIGConfig, {"env_steps": 1, "vae_hidden": 0}, "vae_hidden"),
        (RIGConfig, {"env_steps": 1, "vae_lr": 0.0}, "vae_lr"),
        (PPOConfig, {"image_steps": 1, "representation_steps": 1, "n_steps": 16}, "batch_size"),
    ],
)
def test_baseline_configs_reject_bad_values(config, kwargs, match):
    with pytest.raises(ValueError, match=match):
        config(**kwargs)


def test_cql_trains_with_the_configured_threads(monkeypatch):
    """fit_cql, the loop every CQL run goes through (train_cql, notebook 07's offline RL), takes
    PCLAST_THREADS threads (one by default), never torch's own count, whose threads spin beside
    a busy process."""
    seen = []

    class StopError(Exception):
        pass

    def learner(*args):
        seen.append(torch.get_num_threads())
        raise StopError

    monkeypatch.setattr(cql, "CQL", learner)
    monkeypatch.delenv("PCLAST_THREADS", raising=False)
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        with pytest.raises(StopError):
            cql.fit_cql(None, None, CQLConfig(), 0)
        assert seen == [1] and torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
