"""Notebook 07's explorer: switch the distractors off and see whether a probe's reading moves.

A representation that has dropped the exogenous noise (paper §4.6) reads the agent's position
the same with or without the distractor tiles; one that keeps them reads it differently once
they are gone. For a held-out state of the noisy walk, the view shows its observation with the
distractors on or off, and where each representation's agent probe
(:func:`~pclast_lite.experiments.exo_study.fit_position_probes`) reads the agent in either case.
"""

from __future__ import annotations

from collections.abc import Mapping

import matplotlib.figure
import numpy as np

from pclast_lite.data.exo import ExoDataset
from pclast_lite.envs.exo_maze import render_index
from pclast_lite.envs.observation import GRID_SIZE
from pclast_lite.experiments.exo_study import PositionProbes
from pclast_lite.reporting.explorers import Explorer, View
from pclast_lite.reporting.plotting import draw_walls
from pclast_lite.representation.registry import Representation

SWITCH = ("on", "off")
"""The distractors control: the observation as recorded, or the agent's tile alone."""


def agent_readings(
    representation: Representation, probes: PositionProbes, dataset: ExoDataset
) -> dict[str, np.ndarray]:
    """Where the agent probe reads the agent ``(n, 2)`` on every held-out state, with the
    distractors ``on`` and ``off`` (the same observations with only the agent's pixel lit)."""
    noisy = dataset.observation_index(probes.test)
    return {
        "on": probes.predict("agent", representation.features(noisy)),
        "off": probes.predict("agent", representation.features(noisy[:, :1])),
    }


def distractor_view(
    readings: Mapping[str, Mapping[str, np.ndarray]], probes: PositionProbes, dataset: ExoDataset
) -> View:
    """The observation of held-out state ``state`` and each representation's reading of it."""
    truth = dataset.states[probes.test]
    index = dataset.observation_index(probes.test)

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
        lit = index[state] if distractors == "on" else index[state, :1]
        image_ax, maze_ax = fig.subplots(1, 2)
        image_ax.imshow(render_index(lit[None])[0, 0], cmap="gray_r", vmin=0, vmax=1)
        rows, cols = np.divmod(lit, GRID_SIZE)
        image_ax.scatter(cols[1:], rows[1:], s=30, c="tab:orange", label="distractors")
        image_ax.scatter(cols[:1], rows[:1], s=30, c="tab:blue", label="agent")
        image_ax.set(xticks=[], yticks=[], title=f"the observation, distractors {distractors}")
        # Below the image: inside, the legend would hide a tile.
        image_ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=2)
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
        chosen = readings[representation]
        error = GRID_SIZE * float(np.linalg.norm(chosen[distractors][state] - truth[state]))
        shift = GRID_SIZE * np.linalg.norm(chosen["on"] - chosen["off"], axis=1)
        return (
            f"{representation}: reads the agent {error:.1f} px from the truth with the "
            f"distractors {distractors}; switching them off moves its reading by "
            f"{np.mean(shift):.1f} px on average over {len(shift)} held-out states"
        )

    return draw


def distractor_explorer(
    representations: Mapping[str, Representation],
    probes: Mapping[str, PositionProbes],
    dataset: ExoDataset,
) -> Explorer:
    """Notebook 07: pick a representation and a held-out state, switch the distractors off."""
    import ipywidgets as widgets

    if set(probes) != set(representations):
        raise ValueError(
            f"probes {sorted(probes)} must be those of the representations "
            f"{sorted(representations)}"
        )
    held_out = {name: fitted.test for name, fitted in probes.items()}
    first = next(iter(held_out.values()))
    if any(not np.array_equal(test, first) for test in held_out.values()):
        raise ValueError("every representation's probes must hold out the same states")
    readings = {
        name: agent_readings(rep, probes[name], dataset) for name, rep in representations.items()
    }
    controls = {
        "representation": widgets.Dropdown(options=list(readings), description="features"),
        "distractors": widgets.ToggleButtons(options=SWITCH, description="distractors"),
        "state": widgets.IntSlider(
            value=0, min=0, max=len(first) - 1, description="state", continuous_update=False
        ),
    }
    view = distractor_view(readings, probes[next(iter(probes))], dataset)
    return Explorer(f"{dataset.maze.name} with distractors", controls, view, (11, 4.5))
