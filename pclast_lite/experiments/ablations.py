"""The ablation sweep: what makes a latent plannable (paper §4.7, and a quasimetric map).

``python -m pclast_lite ablations run --profile full`` runs every study of
:class:`~pclast_lite.core.config.studies.AblationConfig` over its mazes and seeds; ``... status``
counts the records without building anything. A run is one value of one study on one maze and seed:

* ``clusters`` (paper Fig. 9): the 2-level planner with ``k`` clusters at its finest level,
  on the planning model: success, SPL, search time per step;
* ``maps`` (beyond Fig. 9: the map's own choices): a ψ refitted on the planning model's frozen φ
  (:mod:`pclast_lite.representation.map_fit`: the positive window d_m, random or hard negatives, or
  a quasimetric objective), or the joint ψ itself, measured by Spearman with the geodesic (random,
  local and across-wall pairs), fragmentation and the 2-level planner;
* ``kmax`` (paper Fig. 8): a model trained with another K_max (10 is the planning model), with
  the probe, the map's measures and the 5-level planner;
* ``table2`` (paper Table 2): ψ on ``φ.detach()`` (PCLaSt) against eq. (5) on φ itself
  (``ModelConfig.contrastive_on = "phi"``), with the same measures and the 5-level planner.

Records, resumption and failure isolation are :mod:`pclast_lite.experiments.runner`'s: each run
writes ``<run-id>.json`` into ``results/ablations/``; a run with an ``ok`` record of the same
configuration is skipped, a changed setting reruns it. The planner is ``Settings.planner`` (the
default: refined δ and f₁) for ``clusters`` and ``maps``, and for the models ``kmax`` and
``table2`` train :attr:`~pclast_lite.core.config.studies.AblationConfig.trained_planner`; it is
scored on the harness's pairs like every planner row.
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch

from pclast_lite.core.config.planning import PlannerConfig
from pclast_lite.core.config.representation import MapFitConfig
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.config.studies import MAP_VARIANTS, STUDIES
from pclast_lite.core.outputs import results_dir
from pclast_lite.core.seeding import seed_everything
from pclast_lite.data.maze import TransitionDataset, get_dataset
from pclast_lite.evaluation import metrics
from pclast_lite.evaluation.harness import oracle as geodesic_oracle
from pclast_lite.experiments.planner_rows import planner_networks, score_rows
from pclast_lite.experiments.runner import check_maze_and_seed
from pclast_lite.representation.map_fit import get_fitted_map
from pclast_lite.representation.networks import PclastModel

STUDY_ROWS = {
    "clusters": "2-level + PCLaSt",
    "maps": "2-level + PCLaSt",
    "kmax": "5-level + PCLaSt",
    "table2": "5-level + PCLaSt",
}
"""The planner row each study scores (paper: Fig. 9 is the 2-level planner, Fig. 8 and Table 2
the n-level one)."""

PLANNER_KEYS = ("success_rate", "spl", "near_rate", "search_ms")
"""The planner summary keys a record keeps, beside success at the long budget
(``EvalConfig.long_rate_key``: ``success_rate_100`` in the full profile)."""

# The study's costs on one core, longest first: a new model, a refitted ψ, a planner only.
_COST_RANK = {"kmax": 0, "table2": 0, "maps": 1, "clusters": 2}


@dataclass(frozen=True)
class AblationRun:
    """One run of the ablation grid: one value of one study on one maze with one seed."""

    headline_metric: ClassVar[str] = "success_rate"

    study: str
    """One of :data:`~pclast_lite.core.config.studies.STUDIES`."""

    value: str
    """The study's setting: k, a map variant, K_max, or ``psi`` / ``phi``."""

    maze: str
    """Preset maze name."""

    seed: int
    """Training seed of the model (and seed of the planner)."""

    def __post_init__(self) -> None:
        if self.study not in STUDIES:
            raise ValueError(f"study must be one of {STUDIES}; got {self.study!r}")
        if not isinstance(self.value, str):
            raise TypeError(
                f"value must be a str (e.g. '8' for k = 8, 'dm2', 'psi'); got "
                f"{type(self.value).__name__} {self.value!r}"
            )
        accepted = _accepted_values(self.study)
        if not accepted(self.value):
            raise ValueError(f"{self.value!r} is not a value of study {self.study!r}")
        check_maze_and_seed(self.maze, self.seed)

    @property
    def run_id(self) -> str:
        """File-name-safe identifier, e.g. ``kmax-20-spiral-s0``."""
        return f"{self.study}-{self.value}-{self.maze}-s{self.seed}"

    @property
    def row(self) -> str:
        """The study and value, e.g. ``kmax 20``."""
        return f"{self.study} {self.value}"

    @property
    def walk_key(self) -> str:
        """The maze's walk: every run of a maze trains on it."""
        return self.maze

    @property
    def cost_rank(self) -> int:
        """Smaller runs longer; the sweep starts the longest first."""
        return _COST_RANK[self.study]

    @staticmethod
    def folder(settings: Settings) -> Path:
        """Where the records live (:func:`results_folder`)."""
        return results_folder(settings)

    def walk(self, settings: Settings) -> TransitionDataset:
        """The planning models' walk of the run's maze (``settings.planning_data``)."""
        return get_dataset(self.maze, settings.planning_data)

    def record_config(self, settings: Settings, dataset_sha256: str) -> dict[str, Any]:
        """What the run's result depends on (:func:`run_config`)."""
        return run_config(self, settings, dataset_sha256)

    def execute(self, settings: Settings, dataset: TransitionDataset) -> dict[str, Any]:
        """Train what the run needs and measure it (:func:`execute`)."""
        return execute(self, settings, dataset)


