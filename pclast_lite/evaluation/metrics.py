"""Measuring representations against the maze's true geometry (beyond the paper).

The paper shows clusterings and asks the reader to look; these functions put numbers on what
the figures show:

* :func:`kmeans` clusters latents (k-means, as the paper's figures);
* :func:`fragmentation`: the fraction of points outside their cluster's largest wall-respecting
  connected piece. A cluster that straddles a wall, or that holds two far-apart patches,
  scores high; one that wraps around the end of a wall scores 0;
* :func:`distance_fidelity`: Spearman correlation between latent and geodesic distances;
* :func:`fit_probe` and :func:`probe_rmse`: how well the true position can be read from φ,
  in pixels.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache

import numpy as np
import torch
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components
from scipy.stats import spearmanr
from sklearn.cluster import KMeans

from pclast_lite.core.config.representation import ProbeConfig
from pclast_lite.core.device import DEVICE, gradient_step, with_threads
from pclast_lite.envs.geometry import (
    GeodesicOracle,
    offset_pairs,
    segments_intersect,
    symmetric_graph,
)
from pclast_lite.envs.maze import Maze
from pclast_lite.envs.observation import GRID_SIZE, pixel_center, position_to_index
from pclast_lite.representation.networks import Probe

PIXEL = 1.0 / GRID_SIZE
"""One observation pixel in position units."""


def kmeans(
    features: np.ndarray, k: int, seed: int, fit_size: int = 50_000
) -> tuple[np.ndarray, np.ndarray]:
    """Cluster ``features`` ``(n, d)`` into ``k`` groups; returns labels ``(n,)`` and centres.

    k-means is fitted on at most ``fit_size`` rows drawn at random, to bound its cost on 500K
    points, and then assigns every row to its nearest centre.
    """
    if isinstance(k, bool) or not isinstance(k, int) or k < 1:
        raise ValueError(f"k must be a positive int; got {k!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be a non-negative int; got {seed!r}")
    try:
        features = np.asarray(features, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(
            f"features must be an (n, d) array of numbers; got {features!r}"
        ) from error
    if features.ndim != 2 or len(features) < k:
        raise ValueError(f"features must be (n, d) with n >= k={k}; got {features.shape}")
    if not np.isfinite(features).all():
        raise ValueError("features must be finite (no NaN or inf)")
    rng = np.random.default_rng(seed)
    fit = features[rng.choice(len(features), min(fit_size, len(features)), replace=False)]
    distinct = len(np.unique(fit, axis=0))
    if distinct < k:
        raise ValueError(
            f"k={k} clusters need at least {k} distinct rows; the {len(fit)} rows fitted hold "
            f"{distinct}"
        )
    model = KMeans(n_clusters=k, n_init=4, random_state=seed).fit(fit)
    return model.predict(features), model.cluster_centers_


@lru_cache(maxsize=16)
def cell_adjacency(maze: Maze) -> csr_matrix:
    """8-neighbour pairs of observation cells whose centres are not separated by a wall."""
    n = GRID_SIZE * GRID_SIZE
    centres = pixel_center(*np.divmod(np.arange(n), GRID_SIZE))
    every_cell = np.ones(n, dtype=bool)
    src_all, dst_all = [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        src, dst = offset_pairs(dr, dc, every_cell)
        keep = ~segments_intersect(centres[src], centres[dst], maze.interior_segments)
        src_all.append(src[keep])
        dst_all.append(dst[keep])
    src, dst = np.concatenate(src_all), np.concatenate(dst_all)
    return symmetric_graph(src, dst, np.ones(len(src)))


def fragmentation(maze: Maze, positions: np.ndarray, labels: np.ndarray) -> dict[str, object]:
    """Fraction of points outside their cluster's largest wall-respecting connected component.

    For each cluster, its members' grid cells are joined when they are 8-neighbours not
    separated by a wall; the component holding most of the cluster's points is its body and the
    rest are fragments. Returns ``{"overall": float, "per_cluster": [float, ...]}``.
    """
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    labels = np.asarray(labels).reshape(-1)
    if len(labels) != len(positions):
        raise ValueError(
            f"labels ({len(labels)}) and positions ({len(positions)}) differ in length"
        )
    adjacency = cell_adjacency(maze)
    cells = position_to_index(positions)
    outside_total = 0
    per_cluster = []
    for label in np.unique(labels):
        member_cells, counts = np.unique(cells[labels == label], return_counts=True)
        sub = adjacency[member_cells][:, member_cells]
        _, component = connected_components(sub, directed=False)
        weight = np.bincount(component, weights=counts)
        outside = counts.sum() - weight.max()
        outside_total += outside
        per_cluster.append(float(outside / counts.sum()))
    return {"overall": float(outside_total / len(positions)), "per_cluster": per_cluster}


def sample_pairs(
    maze: Maze, rng: np.random.Generator, n: int, across_wall: bool = False, radius: float = 0.15
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` pairs of free positions: uniform pairs, or (``across_wall``) pairs closer than
    ``radius`` in straight line whose straight segment crosses a wall."""
    if not across_wall:
        return maze.sample_free(rng, n), maze.sample_free(rng, n)
    if len(maze.interior_segments) == 0:
        raise ValueError(f"maze {maze.name!r} has no interior walls, so no pair crosses one")
    return _nearby_pairs(
        maze,
        rng,
        n,
        radius,
        lambda a, b: maze.is_free(b) & segments_intersect(a, b, maze.interior_segments),
    )


