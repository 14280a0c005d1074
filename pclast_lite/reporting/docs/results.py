"""The blocks of results: Table 1 (notebooks 05, 06, 08), the planner, exogenous-noise, arm and
ablation tables, each read from the committed records through the library's reporting code."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from pclast_lite.reporting import paper
from pclast_lite.reporting.docs.common import (
    MAP_NAMES,
    MAZES,
    QUALITIES,
    REPRESENTATION_NAMES,
    TITLES,
    cell_text,
    markdown_table,
    means_text,
)
from pclast_lite.reporting.docs.engine import (
    Context,
    DocsError,
    block,
    select,
)

# Table 1 (notebooks 05, 06 and 08, the sweep's records).


@block
def paper_value(context: Context, name: str, *keys: str) -> Any:
    """A number the paper reports: ``name`` in :mod:`pclast_lite.reporting.paper` (``TABLE1``,
    ``SEARCH_SPEEDUP``, ...), then ``keys`` as in a results value."""
    if not name.isupper() or not hasattr(paper, name):
        raise DocsError(f"pclast_lite.reporting.paper has no table or number {name!r}")
    return select(getattr(paper, name), list(keys))


def reported_cell(row: str, column: str) -> tuple[float, float] | None:
    """The paper's Table 1 cell of our ``row`` and ``column`` (``None`` where it reports none)."""
    from pclast_lite.reporting import tables

    return paper.cell(paper.TABLE1, tables.base_row(row), tables.paper_column(column))


@block
def table1(context: Context) -> str:
    """Table 1 with the paper's values: every row, the three mazes and the arm."""
    from pclast_lite.experiments.table1 import ARM, TABLE1_ROWS
    from pclast_lite.reporting import tables

    header = ["row", *(f"{TITLES[m]} (ours / paper)" for m in MAZES), "Arm (ours / Sawyer-Reach)"]
    rows = []
    for row in (*TABLE1_ROWS, *tables.ALL_PLANNER_ROWS):
        cells = [
            f"{cell_text(context.table1[row, column])} / "
            + paper.text(paper.TABLE1, tables.base_row(row), tables.paper_column(column))
            for column in (*MAZES, ARM)
        ]
        rows.append([row, *cells])
    return markdown_table(header, rows)


@block
def headline(context: Context) -> str:
    """The planner rows of Table 1 against the paper's, the mazes only."""
    from pclast_lite.reporting.tables import PAPER_SETTINGS

    rows = []
    for levels, paper_name in (("5-level", "n-level planner (its Table 1)"), ("low-level", "")):
        row = f"{levels} + PCLaSt"
        reported = [reported_cell(row, m) for m in MAZES]
        rows.append([f"the paper's {paper_name or row}", *(f"{c[0]:.1f}" for c in reported)])
        for suffix, what in (("", "our default planner"), (PAPER_SETTINGS, "the paper's settings")):
            cells = [context.table1[row + suffix, m] for m in MAZES]
            rows.append([f"{row}, {what}", *(cell_text(c) for c in cells)])
    return markdown_table(["planner", *(TITLES[m] for m in MAZES)], rows)


@block
def paper_cells(context: Context, which: str) -> int:
    """How many maze cells of Table 1 the paper reports (``all``), or how many of ours are
    within 2 combined standard errors of them (``within``)."""
    from pclast_lite.experiments.table1 import TABLE1_ROWS
    from pclast_lite.reporting import tables

    gaps = tables.paper_gaps(context.table1, (*TABLE1_ROWS, *tables.ALL_PLANNER_ROWS), MAZES)
    if which not in ("all", "within"):
        raise DocsError(f"paper_cells takes all or within; got {which!r}")
    return len(gaps) if which == "all" else sum(abs(gap) < 2 for gap in gaps.values())


@block
def claims(context: Context, which: str = "list") -> Any:
    """The paper's claims about Table 1 checked on our table: a bullet ``list``, or the
    number that ``held``, of ``all``, or the sentences that ``failed``."""
    from pclast_lite.reporting import tables

    checked = tables.check_claims(context.table1)
    if which == "list":
        return "\n".join(f"* {'holds' if ok else 'fails'}: {c}" for c, ok in checked.items())
    if which == "held":
        return sum(checked.values())
    if which == "all":
        return len(checked)
    if which == "failed":
        return "; ".join(claim for claim, ok in checked.items() if not ok)
    raise DocsError(f"claims takes list, held, all or failed; got {which!r}")


def arm_cell(context: Context, row: str) -> tuple[float, float]:
    """Our arm cell of ``row``: one seed, so its error is the binomial one of its pairs, as in
    notebook 06."""
    from pclast_lite.experiments.table1 import ARM
    from pclast_lite.reporting import tables

    return tables.seed_cell([context.table1[row, ARM][0]], context.settings.arm.pairs)


# Notebook 05.


