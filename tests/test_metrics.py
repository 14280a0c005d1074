"""Metrics against the maze's true geometry: k-means, fragmentation, pairs, fidelity, probe."""

import itertools

import numpy as np
import pytest

import pclast_lite as pl
from pclast_lite.envs.geometry import segments_intersect
from pclast_lite.envs.observation import position_to_index, position_to_pixel
from pclast_lite.evaluation.metrics import (
    PIXEL,
    cell_adjacency,
    distance_fidelity,
    fragmentation,
    kmeans,
    probe_rmse,
    sample_pairs,
)

OPEN = pl.Maze(walls=[], name="open")


def _cell(row, col):
    return row * 100 + col


# ---------------------------------------------------------------------------------------------
# kmeans
# ---------------------------------------------------------------------------------------------


def _blobs(seed=0):
    rng = np.random.default_rng(seed)
    centres = np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [0.0, 5.0, 5.0]])
    truth = np.repeat(np.arange(3), [50, 70, 30])
    return centres[truth] + rng.normal(0, 0.1, size=(150, 3)), truth, centres


def test_kmeans_shapes_and_range():
    features, _, _ = _blobs()
    labels, centres = kmeans(features, 4, seed=0)
    assert labels.shape == (150,)
    assert set(labels.tolist()) <= set(range(4))
    assert centres.shape == (4, 3)


def test_kmeans_finds_separated_blobs():
    features, truth, true_centres = _blobs()
    labels, centres = kmeans(features, 3, seed=0)
    # a labelling equal to the truth up to renaming
    pairs = set(zip(truth.tolist(), labels.tolist(), strict=True))
    assert len(pairs) == 3 and len({p[1] for p in pairs}) == 3
    for t, label in pairs:
        np.testing.assert_allclose(centres[label], true_centres[t], atol=0.1)


def test_kmeans_deterministic_for_seed():
    features = np.random.default_rng(1).normal(size=(300, 4))
    a_labels, a_centres = kmeans(features, 5, seed=3)
    b_labels, b_centres = kmeans(features, 5, seed=3)
    np.testing.assert_array_equal(a_labels, b_labels)
    np.testing.assert_array_equal(a_centres, b_centres)


def test_kmeans_fit_subset_assigns_every_row():
    features, truth, _ = _blobs()
    labels, centres = kmeans(features, 3, seed=0, fit_size=30)
    assert labels.shape == (150,)
    assert len(set(zip(truth.tolist(), labels.tolist(), strict=True))) == 3
    assert centres.shape == (3, 3)


@pytest.mark.parametrize("shape", [(3, 2), (5,), (2, 2, 2)])
def test_kmeans_rejects_bad_input(shape):
    with pytest.raises(ValueError):
        kmeans(np.zeros(shape), 4, seed=0)


# ---------------------------------------------------------------------------------------------
# cell_adjacency
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def hallway_adjacency():
    return cell_adjacency(pl.HALLWAY)


def test_row_formula():
    # row = 99 - floor(100 y): y = 0.845 is row 15 and y = 0.495 is row 50
    rows, cols = position_to_pixel(np.array([[0.245, 0.845], [0.105, 0.495]]))
    assert rows.tolist() == [15, 50]
    assert cols.tolist() == [24, 10]


def test_cell_adjacency_wall_blocks(hallway_adjacency):
    adjacency = hallway_adjacency
    assert adjacency.shape == (10000, 10000)
    assert adjacency[_cell(50, 24), _cell(50, 25)] == 0
    assert adjacency[_cell(50, 25), _cell(50, 24)] == 0
    # diagonals across the wall are cut too
    assert adjacency[_cell(50, 24), _cell(51, 25)] == 0
    assert adjacency[_cell(50, 24), _cell(49, 25)] == 0
    # but cells on one side of the wall are joined
    assert adjacency[_cell(50, 23), _cell(50, 24)] == 1
    assert adjacency[_cell(50, 24), _cell(51, 24)] == 1


