"""Worked solutions to the "Try this" exercises of notebook 02, PCLaSt's contrastive map.

Run every exercise with ``python notebooks/solutions/02_pclast_contrastive_map.py``, or one of
them with ``python notebooks/solutions/02_pclast_contrastive_map.py 2``. The sizes are those of
the profile that ``PCLAST_PROFILE`` names: ``full`` (the default, the notebook's own sizes) or
``quick`` (the tests'), where every map ψ is fitted for :data:`QUICK_STEPS_PSI` steps in batches of
:data:`QUICK_BATCH`.

ψ never changes φ (its loss sees ``φ(x).detach()``, notebook 02), so a changed ψ setting is
answered here by refitting ψ alone on the frozen φ of the Spiral's planning model
(:mod:`pclast_lite.representation.map_fit`, notebook 09's tool) instead of retraining the
whole model with ``ModelConfig(d_m=10)`` or ``ModelConfig(map_dim=2)``: the same question, on a
converged φ, for a fraction of the cost.
"""

from __future__ import annotations

import dataclasses
import functools
import sys

import numpy as np
import torch
from scipy.stats import spearmanr
from sklearn.linear_model import LogisticRegression

import pclast_lite as pl
from pclast_lite.core.config.representation import MapFitConfig
from pclast_lite.evaluation import metrics
from pclast_lite.representation import map_fit
from pclast_lite.representation.refine import pixel_latents

SEED = 0
MAZE = "spiral"

QUICK_BATCH = 128
"""Anchors per step of every ψ fit outside the full profile (the notebook's 512 takes a
minute there)."""

QUICK_STEPS_PSI = 100
"""Steps of every ψ fit outside the full profile (half the quick profile's ``map_fit.steps``)."""

QUICK_PAIRS = (200, 100)
"""Random and across-wall pairs of the Spearman ρ outside the full profile."""


def fit_config(settings: pl.Settings, **changes: object) -> MapFitConfig:
    """``settings.map_fit`` with ``changes`` and seed :data:`SEED`; outside the full profile for
    :data:`QUICK_STEPS_PSI` steps of :data:`QUICK_BATCH`."""
    if settings.profile != pl.DEFAULT_PROFILE:
        changes = {"batch_size": QUICK_BATCH, "steps": QUICK_STEPS_PSI, **changes}
    return dataclasses.replace(settings.map_fit, seed=SEED, **changes)


