"""Offline datasets of the exogenous-noise maze, in the paper's three qualities plus random.

The paper's V-D4RL datasets come in qualities (§4.6): *expert*, *medium* and *medium-expert*,
with a *random* one as the source of the exogenous images. Ours are walks in
:class:`~pclast_lite.envs.exo_maze.ExoMazeEnv`'s maze, episode after episode without teleporting
(the walk stays one walk, so the inverse model's pairs ``(x_t, x_{t+k})`` are always real):

* ``expert``: to a uniformly drawn goal along the geodesic shortest path, then the next goal
  (:class:`GeodesicExpert`, built on :class:`~pclast_lite.envs.geometry.GeodesicOracle`);
* ``medium``: the expert's action, replaced by a uniformly random one with probability
  ``random_share`` (0.5);
* ``medium-expert``: each episode is an expert or a medium one, with equal odds;
* ``random``: uniformly random actions, as the rest of the project's walks.

An episode ends at the goal (closer than 0.03) or after ``episode_steps`` steps. The
distractors walk uniformly at random, independently of the agent, each in its fixed tile.
Files have the layout, validation and checksums of :mod:`pclast_lite.data.maze`, plus the arrays
``exo_states`` and ``tiles``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.sparse.csgraph import dijkstra

from pclast_lite.core.cache import cache_dir
from pclast_lite.core.config.base import expect_type
from pclast_lite.core.config.representation import DataConfig
from pclast_lite.core.config.studies import ExoConfig
from pclast_lite.core.io import arrays_sha256, json_sha256
from pclast_lite.data.archive import SCHEMA_VERSION, read_archive, write_archive
from pclast_lite.data.maze import TransitionDataset
from pclast_lite.envs.exo_maze import check_layout, exo_index, render_index, tile_layout
from pclast_lite.envs.geometry import GeodesicOracle, segment_clearance
from pclast_lite.envs.maze import MAX_ACTION, Maze, get_maze
from pclast_lite.envs.observation import position_to_index
from pclast_lite.envs.point_maze import SUCCESS_DISTANCE

QUALITIES = ("random", "medium", "medium-expert", "expert")
"""Dataset qualities; the last three are the paper's offline-RL datasets."""

_PATH_LOOKAHEAD = 48
"""Nodes of the shortest path the expert considers as the end of its next move."""


class GeodesicExpert:
    """Moves along the geodesic shortest path to a goal, as far as one step reaches.

    For the goal's shortest-path tree (Dijkstra on the oracle's grid graph), the action goes to
    the farthest node ahead on the path that lies within ``[-0.2, 0.2]²`` and in clear straight
    line, or to the goal itself when that is in reach. Moves end on node centres, so the walk
    follows the oracle's geodesic up to its 1.3 % grid error.
    """

    def __init__(self, maze: Maze | str) -> None:
        self.oracle = GeodesicOracle(maze)
        self.maze = self.oracle.maze
        self._goal = np.zeros(2)
        self._goal_node = -1
        self._predecessors = np.zeros(0, dtype=np.int64)

    def set_goal(self, goal: np.ndarray) -> None:
        """Aim at the free position ``goal`` ``(2,)``."""
        node, _ = self.oracle.anchor(np.asarray(goal, dtype=np.float64).reshape(1, 2))
        self._goal = np.asarray(goal, dtype=np.float64).reshape(2)
        self._goal_node = int(node[0])
        _, predecessors = dijkstra(
            self.oracle.graph, indices=self._goal_node, return_predecessors=True
        )
        self._predecessors = predecessors

    def _node(self, position: np.ndarray) -> int:
        cell = int(position_to_index(position)[0])
        if self.oracle.is_node[cell]:
            return cell
        return int(self.oracle.anchor(position.reshape(1, 2))[0][0])

    def act(self, position: np.ndarray) -> np.ndarray:
        """The action ``(2,)`` from ``position`` towards the goal."""
        if self._goal_node < 0:
            raise RuntimeError("call set_goal(goal) before act()")
        position = np.asarray(position, dtype=np.float64).reshape(2)
        path = [self._node(position)]
        while path[-1] != self._goal_node and len(path) < _PATH_LOOKAHEAD:
            following = int(self._predecessors[path[-1]])
            if following < 0:
                raise ValueError("the goal cannot be reached from this position")
            path.append(following)
        targets = self.oracle.centres[path]
        if path[-1] == self._goal_node:
            targets = np.concatenate([targets, self._goal[None]])
        reach = np.max(np.abs(targets - position), axis=1) <= MAX_ACTION
        reach &= np.cumprod(reach).astype(bool)
        start = np.repeat(position[None], len(targets), axis=0)
        clear = reach.copy()
        walls = self.maze.interior_segments
        if len(walls):
            clear[reach] = segment_clearance(start[reach], targets[reach], walls) > self.maze.radius
        ahead = np.flatnonzero(clear)
        target = targets[ahead[-1]] if len(ahead) else targets[0]
        return np.clip(target - position, -MAX_ACTION, MAX_ACTION)


