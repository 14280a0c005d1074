"""The one table of what reproduces (README.md): each of the paper's claims, its number, ours
and the verdict."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from pclast_lite.reporting import paper
from pclast_lite.reporting.docs.common import (
    MAZES,
    NEAR_CHANCE,
    QUALITIES,
    REPRESENTATION_NAMES,
    TITLES,
    count_verdict,
    markdown_table,
    maze_names,
    means_text,
    span_text,
    verdict,
)
from pclast_lite.reporting.docs.engine import (
    Context,
    Listing,
    block,
    format_value,
)
from pclast_lite.reporting.docs.results import (
    TABLE2_NAMES,
    ablation_cell,
    arm_cell,
    claims,
    distractor_share,
    paper_cells,
    reported_cell,
)

# The one table of what reproduces (README.md).


def _claim_map(context: Context) -> list[str]:
    spearman = context.metrics("02_pclast_map")["spearman"]
    psi = [spearman[m]["psi_random"] for m in MAZES]
    phi = [spearman[m]["phi_random"] for m in MAZES]
    ours = f"Spearman ρ on random pairs: ψ {span_text(psi, '.2f')}, "
    ours += f"ACRO's φ {span_text(phi, '.2f')} (02)"
    holds = [a > b for a, b in zip(psi, phi, strict=True)]
    claim = "ψ's distances follow the geodesic distance, ACRO's φ's do not (§3.3, Fig. 4-5)"
    return [claim, "figures", ours, verdict(holds, [TITLES[m] for m in MAZES])]


def _claim_clusters(context: Context) -> list[str]:
    metrics = context.metrics("03_fragmentation")
    ours = [100 * metrics[m]["PCLaSt"] for m in MAZES]
    acro = [100 * metrics[m]["ACRO"] for m in MAZES]
    text = f"points cut off from their cluster by a wall: ψ {span_text(ours, '.1f')} %, "
    text += f"ACRO {span_text(acro, '.0f')} % (03)"
    holds = [a < b for a, b in zip(ours, acro, strict=True)]
    claim = "k-means on ψ gives clusters that respect the walls (Fig. 1, 4a-b, 5a-b)"
    return [claim, "figures", text, verdict(holds, [TITLES[m] for m in MAZES])]


def _claim_planner(row: str, label: str) -> Callable[[Context], list[str]]:
    def claim(context: Context) -> list[str]:
        from pclast_lite.reporting import tables

        ours = [context.table1[row, m] for m in MAZES]
        reported = [reported_cell(row, m) for m in MAZES]
        # Above the paper counts as reproducing a success rate; below by 2 s.e. does not.
        holds = [tables.z_gap(o, p) > -2 for o, p in zip(ours, reported, strict=True)]
        return [
            f"Table 1, {label} (Hallway / Rooms / Spiral, %)",
            means_text(reported),
            f"{means_text(ours)} (05)",
            verdict(holds, [TITLES[m] for m in MAZES], "within 2 s.e. on "),
        ]

    return claim


def _claim_cells(context: Context) -> list[str]:
    within, total = paper_cells(context, "within"), paper_cells(context, "all")
    return [
        "Table 1, every maze cell the paper reports",
        f"{total} cells",
        f"{within} within 2 combined s.e. of the paper's (06)",
        count_verdict(within, total),
    ]


def _claim_table1_claims(context: Context) -> list[str]:
    held, total = claims(context, "held"), claims(context, "all")
    return [
        "Table 1's claims: images fail, ACRO and PCLaSt help, the planner beats every "
        "model-free row (§4.2, §4.4)",
        f"{total} claims",
        f"{held} hold ([the list](docs/measured.md#table-1-notebook-06)) (06)",
        count_verdict(held, total),
    ]


def _claim_arm(context: Context) -> list[str]:
    from pclast_lite.reporting import tables
    from pclast_lite.reporting.tables import PAPER_SETTINGS

    row = "5-level + PCLaSt"
    reported = reported_cell(row, "arm")
    labels = {"": "the default", PAPER_SETTINGS: "the paper's settings"}
    cells = {suffix: arm_cell(context, row + suffix) for suffix in labels}
    holds = [tables.z_gap(cell, reported) > -2 for cell in cells.values()]
    ours = ", ".join(f"{cell[0]:.0f} ({labels[s]})" for s, cell in cells.items())
    return [
        "Table 1, Sawyer-Reach: the n-level planner (%)",
        f"{reported[0]:.1f}",
        f"planar arm, one seed: {ours} (08)",
        verdict(holds, list(labels.values()), "within 2 s.e. with "),
    ]


def _claim_arm_baselines(context: Context) -> list[str]:
    from pclast_lite.experiments.table1 import TABLE1_ROWS
    from pclast_lite.reporting import tables

    gaps = [tables.z_gap(arm_cell(context, r), reported_cell(r, "arm")) for r in TABLE1_ROWS]
    within = sum(abs(gap) < 2 for gap in gaps)
    return [
        "Table 1, Sawyer-Reach: the model-free rows",
        f"{len(gaps)} cells",
        f"{within} within 2 s.e.; most far above or below (06, 08)",
        count_verdict(within, len(gaps)),
    ]


def _claim_arm_conv_ppo(context: Context) -> list[str]:
    from pclast_lite.reporting import tables

    # "environment/reward/steps" -> [[CNN mean, s.e.], [Table 1's linear row: mean, s.e.]]
    conv = context.metrics("06_baselines")["conv_ppo"]
    reported, parts, linear, holds = [], [], [], []
    for reward in ("dense", "sparse"):
        cell = reported_cell(f"PPO ({reward})", "arm")
        reported.append(f"{cell[0]:.1f}")
        keys = [k for k in conv if k.startswith(f"arm/{reward}/")]
        keys.sort(key=lambda k: int(k.split("/")[2]))  # by budget
        linear.append(f"{conv[keys[0]][1][0]:.0f}")
        for key in keys:
            cnn = tuple(conv[key][0])
            parts.append(f"{cnn[0]:.0f} ({reward}, {int(key.split('/')[2]) // 1000}K steps)")
            holds.append(tables.z_gap(cnn, cell) > -2)
    return [
        "Table 1, Sawyer-Reach: PPO on the image (%, dense / sparse), read by a CNN",
        " / ".join(reported),
        f"NatureCNN, one seed: {', '.join(parts)}; a linear layer: {' / '.join(linear)} (06)",
        count_verdict(sum(holds), len(holds)),
    ]


def _claim_search(context: Context) -> list[str]:
    metrics = context.metrics("05_planning")
    ratios = [metrics["search_ratio_n2_over_n5"]["paper"][m] for m in MAZES]
    largest = max(metrics["scaling_hallway"], key=int)
    scale = metrics["scaling_hallway"][largest]
    speedup = scale["dijkstra_n2_ms"] / scale["dijkstra_n5_ms"]
    ours = f"{span_text(ratios, '.2f')}× at 32 clusters; "
    ours += f"{speedup:.1f}× at {largest} (Hallway) (05)"
    return [
        "n = 5 levels search faster than n = 2 (§4.4)",
        f"{paper.SEARCH_SPEEDUP}×",
        ours,
        verdict([min(ratios) > 1]) + ("" if min(ratios) > 1 else " at the paper's size"),
    ]


def _claim_exo_invariance(context: Context) -> list[str]:
    inverse = distractor_share(context, "inverse")
    contrastive = distractor_share(context, "contrastive")
    ordering = min(inverse) > max(contrastive)
    invariance = min(inverse) >= NEAR_CHANCE
    ours = f"a distractor probe's error over chance: inverse models {span_text(inverse, '.2f')}, "
    ours += f"contrastive {span_text(contrastive, '.2f')} (1 = nothing read) (07)"
    return [
        "inverse models ignore exogenous noise, contrastive ones keep it (§3.1, §4.6)",
        "theory",
        ours,
        verdict([ordering, invariance], ["the ordering", "invariance"]),
    ]


def _claim_exo_offline(context: Context) -> list[str]:
    metrics = context.metrics("07_exogenous_noise")
    # Means over the training seeds; each cell is [mean, standard error].
    offline = metrics["offline_rl_seeds"]
    best, pclast = [], []
    for quality in QUALITIES:
        scores = {r: offline[f"{quality}/{r}"][0] for r in REPRESENTATION_NAMES}
        best.append(max(scores, key=scores.get))
        pclast.append(scores["pclast"])
    winners = sorted({REPRESENTATION_NAMES[b] for b in best})
    seeds = len(metrics["seeds"])
    ours = f"CQL success, {' / '.join(QUALITIES)}, mean of {seeds} seeds: PCLaSt "
    ours += f"{format_value(pclast, '.0f')} %; best: {format_value(Listing(tuple(winners)))} (07)"
    return [
        "Fig. 7: PCLaSt gives offline RL its best scores under exogenous noise (§4.6)",
        "figure",
        ours,
        verdict([b == "pclast" for b in best], list(QUALITIES), "on "),
    ]


def _claim_kmax(context: Context) -> list[str]:
    from pclast_lite.reporting.ablation_tables import clearly_above

    values = list(context.settings.ablation.k_max_values)
    drop, rise = [], []
    for maze in MAZES:
        cells = [ablation_cell(context, "kmax", k, maze) for k in values]
        best = max(cells, key=lambda c: c["success_rate"])
        drop.append(clearly_above(best, cells[-1]))
        rise.append(any(clearly_above(c, cells[0]) for c in cells[1:]))
    dropping = maze_names([m for m, d in zip(MAZES, drop, strict=True) if d])
    rising = maze_names([m for m, r in zip(MAZES, rise, strict=True) if r])
    ours = f"K_max {values[-1]} clearly below the best K_max on {dropping}; "
    ours += f"a larger K_max clearly above K_max {values[0]} on {rising}"
    return [
        "Fig. 8: the planner improves with K_max, then drops when it is too large (§4.7)",
        "figure",
        ours + " (09)",
        verdict([all(rise), all(drop)], ["the rise", "the drop"]),
    ]


def _claim_clusters_count(context: Context) -> list[str]:
    from pclast_lite.reporting.ablation_tables import clearly_above

    counts = list(context.settings.ablation.cluster_counts)
    better = {}
    for maze in MAZES:
        cells = {k: ablation_cell(context, "clusters", k, maze) for k in counts}
        better[maze] = [k for k in counts[1:] if clearly_above(cells[k], cells[counts[0]])]
    found = [f"{TITLES[m]} ({', '.join(map(str, ks))})" for m, ks in better.items() if ks]
    return [
        "Fig. 9: more clusters help the 2-level planner (§4.7)",
        "figure",
        f"k clearly above k = {counts[0]}: {', '.join(found) if found else 'none'} (09)",
        verdict([bool(better[m]) for m in MAZES], [TITLES[m] for m in MAZES], "on "),
    ]


def _claim_table2(context: Context) -> list[str]:
    from pclast_lite.reporting.ablation_tables import clearly_above

    psi = [ablation_cell(context, "table2", "psi", m) for m in MAZES]
    phi = [ablation_cell(context, "table2", "phi", m) for m in MAZES]
    reported = {v: [paper.TABLE2[n][m] for m in MAZES] for v, n in TABLE2_NAMES.items()}

    def means(cells: list[dict[str, Any]]) -> str:
        return " / ".join(f"{c['success_rate']:.1f}" for c in cells)

    return [
        "Table 2: PCLaSt's ψ plans better than the contrastive loss on φ itself (%)",
        f"{means_text(reported['psi'])} vs {means_text(reported['phi'])}",
        f"{means(psi)} vs {means(phi)} (09)",
        verdict(
            [clearly_above(a, b) for a, b in zip(psi, phi, strict=True)],
            [TITLES[m] for m in MAZES],
            "on ",
        ),
    ]


_REPRODUCTION: tuple[Callable[[Context], list[str]], ...] = (
    _claim_map,
    _claim_clusters,
    _claim_planner("5-level + PCLaSt (paper's settings)", "5-level planner, the paper's settings"),
    _claim_planner("5-level + PCLaSt", "5-level planner, our default"),
    _claim_planner(
        "low-level + PCLaSt (paper's settings)", "low-level planner, the paper's settings"
    ),
    _claim_planner("low-level + PCLaSt", "low-level planner, our default"),
    _claim_cells,
    _claim_table1_claims,
    _claim_search,
    _claim_arm,
    _claim_arm_baselines,
    _claim_arm_conv_ppo,
    _claim_exo_invariance,
    _claim_exo_offline,
    _claim_kmax,
    _claim_clusters_count,
    _claim_table2,
)
"""The rows of :func:`reproduction`, each ``context -> [claim, paper, ours, verdict]``."""


@block
def reproduction(context: Context) -> str:
    """The paper's claims, its numbers, ours and whether they reproduce: one table."""
    rows = [claim(context) for claim in _REPRODUCTION]
    return markdown_table(["the paper's claim", "paper", "ours (notebook)", "verdict"], rows)
