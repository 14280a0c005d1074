"""Worked solutions to the "Try this" exercises of notebook 05, hierarchical planning.

Run every exercise with ``python notebooks/solutions/05_hierarchical_planning.py``, or one of
them with ``python notebooks/solutions/05_hierarchical_planning.py 2``. The sizes are those of
the profile that ``PCLAST_PROFILE`` names: ``full`` (the default, the notebook's own) or
``quick`` (the tests'). As in the notebook, planning uses the full profile's models of seed 0
and their refitted networks in every profile (shipped with the repository); the profile sets
the mazes, the pairs and the walk the abstraction is built on (outside the full profile, where
each exercise has seconds for several planners, :data:`QUICK_PAIRS` pairs drawn as the harness
draws its own and the first :data:`QUICK_WALK` states of the walk).
"""

from __future__ import annotations

import dataclasses
import sys

import networkx as nx
import numpy as np
import torch

import pclast_lite as pl
from pclast_lite.evaluation import harness
from pclast_lite.experiments import planner_rows
from pclast_lite.planning.hierarchy import Hierarchy, build_hierarchy
from pclast_lite.representation import refine
from pclast_lite.representation.networks import RefinedNetworks
from pclast_lite.representation.refine import pixel_latents

SEED = 0

QUICK_WALK = 20_001
"""States of the walk (its first 20K steps) the abstraction is built over outside the full
profile."""

QUICK_PAIRS = 10
"""Start/goal pairs per planner outside the full profile."""

FAILURES = tuple(f"{key.replace(' ', '_')}_rate" for key in planner_rows.OUTCOME_KEYS)
"""The summary keys of notebook 05's failure classes (no path, near miss, pinned, detour)."""


def evaluation_pairs(maze: str, settings: pl.Settings) -> harness.EvaluationSet:
    """The harness's pairs, or outside the full profile :data:`QUICK_PAIRS` pairs drawn the way
    the harness draws its own (``EvalConfig(pairs=...)``)."""
    if settings.profile == pl.DEFAULT_PROFILE:
        return pl.evaluation_set(maze, settings.eval)
    return pl.evaluation_set(maze, dataclasses.replace(settings.eval, pairs=QUICK_PAIRS))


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


def planner_row(
    model: pl.PclastModel,
    refined: RefinedNetworks,
    hierarchy: Hierarchy,
    levels: int,
    config: pl.PlannerConfig,
    pairs: harness.EvaluationSet,
) -> dict[str, float]:
    """One planner row on ``pairs``: the harness's summary with notebook 05's failure classes
    (``no_path_rate``, ``near_miss_rate``, ``pinned_rate``, ``detour_rate``)."""
    planner = pl.Planner(model, config, hierarchy, levels, "pclast", SEED, refined)
    episodes, _ = pl.evaluate(planner, pairs)
    return planner_rows.summarize_row(episodes, pairs, model, hierarchy)[1]


def exercise_1(settings: pl.Settings) -> dict[str, object]:
    """Keep every edge: ``AbstractionConfig(nucleus=1.0)`` against the paper's 0.9.

    The same k-means clusters (same seed and walk) at the finest level, the graph the 2-level
    planner searches and the "no path" class is read on, so only the edges differ: with a nucleus of
    1.0 every observed transition between two clusters is an edge, the rare ones that clustering
    errors create included, so the graph keeps more edges (asserted). A graph with more edges is
    connected wherever the filtered one is: it stays strongly connected if the filtered one is
    (asserted), so the "no path" class cannot grow. What the extra edges cost is the question the
    2-level planner's success and failure classes answer: an edge that a clustering error created
    promises a move through a wall.
    """
    out: dict[str, object] = {}
    for name in settings.eval.mazes:
        dataset = pl.get_dataset(name, settings.planning_data)
        model, nets = refine.get_refined(name, SEED, settings, dataset)
        walk = mapped_walk(model, dataset, settings)
        pairs = evaluation_pairs(name, settings)
        for nucleus in (0.9, 1.0):
            config = dataclasses.replace(
                settings.abstraction, clusters=settings.abstraction.clusters[:1], nucleus=nucleus
            )
            hierarchy = build_hierarchy(walk, config)
            summary = planner_row(model, nets, hierarchy, 2, settings.planner, pairs)
            finest = hierarchy.levels[0].graph
            out[f"{name}, nucleus {nucleus}"] = {
                "edges": finest.number_of_edges(),
                "strongly_connected": nx.is_strongly_connected(finest),
                **{key: summary[key] for key in ("success_rate", "spl", *FAILURES)},
            }
        kept, every = out[f"{name}, nucleus 0.9"], out[f"{name}, nucleus 1.0"]
        assert every["edges"] > kept["edges"], out
        assert every["strongly_connected"] or not kept["strongly_connected"], out
    return out


