"""Notebook 05's explorer: pick a named start-goal pair and the number of levels n, and watch the
n-level planner (each level's abstract path, the executed path, the episode as an animation).

Like every explorer of :mod:`pclast_lite.reporting.explorers`, a library function draws one view
and an :class:`~pclast_lite.reporting.explorers.Explorer` redraws it as its controls move.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import matplotlib.figure
import numpy as np

from pclast_lite.core.config.planning import PlannerConfig
from pclast_lite.envs.maze import Maze
from pclast_lite.evaluation.harness import Episode, EvaluationSet, run_episode
from pclast_lite.planning.hierarchy import Hierarchy
from pclast_lite.planning.planner import Planner
from pclast_lite.reporting.explorers import Explorer, View
from pclast_lite.reporting.plotting import draw_walls
from pclast_lite.representation.networks import PclastModel, RefinedNetworks


def abstract_paths(
    hierarchy: Hierarchy, mapped: np.ndarray, node_xy: list[np.ndarray], start: int, goal: int
) -> list[np.ndarray | None]:
    """Per abstraction level, the graph path from the start's cluster to the goal's, as the
    positions of its nodes (``None`` where the level's graph has no path).

    ``mapped`` is ψ∘φ of the two states ``(2, d)``; ``node_xy[i]`` the mean position of each
    cluster of level ``i``; ``start`` and ``goal`` index ``mapped``.
    """
    paths = []
    for level, xy in zip(hierarchy.levels, node_xy, strict=True):
        labels = level.assign(mapped)
        path = level.path(int(labels[start]), int(labels[goal]))
        paths.append(None if path is None else xy[path])
    return paths


def node_positions(
    hierarchy: Hierarchy, mapped_walk: np.ndarray, states: np.ndarray
) -> list[np.ndarray]:
    """Per level, where each cluster is: the mean walk position of its states (for drawing)."""
    positions = []
    for level in hierarchy.levels:
        labels = level.assign(mapped_walk)
        positions.append(np.array([states[labels == c].mean(axis=0) for c in range(level.k)]))
    return positions


def named_pairs(pairs: EvaluationSet) -> dict[str, int]:
    """Five pairs of the evaluation set by name, from the longest (most optimal steps) to the
    shortest; the names do not depend on how many pairs the set has."""
    order = np.argsort(-pairs.optimal_steps, kind="stable")
    picks = {
        "the longest": 0,
        "the 2nd longest": 1,
        "the 3rd longest": 2,
        "a middle one": len(order) // 2,
        "the shortest": len(order) - 1,
    }
    return {name: int(order[rank]) for name, rank in picks.items()}


@dataclass
class PlannerEpisodes:
    """Episodes of the n-level planner on named pairs, run once each and remembered."""

    model: PclastModel
    config: PlannerConfig
    hierarchy: Hierarchy
    pairs: EvaluationSet
    refined: RefinedNetworks | None
    seed: int
    node_xy: list[np.ndarray]
    """:func:`node_positions` of :attr:`hierarchy`."""

    def __post_init__(self) -> None:
        self.names = named_pairs(self.pairs)
        self._runs: dict[tuple[str, int], Episode] = {}

    def __call__(self, pair: str, levels: int) -> tuple[Episode, np.ndarray, np.ndarray]:
        """The episode of ``pair`` with ``levels`` levels, its start and its goal."""
        if pair not in self.names:
            raise ValueError(f"pair must be one of {list(self.names)}; got {pair!r}")
        index = self.names[pair]
        start, goal = self.pairs.starts[index], self.pairs.goals[index]
        if (pair, levels) not in self._runs:
            planner = Planner(
                self.model, self.config, self.hierarchy, levels, "pclast", self.seed, self.refined
            )
            budget = int(self.pairs.budgets[index])
            self._runs[pair, levels] = run_episode(planner, self.pairs.maze, start, goal, budget)
        return self._runs[pair, levels], start, goal

    def waypoints(self, start: np.ndarray, goal: np.ndarray) -> list[np.ndarray | None]:
        """Each level's abstract path from ``start`` to ``goal`` (:func:`abstract_paths`)."""
        mapped = self.model.map_latents(self.model.encode_positions(np.stack([start, goal])))
        return abstract_paths(self.hierarchy, mapped, self.node_xy, 0, 1)


def episode_view(
    maze: Maze,
    episodes: Callable[[str, int], tuple[Episode, np.ndarray, np.ndarray]],
    waypoints: Callable[[np.ndarray, np.ndarray], list[np.ndarray | None]],
) -> View:
    """One episode of the planner: the levels' abstract paths and the executed path.

    ``episodes(pair, levels)`` runs (or recalls) the episode of the named pair with ``levels``
    levels and returns it with its start and goal; ``waypoints(start, goal)`` gives the levels'
    abstract paths (:func:`abstract_paths`).
    """

    def draw(fig: matplotlib.figure.Figure, pair: str, levels: int) -> str:
        episode, start, goal = episodes(pair, levels)
        ax = fig.subplots()
        draw_walls(ax, maze)
        paths = waypoints(start, goal)
        for i, path in enumerate(paths[: levels - 1]):
            if path is not None:
                k = len(path)
                ax.plot(
                    *path.T, "o--", lw=1, ms=5, alpha=0.6, label=f"level {i + 2} path ({k} nodes)"
                )
        ax.plot(*episode.positions.T, "-", color="tab:red", lw=2, label="executed")
        ax.plot(*start, "ks", markersize=8, label="start")
        ax.plot(*goal, "k*", markersize=14, label="goal")
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
        verdict = "reached the goal" if episode.success else "did not reach the goal"
        steps = len(episode.positions) - 1
        ax.set_title(f"{pair}: {levels}-level planner, {steps} steps, {verdict}", fontsize=9)
        return f"{pair}, {levels} levels: {verdict} in {steps} steps"

    return draw


def episode_animation(maze: Maze, episode: Episode, start: np.ndarray, goal: np.ndarray) -> str:
    """The episode as an HTML animation (one frame per step, JavaScript controls)."""
    from matplotlib.animation import FuncAnimation

    fig = matplotlib.figure.Figure(figsize=(3.6, 3.6), dpi=60)
    ax = fig.subplots()
    draw_walls(ax, maze)
    ax.plot(*start, "ks", markersize=7)
    ax.plot(*goal, "k*", markersize=12)
    (trail,) = ax.plot([], [], "-", color="tab:red", lw=2)
    (agent,) = ax.plot([], [], "o", color="tab:red", markersize=8)

    def frame(t: int) -> tuple[Any, ...]:
        trail.set_data(*episode.positions[: t + 1].T)
        agent.set_data(episode.positions[t : t + 1].T)
        ax.set_title(f"step {t}", fontsize=9)
        return trail, agent

    animation = FuncAnimation(fig, frame, frames=len(episode.positions), interval=250, blit=False)
    return animation.to_jshtml(default_mode="once")


def planner_explorer(
    maze: Maze,
    episodes: Callable[[str, int], tuple[Episode, np.ndarray, np.ndarray]],
    waypoints: Callable[[np.ndarray, np.ndarray], list[np.ndarray | None]],
    pairs: list[str],
    max_levels: int,
) -> Explorer:
    """Notebook 05: pick a named start-goal pair and the number of levels; watch the path."""
    import ipywidgets as widgets

    controls = {
        "pair": widgets.Dropdown(options=pairs, description="pair"),
        "levels": widgets.IntSlider(value=2, min=1, max=max_levels, description="levels"),
    }
    view = episode_view(maze, episodes, waypoints)
    return Explorer(f"{maze.name}: the n-level planner", controls, view, (7.5, 5))
