"""Worked solutions to the "Try this" exercises of notebook 10, where the planner's last points go.

Run every exercise with ``python notebooks/solutions/10_where_the_last_points_go.py``, or one of
them with ``python notebooks/solutions/10_where_the_last_points_go.py 1``. The sizes are those
of the profile that ``PCLAST_PROFILE`` names: ``full`` (the default, the notebook's: 100 pairs,
the landing model's 5000 steps) or ``quick`` (the tests'), where the planners run on
:data:`QUICK_PAIRS` pairs and the landing model trains for :data:`QUICK_LANDING_STEPS` steps.
Everything runs on the full profile's Hallway model of seed 0 (shipped) and its refits.
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np

import pclast_lite as pl
from pclast_lite.experiments import decomposition
from pclast_lite.planning.hierarchy import build_hierarchy, mapped_walk
from pclast_lite.planning.oracle import OraclePlanner
from pclast_lite.representation.landing import action_errors, get_landing

SEED = 0
MAZE = "hallway"

QUICK_PAIRS = 10
"""Start/goal pairs of the planners outside the full profile."""

QUICK_LANDING_STEPS = 200
"""Training steps of exercise 2's landing models outside the full profile."""

MOVES = 5000
"""Fresh free moves exercise 2 measures the actions on."""


def quick(settings: pl.Settings) -> bool:
    """Whether ``settings`` are another profile's than the full one."""
    return settings.profile != pl.DEFAULT_PROFILE


def _planning(settings: pl.Settings):
    """The Hallway model of seed 0, its refits (with the landing model), hierarchy and pairs."""
    walk = pl.get_dataset(MAZE, settings.planning_data)
    model, refined = decomposition.networks(walk, SEED, settings)
    hierarchy = build_hierarchy(mapped_walk(model, walk), settings.abstraction)
    config = settings.eval
    if quick(settings):
        config = dataclasses.replace(config, pairs=QUICK_PAIRS)
    return model, refined, hierarchy, pl.evaluation_set(MAZE, config)


def _success(planner: OraclePlanner, pairs) -> float:
    return pl.evaluate(planner, pairs)[1]["success_rate"]


def exercise_1(settings: pl.Settings) -> dict[str, object]:
    """A waypoint farther along the true path: one, two and three actions ahead.

    The true geodesic row with ``lookahead`` 1 (the notebook's), 2 and 3, against the default
    (the abstract graph's waypoint), on the same pairs. Whether a farther waypoint lets the
    truth's high level beat the abstract graph is what the success rates answer (the notebook's
    row, with lookahead 1, is below the default). Asserted: every rate is a whole number of the
    pairs' episodes.
    """
    model, refined, hierarchy, pairs = _planning(settings)
    levels = len(hierarchy.levels) + 1
    out: dict[str, object] = {}
    common = {"hierarchy": hierarchy, "levels": levels, "seed": SEED, "refined": refined}
    planner = OraclePlanner(model, settings.planner, MAZE, (), **common)
    out["default"] = _success(planner, pairs)
    for ahead in (1, 2, 3):
        planner = OraclePlanner(
            model, settings.planner, MAZE, ("geodesic",), **common, lookahead=ahead
        )
        out[f"true geodesic, {ahead} ahead"] = _success(planner, pairs)
    step = 100.0 / len(pairs.starts)
    assert all(np.isclose(rate / step, round(rate / step)) for rate in out.values()), out
    return out


def exercise_2(settings: pl.Settings) -> dict[str, object]:
    """The landing model's size: a code of 16, 32 and 64 (the default).

    Each landing model trains on the same walk with the same seed (for
    :data:`QUICK_LANDING_STEPS` steps outside the full profile) and is measured as the notebook
    measures it, on :data:`MOVES` fresh free moves: the mean action error on short moves (at most
    5 px) beside the one-step inverse model f₁'s. Asserted: the 1-pixel floor is below every
    model's error.
    """
    walk = pl.get_dataset(MAZE, settings.planning_data)
    model, refined = decomposition.networks(walk, SEED, settings)
    out: dict[str, object] = {}
    for width in (16, 32, 64):
        landing = dataclasses.replace(settings.landing, latent_dim=width)
        if quick(settings):
            landing = dataclasses.replace(landing, steps=QUICK_LANDING_STEPS)
        trained = get_landing(MAZE, SEED, dataclasses.replace(settings, landing=landing), walk)
        errors = action_errors(
            MAZE, model, dataclasses.replace(refined, landing=trained), MOVES, SEED
        )
        short = errors["size"] <= 5.0
        out[f"landing, code {width}"] = float(errors["landing"][short].mean())
        out["f1"] = float(errors["f1"][short].mean())
        out["pixels"] = float(errors["pixels"][short].mean())
    assert all(out["pixels"] < value for key, value in out.items() if key != "pixels"), out
    return out


def exercise_3(settings: pl.Settings) -> dict[str, object]:
    """Two truths at once: are the gains of the true dynamics and the true reach test additive?

    The default planner with each truth alone and with both, on the same pairs: if the two
    parts fail on different episodes, both together gain about the sum of their gains. Returned:
    the four success rates and the gain of both against the sum of the two. Asserted: every
    planner ran every pair and the rates are percentages of them.
    """
    model, refined, hierarchy, pairs = _planning(settings)
    levels = len(hierarchy.levels) + 1
    rows = {
        "default": (),
        "true dynamics": ("dynamics",),
        "true reach test": ("reach",),
        "both": ("dynamics", "reach"),
    }
    out: dict[str, object] = {}
    common = {"hierarchy": hierarchy, "levels": levels, "seed": SEED, "refined": refined}
    for name, truths in rows.items():
        planner = OraclePlanner(model, settings.planner, MAZE, truths, **common)
        out[name] = _success(planner, pairs)
    gains = {name: out[name] - out["default"] for name in rows}
    out["gain of both"] = gains["both"]
    out["sum of the two gains"] = gains["true dynamics"] + gains["true reach test"]
    step = 100.0 / len(pairs.starts)
    assert all(np.isclose(out[name] / step, round(out[name] / step)) for name in rows), out
    return out


EXERCISES = (exercise_1, exercise_2, exercise_3)


if __name__ == "__main__":
    from _run import run

    sys.exit(run(EXERCISES, sys.argv[1:]))
