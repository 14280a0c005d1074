"""The shipped models: which full-profile artifacts the lessons load, how each is built, and
the metric that must not move when its weights are rounded to float16.

:mod:`pclast_lite.pretrained` packs, lists and verifies them. Every import of the library's
stages is inside the functions, so that listing the artifacts loads nothing heavy.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

SEED = 0
"""The training seed of every shipped model (the lessons' seed)."""

LAST_STEP_PX = 5.0
"""The moves a landing model is checked on: at most this long (the last step's)."""


@dataclass(frozen=True)
class Artifact:
    """One shipped artifact: what builds it, which notebooks use it, and its precision check."""

    name: str
    """Its name on the command line and in the manifest."""

    notebooks: tuple[str, ...]
    """The numbers of the notebooks that load it."""

    build: Callable[[], Any]
    """Loads it (shipped or cached) or trains it, with the full profile's settings."""

    metric: Callable[[Any], float]
    """The number that must not move when the weights are rounded to float16."""

    metric_name: str
    """What :attr:`metric` measures, with its unit."""


def _full() -> Any:
    from pclast_lite.core.config.settings import Settings

    return Settings()


def _maze_model(maze: str) -> Artifact:
    def build() -> Any:
        from pclast_lite.representation.training import planning_model

        return planning_model(maze, SEED, _full())

    def metric(model: Any) -> float:
        import numpy as np

        from pclast_lite.envs.maze import get_maze
        from pclast_lite.evaluation.metrics import probe_rmse

        fresh = get_maze(maze).sample_free(np.random.default_rng(SEED + 1), 20_000)
        return probe_rmse(model.probe_positions(model.encode_positions(fresh)), fresh)

    return Artifact(
        f"{maze}-model",
        ("01", "02", "03", "04", "05", "06", "09", "10"),
        build,
        metric,
        "probe RMSE, px",
    )


def _maze_refits(maze: str) -> Artifact:
    def build() -> Any:
        from pclast_lite.representation.refine import get_refined

        return get_refined(maze, SEED, _full())

    def metric(refits: Any) -> float:
        import numpy as np

        from pclast_lite.data.maze import get_dataset
        from pclast_lite.representation.refine import forward_errors

        model, networks = refits
        dataset = get_dataset(maze, _full().planning_data)
        errors = forward_errors(model, networks.forward_model, dataset, np.random.default_rng(SEED))
        return float(errors.open_loop[-1])

    return Artifact(
        f"{maze}-refits", ("04", "05", "06", "10"), build, metric, "δ's 10-step open-loop error, px"
    )


def _maze_landing(maze: str) -> Artifact:
    """Notebook 10's landing model: the last step's action from the two one-hot images."""

    def build() -> Any:
        from pclast_lite.representation.landing import get_landing

        return get_landing(maze, SEED, _full())

    def metric(landing: Any) -> float:
        import dataclasses

        import numpy as np

        from pclast_lite.representation.landing import action_errors
        from pclast_lite.representation.refine import get_refined

        model, refits = get_refined(maze, SEED, _full())
        with_landing = dataclasses.replace(refits, landing=landing)
        errors = action_errors(maze, model, with_landing, 20_000, SEED + 1)
        return float(np.mean(errors["landing"][errors["size"] <= LAST_STEP_PX]))

    return Artifact(
        f"{maze}-landing", ("10",), build, metric, "action error on moves of at most 5 px, px"
    )


def _vae_table(maze: str) -> Artifact:
    """Notebook 06's VAE code table (the RIG row's representation) on the planning walk."""

    def build() -> Any:
        from pclast_lite.baselines.vae import get_vae_table
        from pclast_lite.data.maze import get_dataset

        return get_vae_table(get_dataset(maze, _full().planning_data), _full().rig, SEED)

    def metric(built: Any) -> float:
        import numpy as np

        from pclast_lite.baselines.features import pixel_positions
        from pclast_lite.envs.geometry import GeodesicOracle
        from pclast_lite.envs.maze import get_maze
        from pclast_lite.envs.observation import position_to_index
        from pclast_lite.evaluation.metrics import distance_fidelity

        table, _ = built
        points, layout = pixel_positions(), get_maze(maze)
        free = points[layout.is_free(points)]
        goal = np.repeat(np.array([[0.9, 0.1]]), len(free), axis=0)  # notebook 06's goal
        return distance_fidelity(
            GeodesicOracle(layout),
            free,
            goal,
            table[position_to_index(free)],
            table[position_to_index(goal)],
        )

    return Artifact(
        f"{maze}-vae-table", ("06",), build, metric, "Spearman ρ of its landscape with the geodesic"
    )


def _arm_model(encoder: str | None = None) -> Artifact:
    """The arm's model of notebook 08, or (``encoder`` given) one of its encoder comparison."""

    def config() -> Any:
        from dataclasses import replace

        arm = _full().arm
        if encoder is None:
            return arm
        return replace(arm, encoder=encoder, train_steps=arm.compare_steps)

    def build() -> Any:
        from pclast_lite.data.arm import arm_dataset
        from pclast_lite.representation.training import arm_model

        return arm_model(config(), arm_dataset(config()), _full(), SEED).model

    def metric(model: Any) -> float:
        from pclast_lite.data.arm import arm_dataset
        from pclast_lite.experiments.arm_study import probe_effector

        probe = probe_effector(model, arm_dataset(config()), config(), SEED)
        return probe["rmse_percent_of_width"]

    name = "arm-model" if encoder is None else f"arm-{encoder}-comparison"
    notebooks = ("06", "08") if encoder is None else ("08",)
    return Artifact(name, notebooks, build, metric, "end-effector probe RMSE, % of width")


def artifacts() -> dict[str, Artifact]:
    """Every shipped artifact, in the order they are packed (a model before its refits)."""
    found = [_maze_model(m) for m in ("hallway", "rooms", "spiral")]
    found += [_maze_refits(m) for m in ("hallway", "rooms", "spiral")]
    found.append(_maze_landing("hallway"))  # the quick profile's maze: the tests train none
    found.append(_vae_table("hallway"))
    found += [_arm_model(), _arm_model("pooled"), _arm_model("cnn")]
    return {artifact.name: artifact for artifact in found}