@block
def planner_table(context: Context) -> str:
    """Notebook 05's planner rows, the paper's settings then ours, with SPL and the paper."""
    from pclast_lite.experiments.planner_rows import PLANNER_ROWS
    from pclast_lite.reporting.tables import PAPER_SETTINGS

    metrics = context.metrics("05_planning")
    rows = []
    for key, suffix in (("paper_table", PAPER_SETTINGS), ("table", "")):
        for row in PLANNER_ROWS:
            values = [metrics[key][f"{row} | {m}"] for m in MAZES]
            reported = [reported_cell(row, m) for m in MAZES]
            paper_text = "-" if None in reported else means_text(reported)
            rows.append(
                [
                    row + suffix,
                    *(cell_text(v["success_rate"]) for v in values),
                    " / ".join(f"{v['spl'][0]:.2f}" for v in values),
                    paper_text if suffix == PAPER_SETTINGS else "-",
                ]
            )
    header = ["planner", *(TITLES[m] for m in MAZES), "SPL (H / R / S)", "paper (H / R / S)"]
    return markdown_table(header, rows)


@block
def step_ms(context: Context, row: str) -> list[float]:
    """The milliseconds of one MPC step (encode + search + solve) of notebook 05's ``row``
    with the default planner, per maze."""
    table = context.metrics("05_planning")["table"]
    parts = ("encode_ms", "search_ms", "solve_ms")
    return [sum(table[f"{row} | {m}"][p][0] for p in parts) for m in MAZES]


# Notebook 07.


@block
def exo_table(context: Context) -> str:
    """Notebook 07's probes, fragmentation and offline CQL per representation."""
    metrics = context.metrics("07_exogenous_noise")
    rows = []
    for key, name in REPRESENTATION_NAMES.items():
        probe, clean = metrics["probes"][key], metrics["noise_free_probes"].get(key)
        agent = f"{probe['agent_px']:.2f}" + (f" / {clean['agent_px']:.2f}" if clean else "")
        frag = f"{100 * metrics['fragmentation'][key]:.1f} %"
        if key in metrics["noise_free_fragmentation"]:
            frag += f" / {100 * metrics['noise_free_fragmentation'][key]:.1f} %"
        scores = [metrics["offline_rl"][f"{q}/{key}"]["success_rate"] for q in QUALITIES]
        share = f"{probe['distractor_share_of_chance']:.2f}"
        rows.append([name, agent, share, frag, " / ".join(f"{s:.0f}" for s in scores)])
    header = [
        "representation",
        "agent probe px (noise / noise-free)",
        "distractor probe / chance",
        "fragmentation (noise / noise-free)",
        "CQL success % (medium / medium-expert / expert)",
    ]
    return markdown_table(header, rows)


def exo_groups() -> tuple[list[str], list[str]]:
    """Notebook 07's inverse-model and contrastive representations."""
    from pclast_lite.representation.registry import OBJECTIVES, REPRESENTATIONS

    return [r for r in REPRESENTATIONS if r not in OBJECTIVES], list(OBJECTIVES)


@block
def distractor_share(context: Context, group: str) -> list[float]:
    """The distractor probe's error over chance of notebook 07's ``inverse`` (inverse-model)
    or ``contrastive`` representations."""
    inverse, contrastive = exo_groups()
    if group not in ("inverse", "contrastive"):
        raise DocsError(f"distractor_share takes inverse or contrastive; got {group!r}")
    probes = context.metrics("07_exogenous_noise")["probes"]
    return [
        probes[r]["distractor_share_of_chance"]
        for r in (inverse if group == "inverse" else contrastive)
    ]


# Notebook 08.


@block
def arm_planner_table(context: Context) -> str:
    """Notebook 08's planner rows with both planner configurations, and random actions."""
    record = context.record("08_robot_arm")
    planner = record["metrics"]["planner"]

    def text(summary: dict[str, float]) -> str:
        return f"{summary['success_rate']:.0f} % / {summary['spl']:.2f}"

    rows = [
        [row, text(planner[f"paper/{row}"]), text(planner[f"default/{row}"])]
        for row in record["config"]["arm"]["planner_rows"]
    ]
    rows.append(["random actions", text(planner["random actions"]), ""])
    header = [
        "planner row",
        "paper's settings: success / SPL",
        "default (joint networks): success / SPL",
    ]
    return markdown_table(header, rows)


@block
def arm_baselines_table(context: Context) -> str:
    """Notebook 06's model-free rows on the arm next to the paper's Sawyer-Reach column."""
    baselines = context.metrics("08_robot_arm")["baselines"]
    rows = [
        [row, f"{rate:.0f} %", f"{paper.TABLE1[row][paper.SAWYER][0]:.0f} %"]
        for row, rate in baselines.items()
    ]
    return markdown_table(["model-free row", "ours", "paper (Sawyer-Reach)"], rows)


# Notebook 09 (the ablation sweep's records).


