"""Notebook 07's six representations on the noisy walk, measured, as a resumable grid.

``python -m pclast_lite representation-grid run --profile full`` trains (or loads) each
representation of :data:`~pclast_lite.representation.registry.REPRESENTATIONS` on the seed's
noisy random walk, and ACRO and PCLaSt also on the same walk without its distractors (the
noise-free controls, :data:`CONTROLS`), then measures each one as notebook 07 reads it:

* the probes of :mod:`~pclast_lite.experiments.exo_study` (the agent, the first distractor,
  each against chance);
* the fragmentation of its k-means clusters, with the labels of the first
  :data:`CLUSTER_SAMPLE` clustered states for the figure (:func:`decode_labels` reads them);
* on the noisy walk, where the agent probe reads the agent with the distractors on and off,
  on average over the held-out states and for the first :data:`EXPLORER_STATES` of them (the
  explorer's view);
* for PCLaSt, the 2-level planner in the paper's configuration in the environment of its walk.

One :class:`RepresentationRun` per representation, walk and seed writes
``<representation>-<noise>-s<seed>.json`` into ``results/07_representations/`` (records,
resumption and failure isolation are :mod:`pclast_lite.experiments.runner`'s). The eight runs of
one seed take about 25 minutes on one core, most of it training, so notebook 07 reads the
committed records (:func:`representation_summaries`) and runs only what has none or is stale.
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from pclast_lite.core.config.settings import Settings
from pclast_lite.core.config.studies import ExoConfig
from pclast_lite.core.outputs import results_dir
from pclast_lite.data.exo import ExoDataset
from pclast_lite.envs.observation import GRID_SIZE
from pclast_lite.evaluation.harness import evaluation_set
from pclast_lite.experiments.cli import select_runs
from pclast_lite.experiments.distractors import probe_config, walk_of
from pclast_lite.experiments.exo_study import (
    ExoEnvFactory,
    agent_readings,
    cluster_fragmentation,
    eval_config,
    fit_position_probes,
    planner_success,
    position_errors,
)
from pclast_lite.experiments.runner import check_seed, ok_records
from pclast_lite.representation.registry import REPRESENTATIONS, get_representation

NOISE = ("noisy", "noise-free")
"""The walks: the noisy random walk, or the same walk with the agent's tile alone."""

CONTROLS = ("acro", "pclast")
"""The representations also trained on the noise-free walk."""

FOLDER = "07_representations"
"""The records' folder under the profile's ``results/``."""

PLANNER_LEVELS = 2
"""Levels of the planner measured on PCLaSt (notebook 07 runs the paper's 2-level planner)."""

CLUSTER_SAMPLE = 20_000
"""Clustered states whose labels a record keeps for the cluster figure."""

LABEL_DIGITS = "0123456789abcdefghijklmnopqrstuvwxyz"
"""A record writes cluster labels as one character each (:func:`encode_labels`): 20,000 labels
are 20 kB of text instead of 20,000 lines of JSON."""

EXPLORER_STATES = 200
"""Held-out states whose agent readings a noisy record keeps for the explorer."""

PROBE_METRICS = (
    "agent_px",
    "agent_chance_px",
    "distractor_px",
    "distractor_chance_px",
    "distractor_share_of_chance",
)
"""The probe errors of a record (:func:`~pclast_lite.experiments.exo_study.position_errors`);
a noise-free record has the agent's two only."""


@dataclass(frozen=True)
class RepresentationRun:
    """One representation trained on one walk (noisy or noise-free) with one seed."""

    headline_metric: ClassVar[str] = "agent_px"

    representation: str
    """One of :data:`~pclast_lite.representation.registry.REPRESENTATIONS`."""

    noise: str = "noisy"
    """One of :data:`NOISE`; ``noise-free`` for :data:`CONTROLS` only."""

    seed: int = 0
    """Seed of the walk, the training, the probes and the planner (``ExoConfig.seed``)."""

    def __post_init__(self) -> None:
        if self.representation not in REPRESENTATIONS:
            raise ValueError(
                f"representation must be one of {REPRESENTATIONS}; got {self.representation!r}"
            )
        if self.noise not in NOISE:
            raise ValueError(f"noise must be one of {NOISE}; got {self.noise!r}")
        if self.noise == "noise-free" and self.representation not in CONTROLS:
            raise ValueError(
                f"only {CONTROLS} have a noise-free control; got {self.representation!r}"
            )
        check_seed(self.seed)

    @property
    def run_id(self) -> str:
        """The record's file name without ``.json``, e.g. ``acro-noise-free-s0``."""
        return f"{self.representation}-{self.noise}-s{self.seed}"

    @property
    def row(self) -> str:
        """The representation and walk: :func:`~pclast_lite.experiments.grid_report.status` counts
        its seeds."""
        return f"{self.representation} {self.noise}"

    @property
    def walk_key(self) -> str:
        """The walk and seed: the runs of one walk load it once."""
        return f"{self.noise}-s{self.seed}"

    @property
    def cost_rank(self) -> int:
        """The inverse models train longest; PCLaSt reads ACRO's model, so it goes after it."""
        return {"acro": 0, "inverse": 0, "pclast": 2}.get(self.representation, 1)

    @staticmethod
    def folder(settings: Settings) -> Path:
        """Where the records live: ``<results>/07_representations``."""
        return results_dir(settings) / FOLDER

    def exo(self, settings: Settings) -> ExoConfig:
        """The profile's :class:`ExoConfig` with this seed."""
        return dataclasses.replace(settings.exo, seed=self.seed)

    def walk(self, settings: Settings) -> ExoDataset:
        """The seed's noisy random walk, or the same walk without its distractors."""
        walk = walk_of(self.exo(settings))
        return walk if self.noise == "noisy" else walk.without_noise()

    def record_config(self, settings: Settings, dataset_sha256: str) -> dict[str, Any]:
        """The noisy maze and budgets, the probe, the walk and, for PCLaSt, the planner's
        evaluation and abstraction."""
        exo = self.exo(settings)
        config: dict[str, Any] = {
            "exo": exo.to_dict(),
            "probe": probe_config(settings, exo).to_dict(),
            "dataset_sha256": dataset_sha256,
        }
        if self.representation == "pclast":
            config["eval"] = eval_config(settings, exo).to_dict()
            config["abstraction"] = settings.abstraction.to_dict()
        return config

    def execute(self, settings: Settings, dataset: ExoDataset) -> dict[str, Any]:
        """Load (or train) the representation on ``dataset`` and measure it: the record's
        metrics."""
        return {"metrics": measure(self, settings, dataset)}