def _accepted_values(study: str) -> Any:
    if study == "clusters":
        return lambda v: v.isdigit() and int(v) >= 2
    if study == "maps":
        return lambda v: v in MAP_VARIANTS
    if study == "kmax":
        return lambda v: v.isdigit() and int(v) >= 1
    return lambda v: v in ("psi", "phi")


def _values(study: str, settings: Settings) -> list[str]:
    config = settings.ablation
    return {
        "clusters": [str(k) for k in config.cluster_counts],
        "maps": list(config.map_variants),
        "kmax": [str(k) for k in config.k_max_values],
        "table2": list(config.contrastive_targets),
    }[study]


def ablation_runs(
    settings: Settings,
    studies: list[str] | None = None,
    mazes: list[str] | None = None,
    seeds: list[int] | None = None,
) -> list[AblationRun]:
    """The grid of ``settings.ablation``, optionally restricted (``None`` keeps everything).

    A study runs on the grid's seeds, or on the first of them if it is one of
    ``one_seed_studies``; ``seeds``, when given, replaces them for every study selected."""
    config = settings.ablation

    def seeds_of(study: str) -> tuple[int, ...]:
        if seeds is not None:
            return tuple(seeds)
        return config.seeds[:1] if study in config.one_seed_studies else config.seeds

    runs = [
        AblationRun(study, value, maze, seed)
        for study in config.studies
        if studies is None or study in studies
        for value in _values(study, settings)
        for maze in (config.mazes if mazes is None else mazes)
        for seed in seeds_of(study)
    ]
    if not runs:
        raise ValueError("the filters select no run; see `python -m pclast_lite ablations --help`")
    return runs


def results_folder(settings: Settings) -> Path:
    """Where the records of ``settings``' profile live: ``<results>/ablations``."""
    return results_dir(settings) / "ablations"


# ---------------------------------------------------------------------------------------------
# What each run trains and plans with
# ---------------------------------------------------------------------------------------------


def run_settings(run: AblationRun, settings: Settings) -> Settings:
    """``settings`` as the run changes them: the model (K_max, where eq. 5 applies) and its
    planner (:attr:`~pclast_lite.core.config.studies.AblationConfig.trained_planner`), or the
    abstraction (the finest level's k)."""
    if run.study in ("kmax", "table2"):
        if run.study == "kmax":
            model = dataclasses.replace(settings.model, k_max=int(run.value))
        else:
            model = dataclasses.replace(settings.model, contrastive_on=run.value)
        paper = settings.ablation.trained_planner == "paper"
        planner = PlannerConfig.paper() if paper else settings.planner
        return dataclasses.replace(settings, model=model, planner=planner)
    if run.study == "clusters":
        abstraction = dataclasses.replace(settings.abstraction, clusters=(int(run.value),))
        return dataclasses.replace(settings, abstraction=abstraction)
    return settings


def map_fit_config(variant: str, settings: Settings, seed: int) -> MapFitConfig | None:
    """The refit of map ``variant`` (``None`` for the joint ψ), seeded with the run's seed."""
    changes = MAP_VARIANTS[variant]
    if changes is None:
        return None
    return dataclasses.replace(settings.map_fit, seed=seed, **changes)


# Settings of AblationConfig that choose which runs make the grid, not what one run computes.
_GRID_FIELDS = (
    "mazes",
    "seeds",
    "one_seed_studies",
    "studies",
    "cluster_counts",
    "map_variants",
    "k_max_values",
    "contrastive_targets",
)


