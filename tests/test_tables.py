"""Table 1 assembled from records, compared cell by cell, and the paper's numbers."""

import json
import math
from dataclasses import asdict

import pytest

from pclast_lite.core.config.settings import Settings
from pclast_lite.experiments.table1 import TABLE1_ROWS, Run
from pclast_lite.reporting import paper, tables


def _record(method, representation, reward, maze, seed, success):
    run = Run(method, representation, reward, maze, seed)
    return {"run": asdict(run), "metrics": {"success_rate": success}}


def test_sweep_cells_average_over_seeds():
    records = [
        _record("ppo", "image", "dense", "hallway", 0, 10.0),
        _record("ppo", "image", "dense", "hallway", 1, 20.0),
        _record("ppo", "image", "dense", "hallway", 2, 30.0),
        _record("cql", "acro", "sparse", "rooms", 0, 7.0),
    ]
    cells = tables.sweep_cells(records)
    mean, se = cells["PPO (dense)", "hallway"]
    assert mean == 20.0 and se == pytest.approx(10.0 / math.sqrt(3))
    assert cells["CQL + ACRO (sparse)", "rooms"] == (7.0, 0.0)
    assert len(cells) == 2


def test_z_gap_floors_each_standard_error_at_one_point():
    assert tables.z_gap((10.0, 0.0), (0.0, 0.0)) == pytest.approx(10 / math.sqrt(2))
    assert tables.z_gap((10.0, 3.0), (4.0, 4.0)) == pytest.approx(6 / 5)
    assert tables.z_gap((4.0, 4.0), (10.0, 3.0)) == pytest.approx(-6 / 5)


def test_seed_cell_takes_the_larger_of_the_seeds_spread_and_the_pooled_binomial_error():
    assert tables.seed_cell([50.0], 100) == (50.0, 5.0)
    mean, se = tables.seed_cell([40.0, 60.0], 100)  # the seeds disagree: their spread counts
    assert mean == 50.0 and se == pytest.approx(10.0)
    mean, se = tables.seed_cell([80.0, 80.0], 100)  # they agree: 200 episodes still vary
    assert mean == 80.0 and se == pytest.approx(100 * math.sqrt(0.8 * 0.2 / 200))
    assert tables.seed_cell([100.0, 100.0], 50) == (100.0, 0.0)
    with pytest.raises(ValueError, match="percentages"):
        tables.seed_cell([0.5, 120.0], 100)
    with pytest.raises(ValueError, match="pairs must be"):
        tables.seed_cell([50.0], 0)


def test_seed_table_pools_each_cell_over_the_seeds():
    by_seed = {
        0: {("acro", "medium"): {"success_rate": 40.0}, ("curl", "medium"): {"success_rate": 8.0}},
        1: {("acro", "medium"): {"success_rate": 60.0}, ("curl", "medium"): {"success_rate": 8.0}},
    }
    table = tables.seed_table(by_seed, 100)
    assert table["acro", "medium"] == tables.seed_cell([40.0, 60.0], 100)
    assert table["curl", "medium"] == tables.seed_cell([8.0, 8.0], 100)
    with pytest.raises(ValueError, match="same cells"):
        tables.seed_table({**by_seed, 2: {("acro", "medium"): {"success_rate": 1.0}}}, 100)
    with pytest.raises(ValueError, match="at least one seed"):
        tables.seed_table({}, 100)


def test_comparisons_of_rows():
    table = {("A", "m"): (50.0, 2.0), ("B", "m"): (40.0, 2.0), ("C", "m"): (47.0, 1.0)}
    assert tables.clearly_beats(table, "A", "B", "m")  # 10 / 2.83 = 3.5 s.e.
    assert not tables.clearly_beats(table, "A", "C", "m")
    assert tables.within(table, "A", "C", "m") and not tables.within(table, "A", "B", "m")
    assert tables.ahead(table, "C", "B", ["m"]) and not tables.ahead(table, "B", "C", ["m"])


def _full_table(value):
    rows = [*TABLE1_ROWS, *tables.ALL_PLANNER_ROWS]
    return {(row, m): value(tables.base_row(row), m) for row in rows for m in paper.MAZES}