def test_cell_adjacency_open_and_door(hallway_adjacency):
    adjacency = hallway_adjacency
    assert adjacency[_cell(50, 10), _cell(50, 11)] == 1
    assert adjacency[_cell(50, 11), _cell(50, 10)] == 1
    assert adjacency[_cell(50, 10), _cell(51, 11)] == 1  # diagonal
    # row 15 is y ≈ 0.845, inside the door (0.8, 0.9) of the wall x = 0.25
    assert adjacency[_cell(15, 24), _cell(15, 25)] == 1
    # the other walls' doors: x = 0.5 at y in (0.2, 0.3), x = 0.75 at y in (0.45, 0.55)
    assert adjacency[_cell(74, 49), _cell(74, 50)] == 1
    assert adjacency[_cell(40, 49), _cell(40, 50)] == 0
    assert adjacency[_cell(49, 74), _cell(49, 75)] == 1
    assert adjacency[_cell(20, 74), _cell(20, 75)] == 0


def test_cell_adjacency_degrees():
    adjacency = cell_adjacency(OPEN)
    degree = np.asarray(adjacency.sum(axis=1)).ravel().reshape(100, 100)
    assert degree[50, 50] == 8  # an interior cell has 8 neighbours
    assert degree[0, 0] == 3  # a corner has 3
    assert degree[0, 50] == 5  # an edge cell has 5
    hallway = np.asarray(cell_adjacency(pl.HALLWAY).sum(axis=1)).ravel().reshape(100, 100)
    assert hallway[50, 24] == 5  # beside the wall: 3 of 8 neighbours are across it


# ---------------------------------------------------------------------------------------------
# fragmentation
# ---------------------------------------------------------------------------------------------


def _strip(x_lo, x_hi, n, y=0.5):
    return np.stack([np.linspace(x_lo, x_hi, n), np.full(n, y)], axis=1)


def _across_wall():
    """60 free points left of the wall x = 0.25 and 40 right of it, at y = 0.5.

    The strips run up to the wall's surface, so their cells are 8-neighbours (columns 24 and
    25) and only the wall separates them.
    """
    left, right = _strip(0.2, 0.2405, 60), _strip(0.2595, 0.3, 40)
    points = np.concatenate([left, right])
    assert np.all(pl.HALLWAY.is_free(points))
    cols = position_to_pixel(points)[1]
    assert cols[:60].max() == 24 and cols[60:].min() == 25
    return points


def test_fragmentation_one_cluster_across_wall():
    points = _across_wall()
    result = fragmentation(pl.HALLWAY, points, np.zeros(100, dtype=int))
    assert result["overall"] == pytest.approx(0.4)
    assert result["per_cluster"] == [pytest.approx(0.4)]


def test_fragmentation_same_points_without_wall():
    # control: the same points in an open maze form one piece
    result = fragmentation(OPEN, _across_wall(), np.zeros(100, dtype=int))
    assert result["overall"] == 0.0


def test_fragmentation_split_by_side():
    labels = np.repeat([3, 7], [60, 40])
    result = fragmentation(pl.HALLWAY, _across_wall(), labels)
    assert result["overall"] == 0.0
    assert result["per_cluster"] == [0.0, 0.0]


def _chain(points, step=0.005):
    """Points at most ``step`` apart along the polyline through ``points``."""
    out = []
    for a, b in itertools.pairwise(points):
        a, b = np.asarray(a, float), np.asarray(b, float)
        n = int(np.ceil(np.linalg.norm(b - a) / step))
        out.append(a + np.linspace(0, 1, n, endpoint=False)[:, None] * (b - a))
    out.append(np.asarray(points[-1], float)[None])
    return np.concatenate(out)


def test_fragmentation_cluster_through_door():
    chain = _chain([(0.2, 0.5), (0.2, 0.85), (0.3, 0.85), (0.3, 0.5)])
    assert np.max(np.linalg.norm(np.diff(chain, axis=0), axis=1)) <= 0.007
    assert np.all(pl.HALLWAY.is_free(chain))
    result = fragmentation(pl.HALLWAY, chain, np.zeros(len(chain), dtype=int))
    assert result["overall"] == 0.0
    # control: with the door closed (one wall from y = 0 to 1) the same chain is cut in two
    closed = pl.Maze(walls=[(0.25, 0.0, 0.25, 1.0)], name="closed")
    cut = fragmentation(closed, chain, np.zeros(len(chain), dtype=int))
    cols = position_to_pixel(chain)[1]
    smaller = min(np.sum(cols <= 24), np.sum(cols >= 25))
    assert cut["overall"] == pytest.approx(smaller / len(chain))
    assert cut["overall"] > 0.4


