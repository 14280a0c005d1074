"""A trained baseline policy as a harness :class:`~pclast_lite.harness.Agent`, and learning curves.

The harness runs any object with ``reset(goal_image)`` and ``act(observation)``, so a baseline
is scored on the same pairs, with the same budget and success rule, as the planners. Learning
curves use a second, smaller set of pairs (another seed), so that the final score is never
measured on pairs a curve has seen.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import Logger

from pclast_lite.baselines.features import image_index
from pclast_lite.config import EvalConfig
from pclast_lite.envs.maze import MAX_ACTION, Maze
from pclast_lite.harness import EvaluationSet, evaluate, evaluation_set
from pclast_lite.progress import progress_bar

CURVE_PAIRS = 20
"""Start/goal pairs of each learning-curve evaluation."""

Policy = Callable[[int, int], np.ndarray]
"""A deterministic policy: (current pixel, goal pixel) -> action in ``[-1, 1]²``."""


class PolicyAgent:
    """Runs a trained ``policy`` in the harness: a :class:`~pclast_lite.harness.Agent`."""

    def __init__(self, policy: Policy) -> None:
        self.policy = policy
        self._goal: int | None = None

    def reset(self, goal_image: np.ndarray) -> None:
        """Start an episode towards the goal observation ``(1, 100, 100)``."""
        self._goal = int(image_index(goal_image)[0])

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The action ``(2,)`` in ``[-0.2, 0.2]²`` for the observation image ``(1, 100, 100)``."""
        if self._goal is None:
            raise RuntimeError("call reset(goal_image) before act()")
        action = np.asarray(self.policy(int(image_index(observation)[0]), self._goal), np.float64)
        return np.clip(action.reshape(2), -1.0, 1.0) * MAX_ACTION


def curve_pairs(maze: Maze, eval_config: EvalConfig) -> EvaluationSet:
    """The learning-curve pairs: :data:`CURVE_PAIRS` pairs drawn with the next pair seed."""
    config = replace(eval_config, pairs=CURVE_PAIRS, pair_seed=eval_config.pair_seed + 1)
    return evaluation_set(maze, config)


@dataclass
class LearningCurve:
    """Success rate (%) on the curve pairs against training progress (steps or updates)."""

    steps: list[int] = field(default_factory=list)
    success_rate: list[float] = field(default_factory=list)

    def record(self, steps: int, policy: Policy, pairs: EvaluationSet) -> None:
        """Evaluate ``policy`` on ``pairs`` and append the point."""
        _, summary = evaluate(PolicyAgent(policy), pairs)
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
        pairs: EvaluationSet,
        make_policy: Callable[[BaseAlgorithm], Policy],
    ) -> None:
        super().__init__()
        self.marks = sorted(marks)
        self.curve = curve
        self.pairs = pairs
        self.make_policy = make_policy

    def _on_step(self) -> bool:
        while self.marks and self.num_timesteps >= self.marks[0]:
            self.marks.pop(0)
            self.curve.record(self.num_timesteps, self.make_policy(self.model), self.pairs)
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
