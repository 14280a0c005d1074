import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pclast_lite
from pclast_lite import ENV_IDS, HALLWAY, SUCCESS_DISTANCE, Maze, PointMazeEnv, render_observations

OPEN = Maze(walls=[], name="open")
GOAL = (0.5, 0.5)


def _open_env(reward_type="dense", **kwargs):
    env = PointMazeEnv(OPEN, reward_type=reward_type, **kwargs)
    env.reset(seed=0, options={"start": (0.35, 0.5), "goal": GOAL})
    return env


@pytest.mark.parametrize(("key", "env_id"), list(ENV_IDS.items()))
def test_gym_make_every_id(key, env_id):
    env = gym.make(env_id)
    maze_name, reward_type = key
    assert env.unwrapped.maze is pclast_lite.PRESETS[maze_name]
    assert env.unwrapped.reward_type == reward_type
    obs, _ = env.reset(seed=0)
    assert obs["observation"].shape == (1, 100, 100)
    assert env.observation_space.contains(obs)
    obs, reward, *_ = env.step(env.action_space.sample())
    assert reward in (0.0, 1.0)
    assert env.observation_space.contains(obs)
    env.close()


def test_env_ids_cover_all_presets():
    assert len(ENV_IDS) == 6
    assert ENV_IDS[("hallway", "dense")] == "pclast_lite/HallwayDense-v0"
    assert ENV_IDS[("spiral", "sparse")] == "pclast_lite/Spiral-v0"


@pytest.mark.parametrize("reward_type", ["sparse", "dense"])
def test_check_env(reward_type):
    env = gym.make(ENV_IDS[("hallway", reward_type)])
    check_env(env.unwrapped)
    check_env(gym.make(ENV_IDS[("rooms", reward_type)], render_mode="rgb_array").unwrapped)


def test_reset_options_respected():
    env = PointMazeEnv("hallway")
    start, goal = (0.1, 0.5), (0.9, 0.2)
    obs, info = env.reset(seed=3, options={"start": start, "goal": goal})
    np.testing.assert_array_equal(env.position, start)
    np.testing.assert_array_equal(env.goal, goal)
    np.testing.assert_array_equal(obs["achieved_goal"], np.float32(start))
    np.testing.assert_array_equal(obs["desired_goal"], np.float32(goal))
    np.testing.assert_array_equal(obs["observation"], render_observations(np.array(start))[0])
    assert info["distance"] == pytest.approx(np.hypot(0.8, 0.3))
    assert info["is_success"] is False
    # only start fixed: goal random but free and not within the success radius
    obs, info = env.reset(seed=4, options={"start": start})
    np.testing.assert_array_equal(env.position, start)
    assert HALLWAY.is_free(env.goal)[0]
    assert np.linalg.norm(env.goal - np.array(start)) >= SUCCESS_DISTANCE


def test_reset_seed_is_deterministic():
    a, _ = PointMazeEnv("rooms").reset(seed=11)
    b, _ = PointMazeEnv("rooms").reset(seed=11)
    c, _ = PointMazeEnv("rooms").reset(seed=12)
    np.testing.assert_array_equal(a["achieved_goal"], b["achieved_goal"])
    np.testing.assert_array_equal(a["desired_goal"], b["desired_goal"])
    assert not np.array_equal(a["achieved_goal"], c["achieved_goal"])


@pytest.mark.parametrize("key", ["start", "goal"])
@pytest.mark.parametrize("point", [(0.25, 0.5), (0.5, 0.5), (1.5, 0.5), (-0.1, 0.2), (0.5, 1.0)])
def test_reset_point_not_free_raises(key, point):
    env = PointMazeEnv("hallway")
    with pytest.raises(ValueError, match=key):
        env.reset(options={key: point})


@pytest.mark.parametrize("point", [(0.1,), (0.1, 0.2, 0.3), (np.nan, 0.5), "ab"])
def test_reset_point_malformed_raises(point):
    with pytest.raises(ValueError):
        PointMazeEnv("hallway").reset(options={"start": point})


