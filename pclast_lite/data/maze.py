"""Offline datasets: one long uniformly random walk per maze (paper §4.1 and Appendix).

The paper trains from 500K transitions of a uniformly random policy. We store them as **one long
walk**: ``states[0]`` is drawn uniformly from free space and ``states[t + 1]`` is the maze's step
from ``states[t]`` under ``actions[t] ~ U([-0.2, 0.2]^2)``. One walk, not episodes, because the
multi-step inverse model (paper eq. 1) and the contrastive map (eq. 3-6) draw pairs
``(x_t, x_{t+k})`` up to ``k = K_max`` apart, and a single walk has no episode boundaries to
avoid. Datasets hold positions only; observation images are rendered on demand, in batches.

Files are compressed ``.npz`` with arrays ``states`` and ``actions`` and a JSON ``meta`` record
(schema version, maze, its dynamics fingerprint, seed, size, SHA-256 of the arrays, and a SHA-256
of the record itself, so that an edited seed or size is caught too). They are written atomically
and validated on load; :func:`get_dataset` caches them by (maze layout, maze dynamics, size, seed)
and checks that the file it finds is the walk it was asked for, so a walk collected by older
stepping code, or a file copied over another, is never reused.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pclast_lite.core.cache import cache_dir
from pclast_lite.core.config.base import expect_type
from pclast_lite.core.config.representation import DataConfig
from pclast_lite.core.config.settings import DEFAULT_PROFILE, Settings
from pclast_lite.core.io import arrays_sha256
from pclast_lite.data.archive import SCHEMA_VERSION, archive_path, read_archive, write_archive
from pclast_lite.envs.maze import MAX_ACTION, Maze, get_maze
from pclast_lite.envs.observation import (
    GRID_SIZE,
    pixel_center,
    position_to_index,
    render_observations,
)

POLICY = "uniform random actions in [-0.2, 0.2]^2, one walk from a uniform free start"


def _walk_array(name: str, value: Any) -> np.ndarray:
    array = np.asarray(value)
    if array.ndim != 2 or array.shape[1] != 2 or array.dtype.kind != "f":
        raise ValueError(f"{name} must be a float array (n, 2); got {type(value).__name__}")
    return array


@dataclass(frozen=True, eq=False)
class TransitionDataset:
    """A random walk in a maze: ``states`` ``(n + 1, 2)`` and ``actions`` ``(n, 2)``."""

    maze: Maze
    """The maze the walk was collected in."""

    states: np.ndarray
    """Visited positions, ``states[t + 1] = maze.step(states[t], actions[t])``."""

    actions: np.ndarray
    """Actions taken, each coordinate in ``[-0.2, 0.2]``."""

    seed: int
    """Seed the walk was drawn with."""

    def __post_init__(self) -> None:
        expect_type("maze", self.maze, Maze)
        states, actions = _walk_array("states", self.states), _walk_array("actions", self.actions)
        if len(states) != len(actions) + 1:
            raise ValueError(
                f"a walk has one state more than actions; got {len(states)} states and "
                f"{len(actions)} actions"
            )
        seed = self.seed
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise ValueError(f"seed must be a non-negative int; got {seed!r}")

    def __len__(self) -> int:
        return len(self.actions)

    @property
    def positions(self) -> np.ndarray:
        """Position before each transition, shape ``(n, 2)``."""
        return self.states[:-1]

    @property
    def next_positions(self) -> np.ndarray:
        """Position after each transition, shape ``(n, 2)``."""
        return self.states[1:]

    def observations(self, index: np.ndarray) -> np.ndarray:
        """Observation images of ``states[index]``, shape ``(len(index), 1, 100, 100)``."""
        return render_observations(self.states[np.asarray(index)])

    def observation_index(self, index: np.ndarray) -> np.ndarray:
        """Lit pixels ``(len(index), 1)`` of the observations of ``states[index]``: what a
        one-hot-aware encoder reads (:meth:`PclastModel.encode_index`)."""
        return position_to_index(self.states[np.asarray(index)])[:, None]

    @property
    def sha256(self) -> str:
        """Checksum of the arrays, as stored in the file."""
        return arrays_sha256([self.states, self.actions])

    @property
    def source(self) -> dict[str, Any]:
        """What the walk was collected in, for cache keys: the maze's record."""
        return {"maze": self.maze.to_dict()}

    @property
    def source_name(self) -> str:
        """A short name for cache files: the maze's."""
        return self.maze.name

    def visits(self) -> np.ndarray:
        """How often the walk visited each observation pixel, image layout ``(100, 100)``."""
        counts = np.bincount(position_to_index(self.states), minlength=GRID_SIZE * GRID_SIZE)
        return counts.reshape(GRID_SIZE, GRID_SIZE)

    def coverage(self) -> float:
        """Fraction of free cells (cells whose centre is free) the walk visited at least once."""
        rows, cols = np.divmod(np.arange(GRID_SIZE * GRID_SIZE), GRID_SIZE)
        free = self.maze.is_free(pixel_center(rows, cols))
        visited = self.visits().reshape(-1) > 0
        return float(np.sum(visited & free) / np.sum(free))


def _as_int(value: Any) -> Any:
    return int(value) if isinstance(value, np.integer) else value


