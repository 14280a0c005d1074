"""Goal-conditioned Gymnasium environment of the planar arm: reach a goal pose seen as an image.

The observation is a ``Dict`` as for the mazes: ``observation`` (the RGB image ``(3, 84, 84)``,
``uint8``), ``achieved_goal`` (the end-effector position) and ``desired_goal`` (the goal pose's
end-effector position). The goal as an image, as the paper gives it, is
:attr:`ArmReachEnv.goal_image` and ``info["goal_image"]`` after ``reset``: the arm drawn in the
goal pose. Rewards, the success radius (0.03 in table units), the dense bands, termination and
truncation are the shared goal-reaching rules (:mod:`pclast_lite.envs.goal_reach`), measured
at the end-effector. ``reset`` draws the start and goal poses with
:meth:`~pclast_lite.envs.arm.PlanarArm.sample_valid`, in the arm's resolved posture; ``options``
may fix either as a pose ``(q1, q2, q3)``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from pclast_lite.envs.arm import IMAGE_SIZE, PlanarArm
from pclast_lite.envs.arm_kinematics import _joint_points, end_effector
from pclast_lite.envs.arm_render import _render_joints, render_arm
from pclast_lite.envs.goal_reach import DEFAULT_MAX_EPISODE_STEPS, GoalReachEnv
from pclast_lite.envs.maze import as_real_array

RENDER_SCALE = 4
"""``render()`` upsamples the observation by this factor (336 × 336)."""


class ArmReachEnv(GoalReachEnv):
    """Move the arm's end-effector to the goal pose's; see the module docstring for the rules."""

    def __init__(
        self,
        reward_type: str = "sparse",
        max_episode_steps: int = DEFAULT_MAX_EPISODE_STEPS,
        render_mode: str | None = None,
        obstacles: tuple[tuple[float, float, float, float], ...] = (),
    ) -> None:
        """Build the environment; ``obstacles`` are boxes on the table (see :class:`PlanarArm`)."""
        self.arm = PlanarArm(obstacles)
        image = spaces.Box(0, 255, shape=(3, IMAGE_SIZE, IMAGE_SIZE), dtype=np.uint8)
        super().__init__(image, reward_type, max_episode_steps, render_mode)
        # A placeholder until reset: a valid resolved pose whatever the obstacles.
        self._place(self.arm.sample_valid(np.random.default_rng(0), 1)[0])
        self._place_goal(self._pose.copy())

    @property
    def pose(self) -> np.ndarray:
        """The joint angles ``(3,)`` (a copy)."""
        return self._pose.copy()

    @property
    def goal_pose(self) -> np.ndarray:
        """The goal's joint angles ``(3,)`` (a copy)."""
        return self._goal_pose.copy()

    @property
    def goal_image(self) -> np.ndarray:
        """The arm drawn in the goal pose, ``(3, 84, 84)``."""
        return render_arm(self.arm, self._goal_pose)[0]

    def _sample_state(self) -> np.ndarray:
        return self.arm.sample_valid(self.np_random, 1)[0]

    def _check_state(self, value: Any, what: str) -> np.ndarray:
        pose = as_real_array(value, (3,), f"{what} pose (q1, q2, q3)")
        if not self.arm.is_valid(pose):
            raise ValueError(
                f"{what} pose {tuple(pose.tolist())} is not valid: joints within limits, the "
                "end-effector on the table and no link touching another or an obstacle"
            )
        return pose

    def _place(self, state: np.ndarray) -> None:
        # The end-effector is read several times a step; compute it once per pose, in plain
        # floats (one pose: numpy's per-call overhead would dominate).
        self._pose = state
        self._joints = np.array(_joint_points(state.tolist()))[None, :, :2]
        self._position = self._joints[0, -1].copy()

    def _place_goal(self, state: np.ndarray) -> None:
        self._goal_pose = state
        self._goal = end_effector(state)

    def _move(self, action: np.ndarray) -> None:
        # The pose is always valid here, so the checked PlanarArm.step is not needed.
        self._place(
            np.array(self.arm._step(self._pose.tolist(), float(action[0]), float(action[1])))
        )

    def _image(self) -> np.ndarray:
        return _render_joints(self.arm, self._joints)[0]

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
