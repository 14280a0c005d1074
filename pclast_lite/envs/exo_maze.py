"""The exogenous-noise maze: the agent's maze in one tile of a grid, distractors in others.

The paper's Exogenous-Noise Offline RL experiment (§4.6, Appendix "Exogenous Noise Offline RL
Experiments") shows the agent a 4 × 4 grid of images: the controllable environment in one corner
tile and three uncontrollable ones, taken from a random dataset, at random tiles. Ours does the
same with the mazes, so every quantity can be checked against the truth:

* the observation is still one ``(1, 100, 100)`` image, cut into ``grid × grid`` tiles of side
  ``100 / grid`` pixels; each tile shows one point mass in the unit square at that tile's
  resolution (the full profile's 4 × 4 grid gives 25-pixel tiles, one pixel = 0.04);
* the agent is always in tile 0 (the top-left corner); the distractors are point masses doing
  their own uniform random walks in the same maze, each in its own tile, drawn once per
  ``layout_seed`` (an environment and the datasets collected in it share the layout, so a
  distractor keeps its tile and a probe can ask where it is);
* the distractors move with the environment's own seeded generator, never with the action.

:func:`exo_index` gives the lit pixels of a batch of observations (an observation is a set of
``1 + distractors`` pixels); :func:`render_exo` the images. :class:`ExoMazeEnv` is the Gymnasium
environment, registered as ``pclast_lite/<Maze>Exo-v0`` and ``pclast_lite/<Maze>ExoDense-v0``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pclast_lite.envs.maze import MAX_ACTION, Maze
from pclast_lite.envs.observation import GRID_SIZE
from pclast_lite.envs.point_maze import DEFAULT_MAX_EPISODE_STEPS, PointMazeEnv

EXO_GRID = 4
"""Tiles per side of the paper's exogenous observation."""

EXO_DISTRACTORS = 3
"""Uncontrollable point masses in the paper's observation."""

AGENT_TILE = 0
"""The agent's tile: the top-left corner (the paper puts the controllable environment in a
corner)."""


def check_layout(grid: Any, distractors: Any) -> tuple[int, int]:
    """``(grid, distractors)`` after checking them; a clear ``ValueError`` otherwise."""
    divisors = [g for g in range(1, GRID_SIZE + 1) if GRID_SIZE % g == 0]
    if isinstance(grid, bool) or not isinstance(grid, int) or grid not in divisors:
        raise ValueError(
            f"grid must be an int that divides {GRID_SIZE} (tiles per side), one of {divisors}; "
            f"got {grid!r}"
        )
    if isinstance(distractors, bool) or not isinstance(distractors, int) or distractors < 0:
        raise ValueError(f"distractors must be a non-negative int; got {distractors!r}")
    if distractors > grid * grid - 1:
        raise ValueError(
            f"a {grid} x {grid} grid has {grid * grid - 1} tiles besides the agent's; it cannot "
            f"hold {distractors} distractors (use a larger grid or fewer distractors)"
        )
    return grid, distractors


def tile_layout(grid: int, distractors: int, layout_seed: int) -> np.ndarray:
    """The distractors' tiles ``(distractors,)``: distinct, never the agent's, drawn by seed."""
    grid, distractors = check_layout(grid, distractors)
    if isinstance(layout_seed, bool) or not isinstance(layout_seed, int) or layout_seed < 0:
        raise ValueError(f"layout_seed must be a non-negative int; got {layout_seed!r}")
    rng = np.random.default_rng([layout_seed, grid, distractors])
    others = np.arange(grid * grid)[np.arange(grid * grid) != AGENT_TILE]
    return np.sort(rng.choice(others, size=distractors, replace=False)).astype(np.int64)


def tile_pixel(positions: np.ndarray, tiles: np.ndarray, grid: int) -> np.ndarray:
    """Flat pixel index in the 100 × 100 image of positions ``(...,  2)`` drawn in ``tiles``."""
    side = GRID_SIZE // grid
    pts = np.asarray(positions, dtype=np.float64)
    cells = np.clip(np.floor(pts * side).astype(np.int64), 0, side - 1)
    tile_row, tile_col = np.divmod(np.asarray(tiles, dtype=np.int64), grid)
    row = tile_row * side + side - 1 - cells[..., 1]
    col = tile_col * side + cells[..., 0]
    return row * GRID_SIZE + col