def _rounded(values: np.ndarray) -> list[Any]:
    # Five decimals of the unit maze are a thousandth of a pixel: the records stay small.
    return np.round(np.asarray(values, dtype=np.float64), 5).tolist()


def encode_labels(labels: np.ndarray) -> str:
    """Cluster labels ``(n,)`` in ``[0, 36)`` as a string, one :data:`LABEL_DIGITS` character
    per label."""
    labels = np.asarray(labels)
    if labels.size and (labels.min() < 0 or labels.max() >= len(LABEL_DIGITS)):
        raise ValueError(
            f"labels must lie in [0, {len(LABEL_DIGITS)}); got {labels.min()}..{labels.max()}"
        )
    return "".join(LABEL_DIGITS[label] for label in labels.tolist())


def decode_labels(text: str) -> np.ndarray:
    """The labels ``(n,)`` that :func:`encode_labels` wrote as ``text``."""
    unknown = sorted(set(text) - set(LABEL_DIGITS))
    if unknown:
        raise ValueError(f"cluster labels are characters of {LABEL_DIGITS!r}; got {unknown}")
    return np.array([LABEL_DIGITS.index(c) for c in text], dtype=np.int64)


def measure(run: RepresentationRun, settings: Settings, walk: ExoDataset) -> dict[str, Any]:
    """The measurements of the module docstring for ``run`` on its ``walk``."""
    exo = run.exo(settings)
    representation = get_representation(run.representation, walk, exo)
    fitted = fit_position_probes(representation, walk, probe_config(settings, exo))
    fragmentation, _, labels = cluster_fragmentation(representation, walk, exo, run.seed)
    metrics: dict[str, Any] = {
        **position_errors(fitted, walk),
        "fragmentation": fragmentation,
        "training_seconds": representation.seconds,
        "clusters": {"labels": encode_labels(labels[:CLUSTER_SAMPLE])},
    }
    if run.noise == "noisy":
        readings = agent_readings(representation, fitted, walk)
        shift = GRID_SIZE * np.linalg.norm(readings["on"] - readings["off"], axis=1)
        metrics["switch_off_shift_px"] = float(shift.mean())
        metrics["explorer"] = {
            "states": fitted.test[:EXPLORER_STATES].tolist(),
            **{key: _rounded(value[:EXPLORER_STATES]) for key, value in readings.items()},
        }
    if run.representation == "pclast":
        pairs = evaluation_set(exo.maze, eval_config(settings, exo))
        distractors = exo.distractors if run.noise == "noisy" else 0
        make_env = ExoEnvFactory(exo, distractors)
        metrics["planner"] = planner_success(
            representation.model, walk, settings, pairs, make_env, PLANNER_LEVELS, run.seed
        )
    return metrics


def probe_metrics(metrics: dict[str, Any]) -> dict[str, float]:
    """The :data:`PROBE_METRICS` a run's ``metrics`` hold."""
    return {key: metrics[key] for key in PROBE_METRICS if key in metrics}


def representation_runs(
    settings: Settings, seeds: list[int] | None = None
) -> list[RepresentationRun]:
    """Every representation on the noisy walk, then the noise-free controls, for
    ``settings.exo``'s seed (or ``seeds``), seed by seed."""
    chosen = [settings.exo.seed] if seeds is None else seeds
    runs = [
        run
        for seed in chosen
        for run in (
            *(RepresentationRun(name, "noisy", seed) for name in REPRESENTATIONS),
            *(RepresentationRun(name, "noise-free", seed) for name in CONTROLS),
        )
    ]
    if not runs:
        raise ValueError(
            "the filters select no run; see `python -m pclast_lite representation-grid -h`"
        )
    return runs


def representation_summaries(
    settings: Settings, seed: int | None = None, n_jobs: int = 1
) -> dict[tuple[str, str], dict[str, Any]]:
    """Every run's metrics of one seed (default ``settings.exo.seed``) by (representation,
    noise), from the grid's records: a run without a current record runs first, in ``n_jobs``
    workers (:func:`~pclast_lite.experiments.runner.ok_records`). A record's walk checksum is
    taken from the record, so reading current records collects nothing (``verify`` does)."""
    runs = representation_runs(settings, None if seed is None else [seed])
    # Notebook 07 reads three seeds' records: collecting their walks took about 5 s each.
    records = ok_records(runs, settings, n_jobs, rebuild_walks=False)
    pairs = zip(runs, records, strict=True)
    return {(run.representation, run.noise): record["metrics"] for run, record in pairs}


def grid_runs(settings: Settings, args: argparse.Namespace) -> list[RepresentationRun]:
    """The runs that ``python -m pclast_lite representation-grid``'s filters select (see
    :mod:`pclast_lite.experiments.cli`)."""
    fields = {"representations": "representation", "noise": "noise"}
    runs = representation_runs(settings, args.seeds)
    return select_runs(runs, args, fields, "representation-grid")
