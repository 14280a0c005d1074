"""Notebook 04's study of the refitted δ, as a resumable grid: training lengths and designs.

``python -m pclast_lite forward-study run --profile full`` refits δ on the planning model's
frozen φ (:func:`~pclast_lite.representation.refine.get_refined`) once per variant and measures
it against the true dynamics (:func:`~pclast_lite.representation.refine.forward_errors`);
``... status`` counts the records. The variants are ``Settings.refine`` at each length of
``Settings.forward_study.lengths`` (the ladder, :data:`RESIDUAL`), then three designs at its
``design_steps`` (:data:`DESIGNS`): the Gaussian likelihood of the joint training, a direct mean
instead of a residual, and a two-step rollout loss.

A full-profile refit takes 4 to 40 minutes on one core, so notebook 04 reads the committed
records (:func:`study_errors`) and trains only what has none; records, resumption and failure
isolation are :mod:`pclast_lite.experiments.runner`'s, one
``results/04_forward_study/<run-id>.json`` per variant, maze and seed. A record keeps every array
the notebook draws, so the figures from a record are the figures from the refit itself.
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from pclast_lite.core.config.representation import RefineConfig
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.outputs import results_dir
from pclast_lite.core.seeding import seed_everything
from pclast_lite.data.maze import TransitionDataset, get_dataset
from pclast_lite.experiments.runner import check_maze_and_seed, ok_records
from pclast_lite.representation.refine import ForwardErrors, forward_errors, get_refined

RESIDUAL = "residual"
"""The default design (``Settings.refine``'s, §3.4's squared error on a residual): the ladder."""

DESIGNS: dict[str, dict[str, Any]] = {
    RESIDUAL: {},
    "gaussian-likelihood": {"forward_loss": "nll"},
    "direct-mean": {"forward_residual": False},
    "two-step-rollout": {"forward_horizon": 2},
}
"""Design name -> the :class:`~pclast_lite.core.config.refine.RefineConfig` fields it changes."""

DESIGN_LABELS = {
    "gaussian-likelihood": "Gaussian likelihood",
    "direct-mean": "direct mean",
    "two-step-rollout": "two-step rollout loss",
}
"""How notebook 04 names each design other than :data:`RESIDUAL` (whose label is its length)."""

ARRAYS = ("open_loop", "probe_floor", "no_motion", "wall_predicted", "wall_true")
"""The :class:`~pclast_lite.representation.refine.ForwardErrors` arrays a record keeps."""


@dataclass(frozen=True)
class ForwardStudyRun:
    """One refit of the study: one design at one length, on one maze's planning model."""

    headline_metric: ClassVar[str] = "one_step_px"

    design: str
    """One of :data:`DESIGNS`."""

    steps: int
    """Refitting steps (``RefineConfig.forward_steps``)."""

    maze: str
    """Preset maze name."""

    seed: int
    """Training seed of the planning model (and seed of the refit's measurement)."""

    def __post_init__(self) -> None:
        if self.design not in DESIGNS:
            raise ValueError(f"design must be one of {list(DESIGNS)}; got {self.design!r}")
        if isinstance(self.steps, bool) or not isinstance(self.steps, int) or self.steps < 1:
            raise ValueError(f"steps must be a positive int; got {self.steps!r}")
        check_maze_and_seed(self.maze, self.seed)

    @property
    def run_id(self) -> str:
        """File-name-safe identifier, e.g. ``direct-mean-20000-hallway-s0``."""
        return f"{self.design}-{self.steps}-{self.maze}-s{self.seed}"

    @property
    def row(self) -> str:
        """The design and length, e.g. ``residual 5000``."""
        return f"{self.design} {self.steps}"

    @property
    def walk_key(self) -> str:
        """The maze's walk: every run of a maze refits on it."""
        return self.maze

    @property
    def cost_rank(self) -> int:
        """Smaller runs longer: the longest refit starts first."""
        return -self.steps

    @staticmethod
    def folder(settings: Settings) -> Path:
        """Where the records live: ``<results>/04_forward_study``."""
        return results_dir(settings) / "04_forward_study"

    def walk(self, settings: Settings) -> TransitionDataset:
        """The planning models' walk of the run's maze (``settings.planning_data``)."""
        return get_dataset(self.maze, settings.planning_data)

    def refine_config(self, settings: Settings) -> RefineConfig:
        """``settings.refine`` with the run's length and design."""
        changes = DESIGNS[self.design]
        return dataclasses.replace(settings.refine, forward_steps=self.steps, **changes)

    def label(self, settings: Settings) -> str:
        """Notebook 04's name of the variant: ``5000 steps``, ``20000 steps (default)``, or the
        design's (:data:`DESIGN_LABELS`)."""
        if self.design != RESIDUAL:
            return DESIGN_LABELS[self.design]
        default = " (default)" if self.refine_config(settings) == settings.refine else ""
        return f"{self.steps} steps{default}"

    def record_config(self, settings: Settings, dataset_sha256: str) -> dict[str, Any]:
        """The planning model and the variant's refit."""
        return {
            "model": settings.model.to_dict(),
            "train": settings.planning_train_for(self.seed).to_dict(),
            "data": settings.planning_data.to_dict(),
            "dataset_sha256": dataset_sha256,
            "refine": self.refine_config(settings).to_dict(),
        }

    def execute(self, settings: Settings, dataset: TransitionDataset) -> dict[str, Any]:
        """Refit δ (or load it, shipped or cached) and measure it: the record's metrics are
        :func:`error_metrics` and the refit's minutes."""
        seed_everything(self.seed)
        variant = dataclasses.replace(settings, refine=self.refine_config(settings))
        model, networks = get_refined(self.maze, self.seed, variant, dataset)
        errors = forward_errors(
            model, networks.forward_model, dataset, np.random.default_rng(self.seed)
        )
        minutes = networks.log["forward"][-1]["seconds"] / 60
        return {"metrics": {**error_metrics(errors), "training_minutes": minutes}}


