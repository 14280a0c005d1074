"""The README's examples run as written, and its tables quote the committed results files."""

import json
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from pclast_lite.core.config.settings import Settings
from pclast_lite.experiments.table1 import ARM
from pclast_lite.reporting import paper
from pclast_lite.reporting.tables import PAPER_SETTINGS, paper_column

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
MAZES = ("hallway", "rooms", "spiral")


def _section(title: str) -> str:
    """The README from heading ``title`` to the next heading of its level or a higher one."""
    level = len(title.split(" ")[0])
    lines = README.splitlines()
    first = lines.index(title)
    in_code, last = False, len(lines)
    for number in range(first + 1, len(lines)):
        line = lines[number]
        if line.startswith("```"):
            in_code = not in_code
        heading = re.match(r"(#+) ", line)
        if not in_code and heading and len(heading.group(1)) <= level:
            last = number
            break
    return "\n".join(lines[first:last])


def _python_blocks(title: str) -> list[str]:
    blocks = re.findall(r"```python\n(.*?)```", _section(title), flags=re.DOTALL)
    assert blocks, f"the README has no python example under {title!r}"
    return blocks


def _row(section: str, name: str) -> list[str]:
    for line in section.splitlines():
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        if line.startswith("|") and cells[0] == name:
            return cells[1:]
    raise AssertionError(f"the README's table has no row {name!r}")


def _cell(mean_and_error: list[float]) -> str:
    mean, error = mean_and_error
    return f"{mean:.1f} ± {error:.1f}"


def _results(name: str) -> dict:
    record = json.loads((ROOT / "results" / f"{name}.json").read_text(encoding="utf-8"))
    assert record["profile"] == "full", f"results/{name}.json is not a full-profile record"
    return record


def test_readme_usage_example_runs():
    # The default cache on purpose: the models the notebooks trained in this run are reused.
    namespace: dict = {}
    exec(compile(_python_blocks("## Using pclast_lite")[0], str(README), "exec"), namespace)
    assert 0.99 <= namespace["ds"].coverage() <= 1.0
    assert namespace["images"].shape == (512, 1, 100, 100)
    assert namespace["psi"].shape == (1000, namespace["model"].config.map_dim)
    assert namespace["phi_img"].shape == (512, namespace["model"].config.latent_dim)
    assert namespace["longer"].train.steps == 2000 != namespace["settings"].train.steps
    episodes, summary = namespace["episodes"], namespace["summary"]
    assert len(episodes) == 10
    assert summary["success_rate"] == pytest.approx(100 * np.mean([e.success for e in episodes]))
    # the same planner settings and seed give the same episodes, step for step
    pl, ours = namespace["pl"], namespace["ours"]
    again = pl.Planner(
        ours.model, ours.config, ours.hierarchy, levels=5, refined=namespace["refined"]
    )
    for first, second in zip(episodes, pl.evaluate(again, namespace["pairs"])[0], strict=True):
        np.testing.assert_array_equal(first.positions, second.positions)
    record = namespace["record"]
    assert record["status"] == "ok", record["error"]
    assert 0.0 <= record["metrics"]["success_rate"] <= 100.0


def test_readme_own_maze_example_runs(tmp_cache):
    namespace: dict = {}
    exec(compile(_python_blocks("### Your own maze")[0], str(README), "exec"), namespace)
    episodes, summary = namespace["episodes"], namespace["summary"]
    maze = namespace["maze"]
    assert len(episodes) == 3 and all(maze.is_free(e.positions).all() for e in episodes)
    assert summary["success_rate"] == pytest.approx(100 * np.mean([e.success for e in episodes]))
    assert sorted(p.name for p in tmp_cache.iterdir()) == ["datasets", "models", "refined"]


def test_readme_planner_table_quotes_notebook_05():
    metrics = _results("05_planning")["metrics"]
    section = _section("### Planning (notebook 05)")
    rows = sorted({key.split(" | ")[0] for key in metrics["table"]})
    assert len(rows) == 6
    for key, suffix in (("paper_table", PAPER_SETTINGS), ("table", "")):
        for row in rows:
            cells = _row(section, row + suffix)
            values = [metrics[key][f"{row} | {maze}"] for maze in MAZES]
            assert cells[:3] == [_cell(v["success_rate"]) for v in values], row + suffix
            assert cells[3] == " / ".join(f"{v['spl'][0]:.2f}" for v in values), row + suffix


def test_readme_table1_quotes_notebook_06_and_the_paper():
    table = _results("06_baselines")["metrics"]["table"]
    section = _section("### Table 1 (notebook 06)")
    rows = {key.split(" | ")[0] for key in table}
    assert len(rows) == 12 + 6
    for row in rows:
        cells = _row(section, row)
        for column, cell in zip((*MAZES, ARM), cells, strict=True):
            ours, theirs = cell.split(" / ")
            assert ours == _cell(table[f"{row} | {column}"]), (row, column)
            reported = paper.TABLE1.get(row.removesuffix(PAPER_SETTINGS), {})
            quoted = reported.get(paper_column(column))
            assert theirs == ("-" if quoted is None else _cell(quoted)), (row, column)


