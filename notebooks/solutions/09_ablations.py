"""Worked solutions to the "Try this" exercises of notebook 09, the ablations.

Run every exercise with ``python notebooks/solutions/09_ablations.py``, or one of them with
``python notebooks/solutions/09_ablations.py 2``. The sizes are those of the profile that
``PCLAST_PROFILE`` names: ``full`` (the default, the notebook's and the ablation sweep's) or
``quick`` (the tests'), where each map ψ is fitted for :data:`QUICK_STEPS_PSI` steps in
batches of :data:`QUICK_BATCH`, measured on :data:`QUICK_PAIRS` pairs, and the planners and
trainings are smaller still (see each exercise). As in the notebook, everything is fitted on
the full profile's Hallway model of seed 0 (shipped).
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import sys

import numpy as np
import torch

import pclast_lite as pl
from pclast_lite.core.config.representation import MapFitConfig
from pclast_lite.experiments import ablations
from pclast_lite.planning.hierarchy import build_hierarchy
from pclast_lite.representation import map_fit, refine
from pclast_lite.representation.refine import pixel_latents
from pclast_lite.representation.training import train

SEED = 0
MAZE = "hallway"

QUICK_BATCH = 128
"""Anchors per step of every ψ fit outside the full profile."""

QUICK_STEPS_PSI = 100
"""Steps of every ψ fit outside the full profile (half the quick profile's ``map_fit.steps``)."""

QUICK_PAIRS = {"random_pairs": 100, "local_pairs": 100, "wall_pairs": 50}
"""The map measures' pairs outside the full profile (each is a grid search); their
fragmentation clusters :data:`QUICK_STATES` walk states there."""

QUICK_STATES = 5000

QUICK_PLANNER_PAIRS = 10
"""Start/goal pairs of exercise 2's planners outside the full profile."""

QUICK_WALK = 20_001
"""States of the walk (its first 20K steps) exercise 2's abstraction is built over outside the
full profile."""

QUICK_STEPS = 5
"""Training steps of exercise 3 outside the full profile (the exercise's few hundred there)."""


def quick(settings: pl.Settings) -> bool:
    """Whether ``settings`` are another profile's than the full one."""
    return settings.profile != pl.DEFAULT_PROFILE


def fit_config(settings: pl.Settings, **changes: object) -> MapFitConfig:
    """``settings.map_fit`` with ``changes`` and seed :data:`SEED` (the sweep's); outside the full
    profile for :data:`QUICK_STEPS_PSI` steps of :data:`QUICK_BATCH`."""
    if quick(settings):
        changes = {"batch_size": QUICK_BATCH, "steps": QUICK_STEPS_PSI, **changes}
    return dataclasses.replace(settings.map_fit, seed=SEED, **changes)


def measure_settings(settings: pl.Settings) -> pl.Settings:
    """``settings`` whose ablation measures use :data:`QUICK_PAIRS` outside the full profile."""
    if not quick(settings):
        return settings
    ablation = dataclasses.replace(
        settings.ablation, fragmentation_states=QUICK_STATES, **QUICK_PAIRS
    )
    return dataclasses.replace(settings, ablation=ablation)


def exercise_1(settings: pl.Settings) -> dict[str, object]:
    """A wider window with hard negatives: does the local ranking come back?

    Three refits of ψ on the frozen φ, alike but for the window and the negatives: d_m = 2 (the
    paper's), d_m = 8, and d_m = 8 with hard negatives (of 8 random states, the one ψ currently
    places closest). Each is measured as the sweep measures its maps (``ablations.map_measures``).
    The wider window orders random pairs better than d_m = 2 (asserted), the gain the notebook
    reports; whether hard negatives, which make the loss separate states ψ already confuses, give
    back the order of local pairs that the wider window costs is the question the ``spearman_local``
    values answer at the full profile's 5000 steps.
    """
    walk = pl.get_dataset(MAZE, settings.planning_data)
    variants = {
        "d_m 2": {"d_m": 2},
        "d_m 8": {"d_m": 8},
        "d_m 8, hard negatives": {"d_m": 8, "negatives": "hard"},
    }
    measured = measure_settings(settings)
    out: dict[str, dict[str, float]] = {}
    for label, change in variants.items():
        model, _, seconds = map_fit.get_fitted_map(
            MAZE, SEED, fit_config(settings, **change), settings, walk
        )
        out[label] = {**ablations.map_measures(model, walk, measured, SEED), "seconds": seconds}
    assert out["d_m 8"]["spearman_random"] > out["d_m 2"]["spearman_random"], out
    return out


def exercise_2(settings: pl.Settings) -> dict[str, object]:
    """Where the quasimetric map's detours come from: steps on the pairs both maps reach.

    The 2-level planner (the default, with the refitted δ and f₁) runs once with the joint ψ and
    once with a quasimetric ψ refitted on the same φ, on the same pairs (the harness's;
    :data:`QUICK_PLANNER_PAIRS` of them outside the full profile) and the same finest abstraction
    level, built from each map over the walk (its first :data:`QUICK_WALK` states outside the full
    profile; ψ∘φ is read from a table of the 10,000 pixels, since φ takes one value per pixel). On
    the pairs both reach, the extra steps the quasimetric map takes are returned at their 10th, 50th
    and 90th percentiles: a median near zero with a large 90th percentile says a few pairs make the
    detours, a median well above zero says every path is longer. Which it is, is the question the
    full profile's 100 pairs answer. Asserted is the part that holds with any number of pairs: every
    episode counted as reached by both ended at the goal for both.
    """
    walk = pl.get_dataset(MAZE, settings.planning_data)
    joint, refined = refine.get_refined(MAZE, SEED, settings, walk)
    quasi, _, _ = map_fit.get_fitted_map(
        MAZE, SEED, fit_config(settings, objective="quasimetric"), settings, walk
    )
    pairs_config = settings.eval
    if quick(settings):
        pairs_config = dataclasses.replace(pairs_config, pairs=QUICK_PLANNER_PAIRS)
    pairs = pl.evaluation_set(MAZE, pairs_config)
    finest = dataclasses.replace(settings.abstraction, clusters=settings.abstraction.clusters[:1])
    index = pl.position_to_index(walk.states[: QUICK_WALK if quick(settings) else None])
    episodes = {}
    for name, model in (("joint", joint), ("quasimetric", quasi)):
        with torch.no_grad():
            table = model.map_latents(pixel_latents(model).cpu().numpy())
        hierarchy = build_hierarchy(table[index], finest)
        planner = pl.Planner(model, settings.planner, hierarchy, 2, "pclast", SEED, refined)
        episodes[name] = pl.evaluate(planner, pairs)[0]
    pairwise = zip(episodes["joint"], episodes["quasimetric"], pairs.goals, strict=True)
    both = [(j, q, goal) for j, q, goal in pairwise if j.success and q.success]
    extra = [q.steps - j.steps for j, q, _ in both]
    out = {
        "pairs": len(pairs.starts),
        "reached_by_both": len(both),
        "success_rate": {
            name: float(np.mean([e.success for e in e_])) for name, e_ in episodes.items()
        },
        "extra_steps_10_50_90": np.percentile(extra, [10, 50, 90]).tolist() if extra else None,
    }
    for j, q, goal in both:
        for episode in (j, q):
            assert np.linalg.norm(episode.positions[-1] - goal) < pl.SUCCESS_DISTANCE, out
    return out


def weights_digest(result: pl.TrainResult) -> str:
    """The first 16 hex digits of the SHA-256 of a trained model's weights, in order."""
    weights = result.model.state_dict().values()
    return hashlib.sha256(b"".join(w.numpy().tobytes() for w in weights)).hexdigest()[:16]


def exercise_3(settings: pl.Settings) -> dict[str, object]:
    """Same seed, same weights? One short training, twice, and once more with two threads.

    ``train`` on the planning walk with the planning training of seed 1, shortened (a few hundred
    steps in the full profile, :data:`QUICK_STEPS` in any other): run twice in one process, with the
    same threads, it gives the same weights bit for bit (asserted): every random draw comes from the
    seeded generators, and on one thread the CPU kernels add in a fixed order. Run with
    ``PCLAST_THREADS=2`` (set here for that run and put back after), the matrix products may split
    their sums between two threads and round differently; whether the digest changes is returned.
    That, a different library version or CPU, and anything that draws from the generators in between
    are what can make two runs of one configuration disagree, and over a long training a difference
    in the last bit grows.
    """
    walk = pl.get_dataset(MAZE, settings.planning_data)
    steps = QUICK_STEPS if quick(settings) else 200
    short = dataclasses.replace(settings.planning_train_for(1), steps=steps)
    if quick(settings):
        short = dataclasses.replace(short, batch_size=64)
    digests = [weights_digest(train(walk, settings.model, short)) for _ in range(2)]
    before = os.environ.get("PCLAST_THREADS")
    os.environ["PCLAST_THREADS"] = "2"
    try:
        two_threads = weights_digest(train(walk, settings.model, short))
    finally:
        if before is None:
            del os.environ["PCLAST_THREADS"]
        else:
            os.environ["PCLAST_THREADS"] = before
    out = {
        "steps": steps,
        "digests": digests,
        "two_threads": two_threads,
        "two_threads_same": two_threads == digests[0],
    }
    assert digests[0] == digests[1], out
    return out


EXERCISES = (exercise_1, exercise_2, exercise_3)


if __name__ == "__main__":
    from _run import run

    sys.exit(run(EXERCISES, sys.argv[1:]))
