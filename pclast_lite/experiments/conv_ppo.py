"""PPO on images with a convolutional encoder, as a resumable grid beside Table 1's PPO rows.

Table 1's image rows read the image through one learned linear layer and reach 0 % on the arm
(results/table1/). The paper's PPO reads images with a convolutional network, so each
:class:`ConvPPORun` trains :func:`~pclast_lite.baselines.conv_ppo.fit_conv_ppo` (stable-baselines3's
``NatureCNN``) with one reward on one environment and seed, for a budget of environment steps
that is part of the run's identity, and scores it with the harness on Table 1's pairs. The runner
writes ``<run-id>.json`` into ``results/06_conv_ppo/``; ``python -m pclast_lite conv-ppo run``
trains every run without a current record, ``... status`` counts them.

One environment step costs about 15 ms on one core here (the CNN's forward pass and PPO's
updates on 84 × 84 or 100 × 100 images), so the paper's 1M image steps would take about 4 hours
per run: :data:`STEPS` is the budget of the representation rows instead (the paper's 100K).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from pclast_lite.baselines.agent import Scorer, curve_pairs
from pclast_lite.baselines.arm import curve_pairs as arm_curve_pairs
from pclast_lite.baselines.conv_ppo import (
    ArmImagePairEnv,
    MazeImagePairEnv,
    fit_conv_ppo,
    image_observer,
)
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.outputs import results_dir
from pclast_lite.core.seeding import seed_everything
from pclast_lite.data.arm import ArmDataset
from pclast_lite.data.maze import TransitionDataset
from pclast_lite.evaluation.harness import arm_env, arm_pairs, evaluation_set
from pclast_lite.experiments.cli import ARM, TABLE1_ENVIRONMENTS
from pclast_lite.experiments.runner import check_maze_and_seed
from pclast_lite.experiments.table1 import Run, run_config

STEPS = 100_000
"""The grid's budget of environment steps per run (see the module docstring)."""

REWARDS = ("dense", "sparse")
"""The rewards of Table 1's PPO rows."""

ENVIRONMENTS = (ARM, "hallway")
"""Where the grid runs: the arm, whose image rows the paper reports at 86 / 68 %, and the maze of
Table 1's first column."""

FOLDER = "06_conv_ppo"
"""The records' folder under the profile's ``results/``."""


