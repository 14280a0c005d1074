"""Worked solutions to the "Try this" exercises of notebook 03, the clustering figures.

Run every exercise with ``python notebooks/solutions/03_clustering_figures.py``, or one of them
with ``python notebooks/solutions/03_clustering_figures.py 2``. The sizes are those of the
profile that ``PCLAST_PROFILE`` names: ``full`` (the default, the notebook's own sizes) or
``quick`` (the tests'), where k-means is fitted on :data:`QUICK_FIT` states and every model
these exercises train gets :data:`QUICK_TRAIN`.
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import torch

import pclast_lite as pl
from pclast_lite.evaluation import metrics
from pclast_lite.representation.refine import pixel_latents

SEED = 0

STATES = 100_000
"""Walk states clustered, as in the notebook."""

QUICK_FIT = 2500
"""States k-means is fitted on outside the full profile (the notebook's 50K take a minute for
φ's 256 dimensions there); every one of the :data:`STATES` is then assigned."""

QUICK_TRAIN = {"steps": 30, "batch_size": 64}
"""Training of the models these exercises train, outside the full profile: seconds, not
minutes, so the quick profile checks the plumbing and the robust part of each answer."""

MINE = pl.Maze(walls=[(0.5, 0.0, 0.5, 0.9), (0.0, 0.5, 0.4, 0.5)], name="mine")
"""Notebook 00's own maze (its "try this" 1): a long wall with a door at the top and a shelf."""


def fit_size(settings: pl.Settings) -> int:
    """States k-means is fitted on: the library's default in the full profile."""
    return 50_000 if settings.profile == pl.DEFAULT_PROFILE else QUICK_FIT


def training(settings: pl.Settings, **changes: object) -> pl.TrainConfig:
    """The notebook's training in the full profile, :data:`QUICK_TRAIN` in any other."""
    if settings.profile != pl.DEFAULT_PROFILE:
        changes = {**QUICK_TRAIN, **changes}
    return dataclasses.replace(settings.train, **changes)


def fragmentations(
    model: pl.PclastModel,
    dataset: pl.TransitionDataset,
    k: int,
    settings: pl.Settings,
    kmeans_seed: int = SEED,
) -> dict[str, float]:
    """Fragmentation of ACRO's (φ) and PCLaSt's (ψ∘φ) k-means clusters of the walk's states.

    φ takes one value per observation pixel, so both are read from a table of the 10,000 pixels:
    what ``encode_positions`` and ``map_latents`` compute, ten times fewer passes for 100K states.
    """
    pick = np.random.default_rng(SEED).choice(len(dataset.states), STATES, replace=False)
    positions = dataset.states[pick]
    with torch.no_grad():
        phi_table = pixel_latents(model).cpu().numpy()
    tables = {"ACRO": phi_table, "PCLaSt": model.map_latents(phi_table)}
    pixels = pl.position_to_index(positions)
    out = {}
    for method, table in tables.items():
        labels, _ = pl.kmeans(table[pixels], k, kmeans_seed, fit_size(settings))
        out[method] = metrics.fragmentation(dataset.maze, positions, labels)["overall"]
    return out


def exercise_1(settings: pl.Settings) -> dict[str, object]:
    """Smaller clusters: k = 32 and 64 instead of the notebook's 16.

    The notebook's models and states; only k changes (on the profile's mazes: all three in the full
    profile, Hallway in the quick one). More clusters mean more boundaries, and fewer states per
    cluster, so PCLaSt's fragmentation may creep up (compare the notebook's k = 16); what matters is
    whether ψ's clusters still stop at walls. At both k PCLaSt's clusters are less fragmented than
    ACRO's by at least a factor of 2 (asserted): a small ball in φ-space still reaches across a
    wall, since φ's geometry is the plane's, while a small ball in ψ-space is a short stretch of
    corridor.
    """
    out: dict[str, object] = {}
    for name in settings.eval.mazes:
        model = pl.get_model(name, settings.model, settings.train, settings.data).model
        dataset = pl.get_dataset(name, settings.data)
        for k in (32, 64):
            out[f"{name}, k {k}"] = fragmentations(model, dataset, k, settings)
    for key, frag in out.items():
        assert frag["PCLaSt"] * 2 < frag["ACRO"], (key, out)
    return out


def exercise_2(settings: pl.Settings) -> dict[str, object]:
    """Stability: another k-means seed, and another training seed.

    Hallway's notebook model is clustered with k-means seeds 0 and 1: the clusters differ, their
    kind does not, and PCLaSt's stay less fragmented than ACRO's with either seed (asserted). Then
    two models that differ only in their training seed, 0 and 1
    (``dataclasses.replace(settings.train, seed=...)``), are clustered alike. Whether the ordering
    survives a new training seed is the question their numbers answer in the full profile; with
    :data:`QUICK_TRAIN` neither ψ has learned the walls yet (ψ learns on a φ that is still learning
    the position), so the quick profile asserts only what holds at any length: ACRO's clusters
    straddle walls, more than 5 % of the points cut off, for both seeds. ``spread`` gives the range
    of each method's values over the k-means seeds.
    """
    dataset = pl.get_dataset("hallway", settings.data)
    notebook_model = pl.get_model("hallway", settings.model, settings.train, settings.data).model
    out: dict[str, dict[str, float]] = {}
    for kmeans_seed in (0, 1):
        out[f"notebook model, k-means seed {kmeans_seed}"] = fragmentations(
            notebook_model, dataset, 16, settings, kmeans_seed
        )
    spread = {
        method: [min(v[method] for v in out.values()), max(v[method] for v in out.values())]
        for method in ("ACRO", "PCLaSt")
    }
    for frag in out.values():
        assert frag["PCLaSt"] < frag["ACRO"], out
    for seed in (0, 1):
        run = pl.get_model(
            "hallway", settings.model, training(settings, seed=seed), settings.data, dataset=dataset
        )
        out[f"training seed {seed}"] = fragmentations(run.model, dataset, 16, settings)
        assert out[f"training seed {seed}"]["ACRO"] > 0.05, out
    return {**out, "spread": spread}


def exercise_3(settings: pl.Settings) -> dict[str, object]:
    """A maze of your own: do its walls show up as cluster boundaries?

    Notebook 00's own maze, its walk (``pl.get_dataset``) and a model trained on it with
    ``pl.get_model``. Fragmentation counts exactly the failure of a cluster to stop at a wall: walls
    that show as cluster boundaries give a low fragmentation. ACRO's clusters are balls in the plane
    and cross the long wall and the shelf whatever the training (asserted: more than 5 % of the
    points cut off). Whether PCLaSt's stop at them, as on the presets, is the question its number
    answers after the full profile's training; the quick profile's :data:`QUICK_TRAIN` is too short
    for ψ to learn any wall.
    """
    dataset = pl.get_dataset(MINE, settings.data)
    run = pl.get_model(MINE, settings.model, training(settings), settings.data, dataset=dataset)
    out = fragmentations(run.model, dataset, 16, settings)
    assert out["ACRO"] > 0.05, out
    return out


EXERCISES = (exercise_1, exercise_2, exercise_3)


if __name__ == "__main__":
    from _run import run

    sys.exit(run(EXERCISES, sys.argv[1:]))
