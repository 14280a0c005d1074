"""Worked solutions to the "Try this" exercises of notebook 04, the forward model and the
low-level planner.

Run every exercise with ``python notebooks/solutions/04_forward_model_and_low_level_planner.py``,
or one of them with ``python notebooks/solutions/04_forward_model_and_low_level_planner.py 2``.
The sizes are those of the profile that ``PCLAST_PROFILE`` names: ``full`` (the default, the
notebook's own) or ``quick`` (the tests'). As in the notebook, planning uses the full profile's
Hallway model of seed 0 and its refitted networks in every profile (shipped with the
repository); the profile sets the pairs, the refits' lengths and the counts below.
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import torch

import pclast_lite as pl
from pclast_lite.envs import MAX_ACTION
from pclast_lite.evaluation import harness, metrics
from pclast_lite.experiments.forward_study import ForwardStudyRun
from pclast_lite.planning import low_level
from pclast_lite.planning.hierarchy import Hierarchy, build_hierarchy
from pclast_lite.representation import refine
from pclast_lite.representation.refine import pixel_latents

SEED = 0
MAZE = "hallway"

QUICK_WALK = 20_001
"""States of the walk (its first 20K steps) the abstraction is built over outside the full
profile."""

QUICK_PAIRS = 10
"""Start/goal pairs of the planners' runs outside the full profile, where each exercise has
seconds for several planners."""

QUICK_CASES = (10, 21)
"""Cases of the landing test outside the full profile, and the side of its grid of actions
(the notebook's 60 cases on a 41 × 41 grid there)."""

QUICK_ROLLOUTS = 500
"""Walk stretches of the open-loop error outside the full profile (the notebook's 2000)."""

QUICK_REFIT = 100
"""Steps of exercise 1's direct-mean δ outside the full profile (a fifth of the quick study's
``design_steps``: seconds)."""


def pair_count(settings: pl.Settings) -> int:
    """Start/goal pairs of the planners' runs: the harness's, :data:`QUICK_PAIRS` outside the full
    profile."""
    return settings.eval.pairs if settings.profile == pl.DEFAULT_PROFILE else QUICK_PAIRS


def evaluation_pairs(settings: pl.Settings) -> harness.EvaluationSet:
    """The harness's pairs, or outside the full profile :func:`pair_count` pairs drawn the way the
    harness draws its own (``EvalConfig(pairs=...)``)."""
    return pl.evaluation_set(MAZE, dataclasses.replace(settings.eval, pairs=pair_count(settings)))


def mapped_walk(
    model: pl.PclastModel, dataset: pl.TransitionDataset, settings: pl.Settings
) -> np.ndarray:
    """ψ(φ(x)) of the walk's states that the abstraction clusters: all of them in the full profile,
    the first :data:`QUICK_WALK` in any other (each level's k-means fits on up to 50K states). As
    ``hierarchy.mapped_walk`` computes it but by a look-up in a table of the 10,000 pixels,
    since φ takes one value per pixel: 50 times fewer passes through ψ for the 500K-step walk."""
    states = (
        dataset.states if settings.profile == pl.DEFAULT_PROFILE else dataset.states[:QUICK_WALK]
    )
    with torch.no_grad():
        table = model.map_latents(pixel_latents(model).cpu().numpy())
    return table[pl.position_to_index(states)]


def planning_setup(settings: pl.Settings) -> tuple[pl.PclastModel, pl.TransitionDataset, Hierarchy]:
    """The planning model, its walk and the finest abstraction level (all a 2-level planner
    reads of ``settings.abstraction``)."""
    dataset = pl.get_dataset(MAZE, settings.planning_data)
    model = pl.planning_model(MAZE, SEED, settings, dataset)
    finest = dataclasses.replace(settings.abstraction, clusters=settings.abstraction.clusters[:1])
    return model, dataset, build_hierarchy(mapped_walk(model, dataset, settings), finest)


def landing_errors(
    model: pl.PclastModel, deltas: dict[str, torch.nn.Module], cases: int, side: int
) -> dict[str, np.ndarray]:
    """Notebook 04's landing test, for the ψ cost through each δ: from a start within 0.1 of a
    goal that one action of a ``side`` × ``side`` grid reaches, where does the action the cost
    ranks best really land?"""
    maze = pl.get_maze(MAZE)
    grid = np.stack(np.meshgrid(*[np.linspace(-MAX_ACTION, MAX_ACTION, side)] * 2), -1)
    grid = grid.reshape(-1, 2)
    grid_t = torch.as_tensor(grid, dtype=torch.float32)
    rng = np.random.default_rng(SEED)
    found: dict[str, list[float]] = {name: [] for name in deltas}
    while len(found[next(iter(deltas))]) < cases:
        goal = maze.sample_free(rng, 1)[0]
        start = goal + rng.uniform(-0.1, 0.1, 2)
        if not maze.is_free(start[None])[0]:
            continue
        lands = np.array([maze.step(start, a) for a in grid])
        if np.linalg.norm(lands - goal, axis=1).min() > 0.01:
            continue
        with torch.no_grad():
            goal_psi = model.map(torch.as_tensor(model.encode_positions(goal[None])))
            s0 = torch.as_tensor(model.encode_positions(start[None])).expand(len(grid), -1)
            for name, delta in deltas.items():
                gap = model.map(delta(s0, grid_t)[0]) - goal_psi
                best = int(gap.pow(2).sum(dim=1).argmin())
                found[name].append(float(np.linalg.norm(lands[best] - goal)))
    return {name: np.array(values) for name, values in found.items()}


def exercise_1(settings: pl.Settings) -> dict[str, object]:
    """Plan with the direct-mean δ, the study's most precise design, against the default.

    The default δ is the shipped residual refit (``settings.refine``); the direct one is the study's
    "direct mean" variant (``forward_residual=False``, at ``forward_study.design_steps``: 20K in the
    full profile, where the two differ in that alone; :data:`QUICK_REFIT` in any other). For each:
    the open-loop error one step ahead and at walls, the landing test of the ψ cost through it (the
    notebook's 60 cases, :data:`QUICK_CASES` in the quick profile) and the 2-level planner's success
    and SPL on the harness's pairs. Asserted, in both profiles: the default refit beats the joint δ
    one step ahead. Whether the direct mean's fraction of a pixel shows in landing, success or SPL
    is for the full profile to say (a few episodes in 100 are noise); the quick profile's short
    direct mean has not yet learned that nothing moves, which a residual δ starts from.
    """
    model, dataset, hierarchy = planning_setup(settings)
    study = settings.forward_study
    direct = ForwardStudyRun("direct-mean", study.design_steps, MAZE, SEED).refine_config(settings)
    if settings.profile != pl.DEFAULT_PROFILE:
        direct = dataclasses.replace(direct, forward_steps=QUICK_REFIT)
    designs = {"default": settings.refine, "direct mean": direct}
    pairs = evaluation_pairs(settings)
    full = settings.profile == pl.DEFAULT_PROFILE
    rollouts = 2000 if full else QUICK_ROLLOUTS

    def open_loop(delta: torch.nn.Module) -> refine.ForwardErrors:
        return refine.forward_errors(model, delta, dataset, np.random.default_rng(SEED), rollouts)

    joint = open_loop(model.forward_model)
    out: dict[str, object] = {"joint δ one step px": float(joint.open_loop[0])}
    deltas = {}
    for name, config in designs.items():
        variant = dataclasses.replace(settings, refine=config)
        _, nets = refine.get_refined(MAZE, SEED, variant, dataset)
        deltas[name] = nets.forward_model
        errors = open_loop(nets.forward_model)
        planner = pl.Planner(model, settings.planner, hierarchy, 2, "pclast", SEED, nets)
        summary = pl.evaluate(planner, pairs)[1]
        out[name] = {
            "one_step_px": float(errors.open_loop[0]),
            "wall_px": errors.wall_error,
            "success_rate": summary["success_rate"],
            "spl": summary["spl"],
        }
    cases, side = (60, 41) if full else QUICK_CASES
    for name, errors in landing_errors(model, deltas, cases, side).items():
        out[name]["landing_median"] = float(np.median(errors))
        out[name]["landing_within_radius"] = float(np.mean(errors < pl.SUCCESS_DISTANCE))
    assert out["default"]["one_step_px"] < out["joint δ one step px"], out
    return out


class TriggeredPlanner(pl.Planner):
    """The default planner with another trigger for its inverse finish: ``reachable`` (the
    default, ψ's classifier rates the goal reachable), ``cluster`` (the state is in the goal's
    finest cluster, the official code's trigger) or ``always`` (f₁ on every step)."""

    def __init__(self, *args: object, trigger: str, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)
        self.trigger = trigger

    @torch.no_grad()
    def _finish(self, latent: torch.Tensor, mapped: np.ndarray) -> np.ndarray | None:
        if self.trigger == "reachable":
            return super()._finish(latent, mapped)
        if self.trigger == "cluster":
            finest = self.hierarchy.levels[0]
            here, goal = finest.assign(np.stack([mapped, self._goal_mapped]))
            if here != goal:
                return None
        return self._inverse_action(latent)


def across_wall_pairs(settings: pl.Settings, count: int) -> harness.EvaluationSet:
    """``count`` start/goal pairs closer than 0.15 with a wall between them, with the harness's
    optimal steps and budgets."""
    maze = pl.get_maze(MAZE)
    starts, goals = metrics.sample_pairs(maze, np.random.default_rng(SEED), count, True)
    oracle = harness.oracle(maze)
    optimal = oracle.optimal_steps(starts, goals)
    budgets = np.ceil(settings.eval.budget_factor * optimal).astype(np.int64)
    return harness.EvaluationSet(
        maze,
        starts,
        goals,
        optimal,
        oracle.distance(starts, goals),
        budgets + settings.eval.budget_extra,
    )


def exercise_2(settings: pl.Settings) -> dict[str, object]:
    """The inverse finish's trigger: ψ's "reachable", the goal's finest cluster, or always.

    ``TriggeredPlanner`` changes only when the default 2-level planner hands the step to f₁. Each
    trigger runs on the harness's pairs (:data:`QUICK_PAIRS` of them outside the full profile) and
    on pairs that start next to the goal with a wall in between (half as many). The near misses
    (came within 0.1, never within 0.03) are the episodes the finish is for. f₁ always heads
    straight for the goal, so triggering it always, or on a cluster that a wall cuts through, walks
    into the wall on the across-wall pairs: there ``always`` succeeds less often than the default
    (asserted), which lets ψ decide, and ψ rates the far side of a wall unreachable
    (``across_wall_rated_reachable``, the share of those starts from which ψ's classifier would hand
    over to f₁ at once, is below a half: asserted). Which trigger leaves the fewest near misses on
    the harness's pairs is the question the returned rates answer.
    """
    model, _, hierarchy = planning_setup(settings)
    _, nets = refine.get_refined(MAZE, SEED, settings)
    sets = {
        "pairs": evaluation_pairs(settings),
        "across_wall": across_wall_pairs(settings, pair_count(settings) // 2),
    }
    out: dict[str, object] = {}
    for trigger in ("reachable", "cluster", "always"):
        rates = {}
        for kind, pairs in sets.items():
            planner = TriggeredPlanner(
                model, settings.planner, hierarchy, 2, "pclast", SEED, nets, trigger=trigger
            )
            summary = pl.evaluate(planner, pairs)[1]
            rates[f"{kind}_success"] = summary["success_rate"]
            rates[f"{kind}_near_miss"] = summary["near_rate"] - summary["success_rate"]
        out[trigger] = rates
    across = sets["across_wall"]
    with torch.no_grad():
        here, there = (
            torch.as_tensor(model.map_latents(model.encode_positions(points)))
            for points in (across.starts, across.goals)
        )
        out["across_wall_rated_reachable"] = float(
            (model.map.logit(here, there) > 0).float().mean()
        )
    assert out["always"]["across_wall_success"] < out["reachable"]["across_wall_success"], out
    assert out["across_wall_rated_reachable"] < 0.5, out
    return out


def exercise_3(settings: pl.Settings) -> dict[str, object]:
    """Adam with 100 steps instead of 30: does it solve the low-level problem as well as CEM?

    One solve at a time, on the paper's planner (joint δ, ``PlannerConfig.paper``): from walk
    states, towards ψ of the walk's state five steps later (a waypoint's distance), each solver
    solves once and the cost of its plan through δ is compared (half as many problems as the harness
    has pairs). More descent steps lower Adam's cost on average and match CEM's cost (within 5 %)
    more often (both asserted); ``adam_100_matches_cem`` says how often. The notebook's explanation
    of Adam's failures, gradients that say little at walls, is checked by the starts' mean distance
    to a wall, for the problems Adam-100 still loses and for the rest (``wall_distance_*``). The
    harness's success with ``adam_steps=100`` is the notebook's solver cell with this config, a
    question for the full profile (each Adam solve is about three times as slow as with 30 steps).
    """
    dataset = pl.get_dataset(MAZE, settings.planning_data)
    model = pl.planning_model(MAZE, SEED, settings, dataset)
    configs = {
        "cem": pl.PlannerConfig.paper(),
        "adam_30": pl.PlannerConfig.paper(solver="adam"),
        "adam_100": pl.PlannerConfig.paper(solver="adam", adam_steps=100),
    }
    rng = np.random.default_rng(SEED)
    t = rng.integers(0, len(dataset) - 5, pair_count(settings))
    starts = torch.as_tensor(model.encode_positions(dataset.states[t]))
    targets = torch.as_tensor(model.map_latents(model.encode_positions(dataset.states[t + 5])))
    costs: dict[str, list[float]] = {name: [] for name in configs}
    for start, target in zip(starts, targets, strict=True):
        objective = low_level.latent_objective(
            model.forward_model, start, low_level.PclastCost(model, target)
        )
        for name, config in configs.items():
            generator = torch.Generator().manual_seed(SEED)
            plan = low_level.SOLVERS[config.solver](objective, config, generator)
            with torch.no_grad():
                costs[name].append(float(objective(plan[None])[0]))
    cost = {name: np.array(values) for name, values in costs.items()}
    matches = {name: cost[name] <= 1.05 * cost["cem"] for name in ("adam_30", "adam_100")}
    wall = dataset.maze.wall_distance(dataset.states[t])
    out = {
        **{f"{name}_mean_cost": float(values.mean()) for name, values in cost.items()},
        **{f"{name}_matches_cem": float(np.mean(hit)) for name, hit in matches.items()},
        "wall_distance_adam_100_loses": float(wall[~matches["adam_100"]].mean()),
        "wall_distance_adam_100_matches": float(wall[matches["adam_100"]].mean()),
    }
    assert out["adam_100_mean_cost"] <= out["adam_30_mean_cost"], out
    assert out["adam_100_matches_cem"] > out["adam_30_matches_cem"], out
    return out


EXERCISES = (exercise_1, exercise_2, exercise_3)


if __name__ == "__main__":
    from _run import run

    sys.exit(run(EXERCISES, sys.argv[1:]))
