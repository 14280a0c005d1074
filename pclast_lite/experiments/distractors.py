"""Why the distractors stay, measured (issue 34): ACRO's and PCLaSt's φ, trained on notebook 07's
exogenous-noise walk as today and with each remedy of :data:`VARIANTS`, probed for the agent and
the first distractor, with the norms of φ's first layer per pixel group
(:mod:`pclast_lite.experiments.first_layer`) at initialisation, during and after training.

``python -m pclast_lite distractors run`` trains and measures every variant (of ``--variants``,
for ``--seeds``) that has no current record; ``... status`` counts the records without building
anything. Each :class:`DistractorRun` is a :class:`~pclast_lite.experiments.runner.RunSpec`:
records, resumption and failure isolation are the runner's, and each variant and seed writes
``<variant>-s<seed>.json`` into ``results/07_distractors/`` (under ``results/<profile>/`` outside
the full profile).

The probes are notebook 07's (:func:`~pclast_lite.experiments.exo_study.probe_errors`: the agent
and the first distractor, against chance); ACRO is φ, PCLaSt ψ∘φ of the same model.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from pclast_lite.core.config.representation import ProbeConfig
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.config.studies import DISTRACTOR_VARIANTS as VARIANTS
from pclast_lite.core.config.studies import ExoConfig
from pclast_lite.core.outputs import results_dir
from pclast_lite.data.exo import ExoDataset, get_exo_dataset
from pclast_lite.evaluation.harness import mean_and_standard_error
from pclast_lite.experiments.exo_study import probe_errors
from pclast_lite.experiments.first_layer import (
    first_layer_norms,
    group_pixel_norms,
    norm_ratios,
    walk_groups,
)
from pclast_lite.experiments.runner import check_seed, ok_records
from pclast_lite.representation.networks import PclastModel
from pclast_lite.representation.registry import inverse_model_configs, model_representation
from pclast_lite.representation.training import get_trained, initial_model

REPRESENTATIONS = ("acro", "pclast")
"""The representations probed: φ and ψ∘φ of the same model."""

FOLDER = "07_distractors"
"""The records' folder under the profile's ``results/``."""

VQ_STATES = 20_000
"""Walk states whose quantised latents are counted for ``vq_codes_used``."""

SEED_VARIANTS = ("today", "weight-decay-3", "weight-decay-10", "group-lasso-1", "vq-256")
"""The variants measured on training seeds 0, 1 and 2 (the others on seed 0 only): today's
setting and the remedies that put seed 0's distractor probe at or above 0.9 of chance with the
smallest cost to the agent probe (ACRO: weight decay 3 and 10, VQ; PCLaSt: group lasso 1)."""


@dataclass(frozen=True)
class DistractorRun:
    """One variant of :data:`VARIANTS` with one training seed."""

    headline_metric: ClassVar[str] = "acro_distractor_share"

    variant: str
    """A name of :data:`VARIANTS`."""

    seed: int = 0
    """Seed of the walk, the training and the probes' split (``ExoConfig.seed``)."""

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"variant must be one of {list(VARIANTS)}; got {self.variant!r}")
        check_seed(self.seed)

    @property
    def run_id(self) -> str:
        """The record's file name without ``.json``."""
        return f"{self.variant}-s{self.seed}"

    @property
    def row(self) -> str:
        """The variant: :func:`~pclast_lite.experiments.grid_report.status` counts its seeds."""
        return self.variant

    @property
    def walk_key(self) -> str:
        """The seed: every variant of a seed trains on that seed's walk."""
        return f"s{self.seed}"

    @property
    def cost_rank(self) -> int:
        """``steps-5000`` trains the longest; the others cost about the same."""
        return 0 if self.variant == "steps-5000" else 1

    @staticmethod
    def folder(settings: Settings) -> Path:
        """Where the records live (:func:`results_folder`)."""
        return results_folder(settings)

    def exo(self, settings: Settings) -> ExoConfig:
        """The profile's :class:`ExoConfig` with this seed and the variant's changes."""
        return dataclasses.replace(settings.exo, seed=self.seed, **VARIANTS[self.variant])

    def walk(self, settings: Settings) -> ExoDataset:
        """The noisy walk of the run's seed (:func:`walk_of`)."""
        return walk_of(self.exo(settings))

    def record_config(self, settings: Settings, dataset_sha256: str) -> dict[str, Any]:
        """What the run's result depends on (:func:`run_config`)."""
        return run_config(self, settings, dataset_sha256)

    def execute(self, settings: Settings, dataset: ExoDataset) -> dict[str, Any]:
        """Train and measure the run (:func:`execute`): its ``metrics``."""
        return {"metrics": execute(self, settings, dataset)}


def results_folder(settings: Settings) -> Path:
    """``results/07_distractors/`` of ``settings``' profile."""
    return results_dir(settings) / FOLDER


def probe_config(settings: Settings, exo: ExoConfig) -> ProbeConfig:
    """Notebook 07's probe: the profile's :class:`ProbeConfig` with ``exo.probe_steps``."""
    return dataclasses.replace(settings.probe, steps=exo.probe_steps)


def walk_of(exo: ExoConfig) -> ExoDataset:
    """The noisy random walk every variant of ``exo``'s seed trains on (cached); the remedies do
    not change it."""
    return get_exo_dataset(exo.maze, "random", exo.walk_transitions, exo, exo.seed)


