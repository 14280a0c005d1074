"""Table 1 assembled from run records and planner results, and compared with the paper.

A table maps ``(row, maze)`` to ``(mean, standard error)`` of the success rate (%) over training
seeds; its columns are the mazes and the arm (:data:`ARM`, the paper's Sawyer-Reach column).
The model-free rows come from the sweep's records (:mod:`pclast_lite.experiments.table1`), the
planner rows from notebook 05's results (:mod:`pclast_lite.experiments.planner_rows`) and, on the
arm, notebook 08's; :mod:`pclast_lite.reporting.paper` holds the paper's numbers. Two cells are
compared by their gap in combined standard errors, with each standard error counted as at least one
point, so that two cells of 0.0 ± 0.0 are level rather than infinitely apart.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from pclast_lite.core.config.settings import Settings
from pclast_lite.core.outputs import results_dir
from pclast_lite.evaluation.harness import mean_and_standard_error
from pclast_lite.experiments.table1 import ARM, TABLE1_ROWS, Run
from pclast_lite.reporting import paper

Cell = tuple[float, float]
"""``(mean, standard error)`` of a success rate in %."""

Table = dict[tuple[str, str], Cell]
"""``(row, maze) -> cell``."""

PLANNER_ROWS = ("low-level + PCLaSt", "2-level + PCLaSt", "5-level + PCLaSt")
"""The planner rows Table 1 shows (the paper's two, and our 2-level planner between them),
with this project's default planner."""

PAPER_SETTINGS = " (paper's settings)"
"""Appended to a planner row's name for the same row with ``PlannerConfig.paper()``."""

ALL_PLANNER_ROWS = (*(row + PAPER_SETTINGS for row in PLANNER_ROWS), *PLANNER_ROWS)
"""Table 1's planner rows: the paper's settings first, then the default planner."""


def base_row(row: str) -> str:
    """The paper's name of a row (without :data:`PAPER_SETTINGS`)."""
    return row.removesuffix(PAPER_SETTINGS)


def paper_column(column: str) -> str:
    """The paper's name of one of our columns: Sawyer-Reach for the arm, else the maze's."""
    return paper.SAWYER if column == ARM else column


MIN_STANDARD_ERROR = 1.0
"""Smallest standard error (points) a comparison counts: see the module docstring."""


def sweep_cells(records: Iterable[dict[str, Any]]) -> Table:
    """Mean ± s.e. over seeds of the success rate of every (row, maze) in ``records``."""
    per_cell: dict[tuple[str, str], list[float]] = {}
    for record in records:
        run = Run(**record["run"])
        per_cell.setdefault((run.row, run.maze), []).append(record["metrics"]["success_rate"])
    return {key: mean_and_standard_error(values) for key, values in per_cell.items()}


def grid_means(
    grid: Mapping[tuple[str, int], Mapping[str, Mapping[str, Any]]],
    rows: Iterable[str],
    mazes: Iterable[str],
    seeds: Iterable[int],
    keys: Iterable[str],
) -> dict[tuple[str, str], dict[str, tuple[float, float]]]:
    """Mean ± s.e. over ``seeds`` of every summary key of ``keys``, per (row, maze), of a
    planner grid's row summaries by (maze, seed)
    (:func:`pclast_lite.experiments.planner_grid.grid_summaries`)."""
    seeds, keys = list(seeds), list(keys)
    out = {}
    for row in rows:
        for maze in mazes:
            runs = [grid[maze, seed][row] for seed in seeds]
            out[row, maze] = {key: mean_and_standard_error([r[key] for r in runs]) for key in keys}
    return out


def planner_cells(settings: Settings) -> Table | None:
    """Table 1's planner rows from ``results/05_planning.json`` of ``settings``' profile.

    Each of :data:`PLANNER_ROWS` twice: with the default planner (``metrics.table``) and, named
    with :data:`PAPER_SETTINGS`, with the paper's (``metrics.paper_table``). ``None`` when
    notebook 05 has not run in that profile, ran on other evaluation pairs (its recorded
    ``eval`` configuration differs from ``settings.eval``) or predates the paper's-settings rows.
    """
    path = results_dir(settings) / "05_planning.json"
    if not path.is_file():
        return None
    record = json.loads(path.read_text(encoding="utf-8"))
    if record["config"]["eval"] != json.loads(json.dumps(settings.eval.to_dict())):
        return None
    if "paper_table" not in record["metrics"]:
        return None
    cells = {}
    for key, suffix in (("paper_table", PAPER_SETTINGS), ("table", "")):
        for row in PLANNER_ROWS:
            for name in settings.eval.mazes:
                success = record["metrics"][key][f"{row} | {name}"]["success_rate"]
                cells[row + suffix, name] = tuple(success)
    return cells


ARM_PLANNER_PREFIXES = {"paper": PAPER_SETTINGS, "default": ""}
"""Notebook 08's planner configurations and the suffix of their Table 1 rows."""


def arm_planner_cells(settings: Settings) -> Table | None:
    """Table 1's planner rows on the arm from ``results/08_robot_arm.json`` of ``settings``'
    profile: each of :data:`PLANNER_ROWS` that notebook 08 ran, with the paper's settings and
    with the default planner. Notebook 08 trains one model, so a cell's s.e. is 0 (one seed).
    ``None`` when notebook 08 has not run in that profile."""
    path = results_dir(settings) / "08_robot_arm.json"
    if not path.is_file():
        return None
    planner = json.loads(path.read_text(encoding="utf-8"))["metrics"]["planner"]
    cells = {}
    for prefix, suffix in ARM_PLANNER_PREFIXES.items():
        for row in PLANNER_ROWS:
            if f"{prefix}/{row}" in planner:
                cells[row + suffix, ARM] = (float(planner[f"{prefix}/{row}"]["success_rate"]), 0.0)
    return cells


def z_gap(a: Cell, b: Cell) -> float:
    """``(a − b)`` in combined standard errors, each at least :data:`MIN_STANDARD_ERROR`."""
    scale = math.hypot(max(a[1], MIN_STANDARD_ERROR), max(b[1], MIN_STANDARD_ERROR))
    return (a[0] - b[0]) / scale


def seed_cell(rates: Iterable[float], pairs: int) -> Cell:
    """Mean ± s.e. of a success rate (%) over seeds, each scored on ``pairs`` pairs.

    The s.e. is the seeds' spread (:func:`~pclast_lite.evaluation.harness.mean_and_standard_error`)
    or, when larger, the binomial error of all their episodes pooled: seeds that happen to agree,
    or a single seed, do not make a rate exact.
    """
    values = [float(rate) for rate in rates]
    if pairs < 1:
        raise ValueError(f"pairs must be a positive int; got {pairs!r}")
    if not all(0.0 <= rate <= 100.0 for rate in values):
        raise ValueError(f"success rates must be percentages in [0, 100]; got {values}")
    mean, spread = mean_and_standard_error(values)
    p = mean / 100
    binomial = 100 * math.sqrt(p * (1 - p) / (pairs * len(values)))
    return mean, max(spread, binomial)


def seed_table(
    by_seed: Mapping[int, Mapping[tuple[str, str], Mapping[str, float]]], pairs: int
) -> Table:
    """:func:`seed_cell` of every (row, column) of ``by_seed`` (a grid's summaries, seed ->
    (row, column) -> metrics with ``success_rate``), over the seeds; every seed must hold the
    same cells."""
    if not by_seed:
        raise ValueError("by_seed must hold at least one seed's summaries")
    cells = [set(summaries) for summaries in by_seed.values()]
    if any(keys != cells[0] for keys in cells):
        raise ValueError(f"every seed must hold the same cells; seeds {sorted(by_seed)} differ")
    first = next(iter(by_seed.values()))
    return {
        key: seed_cell([by_seed[seed][key]["success_rate"] for seed in by_seed], pairs)
        for key in first
    }


def clearly_beats(table: Table, better: str, worse: str, maze: str) -> bool:
    """``better`` is ahead of ``worse`` on ``maze`` by more than 2 combined standard errors."""
    return z_gap(table[better, maze], table[worse, maze]) > 2.0


def within(table: Table, row_a: str, row_b: str, maze: str) -> bool:
    """The two rows are within 2 combined standard errors of each other on ``maze``."""
    return abs(z_gap(table[row_a, maze], table[row_b, maze])) < 2.0


def ahead(table: Table, better: str, worse: str, mazes: Iterable[str]) -> bool:
    """``better``'s mean is above ``worse``'s on every maze of ``mazes``."""
    return all(table[better, m][0] > table[worse, m][0] for m in mazes)


def paper_gaps(table: Table, rows: Iterable[str], mazes: Iterable[str]) -> dict[str, float]:
    """``"row | maze" -> z_gap(ours, paper)`` for every cell where the paper has a value."""
    gaps = {}
    for row in rows:
        for maze in mazes:
            reported = paper.cell(paper.TABLE1, base_row(row), paper_column(maze))
            if reported is not None and (row, maze) in table:
                gaps[f"{row} | {maze}"] = z_gap(table[row, maze], reported)
    return gaps


def _model_free_claims(mazes: tuple[str, ...]) -> dict[str, Callable[[Table], bool]]:
    """The paper's claims about Table 1's PPO and CQL rows, as predicates on a table."""

    def images_fail(t: Table) -> bool:
        rows = ("PPO (dense)", "PPO (sparse)", "CQL (sparse)")
        return all(t[row, m][0] <= 15.0 for row in rows for m in mazes)

    def ppo_representations_beat_images(t: Table) -> bool:
        return all(
            ahead(t, f"PPO + {rep} ({r})", f"PPO ({r})", mazes)
            for rep in ("ACRO", "PCLaSt")
            for r in ("dense", "sparse")
        )

    def ppo_pclast_beats_acro(t: Table) -> bool:
        return all(
            ahead(t, f"PPO + PCLaSt ({r})", f"PPO + ACRO ({r})", mazes) for r in ("dense", "sparse")
        )

    def cql_representations_beat_images(t: Table) -> bool:
        rows = ("CQL + ACRO (sparse)", "CQL + PCLaSt (sparse)")
        return all(ahead(t, row, "CQL (sparse)", mazes) for row in rows)

    def cql_pclast_beats_acro_on_hallway(t: Table) -> bool:
        return ahead(t, "CQL + PCLaSt (sparse)", "CQL + ACRO (sparse)", ["hallway"])

    def cql_level_elsewhere(t: Table) -> bool:
        others = [m for m in mazes if m != "hallway"]
        return all(within(t, "CQL + PCLaSt (sparse)", "CQL + ACRO (sparse)", m) for m in others)

    return {
        "PPO and CQL on images stay at or below 15 % on every maze": images_fail,
        "PPO: ACRO and PCLaSt both beat images, every maze and reward": (
            ppo_representations_beat_images
        ),
        "PPO: PCLaSt beats ACRO, every maze and reward": ppo_pclast_beats_acro,
        "CQL: ACRO and PCLaSt both beat images, every maze": cql_representations_beat_images,
        "CQL: PCLaSt beats ACRO on Hallway": cql_pclast_beats_acro_on_hallway,
        "CQL: PCLaSt and ACRO within 2 combined s.e. of each other on Rooms and Spiral": (
            cql_level_elsewhere
        ),
    }


def _rig_claims(mazes: tuple[str, ...]) -> dict[str, Callable[[Table], bool]]:
    """The paper's claims about Table 1's RIG rows, as predicates on a table."""

    def rig_representations_beat_vae(t: Table) -> bool:
        return all(ahead(t, f"RIG + {rep}", "RIG", mazes) for rep in ("ACRO", "PCLaSt"))

    def rig_acro_matches_pclast(t: Table) -> bool:
        return all(
            t["RIG + ACRO", m][0] >= t["RIG + PCLaSt", m][0]
            or within(t, "RIG + ACRO", "RIG + PCLaSt", m)
            for m in mazes
        )

    return {
        "RIG: ACRO and PCLaSt both beat the VAE, every maze": rig_representations_beat_vae,
        "RIG: ACRO matches or beats PCLaSt, every maze (the paper's RIG rows)": (
            rig_acro_matches_pclast
        ),
    }


def _planner_claims(mazes: tuple[str, ...]) -> dict[str, Callable[[Table], bool]]:
    """The paper's claim that its planner beats every model-free row, for both settings."""

    def planner_beats_model_free(t: Table, row: str = "5-level + PCLaSt") -> bool:
        best = {m: max(t[r, m][0] for r in TABLE1_ROWS) for m in mazes}
        return all(t[row, m][0] > best[m] for m in mazes)

    def paper_planner_beats_model_free(t: Table) -> bool:
        return planner_beats_model_free(t, "5-level + PCLaSt" + PAPER_SETTINGS)

    return {
        "the 5-level planner with the paper's settings beats every model-free row, every maze": (
            paper_planner_beats_model_free
        ),
        "the 5-level planner (our default) beats every model-free row, every maze": (
            planner_beats_model_free
        ),
    }


def _claims(mazes: tuple[str, ...]) -> dict[str, Callable[[Table], bool]]:
    """The paper's claims about Table 1 as predicates on a table, over the columns ``mazes``."""
    return {**_model_free_claims(mazes), **_rig_claims(mazes), **_planner_claims(mazes)}


CLAIMS = tuple(_claims(paper.MAZES))
"""The paper's claims about Table 1's maze columns (§4.2 and §4.4), as sentences."""


def check_claims(table: Table, mazes: tuple[str, ...] = paper.MAZES) -> dict[str, bool]:
    """Whether each of :data:`CLAIMS` holds in ``table`` on ``mazes`` (the paper's three)."""
    return {claim: bool(holds(table)) for claim, holds in _claims(mazes).items()}