def test_readme_benchmarks_quote_their_records():
    section = _section("### Threads")
    record = json.loads((ROOT / "results" / "bench" / "threads.json").read_text())
    for row in record["rows"]:
        cells = _row(section, row["workload"])
        keys = [k for k in row if k != "workload"]
        assert cells == [f"{row[k]:.0f}" for k in keys], row["workload"]


def test_readme_exo_table_quotes_notebook_07():
    metrics = _results("07_exogenous_noise")["metrics"]
    section = _section("### Exogenous noise (notebook 07)")
    names = {"acro": "ACRO", "pclast": "PCLaSt", "inverse": "1-step inverse"}
    names |= {"driml": "DRIML", "homer": "HOMER", "curl": "CURL"}
    for key, name in names.items():
        agent, share, frag, cql = _row(section, name)
        assert agent.split(" / ")[0] == f"{metrics['probes'][key]['agent_px']:.2f}", name
        assert share == f"{metrics['probes'][key]['distractor_share_of_chance']:.2f}", name
        assert frag.split(" / ")[0] == f"{100 * metrics['fragmentation'][key]:.1f} %", name
        if key in metrics["noise_free_probes"]:
            assert agent.split(" / ")[1] == f"{metrics['noise_free_probes'][key]['agent_px']:.2f}"
        scores = [
            metrics["offline_rl"][f"{q}/{key}"]["success_rate"]
            for q in ("medium", "medium-expert", "expert")
        ]
        assert cql == " / ".join(f"{s:.0f}" for s in scores), name


def test_readme_arm_section_quotes_notebook_08():
    record = _results("08_robot_arm")
    metrics = record["metrics"]
    section = _section("### The robot arm (notebook 08)")
    planner = metrics["planner"]
    for row in record["config"]["arm"]["planner_rows"]:
        cells = _row(section, row)
        for cell, config in zip(cells, ("paper", "default"), strict=True):
            summary = planner[f"{config}/{row}"]
            assert cell == f"{summary['success_rate']:.0f} % / {summary['spl']:.2f}", (row, config)
    assert f"{metrics['probe']['rmse_percent_of_width']:.1f} % of the width" in section
    random_cells = _row(section, "random actions")
    assert random_cells[0].startswith(f"{planner['random actions']['success_rate']:.0f} %")
    assert len(metrics["baselines"]) == 12
    for row, rate in metrics["baselines"].items():
        reported = paper.TABLE1[row][paper.SAWYER]
        assert _row(section, row) == [f"{rate:.0f} %", f"{reported[0]:.0f} %"], row
    assert f"{metrics['baseline_core_hours']:.2f} core-hours" in section


def test_readme_ablation_tables_quote_notebook_09():
    metrics = _results("09_ablations")["metrics"]
    section = _section("### Ablations (notebook 09)")
    grid = Settings.for_profile("full").ablation
    maps = {"joint": "joint ψ (paper)", "dm1": "d_m 1", "dm2": "d_m 2", "dm4": "d_m 4"}
    maps |= {"dm8": "d_m 8", "dm2-hard": "d_m 2, hard negatives", "quasimetric": "quasimetric"}
    assert list(maps) == list(grid.map_variants)

    def seeds(m: dict) -> str:
        # A success rate over the seeds: mean ± s.e. (tables.seed_cell).
        return f"{m['success_rate']:.1f} ± {m['success_se']:.1f}"

    # Per study: README row name by grid value, and how a record's metrics read in a cell.
    tables: dict[str, tuple[dict[str, str], Callable[[dict], str]]] = {
        "maps": (
            maps,
            lambda m: (
                f"{m['spearman_random']:.3f} / {m['spearman_local']:.3f} / "
                f"{m['spearman_wall']:.3f}; {m['success_rate']:.0f} / {m['spl']:.2f}"
            ),
        ),
        "kmax": (
            {str(k): f"K_max {k}" for k in grid.k_max_values},
            lambda m: f"{m['probe_rmse_px']:.2f} px; {seeds(m)} / {m['spl']:.2f}",
        ),
        "clusters": (
            {str(k): f"k = {k}" for k in grid.cluster_counts},
            lambda m: f"{seeds(m)} / {m['spl']:.2f} / {m['search_ms']:.2f}",
        ),
        "table2": (
            {"phi": "φ + contrastive", "psi": "PCLaSt"},
            lambda m: f"{seeds(m)} / {m['spl']:.2f} / {m['spearman_random']:.3f}",
        ),
    }
    for study, (names, text) in tables.items():
        for value, name in names.items():
            expected = [text(metrics[study][f"{value} | {maze}"]) for maze in MAZES]
            assert _row(section, name) == expected, (study, name)
    quoted = [
        " / ".join(f"{paper.TABLE2[name][maze][0]:.1f}" for name in ("φ + contrastive", "PCLaSt"))
        for maze in MAZES
    ]
    assert _row(section, "the paper (φ + contrastive / PCLaSt)") == quoted
    hours, by_seed = metrics["compute_core_hours"], metrics["compute_core_hours_by_seed"]
    assert f"The {metrics['runs_full']} recorded runs hold {hours:.2f} core-hours" in section
    for seed in ("0", "1", "2"):
        assert f"{by_seed[seed]:.2f} for seed {seed}'s" in section, seed
    assert f"{hours / 2:.2f} hours\non 2 cores" in section
    deviation = _row(
        _section("### Deviations from the paper"), "ablation seeds and planner (§4.7)"
    )[-1]
    by_seed_text = f"{by_seed['0']:.2f} core-hours, seed 1's {by_seed['1']:.2f} and seed 2's"
    assert f"{by_seed_text} {by_seed['2']:.2f}" in deviation
    assert f"{hours / 2:.2f} hours on 2 cores" in deviation


