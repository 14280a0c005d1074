"""Interactive explorers for the notebooks: controls (ipywidgets) that redraw one view.

Each explorer is a view function, ``draw(fig, **values) -> str``, that draws on a matplotlib
figure for one setting of its controls and returns a one-line summary, and an :class:`Explorer`
that wires the controls to it. The view functions are plain code with unit tests; the widget
layer only calls them. :meth:`Explorer.figure` draws the default view as a static figure, which
is what a reader on GitHub (or a headless test run) sees; :meth:`Explorer.describe` is a text
that depends only on the controls, so that notebook outputs compare equal in every profile.
"""

from __future__ import annotations

import io
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import matplotlib.figure
import matplotlib.pyplot as plt
import numpy as np

from pclast_lite.envs.maze import Maze
from pclast_lite.envs.observation import GRID_SIZE, pixel_center, position_to_index
from pclast_lite.evaluation.metrics import kmeans
from pclast_lite.reporting.ablation_tables import AblationRecords
from pclast_lite.reporting.plotting import draw_walls, show_field
from pclast_lite.representation.networks import PclastModel

View = Callable[..., str]
"""``draw(fig, **values) -> summary``: draws one view of an explorer on ``fig``."""


def _pixel_centres() -> np.ndarray:
    """The centre of every pixel ``(100 * 100, 2)``, in flat index order."""
    return pixel_center(*np.divmod(np.arange(GRID_SIZE * GRID_SIZE), GRID_SIZE))


class Explorer:
    """Controls and one view, redrawn whenever a control moves.

    ``controls`` maps each keyword of ``draw`` to an ipywidgets value widget (a slider, a
    dropdown, a toggle). Displaying the explorer in JupyterLab shows the controls, the view and
    its summary line.
    """

    def __init__(
        self, title: str, controls: Mapping[str, Any], draw: View, size: tuple[float, float]
    ) -> None:
        import ipywidgets as widgets

        self.title = title
        self.controls = dict(controls)
        self.draw = draw
        self.size = size
        # The view is a PNG in an Image widget, not an Output widget: redrawing then only
        # updates the widget's state, with no captured outputs for a headless runner to route.
        self.image = widgets.Image(format="png")
        self.summary = widgets.Label()
        for control in self.controls.values():
            control.observe(self._redraw, names="value")
        self.widget = widgets.VBox(
            [widgets.HTML(f"<b>{title}</b>"), *self.controls.values(), self.summary, self.image]
        )
        # Class names a browser test finds the parts by.
        self.widget.add_class("pclast-explorer")
        self.summary.add_class("pclast-summary")
        self.image.add_class("pclast-view")
        self._redraw()

    def values(self) -> dict[str, Any]:
        """The controls' current values, by keyword."""
        return {name: control.value for name, control in self.controls.items()}

    def set(self, **values: Any) -> str:
        """Move controls by keyword (as a student would) and return the new summary."""
        unknown = sorted(set(values) - set(self.controls))
        if unknown:
            raise ValueError(f"no control named {unknown}; this explorer has {list(self.controls)}")
        for name, value in values.items():
            self.controls[name].value = value
        return self.summary.value

    def figure(self) -> matplotlib.figure.Figure:
        """The current view as a static figure (not shown by pyplot)."""
        fig = matplotlib.figure.Figure(figsize=self.size)
        self.draw(fig, **self.values())
        return fig

    def describe(self) -> str:
        """The controls and their values: text that depends on neither the models nor the data
        (a slider's upper end may be the data's size, so only its lower end is named)."""
        lines = [self.title]
        for name, control in self.controls.items():
            if hasattr(control, "options"):
                options = [o if isinstance(o, str) else o[0] for o in control.options]
                lines.append(f"  {name}: one of {options}; now {control.value!r}")
            elif hasattr(control, "min"):
                lines.append(f"  {name}: a slider from {control.min}; now {control.value!r}")
            else:
                lines.append(f"  {name}: now {control.value!r}")
        return "\n".join(lines)

    def _redraw(self, change: Any = None) -> None:
        fig = matplotlib.figure.Figure(figsize=self.size)
        self.summary.value = self.draw(fig, **self.values())
        png = io.BytesIO()
        fig.savefig(png, format="png", dpi=80, bbox_inches="tight")
        self.image.value = png.getvalue()

    def _ipython_display_(self) -> None:
        from IPython.display import display

        display(self.widget)


# ---------------------------------------------------------------------------------------------
# Notebook 00: the random walk
# ---------------------------------------------------------------------------------------------