def test_fragmentation_two_far_patches():
    rng = np.random.default_rng(0)
    patch_a = rng.uniform(0.1, 0.13, size=(70, 2))
    patch_b = rng.uniform(0.85, 0.88, size=(30, 2))
    points = np.concatenate([patch_a, patch_b])
    result = fragmentation(OPEN, points, np.zeros(100, dtype=int))
    assert result["overall"] == pytest.approx(0.3)
    # per cluster fractions, and the overall fraction over all points
    labels = np.concatenate([np.zeros(70, int), np.ones(30, int)])
    labels[:10] = 1  # cluster 1 = 10 points of A and 30 of B; cluster 0 = 60 points of A
    result = fragmentation(OPEN, points, labels)
    assert result["per_cluster"] == [0.0, pytest.approx(0.25)]
    assert result["overall"] == pytest.approx(0.1)


def test_fragmentation_counts_points_not_cells():
    # 90 points in one cell and 10 spread along a far strip: the heavy cell is the body
    heavy = np.tile([[0.105, 0.105]], (90, 1))
    light = _strip(0.505, 0.595, 10)
    points = np.concatenate([heavy, light])
    assert len(np.unique(position_to_index(light))) == 10
    assert fragmentation(OPEN, points, np.zeros(100, int))["overall"] == pytest.approx(0.1)


def test_fragmentation_length_mismatch():
    with pytest.raises(ValueError, match="length"):
        fragmentation(pl.HALLWAY, np.zeros((5, 2)) + 0.1, np.zeros(4, dtype=int))


# ---------------------------------------------------------------------------------------------
# sample_pairs
# ---------------------------------------------------------------------------------------------


def test_sample_pairs_across_wall():
    maze = pl.HALLWAY
    a, b = sample_pairs(maze, np.random.default_rng(0), 200, across_wall=True, radius=0.1)
    assert a.shape == b.shape == (200, 2)
    assert np.all(maze.is_free(a)) and np.all(maze.is_free(b))
    assert np.all(np.linalg.norm(a - b, axis=1) < 0.1)
    assert np.all(segments_intersect(a, b, maze.interior_segments))


def test_sample_pairs_across_wall_default_radius():
    maze = pl.ROOMS
    a, b = sample_pairs(maze, np.random.default_rng(1), 50, across_wall=True)
    assert a.shape == b.shape == (50, 2)
    assert np.all(maze.is_free(a)) and np.all(maze.is_free(b))
    assert np.all(np.linalg.norm(a - b, axis=1) < 0.15)
    assert np.all(segments_intersect(a, b, maze.interior_segments))


def test_sample_pairs_uniform():
    maze = pl.HALLWAY
    a, b = sample_pairs(maze, np.random.default_rng(0), 500)
    assert a.shape == b.shape == (500, 2)
    assert np.all(maze.is_free(a)) and np.all(maze.is_free(b))
    # uniform pairs: many are far apart and many cross a wall
    assert np.mean(np.linalg.norm(a - b, axis=1) > 0.3) > 0.3
    assert 0.1 < np.mean(segments_intersect(a, b, maze.interior_segments)) < 0.95


def test_sample_pairs_is_seeded():
    first = sample_pairs(pl.HALLWAY, np.random.default_rng(5), 20, across_wall=True)
    second = sample_pairs(pl.HALLWAY, np.random.default_rng(5), 20, across_wall=True)
    np.testing.assert_array_equal(first[0], second[0])
    np.testing.assert_array_equal(first[1], second[1])


# ---------------------------------------------------------------------------------------------
# distance_fidelity
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def open_oracle():
    return pl.GeodesicOracle(OPEN)


@pytest.fixture(scope="module")
def open_pairs():
    return sample_pairs(OPEN, np.random.default_rng(0), 300)


def test_distance_fidelity_positions(open_oracle, open_pairs):
    a, b = open_pairs
    rho = distance_fidelity(open_oracle, a, b, a, b)
    assert rho > 0.99
    # any isometry of the positions scores the same
    rotation = np.array([[0.6, -0.8], [0.8, 0.6]])
    assert distance_fidelity(open_oracle, a, b, 3 * a @ rotation, 3 * b @ rotation) > 0.99