@dataclass(frozen=True)
class ConvPPORun:
    """PPO with the convolutional encoder on one environment, reward, seed and budget."""

    headline_metric: ClassVar[str] = "success_rate"

    environment: str
    """:data:`ARM` or a preset maze."""

    reward: str
    """``dense`` or ``sparse``."""

    seed: int = 0
    """Seed of PPO (and of the walk's environment, as in Table 1)."""

    steps: int = STEPS
    """Environment steps of training."""

    def __post_init__(self) -> None:
        check_maze_and_seed(self.environment, self.seed, TABLE1_ENVIRONMENTS)
        if self.reward not in REWARDS:
            raise ValueError(f"reward must be one of {REWARDS}; got {self.reward!r}")
        if not isinstance(self.steps, int) or isinstance(self.steps, bool) or self.steps < 1:
            raise ValueError(f"steps must be a positive int; got {self.steps!r}")

    @property
    def run_id(self) -> str:
        """File-name-safe identifier, e.g. ``ppo-cnn-dense-arm-100k-s0``."""
        budget = f"{self.steps // 1000}k" if self.steps % 1000 == 0 else str(self.steps)
        return f"ppo-cnn-{self.reward}-{self.environment}-{budget}-s{self.seed}"

    @property
    def row(self) -> str:
        """The row beside Table 1's: ``PPO, CNN (dense)`` or ``(sparse)``."""
        return f"PPO, CNN ({self.reward})"

    @property
    def walk_key(self) -> str:
        """The environment: Table 1's walk of it."""
        return self.environment

    @property
    def cost_rank(self) -> int:
        """Every run costs about the same per step; the larger budget first."""
        return -self.steps

    @staticmethod
    def folder(settings: Settings) -> Path:
        """``results/06_conv_ppo/`` of ``settings``' profile."""
        return results_dir(settings) / FOLDER

    def table1_twin(self) -> Run:
        """The Table 1 image row of the same environment, reward and seed."""
        return Run("ppo", "image", self.reward, self.environment, self.seed)

    def walk(self, settings: Settings) -> TransitionDataset | ArmDataset:
        """Table 1's walk of the environment: the arm's pairs and obstacles come from it."""
        return self.table1_twin().walk(settings)

    def record_config(self, settings: Settings, dataset_sha256: str) -> dict[str, Any]:
        """Table 1's configuration of the twin image row, with this grid's encoder and budget."""
        config = run_config(self.table1_twin(), settings, dataset_sha256)
        config["encoder"] = "NatureCNN"
        config["steps"] = self.steps
        return config

    def execute(
        self, settings: Settings, dataset: TransitionDataset | ArmDataset
    ) -> dict[str, Any]:
        """Train and score the run: the harness's summary on Table 1's pairs and the curve."""
        seed_everything(self.seed)
        config, arm = settings.ppo, self.environment == ARM
        if arm:
            pairs = arm_pairs(dataset.arm, settings.arm, settings)
            curve_set = arm_curve_pairs(dataset, settings)
            obstacles = dataset.arm.obstacles

            def make_env() -> ArmImagePairEnv:
                return ArmImagePairEnv(self.reward, config.episode_steps, obstacles)

        else:
            pairs = evaluation_set(dataset.maze, settings.eval)
            curve_set = curve_pairs(dataset.maze, settings.eval)

            def make_env() -> MazeImagePairEnv:
                return MazeImagePairEnv(dataset.maze, self.reward, config.episode_steps)

        observe, env = image_observer(arm), arm_env if arm else None
        policy, curve, env_steps = fit_conv_ppo(
            make_env, self.steps, config, self.seed, Scorer(curve_set, observe, env)
        )
        summary = Scorer(pairs, observe, env)(policy)
        return {
            "metrics": {**summary, "env_steps": env_steps},
            "curve": curve.to_dict(),
            "curve_unit": "environment steps",
        }


LONGER = (ConvPPORun(ARM, "dense", 0, 3 * STEPS),)
"""Runs trained again with three times the budget: the arm with the dense reward, the paper's
cell furthest from ours at :data:`STEPS` (one core-hour more; the sparse reward's would be
another). Notebook 06 shows both budgets."""


def conv_ppo_runs(
    environments: list[str] | None = None,
    rewards: list[str] | None = None,
    seeds: list[int] | None = None,
    steps: int = STEPS,
) -> list[ConvPPORun]:
    """The grid: :data:`ENVIRONMENTS` × :data:`REWARDS` × ``seeds`` (default: seed 0) at
    ``steps``, optionally restricted."""
    runs = [
        ConvPPORun(environment, reward, seed, steps)
        for environment in (ENVIRONMENTS if environments is None else environments)
        for reward in (REWARDS if rewards is None else rewards)
        for seed in ([0] if seeds is None else seeds)
    ]
    if not runs:
        raise ValueError("the filters select no run; see `python -m pclast_lite conv-ppo -h`")
    return runs


def grid_runs(settings: Settings, args: argparse.Namespace) -> list[ConvPPORun]:
    """The runs that ``python -m pclast_lite conv-ppo``'s filters select: with none given, the
    grid and :data:`LONGER`."""
    del settings  # the grid is the same in every profile
    runs = conv_ppo_runs(args.environments, args.rewards, args.seeds, args.steps)
    unfiltered = not (args.environments or args.rewards or args.seeds) and args.steps == STEPS
    return [*runs, *LONGER] if unfiltered else runs
