"""Notebook 07's offline reinforcement learning (the paper's Fig. 7) as a resumable grid.

``python -m pclast_lite offline-grid run --profile full`` fits CQL
(:func:`~pclast_lite.experiments.exo_study.offline_rl`) on each dataset quality of the noisy maze
with each frozen representation of :data:`~pclast_lite.representation.registry.REPRESENTATIONS`
(trained on the seed's noisy random walk, cached) and scores it in the harness; ``... status``
counts the records. One :class:`OfflineRun` per quality, representation and seed writes
``<quality>-<representation>-s<seed>.json`` into ``results/07_offline_rl/`` (records, resumption
and failure isolation are :mod:`pclast_lite.experiments.runner`'s).

The eighteen fits of one seed take about 15 minutes on one core, so notebook 07 reads the committed
records (:func:`offline_summaries`) and fits only what has none or what is stale: a record names
the representation checkpoints it was fitted with, and a representation trained again to other
weights (on another CPU, or after a code change) makes it stale.
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from pclast_lite.core.config.baselines import CQLConfig
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.config.studies import ExoConfig
from pclast_lite.core.outputs import results_dir
from pclast_lite.data.exo import QUALITIES, ExoDataset, get_exo_dataset
from pclast_lite.evaluation.harness import evaluation_set
from pclast_lite.experiments.cli import select_runs
from pclast_lite.experiments.distractors import walk_of
from pclast_lite.experiments.exo_study import ExoEnvFactory, eval_config, offline_rl
from pclast_lite.experiments.runner import check_seed, ok_records
from pclast_lite.representation.registry import REPRESENTATIONS, get_representation

OFFLINE_QUALITIES = QUALITIES[1:]
"""The datasets CQL learns from: every quality but the random walk the representations train on."""

FOLDER = "07_offline_rl"
"""The records' folder under the profile's ``results/``."""


@dataclass(frozen=True)
class OfflineRun:
    """CQL on one dataset quality with one frozen representation, for one seed."""

    headline_metric: ClassVar[str] = "success_rate"

    quality: str
    """One of :data:`OFFLINE_QUALITIES`."""

    representation: str
    """One of :data:`~pclast_lite.representation.registry.REPRESENTATIONS`."""

    seed: int = 0
    """Seed of the walks, the representation's training and CQL (``ExoConfig.seed``)."""

    def __post_init__(self) -> None:
        if self.quality not in OFFLINE_QUALITIES:
            raise ValueError(f"quality must be one of {OFFLINE_QUALITIES}; got {self.quality!r}")
        if self.representation not in REPRESENTATIONS:
            raise ValueError(
                f"representation must be one of {REPRESENTATIONS}; got {self.representation!r}"
            )
        check_seed(self.seed)

    @property
    def run_id(self) -> str:
        """The record's file name without ``.json``, e.g. ``expert-acro-s0``."""
        return f"{self.quality}-{self.representation}-s{self.seed}"

    @property
    def row(self) -> str:
        """The representation: :func:`~.grid_report.status` counts its cells."""
        return self.representation

    @property
    def walk_key(self) -> str:
        """The quality and seed: the runs of one dataset load it once."""
        return f"{self.quality}-s{self.seed}"

    @property
    def cost_rank(self) -> int:
        """Every fit costs about the same."""
        return 0

    @staticmethod
    def folder(settings: Settings) -> Path:
        """Where the records live: ``<results>/07_offline_rl``."""
        return results_dir(settings) / FOLDER

    def exo(self, settings: Settings) -> ExoConfig:
        """The profile's :class:`ExoConfig` with this seed."""
        return dataclasses.replace(settings.exo, seed=self.seed)

    def walk(self, settings: Settings) -> ExoDataset:
        """The dataset CQL learns from: the quality's ``quality_transitions`` noisy transitions."""
        exo = self.exo(settings)
        return get_exo_dataset(exo.maze, self.quality, exo.quality_transitions, exo, self.seed)

    def record_config(self, settings: Settings, dataset_sha256: str) -> dict[str, Any]:
        """The noisy maze and budgets, CQL's settings, the evaluation and the dataset."""
        exo = self.exo(settings)
        return {
            "exo": exo.to_dict(),
            "cql": cql_config(settings, exo).to_dict(),
            "eval": eval_config(settings, exo).to_dict(),
            "dataset_sha256": dataset_sha256,
        }

    def execute(self, settings: Settings, dataset: ExoDataset) -> dict[str, Any]:
        """Load (or train) the representation on the seed's noisy walk, fit CQL on ``dataset``
        and score it: the harness's summary as the record's metrics."""
        exo = self.exo(settings)
        representation = get_representation(self.representation, walk_of(exo), exo)
        pairs = evaluation_set(exo.maze, eval_config(settings, exo))
        summary = offline_rl(
            representation, dataset, cql_config(settings, exo), pairs, ExoEnvFactory(exo), self.seed
        )
        return {"metrics": summary}


def cql_config(settings: Settings, exo: ExoConfig) -> CQLConfig:
    """Notebook 07's CQL: the profile's :class:`CQLConfig` with ``exo.cql_steps`` updates."""
    return dataclasses.replace(settings.cql, gradient_steps=exo.cql_steps)


def offline_runs(settings: Settings, seeds: list[int] | None = None) -> list[OfflineRun]:
    """Every quality × representation for ``settings.exo``'s seed (or ``seeds``), in notebook
    07's order (quality by quality)."""
    chosen = [settings.exo.seed] if seeds is None else seeds
    runs = [
        OfflineRun(quality, name, seed)
        for seed in chosen
        for quality in OFFLINE_QUALITIES
        for name in REPRESENTATIONS
    ]
    if not runs:
        raise ValueError("the filters select no run; see `python -m pclast_lite offline-grid -h`")
    return runs


def offline_summaries(
    settings: Settings, seed: int | None = None, n_jobs: int = 1
) -> dict[tuple[str, str], dict[str, float]]:
    """Every run's summary of one seed (default ``settings.exo.seed``) by (quality,
    representation), from the grid's records: a run without a current record is fitted first,
    in ``n_jobs`` workers (:func:`~pclast_lite.experiments.runner.ok_records`). A record's
    dataset checksum is taken from the record, so reading current records collects nothing."""
    runs = offline_runs(settings, None if seed is None else [seed])
    # The three datasets take minutes to collect; a current record holds their checksums.
    records = ok_records(runs, settings, n_jobs, rebuild_walks=False)
    pairs = zip(runs, records, strict=True)
    return {(run.quality, run.representation): record["metrics"] for run, record in pairs}


def grid_runs(settings: Settings, args: argparse.Namespace) -> list[OfflineRun]:
    """The runs that ``python -m pclast_lite offline-grid``'s filters select (see
    :mod:`pclast_lite.experiments.cli`)."""
    fields = {"qualities": "quality", "representations": "representation"}
    return select_runs(offline_runs(settings, args.seeds), args, fields, "offline-grid")