def test_reset_unknown_option_raises():
    with pytest.raises(ValueError, match="startt"):
        PointMazeEnv("hallway").reset(options={"startt": (0.1, 0.5)})


@pytest.mark.parametrize(
    "action", [np.zeros(3), np.zeros((1, 2)), np.array(0.1), [np.nan, 0.0], [0.0, np.inf]]
)
def test_bad_action_raises(action):
    env = _open_env()
    with pytest.raises(ValueError, match="action"):
        env.step(action)


def test_out_of_range_action_is_clipped():
    start = (0.3, 0.5)
    env_a = PointMazeEnv("hallway")
    env_b = PointMazeEnv("hallway")
    env_a.reset(seed=0, options={"start": start, "goal": (0.9, 0.9)})
    env_b.reset(seed=0, options={"start": start, "goal": (0.9, 0.9)})
    env_a.step(np.array([0.15, 5.0]))
    env_b.step(np.array([0.15, 0.2]))
    np.testing.assert_array_equal(env_a.position, env_b.position)
    np.testing.assert_allclose(env_a.position, [0.45, 0.7], atol=1e-12)
    # blocked by the wall at x = 0.5 too: same result as the clipped action
    env_a.step(np.array([-3.0, 9.0]))
    env_b.step(np.array([-0.2, 0.2]))
    np.testing.assert_array_equal(env_a.position, env_b.position)
    env_a.step(np.array([1.0, -1.0]))
    env_b.step(np.array([0.2, -0.2]))
    np.testing.assert_array_equal(env_a.position, env_b.position)
    assert env_a.position[0] < 0.5 - HALLWAY.radius


def test_sparse_reward_and_termination():
    env = PointMazeEnv("hallway", reward_type="sparse")
    env.reset(seed=0, options={"start": (0.1, 0.5), "goal": (0.15, 0.5)})
    _, reward, terminated, truncated, info = env.step(np.array([0.01, 0.0]))  # d = 0.04
    assert (reward, terminated, truncated, info["is_success"]) == (0.0, False, False, False)
    assert info["distance"] == pytest.approx(0.04)
    _, reward, terminated, truncated, info = env.step(np.array([0.02, 0.0]))  # d = 0.02
    assert (reward, terminated, truncated, info["is_success"]) == (1.0, True, False, True)


def test_sparse_pays_nothing_in_dense_bands():
    env = _open_env("sparse")
    rewards = [env.step(np.array([dx, 0.0]))[1] for dx in (0.07, 0.04)]  # d = 0.08, 0.04
    assert rewards == [0.0, 0.0]


def test_dense_reward_sequence():
    env = _open_env("dense")  # d = 0.15
    results = [env.step(np.array([dx, 0.0])) for dx in (0.07, 0.01, 0.03, 0.02)]
    distances = [r[4]["distance"] for r in results]
    np.testing.assert_allclose(distances, [0.08, 0.07, 0.04, 0.02], atol=1e-12)
    assert [r[1] for r in results] == [0.25, 0.0, 0.5, 1.0]
    assert [r[2] for r in results] == [False, False, False, True]


def test_dense_inner_band_first_uses_up_outer_band():
    env = _open_env("dense")
    results = [env.step(np.array([dx, 0.0])) for dx in (0.11, -0.03, 0.03, -0.12)]
    # d: 0.04 (enter 0.05 band directly), 0.07, 0.04, 0.16
    assert [r[1] for r in results] == [0.5, 0.0, 0.0, 0.0]
    # a new episode pays the bands again
    env.reset(options={"start": (0.35, 0.5), "goal": GOAL})
    assert env.step(np.array([0.07, 0.0]))[1] == 0.25