def run_config(run: AblationRun, settings: Settings, dataset_sha256: str) -> dict[str, Any]:
    """Everything the result of ``run`` depends on, and nothing else (as
    :func:`pclast_lite.experiments.table1.run_config`)."""
    changed = run_settings(run, settings)
    measures = {k: v for k, v in settings.ablation.to_dict().items() if k not in _GRID_FIELDS}
    grid = ("mazes", "training_seeds")
    evaluation = {k: v for k, v in settings.eval.to_dict().items() if k not in grid}
    config: dict[str, Any] = {
        "measures": measures,
        "model": changed.model.to_dict(),
        "train": changed.planning_train_for(run.seed).to_dict(),
        "data": settings.planning_data.to_dict(),
        "dataset_sha256": dataset_sha256,
        "planner": changed.planner.to_dict(),
        "abstraction": changed.abstraction.to_dict(),
        "eval": evaluation,
        "row": STUDY_ROWS[run.study],
    }
    if changed.planner.networks == "refined":
        config["refine"] = settings.refine.to_dict()
    if run.study == "maps":
        fit = map_fit_config(run.value, settings, run.seed)
        config["map_fit"] = None if fit is None else fit.to_dict()
    if run.study in ("kmax", "table2"):
        config["probe"] = settings.probe.to_dict()
    return config


# ---------------------------------------------------------------------------------------------
# The measurements
# ---------------------------------------------------------------------------------------------


def map_measures(
    model: PclastModel, dataset: TransitionDataset, settings: Settings, seed: int
) -> dict[str, float]:
    """ψ's Spearman correlation with the geodesic on random, local and across-wall pairs, and
    the fragmentation of a k-means of ψ over the walk (notebooks 02 and 03's measures)."""
    config, maze = settings.ablation, dataset.maze
    oracle, rng = geodesic_oracle(maze), np.random.default_rng(seed)
    pairs = {
        "random": metrics.sample_pairs(maze, rng, config.random_pairs),
        "local": metrics.local_pairs(maze, oracle, rng, config.local_pairs, config.local_radius),
    }
    if len(maze.interior_segments):
        pairs["wall"] = metrics.sample_pairs(maze, rng, config.wall_pairs, across_wall=True)
    out = {}
    for kind, (a, b) in pairs.items():
        psi_a = model.map_latents(model.encode_positions(a))
        psi_b = model.map_latents(model.encode_positions(b))
        out[f"spearman_{kind}"] = metrics.distance_fidelity(oracle, a, b, psi_a, psi_b)
    rows = rng.choice(len(dataset.states), config.fragmentation_states, replace=False)
    positions = dataset.states[rows]
    features = model.map_latents(model.encode_positions(positions))
    labels, _ = metrics.kmeans(features, config.fragmentation_clusters, seed)
    out["fragmentation"] = metrics.fragmentation(maze, positions, labels)["overall"]
    return out


def probe_measure(
    model: PclastModel, dataset: TransitionDataset, settings: Settings, seed: int
) -> dict[str, float]:
    """RMSE (pixels) of a probe fitted on frozen φ, on fresh free positions (notebook 01)."""
    rng = np.random.default_rng(seed)
    fresh = dataset.maze.sample_free(rng, 20_000)
    train = dataset.states[rng.choice(len(dataset.states), 200_000)]
    probe = metrics.fit_probe(model.encode_positions(train), train, settings.probe)
    with torch.no_grad():
        predicted = probe(torch.as_tensor(model.encode_positions(fresh))).numpy()
    return {"probe_rmse_px": metrics.probe_rmse(predicted, fresh)}


def execute(run: AblationRun, settings: Settings, dataset: TransitionDataset) -> dict[str, Any]:
    """Train (or load) what ``run`` needs and measure it; the record's metrics."""
    seed_everything(run.seed)
    changed = run_settings(run, settings)
    maze = dataset.maze
    model, refined = planner_networks(maze, run.seed, changed, dataset)
    extra: dict[str, Any] = {}
    if run.study == "maps":
        fit = map_fit_config(run.value, settings, run.seed)
        if fit is not None:
            model, log, extra["fit_seconds"] = get_fitted_map(maze, run.seed, fit, changed, dataset)
            extra["fit_last"] = log[-1]
    measures: dict[str, Any] = {}
    if run.study != "clusters":
        measures.update(map_measures(model, dataset, settings, run.seed))
    if run.study in ("kmax", "table2"):
        measures.update(probe_measure(model, dataset, settings, run.seed))
    row = STUDY_ROWS[run.study]
    _, summary = score_rows(model, refined, dataset, [row], changed, run.seed)[row]
    measures.update({key: summary[key] for key in (*PLANNER_KEYS, changed.eval.long_rate_key)})
    return {"metrics": {**measures, **extra}}


# ---------------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------------


def grid_runs(settings: Settings, args: argparse.Namespace) -> list[AblationRun]:
    """The runs that ``python -m pclast_lite ablations``'s filters select (see
    :mod:`pclast_lite.experiments.cli`)."""
    return ablation_runs(settings, args.studies, args.mazes, args.seeds)
