"""Goal-conditioned Gymnasium environment of the planar arm: reach a goal pose seen as an image.

The observation is a ``Dict`` as for the mazes: ``observation`` (the RGB image ``(3, 84, 84)``,
``uint8``), ``achieved_goal`` (the end-effector position) and ``desired_goal`` (the goal pose's
end-effector position). The goal as an image, as the paper gives it, is
:attr:`ArmReachEnv.goal_image` and ``info["goal_image"]`` after ``reset``: the arm drawn in the
goal pose. Rewards, the success radius (0.03 in table units), the dense bands, termination and
truncation are the mazes' (:mod:`pclast_lite.envs.point_maze`), measured at the end-effector.
``reset`` draws the start and goal poses uniformly among the valid ones; ``options`` may fix
either as a pose ``(q1, q2, q3)``.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pclast_lite.envs.arm import IMAGE_SIZE, PlanarArm, end_effector, render_arm
from pclast_lite.envs.maze import MAX_ACTION, as_real_array
from pclast_lite.envs.point_maze import (
    DEFAULT_MAX_EPISODE_STEPS,
    REWARD_TYPES,
    SUCCESS_DISTANCE,
    dense_level,
    goal_reward,
)

RENDER_SCALE = 4
"""``render()`` upsamples the observation by this factor (336 × 336)."""


class ArmReachEnv(gym.Env):
    """Move the arm's end-effector to the goal pose's; see the module docstring for the rules."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        reward_type: str = "sparse",
        max_episode_steps: int = DEFAULT_MAX_EPISODE_STEPS,
        render_mode: str | None = None,
        obstacles: tuple[tuple[float, float, float, float], ...] = (),
    ) -> None:
        """Build the environment; ``obstacles`` are boxes on the table (see :class:`PlanarArm`)."""
        if reward_type not in REWARD_TYPES:
            raise ValueError(f"reward_type must be one of {REWARD_TYPES}; got {reward_type!r}")
        if not isinstance(max_episode_steps, int) or max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be a positive int; got {max_episode_steps!r}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or 'rgb_array'; got {render_mode!r}")
        self.arm = PlanarArm(obstacles)
        self.reward_type = reward_type
        self.max_episode_steps = max_episode_steps
        self.render_mode = render_mode
        image = spaces.Box(0, 255, shape=(3, IMAGE_SIZE, IMAGE_SIZE), dtype=np.uint8)
        point = spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = spaces.Dict(
            {"observation": image, "achieved_goal": point, "desired_goal": point}
        )
        self.action_space = spaces.Box(-MAX_ACTION, MAX_ACTION, shape=(2,), dtype=np.float32)
        self._set_pose(np.array([np.pi / 2, 0.0, 0.0]))
        self._set_goal(self._pose.copy())
        self._steps = 0
        self._dense_level = 0

    @property
    def pose(self) -> np.ndarray:
        """The joint angles ``(3,)`` (a copy)."""
        return self._pose.copy()

    def _set_pose(self, pose: np.ndarray) -> None:
        # The end-effector is read several times a step; compute it once per pose.
        self._pose = pose
        self._position = end_effector(pose)

    def _set_goal(self, pose: np.ndarray) -> None:
        self._goal_pose = pose
        self._goal = end_effector(pose)

    @property
    def position(self) -> np.ndarray:
        """The end-effector position ``(2,)`` (a copy)."""
        return self._position.copy()

    @property
    def goal_pose(self) -> np.ndarray:
        """The goal's joint angles ``(3,)`` (a copy)."""
        return self._goal_pose.copy()

    @property
    def goal(self) -> np.ndarray:
        """The goal's end-effector position ``(2,)`` (a copy)."""
        return self._goal.copy()

    @property
    def goal_image(self) -> np.ndarray:
        """The arm drawn in the goal pose, ``(3, 84, 84)``."""
        return render_arm(self.arm, self._goal_pose)[0]

    def _check_pose(self, value: Any, what: str) -> np.ndarray:
        pose = as_real_array(value, (3,), f"{what} pose (q1, q2, q3)")
        if not self.arm.is_valid(pose):
            raise ValueError(
                f"{what} pose {tuple(pose.tolist())} is not valid: joints within limits, the "
                "end-effector on the table and no link touching another or an obstacle"
            )
        return pose

    def _observe(self) -> dict[str, np.ndarray]:
        return {
            "observation": render_arm(self.arm, self._pose)[0],
            "achieved_goal": self._position.astype(np.float32),
            "desired_goal": self._goal.astype(np.float32),
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode; ``options`` may fix ``start`` and/or ``goal`` as poses."""
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"start", "goal"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; accepted: start, goal")
        if "start" in options:
            self._set_pose(self._check_pose(options["start"], "start"))
        else:
            self._set_pose(self.arm.sample_valid(self.np_random, 1)[0])
        if "goal" in options:
            self._set_goal(self._check_pose(options["goal"], "goal"))
        else:
            # A goal inside the success radius would end the episode before it starts.
            goal = self.arm.sample_valid(self.np_random, 1)[0]
            while np.linalg.norm(end_effector(goal) - self._position) < SUCCESS_DISTANCE:
                goal = self.arm.sample_valid(self.np_random, 1)[0]
            self._set_goal(goal)
        self._steps = 0
        self._dense_level = 0
        distance = float(np.linalg.norm(self.position - self.goal))
        info = {"distance": distance, "is_success": distance < SUCCESS_DISTANCE}
        info["goal_image"] = self.goal_image
        return self._observe(), info

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Move the end-effector by ``action`` (clipped to ``[-0.2, 0.2]``); Gymnasium's 5-tuple."""
        a = np.clip(as_real_array(action, (2,), "action (dx, dy)"), -MAX_ACTION, MAX_ACTION)
        # The pose is always valid here, so the checked PlanarArm.step is not needed.
        self._set_pose(np.array(self.arm._step(self._pose.tolist(), float(a[0]), float(a[1]))))
        self._steps += 1
        info = {"dense_level_before": self._dense_level}
        position, goal = self._position, self._goal
        reward = float(self.compute_reward(position, goal, info))
        distance = float(np.linalg.norm(position - goal))
        self._dense_level = dense_level(self._dense_level, distance)
        terminated = distance < SUCCESS_DISTANCE
        truncated = self._steps >= self.max_episode_steps and not terminated
        info.update(distance=distance, is_success=terminated)
        return self._observe(), reward, terminated, truncated, info

    def compute_reward(self, achieved_goal: Any, desired_goal: Any, info: Any) -> np.ndarray:
        """Vectorised reward for end-effector goals ``(..., 2)``, as HER calls it."""
        return goal_reward(achieved_goal, desired_goal, info, self.reward_type)

    def render(self) -> np.ndarray | None:
        """The observation upsampled to 336 × 336, channels last, with the goal's end-effector."""
        if self.render_mode != "rgb_array":
            return None
        frame = render_arm(self.arm, self._pose)[0].transpose(1, 2, 0)
        frame = np.repeat(np.repeat(frame, RENDER_SCALE, axis=0), RENDER_SCALE, axis=1)
        gx, gy = self.goal * IMAGE_SIZE * RENDER_SCALE
        rows, cols = np.mgrid[: frame.shape[0], : frame.shape[1]]
        ring = np.abs(np.hypot(cols + 0.5 - gx, frame.shape[0] - rows - 0.5 - gy) - 10) < 1.5
        frame[ring] = (220, 40, 40)
        return frame
