"""Worked solutions to the "Try this" exercises of notebook 06, the baselines of Table 1.

Run every exercise with ``python notebooks/solutions/06_baselines_table1.py``, or one of them
with ``python notebooks/solutions/06_baselines_table1.py 2``. The sizes are those of the profile
that ``PCLAST_PROFILE`` names: ``full`` (the default, the notebook's budgets) or ``quick`` (the
tests'), where the learners get the still smaller budgets of :data:`QUICK` and score on
:data:`QUICK_PAIRS` pairs. Such learners learn next to nothing, so the quick profile checks the
plumbing and the parts of each answer that hold at any budget. The representations are those
of the full profile's Hallway model of seed 0 (shipped), as in the notebook.
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
from scipy.stats import spearmanr

import pclast_lite as pl
from pclast_lite.baselines.agent import PolicyAgent, curve_pairs
from pclast_lite.baselines.cql import train_cql
from pclast_lite.baselines.features import normalise_table, pixel_positions, representation_table
from pclast_lite.baselines.ppo import train_ppo
from pclast_lite.baselines.rig import train_rig
from pclast_lite.experiments import runner, table1

SEED = 0
MAZE = "hallway"
GOAL = np.array([0.9, 0.1])
"""The goal of the notebook's reward landscapes."""

QUICK = {
    "ppo": {"representation_steps": 1024, "n_steps": 64},
    "rig": {"env_steps": 250, "learning_starts": 150, "batch_size": 64},
    "cql": {"gradient_steps": 50, "batch_size": 128},
}
"""Changes to the quick profile's learners: a few seconds each."""

QUICK_PAIRS = 10
"""Pairs every policy is scored on outside the full profile."""


def learners(settings: pl.Settings) -> pl.Settings:
    """``settings`` with the notebook's learners (full profile) or :data:`QUICK`'s (others)."""
    if settings.profile == pl.DEFAULT_PROFILE:
        return settings
    changed = {name: dataclasses.replace(getattr(settings, name), **QUICK[name]) for name in QUICK}
    return dataclasses.replace(settings, **changed)


def scoring_pairs(settings: pl.Settings) -> pl.EvaluationSet:
    """The harness's pairs, or outside the full profile :data:`QUICK_PAIRS` pairs drawn the way
    the harness draws its own (``EvalConfig(pairs=...)``)."""
    pairs = settings.eval.pairs if settings.profile == pl.DEFAULT_PROFILE else QUICK_PAIRS
    return pl.evaluation_set(MAZE, dataclasses.replace(settings.eval, pairs=pairs))


def pclast_table(settings: pl.Settings) -> np.ndarray:
    """ψ∘φ of every pixel, normalised, from the planning model of seed 0 (notebook 06's)."""
    model = pl.planning_model(MAZE, SEED, settings)
    return representation_table(model, "pclast", pl.get_maze(MAZE))


def exercise_1(settings: pl.Settings) -> dict[str, object]:
    """PPO + PCLaSt with three times the budget: does its curve keep rising?

    ``train_ppo`` with three times the profile's ``ppo.representation_steps`` (the exercise's 300K
    in the full profile) and three curve points, so the curve is read at one, two and three times
    the paper's budget on the 20 curve pairs; the policy is then scored on the harness's pairs.
    Beside it the committed full-profile record of the 1× run (seed 0), whose curve the notebook
    reads as still rising at 100K. Whether the 3× curve keeps rising or levels off is the question
    its three points answer in the full profile; the quick profile's budgets are too short for
    either, so what is asserted is that the three points lie at the three budgets (stable-baselines3
    rounds up to whole rollouts).
    """
    maze = pl.get_maze(MAZE)
    config = dataclasses.replace(learners(settings).ppo, curve_points=3)
    budget = config.representation_steps
    policy, curve, steps = train_ppo(
        maze,
        pclast_table(settings),
        "dense",
        3 * budget,
        config,
        SEED,
        curve_pairs(maze, settings.eval),
    )
    summary = pl.evaluate(PolicyAgent(policy), scoring_pairs(settings))[1]
    full = pl.Settings.for_profile(pl.DEFAULT_PROFILE)
    record = runner.read_record(table1.Run("ppo", "pclast", "dense", MAZE, SEED), full)
    out = {
        "curve_steps": curve.steps,
        "curve_success_rate": curve.success_rate,
        "success_rate": summary["success_rate"],
        "committed_1x_curve": record["curve"],
    }
    for point, times in zip(curve.steps, (1, 2, 3), strict=True):
        assert times * budget <= point < times * budget + config.n_envs * config.n_steps, out
    assert steps == curve.steps[-1], out
    return out