def walk_view(maze: Maze, states: np.ndarray) -> View:
    """The first ``steps`` states of a walk and the free cells they have visited."""
    free = maze.is_free(_pixel_centres())

    def draw(fig: matplotlib.figure.Figure, steps: int) -> str:
        if not 1 <= steps <= len(states):
            raise ValueError(f"steps must be in [1, {len(states)}]; got {steps!r}")
        seen = np.zeros(GRID_SIZE * GRID_SIZE, dtype=bool)
        seen[position_to_index(states[:steps])] = True
        coverage = float(seen[free].mean())
        path_ax, cover_ax = fig.subplots(1, 2)
        shown = min(steps, 2000)  # more would fill the panel
        path_ax.plot(*states[:shown].T, lw=0.3, alpha=0.8)
        draw_walls(path_ax, maze)
        path_ax.set_title(f"the walk's first {shown:,} steps")
        field = np.where(free, seen.astype(float), np.nan).reshape(GRID_SIZE, GRID_SIZE)
        show_field(cover_ax, maze, field, cmap="Greens", vmin=0, vmax=1.3)
        cover_ax.set_title(f"cells visited after {steps:,} steps: {coverage:.1%}")
        return f"{steps:,} steps visit {coverage:.1%} of the free cells"

    return draw


def walk_explorer(maze: Maze, states: np.ndarray) -> Explorer:
    """Notebook 00: slide over the walk's length and watch its coverage grow."""
    import ipywidgets as widgets

    steps = widgets.IntSlider(
        value=min(20_000, len(states)),
        min=100,
        max=len(states),
        step=100,
        description="steps",
        continuous_update=False,
    )
    return Explorer(
        f"{maze.name}: the random walk", {"steps": steps}, walk_view(maze, states), (11, 4.5)
    )


# ---------------------------------------------------------------------------------------------
# Notebooks 02-03: ψ's distances and clusters
# ---------------------------------------------------------------------------------------------


@dataclass
class MapGrid:
    """A model's features at every free pixel of a maze, for the cluster explorer."""

    maze: Maze
    points: np.ndarray
    """Centres of the free pixels ``(n, 2)``."""
    features: dict[str, np.ndarray]
    """``ACRO`` (φ) and ``PCLaSt`` (ψ∘φ) at :attr:`points`."""


def map_grid(model: PclastModel, maze: Maze) -> MapGrid:
    """φ and ψ∘φ of every free pixel of ``maze`` (computed once; the views only index it)."""
    pixels = _pixel_centres()
    points = pixels[maze.is_free(pixels)]
    phi = model.encode_positions(points)
    return MapGrid(maze, points, {"ACRO": phi, "PCLaSt": model.map_latents(phi)})


def cluster_view(grid: MapGrid, seed: int = 0) -> View:
    """k-means clusters of the chosen features, and their distance from a picked state."""
    cache: dict[tuple[str, int], np.ndarray] = {}

    def draw(
        fig: matplotlib.figure.Figure, features: str, clusters: int, x: float, y: float
    ) -> str:
        if features not in grid.features:
            raise ValueError(f"features must be one of {list(grid.features)}; got {features!r}")
        values = grid.features[features]
        if (features, clusters) not in cache:
            cache[features, clusters] = kmeans(values, clusters, seed)[0]
        labels = cache[features, clusters]
        picked = int(np.argmin(np.linalg.norm(grid.points - [x, y], axis=1)))
        distance = np.linalg.norm(values - values[picked], axis=1)
        cluster_ax, distance_ax = fig.subplots(1, 2)
        pixels = position_to_index(grid.points)
        for ax, values_at, cmap in (
            (cluster_ax, labels.astype(float), plt.get_cmap("tab20", clusters)),
            (distance_ax, distance, "viridis"),
        ):
            field = np.full(GRID_SIZE * GRID_SIZE, np.nan)
            field[pixels] = values_at
            show_field(ax, grid.maze, field.reshape(GRID_SIZE, GRID_SIZE), cmap=cmap)
            ax.plot(*grid.points[picked], "r*", markersize=14)
        cluster_ax.set_title(f"{features}: {clusters} k-means clusters")
        distance_ax.set_title(f"{features} distance from the red star (dark: near)", fontsize=10)
        members = labels == labels[picked]
        return (
            f"the picked state's cluster holds {members.mean():.1%} of the free pixels; "
            f"its {features} distances span {distance.min():.2f} to {distance.max():.2f}"
        )

    return draw


def cluster_explorer(model: PclastModel, maze: Maze, seed: int = 0) -> Explorer:
    """Notebooks 02-03: a slider over the cluster count, a state picker (x, y) and the
    features (ACRO's φ or PCLaSt's ψ∘φ); redraws the clusters and the distance map."""
    import ipywidgets as widgets

    controls = {
        "features": widgets.ToggleButtons(options=["PCLaSt", "ACRO"], description="features"),
        "clusters": widgets.IntSlider(
            value=16, min=2, max=64, description="clusters", continuous_update=False
        ),
        "x": widgets.FloatSlider(
            value=0.1, min=0.0, max=1.0, step=0.01, description="x", continuous_update=False
        ),
        "y": widgets.FloatSlider(
            value=0.1, min=0.0, max=1.0, step=0.01, description="y", continuous_update=False
        ),
    }
    view = cluster_view(map_grid(model, maze), seed)
    return Explorer(f"{maze.name}: clusters and distances", controls, view, (11, 5))


