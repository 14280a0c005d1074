"""A sweep of bad input over the public API: every argument of each function, in turn, given
values of the wrong kind, must raise a ``TypeError`` or ``ValueError`` that names the argument.

The baseline call of each row succeeds; each case changes one argument only, so an error can
only come from that argument's check (never an ``AttributeError`` or a numpy error from deep
inside). Functions that train or load models are held to the same rule in test_reliability and
test_bad_inputs.
"""

import numpy as np
import pytest

import pclast_lite as pl
from pclast_lite.core.config.planning import AbstractionConfig, EvalConfig, PlannerConfig

pytestmark = pytest.mark.usefixtures("one_torch_thread")

BAD = {
    "object": object(),
    "None": None,
    "str": "x",
    "negative": -1,
    "bool": True,
    "nan": float("nan"),
    "list": [1],
}
"""Values of the wrong kind for nearly any argument."""

SMALL = pl.ModelConfig(
    latent_dim=16, inverse_hidden=16, map_hidden=16, map_dim=4, forward_hidden=16
)


class StandStill:
    """An agent that never moves (the harness's baseline call needs one)."""

    def reset(self, goal_image: np.ndarray) -> None:
        """Nothing to remember."""

    def act(self, observation: np.ndarray) -> np.ndarray:
        """No move."""
        return np.zeros(2)


@pytest.fixture(scope="module")
def calls(tmp_path_factory):
    """Each public callable with arguments that work."""
    walk = pl.collect("hallway", 400, 0)
    folder = tmp_path_factory.mktemp("files")
    pl.save(walk, folder / "walk.npz")
    model = pl.PclastModel(SMALL)
    mapped = pl.mapped_walk(model, walk)
    hierarchy = pl.build_hierarchy(mapped, AbstractionConfig(clusters=(8, 4)))
    return {
        "collect": (pl.collect, {"maze": "hallway", "num_transitions": 300, "seed": 0}),
        "evaluation_set": (pl.evaluation_set, {"maze": "hallway", "config": EvalConfig(pairs=3)}),
        "kmeans": (
            pl.kmeans,
            {"features": np.random.default_rng(0).normal(size=(200, 3)), "k": 4, "seed": 0},
        ),
        "build_hierarchy": (
            pl.build_hierarchy,
            {"mapped_walk": mapped, "config": AbstractionConfig(clusters=(8, 4))},
        ),
        "mapped_walk": (pl.mapped_walk, {"model": model, "dataset": walk}),
        "Planner": (
            pl.Planner,
            {
                "model": model,
                "config": PlannerConfig(networks="joint"),
                "hierarchy": hierarchy,
                "levels": 2,
                "cost": "pclast",
                "seed": 0,
            },
        ),
        "TransitionDataset": (
            pl.TransitionDataset,
            {"maze": pl.HALLWAY, "states": walk.states, "actions": walk.actions, "seed": 0},
        ),
        "seed_everything": (pl.seed_everything, {"seed": 0}),
        "get_maze": (pl.get_maze, {"maze": "hallway"}),
        "PointMazeEnv": (pl.PointMazeEnv, {"maze": "hallway"}),
        "GeodesicOracle": (pl.GeodesicOracle, {"maze": "hallway"}),
        "PclastModel": (pl.PclastModel, {"config": SMALL}),
        "Settings": (pl.Settings, {"profile": "quick", "model": SMALL}),
        "position_to_index": (pl.position_to_index, {"positions": np.array([[0.1, 0.1]])}),
        "render_observations": (pl.render_observations, {"positions": np.array([[0.1, 0.1]])}),
        "position_to_pixel": (pl.position_to_pixel, {"positions": np.array([[0.1, 0.1]])}),
        "save": (pl.save, {"dataset": walk, "path": str(folder / "again.npz")}),
        "load": (pl.load, {"path": str(folder / "walk.npz")}),
        "Maze": (pl.Maze, {"walls": [(0.5, 0.0, 0.5, 0.5)], "name": "mine"}),
        "evaluate": (
            pl.evaluate,
            {"agent": StandStill(), "pairs": pl.evaluation_set("hallway", EvalConfig(pairs=2))},
        ),
    }


NAMES = [
    "collect",
    "evaluation_set",
    "kmeans",
    "build_hierarchy",
    "mapped_walk",
    "Planner",
    "TransitionDataset",
    "seed_everything",
    "get_maze",
    "PointMazeEnv",
    "GeodesicOracle",
    "PclastModel",
    "Settings",
    "position_to_index",
    "render_observations",
    "position_to_pixel",
    "save",
    "load",
    "Maze",
    "evaluate",
]


@pytest.mark.parametrize("name", NAMES)
def test_every_argument_refuses_values_of_the_wrong_kind(calls, name):
    function, good = calls[name]
    function(**good)  # the baseline works
    refused = 0
    for argument, valid in good.items():
        for label, value in BAD.items():
            if type(value) is type(valid):  # the same kind may be valid (e.g. another int)
                continue
            with pytest.raises((TypeError, ValueError)) as error:
                function(**{**good, argument: value})
            message = str(error.value)
            assert argument.rstrip("s") in message, (name, argument, label, message)
            refused += 1
    assert refused >= len(good) * 4


def _config_classes() -> list[type]:
    import dataclasses

    from pclast_lite.core.config import baselines, planning, representation, studies

    found = []
    for module in (representation, planning, baselines, studies):
        for value in vars(module).values():
            if dataclasses.is_dataclass(value) and value.__module__ == module.__name__:
                found.append(value)
    return sorted(found, key=lambda cls: cls.__name__)


CONFIGS = _config_classes()


@pytest.mark.parametrize("config_class", CONFIGS, ids=lambda cls: cls.__name__)
def test_every_config_field_refuses_values_of_the_wrong_kind(config_class):
    import dataclasses

    default = config_class()  # the paper's settings are valid
    refused = 0
    for field in dataclasses.fields(config_class):
        valid = getattr(default, field.name)
        for label, value in BAD.items():
            if type(value) is type(valid):
                continue
            with pytest.raises((TypeError, ValueError)) as error:
                config_class(**{field.name: value})
            assert field.name.rstrip("s") in str(error.value), (field.name, label, error.value)
            refused += 1
    assert refused >= 4 * len(dataclasses.fields(config_class))


def test_the_config_sweep_covers_every_stage():
    names = {cls.__name__ for cls in CONFIGS}
    assert {"ModelConfig", "TrainConfig", "PlannerConfig", "EvalConfig", "ExoConfig"} <= names
    assert len(CONFIGS) >= 15