@functools.cache
def geodesic_pairs(settings: pl.Settings) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Notebook 02's pairs of free positions with their geodesic distance: random pairs, and pairs
    close in straight line with a wall between them (2000 and 1000 in the full profile,
    :data:`QUICK_PAIRS` in any other: each geodesic distance is a grid search). Drawn once per
    settings, for both exercises that read them."""
    counts = (2000, 1000) if settings.profile == pl.DEFAULT_PROFILE else QUICK_PAIRS
    maze, oracle = pl.get_maze(MAZE), pl.GeodesicOracle(MAZE)
    rng = np.random.default_rng(SEED)
    drawn = {
        "random": metrics.sample_pairs(maze, rng, counts[0]),
        "across_wall": metrics.sample_pairs(maze, rng, counts[1], across_wall=True),
    }
    return {kind: (a, b, oracle.distance(a, b)) for kind, (a, b) in drawn.items()}


def spearman(
    model: pl.PclastModel, pairs: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]
) -> dict[str, float]:
    """Spearman ρ between ψ-distance and geodesic distance for each kind of pairs."""
    out = {}
    for kind, (a, b, geodesic) in pairs.items():
        psi_a = model.map_latents(model.encode_positions(a))
        psi_b = model.map_latents(model.encode_positions(b))
        out[kind] = float(spearmanr(np.linalg.norm(psi_a - psi_b, axis=1), geodesic).statistic)
    return out


def exercise_1(settings: pl.Settings) -> dict[str, object]:
    """A less local objective: ψ with d_m = 10 against d_m = 2, on the same frozen φ.

    Both maps are refitted alike (``map_fit.get_fitted_map``, cached); only the positive window
    differs. A pair up to 10 steps apart now counts as "close", so the loss orders states over a
    longer range and ρ over random pairs rises (asserted). Across walls the answer is returned, not
    asserted: the pairs there are a few steps apart round a wall's end or the whole spiral apart,
    and a window wider than two steps is what can order such distances, but it also blurs the order
    of near pairs (notebook 09's maps study measures both).
    """
    walk = pl.get_dataset(MAZE, settings.planning_data)
    pairs = geodesic_pairs(settings)
    out: dict[str, object] = {}
    for d_m in (2, 10):
        model, _, seconds = map_fit.get_fitted_map(
            MAZE, SEED, fit_config(settings, d_m=d_m), settings, walk
        )
        out[f"d_m {d_m}"] = {**spearman(model, pairs), "fit_seconds": seconds}
    assert out["d_m 10"]["random"] > out["d_m 2"]["random"], out
    return out


def exercise_2(settings: pl.Settings) -> dict[str, object]:
    """ψ with a 2-d output: is the maze unrolled?

    ``map_fit.fit_map`` fits a fresh ψ with ``out_dim=2`` on the frozen φ's table of the 10,000
    pixels; ``map_fit.with_map`` puts it in the model. ψ(φ(x)) of the walk is then a 2-d point set
    to plot directly (returned: the mapped walk's first states). A contrastive map pulls states a
    few steps apart together and pushes random ones apart, so in two dimensions the best it can do
    is lay the corridor out as a curve whose arc length follows the path. Whether this one does is
    the question ``rho_psi_2d`` answers: the Spearman ρ of ψ's distance with the geodesic distance,
    beside that of the straight line through the walls (``rho_straight_line``, the plane itself).
    Asserted is only that ψ's distance orders pairs by geodesic distance at all (ρ > 0): the quick
    profile's short fit need not unroll the spiral yet.
    """
    walk = pl.get_dataset(MAZE, settings.planning_data)
    model = pl.planning_model(MAZE, SEED, settings, walk)
    pixels = torch.as_tensor(pl.position_to_index(walk.states))
    with torch.no_grad():
        table = pixel_latents(model)
    config = fit_config(settings)
    psi, _ = map_fit.fit_map(table, pixels, config, model.config.map_hidden, out_dim=2)
    flat = map_fit.with_map(model, psi)
    a, b, geodesic = geodesic_pairs(settings)["random"]
    straight = np.linalg.norm(a - b, axis=1)
    mapped = flat.map_latents(flat.encode_positions(walk.states[:2000]))
    out = {
        "rho_psi_2d": spearman(flat, {"random": (a, b, geodesic)})["random"],
        "rho_straight_line": float(spearmanr(straight, geodesic).statistic),
        "mapped_walk_start": mapped[:5].tolist(),
        "mapped_extent": (mapped.max(axis=0) - mapped.min(axis=0)).tolist(),
    }
    assert out["rho_psi_2d"] > 0, out
    return out


def exercise_3(settings: pl.Settings) -> dict[str, object]:
    """Proposition 1's simulation at k = 8 beside k = 2: does the fitted b follow 1/(σ₀k)?

    The notebook's simulation, unchanged but for k: anchors at least 2 from the edges of a 10 × 10
    box, positives after a Gaussian walk of variance σ₀k/2 per coordinate, negatives uniform in the
    box, and a logistic regression of the label on the squared distance. At k = 2 its slope b is
    1/(σ₀k) within 5 % (the notebook's check). At k = 8 it falls about four-fold, as 1/(σ₀k) says,
    but stays below it (both asserted): a walk twice as wide leaves the box more often, and out
    there no negative can be drawn, so far positives look likelier than the proposition's uniform
    density makes them and the fitted sigmoid flattens. With the anchors 4 from the edges the walk
    rarely leaves and b comes within 5 % again (asserted): the proposition holds wherever its
    uniform-negatives assumption does. The settings do not change this exercise: its sizes are the
    notebook's in every profile.
    """
    rng = np.random.default_rng(SEED)
    side, sigma0, n = 10.0, 0.5, 400_000
    out: dict[str, dict[str, float]] = {}
    for k, margin in ((2, 2.0), (8, 2.0), (8, 4.0)):
        anchor = rng.uniform(margin, side - margin, size=(n, 2))
        y = rng.integers(0, 2, size=n)
        walked = anchor + rng.normal(0.0, np.sqrt(sigma0 * k / 2), size=(n, 2))
        other = np.where(y[:, None] == 1, walked, rng.uniform(0.0, side, size=(n, 2)))
        d2 = np.sum((other - anchor) ** 2, axis=1)
        fit = LogisticRegression(C=1e6, max_iter=1000).fit(d2[:, None], y)
        out[f"k {k}, margin {margin:g}"] = {
            "b_fit": float(-fit.coef_[0, 0]),
            "b_theory": 1 / (sigma0 * k),
            "c_fit": float(fit.intercept_[0]),
            "c_theory": float(np.log(side**2 / (np.pi * sigma0 * k))),
        }

    def off(key: str) -> float:
        return abs(out[key]["b_fit"] / out[key]["b_theory"] - 1)

    assert off("k 2, margin 2") < 0.05 and off("k 8, margin 4") < 0.05, out
    narrow = out["k 8, margin 2"]
    assert 0.5 * narrow["b_theory"] < narrow["b_fit"] < narrow["b_theory"], out
    return out


EXERCISES = (exercise_1, exercise_2, exercise_3)


if __name__ == "__main__":
    from _run import run

    sys.exit(run(EXERCISES, sys.argv[1:]))