def local_pairs(
    maze: Maze, oracle: GeodesicOracle, rng: np.random.Generator, n: int, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` pairs of free positions at most ``radius`` apart along the geodesic (drawn within
    ``radius`` in straight line, kept where the geodesic agrees)."""

    def near(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        keep = maze.is_free(b)
        keep[keep] = oracle.distance(a[keep], b[keep], limit=radius) <= radius
        return keep

    return _nearby_pairs(maze, rng, n, radius, near)


def _nearby_pairs(
    maze: Maze,
    rng: np.random.Generator,
    n: int,
    radius: float,
    keep: Callable[[np.ndarray, np.ndarray], np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    # b uniform in the disc of ``radius`` around a free a; ``keep(a, b)`` masks the pairs kept.
    found_a, found_b = np.empty((0, 2)), np.empty((0, 2))
    while len(found_a) < n:
        a = maze.sample_free(rng, 4 * n)
        angle = rng.uniform(0, 2 * np.pi, len(a))
        length = radius * np.sqrt(rng.uniform(0, 1, len(a)))
        b = a + length[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=1)
        ok = keep(a, b)
        found_a = np.concatenate([found_a, a[ok]])
        found_b = np.concatenate([found_b, b[ok]])
    return found_a[:n], found_b[:n]


def distance_fidelity(
    oracle: GeodesicOracle,
    a: np.ndarray,
    b: np.ndarray,
    features_a: np.ndarray,
    features_b: np.ndarray,
) -> float:
    """Spearman correlation between ``‖f(a) − f(b)‖`` and the geodesic distance of ``(a, b)``."""
    latent = np.linalg.norm(np.asarray(features_a) - np.asarray(features_b), axis=1)
    geodesic = oracle.distance(a, b)
    return float(spearmanr(latent, geodesic).statistic)


def probe_rmse(predicted: np.ndarray, true: np.ndarray) -> float:
    """Root-mean-square Euclidean error of predicted positions, in pixels (1 pixel = 0.01)."""
    error = np.linalg.norm(np.asarray(predicted) - np.asarray(true), axis=1)
    return float(np.sqrt(np.mean(error**2)) / PIXEL)


@with_threads
def fit_probe(latents: np.ndarray, positions: np.ndarray, config: ProbeConfig) -> Probe:
    """Fit a fresh :class:`~pclast_lite.representation.networks.Probe` from frozen latents to
    positions.

    The probe trained jointly with φ (paper Appendix figure) chases a moving target and lags
    behind what φ encodes; a probe fitted to convergence afterwards measures φ itself.
    """
    latents = torch.as_tensor(np.asarray(latents), dtype=torch.float32, device=DEVICE)
    targets = torch.as_tensor(np.asarray(positions), dtype=torch.float32, device=DEVICE)
    if latents.ndim != 2 or targets.shape != (len(latents), 2):
        raise ValueError(
            f"latents must be (n, d) and positions (n, 2); got {tuple(latents.shape)} "
            f"and {tuple(targets.shape)}"
        )
    generator = torch.Generator(device=DEVICE).manual_seed(config.seed)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(config.seed)
        probe = Probe(latents.shape[1]).to(DEVICE)
    optimizer = torch.optim.Adam(probe.parameters(), lr=config.lr)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, config.steps)
    for _ in range(config.steps):
        batch = torch.randint(
            0, len(latents), (config.batch_size,), generator=generator, device=DEVICE
        )
        loss = (probe(latents[batch]) - targets[batch]).pow(2).sum(dim=1).mean()
        gradient_step(optimizer, loss, schedule)
    return probe.eval()