# ---------------------------------------------------------------------------------------------
# Notebook 04: CEM, iteration by iteration
# ---------------------------------------------------------------------------------------------


def cem_view(iterations: list[Any], target: np.ndarray) -> View:
    """One CEM refit on the toy point mass: its samples, its elites and the target.

    ``iterations`` are the :class:`pclast_lite.planning.low_level.CEMIteration` of one solve.
    """

    def draw(fig: matplotlib.figure.Figure, iteration: int, shown: int) -> str:
        if not 1 <= iteration <= len(iterations):
            raise ValueError(f"iteration must be in [1, {len(iterations)}]; got {iteration!r}")
        step = iterations[iteration - 1]
        ax = fig.subplots()
        for seq, color, width in (
            (step.samples[:shown], "0.75", 0.6),
            (step.elites, "tab:blue", 1.0),
        ):
            ends = np.concatenate([np.zeros((len(seq), 1, 2)), np.cumsum(seq.numpy(), 1)], 1)
            for path in ends:
                ax.plot(path[:, 0], path[:, 1], color=color, linewidth=width)
        ax.plot(*target, "r*", markersize=14)
        ax.set_aspect("equal")
        best = float(step.costs.min())
        ax.set_title(
            f"iteration {iteration}: grey {shown} samples, blue elites; best cost {best:.4f}"
        )
        spread = float(step.std.mean())
        return f"iteration {iteration}: best cost {best:.4f}, elite spread {spread:.3f}"

    return draw


def cem_explorer(iterations: list[Any], target: np.ndarray) -> Explorer:
    """Notebook 04: step through CEM's refits on the toy problem."""
    import ipywidgets as widgets

    controls = {
        "iteration": widgets.IntSlider(
            value=1, min=1, max=len(iterations), description="iteration"
        ),
        "shown": widgets.IntSlider(
            value=60, min=10, max=len(iterations[0].samples), step=10, description="samples"
        ),
    }
    return Explorer("CEM on the toy point mass", controls, cem_view(iterations, target), (6, 5))


# ---------------------------------------------------------------------------------------------
# Notebook 09: the ablation records
# ---------------------------------------------------------------------------------------------


def _numeric_metrics(records: AblationRecords) -> list[str]:
    """The metrics every record has as a number, the success rate first."""
    common = None
    for record in records.values():
        keys = {k for k, v in record["metrics"].items() if isinstance(v, int | float)}
        common = keys if common is None else common & keys
    return sorted(common or [], key=lambda k: (k != "success_rate", k))


def records_view(records: AblationRecords) -> View:
    """One study's values on one maze as bars of one metric, averaged over the study's seeds
    (:meth:`AblationRecords.cell`); the success rate with its standard error."""
    values_of: dict[str, list[str]] = {}
    for study, value, _, _ in records:
        values_of.setdefault(study, [])
        if value not in values_of[study]:
            values_of[study].append(value)

    def draw(fig: matplotlib.figure.Figure, study: str, maze: str, metric: str) -> str:
        if study not in values_of:
            raise ValueError(f"study must be one of {list(values_of)}; got {study!r}")
        values = values_of[study]
        cells = [records.cell(study, value, maze, (metric,)) for value in values]
        means = np.array([cell[metric] for cell in cells], dtype=float)
        errors = [cell["success_se"] if metric == "success_rate" else 0.0 for cell in cells]
        ax = fig.subplots()
        ax.bar(range(len(values)), means, yerr=errors, capsize=3, color="tab:blue", alpha=0.8)
        ax.set_xticks(range(len(values)), values, rotation=30, ha="right", fontsize=8)
        ax.set(ylabel=metric, xlabel=study)
        seeds = records.seeds[study]
        ax.set_title(f"{study} on {maze}: {metric}, mean over seeds {seeds}", fontsize=10)
        best = values[int(np.argmax(means))]
        return f"{study} on {maze}: the highest {metric} is {best}'s ({means.max():.3g})"

    return draw


def records_explorer(records: AblationRecords) -> Explorer:
    """Notebook 09: browse the ablation records by study, maze and metric."""
    import ipywidgets as widgets

    studies = list(dict.fromkeys(study for study, _, _, _ in records))
    mazes = list(dict.fromkeys(maze for _, _, maze, _ in records))
    controls = {
        "study": widgets.Dropdown(options=studies, description="study"),
        "maze": widgets.Dropdown(options=mazes, description="maze"),
        "metric": widgets.Dropdown(options=_numeric_metrics(records), description="metric"),
    }
    return Explorer("the ablation records", controls, records_view(records), (8, 4))
