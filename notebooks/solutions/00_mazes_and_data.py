"""Worked solutions to the "Try this" exercises of notebook 00, mazes and data.

Run every exercise with ``python notebooks/solutions/00_mazes_and_data.py``, or one of them
with ``python notebooks/solutions/00_mazes_and_data.py 2``. The sizes are those of the profile
that ``PCLAST_PROFILE`` names: ``full`` (the default, the notebook's own sizes) or ``quick``
(the tests').
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np

import pclast_lite as pl
from pclast_lite.envs import GRID_SIZE, pixel_center

MINE = pl.Maze(walls=[(0.5, 0.0, 0.5, 0.9), (0.0, 0.5, 0.4, 0.5)], name="mine")
"""The exercise's own maze: a long wall with a door at the top and a shelf on its left."""

INNERMOST = ((0.4, 0.8), (0.25, 0.5))
"""The Spiral's innermost corridor as an x range and a y range: the pocket inside its last
turn, entered between x = 0.6 and 0.8 at y = 0.5."""


def blocked_fraction(dataset: pl.TransitionDataset) -> float:
    """Share of the walk's steps that a wall cut short (notebook 00's measure)."""
    moved = dataset.next_positions - dataset.positions
    return float(np.mean(np.any(np.abs(moved - dataset.actions) > 1e-9, axis=1)))


def free_cells(maze: pl.Maze) -> int:
    """Observation pixels whose centre is free: the cells coverage is counted over."""
    rows, cols = np.divmod(np.arange(GRID_SIZE * GRID_SIZE), GRID_SIZE)
    return int(maze.is_free(pixel_center(rows, cols)).sum())


def exercise_1(settings: pl.Settings) -> dict[str, object]:
    """A maze of your own: one line of walls, its walk, its coverage and its geodesic field.

    ``pl.Maze`` takes the wall segments; ``pl.get_dataset`` collects (and caches) the profile's walk
    in it, and ``pl.GeodesicOracle`` gives the distance field from a corner. The walk covers nearly
    every free cell, as in the presets: a door is no obstacle to a random walk of this length. The
    field shows the maze's shape: two points a hand apart on either side of the long wall are far
    apart along the free space, since the only way round is the door at the top. Both are asserted:
    coverage of at least 95 %, and a geodesic more than three times the straight line for that pair.
    """
    dataset = pl.get_dataset(MINE, settings.data)
    oracle = pl.GeodesicOracle(MINE)
    field = oracle.distance_field(np.array([0.1, 0.1]))
    a, b = np.array([[0.45, 0.2]]), np.array([[0.55, 0.2]])
    geodesic = float(oracle.distance(a, b)[0])
    straight = float(np.linalg.norm(a - b))
    out = {
        "transitions": len(dataset),
        "coverage": dataset.coverage(),
        "blocked_fraction": blocked_fraction(dataset),
        "largest_geodesic_from_corner": float(field[np.isfinite(field)].max()),
        "pair_straight": straight,
        "pair_geodesic": geodesic,
    }
    assert out["coverage"] >= 0.95, out
    assert geodesic > 3 * straight, out
    return out


def exercise_2(settings: pl.Settings) -> dict[str, object]:
    """Coverage against the walk's length on the Spiral, and when its innermost corridor fills.

    ``pl.collect(maze, n, seed=0)`` draws the same start and the same actions for every n, so the
    shorter walks are the first steps of the longer one: the exercise's 20K, 50K and 100K steps are
    taken here as prefixes of the profile's cached walk (``pl.get_dataset``, which is ``pl.collect``
    of its length), beside that whole walk. Coverage can therefore only grow with n (asserted). The
    innermost corridor is the pocket inside the last turn; ``innermost_filled_at`` is the step at
    which the profile's walk has visited every one of its free cells, the answer to "how many steps
    does it need". The answer depends on where the walk starts: seed 0 starts inside that pocket
    (asserted), so most of its cells are visited early, its median cell before the maze's median
    cell (also asserted). A walk that starts elsewhere (another seed) reaches the pocket only after
    the whole spiral.
    """
    longest = pl.get_dataset(pl.SPIRAL, settings.data)
    sizes = [n for n in (20_000, 50_000, 100_000) if n < len(longest)] + [len(longest)]
    walks = {
        n: dataclasses.replace(longest, states=longest.states[: n + 1], actions=longest.actions[:n])
        for n in sizes
    }
    coverage = {n: walk.coverage() for n, walk in walks.items()}
    visited = pl.position_to_index(longest.states)
    cells, first_visit = np.unique(visited, return_index=True)
    centres = pixel_center(*np.divmod(cells, GRID_SIZE))
    free = pl.SPIRAL.is_free(centres)
    (x0, x1), (y0, y1) = INNERMOST
    inner = free & (centres[:, 0] > x0) & (centres[:, 0] < x1)
    inner &= (centres[:, 1] > y0) & (centres[:, 1] < y1)
    start = longest.states[0]
    out = {
        "start": start.tolist(),
        "coverage_by_steps": coverage,
        "innermost_cells_visited": int(inner.sum()),
        "innermost_filled_at": int(first_visit[inner].max()),
        "innermost_median_first_visit": float(np.median(first_visit[inner])),
        "maze_median_first_visit": float(np.median(first_visit[free])),
    }
    assert all(np.diff([coverage[n] for n in sizes]) >= 0), out
    assert x0 < start[0] < x1 and y0 < start[1] < y1, out
    assert out["innermost_median_first_visit"] < out["maze_median_first_visit"], out
    return out


def exercise_3(settings: pl.Settings) -> dict[str, object]:
    """Thicker walls: Hallway with ``wall_thickness=0.04`` against the preset's 0.018.

    The same walk (seed, length) in both: thicker walls leave fewer free cells, and the mass meets a
    wall more often, so a larger share of its steps is cut short; both are asserted. Coverage of the
    remaining free cells stays high (the printed values): the doors are narrower but a random walk
    of this length still passes them.
    """
    thick = dataclasses.replace(pl.HALLWAY, wall_thickness=0.04, name="hallway-thick")
    walks = {
        "preset": pl.get_dataset(pl.HALLWAY, settings.data),
        "thick": pl.get_dataset(thick, settings.data),
    }
    mazes = {"preset": pl.HALLWAY, "thick": thick}
    out: dict[str, object] = {}
    for name, walk in walks.items():
        out[name] = {
            "free_cells": free_cells(mazes[name]),
            "coverage": walk.coverage(),
            "blocked_fraction": blocked_fraction(walk),
        }
    preset, wide = out["preset"], out["thick"]
    assert wide["free_cells"] < preset["free_cells"], out
    assert wide["blocked_fraction"] > preset["blocked_fraction"], out
    return out


EXERCISES = (exercise_1, exercise_2, exercise_3)


if __name__ == "__main__":
    from _run import run

    sys.exit(run(EXERCISES, sys.argv[1:]))
