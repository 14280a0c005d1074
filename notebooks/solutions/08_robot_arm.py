"""Worked solutions to the "Try this" exercises of notebook 08, the robot arm.

Run every exercise with ``python notebooks/solutions/08_robot_arm.py``, or one of them with
``python notebooks/solutions/08_robot_arm.py 2``. The sizes are those of the profile that
``PCLAST_PROFILE`` names: ``full`` (the default, the notebook's ``ArmConfig``, whose model is
shipped) or ``quick`` (the tests'), where every arm model is trained for the notebook's
encoder-comparison budget (``arm.compare_steps``: seconds, cached with the notebook's own
comparison), the probe and the abstraction are smaller (:data:`QUICK`) and PPO gets
:data:`QUICK_PPO`. Such models know little, so the quick profile checks the plumbing and the
parts of each answer that hold at any budget.
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np

import pclast_lite as pl
from pclast_lite.baselines.arm import train_arm_baseline
from pclast_lite.core.config.studies import ArmConfig
from pclast_lite.data.arm import ArmDataset, arm_dataset
from pclast_lite.envs import arm_kinematics
from pclast_lite.envs.arm import PlanarArm
from pclast_lite.envs.arm_kinematics import forward_kinematics
from pclast_lite.evaluation import metrics
from pclast_lite.evaluation.harness import EvaluationSet, arm_env, arm_pairs
from pclast_lite.experiments import arm_study, runner, table1
from pclast_lite.planning.hierarchy import Hierarchy, build_hierarchy
from pclast_lite.representation.networks import PclastModel
from pclast_lite.representation.training import TrainResult, arm_model, train

BOX = (0.55, 0.45, 0.75, 0.6)
"""The exercise's box on the table: x from 0.55 to 0.75, y from 0.45 to 0.6."""

QUICK_PPO = {"representation_steps": 512, "n_steps": 64}
"""Changes to the quick profile's PPO: seconds instead of a minute."""

QUICK = {"probe_steps": 200, "probe_states": 2000, "cluster_states": 2000}
"""Changes to the quick profile's ``ArmConfig`` besides its training (and the abstraction is
built over its ``cluster_states`` first walk states, not the whole walk)."""


def arm_config(settings: pl.Settings, **changes: object) -> ArmConfig:
    """The notebook's ``ArmConfig`` (full profile) or, in any other, one whose model is trained
    for ``compare_steps`` with :data:`QUICK`'s changes; with ``changes``."""
    if settings.profile != pl.DEFAULT_PROFILE:
        changes = {"train_steps": settings.arm.compare_steps, **QUICK, **changes}
    return dataclasses.replace(settings.arm, **changes)


def abstraction(
    model: PclastModel, walk: ArmDataset, config: ArmConfig, settings: pl.Settings
) -> Hierarchy:
    """The notebook's hierarchy over ψ of the walk (all of it in the full profile, its first
    ``cluster_states`` states in any other: each state is an image to render and encode)."""
    if settings.profile == pl.DEFAULT_PROFILE:
        return arm_study.arm_hierarchy(model, walk, settings)
    states = arm_study.mapped_states(model, walk, np.arange(config.cluster_states))
    return build_hierarchy(states, settings.abstraction)


def trained(config: ArmConfig, settings: pl.Settings) -> tuple[ArmDataset, TrainResult]:
    """The walk of ``config`` and the model trained on it (both cached)."""
    walk = arm_dataset(config)
    return walk, arm_model(config, walk, settings, config.seed)


def box_fragmentation(labels: np.ndarray, effectors: np.ndarray) -> float:
    """Notebook 03's fragmentation of clusters of end-effector positions, with the box's four
    sides as walls: the share of points cut off from their cluster's body by the box."""
    x0, y0, x1, y1 = BOX
    sides = [(x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)]
    return metrics.fragmentation(pl.Maze(walls=sides, name="box"), effectors, labels)["overall"]


