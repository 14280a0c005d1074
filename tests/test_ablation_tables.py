"""Notebook 09's aggregation of the ablation records (pclast_lite.reporting.ablation_tables)."""

import dataclasses

import numpy as np
import pytest

from pclast_lite.core.config.settings import Settings
from pclast_lite.experiments.ablations import ablation_runs
from pclast_lite.reporting.ablation_tables import (
    AblationRecords,
    best_value,
    clearly_above,
    falls_only_at_the_end,
    inverted_u,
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


def test_by_seed_is_a_seed_by_value_matrix():
    np.testing.assert_array_equal(
        _synthetic().by_seed("kmax", [1, 10], "hallway", "success_rate"), [[10, 60], [30, 70]]
    )


def _curve(*rates_and_errors):
    return {
        (value, "hallway"): {"success_rate": rate, "success_se": se}
        for value, (rate, se) in zip((1, 3, 10), rates_and_errors, strict=True)
    }


@pytest.mark.parametrize(
    ("cells", "best", "u", "falls"),
    [
        (_curve((20, 2), (80, 2), (30, 2)), 3, True, False),  # Fig. 8's inverted U
        (_curve((80, 2), (79, 2), (30, 2)), 1, False, True),  # flat, then a fall at the end
        (_curve((20, 2), (24, 2), (22, 2)), 3, False, False),  # flat: no gap beyond 2 s.e.
        (_curve((20, 2), (30, 2), (60, 2)), 10, False, False),  # rising
    ],
)
def test_the_kmax_shapes_follow_the_two_standard_error_rule(cells, best, u, falls):
    assert best_value(cells, [1, 3, 10], "hallway") == best
    assert inverted_u(cells, [1, 3, 10], "hallway") is u
    assert falls_only_at_the_end(cells, [1, 3, 10], "hallway") is falls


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
