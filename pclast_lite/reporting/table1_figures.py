"""Notebook 06's figures: Table 1 against the paper, and the learning curves of its records.

The records are the Table 1 sweep's (:mod:`pclast_lite.experiments.table1`): each holds its run
(method, representation, reward, maze, seed) and a learning curve measured on the curve pairs.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Any

import matplotlib.axes
import matplotlib.figure
import matplotlib.pyplot as plt
import numpy as np

from pclast_lite.experiments.table1 import ARM, Run
from pclast_lite.reporting import paper
from pclast_lite.reporting.tables import Table, base_row, paper_column

Curves = dict[tuple[str, str], list[dict[str, Any]]]
"""``(legend label, column) -> the curves of that row's seeds``."""


def column_title(column: str) -> str:
    """A column's panel title: the maze's name, or the arm with the paper's name for it."""
    return "arm (Sawyer-Reach)" if column == ARM else column


def learning_curves(
    records: Iterable[dict[str, Any]], method: str, keep: Callable[[Run], bool] | None = None
) -> Curves:
    """The curves of ``method``'s records (``ppo``, ``cql`` or ``rig``) that ``keep`` accepts,
    grouped by row and column; a row's label drops its reward when ``keep`` fixes one."""
    grouped: Curves = {}
    for record in records:
        run = Run(**record["run"])
        if run.method != method or (keep is not None and not keep(run)):
            continue
        label = run.row if keep is None else run.row.removesuffix(f" ({run.reward})")
        grouped.setdefault((label, run.maze), []).append(record["curve"])
    return grouped


def plot_learning_curves(ax: matplotlib.axes.Axes, curves: Curves, column: str, unit: str) -> None:
    """The mean curve (± s.d. over seeds, shaded) of every row of ``column`` on ``ax``."""
    for (label, maze), group in sorted(curves.items()):
        if maze != column:
            continue
        steps = np.array(group[0]["steps"])
        values = np.array([curve["success_rate"] for curve in group])
        mean, sd = values.mean(axis=0), values.std(axis=0)
        ax.plot(steps, mean, label=label)
        ax.fill_between(steps, mean - sd, mean + sd, alpha=0.2)
    ax.set(title=column_title(column), xlabel=unit, ylabel="success on curve pairs (%)")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=7)


def ppo_curves_figure(
    records: Sequence[dict[str, Any]], columns: Sequence[str]
) -> matplotlib.figure.Figure:
    """PPO's curves, a row of panels per reward, each panel with its own legend."""
    fig, axes = plt.subplots(2, len(columns), figsize=(4.6 * len(columns), 7.5), squeeze=False)
    for i, reward in enumerate(("dense", "sparse")):
        curves = learning_curves(records, "ppo", lambda run, reward=reward: run.reward == reward)
        for ax, column in zip(axes[i], columns, strict=True):
            plot_learning_curves(ax, curves, column, "environment steps")
            ax.set_xscale("log")
            ax.set_title(f"{column_title(column)}, {reward} reward")
    fig.suptitle("PPO: dense reward (top), sparse reward (bottom)")
    fig.tight_layout()
    return fig


def offline_and_rig_curves_figure(
    records: Sequence[dict[str, Any]], columns: Sequence[str]
) -> matplotlib.figure.Figure:
    """CQL's curves (top row, by gradient steps) and RIG's (bottom row, by environment steps)."""
    fig, axes = plt.subplots(2, len(columns), figsize=(4.6 * len(columns), 7.5), squeeze=False)
    for axes_row, method, unit in (
        (axes[0], "cql", "gradient steps"),
        (axes[1], "rig", "environment steps"),
    ):
        curves = learning_curves(records, method)
        for ax, column in zip(axes_row, columns, strict=True):
            plot_learning_curves(ax, curves, column, unit)
    fig.suptitle("CQL (top) and RIG (bottom)")
    fig.tight_layout()
    return fig


def table1_figure(
    table: Table, rows: Sequence[str], columns: Sequence[str]
) -> matplotlib.figure.Figure:
    """Table 1 as bars (ours, ± s.e.) beside the paper's cells (dots, ± s.e.), a panel per
    column. Each bar's end is also ticked, so that a 0 % cell is visible rather than absent."""
    fig, axes = plt.subplots(
        1, len(columns), figsize=(5 * len(columns), 6.5), sharey=True, squeeze=False
    )
    y = np.arange(len(rows))[::-1]
    for ax, column in zip(axes[0], columns, strict=True):
        ours = np.array([table[row, column] for row in rows])
        ax.barh(y, ours[:, 0], xerr=ours[:, 1], color="tab:blue", alpha=0.7, label="ours (± s.e.)")
        ax.plot(ours[:, 0], y, "|", color="tab:blue", markersize=12, mew=2, gid="bar-ends")
        reported = [paper.cell(paper.TABLE1, base_row(row), paper_column(column)) for row in rows]
        shown = [(cell, yi) for cell, yi in zip(reported, y, strict=True) if cell is not None]
        if shown:
            ax.errorbar(
                [cell[0] for cell, _ in shown],
                [yi for _, yi in shown],
                xerr=[cell[1] for cell, _ in shown],
                fmt="o",
                color="tab:red",
                capsize=3,
                label="paper (± s.e.)",
            )
        ax.set(title=column_title(column), xlim=(-2, 105), xlabel="success rate (%)")
    axes[0, 0].set_yticks(y, rows, fontsize=8)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper right", ncol=2, fontsize=9)
    fig.suptitle("Table 1: our runs (bars) and the paper (dots)")
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    return fig


def conv_ppo_figure(
    conv: dict[tuple[str, str], dict[str, Any]],
    linear: dict[tuple[str, str], dict[str, Any]],
    longer: dict[tuple[str, str], dict[str, Any]],
) -> matplotlib.figure.Figure:
    """PPO's curves on images, a panel per environment: the convolutional encoder's records
    (``conv``, :mod:`pclast_lite.experiments.conv_ppo`) solid, those with a larger budget
    (``longer``) dotted, Table 1's linear image rows of the same seed (``linear``) dashed; all
    keyed by (environment, reward)."""
    environments = sorted({environment for environment, _ in conv}, key=lambda e: e != ARM)
    fig, axes = plt.subplots(1, len(environments), figsize=(5.5 * len(environments), 3.8))
    for ax, environment in zip(np.atleast_1d(axes), environments, strict=True):
        for reward, colour in (("dense", "tab:blue"), ("sparse", "tab:orange")):
            for records, style, encoder in ((conv, "-", "CNN"), (linear, "--", "linear")):
                curve = records[environment, reward]["curve"]
                label = f"{encoder}, {reward}"
                ax.plot(curve["steps"], curve["success_rate"], style, color=colour, label=label)
            if (environment, reward) in longer:
                curve = longer[environment, reward]["curve"]
                label = f"CNN, {reward}, {round(curve['steps'][-1], -4) // 1000}K steps"
                ax.plot(curve["steps"], curve["success_rate"], ":", color=colour, label=label)
        ax.set_xscale("log")
        ax.set(title=column_title(environment), xlabel="environment steps")
        ax.set(ylabel="success on curve pairs (%)", ylim=(0, 100))
        ax.legend(fontsize=7)
    fig.suptitle(
        "PPO on images: a CNN (solid; dotted, a longer run) and Table 1's linear layer (dashed)"
    )
    fig.tight_layout()
    return fig