def test_readme_ablation_summary_quotes_notebook_09():
    metrics = _results("09_ablations")["metrics"]
    bullet = " ".join(_section("## What reproduces").split("* **The ablations")[1].split())

    def joined(study: str, keys: list[str], metric: str, fmt: str) -> str:
        return " / ".join(format(metrics[study][key][metric], fmt) for key in keys)

    hallway_kmax = [f"{k} | hallway" for k in (1, 2, 5, 10, 20, 50)]
    assert joined("kmax", hallway_kmax, "success_rate", ".1f") + " %" in bullet
    one_step = [f"{rate:.0f}" for rate in metrics["kmax"]["1 | hallway"]["success_by_seed"]]
    assert f"one-step model's {', '.join(one_step[:-1])} and {one_step[-1]} %" in bullet
    phi, psi = ([f"{v} | {maze}" for maze in MAZES] for v in ("phi", "psi"))
    table2 = joined("table2", phi, "success_rate", ".1f") + " % against PCLaSt's "
    assert table2 + joined("table2", psi, "success_rate", ".1f") + " %" in bullet
    for variant in ("dm8", "joint"):
        keys = [f"{variant} | {maze}" for maze in MAZES]
        assert joined("maps", keys, "spearman_random", ".3f") in bullet, variant
    hours = metrics["compute_core_hours"] / 2
    assert f"The grid's {metrics['runs_full']} runs took {hours:.2f} hours on 2 cores" in bullet


def test_readme_arm_summary_quotes_notebook_08():
    baselines = _results("08_robot_arm")["metrics"]["baselines"]
    bullet = " ".join(_section("## What reproduces").split("* **The robot arm")[1].split())
    bullet = bullet.split("* **")[0]

    def joined(rows: list[str]) -> str:
        return " / ".join(f"{baselines[row]:.0f}" for row in rows) + " %"

    assert "RIG reaches " + joined(["RIG", "RIG + ACRO", "RIG + PCLaSt"]) in bullet
    cql = ["CQL (sparse)", "CQL + ACRO (sparse)", "CQL + PCLaSt (sparse)"]
    assert "CQL " + joined(cql) in bullet
    assert f"image fails with either reward ({baselines['PPO (dense)']:.0f} / " in bullet
    for name in ("ACRO", "PCLaSt"):
        rows = [f"PPO + {name} ({reward})" for reward in ("dense", "sparse")]
        assert joined(rows) in bullet, name


def _resolve(dotted: str) -> object:
    """The object ``pclast_lite.<dotted>``: the longest importable module, then attributes."""
    import importlib

    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            value = importlib.import_module(".".join(["pclast_lite", *parts[:cut]]))
        except ModuleNotFoundError:
            continue
        for name in parts[cut:]:
            value = getattr(value, name)
        return value
    raise AssertionError(f"pclast_lite.{dotted} does not exist")


def test_readme_paper_to_code_table_names_real_objects():
    section = _section("## From the paper to the code")
    rows = [line for line in section.splitlines() if line.startswith("| ") and "---" not in line]
    names = [
        name
        for row in rows[1:]
        for name in re.findall(r"`([a-z_]+(?:\.[A-Za-z_]+)+)`", row.split("|")[2])
    ]
    assert len(names) > 40, names
    for name in names:
        assert _resolve(name) is not None, name


def test_readme_layout_lists_every_package_and_module():
    block = re.search(r"```\n(pclast_lite/.*?)```", _section("## Layout"), flags=re.DOTALL)
    entries = dict(
        re.findall(r"^  (\w+/|[\w., ]+\.py)\s+(.*?)(?=^  \S|^\S)", block.group(1), re.M | re.S)
    )
    package = ROOT / "pclast_lite"
    folders = sorted(p.name + "/" for p in package.iterdir() if (p / "__init__.py").is_file())
    assert sorted(k for k in entries if k.endswith("/")) == folders
    for folder in folders:
        words = set(re.findall(r"[\w]+/?", entries[folder]))
        for path in sorted((package / folder).iterdir()):
            stem = path.stem if path.suffix == ".py" else path.name + "/"
            if stem != "__init__" and path.name != "__pycache__":
                assert stem in words, f"the layout of {folder} does not name {stem}"
    tools = {p.name for p in package.glob("*.py")} - {"__init__.py"}
    assert {t.strip() for k in entries if k.endswith(".py") for t in k.split(",")} == tools
