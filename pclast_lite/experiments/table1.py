"""The Table 1 sweep: every model-free baseline row × environment × seed, as a resumable grid.

The environments are the three mazes and the planar arm (``arm``, notebook 08's Sawyer-Reach
stand-in, whose baselines are :mod:`pclast_lite.baselines.arm`'s). Each :class:`Run` is a
:class:`~pclast_lite.experiments.runner.RunSpec`: it trains one baseline, scores it with the
harness (same pairs, budget and success rule as the planners), and the runner writes its record
``<run-id>.json`` into :func:`results_folder` (``results/table1/`` in the default profile).

``python -m pclast_lite table1 --profile full --jobs 2`` runs the whole grid; options pick a
subset (``--methods``, ``--representations``, ``--rewards``, ``--mazes``, ``--seeds``) and
``python -m pclast_lite table1 --status`` summarises the records (done, failed, missing per row)
without loading or training anything.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from pclast_lite.baselines.agent import Scorer, curve_pairs
from pclast_lite.baselines.arm import train_arm_baseline
from pclast_lite.baselines.cql import train_cql
from pclast_lite.baselines.features import PRETRAINED, representation_table
from pclast_lite.baselines.ppo import ppo_steps, train_ppo
from pclast_lite.baselines.rig import train_rig
from pclast_lite.baselines.vae import train_vae
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.outputs import results_dir
from pclast_lite.core.seeding import seed_everything
from pclast_lite.data.arm import ArmDataset, arm_dataset
from pclast_lite.data.maze import TransitionDataset, get_dataset
from pclast_lite.evaluation.harness import arm_env, arm_pairs, evaluation_set
from pclast_lite.experiments.cli import ARM, TABLE1_ENVIRONMENTS
from pclast_lite.experiments.runner import check_maze_and_seed
from pclast_lite.representation.training import planning_model

TABLE1_ROWS: dict[str, tuple[str, str, str]] = {
    "PPO (dense)": ("ppo", "image", "dense"),
    "PPO + ACRO (dense)": ("ppo", "acro", "dense"),
    "PPO + PCLaSt (dense)": ("ppo", "pclast", "dense"),
    "PPO (sparse)": ("ppo", "image", "sparse"),
    "PPO + ACRO (sparse)": ("ppo", "acro", "sparse"),
    "PPO + PCLaSt (sparse)": ("ppo", "pclast", "sparse"),
    "CQL (sparse)": ("cql", "image", "sparse"),
    "CQL + ACRO (sparse)": ("cql", "acro", "sparse"),
    "CQL + PCLaSt (sparse)": ("cql", "pclast", "sparse"),
    "RIG": ("rig", "vae", "none"),
    "RIG + ACRO": ("rig", "acro", "none"),
    "RIG + PCLaSt": ("rig", "pclast", "none"),
}
"""The model-free rows of paper Table 1: name -> (method, representation, reward)."""

# Longest runs first, so that the workers finish at about the same time.
_COST_RANK = {("ppo", "image"): 0, ("rig", "vae"): 1, ("rig", "acro"): 1, ("rig", "pclast"): 1}


@dataclass(frozen=True)
class Run:
    """One cell of the grid: a Table 1 row on one maze with one seed."""

    headline_metric: ClassVar[str] = "success_rate"

    method: str
    """``ppo``, ``cql`` or ``rig``."""

    representation: str
    """``image``, ``acro``, ``pclast`` or (RIG only) ``vae``."""

    reward: str
    """``dense``, ``sparse`` or (RIG) ``none``."""

    maze: str
    """Where it trains: a preset maze (``hallway``, ``rooms``, ``spiral``) or :data:`ARM`."""

    seed: int
    """Seed of the baseline; the ACRO/PCLaSt representation is the model of the same seed."""

    def __post_init__(self) -> None:
        row = (self.method, self.representation, self.reward)
        if row not in TABLE1_ROWS.values():
            accepted = sorted(set(TABLE1_ROWS.values()))
            raise ValueError(
                f"(method, representation, reward) {row} is not a Table 1 row; accepted: {accepted}"
            )
        check_maze_and_seed(self.maze, self.seed, TABLE1_ENVIRONMENTS)

    @property
    def run_id(self) -> str:
        """File-name-safe identifier, e.g. ``ppo-pclast-dense-hallway-s0``."""
        return f"{self.method}-{self.representation}-{self.reward}-{self.maze}-s{self.seed}"

    @property
    def row(self) -> str:
        """The Table 1 row name."""
        return next(
            k
            for k, v in TABLE1_ROWS.items()
            if v == (self.method, self.representation, self.reward)
        )

    @property
    def walk_key(self) -> str:
        """The maze's walk (or the arm's): every run of a maze trains on it."""
        return self.maze

    @property
    def cost_rank(self) -> int:
        """Smaller runs longer; the sweep starts the longest first."""
        return _COST_RANK.get((self.method, self.representation), 2)

    @staticmethod
    def folder(settings: Settings) -> Path:
        """Where this grid's records live (:func:`results_folder`)."""
        return results_folder(settings)

    def walk(self, settings: Settings) -> TransitionDataset | ArmDataset:
        """The walk the run trains on: its maze's (``settings.planning_data``) or the arm's."""
        if self.maze == ARM:
            return arm_dataset(settings.arm)
        return get_dataset(self.maze, settings.planning_data)

    def record_config(self, settings: Settings, dataset_sha256: str) -> dict[str, Any]:
        """What the run's result depends on (:func:`run_config`)."""
        return run_config(self, settings, dataset_sha256)

    def execute(
        self, settings: Settings, dataset: TransitionDataset | ArmDataset
    ) -> dict[str, Any]:
        """Train and score the run (:func:`execute`)."""
        return execute(self, settings, dataset)