def exercise_1(settings: pl.Settings) -> dict[str, object]:
    """A box on the table: do ψ's clusters split at it, as at the mazes' walls?

    With ``obstacles=(BOX,)`` the walk goes round the box (asserted: no end-effector position of the
    walk lies inside it). ψ's k-means clusters of walk states are then measured as notebook 03
    measures a maze's, with the box's sides as the walls: the share of states cut off from their
    cluster's body by the box. The same measure on the box-free arm's clusters, where the box is
    only drawn, is the reference: clusters that split at the box score lower with it than without.
    Whether they do is the question the full profile's model answers; the quick profile's barely
    trained ψ cannot be expected to know the box yet.
    """
    out: dict[str, object] = {}
    for label, obstacles in (("without box", ()), ("with box", (BOX,))):
        config = arm_config(settings, obstacles=obstacles)
        walk, result = trained(config, settings)
        labels, picked = arm_study.cluster_walk(
            result.model, walk, config.clusters, config.cluster_states, config.seed
        )
        x0, y0, x1, y1 = BOX
        inside = (walk.states[:, 0] > x0) & (walk.states[:, 0] < x1)
        inside &= (walk.states[:, 1] > y0) & (walk.states[:, 1] < y1)
        outside = ~inside[picked]
        out[label] = {
            "walk_inside_box": int(inside.sum()),
            "box_fragmentation": box_fragmentation(labels[outside], walk.states[picked][outside]),
            "purity": arm_study.cluster_purity(labels, walk.states[picked], config.clusters),
        }
    assert out["with box"]["walk_inside_box"] == 0, out
    return out


def exercise_2(settings: pl.Settings) -> dict[str, object]:
    """The CNN trained as long as the pooled encoder, and the two probes compared.

    Both encoders get the notebook model's budget (``train_steps``; ``compare_steps`` in the quick
    profile, where this is the notebook's own comparison), on the same walk and seed; the
    end-effector probe on frozen φ measures each, and the recorded seconds per step the cost.
    Whether the CNN catches up with the pooled encoder given the full budget is the question the
    full profile's probes answer; what the notebook's choice rests on, the pooled encoder's lower
    cost per step, is returned beside them. Asserted is what holds at any budget: both probes read
    the end-effector better than chance.
    """
    out: dict[str, dict[str, float]] = {}
    for encoder in ("pooled", "cnn"):
        config = arm_config(settings, encoder=encoder)
        walk, result = trained(config, settings)
        probe = arm_study.probe_effector(result.model, walk, config, config.seed)
        out[encoder] = {
            "steps": config.train_steps,
            "seconds_per_step": result.seconds / config.train_steps,
            "probe_rmse": probe["rmse"],
            "chance_rmse": probe["chance_rmse"],
        }
    for encoder, row in out.items():
        assert row["probe_rmse"] < row["chance_rmse"], (encoder, out)
    return out


def uncentred_training(config: ArmConfig, walk: ArmDataset, settings: pl.Settings) -> TrainResult:
    """``arm_model``'s training with the input centring switched off: ``mean_image`` stays at
    zeros. Not cached, so no uncentred model is ever found under the centred one's key."""
    centre = PclastModel.centre_inputs
    PclastModel.centre_inputs = lambda self, dataset, rng, count=2048: None
    try:
        model_config = dataclasses.replace(settings.model, encoder=config.encoder)
        return train(walk, model_config, config.train(config.seed))
    finally:
        PclastModel.centre_inputs = centre