def exercise_2(settings: pl.Settings) -> dict[str, object]:
    """Finer waypoints, fewer levels: ``clusters=(64, 16, 4)`` against (32, 16, 8, 4).

    Each hierarchy runs the default planner with all its levels (n = 4 and n = 5). With 64 clusters
    at the finest level a waypoint is a shorter ψ-distance ahead: the mean weight of the finest
    graph's edges, the ψ-distance between the centroids it joins, is smaller than with 32
    (asserted). Shorter hops keep the agent closer to the straight path through each corridor, but
    the low-level planner has to reach more waypoints, and a centroid of a small cluster can sit
    closer to a wall; whether SPL rises is the question the returned rows answer.
    """
    out: dict[str, object] = {}
    for name in settings.eval.mazes:
        dataset = pl.get_dataset(name, settings.planning_data)
        model, nets = refine.get_refined(name, SEED, settings, dataset)
        walk = mapped_walk(model, dataset, settings)
        pairs = evaluation_pairs(name, settings)
        for clusters in (settings.abstraction.clusters, (64, 16, 4)):
            config = dataclasses.replace(settings.abstraction, clusters=clusters)
            hierarchy = build_hierarchy(walk, config)
            weights = [w for _, _, w in hierarchy.levels[0].graph.edges(data="weight")]
            levels = len(clusters) + 1
            summary = planner_row(model, nets, hierarchy, levels, settings.planner, pairs)
            out[f"{name}, clusters {clusters}"] = {
                "finest_mean_edge_weight": float(np.mean(weights)),
                "levels": levels,
                "success_rate": summary["success_rate"],
                "spl": summary["spl"],
            }
        default = out[f"{name}, clusters {settings.abstraction.clusters}"]
        finer = out[f"{name}, clusters (64, 16, 4)"]
        assert finer["finest_mean_edge_weight"] < default["finest_mean_edge_weight"], out
    return out


def exercise_3(settings: pl.Settings) -> dict[str, object]:
    """The paper's planner with one of our changes at a time, on the 5-level row.

    ``PlannerConfig.paper(networks="refined")`` swaps in the refitted δ (and nothing else: the
    paper's finish, CEM to the end, stays); ``PlannerConfig.paper(refinement="corridor")`` swaps
    Algorithm 1's coarse-to-fine rule for the corridor; the default has both and the inverse finish.
    The refitted δ alone raises the paper planner's success (asserted, on every maze of the
    profile), since with the joint δ most failures are near misses and episodes pinned at walls. The
    corridor removes the detours that the paper's rule adds level by level; how much that buys on
    each maze, alone and on top of the refitted δ, is the question the returned rows answer.
    """
    configs = {
        "paper": pl.PlannerConfig.paper(),
        "paper + refined δ": pl.PlannerConfig.paper(networks="refined"),
        "paper + corridor": pl.PlannerConfig.paper(refinement="corridor"),
    }
    out: dict[str, object] = {}
    for name in settings.eval.mazes:
        dataset = pl.get_dataset(name, settings.planning_data)
        model, nets = refine.get_refined(name, SEED, settings, dataset)
        hierarchy = build_hierarchy(mapped_walk(model, dataset, settings), settings.abstraction)
        pairs = evaluation_pairs(name, settings)
        levels = len(settings.abstraction.clusters) + 1
        rows = {
            label: planner_row(model, nets, hierarchy, levels, config, pairs)
            for label, config in configs.items()
        }
        out[name] = {
            label: {key: row[key] for key in ("success_rate", "spl", "detour_rate")}
            for label, row in rows.items()
        }
        rates = {label: row["success_rate"] for label, row in rows.items()}
        assert rates["paper + refined δ"] > rates["paper"], (name, out)
    return out


EXERCISES = (exercise_1, exercise_2, exercise_3)


if __name__ == "__main__":
    from _run import run

    sys.exit(run(EXERCISES, sys.argv[1:]))
