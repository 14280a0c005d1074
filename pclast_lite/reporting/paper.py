"""The numbers the paper reports, typed once, as printed (Koul et al., ICML 2024).

Every comparison with the paper reads them from here. A cell is ``(mean, standard error)`` in
percent success, or ``None`` where the paper prints no value. Values keep the paper's own
rounding, which differs between tables (Table 1 prints the 5-level planner on Rooms as
89.52 ± 10.21, Table 2 the same runs as 89.6 ± 10.2).
"""

from __future__ import annotations

Cell = tuple[float, float] | None
"""A cell of a table: ``(mean, standard error)`` in %, or ``None`` where there is no value."""

MAZES = ("hallway", "rooms", "spiral")
"""The maze columns of Tables 1 and 2, in the paper's order."""

SAWYER = "sawyer-reach"
"""The robot-arm column of Table 1."""

TABLE1_SEEDS = 5
"""Table 1's caption: "estimated over 5 random seeds"."""

TABLE1: dict[str, dict[str, Cell]] = {
    "PPO (dense)": {
        "hallway": (6.7, 0.6),
        "rooms": (7.5, 7.1),
        "spiral": (11.2, 7.7),
        SAWYER: (86.00, 5.367),
    },
    "PPO + ACRO (dense)": {
        "hallway": (10.0, 4.1),
        "rooms": (23.3, 9.4),
        "spiral": (23.3, 11.8),
        SAWYER: (84.00, 6.066),
    },
    "PPO + PCLaSt (dense)": {
        "hallway": (66.7, 18.9),
        "rooms": (43.3, 19.3),
        "spiral": (61.7, 6.2),
        SAWYER: (78.00, 3.347),
    },
    "PPO (sparse)": {
        "hallway": (1.7, 2.4),
        "rooms": (0.0, 0.0),
        "spiral": (0.0, 0.0),
        SAWYER: (68.00, 8.198),
    },
    "PPO + ACRO (sparse)": {
        "hallway": (21.7, 8.5),
        "rooms": (5.0, 4.1),
        "spiral": (11.7, 8.5),
        SAWYER: (92.00, 4.382),
    },
    "PPO + PCLaSt (sparse)": {
        "hallway": (50.0, 18.7),
        "rooms": (6.7, 6.2),
        "spiral": (46.7, 26.2),
        SAWYER: (82.00, 5.933),
    },
    "CQL (sparse)": {
        "hallway": (3.3, 4.7),
        "rooms": (0.0, 0.0),
        "spiral": (0.0, 0.0),
        SAWYER: (32.00, 5.93),
    },
    "CQL + ACRO (sparse)": {
        "hallway": (15.0, 7.1),
        "rooms": (33.3, 12.5),
        "spiral": (21.7, 10.3),
        SAWYER: (68.00, 5.22),
    },
    "CQL + PCLaSt (sparse)": {
        "hallway": (40.0, 0.5),
        "rooms": (23.3, 12.5),
        "spiral": (20.0, 8.2),
        SAWYER: (74.00, 4.56),
    },
    "RIG": {
        "hallway": (0.0, 0.0),
        "rooms": (0.0, 0.0),
        "spiral": (3.0, 0.2),
        SAWYER: (100.0, 0.0),
    },
    "RIG + ACRO": {
        "hallway": (15.0, 3.5),
        "rooms": (4.0, 1.0),
        "spiral": (12.0, 0.2),
        SAWYER: (100.0, 0.0),
    },
    "RIG + PCLaSt": {
        "hallway": (10.0, 0.5),
        "rooms": (4.0, 1.8),
        "spiral": (10.0, 0.1),
        SAWYER: (90.0, 5.0),
    },
    "low-level + PCLaSt": {
        "hallway": (86.7, 3.4),
        "rooms": (69.3, 3.4),
        "spiral": (50.0, 4.3),
        SAWYER: None,
    },
    "5-level + PCLaSt": {
        "hallway": (97.78, 4.91),
        "rooms": (89.52, 10.21),
        "spiral": (89.11, 10.38),
        SAWYER: (95.0, 1.54),
    },
}
"""Table 1, success rate (%) by row and column. The paper's "n-Level Planner" row has n = 5
(its caption), named here as the planner rows of :mod:`pclast_lite.experiments.planner_rows` are."""

LOW_LEVEL_ACRO = "fails in all the cases"
"""§4.4 on the low-level planner with the ACRO cost (no number is given)."""

TABLE2_SEEDS = 3
"""Table 2's caption: "Scores are reported over 3 seeds with K_max = 10"."""

TABLE2: dict[str, dict[str, Cell]] = {
    "φ + contrastive": {"hallway": (89.3, 8.1), "rooms": (79.3, 9.2), "spiral": (81.3, 10.0)},
    "PCLaSt": {"hallway": (97.8, 4.9), "rooms": (89.6, 10.2), "spiral": (89.2, 10.3)},
}
"""Table 2: the n-level planner with the contrastive loss on φ itself, against PCLaSt's ψ."""

SEARCH_MS = {2: 0.265, 5: 0.07}
"""§4.4: high-level planning time per waypoint (ms) with n = 2 and n = 5 levels."""

SEARCH_SPEEDUP = 3.8
"""§4.4: "3.8x computational time efficiency improvement" of n = 5 over n = 2."""


def cell(table: dict[str, dict[str, Cell]], row: str, column: str) -> Cell:
    """The paper's ``(mean, s.e.)`` of ``row`` in ``column``, ``None`` where it has none."""
    return table.get(row, {}).get(column)


def text(table: dict[str, dict[str, Cell]], row: str, column: str) -> str:
    """A cell as printed in comparisons: ``"97.8 ± 4.9"``, or ``"-"`` where the paper has none."""
    value = cell(table, row, column)
    return "-" if value is None else f"{value[0]:.1f} ± {value[1]:.1f}"