def exercise_3(settings: pl.Settings) -> dict[str, object]:
    """Drop the input centring and watch f_AC's error in the training log.

    ``PclastModel.centre_inputs`` sets the RGB encoder's ``mean_image`` from the walk before
    training; here it is replaced by a no-op for one training (and put back after), so the encoder
    reads the raw image, mostly a constant grey table. The log's ``inverse_mse`` (eq. 1, next to its
    chance level, the mean squared action) shows whether f_AC learns anything without it: the
    notebook reports that it stayed at chance in trial runs. Asserted is that the comparison is the
    one intended: the uncentred encoder's ``mean_image`` is all zeros, the centred one's is not. The
    two logs, at the profile's budget, are the answer.
    """
    config = arm_config(settings)
    walk, centred = trained(config, settings)
    uncentred = uncentred_training(config, walk, settings)
    chance = float(np.mean(np.sum(walk.actions**2, axis=1)))
    out = {
        "chance_mse": chance,
        "centred_inverse_mse": [entry["inverse_mse"] for entry in centred.log],
        "uncentred_inverse_mse": [entry["inverse_mse"] for entry in uncentred.log],
    }
    assert not uncentred.model.encoder.mean_image.any(), out
    assert centred.model.encoder.mean_image.any(), out
    return out


def planner_row(
    model: PclastModel,
    hierarchy: Hierarchy,
    pairs: EvaluationSet,
    levels: int,
    config: pl.PlannerConfig,
) -> dict[str, float]:
    """The n-level planner's summary on the arm's pairs, at the harness's budgets (the
    notebook also runs each episode on to 100 steps, which triples the cost here)."""
    planner = pl.Planner(model, config, hierarchy, levels, "pclast", seed=0)
    return pl.evaluate(planner, pairs, make_env=arm_env)[1]


def fastest_solve_ms(
    model: PclastModel,
    hierarchy: Hierarchy,
    walk: ArmDataset,
    config: pl.PlannerConfig,
    repeats: int = 10,
) -> float:
    """The fastest of ``repeats`` low-level solves (ms) of the 2-level planner's first step
    between two far-apart walk poses. The minimum, because a busy machine only adds time; the
    inverse-model finish is off, so that every step solves."""
    planner = pl.Planner(
        model, dataclasses.replace(config, finish="none"), hierarchy, 2, "pclast", seed=0
    )
    start, goal = walk.observations(np.array([0, len(walk.poses) - 1]))
    times = []
    for _ in range(repeats):
        planner.reset(goal)
        planner.act(start)
        times.append(planner.step_parts["solve"])
    return 1e3 * min(times)


def exercise_4(settings: pl.Settings) -> dict[str, object]:
    """More levels (the 4-level planner) and a longer horizon (``horizon=3``).

    The notebook's hierarchy (32, 16, 8, 4 clusters of ψ over the walk) and pairs; the default
    configuration with the joint networks, as the notebook runs it on the arm, for the 2- and
    4-level rows and, on the 2-level row, with a horizon of 3. The arm has no walls, so the straight
    end-effector move is the shortest path and coarse waypoints can only pull the arm off it:
    whether more levels or a longer horizon raise success or SPL is the question the full profile's
    model answers. A longer horizon makes every solve roll δ three steps instead of one, so it costs
    more per solve (asserted on the fastest of ten solves of one step: episode means move with the
    machine's load and with how often the inverse-model finish skips the solve).
    """
    config = arm_config(settings)
    walk, result = trained(config, settings)
    hierarchy = abstraction(result.model, walk, config, settings)
    pairs = arm_pairs(PlanarArm(config.obstacles), config, settings)
    default = arm_study.ARM_PLANNERS["default"]
    runs = {
        "2-level": (default, 2),
        "4-level": (default, 4),
        "2-level, horizon 3": (dataclasses.replace(default, horizon=3), 2),
    }
    out: dict[str, dict[str, float]] = {}
    for label, (planner, levels) in runs.items():
        summary = planner_row(result.model, hierarchy, pairs, levels, planner)
        out[label] = {key: summary[key] for key in ("success_rate", "spl", "solve_ms")}
    horizons = {
        h: fastest_solve_ms(result.model, hierarchy, walk, dataclasses.replace(default, horizon=h))
        for h in (1, 3)
    }
    out["fastest solve ms by horizon"] = horizons
    assert horizons[3] > horizons[1], out
    return out