def exercise_2(settings: pl.Settings) -> dict[str, object]:
    """RIG with the true position as its representation, against RIG + PCLaSt.

    RIG's reward is −‖z(x) − z(goal)‖. With z the position (``normalise_table`` of the pixel
    centres) that is the straight-line distance, which ignores walls; with ψ∘φ it follows the
    corridors. The reward landscapes show it without any training: for the notebook's goal, the
    PCLaSt distance ranks the free pixels by geodesic distance better than the straight line does
    (asserted). RIG on the position is then trained (the profile's ``rig``) and scored on the
    harness's pairs, beside the committed full-profile record of RIG + PCLaSt (seed 0, the same
    pairs in the full profile). Whether the wall-blind reward costs success, as the landscapes
    predict, is what the two rates say after the full profile's training; the quick profile's run is
    far too short to compare with the record.
    """
    maze = pl.get_maze(MAZE)
    points = pixel_positions()
    free = maze.is_free(points)
    tables = {"position": normalise_table(points, maze), "PCLaSt": pclast_table(settings)}
    goal_pixel = int(pl.position_to_index(GOAL[None])[0])
    geodesic = pl.GeodesicOracle(maze).distance_field(GOAL).reshape(-1)[free]
    out: dict[str, object] = {}
    for name, table in tables.items():
        distance = np.linalg.norm(table - table[goal_pixel], axis=1)[free]
        out[f"{name} landscape rho"] = float(spearmanr(distance, geodesic).statistic)
    policy, curve = train_rig(
        maze, tables["position"], learners(settings).rig, SEED, curve_pairs(maze, settings.eval)
    )
    out["position success_rate"] = pl.evaluate(PolicyAgent(policy), scoring_pairs(settings))[1][
        "success_rate"
    ]
    out["position curve_success_rate"] = curve.success_rate
    full = pl.Settings.for_profile(pl.DEFAULT_PROFILE)
    record = runner.read_record(table1.Run("rig", "pclast", "none", MAZE, SEED), full)
    out["committed RIG + PCLaSt success_rate"] = record["metrics"]["success_rate"]
    assert out["PCLaSt landscape rho"] > out["position landscape rho"], out
    return out


def exercise_3(settings: pl.Settings) -> dict[str, object]:
    """CQL + PCLaSt with SAC's entropy bonus in the target, and conservative weights 0 and 20.

    Four runs of ``train_cql`` on the walk, the default and one change each, scored on the harness's
    pairs at the end of training (one curve point). With the entropy bonus in the Bellman target
    every step of wandering earns a bonus, while reaching the goal earns 1 and ends the episode, so
    the critics value the policy's actions higher than without it; the actor's loss, α log π − Q, is
    then lower (asserted), and in a long run the critics learn to value not arriving. The
    conservative weight sets how far Q is pushed down on actions the walk does not contain: at 0
    (plain offline SAC) nothing stops Q from overrating unseen actions, at 20 the critic is so
    pessimistic off the data that the policy clings to the walk's random actions. Which way success
    moves with each change is the question the full profile's 20K updates answer (notebook 06's
    "What it means" reports the entropy bonus's).
    """
    maze = pl.get_maze(MAZE)
    dataset = pl.get_dataset(maze, settings.planning_data)
    table = pclast_table(settings)
    base = dataclasses.replace(learners(settings).cql, curve_points=1)
    pairs = scoring_pairs(settings)
    changes = {
        "default": {},
        "entropy in target": {"entropy_in_target": True},
        "conservative weight 0": {"conservative_weight": 0.0},
        "conservative weight 20": {"conservative_weight": 20.0},
    }
    out: dict[str, dict[str, float]] = {}
    for label, change in changes.items():
        config = dataclasses.replace(base, **change)
        _, curve, losses = train_cql(dataset, table, config, SEED, pairs)
        out[label] = {"success_rate": curve.success_rate[-1], **losses}
    assert out["entropy in target"]["actor"] < out["default"]["actor"], out
    return out


EXERCISES = (exercise_1, exercise_2, exercise_3)


if __name__ == "__main__":
    from _run import run

    sys.exit(run(EXERCISES, sys.argv[1:]))
