"""Maze figures: walls drawn over image-layout fields (visits, distances, later clusters)."""

from __future__ import annotations

from typing import Any

import matplotlib.axes
import matplotlib.pyplot as plt
import numpy as np

from pclast_lite.envs.maze import Maze


def draw_walls(ax: matplotlib.axes.Axes, maze: Maze, color: str = "black") -> None:
    """Draw the walls of ``maze`` at their true thickness on ``ax`` in unit-square coordinates."""
    points_per_unit = ax.get_window_extent().width / ax.figure.dpi * 72.0
    width = max(maze.wall_thickness * points_per_unit, 1.0)
    for x1, y1, x2, y2 in maze.segments:
        ax.plot([x1, x2], [y1, y2], color=color, linewidth=width, solid_capstyle="round")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def show_field(
    ax: matplotlib.axes.Axes, maze: Maze, field: np.ndarray, **imshow: Any
) -> matplotlib.image.AxesImage:
    """Show a ``(100, 100)`` image-layout field (row 0 at the top) with the walls on top."""
    values = np.where(np.isfinite(field), field, np.nan)
    image = ax.imshow(
        values, extent=(0, 1, 0, 1), origin="upper", interpolation="nearest", **imshow
    )
    draw_walls(ax, maze)
    return image


def show_clusters(
    ax: matplotlib.axes.Axes,
    maze: Maze,
    positions: np.ndarray,
    labels: np.ndarray,
    max_points: int = 40_000,
    seed: int = 0,
) -> None:
    """Scatter ``positions`` colored by cluster ``labels``, with the walls drawn on top."""
    positions = np.asarray(positions)
    labels = np.asarray(labels)
    if len(positions) > max_points:
        keep = np.random.default_rng(seed).choice(len(positions), max_points, replace=False)
        positions, labels = positions[keep], labels[keep]
    cmap = plt.get_cmap("tab20", int(labels.max()) + 1)
    ax.scatter(positions[:, 0], positions[:, 1], c=labels, cmap=cmap, s=1.5, linewidths=0)
    draw_walls(ax, maze)


def show_graph(
    ax: matplotlib.axes.Axes,
    maze: Maze,
    node_xy: np.ndarray,
    edges: list[tuple[int, int]],
    path: list[int] | None = None,
    color: str = "tab:blue",
) -> None:
    """Draw an abstract graph at ``node_xy`` ``(k, 2)`` over the maze; ``path`` in red on top.

    ``node_xy`` places each cluster for the eye only (for instance the mean true position of
    its members); the planner never sees it.
    """
    draw_walls(ax, maze, color="0.3")
    for i, j in edges:
        ax.plot(*node_xy[[i, j]].T, color=color, linewidth=0.8, alpha=0.6, zorder=2)
    ax.scatter(*node_xy.T, s=18, color=color, zorder=3)
    if path:
        ax.plot(*node_xy[path].T, color="tab:red", linewidth=2.2, zorder=4)
        ax.scatter(*node_xy[path].T, s=30, color="tab:red", zorder=5)


def show_paths(
    ax: matplotlib.axes.Axes,
    maze: Maze,
    paths: dict[str, tuple[np.ndarray, str]],
    start: np.ndarray,
    goal: np.ndarray,
) -> None:
    """Executed trajectories ``{label: (positions (T, 2), color)}`` from ``start`` to ``goal``."""
    draw_walls(ax, maze)
    for label, (positions, color) in paths.items():
        ax.plot(
            *np.asarray(positions).T, "-o", color=color, markersize=2.5, linewidth=1.4, label=label
        )
    # Labelled, so that a legend explains the markers as well as the paths.
    ax.plot(*start, "ks", markersize=7, label="start")
    ax.plot(*goal, "k*", markersize=13, label="goal (circle: the 0.03 success radius)")
    ax.add_patch(plt.Circle(tuple(goal), 0.03, fill=False, color="black", linewidth=0.8))