@dataclass(frozen=True, eq=False)
class ExoDataset(TransitionDataset):
    """A walk of the agent (``states``, ``actions``) with its distractors' walks.

    ``states`` are the agent's positions, so everything that reads the truth (probes, clusters,
    rewards) works as for :class:`TransitionDataset`; observations are the tiled images.
    """

    exo_states: np.ndarray
    """Distractor positions ``(n + 1, D, 2)``, walking independently of the agent."""

    tiles: np.ndarray
    """Tile of each distractor ``(D,)``."""

    grid: int
    """Tiles per side of the observation."""

    quality: str
    """One of :data:`QUALITIES`: the policy that chose ``actions``."""

    @property
    def distractors(self) -> int:
        """Number of distractors D."""
        return len(self.tiles)

    def observation_index(self, index: np.ndarray) -> np.ndarray:
        """Lit pixels ``(len(index), 1 + D)`` of the observations at ``index``."""
        index = np.asarray(index)
        return exo_index(self.states[index], self.exo_states[index], self.tiles, self.grid)

    def observations(self, index: np.ndarray) -> np.ndarray:
        """Observation images ``(len(index), 1, 100, 100)`` at ``index``."""
        return render_index(self.observation_index(index))

    def without_noise(self) -> ExoDataset:
        """The same walk seen without distractors (the agent's tile alone): the noise-free
        control with the same tile resolution."""
        n = len(self.states)
        return replace(self, exo_states=np.zeros((n, 0, 2)), tiles=np.zeros(0, dtype=np.int64))

    @property
    def sha256(self) -> str:
        """Checksum of the arrays, as stored in the file."""
        return arrays_sha256(
            [self.states, self.actions, self.exo_states, self.tiles, np.array([self.grid])]
        )


def _goal_far_from(maze: Maze, rng: np.random.Generator, position: np.ndarray) -> np.ndarray:
    goal = maze.sample_free(rng, 1)[0]
    while np.linalg.norm(goal - position) < SUCCESS_DISTANCE:
        goal = maze.sample_free(rng, 1)[0]
    return goal