def collect(maze: Maze | str, num_transitions: int, seed: int) -> TransitionDataset:
    """Walk ``num_transitions`` uniformly random steps through ``maze``."""
    maze = get_maze(maze)
    # NumPy integers are welcome here; DataConfig itself insists on plain ints.
    config = DataConfig(num_transitions=_as_int(num_transitions), seed=_as_int(seed))
    rng = np.random.default_rng(config.seed)
    start = maze.sample_free(rng, 1)[0]
    actions = rng.uniform(-MAX_ACTION, MAX_ACTION, size=(config.num_transitions, 2))
    states = maze.walk(start, actions)
    return TransitionDataset(maze=maze, states=states, actions=actions, seed=config.seed)


def save(dataset: TransitionDataset, path: str | Path) -> Path:
    """Write ``dataset`` to ``path`` (``.npz``) atomically."""
    if not isinstance(dataset, TransitionDataset):
        raise TypeError(f"dataset must be a TransitionDataset; got {type(dataset).__name__}")
    meta = {
        "schema_version": SCHEMA_VERSION,
        "maze": dataset.maze.to_dict(),
        "dynamics": dataset.maze.dynamics_fingerprint,
        "seed": dataset.seed,
        "num_transitions": len(dataset),
        "policy": POLICY,
        "sha256": dataset.sha256,
    }
    return write_archive(path, {"states": dataset.states, "actions": dataset.actions}, meta)


def load(path: str | Path, maze: Maze | str | None = None) -> TransitionDataset:
    """Read and validate a dataset file; with ``maze``, also check it was collected there."""
    path = archive_path(path)
    arrays, meta = read_archive(path, ("states", "actions"))
    states, actions = arrays["states"], arrays["actions"]
    n = meta.get("num_transitions")
    if states.dtype != np.float64 or actions.dtype != np.float64:
        raise ValueError(
            f"{path}: states and actions must be float64; got {states.dtype}, {actions.dtype}"
        )
    if not isinstance(n, int) or states.shape != (n + 1, 2) or actions.shape != (n, 2):
        raise ValueError(
            f"{path}: expected states ({n} + 1, 2) and actions ({n}, 2) for {n} transitions; "
            f"got {states.shape} and {actions.shape}"
        )
    try:
        file_maze = Maze.from_dict(meta["maze"])
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(
            f"{path}: the meta record's maze is missing or invalid ({error!r})"
        ) from error
    seed = meta.get("seed")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"{path}: the meta record's seed must be a non-negative int; got {seed!r}")
    dataset = TransitionDataset(maze=file_maze, states=states, actions=actions, seed=seed)
    if meta.get("dynamics") != file_maze.dynamics_fingerprint:
        raise ValueError(
            f"{path} was collected with maze dynamics {meta.get('dynamics')!r}, but this "
            f"pclast_lite steps {file_maze.name!r} as {file_maze.dynamics_fingerprint!r}: the walk "
            "comes from another version of the stepping code. Delete the file to collect it again."
        )
    if dataset.sha256 != meta.get("sha256"):
        raise ValueError(
            f"{path}: checksum mismatch (recorded {meta.get('sha256')}, contents hash to "
            f"{dataset.sha256}); the file is corrupt or was edited"
        )
    if maze is not None and get_maze(maze) != file_maze:
        raise ValueError(
            f"{path} was collected in maze {file_maze.name!r} ({file_maze.fingerprint}), "
            f"not in the requested {get_maze(maze).name!r} ({get_maze(maze).fingerprint})"
        )
    return dataset


def dataset_path(
    maze: Maze | str, num_transitions: int, seed: int, root: Path | None = None
) -> Path:
    """The cache file of the dataset ``(maze, num_transitions, seed)``."""
    maze = get_maze(maze)
    prints = f"{maze.fingerprint}-{maze.dynamics_fingerprint}"
    name = f"{maze.name}-{prints}-n{num_transitions}-s{seed}.npz"
    return (root or cache_dir()) / "datasets" / name


def get_dataset(
    maze: Maze | str, config: DataConfig | None = None, root: Path | None = None
) -> TransitionDataset:
    """Load the cached dataset for ``(maze, config)`` or collect and cache it.

    ``config`` defaults to the paper's walk (that of :data:`DEFAULT_PROFILE`: 500K transitions,
    seed 0), in any profile; pass ``Settings.for_profile(...).data`` for a
    profile's. A cached file
    that fails validation is an error, not silently replaced.
    """
    maze = get_maze(maze)
    config = Settings.for_profile(DEFAULT_PROFILE).data if config is None else config
    expect_type("config", config, DataConfig)
    path = dataset_path(maze, config.num_transitions, config.seed, root)
    if path.exists():
        dataset = load(path, maze=maze)
        if (len(dataset), dataset.seed) != (config.num_transitions, config.seed):
            raise ValueError(
                f"{path} holds {len(dataset)} transitions with seed {dataset.seed}, not the "
                f"requested {config.num_transitions} with seed {config.seed}: another walk was "
                "saved under this name. Delete the file to collect the requested one."
            )
        return dataset
    dataset = collect(maze, config.num_transitions, config.seed)
    save(dataset, path)
    return dataset