def exo_index(agent: np.ndarray, exo: np.ndarray, tiles: np.ndarray, grid: int) -> np.ndarray:
    """Lit pixels ``(n, 1 + D)`` of observations: the agent ``(n, 2)`` in tile 0, then the
    distractors ``(n, D, 2)`` in ``tiles`` ``(D,)``."""
    agent = np.asarray(agent, dtype=np.float64).reshape(-1, 2)
    exo = np.asarray(exo, dtype=np.float64).reshape(len(agent), -1, 2)
    tiles = np.asarray(tiles, dtype=np.int64).reshape(-1)
    if exo.shape[1] != len(tiles):
        raise ValueError(f"{exo.shape[1]} distractor positions per image but {len(tiles)} tiles")
    first = tile_pixel(agent, np.full(len(agent), AGENT_TILE), grid)[:, None]
    return np.concatenate([first, tile_pixel(exo, tiles[None, :], grid)], axis=1)


def render_index(index: np.ndarray, dtype: type = np.uint8) -> np.ndarray:
    """Images ``(n, 1, 100, 100)`` with the pixels ``index`` ``(n, m)`` set to 1."""
    index = np.asarray(index, dtype=np.int64)
    images = np.zeros((len(index), GRID_SIZE * GRID_SIZE), dtype=dtype)
    np.put_along_axis(images, index, 1, axis=1)
    return images.reshape(len(index), 1, GRID_SIZE, GRID_SIZE)


def render_exo(agent: np.ndarray, exo: np.ndarray, tiles: np.ndarray, grid: int) -> np.ndarray:
    """Observation images ``(n, 1, 100, 100)`` (uint8 0/1); see :func:`exo_index`."""
    return render_index(exo_index(agent, exo, tiles, grid))


class ExoMazeEnv(PointMazeEnv):
    """:class:`PointMazeEnv` whose image has ``distractors`` exogenous walkers in other tiles.

    Rewards, termination, ``achieved_goal`` / ``desired_goal`` and ``compute_reward`` are the
    point maze's (positions of the agent). The goal image shows the agent at the goal and the
    distractors where they were at ``reset``. ``distractor_positions`` exposes their state.
    """

    def __init__(
        self,
        maze: Maze | str = "hallway",
        reward_type: str = "sparse",
        max_episode_steps: int = DEFAULT_MAX_EPISODE_STEPS,
        render_mode: str | None = None,
        grid: int = EXO_GRID,
        distractors: int = EXO_DISTRACTORS,
        layout_seed: int = 0,
    ) -> None:
        """The maze environment with a ``grid × grid`` observation and ``distractors`` walkers."""
        super().__init__(maze, reward_type, max_episode_steps, render_mode)
        self.grid, self.distractors = check_layout(grid, distractors)
        self.tiles = tile_layout(grid, distractors, layout_seed)
        """Tile of each distractor (fixed for the environment)."""
        self._exo = np.full((distractors, 2), 0.5)
        self._exo_at_reset = self._exo.copy()

    @property
    def distractor_positions(self) -> np.ndarray:
        """Positions ``(distractors, 2)`` of the exogenous walkers (a copy)."""
        return self._exo.copy()

    @property
    def goal_image(self) -> np.ndarray:
        """The goal observation: the agent at the goal, distractors as at ``reset``."""
        return render_exo(self._goal, self._exo_at_reset[None], self.tiles, self.grid)[0]

    def _image(self) -> np.ndarray:
        return render_exo(self._position, self._exo[None], self.tiles, self.grid)[0]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode (see :meth:`PointMazeEnv.reset`); the distractors start anywhere."""
        _, info = super().reset(seed=seed, options=options)
        self._exo = self.maze.sample_free(self.np_random, self.distractors)
        self._exo_at_reset = self._exo.copy()
        info["goal_image"] = self.goal_image
        return self._observe(), info

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Move the agent by ``action`` and every distractor by its own random action."""
        self._check_action(action)  # a refused action moves no distractor
        moves = self.np_random.uniform(-MAX_ACTION, MAX_ACTION, size=(self.distractors, 2))
        for i, (dx, dy) in enumerate(moves.tolist()):
            self._exo[i] = self.maze._step(*self._exo[i], dx, dy)
        return super().step(action)
