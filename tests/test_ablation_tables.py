"""Notebook 09's aggregation of the ablation records (pclast_lite.reporting.ablation_tables)."""

import dataclasses

import numpy as np
import pytest

from pclast_lite.core.config.settings import Settings
from pclast_lite.experiments.ablations import ablation_runs
from pclast_lite.reporting.ablation_tables import (
    AblationRecords,
    clearly_above,
    keyed,
    normalised_by_best,
    seeds_text,
)
from pclast_lite.reporting.tables import seed_cell

FULL = Settings.for_profile("full")


def _synthetic() -> AblationRecords:
    # Two seeds of K_max 1 and 10 on Hallway, with made-up metrics and seconds.
    ablation = dataclasses.replace(
        FULL.ablation, mazes=("hallway",), seeds=(0, 1), studies=("kmax",), k_max_values=(1, 10)
    )
    settings = dataclasses.replace(FULL, ablation=ablation)
    rates = {("1", 0): 10.0, ("1", 1): 30.0, ("10", 0): 60.0, ("10", 1): 70.0}
    records = {
        ("kmax", value, "hallway", seed): {
            "metrics": {"success_rate": rate, "spl": rate / 100},
            "seconds": 3600.0 * (1 + seed),
        }
        for (value, seed), rate in rates.items()
    }
    assert {(r.study, r.value, r.seed) for r in ablation_runs(settings)} == {
        ("kmax", v, s) for v, s in rates
    }
    return AblationRecords(settings, records, missing=[], seeds={"kmax": [0, 1]})


def test_a_cell_averages_the_seeds_with_the_seed_cell_error():
    table = _synthetic()
    assert len(table) == 4
    one, ten = table.cell("kmax", 1, "hallway"), table.cell("kmax", 10, "hallway")
    assert one["spl"] == pytest.approx(0.2) and one["success_by_seed"] == [10.0, 30.0]
    assert (one["success_rate"], one["success_se"]) == seed_cell([10.0, 30.0], FULL.eval.pairs)
    assert clearly_above(ten, one) and not clearly_above(one, ten)
    assert seeds_text(one) == "20.0 ± 10.0 (10, 30)"
    assert keyed({(1, "hallway"): one}) == {"1 | hallway": one}


def test_fig8_normalises_each_maze_and_seed_by_its_best_value():
    table = _synthetic()
    cells = {(k, "hallway"): table.cell("kmax", k, "hallway") for k in (1, 10)}
    normalised = normalised_by_best(cells, [1, 10], ["hallway"])
    np.testing.assert_allclose(normalised, [[10 / 60, 1.0], [30 / 70, 1.0]])


def test_compute_adds_the_records_seconds():
    compute = _synthetic().compute()
    assert compute["core_hours"] == pytest.approx(6.0)
    assert compute["core_hours_by_seed"] == {0: pytest.approx(2.0), 1: pytest.approx(4.0)}
    assert compute["runs_by_study"] == {"kmax": 4}
    assert compute["minutes_per_run"] == {"kmax": pytest.approx(90.0)}


def test_the_committed_grid_loads_whole():
    table = AblationRecords.load(FULL)
    assert not table.missing and len(table) == len(ablation_runs(FULL))
    grid = FULL.ablation
    assert table.seeds == {
        study: [grid.seeds[0]] if study in grid.one_seed_studies else list(grid.seeds)
        for study in grid.studies
    }
    assert all(record["status"] == "ok" for record in table.values())