def test_compute_reward_vectorised_matches_steps():
    env = _open_env("dense")
    achieved, infos, rewards = [], [], []
    for dx in (0.03, 0.04, 0.01, 0.035, -0.02, 0.03):
        obs, reward, terminated, _, info = env.step(np.array([dx, 0.0]))
        achieved.append(obs["achieved_goal"])
        infos.append(info)
        rewards.append(reward)
        if terminated:
            break
    achieved = np.array(achieved)
    desired = np.tile(np.float32(GOAL), (len(achieved), 1))
    batch = env.compute_reward(achieved, desired, infos)
    assert batch.shape == (len(achieved),)
    np.testing.assert_array_equal(batch, rewards)
    assert sorted(set(rewards)) == [0.0, 0.25, 0.5, 1.0]


def test_compute_reward_shapes_and_sparse():
    env = PointMazeEnv(OPEN, reward_type="sparse")
    achieved = np.array([[0.5, 0.5], [0.52, 0.5], [0.6, 0.5], [0.5, 0.47]])
    desired = np.full((4, 2), 0.5)
    np.testing.assert_array_equal(env.compute_reward(achieved, desired, None), [1, 1, 0, 0])
    dense = PointMazeEnv(OPEN, reward_type="dense")
    achieved = np.array([[0.5, 0.5], [0.54, 0.5], [0.58, 0.5], [0.7, 0.5]])
    np.testing.assert_array_equal(dense.compute_reward(achieved, desired, {}), [1, 0.5, 0.25, 0])
    levels = {"dense_level_before": 2}
    np.testing.assert_array_equal(dense.compute_reward(achieved, desired, levels), [1, 0, 0, 0])
    grid = dense.compute_reward(np.full((2, 3, 2), 0.55), np.full((2, 3, 2), 0.5), None)
    assert grid.shape == (2, 3)
    assert np.all(grid == 0.25)


def test_truncation_after_max_episode_steps():
    env = PointMazeEnv(OPEN, max_episode_steps=3)
    env.reset(options={"start": (0.1, 0.1), "goal": (0.9, 0.9)})
    flags = [env.step(np.zeros(2))[2:4] for _ in range(3)]
    assert flags == [(False, False), (False, False), (False, True)]
    env.reset(options={"start": (0.1, 0.1), "goal": (0.9, 0.9)})
    assert env.step(np.zeros(2))[3] is False
    assert PointMazeEnv("hallway").max_episode_steps == 100


def test_render_rgb_array():
    env = PointMazeEnv("hallway", render_mode="rgb_array")
    env.reset(seed=0, options={"start": (0.1, 0.5), "goal": (0.9, 0.2)})
    frame = env.render()
    assert frame.shape == (400, 400, 3)
    assert frame.dtype == np.uint8
    dark = np.all(frame < 60, axis=-1)
    assert 1000 < dark.sum() < 0.2 * 400 * 400
    assert dark[200, 100]  # wall x = 0.25 at y = 0.5
    assert not dark[200, 60]
    assert tuple(frame[200, 40]) == (40, 90, 220)  # agent at (0.1, 0.5)
    assert tuple(frame[320, 360]) == (220, 40, 40)  # goal at (0.9, 0.2)
    assert PointMazeEnv("hallway").render() is None


def test_goal_image_after_reset():
    env = PointMazeEnv("spiral")
    _, info = env.reset(seed=2)
    expected = render_observations(env.goal)[0]
    np.testing.assert_array_equal(info["goal_image"], expected)
    np.testing.assert_array_equal(env.goal_image, expected)
    assert info["goal_image"].shape == (1, 100, 100)
    assert info["goal_image"].sum() == 1


@pytest.mark.parametrize(
    "kwargs",
    [
        {"reward_type": "bad"},
        {"max_episode_steps": 0},
        {"max_episode_steps": 2.5},
        {"render_mode": "human"},
        {"maze": "nope"},
    ],
)
def test_bad_constructor_arguments(kwargs):
    with pytest.raises(ValueError):
        PointMazeEnv(**kwargs)