def run_config(run: DistractorRun, settings: Settings, dataset_sha256: str) -> dict[str, Any]:
    """Everything a run's result depends on: its ExoConfig, the model and training configs it
    gives, the probe and the walk's checksum."""
    exo = run.exo(settings)
    model_config, train_config = inverse_model_configs("acro", exo)
    return {
        "exo": exo.to_dict(),
        "model": model_config.to_dict(),
        "train": train_config.to_dict(),
        "probe": probe_config(settings, exo).to_dict(),
        "dataset_sha256": dataset_sha256,
    }


def _norm_log(log: list[dict[str, float]]) -> list[dict[str, Any]]:
    """The monitored norms of the training log: ``{"step", "pixel": {group: norm}}`` per entry."""
    prefix = "pixel_norm/"
    return [
        {
            "step": int(entry["step"]),
            "pixel": {k[len(prefix) :]: v for k, v in entry.items() if k.startswith(prefix)},
        }
        for entry in log
        if any(k.startswith(prefix) for k in entry)
    ]


def execute(run: DistractorRun, settings: Settings, walk: ExoDataset) -> dict[str, Any]:
    """Train (or load) the run's model and measure it: the probes of ACRO and PCLaSt, the
    first-layer norms per group at initialisation and trained, and their log during training."""
    exo = run.exo(settings)
    model_config, train_config = inverse_model_configs("acro", exo)
    groups = walk_groups(walk)
    initial, _ = initial_model(model_config, train_config.seed)
    before = first_layer_norms(initial.encoder, groups)

    def monitor(model: PclastModel) -> dict[str, float]:
        norms = group_pixel_norms(model.encoder, groups)
        return {f"pixel_norm/{name}": value for name, value in norms.items()}

    result = get_trained(walk, model_config, train_config, monitor=monitor)
    after = first_layer_norms(result.model.encoder, groups)
    start = time.perf_counter()
    config = probe_config(settings, exo)
    probes = {
        name: probe_errors(model_representation(name, result), walk, config)
        for name in REPRESENTATIONS
    }
    metrics: dict[str, Any] = {
        "acro_distractor_share": probes["acro"]["distractor_share_of_chance"],
        "probes": probes,
        "first_layer": {
            "initial": before,
            "trained": after,
            "trained_over_initial": norm_ratios(after, before),
        },
        "norm_log": _norm_log(result.log),
        "group_pixels": {name: len(pixels) for name, pixels in groups.items()},
        "training_seconds": result.seconds,
        "probe_seconds": time.perf_counter() - start,
    }
    if exo.vq_codes:
        states = np.arange(min(VQ_STATES, len(walk.states)))
        latents = model_representation("acro", result).features(walk.observation_index(states))
        metrics["vq_codes_used"] = len(np.unique(latents, axis=0))
    return metrics


def distractor_runs(
    settings: Settings, variants: list[str] | None = None, seeds: list[int] | None = None
) -> list[DistractorRun]:
    """Every variant of :data:`VARIANTS` (or ``variants``) for ``settings.exo``'s seed (or
    ``seeds``), seed by seed."""
    chosen_seeds = [settings.exo.seed] if seeds is None else seeds
    return [DistractorRun(v, s) for s in chosen_seeds for v in (variants or list(VARIANTS))]


def grid_runs(settings: Settings, args: argparse.Namespace) -> list[DistractorRun]:
    """The runs that ``python -m pclast_lite distractors``' filters select (see
    :mod:`pclast_lite.experiments.cli`)."""
    return distractor_runs(settings, args.variants, args.seeds)


def distractor_summaries(
    settings: Settings, variants: list[str] | None = None, seeds: list[int] | None = None
) -> dict[tuple[str, int], dict[str, Any]]:
    """Every run's metrics by (variant, seed), from the study's records; a record current in all
    but its walk's checksum is read without collecting the walk, and a run without one is run
    first (:func:`~pclast_lite.experiments.runner.ok_records`)."""
    runs = distractor_runs(settings, variants, seeds)
    records = ok_records(runs, settings, rebuild_walks=False)
    return {(run.variant, run.seed): r["metrics"] for run, r in zip(runs, records, strict=True)}


def probe_cells(
    summaries: dict[tuple[str, int], dict[str, Any]], representation: str, metric: str
) -> dict[str, tuple[float, float, int]]:
    """Per variant of ``summaries``, the mean ± s.e. over its seeds of one probe ``metric``
    (``agent_px``, ``distractor_share_of_chance``, ...) of ``representation``, and the number of
    seeds; a single seed's s.e. is NaN (its spread is unknown, not zero)."""
    if representation not in REPRESENTATIONS:
        raise ValueError(f"representation must be one of {REPRESENTATIONS}; got {representation!r}")
    values: dict[str, list[float]] = {}
    for (variant, _), metrics in summaries.items():
        probes = metrics["probes"][representation]
        if metric not in probes:
            raise ValueError(f"metric must be one of {sorted(probes)}; got {metric!r}")
        values.setdefault(variant, []).append(float(probes[metric]))
    cells = {}
    for variant, seen in values.items():
        mean, error = mean_and_standard_error(seen)
        cells[variant] = (mean, error if len(seen) > 1 else math.nan, len(seen))
    return cells


def distractor_rows(metrics: dict[str, Any], when: str) -> float:
    """The mean first-layer row norm of a run's distractor pixels (every ``distractor_<i>``
    group of ``first_layer[when]["pixel"]``), ``when`` ``"initial"`` or ``"trained"``."""
    if when not in ("initial", "trained"):
        raise ValueError(f"when must be 'initial' or 'trained'; got {when!r}")
    norms = metrics["first_layer"][when]["pixel"]
    return float(np.mean([v for k, v in norms.items() if k.startswith("distractor_")]))