def error_metrics(errors: ForwardErrors) -> dict[str, Any]:
    """A record's metrics of ``errors``: the headline numbers (px) and every array
    (:data:`ARRAYS`), from which :func:`errors_from_metrics` rebuilds them."""
    return {
        "one_step_px": float(errors.open_loop[0]),
        "ten_step_px": float(errors.open_loop[-1]),
        "wall_error_px": errors.wall_error,
        **{name: getattr(errors, name).tolist() for name in ARRAYS},
    }


def errors_from_metrics(metrics: dict[str, Any]) -> ForwardErrors:
    """The :class:`~pclast_lite.representation.refine.ForwardErrors` a record measured."""
    return ForwardErrors(**{name: np.asarray(metrics[name], dtype=float) for name in ARRAYS})


def forward_study_runs(
    settings: Settings, mazes: list[str] | None = None, seeds: list[int] | None = None
) -> list[ForwardStudyRun]:
    """The study's runs in notebook 04's order (the ladder of lengths, then the designs) on
    ``mazes`` (default: the first of ``settings.eval.mazes``, the notebook's) and ``seeds``
    (default: the first training seed)."""
    study = settings.forward_study
    variants = [(RESIDUAL, n) for n in study.lengths]
    variants += [(design, study.design_steps) for design in DESIGNS if design != RESIDUAL]
    runs = [
        ForwardStudyRun(design, steps, maze, seed)
        for maze in (settings.eval.mazes[:1] if mazes is None else mazes)
        for seed in (settings.eval.training_seeds[:1] if seeds is None else seeds)
        for design, steps in variants
    ]
    if not runs:
        raise ValueError("the filters select no run; see `python -m pclast_lite forward-study -h`")
    return runs


def study_errors(
    maze: str, seed: int, settings: Settings
) -> tuple[dict[str, ForwardErrors], dict[str, float]]:
    """Every variant's errors and refitting minutes by its label (:meth:`ForwardStudyRun.label`),
    from the grid's records: a variant without a current record is refitted first
    (:func:`~pclast_lite.experiments.runner.ok_records`)."""
    runs = forward_study_runs(settings, [maze], [seed])
    records = ok_records(runs, settings)
    labels = [run.label(settings) for run in runs]
    errors = {
        label: errors_from_metrics(r["metrics"]) for label, r in zip(labels, records, strict=True)
    }
    minutes = {
        label: r["metrics"]["training_minutes"] for label, r in zip(labels, records, strict=True)
    }
    return errors, minutes


def grid_runs(settings: Settings, args: argparse.Namespace) -> list[ForwardStudyRun]:
    """The runs that ``python -m pclast_lite forward-study``'s filters select (see
    :mod:`pclast_lite.experiments.cli`)."""
    return forward_study_runs(settings, args.mazes, args.seeds)