def _agent_walk(
    maze: Maze, quality: str, config: ExoConfig, n: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """States ``(n + 1, 2)`` and actions ``(n, 2)`` of the agent under ``quality``'s policy."""
    start = maze.sample_free(rng, 1)[0]
    if quality == "random":
        actions = rng.uniform(-MAX_ACTION, MAX_ACTION, size=(n, 2))
        return maze.walk(start, actions), actions
    expert = GeodesicExpert(maze)
    states, actions = np.empty((n + 1, 2)), np.empty((n, 2))
    states[0] = position = start
    t = 0
    while t < n:
        goal = _goal_far_from(maze, rng, position)
        expert.set_goal(goal)
        medium = quality == "medium" or (quality == "medium-expert" and rng.uniform() < 0.5)
        for _ in range(config.episode_steps):
            if medium and rng.uniform() < config.random_share:
                action = rng.uniform(-MAX_ACTION, MAX_ACTION, size=2)
            else:
                action = expert.act(position)
            position = np.array(maze._step(*position, *action))
            actions[t], states[t + 1] = action, position
            t += 1
            if t == n or np.linalg.norm(position - goal) < SUCCESS_DISTANCE:
                break
    return states, actions


def collect_exo(
    maze: Maze | str, quality: str, num_transitions: int, config: ExoConfig, seed: int
) -> ExoDataset:
    """Collect ``num_transitions`` steps of ``quality`` in ``maze`` with ``config``'s layout."""
    maze = get_maze(maze)
    expect_type("config", config, ExoConfig)
    if quality not in QUALITIES:
        raise ValueError(f"quality must be one of {QUALITIES}; got {quality!r}")
    DataConfig(num_transitions=num_transitions, seed=seed)  # a clear error for a bad size or seed
    rng = np.random.default_rng([seed, QUALITIES.index(quality)])
    states, actions = _agent_walk(maze, quality, config, num_transitions, rng)
    exo = np.empty((num_transitions + 1, config.distractors, 2))
    for d in range(config.distractors):
        moves = rng.uniform(-MAX_ACTION, MAX_ACTION, size=(num_transitions, 2))
        exo[:, d] = maze.walk(maze.sample_free(rng, 1)[0], moves)
    return ExoDataset(
        maze=maze,
        states=states,
        actions=actions,
        seed=seed,
        exo_states=exo,
        tiles=tile_layout(config.grid, config.distractors, config.layout_seed),
        grid=config.grid,
        quality=quality,
    )


def save_exo(dataset: ExoDataset, path: str | Path) -> Path:
    """Write ``dataset`` to ``path`` (``.npz``) atomically, with its checksummed meta record."""
    meta = {
        "schema_version": SCHEMA_VERSION,
        "kind": "exo",
        "maze": dataset.maze.to_dict(),
        "dynamics": dataset.maze.dynamics_fingerprint,
        "seed": dataset.seed,
        "num_transitions": len(dataset),
        "grid": dataset.grid,
        "quality": dataset.quality,
        "sha256": dataset.sha256,
    }
    arrays = {
        "states": dataset.states,
        "actions": dataset.actions,
        "exo_states": dataset.exo_states,
        "tiles": dataset.tiles,
    }
    return write_archive(path, arrays, meta)


def load_exo(path: str | Path) -> ExoDataset:
    """Read and validate an exogenous-noise dataset file."""
    names = ("states", "actions", "exo_states", "tiles")
    arrays, meta = read_archive(path, names)
    n, grid = meta.get("num_transitions"), meta.get("grid")
    if meta.get("kind") != "exo" or meta.get("quality") not in QUALITIES:
        raise ValueError(f"{path} is not an exogenous-noise dataset (kind or quality missing)")
    if not isinstance(n, int) or not isinstance(grid, int):
        raise ValueError(f"{path}: num_transitions and grid must be ints; got {n!r}, {grid!r}")
    states, actions, exo, tiles = (arrays[name] for name in names)
    check_layout(grid, len(tiles))
    expected = {
        "states": (n + 1, 2),
        "actions": (n, 2),
        "exo_states": (n + 1, len(tiles), 2),
        "tiles": (len(tiles),),
    }
    for name, shape in expected.items():
        if arrays[name].shape != shape:
            raise ValueError(f"{path}: {name} must have shape {shape}; got {arrays[name].shape}")
    maze = Maze.from_dict(meta["maze"])
    if meta.get("dynamics") != maze.dynamics_fingerprint:
        raise ValueError(f"{path} was collected with other maze dynamics; delete it to re-collect")
    dataset = ExoDataset(
        maze=maze,
        states=states,
        actions=actions,
        seed=int(meta["seed"]),
        exo_states=exo,
        tiles=tiles.astype(np.int64),
        grid=grid,
        quality=meta["quality"],
    )
    if dataset.sha256 != meta.get("sha256"):
        raise ValueError(f"{path}: checksum mismatch; the file is corrupt or was edited")
    return dataset


def get_exo_dataset(
    maze: Maze | str, quality: str, num_transitions: int, config: ExoConfig, seed: int = 0
) -> ExoDataset:
    """Load the cached dataset or collect and cache it; the cache key holds every setting."""
    maze = get_maze(maze)
    expect_type("config", config, ExoConfig)
    if quality not in QUALITIES:
        raise ValueError(f"quality must be one of {QUALITIES}; got {quality!r}")
    DataConfig(num_transitions=num_transitions, seed=seed)  # the same checks as any walk's
    check_layout(config.grid, config.distractors)
    key = json_sha256(
        {
            "maze": maze.fingerprint,
            "dynamics": maze.dynamics_fingerprint,
            "quality": quality,
            "n": num_transitions,
            "seed": seed,
            "layout": [config.grid, config.distractors, config.layout_seed],
            "policy": [config.episode_steps, config.random_share],
        }
    )[:16]
    path = cache_dir() / "exo" / f"{maze.name}-{quality}-n{num_transitions}-s{seed}-{key}.npz"
    if path.exists():
        dataset = load_exo(path)
        found = (dataset.maze, dataset.quality, len(dataset), dataset.seed, dataset.grid)
        if found != (maze, quality, num_transitions, seed, config.grid):
            raise ValueError(
                f"{path} holds a {dataset.quality!r} walk of {len(dataset)} steps with seed "
                f"{dataset.seed} in {dataset.maze.name!r} (grid {dataset.grid}), not the "
                f"requested {quality!r} walk of {num_transitions} with seed {seed} in "
                f"{maze.name!r} (grid {config.grid}); delete it to collect the requested one"
            )
        return dataset
    dataset = collect_exo(maze, quality, num_transitions, config, seed)
    save_exo(dataset, path)
    return dataset
