"""The goal-reaching task the maze and the arm environments share: rewards, termination, resets.

Both environments follow Gymnasium-Robotics' goal-conditioned interface: a ``Dict`` observation
with ``observation`` (an image), ``achieved_goal`` (the agent's position, or the arm's
end-effector) and ``desired_goal`` (the goal's). The goal as an image, as the paper gives it, is
``goal_image`` and ``info["goal_image"]`` after ``reset``; it is not in the observation so that
hindsight relabelling of ``desired_goal`` cannot leave it stale.

Rewards (paper Appendix), with ``d`` the distance to the goal:

* sparse: 1 when ``d < 0.03``, else 0;
* dense: 1 when ``d < 0.03``; otherwise 0.5 the first time ``d < 0.05`` and 0.25 the first time
  ``d < 0.1`` in the episode, else 0. One step pays one value: a step that enters the 0.05 band
  for the first time pays 0.5 and also uses up the 0.1 band.

The episode terminates when ``d < 0.03`` and is truncated after ``max_episode_steps`` (100 by
default). Actions outside ``[-0.2, 0.2]`` are clipped; a wrong shape, NaN or inf is an error.

:class:`GoalReachEnv` holds these rules once; a subclass says what its state is (a position, a
pose), how one is sampled, checked and moved, and how it is drawn.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded

from pclast_lite.envs.maze import MAX_ACTION, as_real_array

SUCCESS_DISTANCE = 0.03
"""A goal is reached when the distance to it is below this (paper Appendix)."""

DENSE_BANDS = ((0.05, 0.5), (0.1, 0.25))
"""Dense-reward bands ``(distance threshold, reward)`` paid once per episode, inner first."""

DEFAULT_MAX_EPISODE_STEPS = 100
"""Step budget before truncation."""

REWARD_TYPES = ("sparse", "dense")


def _as_level(info: Any, n: int) -> np.ndarray:
    """Per-sample count of dense bands already paid before the step, from ``info`` (0 if absent)."""
    if info is None:
        return np.zeros(n, dtype=np.int64)
    if isinstance(info, dict):
        return np.full(n, int(info.get("dense_level_before", 0)), dtype=np.int64)
    return np.array([int(i.get("dense_level_before", 0)) for i in info], dtype=np.int64)


def goal_reward(achieved_goal: Any, desired_goal: Any, info: Any, reward_type: str) -> np.ndarray:
    """The sparse or dense reward (module docstring) for goals ``(..., 2)``, vectorised.

    For the dense variant the "first time" rule needs ``info["dense_level_before"]`` (a step
    puts it there); without it no band counts as paid, which is the right value only for the
    first visit, so use the sparse variant with hindsight relabelling.
    """
    achieved = np.asarray(achieved_goal, dtype=np.float64)
    desired = np.asarray(desired_goal, dtype=np.float64)
    distance = np.linalg.norm(achieved - desired, axis=-1)
    reward = (distance < SUCCESS_DISTANCE).astype(np.float64)
    if reward_type == "dense":
        flat = distance.reshape(-1)
        level = _as_level(info, flat.size)
        dense = np.where(flat < SUCCESS_DISTANCE, 1.0, 0.0)
        (inner, inner_r), (outer, outer_r) = DENSE_BANDS
        pays_inner = (flat >= SUCCESS_DISTANCE) & (flat < inner) & (level < 2)
        pays_outer = (flat >= inner) & (flat < outer) & (level < 1)
        dense = np.where(pays_inner, inner_r, np.where(pays_outer, outer_r, dense))
        reward = dense.reshape(distance.shape)
    return reward


def dense_level(level: int, distance: float) -> int:
    """The count of dense bands paid after a step that ends ``distance`` from the goal."""
    for band, (threshold, _) in zip((2, 1), DENSE_BANDS, strict=False):
        if distance < threshold:
            level = max(level, band)
    return level


class GoalReachEnv(gym.Env):
    """Reach a goal state seen as an image (module docstring); subclasses define the state.

    A subclass implements :meth:`_sample_state`, :meth:`_check_state`, :meth:`_place`,
    :meth:`_place_goal`, :meth:`_move`, :meth:`_image`, :attr:`goal_image` and ``render``;
    ``_place`` and ``_place_goal`` keep ``_position`` and ``_goal`` (the points the rewards
    measure) in step with the state.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        image_space: spaces.Box,
        reward_type: str,
        max_episode_steps: int,
        render_mode: str | None,
    ) -> None:
        """Check the shared arguments and build the spaces around ``image_space``."""
        if reward_type not in REWARD_TYPES:
            raise ValueError(f"reward_type must be one of {REWARD_TYPES}; got {reward_type!r}")
        if not isinstance(max_episode_steps, int) or max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be a positive int; got {max_episode_steps!r}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or 'rgb_array'; got {render_mode!r}")
        self.reward_type = reward_type
        self.max_episode_steps = max_episode_steps
        self.render_mode = render_mode
        point = spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = spaces.Dict(
            {"observation": image_space, "achieved_goal": point, "desired_goal": point}
        )
        self.action_space = spaces.Box(-MAX_ACTION, MAX_ACTION, shape=(2,), dtype=np.float32)
        self._position = np.full(2, 0.5)
        self._goal = np.full(2, 0.5)
        self._steps = 0
        self._dense_level = 0
        self._needs_reset = True

    # --- what a subclass defines ------------------------------------------------------------

    def _sample_state(self) -> np.ndarray:
        """One valid state drawn with ``self.np_random``."""
        raise NotImplementedError

    def _check_state(self, value: Any, what: str) -> np.ndarray:
        """``value`` as a valid state, or a ValueError naming ``what`` and what is accepted."""
        raise NotImplementedError

    def _place(self, state: np.ndarray) -> None:
        """Put the agent in ``state`` (and set ``_position``)."""
        raise NotImplementedError

    def _place_goal(self, state: np.ndarray) -> None:
        """Make ``state`` the goal (and set ``_goal``)."""
        raise NotImplementedError

    def _move(self, action: np.ndarray) -> None:
        """Apply one clipped action ``(2,)`` from the current (valid) state."""
        raise NotImplementedError

    def _image(self) -> np.ndarray:
        """The observation image of the current state."""
        raise NotImplementedError

    @property
    def goal_image(self) -> np.ndarray:
        """The goal as an observation image."""
        raise NotImplementedError

    # --- the shared rules -------------------------------------------------------------------

    @property
    def position(self) -> np.ndarray:
        """The point the rewards measure: the agent's position or the end-effector (a copy)."""
        return self._position.copy()

    @property
    def goal(self) -> np.ndarray:
        """The goal's point (a copy)."""
        return self._goal.copy()

    def _observe(self) -> dict[str, np.ndarray]:
        return {
            "observation": self._image(),
            "achieved_goal": self._position.astype(np.float32),
            "desired_goal": self._goal.astype(np.float32),
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode; ``options`` may fix ``start`` and/or ``goal`` as states."""
        # Every option is checked before anything changes: a refused reset leaves the episode,
        # the step count and the generator as they were.
        if options is not None and not isinstance(options, dict):
            raise TypeError(f"options must be a dict with keys start and/or goal; got {options!r}")
        options = dict(options or {})
        unknown = set(options) - {"start", "goal"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; accepted: start, goal")
        fixed = {key: self._check_state(value, key) for key, value in options.items()}
        super().reset(seed=seed)
        self._needs_reset = False
        self._place(fixed["start"] if "start" in fixed else self._sample_state())
        if "goal" in fixed:
            self._place_goal(fixed["goal"])
        else:
            # A goal inside the success radius would end the episode before it starts.
            self._place_goal(self._sample_state())
            while np.linalg.norm(self._goal - self._position) < SUCCESS_DISTANCE:
                self._place_goal(self._sample_state())
        self._steps = 0
        self._dense_level = 0
        distance = float(np.linalg.norm(self._position - self._goal))
        info = {"distance": distance, "is_success": distance < SUCCESS_DISTANCE}
        info["goal_image"] = self.goal_image
        return self._observe(), info

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Apply ``action`` (clipped to ``[-0.2, 0.2]``) and return Gymnasium's 5-tuple."""
        a = self._check_action(action)
        self._move(a)
        self._steps += 1
        info = {"dense_level_before": self._dense_level}
        reward = float(self.compute_reward(self._position, self._goal, info))
        distance = float(np.linalg.norm(self._position - self._goal))
        self._dense_level = dense_level(self._dense_level, distance)
        terminated = distance < SUCCESS_DISTANCE
        truncated = self._steps >= self.max_episode_steps and not terminated
        info.update(distance=distance, is_success=terminated)
        return self._observe(), reward, terminated, truncated, info

    def _check_action(self, action: Any) -> np.ndarray:
        """``action`` clipped to ``[-0.2, 0.2]²``, after checking that an episode is under way and
        that the action is a finite real pair (a ValueError otherwise; nothing changes)."""
        if self._needs_reset:
            raise ResetNeeded("call reset() before step(): the environment has no episode yet")
        return np.clip(as_real_array(action, (2,), "action (dx, dy)"), -MAX_ACTION, MAX_ACTION)

    def compute_reward(self, achieved_goal: Any, desired_goal: Any, info: Any) -> np.ndarray:
        """Vectorised reward for goals ``(..., 2)``, as stable-baselines3's HER calls it
        (:func:`goal_reward` with this environment's reward type)."""
        return goal_reward(achieved_goal, desired_goal, info, self.reward_type)