def test_the_papers_own_table_satisfies_its_claims_that_it_states():
    reported = _full_table(lambda row, m: paper.cell(paper.TABLE1, row, m) or (0.0, 0.0))
    claims = tables.check_claims(reported)
    assert list(claims) == list(tables.CLAIMS)
    assert claims["PPO: PCLaSt beats ACRO, every maze and reward"]
    assert claims["the 5-level planner (our default) beats every model-free row, every maze"]
    paper_settings = "the 5-level planner with the paper's settings beats every model-free row"
    assert claims[paper_settings + ", every maze"]
    assert claims["CQL: PCLaSt beats ACRO on Hallway"]
    # The paper's own RIG rows: PCLaSt is behind or level.
    assert claims["RIG: ACRO matches or beats PCLaSt, every maze (the paper's RIG rows)"]


def test_claims_fail_on_a_table_that_contradicts_them():
    flat = tables.check_claims(_full_table(lambda row, m: (20.0, 1.0)))
    assert not flat["PPO: PCLaSt beats ACRO, every maze and reward"]
    assert not flat["PPO and CQL on images stay at or below 15 % on every maze"]
    assert flat["CQL: PCLaSt and ACRO within 2 combined s.e. of each other on Rooms and Spiral"]
    assert not flat["the 5-level planner (our default) beats every model-free row, every maze"]
    paper_settings = "the 5-level planner with the paper's settings beats every model-free row"
    assert not flat[paper_settings + ", every maze"]


def test_paper_gaps_cover_the_cells_the_paper_reports():
    ours = _full_table(lambda row, m: (50.0, 1.0))
    gaps = tables.paper_gaps(ours, [*TABLE1_ROWS, *tables.ALL_PLANNER_ROWS], paper.MAZES)
    assert "2-level + PCLaSt | hallway" not in gaps  # not in the paper's table
    assert len(gaps) == (len(TABLE1_ROWS) + 4) * 3
    assert "5-level + PCLaSt (paper's settings) | rooms" in gaps
    assert gaps["PPO (dense) | hallway"] == pytest.approx((50.0 - 6.7) / math.hypot(1.0, 1.0))


def test_paper_numbers_as_printed():
    assert paper.cell(paper.TABLE1, "5-level + PCLaSt", "rooms") == (89.52, 10.21)
    assert paper.cell(paper.TABLE2, "PCLaSt", "rooms") == (89.6, 10.2)
    assert paper.cell(paper.TABLE1, "low-level + PCLaSt", paper.SAWYER) is None
    assert paper.cell(paper.TABLE1, "2-level + PCLaSt", "hallway") is None
    assert set(paper.TABLE1) <= {*TABLE1_ROWS, *tables.PLANNER_ROWS}
    assert paper.SEARCH_MS[2] / paper.SEARCH_MS[5] == pytest.approx(paper.SEARCH_SPEEDUP, 0.01)


def test_planner_cells_need_results_of_the_same_pairs(tmp_output):
    settings = Settings.for_profile("quick")
    assert tables.planner_cells(settings) is None
    folder = tmp_output / "results" / "quick"
    folder.mkdir(parents=True)
    ours = {f"{row} | hallway": {"success_rate": [90.0, 2.0]} for row in tables.PLANNER_ROWS}
    theirs = {f"{row} | hallway": {"success_rate": [60.0, 1.0]} for row in tables.PLANNER_ROWS}
    metrics = {"table": ours, "paper_table": theirs}
    record = {"config": {"eval": settings.eval.to_dict()}, "metrics": metrics}
    (folder / "05_planning.json").write_text(json.dumps(record))
    cells = tables.planner_cells(settings)
    expected = {(row, "hallway"): (90.0, 2.0) for row in tables.PLANNER_ROWS}
    expected |= {
        (row + tables.PAPER_SETTINGS, "hallway"): (60.0, 1.0) for row in tables.PLANNER_ROWS
    }
    assert cells == expected
    record["config"]["eval"]["pairs"] = 7
    (folder / "05_planning.json").write_text(json.dumps(record))
    assert tables.planner_cells(settings) is None
    # a record from before the paper's-settings rows existed
    record = {"config": {"eval": settings.eval.to_dict()}, "metrics": {"table": ours}}
    (folder / "05_planning.json").write_text(json.dumps(record))
    assert tables.planner_cells(settings) is None


