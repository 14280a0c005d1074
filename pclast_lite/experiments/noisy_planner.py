"""The default planner on notebook 07's noisy maze, beside the paper's, as a resumable grid.

The representation grid plans on PCLaSt with the paper's settings only
(:mod:`pclast_lite.experiments.representation_grid`, its ``planner`` metric). This grid adds the
planner that notebooks 04-05 make the default: δ and f₁ refitted on the frozen φ
(:func:`~pclast_lite.representation.refine.cached_refits`), here from the walk's own
observations, distractors included; the abstraction over ψ(φ(x)) of every observation of the
walk; and ``Settings.planner`` with :data:`PLANNERS`' levels. The paper's 2-level planner is
scored again beside it, on the same pairs and the same seeded environments.

``python -m pclast_lite noisy-planner run --profile full`` runs one :class:`NoisyPlannerRun` per
walk (noisy, or the same walk without its distractors) and seed, each writing
``<noise>-s<seed>.json`` into ``results/07_noisy_planner/``. PCLaSt is the representation
grid's model (cached; trained first where it is not, about 4 minutes). In the full profile a run
takes about 20 minutes on one core, 14 of them δ's 20,000 refit steps, so notebook 07 reads the
committed records (:func:`planner_summaries`).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch

from pclast_lite.core.cache import weights_sha256
from pclast_lite.core.config.planning import PlannerConfig
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.config.studies import ExoConfig
from pclast_lite.core.device import DEVICE
from pclast_lite.core.outputs import results_dir
from pclast_lite.data.exo import ExoDataset
from pclast_lite.evaluation.harness import evaluate, evaluation_set
from pclast_lite.experiments.cli import select_runs
from pclast_lite.experiments.exo_study import ExoEnvFactory, eval_config, walk_latents
from pclast_lite.experiments.representation_grid import NOISE, RepresentationRun
from pclast_lite.experiments.runner import check_seed, ok_records
from pclast_lite.planning.hierarchy import build_hierarchy
from pclast_lite.planning.planner import Planner
from pclast_lite.representation.networks import PclastModel, RefinedNetworks
from pclast_lite.representation.refine import WalkArrays, cached_refits
from pclast_lite.representation.registry import get_representation

FOLDER = "07_noisy_planner"
"""The records' folder under the profile's ``results/``."""

PLANNERS: dict[str, int] = {"paper": 2, "default": 5}
"""The planners scored, with their levels n: the paper's settings (:meth:`PlannerConfig.paper`,
2 levels, as the representation grid) and the default (``Settings.planner`` on the refits, the
5-level row of notebook 05)."""


@dataclass(frozen=True)
class NoisyPlannerRun:
    """The two planners on PCLaSt trained on one walk (noisy or noise-free) with one seed."""

    headline_metric: ClassVar[str] = "success_rate"

    noise: str = "noisy"
    """One of :data:`~pclast_lite.experiments.representation_grid.NOISE`."""

    seed: int = 0
    """Seed of the walk, the training, the refits' batches and the planners."""

    def __post_init__(self) -> None:
        if self.noise not in NOISE:
            raise ValueError(f"noise must be one of {NOISE}; got {self.noise!r}")
        check_seed(self.seed)

    @property
    def run_id(self) -> str:
        """The record's file name without ``.json``, e.g. ``noisy-s0``."""
        return f"{self.noise}-s{self.seed}"

    @property
    def row(self) -> str:
        """The walk: :func:`~pclast_lite.experiments.grid_report.status` counts its seeds."""
        return self.noise

    @property
    def walk_key(self) -> str:
        """The walk and seed."""
        return self.run_id

    cost_rank: ClassVar[int] = 0
    """Every run costs the same."""

    @staticmethod
    def folder(settings: Settings) -> Path:
        """Where the records live: ``<results>/07_noisy_planner``."""
        return results_dir(settings) / FOLDER

    @property
    def pclast_run(self) -> RepresentationRun:
        """The representation grid's PCLaSt run of the same walk and seed: its model is planned
        with here."""
        return RepresentationRun("pclast", self.noise, self.seed)

    def exo(self, settings: Settings) -> ExoConfig:
        """The profile's :class:`ExoConfig` with this seed."""
        return self.pclast_run.exo(settings)

    def walk(self, settings: Settings) -> ExoDataset:
        """The representation grid's walk of the same noise and seed."""
        return self.pclast_run.walk(settings)

    def record_config(self, settings: Settings, dataset_sha256: str) -> dict[str, Any]:
        """The noisy maze, the evaluation, the abstraction, both planners, the refits, the walk."""
        exo = self.exo(settings)
        return {
            "exo": exo.to_dict(),
            "eval": eval_config(settings, exo).to_dict(),
            "abstraction": settings.abstraction.to_dict(),
            "planner": settings.planner.to_dict(),
            "refine": settings.refine.to_dict(),
            "dataset_sha256": dataset_sha256,
        }

    def execute(self, settings: Settings, dataset: ExoDataset) -> dict[str, Any]:
        """Refit, then score both planners: the record's metrics (``success_rate`` is the
        default's)."""
        return {"metrics": measure(self, settings, dataset)}


