"""A trained baseline policy as a harness :class:`~pclast_lite.evaluation.harness.Agent`, and
learning curves.

The harness runs any object with ``reset(goal_image)`` and ``act(observation)``, so a baseline
is scored on the same pairs, with the same budget and success rule, as the planners. A policy
sees the current and the goal observation as its learner saw them in training: pixel indices
on a maze, feature vectors on the arm (:mod:`pclast_lite.baselines.arm`); :class:`PolicyAgent`'s
``observe`` turns harness images into them. Learning curves use a second, smaller set of pairs
(another seed), so that the final score is never measured on pairs a curve has seen.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import Logger

from pclast_lite.baselines.features import image_index
from pclast_lite.core.config.planning import EvalConfig
from pclast_lite.core.progress import progress_bar
from pclast_lite.envs.maze import MAX_ACTION, Maze
from pclast_lite.evaluation.harness import EnvFactory, EvaluationSet, evaluate, evaluation_set

CURVE_PAIRS = 20
"""Start/goal pairs of each learning-curve evaluation."""

Policy = Callable[[Any, Any], np.ndarray]
"""A deterministic policy: (current, goal) -> action in ``[-1, 1]²``; current and goal are pixel
indices on a maze, feature vectors ``(d,)`` on the arm."""

Observe = Callable[[np.ndarray], Any]
"""What a policy sees of a batch of observation images ``(n, C, H, W)``: one entry per image
(the mazes': :func:`~pclast_lite.baselines.features.image_index`, the lit pixel)."""


class PolicyAgent:
    """Runs a trained ``policy`` in the harness: a :class:`~pclast_lite.evaluation.harness.Agent`.

    ``observe`` turns the harness's images into what the policy reads (default: the pixel
    index of a maze's one-hot image).
    """

    def __init__(self, policy: Policy, observe: Observe = image_index) -> None:
        self.policy = policy
        self.observe = observe
        self._goal: Any = None

    def _seen(self, image: np.ndarray) -> Any:
        value = self.observe(np.asarray(image)[None])[0]
        return int(value) if np.ndim(value) == 0 else value

    def reset(self, goal_image: np.ndarray) -> None:
        """Start an episode towards the goal observation (a maze's ``(1, 100, 100)``, the arm's
        ``(3, 84, 84)``)."""
        self._goal = self._seen(goal_image)

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The action ``(2,)`` in ``[-0.2, 0.2]²`` for one observation image."""
        if self._goal is None:
            raise RuntimeError("call reset(goal_image) before act()")
        action = np.asarray(self.policy(self._seen(observation), self._goal), np.float64)
        return np.clip(action.reshape(2), -1.0, 1.0) * MAX_ACTION


@dataclass(frozen=True)
class Scorer:
    """Scores a policy with the harness: :class:`PolicyAgent` ``(policy, observe)`` on ``pairs``,
    each episode in the environment ``make_env`` builds (default: the point maze)."""

    pairs: EvaluationSet
    """The start/goal pairs."""

    observe: Observe = image_index
    """What the policy sees of an image."""

    make_env: EnvFactory | None = None
    """The harness's environment factory (``None``: the maze's :class:`PointMazeEnv`)."""

    def __call__(self, policy: Policy) -> dict[str, float]:
        """The harness's summary of ``policy`` on the pairs."""
        return evaluate(PolicyAgent(policy, self.observe), self.pairs, self.make_env)[1]


def curve_pairs(maze: Maze, eval_config: EvalConfig) -> EvaluationSet:
    """The learning-curve pairs: :data:`CURVE_PAIRS` pairs drawn with the next pair seed."""
    config = replace(eval_config, pairs=CURVE_PAIRS, pair_seed=eval_config.pair_seed + 1)
    return evaluation_set(maze, config)


@dataclass
class LearningCurve:
    """Success rate (%) on the curve pairs against training progress (steps or updates)."""

    steps: list[int] = field(default_factory=list)
    success_rate: list[float] = field(default_factory=list)

    def record(self, steps: int, policy: Policy, score: Scorer) -> None:
        """Score ``policy`` (a :class:`Scorer` on the curve's pairs) and append the point."""
        summary = score(policy)
        self.steps.append(int(steps))
        self.success_rate.append(summary["success_rate"])

    def to_dict(self) -> dict[str, list]:
        """JSON-ready form."""
        return {"steps": list(self.steps), "success_rate": list(self.success_rate)}


def checkpoints(total: int, points: int) -> list[int]:
    """``points`` evenly spaced progress marks ending at ``total`` (e.g. 4 of 100: 25 ... 100)."""
    if points < 1 or total < 1:
        raise ValueError(f"total and points must be positive; got {total}, {points}")
    return sorted({max(1, round(total * (i + 1) / points)) for i in range(points)})


class CurveCallback(BaseCallback):
    """stable-baselines3 callback: a curve point each time training passes the next mark."""

    def __init__(
        self,
        marks: list[int],
        curve: LearningCurve,
        score: Scorer,
        make_policy: Callable[[BaseAlgorithm], Policy],
    ) -> None:
        super().__init__()
        self.marks = sorted(marks)
        self.curve = curve
        self.score = score
        self.make_policy = make_policy

    def _on_step(self) -> bool:
        while self.marks and self.num_timesteps >= self.marks[0]:
            self.marks.pop(0)
            self.curve.record(self.num_timesteps, self.make_policy(self.model), self.score)
        return True


class ProgressCallback(BaseCallback):
    """stable-baselines3 callback: a progress bar over environment steps (none when quiet)."""

    def __init__(self, total: int, desc: str) -> None:
        super().__init__()
        self.total = total
        self.desc = desc

    def _on_training_start(self) -> None:
        self.bar = progress_bar(self.total, self.desc)

    def _on_step(self) -> bool:
        self.bar.update(self.num_timesteps - self.bar.n)
        return True

    def _on_training_end(self) -> None:
        self.bar.close()


def learn(model: BaseAlgorithm, total: int, curve: CurveCallback, desc: str) -> None:
    """``model.learn(total)`` with the curve callback and a progress bar, writing no log files.

    stable-baselines3's default logger makes an empty ``<tmp>/SB3-<date>`` folder at every
    call; a logger with no outputs makes none.
    """
    model.set_logger(Logger(folder=None, output_formats=[]))
    model.learn(
        total_timesteps=total, callback=CallbackList([curve, ProgressCallback(total, desc)])
    )
