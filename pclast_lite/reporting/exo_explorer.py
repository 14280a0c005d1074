"""Notebook 07's explorer: switch the distractors off and see whether a probe's reading moves.

A representation that has dropped the exogenous noise (paper §4.6) reads the agent's position
the same with or without the distractor tiles; one that keeps them reads it differently once
they are gone. For a held-out state of the noisy walk, the view shows its observation with the
distractors on or off, and where each representation's agent probe
(:func:`~pclast_lite.experiments.exo_study.agent_readings`) reads the agent in either case, as
the records of :mod:`pclast_lite.experiments.representation_grid` keep them.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import matplotlib.axes
import matplotlib.figure
import numpy as np

from pclast_lite.data.exo import ExoDataset
from pclast_lite.envs.exo_maze import render_index
from pclast_lite.envs.observation import GRID_SIZE
from pclast_lite.reporting.explorers import Explorer, View
from pclast_lite.reporting.plotting import draw_walls

SWITCH = ("on", "off")
"""The distractors control: the observation as recorded, or the agent's tile alone."""


def _draw_observation(ax: matplotlib.axes.Axes, lit: np.ndarray) -> None:
    """The observation whose lit pixels are ``lit`` (the agent's first), agent and distractors
    marked."""
    ax.imshow(render_index(lit[None])[0, 0], cmap="gray_r", vmin=0, vmax=1)
    rows, cols = np.divmod(lit, GRID_SIZE)
    ax.scatter(cols[1:], rows[1:], s=30, c="tab:orange", label="distractors")
    ax.scatter(cols[:1], rows[:1], s=30, c="tab:blue", label="agent")
    ax.set(xticks=[], yticks=[])
    # Below the image: inside, the legend would hide a tile.
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=2)


def distractor_view(
    readings: Mapping[str, Mapping[str, np.ndarray]],
    states: np.ndarray,
    shifts: Mapping[str, float],
    dataset: ExoDataset,
) -> View:
    """The observation of walk state ``states[state]`` and each representation's reading of it;
    ``shifts`` are the representations' mean moves over every held-out state."""
    truth = dataset.states[states]
    index = dataset.observation_index(states)

    def draw(
        fig: matplotlib.figure.Figure, representation: str, distractors: str, state: int
    ) -> str:
        if representation not in readings:
            raise ValueError(
                f"representation must be one of {list(readings)}; got {representation!r}"
            )
        if distractors not in SWITCH:
            raise ValueError(f"distractors must be one of {SWITCH}; got {distractors!r}")
        if not 0 <= state < len(truth):
            raise ValueError(f"state must be in [0, {len(truth) - 1}]; got {state!r}")
        image_ax, maze_ax = fig.subplots(1, 2)
        _draw_observation(image_ax, index[state] if distractors == "on" else index[state, :1])
        image_ax.set_title(f"the observation, distractors {distractors}")
        draw_walls(maze_ax, dataset.maze)
        maze_ax.plot(*truth[state], "o", color="tab:blue", markersize=9, label="the agent")
        for name, reading in readings.items():
            chosen = name == representation
            maze_ax.plot(
                *reading[distractors][state],
                "X" if chosen else "x",
                markersize=12 if chosen else 6,
                alpha=1.0 if chosen else 0.4,
                label=name,
            )
        maze_ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
        maze_ax.set_title("where each agent probe reads the agent")
        reading = readings[representation][distractors][state]
        error = GRID_SIZE * float(np.linalg.norm(reading - truth[state]))
        return (
            f"{representation}: reads the agent {error:.1f} px from the truth with the "
            f"distractors {distractors}; switching them off moves its reading by "
            f"{shifts[representation]:.1f} px on average over the held-out states"
        )

    return draw


def distractor_explorer(noisy: Mapping[str, Mapping[str, Any]], dataset: ExoDataset) -> Explorer:
    """Notebook 07: pick a representation and a held-out state, switch the distractors off.

    ``noisy`` maps each representation to its metrics on the noisy walk ``dataset``
    (:func:`~pclast_lite.experiments.representation_grid.representation_summaries`)."""
    import ipywidgets as widgets

    missing = [name for name, metrics in noisy.items() if "explorer" not in metrics]
    if not noisy or missing:
        raise ValueError(
            f"every representation needs the noisy walk's explorer readings; {missing or 'none'} "
            "lack them (pass the metrics of the noisy runs)"
        )
    states = np.asarray(next(iter(noisy.values()))["explorer"]["states"], dtype=np.int64)
    if any(m["explorer"]["states"] != states.tolist() for m in noisy.values()):
        raise ValueError("every representation's readings must be of the same held-out states")
    if states.size == 0 or states.max() >= len(dataset.states):
        raise ValueError(f"the readings' states are not states of the {len(dataset)}-step walk")
    readings = {
        name: {key: np.asarray(m["explorer"][key]) for key in SWITCH} for name, m in noisy.items()
    }
    shifts = {name: float(m["switch_off_shift_px"]) for name, m in noisy.items()}
    controls = {
        "representation": widgets.Dropdown(options=list(readings), description="features"),
        "distractors": widgets.ToggleButtons(options=SWITCH, description="distractors"),
        "state": widgets.IntSlider(
            value=0, min=0, max=len(states) - 1, description="state", continuous_update=False
        ),
    }
    view = distractor_view(readings, states, shifts, dataset)
    return Explorer(f"{dataset.maze.name} with distractors", controls, view, (11, 4.5))