def ablation_cell(context: Context, study: str, value: object, maze: str) -> dict[str, Any]:
    """One cell of the ablation grid: its numeric metrics averaged over the study's seeds."""
    records = context.ablations
    first = records[study, str(value), maze, records.seeds[study][0]]["metrics"]
    numeric = tuple(k for k, v in first.items() if isinstance(v, int | float))
    return records.cell(study, value, maze, numeric)


def _seeds_text(cell: dict[str, Any]) -> str:
    return f"{cell['success_rate']:.1f} ± {cell['success_se']:.1f}"


@block
def maps_table(context: Context) -> str:
    """The ``maps`` study: Spearman on random / local / across-wall pairs; success / SPL."""
    variants = context.settings.ablation.map_variants
    unnamed = [v for v in variants if v not in MAP_NAMES]
    if unnamed:
        raise DocsError(f"MAP_NAMES has no name for the map variants {unnamed}")
    rows = []
    for variant in variants:
        cells = [ablation_cell(context, "maps", variant, m) for m in MAZES]
        rows.append(
            [MAP_NAMES[variant]]
            + [
                f"{c['spearman_random']:.3f} / {c['spearman_local']:.3f} / "
                f"{c['spearman_wall']:.3f}; {c['success_rate']:.0f} / {c['spl']:.2f}"
                for c in cells
            ]
        )
    return markdown_table(["map", *(TITLES[m] for m in MAZES)], rows)


def _study_table(
    context: Context, study: str, values: tuple[Any, ...], label: str, text: Callable[..., str]
) -> str:
    """One row per value of the ablation ``study`` (named ``label`` with the value), one column
    per maze, each cell ``text(cell)``."""
    rows = [
        [label.format(value)] + [text(ablation_cell(context, study, value, m)) for m in MAZES]
        for value in values
    ]
    return markdown_table([label.split()[0], *(TITLES[m] for m in MAZES)], rows)


@block
def kmax_table(context: Context) -> str:
    """The ``kmax`` study: φ's probe, the 5-level planner's success ± s.e. / SPL."""
    return _study_table(
        context,
        "kmax",
        context.settings.ablation.k_max_values,
        "K_max {}",
        lambda c: f"{c['probe_rmse_px']:.2f} px; {_seeds_text(c)} / {c['spl']:.2f}",
    )


@block
def clusters_table(context: Context) -> str:
    """The ``clusters`` study: success ± s.e. / SPL / search ms per step."""
    return _study_table(
        context,
        "clusters",
        context.settings.ablation.cluster_counts,
        "k = {}",
        lambda c: f"{_seeds_text(c)} / {c['spl']:.2f} / {c['search_ms']:.2f}",
    )


TABLE2_NAMES = {"phi": "φ + contrastive", "psi": "PCLaSt"}
"""The ``table2`` study's values as paper Table 2 names them."""


@block
def table2_table(context: Context) -> str:
    """The ``table2`` study: success ± s.e. / SPL / Spearman on random pairs; the paper's."""
    rows = []
    for value, name in TABLE2_NAMES.items():
        cells = [ablation_cell(context, "table2", value, m) for m in MAZES]
        rows.append(
            [name]
            + [f"{_seeds_text(c)} / {c['spl']:.2f} / {c['spearman_random']:.3f}" for c in cells]
        )
    reported = [
        " / ".join(f"{paper.TABLE2[name][m][0]:.1f}" for name in TABLE2_NAMES.values())
        for m in MAZES
    ]
    rows.append(["the paper (φ + contrastive / PCLaSt)", *reported])
    return markdown_table(["Table 2", *(TITLES[m] for m in MAZES)], rows)


@block
def ablation(context: Context, study: str, values: str, mazes: str, metric: str) -> list[float]:
    """A metric of the ablation cells (means over the study's seeds) of ``study``, for each of
    ``values`` (``a,b``) and then each of ``mazes`` (``*``: all three), as
    ``ablation[kmax][1,50][hallway][success_rate]``."""
    chosen = MAZES if mazes == "*" else [m.strip() for m in mazes.split(",")]
    return [
        ablation_cell(context, study, value.strip(), maze)[metric]
        for value in values.split(",")
        for maze in chosen
    ]


@block
def ablation_hours(context: Context, seed: str = "*") -> float:
    """Core-hours the ablation sweep's records took: in all (``*``), of one ``seed``, or
    ``on 2 cores`` (in all, over the two cores that ran it, one run on each at a time)."""
    compute = context.ablations.compute()
    if seed == "on 2 cores":
        return compute["core_hours"] / 2
    return compute["core_hours"] if seed == "*" else compute["core_hours_by_seed"][int(seed)]


@block
def ablation_runs(context: Context, seed: str = "*") -> int:
    """How many records the ablation sweep has, in all or of one ``seed``."""
    return sum(seed in ("*", str(key[3])) for key in context.ablations)
