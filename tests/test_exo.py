"""The exogenous-noise maze, its datasets, the representation objectives and the study helpers."""

import math
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

from pclast_lite import HALLWAY
from pclast_lite.core.config.representation import ModelConfig
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.config.studies import ExoConfig
from pclast_lite.data.exo import (
    QUALITIES,
    ExoDataset,
    GeodesicExpert,
    collect_exo,
    get_exo_dataset,
    load_exo,
    save_exo,
)
from pclast_lite.envs import EXO_ENV_IDS
from pclast_lite.envs.exo_maze import (
    ExoMazeEnv,
    check_layout,
    exo_index,
    render_exo,
    tile_layout,
)
from pclast_lite.envs.geometry import GeodesicOracle
from pclast_lite.representation.encoders import CompactEncoder
from pclast_lite.representation.objectives.common import info_nce
from pclast_lite.representation.objectives.curl import CurlObjective, shift_index
from pclast_lite.representation.objectives.driml import DrimlObjective
from pclast_lite.representation.objectives.homer import HomerObjective
from pclast_lite.representation.registry import REPRESENTATIONS, get_representation, train_objective

CONFIG = replace(
    Settings.for_profile("quick").exo,
    walk_transitions=400,
    quality_transitions=300,
    representation_steps=3,
    batch_size=16,
)


# ---------------------------------------------------------------------------------------------
# The environment
# ---------------------------------------------------------------------------------------------


def test_check_env_and_registered_ids():
    check_env(ExoMazeEnv("hallway"), skip_render_check=True)
    assert len(EXO_ENV_IDS) == 6
    env = gym.make(EXO_ENV_IDS[("rooms", "dense")], grid=2, distractors=1)
    assert env.unwrapped.reward_type == "dense" and env.unwrapped.grid == 2
    obs, _ = env.reset(seed=0)
    assert obs["observation"].shape == (1, 100, 100) and obs["observation"].sum() == 2


def test_distractors_never_respond_to_actions():
    trails = []
    for actions in (np.full((40, 2), 0.2), np.full((40, 2), -0.2)):
        env = ExoMazeEnv("hallway", max_episode_steps=100)
        env.reset(seed=3, options={"start": (0.1, 0.1), "goal": (0.9, 0.9)})
        trail = [env.distractor_positions]
        for action in actions:
            env.step(action)
            trail.append(env.distractor_positions)
        trails.append((np.array(trail), env.position))
    assert np.array_equal(trails[0][0], trails[1][0])
    assert not np.allclose(trails[0][1], trails[1][1])
    assert np.ptp(trails[0][0], axis=0).min() > 0  # the distractors do move


