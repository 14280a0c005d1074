"""What every block prints with: the maze and representation names, Markdown tables, cells
and the verdicts of the reproduction table."""

from __future__ import annotations

from typing import Any

from pclast_lite.reporting import paper
from pclast_lite.reporting.docs.engine import Listing, Span, format_value

# The blocks: tables and derived facts, from the records through the library's reporting code.

MAZES = paper.MAZES
"""The maze columns, in the paper's order."""

TITLES = {"hallway": "Hallway", "rooms": "Rooms", "spiral": "Spiral"}

REPRESENTATION_NAMES = {
    "acro": "ACRO",
    "pclast": "PCLaSt",
    "inverse": "1-step inverse",
    "driml": "DRIML",
    "homer": "HOMER",
    "curl": "CURL",
}
"""Notebook 07's representations as the tables name them."""

QUALITIES = ("medium", "medium-expert", "expert")
"""The offline-RL dataset qualities of notebook 07's CQL runs."""

MAP_NAMES = {
    "joint": "joint ψ (paper)",
    "dm1": "d_m 1",
    "dm2": "d_m 2",
    "dm4": "d_m 4",
    "dm8": "d_m 8",
    "dm2-hard": "d_m 2, hard negatives",
    "quasimetric": "quasimetric",
}
"""The ``maps`` study's variants as the tables name them."""

NEAR_CHANCE = 0.9
"""A distractor probe whose error is at least this share of chance reads (next to) nothing of
the distractor: the representation is invariant to it."""


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    """A Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in rows])


def cell_text(cell: tuple[float, float] | list[float]) -> str:
    """A Table 1 cell ``(mean, s.e.)`` as ``mean ± s.e.``."""
    return f"{cell[0]:.1f} ± {cell[1]:.1f}"


def means_text(cells: list[Any], spec: str = ".1f") -> str:
    """The means of ``cells`` joined by " / "."""
    return " / ".join(format(c[0], spec) for c in cells)


def span_text(values: list[float], spec: str) -> str:
    """``values`` as the range ``low-high``."""
    return format_value(Span(min(values), max(values)), spec)


def maze_names(mazes: list[str]) -> str:
    """The mazes' titles as ``A, B and C`` (``no maze`` for none)."""
    return format_value(Listing(tuple(TITLES[m] for m in mazes))) if mazes else "no maze"


def minutes_text(seconds: float) -> str:
    """``seconds`` in minutes: one decimal below ten, none above."""
    minutes = seconds / 60
    return f"{minutes:.1f}" if minutes < 10 else f"{minutes:.0f}"


def verdict(holds: list[bool], labels: list[str] | None = None, what: str = "") -> str:
    """The verdict on a claim of several parts: it reproduces when every part holds, does not
    when none does, and partly (naming the ``labels`` that hold, after ``what``) otherwise."""
    if all(holds):
        return "reproduces"
    if not any(holds):
        return "does not reproduce"
    parts = labels or [str(i) for i in range(len(holds))]
    held = [part for part, ok in zip(parts, holds, strict=True) if ok]
    return f"partly: {what}{format_value(Listing(tuple(held)))}"


def count_verdict(held: int, total: int) -> str:
    """Like :func:`verdict`, for ``held`` parts of ``total``."""
    if held in (0, total):
        return verdict([held == total])
    return f"partly: {held} of {total}"
