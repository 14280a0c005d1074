import numpy as np
import pytest

from pclast_lite.envs.observation import (
    GRID_SIZE,
    pixel_center,
    position_to_index,
    position_to_pixel,
    render_observations,
)


def _expected(points):
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    cols = np.clip(np.floor(100 * points[:, 0]), 0, 99).astype(int)
    rows = 99 - np.clip(np.floor(100 * points[:, 1]), 0, 99).astype(int)
    return rows, cols


@pytest.mark.parametrize(
    ("point", "row", "col"),
    [
        ((0.005, 0.995), 0, 0),
        ((0.999, 0.001), 99, 99),
        ((0.0, 0.0), 99, 0),
        ((1.0, 1.0), 0, 99),
        ((0.505, 0.255), 74, 50),
        ((0.01, 0.99), 0, 1),
        ((-0.3, 1.7), 0, 0),
    ],
)
def test_position_to_pixel_hand_cases(point, row, col):
    rows, cols = position_to_pixel(np.array([point]))
    assert (rows.tolist(), cols.tolist()) == ([row], [col])
    assert position_to_index(np.array(point)).tolist() == [row * 100 + col]


def test_position_to_pixel_matches_formula():
    points = np.random.default_rng(0).uniform(-0.1, 1.1, size=(5000, 2))
    rows, cols = position_to_pixel(points)
    exp_rows, exp_cols = _expected(points)
    np.testing.assert_array_equal(rows, exp_rows)
    np.testing.assert_array_equal(cols, exp_cols)
    np.testing.assert_array_equal(position_to_index(points), exp_rows * 100 + exp_cols)


def test_pixel_center_is_inverse():
    rows, cols = np.divmod(np.arange(GRID_SIZE * GRID_SIZE), GRID_SIZE)
    centres = pixel_center(rows, cols)
    assert centres.shape == (10000, 2)
    back_rows, back_cols = position_to_pixel(centres)
    np.testing.assert_array_equal(back_rows, rows)
    np.testing.assert_array_equal(back_cols, cols)
    np.testing.assert_allclose(pixel_center(0, 0), [[0.005, 0.995]])
    np.testing.assert_allclose(pixel_center(99, 99), [[0.995, 0.005]])


def test_render_observations_one_hot():
    points = np.random.default_rng(1).uniform(0, 1, size=(64, 2))
    images = render_observations(points)
    assert images.shape == (64, 1, 100, 100)
    assert images.dtype == np.uint8
    assert np.all(images.reshape(64, -1).sum(axis=1) == 1)
    assert set(np.unique(images).tolist()) == {0, 1}
    rows, cols = _expected(points)
    assert np.all(images[np.arange(64), 0, rows, cols] == 1)


def test_render_single_point_and_dtype():
    image = render_observations(np.array([0.005, 0.995]), dtype=np.float32)
    assert image.shape == (1, 1, 100, 100)
    assert image.dtype == np.float32
    assert image[0, 0, 0, 0] == 1.0
    assert image.sum() == 1.0
    assert render_observations(np.zeros((0, 2))).shape == (0, 1, 100, 100)


@pytest.mark.parametrize("bad", [[np.nan, 0.5], [0.5, np.inf], [[0.1, 0.1], [np.nan, np.nan]]])
def test_non_finite_positions_raise(bad):
    with pytest.raises(ValueError, match="finite"):
        render_observations(np.array(bad))
    with pytest.raises(ValueError, match="finite"):
        position_to_pixel(np.array(bad))
