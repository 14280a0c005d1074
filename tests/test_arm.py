"""The planar arm: kinematics, limits, contacts (checked by plain geometry), rendering, the
Gymnasium environment and its dataset."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from pclast_lite.core.config.representation import DataConfig
from pclast_lite.data.arm import collect_arm, get_arm_dataset, load_arm, save_arm
from pclast_lite.envs import ARM_ENV_IDS
from pclast_lite.envs.arm import ACTION_SCALE, FOLD_CLEAR, IMAGE_SIZE, TABLE_MARGIN, PlanarArm
from pclast_lite.envs.arm_kinematics import (
    JOINT_LIMITS,
    LINK_RADIUS,
    end_effector,
    forward_kinematics,
)
from pclast_lite.envs.arm_reach import ArmReachEnv
from pclast_lite.envs.arm_render import EFFECTOR_COLOR, LINK_COLORS, render_arm

ARM = PlanarArm()
BOX = (0.55, 0.45, 0.75, 0.6)


def _point_segment(p, a, b):
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, axis=-1) / np.sum(ab * ab, axis=-1), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def _segments_distance(a, b, c, d):
    """Distance between segments ab and cd (rows of (n, 2) arrays), by plain geometry."""

    def cross(o, p, q):
        return (p[:, 0] - o[:, 0]) * (q[:, 1] - o[:, 1]) - (p[:, 1] - o[:, 1]) * (q[:, 0] - o[:, 0])

    crossing = (np.sign(cross(a, b, c)) != np.sign(cross(a, b, d))) & (
        np.sign(cross(c, d, a)) != np.sign(cross(c, d, b))
    )
    ends = np.min(
        [
            _point_segment(a, c, d),
            _point_segment(b, c, d),
            _point_segment(c, a, b),
            _point_segment(d, a, b),
        ],
        axis=0,
    )
    return np.where(crossing, 0.0, ends)


def _box_distance(points, box):
    x0, y0, x1, y1 = box
    dx = np.maximum(np.maximum(x0 - points[..., 0], 0.0), points[..., 0] - x1)
    dy = np.maximum(np.maximum(y0 - points[..., 1], 0.0), points[..., 1] - y1)
    return np.hypot(dx, dy)


def _random_walk(arm, n, seed):
    rng = np.random.default_rng(seed)
    start = arm.sample_valid(rng, 1)[0]
    actions = rng.uniform(-0.2, 0.2, size=(n, 2))
    return arm.walk(start, actions), actions


def test_forward_kinematics_of_a_straight_arm():
    joints = forward_kinematics(np.array([np.pi / 2, 0.0, 0.0]))
    np.testing.assert_allclose(joints[:, 0], 0.5, atol=1e-12)
    np.testing.assert_allclose(joints[:, 1], np.cumsum([0.0, 0.42, 0.34, 0.26]), atol=1e-12)


def test_random_walk_keeps_limits_table_and_no_self_contact():
    poses, _ = _random_walk(ARM, 20_000, seed=1)
    assert ARM.within_limits(poses).all()
    joints = forward_kinematics(poses)
    assert (joints >= 0).all() and (joints <= 1).all()
    tip = joints[:, 3]
    assert (tip >= TABLE_MARGIN - 1e-9).all() and (tip <= 1 - TABLE_MARGIN + 1e-9).all()
    gap = _segments_distance(joints[:, 0], joints[:, 1], joints[:, 2], joints[:, 3])
    assert gap.min() >= 2 * LINK_RADIUS - 1e-6
    # The walk does fold the elbow past the contact-free range, so contacts were really checked.
    assert (np.abs(poses[:, 1]) > FOLD_CLEAR).any()


def test_fold_clear_angle_is_contact_free_by_geometry():
    rng = np.random.default_rng(2)
    low, high = np.array(JOINT_LIMITS).T
    q = rng.uniform(low, high, size=(50_000, 3))
    q[:, 1] = rng.uniform(-FOLD_CLEAR, FOLD_CLEAR, size=len(q))
    joints = forward_kinematics(q)
    gap = _segments_distance(joints[:, 0], joints[:, 1], joints[:, 2], joints[:, 3])
    assert gap.min() >= 2 * LINK_RADIUS
    # Beyond it contact is possible: some folded poses do touch.
    q[:, 1] = rng.uniform(FOLD_CLEAR, high[1], size=len(q))
    joints = forward_kinematics(q)
    gap = _segments_distance(joints[:, 0], joints[:, 1], joints[:, 2], joints[:, 3])
    assert (gap < 2 * LINK_RADIUS).any()
    assert not any(ARM.is_valid(p) for p in q[gap < 2 * LINK_RADIUS][:200])


def test_obstacle_is_never_entered():
    arm = PlanarArm(obstacles=(BOX,))
    poses, _ = _random_walk(arm, 10_000, seed=3)
    joints = forward_kinematics(poses)
    f = np.linspace(0, 1, 60)[None, :, None]
    for link in range(3):
        points = joints[:, link, None] + f * (joints[:, link + 1, None] - joints[:, link, None])
        assert _box_distance(points, BOX).min() >= LINK_RADIUS - 1e-3
    # The box really is in the way: the end-effector goes round it, not through it.
    assert (_box_distance(joints[:, 3], BOX) < 0.05).any()


def test_step_reaches_the_requested_displacement_in_free_space():
    poses, actions = _random_walk(ARM, 5000, seed=4)
    tips = end_effector(poses)
    moved = tips[1:] - tips[:-1]
    reached = np.linalg.norm(moved - ACTION_SCALE * actions, axis=1) < 1e-4
    assert reached.mean() > 0.8
    assert np.linalg.norm(moved, axis=1).max() <= ACTION_SCALE * 0.2 * np.sqrt(2) + 1e-6


def test_the_pose_is_a_function_of_the_end_effector():
    # Whatever route a walk took, it holds the pose resolved afresh for its end-effector: the
    # null-space pull resolves the redundant joint, whatever the history.
    poses, _ = _random_walk(ARM, 4000, seed=11)
    same = []
    for pose in poses[::50]:
        try:
            resolved = ARM.pose_for(end_effector(pose))
        except ValueError:  # near the base or at full stretch, where it may not settle
            same.append(False)
            continue
        np.testing.assert_allclose(end_effector(resolved), end_effector(pose), atol=1e-5)
        same.append(np.abs(resolved - pose).max() < 1e-3)
    assert np.mean(same) >= 0.9, np.mean(same)
    other = ARM.walk(ARM.pose_for([0.2, 0.6]), np.full((12, 2), 0.2))
    there = ARM.walk(ARM.pose_for([0.8, 0.9]), np.full((12, 2), -0.2))
    for pose in (other[-1], there[-1]):
        np.testing.assert_allclose(pose, ARM.pose_for(end_effector(pose)), atol=1e-4)
    for outside in ([0.5, 0.0], [0.01, 0.5], [0.03, 0.97]):
        with pytest.raises(ValueError, match="has no resolved pose"):
            ARM.pose_for(outside)
    with pytest.raises(ValueError, match="end-effector position"):
        ARM.pose_for([0.5])


def test_step_is_deterministic_and_checks_its_input():
    rng = np.random.default_rng(5)
    q = ARM.sample_valid(rng, 1)[0]
    assert np.array_equal(ARM.step(q, [0.1, -0.05]), ARM.step(q, [0.1, -0.05]))
    with pytest.raises(ValueError, match="must lie in"):
        ARM.step(q, [0.3, 0.0])
    with pytest.raises(ValueError, match="action"):
        ARM.step(q, [0.1])
    with pytest.raises(ValueError, match="not a valid pose"):
        ARM.step([0.0, 0.0, 0.0], [0.1, 0.0])
    with pytest.raises(ValueError, match="obstacle"):
        PlanarArm(obstacles=((0.5, 0.5, 0.4, 0.6),))
    # A box over the base is refused at once; one that leaves the base free but blocks every
    # pose (the first link always rises past y = 0.05) is an error after a bounded number of
    # rounds, not a hang.
    with pytest.raises(ValueError, match="base"):
        PlanarArm(obstacles=((0.0, 0.0, 1.0, 1.0),))
    with pytest.raises(RuntimeError, match="could not sample"):
        PlanarArm(obstacles=((0.0, 0.05, 1.0, 1.0),)).sample_valid(rng, 2000)


def test_rendering_matches_the_state():
    rng = np.random.default_rng(6)
    poses = ARM.sample_valid(rng, 64)
    images = render_arm(ARM, poses)
    assert images.shape == (64, 3, IMAGE_SIZE, IMAGE_SIZE) and images.dtype == np.uint8
    joints = forward_kinematics(poses)
    centres = (np.arange(IMAGE_SIZE) + 0.5) / IMAGE_SIZE
    xs, ys = np.meshgrid(centres, 1.0 - centres)
    pixel = 1.0 / IMAGE_SIZE
    for i in range(len(poses)):
        rgb = images[i].transpose(1, 2, 0)
        tip = np.all(rgb == EFFECTOR_COLOR, axis=-1)
        centroid = np.array([xs[tip].mean(), ys[tip].mean()])
        assert np.linalg.norm(centroid - joints[i, 3]) < 1.0 * pixel
        for link, color in enumerate(LINK_COLORS):
            mask = np.all(rgb == color, axis=-1)
            points = np.stack([xs[mask], ys[mask]], axis=1)
            distance = _point_segment(points, joints[i, link], joints[i, link + 1])
            assert mask.sum() > 10 and distance.max() < LINK_RADIUS + 1.5 * pixel
    assert np.array_equal(render_arm(ARM, poses[:3]), images[:3])
    assert np.array_equal(render_arm(ARM, poses[5])[0], images[5])


@pytest.mark.parametrize("reward_type", ["sparse", "dense"])
def test_env_passes_gymnasium_check(reward_type):
    env = gym.make(ARM_ENV_IDS[reward_type])
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert obs["observation"].shape == (3, IMAGE_SIZE, IMAGE_SIZE)
    assert info["goal_image"].shape == (3, IMAGE_SIZE, IMAGE_SIZE)
    assert env.observation_space.contains(obs)


def test_env_seeded_episodes_are_identical():
    def episode():
        env = ArmReachEnv(reward_type="dense")
        obs, _ = env.reset(seed=7)
        frames, rng = [obs["observation"]], np.random.default_rng(0)
        for _ in range(30):
            obs, *_ = env.step(rng.uniform(-0.2, 0.2, size=2))
            frames.append(obs["observation"])
        return np.stack(frames), env.goal_image

    (a, goal_a), (b, goal_b) = episode(), episode()
    assert np.array_equal(a, b) and np.array_equal(goal_a, goal_b)


def test_env_observation_and_end_effector_follow_the_pose_it_steps_to():
    # The environment draws from the joint positions it keeps per pose, not from render_arm.
    env = ArmReachEnv()
    obs, _ = env.reset(seed=4)
    rng = np.random.default_rng(1)
    for _ in range(200):
        assert np.array_equal(obs["observation"], render_arm(ARM, env.pose)[0])
        np.testing.assert_allclose(env.position, end_effector(env.pose), atol=1e-12)
        np.testing.assert_allclose(obs["achieved_goal"], env.position, atol=1e-6)
        obs, _, terminated, truncated, _ = env.step(rng.uniform(-0.2, 0.2, size=2))
        if terminated or truncated:
            obs, _ = env.reset()


def test_env_builds_and_resets_with_an_obstacle_over_the_middle_of_the_table():
    # The box covers where the resolved arm reaches (0.5, 0.7): construction must not depend on
    # one fixed pose being free.
    box = (0.35, 0.55, 0.65, 0.85)
    env = ArmReachEnv(obstacles=(box,))
    obs, _ = env.reset(seed=0)
    assert env.arm.is_valid(env.pose) and env.arm.is_valid(env.goal_pose)
    with pytest.raises(ValueError, match="has no resolved pose"):
        env.arm.pose_for([0.5, 0.7])
    assert obs["observation"].shape == (3, IMAGE_SIZE, IMAGE_SIZE)


def test_env_reaches_a_goal_and_rewards_like_the_mazes():
    env = ArmReachEnv(reward_type="sparse")
    start = ARM.pose_for([0.5, 0.6])
    goal = ARM.step(start, [0.04, 0.0])
    np.testing.assert_allclose(end_effector(goal) - end_effector(start), [0.02, 0.0], atol=1e-5)
    env.reset(seed=0, options={"start": start, "goal": goal})
    assert np.array_equal(env.goal_image, render_arm(ARM, goal)[0])
    _, reward, terminated, _, info = env.step([0.04, 0.0])
    assert reward == 1.0 and terminated and info["is_success"]
    achieved = np.array([[0.5, 0.5], [0.5, 0.52], [0.5, 0.6]])
    desired = np.full((3, 2), 0.5)
    np.testing.assert_array_equal(env.compute_reward(achieved, desired, None), [1, 1, 0])
    with pytest.raises(ValueError, match="not valid"):
        env.reset(options={"start": [0.0, 0.0, 0.0]})
    with pytest.raises(ValueError, match="accepted: start, goal"):
        env.reset(options={"begin": start})


def test_dataset_round_trip_and_validation(tmp_path):
    dataset = collect_arm(ARM, 500, seed=3)
    assert dataset.states.shape == (501, 2)
    np.testing.assert_allclose(dataset.states, end_effector(dataset.poses))
    path = save_arm(dataset, tmp_path / "arm.npz")
    loaded = load_arm(path)
    assert np.array_equal(loaded.poses, dataset.poses) and loaded.seed == 3
    assert loaded.observations(np.array([4])).shape == (1, 3, IMAGE_SIZE, IMAGE_SIZE)
    with np.load(path) as archive:
        arrays = {k: archive[k] for k in archive.files}
    arrays["poses"] = arrays["poses"] + 1e-3
    np.savez(tmp_path / "edited.npz", **arrays)
    with pytest.raises(ValueError, match="checksum"):
        load_arm(tmp_path / "edited.npz")


def test_dataset_cache_is_seeded(tmp_cache):
    config = DataConfig(num_transitions=300, seed=1)
    first = get_arm_dataset(ARM, config)
    again = get_arm_dataset(ARM, config)
    assert np.array_equal(first.poses, again.poses)
    assert np.array_equal(collect_arm(ARM, 300, 1).poses, first.poses)
    assert not np.array_equal(collect_arm(ARM, 300, 2).poses, first.poses)