def test_distance_fidelity_random_features(open_oracle, open_pairs):
    a, b = open_pairs
    rng = np.random.default_rng(1)
    rho = distance_fidelity(open_oracle, a, b, rng.normal(size=(300, 8)), rng.normal(size=(300, 8)))
    assert abs(rho) < 0.2


def test_distance_fidelity_reversed(open_oracle, open_pairs):
    # features whose distance falls as the true distance grows score close to -1
    a, b = open_pairs
    d = np.linalg.norm(a - b, axis=1)
    features_b = np.zeros((300, 1))
    features_a = (2.0 - d)[:, None]
    assert distance_fidelity(open_oracle, a, b, features_a, features_b) < -0.99


# ---------------------------------------------------------------------------------------------
# probe_rmse
# ---------------------------------------------------------------------------------------------


def test_probe_rmse_known_values():
    true = pl.HALLWAY.sample_free(np.random.default_rng(0), 50)
    assert PIXEL == 0.01
    assert probe_rmse(true, true) == 0.0
    assert probe_rmse(true + np.array([0.01, 0.0]), true) == pytest.approx(1.0)
    assert probe_rmse(true - np.array([0.0, 0.01]), true) == pytest.approx(1.0)
    assert probe_rmse(true + np.array([0.03, 0.04]), true) == pytest.approx(5.0)
    # root of the mean squared error, not the mean error: errors 0 and 0.02 -> sqrt(2) pixels
    shifted = true.copy()
    shifted[::2, 0] += 0.02
    assert probe_rmse(shifted, true) == pytest.approx(np.sqrt(2.0))


# ---------------------------------------------------------------------------------------------
# fit_probe and ProbeConfig.


@pytest.mark.usefixtures("one_torch_thread")
def test_fit_probe_learns_a_linear_code_of_the_position():
    import torch

    from pclast_lite.evaluation.metrics import fit_probe

    rng = np.random.default_rng(0)
    positions = rng.uniform(0.05, 0.95, size=(4000, 2))
    mixing = rng.normal(size=(2, 16))
    latents = positions @ mixing  # the position, linearly encoded in 16 dimensions
    probe = fit_probe(latents, positions, pl.ProbeConfig(steps=1500, batch_size=256))
    fresh = rng.uniform(0.05, 0.95, size=(1000, 2))
    with torch.no_grad():
        predicted = probe(torch.as_tensor(fresh @ mixing, dtype=torch.float32)).numpy()
    assert probe_rmse(predicted, fresh) < 2.0
    # with no information in the latents the probe can only predict the mean: ~40 pixels
    noise = rng.normal(size=latents.shape)
    blind = fit_probe(noise, positions, pl.ProbeConfig(steps=300, batch_size=256))
    with torch.no_grad():
        guessed = blind(torch.as_tensor(noise[:1000], dtype=torch.float32)).numpy()
    assert probe_rmse(guessed, positions[:1000]) > 20.0


@pytest.mark.usefixtures("one_torch_thread")
def test_fit_probe_is_deterministic_and_checks_shapes():
    import torch

    from pclast_lite.evaluation.metrics import fit_probe

    rng = np.random.default_rng(1)
    latents, positions = rng.normal(size=(500, 8)), rng.uniform(size=(500, 2))
    config = pl.ProbeConfig(steps=20, batch_size=32, seed=3)
    a, b = fit_probe(latents, positions, config), fit_probe(latents, positions, config)
    for (name, pa), (_, pb) in zip(a.state_dict().items(), b.state_dict().items(), strict=True):
        assert torch.equal(pa, pb), name
    with pytest.raises(ValueError, match="positions"):
        fit_probe(latents, positions[:, :1], config)


def test_probe_config_profiles_and_validation():
    full, quick = pl.Settings.for_profile("full"), pl.Settings.for_profile("quick")
    assert full.probe.steps > quick.probe.steps
    with pytest.raises(ValueError, match="steps"):
        pl.ProbeConfig(steps=0)
    with pytest.raises(ValueError, match="lr"):
        pl.ProbeConfig(steps=10, lr=0)