def _curve_record(method, representation, reward, maze, seed, rates):
    record = _record(method, representation, reward, maze, seed, rates[-1])
    record["curve"] = {"steps": [1000 * (i + 1) for i in range(len(rates))], "success_rate": rates}
    return record


CURVE_RECORDS = (
    [
        _curve_record("ppo", "pclast", reward, maze, seed, [0.0, 10.0 * (seed + 1)])
        for reward in ("dense", "sparse")
        for maze in ("hallway", "arm")
        for seed in (0, 1)
    ]
    + [_curve_record("cql", "acro", "sparse", maze, 0, [5.0, 6.0]) for maze in ("hallway", "arm")]
    + [_curve_record("rig", "vae", "none", maze, 0, [1.0, 2.0]) for maze in ("hallway", "arm")]
)


def test_learning_curves_group_seeds_and_drop_a_fixed_reward_from_the_label():
    from pclast_lite.reporting import table1_figures

    dense = table1_figures.learning_curves(CURVE_RECORDS, "ppo", lambda run: run.reward == "dense")
    assert set(dense) == {("PPO + PCLaSt", "hallway"), ("PPO + PCLaSt", "arm")}
    assert len(dense["PPO + PCLaSt", "hallway"]) == 2
    every = table1_figures.learning_curves(CURVE_RECORDS, "ppo")
    assert ("PPO + PCLaSt (sparse)", "arm") in every and len(every) == 4


def test_every_curve_panel_has_its_own_legend_and_names_its_reward():
    import matplotlib.pyplot as plt

    from pclast_lite.reporting import table1_figures

    for make in (table1_figures.ppo_curves_figure, table1_figures.offline_and_rig_curves_figure):
        fig = make(CURVE_RECORDS, ["hallway", "arm"])
        for ax in fig.axes:
            labels = [text.get_text() for text in ax.get_legend().get_texts()]
            assert labels and not any("(dense)" in label for label in labels), labels
        plt.close(fig)
    fig = table1_figures.ppo_curves_figure(CURVE_RECORDS, ["hallway", "arm"])
    assert [ax.get_title() for ax in fig.axes[2:]] == [
        "hallway, sparse reward",
        "arm (Sawyer-Reach), sparse reward",
    ]
    plt.close(fig)


def test_table1_figure_marks_a_zero_cell_and_has_one_legend():
    import matplotlib.pyplot as plt

    from pclast_lite.reporting import table1_figures

    rows = ["PPO (dense)", "RIG + PCLaSt"]
    table = {("PPO (dense)", "hallway"): (0.0, 0.0), ("RIG + PCLaSt", "hallway"): (48.0, 2.0)}
    fig = table1_figures.table1_figure(table, rows, ["hallway"])
    ticks = [line for line in fig.axes[0].get_lines() if line.get_gid() == "bar-ends"]
    assert len(ticks) == 1 and list(ticks[0].get_xdata()) == [0.0, 48.0]
    assert len(fig.legends) == 1
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["ours (± s.e.)", "paper (± s.e.)"]
    plt.close(fig)


def test_grid_means_average_each_key_over_the_seeds():
    grid = {
        ("hallway", seed): {"2-level + PCLaSt": {"success_rate": rate, "spl": rate / 100}}
        for seed, rate in ((0, 80.0), (1, 90.0))
    }
    means = tables.grid_means(grid, ["2-level + PCLaSt"], ["hallway"], [0, 1], ["success_rate"])
    mean, se = means["2-level + PCLaSt", "hallway"]["success_rate"]
    assert (mean, se) == (85.0, pytest.approx(5.0)) and list(means[next(iter(means))]) == [
        "success_rate"
    ]