def noisy_refits(
    model: PclastModel, walk: ExoDataset, settings: Settings, latents: np.ndarray
) -> RefinedNetworks:
    """δ and f₁ refitted on ``model``'s frozen φ from ``walk`` (its ``latents``), cached under
    φ's weights and the walk."""

    def read_walk() -> WalkArrays:
        steps = torch.arange(len(walk.states), device=DEVICE)
        actions = torch.as_tensor(walk.actions, dtype=torch.float32, device=DEVICE)
        return torch.as_tensor(latents, device=DEVICE), steps, actions

    base = {"phi_sha256": weights_sha256(model.state_dict()), "dataset_sha256": walk.sha256}
    return cached_refits(walk.maze, model, read_walk, base, settings.refine)


def measure(run: NoisyPlannerRun, settings: Settings, walk: ExoDataset) -> dict[str, Any]:
    """Both planners on PCLaSt of ``run``'s walk: each one's harness summary under ``planners``,
    the refits' seconds, and the default's success rate at the top."""
    exo = run.exo(settings)
    model = get_representation("pclast", walk, exo).model
    latents = walk_latents(model, walk)
    refined = noisy_refits(model, walk, settings, latents)
    hierarchy = build_hierarchy(model.map_latents(latents), settings.abstraction)
    pairs = evaluation_set(exo.maze, eval_config(settings, exo))
    distractors = exo.distractors if run.noise == "noisy" else 0
    configs = {"paper": PlannerConfig.paper(), "default": settings.planner}
    planners = {}
    for name, levels in PLANNERS.items():
        planner = Planner(
            model, configs[name], hierarchy, levels=levels, seed=run.seed, refined=refined
        )
        _, planners[name] = evaluate(planner, pairs, ExoEnvFactory(exo, distractors))
    return {
        "success_rate": planners["default"]["success_rate"],
        "planners": planners,
        "refit_seconds": refined.seconds,
    }


def noisy_planner_runs(settings: Settings, seeds: list[int] | None = None) -> list[NoisyPlannerRun]:
    """The noisy walk, then the noise-free one, for ``settings.exo``'s seed (or ``seeds``)."""
    chosen = [settings.exo.seed] if seeds is None else seeds
    runs = [NoisyPlannerRun(noise, seed) for seed in chosen for noise in NOISE]
    if not runs:
        raise ValueError("the filters select no run; see `python -m pclast_lite noisy-planner -h`")
    return runs


def planner_summaries(
    settings: Settings, seed: int | None = None, n_jobs: int = 1
) -> dict[tuple[str, str], dict[str, Any]]:
    """Each planner's summary by (walk, planner), e.g. ``("noisy", "default")``, for one seed
    (default ``settings.exo.seed``), from the grid's records (the shape
    :func:`~pclast_lite.reporting.tables.seed_table` takes); a run without a current record
    runs first (:func:`~pclast_lite.experiments.runner.ok_records`)."""
    runs = noisy_planner_runs(settings, None if seed is None else [seed])
    records = ok_records(runs, settings, n_jobs, rebuild_walks=False)
    return {
        (run.noise, name): record["metrics"]["planners"][name]
        for run, record in zip(runs, records, strict=True)
        for name in PLANNERS
    }


def grid_runs(settings: Settings, args: argparse.Namespace) -> list[NoisyPlannerRun]:
    """The runs that ``python -m pclast_lite noisy-planner``'s filters select."""
    return select_runs(
        noisy_planner_runs(settings, args.seeds), args, {"noise": "noise"}, "noisy-planner"
    )
