"""Notebook 09's tables from the records of the ablation sweep
(:mod:`pclast_lite.experiments.ablations`).

:class:`AblationRecords` holds the records of one profile's grid by ``(study, value, maze,
seed)``; its :meth:`~AblationRecords.cell` averages one ``(study, value, maze)`` over the study's
seeds, with the success rate's standard error of Table 1
(:func:`~pclast_lite.reporting.tables.seed_cell`), and :func:`clearly_above` compares two cells by
Table 1's rule (ahead by more than 2 combined standard errors).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pclast_lite.core.config.settings import Settings
from pclast_lite.experiments import runner
from pclast_lite.experiments.ablations import AblationRun, ablation_runs, results_folder
from pclast_lite.reporting.tables import seed_cell, z_gap

Key = tuple[str, str, str, int]
"""A record's place in the grid: ``(study, value, maze, seed)``."""


@dataclass(frozen=True)
class AblationRecords(Mapping[Key, dict[str, Any]]):
    """The validated records of ``settings``' ablation grid, by :data:`Key`; a mapping."""

    settings: Settings
    """The profile whose grid (studies, mazes, seeds) and records these are."""

    records: dict[Key, dict[str, Any]] = field(repr=False)
    """Each existing record (:func:`pclast_lite.experiments.runner.load_record` checked it)."""

    missing: list[str]
    """The run ids of the grid that have no record yet."""

    seeds: dict[str, list[int]]
    """The seeds each study of the grid runs."""

    @classmethod
    def load(cls, settings: Settings) -> AblationRecords:
        """Read every record of ``settings``' grid from its folder (``results/ablations/``)."""
        folder = results_folder(settings)
        found, missing = {}, []
        for run in ablation_runs(settings):
            path = folder / f"{run.run_id}.json"
            if path.exists():
                found[run.study, run.value, run.maze, run.seed] = runner.load_record(
                    path, AblationRun
                )
            else:
                missing.append(run.run_id)
        seeds = {
            study: sorted({run.seed for run in ablation_runs(settings, [study])})
            for study in settings.ablation.studies
        }
        return cls(settings, found, missing, seeds)

    def __getitem__(self, key: Key) -> dict[str, Any]:
        return self.records[key]

    def __iter__(self) -> Iterator[Key]:
        return iter(self.records)

    def __len__(self) -> int:
        return len(self.records)

    def cell(
        self, study: str, value: object, maze: str, keys: tuple[str, ...] | None = None
    ) -> dict[str, Any]:
        """One ``(value, maze)`` cell of ``study``: each metric of ``keys`` (default: all)
        averaged over the study's seeds, the success rate as mean ± s.e.
        (:func:`~pclast_lite.reporting.tables.seed_cell`: the seeds' spread or the binomial error
        of all their episodes, whichever is larger) and each seed's success rate."""
        runs = [self[study, str(value), maze, seed]["metrics"] for seed in self.seeds[study]]
        out = {key: float(np.mean([m[key] for m in runs])) for key in keys or runs[0]}
        by_seed = [float(m["success_rate"]) for m in runs]
        out["success_rate"], out["success_se"] = seed_cell(by_seed, self.settings.eval.pairs)
        out["success_by_seed"] = by_seed
        return out

    def by_seed(self, study: str, values: Sequence[object], maze: str, metric: str) -> np.ndarray:
        """``metric`` of ``study``'s records on ``maze``: a row per seed, a column per value."""
        return np.array(
            [
                [self[study, str(value), maze, seed]["metrics"][metric] for value in values]
                for seed in self.seeds[study]
            ]
        )

    def compute(self) -> dict[str, Any]:
        """The grid's own compute, from the records' seconds (one core per run): core-hours in
        all, per seed and per study, runs per study and minutes per run of each study."""
        by_study: dict[str, list[float]] = {}
        for (study, _, _, _), record in self.items():
            by_study.setdefault(study, []).append(record["seconds"])
        return {
            "core_hours": sum(r["seconds"] for r in self.values()) / 3600,
            "core_hours_by_seed": {
                seed: sum(r["seconds"] for (_, _, _, s), r in self.items() if s == seed) / 3600
                for seed in self.settings.ablation.seeds
            },
            "core_hours_by_study": {s: sum(v) / 3600 for s, v in by_study.items()},
            "runs_by_study": {s: len(v) for s, v in by_study.items()},
            "minutes_per_run": {s: float(np.mean(v)) / 60 for s, v in by_study.items()},
        }


def clearly_above(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Whether cell ``a``'s success rate is ahead of ``b``'s by more than 2 combined standard
    errors (Table 1's rule, :func:`~pclast_lite.reporting.tables.z_gap`)."""
    return z_gap((a["success_rate"], a["success_se"]), (b["success_rate"], b["success_se"])) > 2


def seeds_text(cell: dict[str, Any]) -> str:
    """``"mean ± s.e. (seed 0, seed 1, ...)"`` of a cell's success rate."""
    runs = ", ".join(f"{rate:.0f}" for rate in cell["success_by_seed"])
    return f"{cell['success_rate']:4.1f} ± {cell['success_se']:4.1f} ({runs})"


def normalised_by_best(
    cells: Mapping[tuple[Any, str], dict[str, Any]], values: list[Any], mazes: list[str]
) -> np.ndarray:
    """Fig. 8's normalised score: each (maze, seed) success curve over ``values`` divided by its
    best value, rows in the order (maze, seed)."""
    curves = np.array([[cells[v, maze]["success_by_seed"] for v in values] for maze in mazes])
    curves = curves.transpose(0, 2, 1).reshape(-1, len(values))
    return curves / curves.max(axis=1, keepdims=True)


Cells = Mapping[tuple[Any, str], dict[str, Any]]
"""A study's cells by ``(value, maze)``, as :meth:`AblationRecords.cell` makes them."""


def best_value(cells: Cells, values: Sequence[Any], maze: str) -> Any:
    """The value of ``values`` whose cell on ``maze`` has the highest mean success rate."""
    return max(values, key=lambda value: cells[value, maze]["success_rate"])


def inverted_u(cells: Cells, values: Sequence[Any], maze: str) -> bool:
    """Whether the best value is an inner one and clearly beats both ends (:func:`clearly_above`):
    the shape the paper's Fig. 8 reports over K_max."""
    best, ends = best_value(cells, values, maze), (values[0], values[-1])
    return best not in ends and all(clearly_above(cells[best, maze], cells[e, maze]) for e in ends)


def falls_only_at_the_end(cells: Cells, values: Sequence[Any], maze: str) -> bool:
    """Whether the last value is clearly worse than the best while no value clearly beats the
    first: flat, then a fall at the largest value."""
    first, last = cells[values[0], maze], cells[values[-1], maze]
    beats_first = any(clearly_above(cells[value, maze], first) for value in values)
    return clearly_above(cells[best_value(cells, values, maze), maze], last) and not beats_first


def keyed(rows: Mapping[tuple[Any, str], Any]) -> dict[str, Any]:
    """JSON keys ``"value | maze"`` for a study's table keyed by ``(value, maze)``."""
    return {f"{key[0]} | {key[1]}": values for key, values in rows.items()}