def test_seeded_determinism_and_observation_layout():
    def rollout():
        env = ExoMazeEnv("rooms")
        obs, info = env.reset(seed=11)
        frames = [obs["observation"], info["goal_image"]]
        for action in np.random.default_rng(0).uniform(-0.2, 0.2, (20, 2)):
            frames.append(env.step(action)[0]["observation"])
        return np.array(frames), env

    first, env = rollout()
    second, _ = rollout()
    assert np.array_equal(first, second)
    image = first[-1][0]
    assert image.sum() == 4  # the agent and three distractors, each in its own tile
    lit = np.argwhere(image)
    tiles = {(r // 25) * 4 + c // 25 for r, c in lit}
    assert tiles == {0, *env.tiles.tolist()}
    agent = exo_index(env.position[None], env.distractor_positions[None], env.tiles, 4)[0, 0]
    assert image.reshape(-1)[agent] == 1 and agent // 100 < 25 and agent % 100 < 25


def test_tile_pixels_match_the_position():
    # (0.0, 0.0) is the bottom-left pixel of a tile, (0.99, 0.99) its top-right one.
    index = exo_index(np.array([[0.0, 0.0]]), np.array([[[0.99, 0.99]]]), np.array([5]), 4)
    assert index[0, 0] == 24 * 100 + 0
    assert index[0, 1] == (25 + 0) * 100 + 25 + 24  # tile 5 = row 1, column 1
    images = render_exo(np.array([[0.5, 0.5]]), np.zeros((1, 0, 2)), np.zeros(0, int), 1)
    assert images.shape == (1, 1, 100, 100) and images[0, 0, 49, 50] == 1


@pytest.mark.parametrize(
    ("grid", "distractors", "message"),
    [(3, 1, "divides 100"), (4, -1, "non-negative"), (4, 16, "cannot"), (1, 1, "cannot")],
)
def test_bad_layouts_are_clear_errors(grid, distractors, message):
    with pytest.raises(ValueError, match=message):
        check_layout(grid, distractors)
    with pytest.raises(ValueError):
        ExoConfig(1, 1, 1, 1, 1, 1, grid=grid, distractors=distractors)


def test_layouts_never_use_the_agents_tile():
    for seed in range(20):
        tiles = tile_layout(4, 15, seed)
        assert sorted(tiles.tolist()) == list(range(1, 16))
    assert not np.array_equal(tile_layout(4, 3, 0), tile_layout(4, 3, 1))


# ---------------------------------------------------------------------------------------------
# Datasets and the expert
# ---------------------------------------------------------------------------------------------


def test_expert_reaches_goals_along_the_geodesic():
    oracle = GeodesicOracle(HALLWAY)
    expert = GeodesicExpert(HALLWAY)
    rng = np.random.default_rng(5)
    for _ in range(15):
        start, goal = HALLWAY.sample_free(rng, 2)
        expert.set_goal(goal)
        position, path = start.copy(), [start.copy()]
        for _ in range(100):
            action = expert.act(position)
            assert np.all(np.abs(action) <= 0.2)
            position = np.array(HALLWAY._step(*position, *action))
            path.append(position)
            if np.linalg.norm(position - goal) < 0.03:
                break
        assert np.linalg.norm(position - goal) < 0.03
        length = np.linalg.norm(np.diff(np.array(path), axis=0), axis=1).sum()
        geodesic = oracle.distance(start[None], goal[None])[0]
        # The oracle's grid overestimates by about 0.02 per wall end; the expert walks it.
        assert length <= 1.03 * geodesic + 0.03


def test_dataset_qualities_rank_by_how_often_they_reach_goals():
    config = replace(CONFIG, episode_steps=60)
    reached = {}
    for quality in QUALITIES:
        data = collect_exo("hallway", quality, 1500, config, seed=0)
        assert data.states.shape == (1501, 2) and data.exo_states.shape == (1501, 3, 2)
        assert np.all(HALLWAY.is_free(data.states)) and np.all(np.abs(data.actions) <= 0.2)
        steps = np.linalg.norm(np.diff(data.states, axis=0), axis=1)
        reached[quality] = steps.mean()
    # The expert moves purposefully at full stride; random actions often cancel out.
    assert reached["expert"] > reached["medium-expert"] > reached["medium"]


@pytest.mark.parametrize("quality", QUALITIES)
def test_a_shorter_collection_is_the_start_of_a_longer_one(quality):
    # Notebook 07 draws the first steps of each 100,000-step dataset by collecting them alone.
    config = replace(CONFIG, episode_steps=30)
    short = collect_exo("hallway", quality, 120, config, seed=3)
    long = collect_exo("hallway", quality, 400, config, seed=3)
    assert np.array_equal(short.states, long.states[:121])
    assert np.array_equal(short.actions, long.actions[:120])


def test_round_trip_checksum_and_noise_free_view(tmp_path):
    data = collect_exo("rooms", "medium", 200, CONFIG, seed=2)
    path = save_exo(data, tmp_path / "d.npz")
    again = load_exo(path)
    assert again.sha256 == data.sha256 and again.quality == "medium" and again.grid == 4
    assert np.array_equal(
        again.observation_index(np.arange(5)), data.observation_index(np.arange(5))
    )
    clean = data.without_noise()
    assert clean.observation_index(np.arange(3)).shape == (3, 1)
    assert clean.sha256 != data.sha256
    archive = dict(np.load(path))
    archive["exo_states"] = archive["exo_states"] + 0.001
    np.savez(tmp_path / "edited.npz", **archive)
    with pytest.raises(ValueError, match="checksum"):
        load_exo(tmp_path / "edited.npz")


def test_get_exo_dataset_caches(tmp_cache):
    first = get_exo_dataset("hallway", "expert", 100, CONFIG, seed=0)
    second = get_exo_dataset("hallway", "expert", 100, CONFIG, seed=0)
    assert first.sha256 == second.sha256
    assert len(list((tmp_cache / "exo").glob("*.npz"))) == 1


def test_collect_rejects_bad_input():
    with pytest.raises(ValueError, match="quality"):
        collect_exo("hallway", "excellent", 10, CONFIG, 0)
    with pytest.raises(ValueError, match="positive"):
        collect_exo("hallway", "random", 0, CONFIG, 0)
    with pytest.raises(TypeError):
        collect_exo("hallway", "random", 10, ModelConfig(), 0)


# ---------------------------------------------------------------------------------------------
# Encoders and the representation objectives
# ---------------------------------------------------------------------------------------------


def test_multi_pixel_lookup_equals_the_dense_encoder():
    torch.manual_seed(0)
    encoder = CompactEncoder(16, 8).eval()
    data = collect_exo("hallway", "random", 50, CONFIG, seed=1)
    index = data.observation_index(np.arange(10))
    with torch.no_grad():
        dense = encoder(torch.as_tensor(data.observations(np.arange(10))))
        lookup = encoder.forward_indices(torch.as_tensor(index))
    assert torch.allclose(dense, lookup, atol=1e-5)


def test_info_nce_known_values():
    assert math.isclose(info_nce(torch.zeros(8, 8)).item(), math.log(8), rel_tol=1e-6)
    assert info_nce(50.0 * torch.eye(8)).item() < 1e-6
    with pytest.raises(ValueError, match="square"):
        info_nce(torch.zeros(3, 4))


def _data():
    return collect_exo("hallway", "random", 64, CONFIG, seed=0)


def _constant_encoder():
    encoder = CompactEncoder(8, 8)
    with torch.no_grad():
        for table in encoder.tables:
            table.zero_()
    return encoder


def test_driml_of_a_constant_encoder_is_log_batch():
    objective = DrimlObjective(8, temperature=0.1)
    # A constant encoder and a query head that ignores the action make every query and every
    # key the same vector, so all 16 logits of a row are equal.
    with torch.no_grad():
        objective.query[0].weight[:, 8:] = 0
    loss = objective.loss(_constant_encoder(), _data(), np.arange(16), np.random.default_rng(0))
    assert math.isclose(loss.item(), math.log(16), rel_tol=1e-5)


def test_homer_with_an_undecided_classifier_is_log_two():
    objective = HomerObjective(8)
    with torch.no_grad():
        last = objective.classifier[-1]
        last.weight.zero_()
        last.bias.zero_()
    loss = objective.loss(CompactEncoder(8, 8), _data(), np.arange(16), np.random.default_rng(0))
    assert math.isclose(loss.item(), math.log(2), rel_tol=1e-6)


def test_curl_with_a_zero_bilinear_is_log_batch_and_shifts_clamp():
    objective = CurlObjective(8, shift=4, momentum=0.9)
    with torch.no_grad():
        objective.bilinear.zero_()
    loss = objective.loss(CompactEncoder(8, 8), _data(), np.arange(16), np.random.default_rng(0))
    assert math.isclose(loss.item(), math.log(16), rel_tol=1e-6)
    index = np.array([[0, 9999], [505, 505]])
    shifted = shift_index(index, np.array([[-3, 2], [1, -1]]))
    assert shifted.tolist() == [[2, 9699], [604, 604]]


def test_curl_key_encoder_follows_by_momentum():
    encoder = CompactEncoder(8, 8)
    objective = CurlObjective(8, shift=1, momentum=0.75)
    objective.loss(encoder, _data(), np.arange(8), np.random.default_rng(0))
    with torch.no_grad():
        encoder.bias.fill_(1.0)
        before = objective.key_encoder.bias.clone()
    objective.after_step(encoder)
    assert torch.allclose(objective.key_encoder.bias, 0.75 * before + 0.25)


@pytest.mark.parametrize("name", ["driml", "homer", "curl"])
def test_objectives_train_and_repeat(name, one_torch_thread):
    data = _data()
    first, log, _ = train_objective(name, data, CONFIG)
    second, _, _ = train_objective(name, data, CONFIG)
    assert log and all(math.isfinite(entry["loss"]) for entry in log)
    for a, b in zip(first.state_dict().values(), second.state_dict().values(), strict=True):
        assert torch.equal(a, b)


def test_every_representation_is_built_and_cached(tmp_cache, one_torch_thread):
    data = collect_exo("hallway", "random", 300, CONFIG, seed=0)
    reps = {name: get_representation(name, data, CONFIG) for name in REPRESENTATIONS}
    assert reps["inverse"].model.config.k_max == 1  # the 1-step inverse model
    index = data.observation_index(np.arange(4))
    # ACRO and PCLaSt share one φ; the 1-step model is another network.
    assert np.array_equal(
        reps["acro"].features(index), reps["pclast"].model.encode_observations(index)
    )
    assert not np.array_equal(reps["acro"].features(index), reps["inverse"].features(index))
    assert reps["pclast"].features(data.observation_index(np.arange(4))).shape == (4, 32)
    for name in ("acro", "driml", "homer", "curl"):
        assert reps[name].features(data.observation_index(np.arange(4))).shape == (4, 256)
    again = get_representation("curl", data, CONFIG)
    assert np.array_equal(again.features(index), reps["curl"].features(index))
    with pytest.raises(ValueError, match="one of"):
        get_representation("vae", data, CONFIG)


def test_exo_dataset_is_a_transition_dataset():
    data = _data()
    assert isinstance(data, ExoDataset) and data.distractors == 3
    assert data.observations(np.arange(2)).sum() == 8
    assert np.array_equal(data.positions, data.states[:-1])


# ---------------------------------------------------------------------------------------------
# The study's helpers
# ---------------------------------------------------------------------------------------------


def test_env_factory_repeats_an_evaluation_and_drops_distractors_on_request():
    from pclast_lite.experiments.exo_study import ExoEnvFactory

    def distractor_walks(factory):
        walks = []
        for _ in range(3):
            env = factory(HALLWAY, 20)
            env.reset(options={"start": (0.1, 0.1), "goal": (0.9, 0.9)})
            walks.append([env.step(np.zeros(2))[0]["observation"] for _ in range(5)])
        return np.array(walks)

    first, second = distractor_walks(ExoEnvFactory(CONFIG)), distractor_walks(ExoEnvFactory(CONFIG))
    assert np.array_equal(first, second)
    assert not np.array_equal(first[0], first[1])  # each episode has its own distractor walks
    lit = distractor_walks(ExoEnvFactory(CONFIG, distractors=0)).sum(axis=(2, 3, 4))
    assert np.all(lit == 1)  # the agent alone


def test_standardiser_and_a_cql_actor_on_features():
    from pclast_lite.baselines.agent import PolicyAgent
    from pclast_lite.baselines.cql import CQL
    from pclast_lite.baselines.features import Standardiser

    features = np.random.default_rng(0).normal(3.0, 5.0, size=(500, 4))
    scaled = Standardiser(features)(features)
    assert np.allclose(scaled.mean(axis=0), 0, atol=1e-5)
    assert math.isclose(float(np.mean(np.sum(scaled**2, axis=1))) / 4, 1.0, rel_tol=1e-4)
    with pytest.raises(ValueError, match="constant"):
        Standardiser(np.ones((10, 3)))
    config = replace(Settings.for_profile("quick").cql, hidden=8)
    learner = CQL(np.zeros((10, 4), dtype=np.float32), config)
    agent = PolicyAgent(learner.policy(), lambda images: np.zeros((len(images), 4), np.float32))
    with pytest.raises(RuntimeError, match="reset"):
        agent.act(np.zeros((1, 100, 100)))
    agent.reset(np.zeros((1, 100, 100)))
    action = agent.act(np.zeros((1, 100, 100)))
    assert action.shape == (2,) and np.all(np.abs(action) <= 0.2)


def test_probe_errors_on_a_representation_that_is_the_truth():
    from pclast_lite.core.config.representation import ProbeConfig
    from pclast_lite.experiments.exo_study import probe_errors
    from pclast_lite.representation.registry import Representation

    # Long enough that the agent's position says little about the time, and so about where
    # the distractor is: on a short walk a probe can learn the distractor from that alone.
    data = collect_exo("hallway", "random", 30_000, CONFIG, seed=0)

    class Truth(Representation):
        # Features are the agent's tile pixel (row, column): exact for the agent, blind to the rest.
        def features(self, index, batch=0):
            return np.stack(np.divmod(index[:, 0], 100), axis=1).astype(np.float32) / 25

    errors = probe_errors(Truth("truth", CompactEncoder(8, 8)), data, ProbeConfig(steps=400))
    assert errors["agent_px"] < 0.25 * errors["agent_chance_px"]
    assert errors["distractor_share_of_chance"] > 0.95


def test_cluster_fragmentation_clusters_config_cluster_states_of_the_walk():
    from pclast_lite.experiments.exo_study import cluster_fragmentation, clustered_states
    from pclast_lite.representation.registry import Representation

    data = collect_exo("hallway", "random", 2000, CONFIG, seed=0)

    class Position(Representation):
        # Features are the agent's tile pixel: its clusters are compact patches of the maze.
        def features(self, index, batch=0):
            return np.stack(np.divmod(index[:, 0], 100), axis=1).astype(np.float32) / 25

    config = replace(CONFIG, clusters=4, cluster_states=500)
    share, positions, labels = cluster_fragmentation(
        Position("position", CompactEncoder(8, 8)), data, config, 0
    )
    assert positions.shape == (500, 2) and labels.shape == (500,)
    assert set(labels.tolist()) == {0, 1, 2, 3} and 0.0 <= share <= 1.0
    # The states it clustered are clustered_states', in order: a figure can find them again.
    assert np.array_equal(positions, data.states[clustered_states(data, config, 0)])
    # More states than the walk has: all of them.
    everything = replace(config, cluster_states=10**6)
    position = Position("position", CompactEncoder(8, 8))
    _, positions, _ = cluster_fragmentation(position, data, everything, 0)
    assert len(positions) == len(data.states)
    with pytest.raises(TypeError, match="config"):
        cluster_fragmentation(position, data, 4, 0)


def test_agent_readings_switch_the_distractors_off():
    from pclast_lite.core.config.representation import ProbeConfig
    from pclast_lite.experiments.exo_study import agent_readings, fit_position_probes
    from pclast_lite.representation.registry import Representation

    data = collect_exo("hallway", "random", 600, CONFIG, seed=0)

    class AgentOnly(Representation):
        # Features read the first lit pixel (the agent's) only: blind to the distractors.
        def features(self, index, batch=0):
            return np.stack(np.divmod(index[:, 0], 100), axis=1).astype(np.float32) / 25

    class Everything(Representation):
        # Features are every lit pixel: switching the distractors off changes them.
        def features(self, index, batch=0):
            lit = np.zeros((len(index), 4), np.float32)
            lit[:, : index.shape[1]] = index / 10_000
            return lit

    probes = ProbeConfig(steps=30)
    blind = AgentOnly("agent", CompactEncoder(8, 8))
    readings = agent_readings(blind, fit_position_probes(blind, data, probes), data)
    assert readings["on"].shape == readings["off"].shape == (120, 2)
    assert np.array_equal(readings["on"], readings["off"])
    seeing = Everything("all", CompactEncoder(8, 8))
    readings = agent_readings(seeing, fit_position_probes(seeing, data, probes), data)
    assert not np.allclose(readings["on"], readings["off"])
