"""The planar arm's offline dataset: one long uniformly random walk, as for the mazes.

``poses[0]`` is drawn uniformly among the arm's valid poses and ``poses[t + 1]`` is the arm's
step from ``poses[t]`` under ``actions[t] ~ U([-0.2, 0.2]²)``. ``states`` are the end-effector
positions (the task's state, what the probe and the planners measure); images are rendered on
demand from the poses. Files use :mod:`pclast_lite.data.maze`'s archive format (schema version, a
checksummed meta record, checksummed arrays), written atomically and validated on load.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pclast_lite.core.cache import cache_dir
from pclast_lite.core.config.base import expect_type
from pclast_lite.core.config.representation import DataConfig
from pclast_lite.core.config.studies import ArmConfig
from pclast_lite.core.io import arrays_sha256, json_sha256
from pclast_lite.data.archive import SCHEMA_VERSION, read_archive, write_archive
from pclast_lite.envs.arm import IMAGE_SIZE, PlanarArm
from pclast_lite.envs.arm_kinematics import end_effector
from pclast_lite.envs.arm_render import render_arm
from pclast_lite.envs.maze import MAX_ACTION

POLICY = "uniform random actions in [-0.2, 0.2]^2, one walk from a uniform valid pose"


@dataclass(frozen=True, eq=False)
class ArmDataset:
    """A random walk of the arm: ``poses`` ``(n + 1, 3)``, ``actions`` ``(n, 2)``."""

    arm: PlanarArm
    """The arm the walk was collected with."""

    poses: np.ndarray
    """Joint angles visited, ``poses[t + 1] = arm.step(poses[t], actions[t])``."""

    actions: np.ndarray
    """Actions taken, each coordinate in ``[-0.2, 0.2]``."""

    seed: int
    """Seed the walk was drawn with."""

    states: np.ndarray = field(init=False, repr=False)
    """End-effector positions ``(n + 1, 2)`` of the poses (derived, not stored)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "states", end_effector(self.poses))

    def __len__(self) -> int:
        return len(self.actions)

    @property
    def source(self) -> dict[str, Any]:
        """What the walk was collected in, for cache keys: the arm's record."""
        return {"arm": self.arm.to_dict()}

    @property
    def source_name(self) -> str:
        """A short name for cache files."""
        return "arm"

    def observations(self, index: np.ndarray) -> np.ndarray:
        """RGB images ``(len(index), 3, 84, 84)`` of ``poses[index]``."""
        return render_arm(self.arm, self.poses[np.asarray(index)])

    @property
    def sha256(self) -> str:
        """Checksum of the arrays, as stored in the file."""
        return arrays_sha256([self.poses, self.actions])

    def coverage(self, cells: int = 20) -> float:
        """Fraction of the ``cells × cells`` table cells reached by 20,000 poses of
        :meth:`~pclast_lite.envs.arm.PlanarArm.sample_valid` that the walk's end-effector
        visited."""
        rng = np.random.default_rng(0)
        reachable = end_effector(self.arm.sample_valid(rng, 20_000))
        reach, _, _ = np.histogram2d(*reachable.T, bins=cells, range=[[0, 1], [0, 1]])
        seen, _, _ = np.histogram2d(*self.states.T, bins=cells, range=[[0, 1], [0, 1]])
        return float(np.sum((seen > 0) & (reach > 0)) / np.sum(reach > 0))


def collect_arm(arm: PlanarArm, num_transitions: int, seed: int) -> ArmDataset:
    """Walk ``num_transitions`` uniformly random steps with ``arm``."""
    expect_type("arm", arm, PlanarArm)
    config = DataConfig(num_transitions=num_transitions, seed=seed)
    rng = np.random.default_rng(config.seed)
    start = arm.sample_valid(rng, 1)[0]
    actions = rng.uniform(-MAX_ACTION, MAX_ACTION, size=(config.num_transitions, 2))
    return ArmDataset(arm=arm, poses=arm.walk(start, actions), actions=actions, seed=config.seed)


def save_arm(dataset: ArmDataset, path: str | Path) -> Path:
    """Write ``dataset`` to ``path`` (``.npz``) atomically."""
    meta = {
        "schema_version": SCHEMA_VERSION,
        "kind": "arm",
        "arm": dataset.arm.to_dict(),
        "seed": dataset.seed,
        "num_transitions": len(dataset),
        "image_size": IMAGE_SIZE,
        "policy": POLICY,
        "sha256": dataset.sha256,
    }
    return write_archive(path, {"poses": dataset.poses, "actions": dataset.actions}, meta)


def load_arm(path: str | Path) -> ArmDataset:
    """Read and validate an arm dataset file."""
    arrays, meta = read_archive(path, ("poses", "actions"))
    poses, actions = arrays["poses"], arrays["actions"]
    n = meta.get("num_transitions")
    if meta.get("kind") != "arm":
        raise ValueError(f"{path} is not an arm dataset (its kind is {meta.get('kind')!r})")
    if not isinstance(n, int) or poses.shape != (n + 1, 3) or actions.shape != (n, 2):
        raise ValueError(
            f"{path}: expected poses ({n} + 1, 3) and actions ({n}, 2) for {n} transitions; "
            f"got {poses.shape} and {actions.shape}"
        )
    if poses.dtype != np.float64 or actions.dtype != np.float64:
        raise ValueError(f"{path}: poses and actions must be float64")
    try:
        arm = PlanarArm.from_dict(meta["arm"])
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{path}: its arm record is missing or stale ({error})") from error
    dataset = ArmDataset(arm=arm, poses=poses, actions=actions, seed=int(meta["seed"]))
    if dataset.sha256 != meta.get("sha256"):
        raise ValueError(f"{path}: checksum mismatch; the file is corrupt or was edited")
    return dataset


def get_arm_dataset(arm: PlanarArm, config: DataConfig, root: Path | None = None) -> ArmDataset:
    """Load the cached walk for ``(arm, config)`` or collect and cache it."""
    expect_type("arm", arm, PlanarArm)
    expect_type("config", config, DataConfig)
    key = json_sha256(arm.to_dict())[:16]
    path = (root or cache_dir()) / "arm" / f"arm-{key}-n{config.num_transitions}-s{config.seed}.npz"
    if path.exists():
        dataset = load_arm(path)
        if (dataset.arm, len(dataset), dataset.seed) != (arm, config.num_transitions, config.seed):
            raise ValueError(
                f"{path} holds a walk of {len(dataset)} steps with seed {dataset.seed} of an arm "
                f"with obstacles {dataset.arm.obstacles}, not the requested "
                f"{config.num_transitions} with seed {config.seed} and obstacles {arm.obstacles}; "
                "delete it to collect the requested one"
            )
        return dataset
    dataset = collect_arm(arm, config.num_transitions, config.seed)
    save_arm(dataset, path)
    return dataset


def arm_dataset(config: ArmConfig) -> ArmDataset:
    """The arm's random walk of ``config`` (cached)."""
    expect_type("config", config, ArmConfig)
    return get_arm_dataset(PlanarArm(config.obstacles), config.data)