def table1_runs(
    settings: Settings,
    methods: list[str] | None = None,
    representations: list[str] | None = None,
    rewards: list[str] | None = None,
    mazes: list[str] | None = None,
    seeds: list[int] | None = None,
) -> list[Run]:
    """The grid of ``settings``, optionally filtered: its mazes with its training seeds, and the
    arm (:data:`ARM`) with ``settings.arm.baseline_seeds``.

    A filter left at ``None`` keeps everything (``seeds`` then defaults per environment); an
    empty list selects nothing, which is an error.
    """
    chosen_mazes = list((*settings.eval.mazes, ARM) if mazes is None else mazes)

    def seeds_of(maze: str) -> tuple[int, ...]:
        if seeds is not None:
            return tuple(seeds)
        return settings.arm.baseline_seeds if maze == ARM else settings.eval.training_seeds

    runs = [
        Run(method, representation, reward, maze, seed)
        for method, representation, reward in TABLE1_ROWS.values()
        if (methods is None or method in methods)
        and (representations is None or representation in representations)
        and (rewards is None or reward in rewards)
        for maze in chosen_mazes
        for seed in seeds_of(maze)
    ]
    if not runs:
        raise ValueError("the filters select no run; see `python -m pclast_lite table1 --help`")
    return runs


def results_folder(settings: Settings) -> Path:
    """Where the records of ``settings``' profile live: ``<results>/table1``."""
    return results_dir(settings) / "table1"


# Settings of EvalConfig that choose which runs make the grid, not what one run computes.
_GRID_FIELDS = ("training_seeds", "mazes")

# The ArmConfig fields an arm run reads: the walk, the representation model, the pairs.
_ARM_FIELDS = (
    "walk_transitions",
    "seed",
    "obstacles",
    "encoder",
    "train_steps",
    "batch_size",
    "pairs",
)


def run_config(run: Run, settings: Settings, dataset_sha256: str) -> dict[str, Any]:
    """Everything the result of ``run`` depends on, and nothing else.

    ``dataset_sha256`` is the checksum of the run's walk (``settings.planning_data``). A stored
    record with another configuration is stale and reruns. Settings the run does not read stay
    out, so that adding seeds or mazes to the grid, or changing the VAE, keeps the finished runs
    it does not affect.
    """
    method = {"ppo": settings.ppo, "cql": settings.cql, "rig": settings.rig}[run.method].to_dict()
    if run.representation != "vae":
        method = {k: v for k, v in method.items() if not k.startswith("vae_")}
    evaluation = settings.eval.to_dict()
    config: dict[str, Any] = {
        "method": method,
        "eval": {k: v for k, v in evaluation.items() if k not in _GRID_FIELDS},
        "data": settings.planning_data.to_dict(),
        "dataset_sha256": dataset_sha256,
    }
    if run.maze == ARM:
        arm = settings.arm.to_dict()
        config["data"] = {k: arm[k] for k in _ARM_FIELDS}
        if run.representation in PRETRAINED:
            config["representation_model"] = {"model": settings.model.to_dict()}
    elif run.representation in PRETRAINED:
        config["representation_model"] = {
            "model": settings.model.to_dict(),
            "train": settings.planning_train.to_dict(),
        }
    return config


def execute(
    run: Run, settings: Settings, dataset: TransitionDataset | ArmDataset
) -> dict[str, Any]:
    """Train and score ``run`` on its walk: metrics (the harness's summary) and learning curve."""
    if run.maze == ARM:
        return _execute_arm(run, settings, dataset)
    seed_everything(run.seed)
    maze = dataset.maze
    pairs, curve_set = evaluation_set(maze, settings.eval), curve_pairs(maze, settings.eval)
    extra: dict[str, Any] = {}
    if run.representation == "vae":
        table, extra["vae_losses"] = train_vae(dataset, settings.rig, run.seed)
    elif run.representation in PRETRAINED:
        model = planning_model(maze, run.seed, settings, dataset)
        table = representation_table(model, run.representation, maze)
    else:
        table = None
    if run.method == "ppo":
        config = settings.ppo
        policy, curve, extra["env_steps"] = train_ppo(
            maze, table, run.reward, ppo_steps(table, config), config, run.seed, curve_set
        )
        unit = "environment steps"
    elif run.method == "cql":
        policy, curve, extra["losses"] = train_cql(
            dataset, table, settings.cql, run.seed, curve_set
        )
        unit = "gradient steps"
    else:
        assert table is not None, "Run validation admits RIG only with a representation"
        policy, curve = train_rig(maze, table, settings.rig, run.seed, curve_set)
        extra["env_steps"] = settings.rig.env_steps
        unit = "environment steps"
    summary = Scorer(pairs)(policy)
    return {"metrics": {**summary, **extra}, "curve": curve.to_dict(), "curve_unit": unit}


def _execute_arm(run: Run, settings: Settings, dataset: ArmDataset) -> dict[str, Any]:
    policy, inputs, curve, extra = train_arm_baseline(
        run.method, run.representation, run.reward, dataset, settings, run.seed
    )
    pairs = arm_pairs(dataset.arm, settings.arm, settings)
    summary = Scorer(pairs, inputs, arm_env)(policy)
    unit = "gradient steps" if run.method == "cql" else "environment steps"
    return {"metrics": {**summary, **extra}, "curve": curve.to_dict(), "curve_unit": unit}


def grid_runs(settings: Settings, args: argparse.Namespace) -> list[Run]:
    """The runs that ``python -m pclast_lite table1``'s filters select (see
    :mod:`pclast_lite.experiments.cli`)."""
    return table1_runs(
        settings, args.methods, args.representations, args.rewards, args.mazes, args.seeds
    )
