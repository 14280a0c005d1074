"""Observations: a 1-channel 100x100 image with the agent's pixel set and all else 0 (paper §4.1).

The pixel of a position ``(x, y)`` is

    col = min(floor(100 x), 99),   row = 99 - min(floor(100 y), 99),

so row 0 is the top of the image and ``plt.imshow(image[0])`` shows the maze the right way up.
The flat index ``row * 100 + col`` is what a one-hot-aware encoder looks up. Images are rendered
on demand, in batches; datasets store positions only.
"""

from __future__ import annotations

import numpy as np

GRID_SIZE = 100
"""Side of the observation image in pixels; one pixel is 0.01 of the unit square."""


def position_to_pixel(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Map positions ``(n, 2)`` in ``[0, 1]^2`` to ``(rows, cols)`` pixel indices."""
    try:
        pts = np.asarray(positions, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(f"positions must be (n, 2) real numbers; got {positions!r}") from error
    if pts.ndim == 0 or pts.shape[-1] != 2:
        raise ValueError(f"positions must be (n, 2) real numbers; got shape {pts.shape}")
    pts = pts.reshape(-1, 2)
    if not np.all(np.isfinite(pts)):
        raise ValueError("positions must be finite")
    cells = np.clip(np.floor(pts * GRID_SIZE).astype(np.int64), 0, GRID_SIZE - 1)
    return GRID_SIZE - 1 - cells[:, 1], cells[:, 0]


def position_to_index(positions: np.ndarray) -> np.ndarray:
    """Flat pixel index ``row * 100 + col`` of each position ``(n, 2)``."""
    rows, cols = position_to_pixel(positions)
    return rows * GRID_SIZE + cols


def pixel_center(rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """The position ``(n, 2)`` at the centre of each pixel; inverts :func:`position_to_pixel`."""
    rows = np.asarray(rows).reshape(-1)
    cols = np.asarray(cols).reshape(-1)
    return np.stack([(cols + 0.5) / GRID_SIZE, (GRID_SIZE - 1 - rows + 0.5) / GRID_SIZE], axis=1)


def render_observations(positions: np.ndarray, dtype: type = np.uint8) -> np.ndarray:
    """Render one-hot observation images, shape ``(n, 1, 100, 100)``, for positions ``(n, 2)``."""
    index = position_to_index(positions)
    images = np.zeros((len(index), GRID_SIZE * GRID_SIZE), dtype=dtype)
    images[np.arange(len(index)), index] = 1
    return images.reshape(len(index), 1, GRID_SIZE, GRID_SIZE)