def posture_share(arm: PlanarArm, walk: ArmDataset) -> float:
    """Notebook 08's posture check: the share of 500 walk poses within 1e-3 rad of the pose the
    arm resolves for their end-effector."""
    index = np.random.default_rng(0).choice(len(walk.states), 500, replace=False)
    gaps = []
    for pose in walk.poses[index]:
        try:
            gaps.append(np.abs(arm.pose_for(forward_kinematics(pose)[-1]) - pose).max())
        except ValueError:
            gaps.append(np.inf)
    return float(np.mean(np.array(gaps) < 1e-3))


def exercise_5(settings: pl.Settings) -> dict[str, object]:
    """The null-space pull switched off: a posture that drifts with the walk's history.

    ``arm_kinematics.POSTURE_STEP = 0.0`` before the walk is built (and put back after: the walk,
    its model and its planner runs all happen with the pull off, as when the notebook is run again
    that way). The walk's cache key holds the constant, so the drifting walk is a walk of its own.
    The posture check's claim, that at least 90 % of the walk's poses sit at the resolved pose of
    their end-effector, then fails (asserted, beside the check of the normal walk, which passes):
    the elbow keeps wherever the walk's history left it. The probe and the 2-level planner's row on
    each walk's model are the rest of the answer: whether a goal image that shows an elbow no
    action controls is harder to reach is what they say at the full profile's training.
    """
    config = arm_config(settings)
    out: dict[str, dict[str, float]] = {}
    before = arm_kinematics.POSTURE_STEP
    for label, step in (("with the pull", before), ("without the pull", 0.0)):
        arm_kinematics.POSTURE_STEP = step
        try:
            walk, result = trained(config, settings)
            arm = PlanarArm(config.obstacles)
            probe = arm_study.probe_effector(result.model, walk, config, config.seed)
            hierarchy = abstraction(result.model, walk, config, settings)
            pairs = arm_pairs(arm, config, settings)
            default = arm_study.ARM_PLANNERS["default"]
            out[label] = {
                "posture_share": posture_share(arm, walk),
                "probe_rmse": probe["rmse"],
                "success_rate": planner_row(result.model, hierarchy, pairs, 2, default)[
                    "success_rate"
                ],
            }
        finally:
            arm_kinematics.POSTURE_STEP = before
    assert out["with the pull"]["posture_share"] >= 0.9 > out["without the pull"]["posture_share"]
    return out


def exercise_6(settings: pl.Settings) -> dict[str, object]:
    """PPO on ψ∘φ with the dense reward and three times the budget, on the arm.

    ``train_arm_baseline("ppo", "pclast", "dense", ...)`` with three times the profile's
    ``ppo.representation_steps`` (the exercise's 300K in the full profile; :data:`QUICK_PPO`'s
    budget in the quick one) on the notebook's model; its curve on the 20 curve pairs is returned
    beside the committed full-profile record's, trained for 1×. Whether three times the budget lifts
    the curve above the record's is the question the full profile answers; asserted is that the
    curve reached three times the budget.
    """
    config = arm_config(settings)
    ppo = settings.ppo
    if settings.profile != pl.DEFAULT_PROFILE:
        ppo = dataclasses.replace(ppo, **QUICK_PPO)
    budget = 3 * ppo.representation_steps
    longer = dataclasses.replace(
        settings, arm=config, ppo=dataclasses.replace(ppo, representation_steps=budget)
    )
    walk = arm_dataset(config)
    _, _, curve, extra = train_arm_baseline("ppo", "pclast", "dense", walk, longer, config.seed)
    full = pl.Settings.for_profile(pl.DEFAULT_PROFILE)
    record = runner.read_record(table1.Run("ppo", "pclast", "dense", table1.ARM, 0), full)
    out = {
        "curve_steps": curve.steps,
        "curve_success_rate": curve.success_rate,
        "committed_1x_curve": record["curve"],
    }
    assert extra["env_steps"] >= budget and curve.steps[-1] >= budget, out
    return out


EXERCISES = (exercise_1, exercise_2, exercise_3, exercise_4, exercise_5, exercise_6)


if __name__ == "__main__":
    from _run import run

    sys.exit(run(EXERCISES, sys.argv[1:]))
