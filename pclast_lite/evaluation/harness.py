"""The evaluation harness: fixed start/goal pairs, episodes, success, SPL and timing.

It knows nothing of planners or learners: anything with ``reset(goal_image)`` and
``act(observation)`` (the :class:`Agent` protocol) is run the same way, so every row of Table 1,
planner or policy, is scored on the same pairs with the same rules.

* Pairs: starts and goals drawn uniformly from the maze's free space with a fixed seed (paper:
  "we randomize the start and goal states from across the maze"), at least the success radius
  apart; the same pairs serve every planner, model and baseline.
* Success: the agent comes closer than 0.03 to the goal (paper Appendix) within
  ``ceil(budget_factor · optimal) + budget_extra`` steps, where ``optimal`` is the fewest
  steps the true dynamics need (:meth:`GeodesicOracle.optimal_steps`).
* SPL (Anderson et al., 2018): ``mean_i S_i · ℓ_i / max(p_i, ℓ_i)`` with ``ℓ_i`` the geodesic
  distance from start to goal and ``p_i`` the length of the path the agent took.
* Timing: the harness times every ``act`` call; an agent may also report how the last call's
  seconds split into parts (an attribute ``step_parts``, e.g. encode / search / solve).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from pclast_lite.core.cache import cache_dir
from pclast_lite.core.config.base import expect_type
from pclast_lite.core.config.planning import EvalConfig
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.config.studies import ArmConfig
from pclast_lite.core.device import with_threads
from pclast_lite.core.io import arrays_sha256, json_sha256
from pclast_lite.core.progress import progress
from pclast_lite.data.archive import SCHEMA_VERSION, read_archive, write_archive
from pclast_lite.envs.arm import ACTION_SCALE, PlanarArm
from pclast_lite.envs.arm_kinematics import end_effector
from pclast_lite.envs.arm_reach import ArmReachEnv
from pclast_lite.envs.geometry import oracle
from pclast_lite.envs.maze import MAX_ACTION, Maze, get_maze
from pclast_lite.envs.point_maze import SUCCESS_DISTANCE, PointMazeEnv

NEAR_DISTANCE = 0.1
"""The goal's neighbourhood for ``near_rate``: the paper's outermost dense-reward band."""

PINNED_MOTION = 0.05
"""A failed episode is *pinned* when its last :data:`PINNED_STEPS` steps moved less than this..."""

PINNED_STEPS = 20
"""...and it ends within :data:`PINNED_WALL` of a wall's surface."""

PINNED_WALL = 0.03

OUTCOMES = ("success", "near miss", "pinned", "detour")
"""How :func:`outcome` sorts episodes: reached the goal; came within 0.1 but missed the 0.03
radius; never came near and ended stuck against a wall; never came near and spent the budget
moving elsewhere."""


@runtime_checkable
class Agent(Protocol):
    """What the harness runs: a goal-conditioned controller that sees observation images."""

    def reset(self, goal_image: np.ndarray) -> None:
        """Start an episode towards the goal observation ``(1, 100, 100)``."""

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The action ``(2,)`` in ``[-0.2, 0.2]²`` for the observation image ``(1, 100, 100)``."""


@runtime_checkable
class StateAware(Protocol):
    """An agent that is also told the true state: the oracle rows of the gap decomposition
    (:mod:`pclast_lite.planning.oracle`). The harness calls :meth:`observe_state` before every
    ``act``; no learned agent has it."""

    def observe_state(self, position: np.ndarray, goal: np.ndarray) -> None:
        """The agent's true position ``(2,)`` and the episode's goal ``(2,)``."""


@dataclass
class EvaluationSet:
    """Start/goal pairs of one maze with their optimal step counts and geodesic lengths."""

    maze: Maze | PlanarArm
    """The maze (or the arm) of the pairs; each episode's environment is built from it."""
    starts: np.ndarray
    goals: np.ndarray
    optimal_steps: np.ndarray
    optimal_length: np.ndarray
    budgets: np.ndarray
    poses: tuple[np.ndarray, np.ndarray] | None = None
    """The arm's start and goal poses ``(n, 3)``, which its episodes reset to (``starts`` and
    ``goals`` are then their end-effector positions); ``None`` for the mazes."""


def evaluation_set(maze: Maze | str, config: EvalConfig) -> EvaluationSet:
    """The fixed, seeded pairs of ``maze`` for ``config``."""
    maze = get_maze(maze)
    expect_type("config", config, EvalConfig)
    rng = np.random.default_rng(config.pair_seed)
    starts, goals = np.empty((0, 2)), np.empty((0, 2))
    while len(starts) < config.pairs:
        a, b = maze.sample_free(rng, config.pairs), maze.sample_free(rng, config.pairs)
        far = np.linalg.norm(a - b, axis=1) >= SUCCESS_DISTANCE
        starts, goals = np.concatenate([starts, a[far]]), np.concatenate([goals, b[far]])
    starts, goals = starts[: config.pairs], goals[: config.pairs]
    optimal, length = _optimal_paths(maze, starts, goals, config)
    budgets = np.ceil(config.budget_factor * optimal).astype(np.int64) + config.budget_extra
    return EvaluationSet(maze, starts, goals, optimal, length, budgets)


PAIRS_VERSION = 1
"""Version of the rules behind a cached evaluation set's optimal steps and lengths (the step and
grid graphs of :mod:`pclast_lite.envs.geometry`): bump it when they change, so that sets cached
by older code are never read."""

_PAIR_ARRAYS = ("starts", "goals", "optimal_steps", "optimal_length")


def _optimal_paths(
    maze: Maze, starts: np.ndarray, goals: np.ndarray, config: EvalConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Optimal step counts and geodesic lengths of the pairs, cached on disk under
    ``<cache>/pairs/``: the step graph behind them takes about 10 s per maze and process, and
    every planner notebook, sweep worker and test worker asks for the same pairs."""
    key = {
        "maze": maze.fingerprint,
        "pairs": config.pairs,
        "pair_seed": config.pair_seed,
        "max_action": MAX_ACTION,
        "version": PAIRS_VERSION,
    }
    path = cache_dir() / "pairs" / f"{maze.name}-{json_sha256(key)[:16]}.npz"
    if path.exists():
        arrays, meta = read_archive(path, _PAIR_ARRAYS)
        stored = [arrays[name] for name in _PAIR_ARRAYS]
        if (
            meta.get("key") != key
            or meta.get("arrays_sha256") != arrays_sha256(stored)
            or not np.array_equal(arrays["starts"], starts)
            or not np.array_equal(arrays["goals"], goals)
        ):
            raise ValueError(
                f"{path}: its pairs are not those of maze {maze.name!r} with {config.pairs} "
                f"pairs of seed {config.pair_seed}, or its arrays were edited; delete it to "
                "compute them again"
            )
        return arrays["optimal_steps"], arrays["optimal_length"]
    geodesic = oracle(maze)
    optimal, length = geodesic.optimal_steps(starts, goals), geodesic.distance(starts, goals)
    arrays = dict(zip(_PAIR_ARRAYS, (starts, goals, optimal, length), strict=True))
    meta = {
        "schema_version": SCHEMA_VERSION,
        "key": key,
        "arrays_sha256": arrays_sha256(arrays.values()),
    }
    write_archive(path, arrays, meta)
    return optimal, length


@dataclass
class Episode:
    """One executed episode: the positions visited and how long each decision took."""

    positions: np.ndarray
    success: bool
    step_seconds: list[float] = field(default_factory=list)
    """Seconds of each ``act`` call, measured by the harness."""

    parts: dict[str, list[float]] = field(default_factory=dict)
    """Seconds per step of each part an agent reports (``agent.step_parts``), if any."""

    @property
    def steps(self) -> int:
        """Environment steps taken."""
        return len(self.positions) - 1

    @property
    def path_length(self) -> float:
        """Length of the path the agent moved along."""
        return float(np.linalg.norm(np.diff(self.positions, axis=0), axis=1).sum())


EnvFactory = Callable[[Maze | PlanarArm, int], PointMazeEnv | ArmReachEnv]
"""Builds the environment of one episode from the maze (or arm) and the step budget."""


def run_episode(
    agent: Agent,
    maze: Maze,
    start: np.ndarray,
    goal: np.ndarray,
    budget: int,
    make_env: EnvFactory | None = None,
) -> Episode:
    """Run ``agent`` from ``start`` towards ``goal`` for at most ``budget`` steps, in a
    :class:`PointMazeEnv` or the environment ``make_env(maze, budget)`` builds."""
    if make_env is None:
        env = PointMazeEnv(maze, max_episode_steps=int(budget))
    else:
        env = make_env(maze, int(budget))
    observation, info = env.reset(options={"start": start, "goal": goal})
    agent.reset(info["goal_image"])
    episode = Episode(positions=np.empty((0, 2)), success=False)
    positions = [env.position]
    terminated = truncated = False
    aware = isinstance(agent, StateAware)
    while not (terminated or truncated):
        if aware:
            agent.observe_state(np.array(env.position, dtype=np.float64), np.array(goal))
        begin = time.perf_counter()
        action = agent.act(observation["observation"])
        episode.step_seconds.append(time.perf_counter() - begin)
        for part, seconds in getattr(agent, "step_parts", {}).items():
            episode.parts.setdefault(part, []).append(seconds)
        observation, _, terminated, truncated, _ = env.step(action)
        positions.append(env.position)
    episode.positions = np.array(positions)
    episode.success = bool(terminated)
    return episode


def outcome(episode: Episode, goal: np.ndarray, maze: Maze) -> str:
    """The :data:`OUTCOMES` class of one episode towards ``goal``."""
    if episode.success:
        return "success"
    distance = np.linalg.norm(episode.positions - np.asarray(goal), axis=1)
    if distance.min() < NEAR_DISTANCE:
        return "near miss"
    last = episode.positions[-(PINNED_STEPS + 1) :]
    moved = float(np.linalg.norm(np.diff(last, axis=0), axis=1).sum())
    at_wall = maze.wall_distance(last[-1:])[0] - maze.radius < PINNED_WALL
    return "pinned" if moved < PINNED_MOTION and at_wall else "detour"


def truncate(episode: Episode, budget: int) -> Episode:
    """``episode`` as it would have ended with a step budget of ``budget``."""
    if episode.steps <= budget:
        return episode
    return Episode(
        positions=episode.positions[: budget + 1],
        success=False,
        step_seconds=episode.step_seconds[:budget],
        parts={k: v[:budget] for k, v in episode.parts.items()},
    )


def spl(success: np.ndarray, optimal_length: np.ndarray, path_length: np.ndarray) -> float:
    """Success weighted by path length: ``mean_i S_i · ℓ_i / max(p_i, ℓ_i)``."""
    success = np.asarray(success, dtype=np.float64)
    optimal_length = np.asarray(optimal_length, dtype=np.float64)
    path_length = np.asarray(path_length, dtype=np.float64)
    if not success.shape == optimal_length.shape == path_length.shape or success.ndim != 1:
        raise ValueError("success, optimal_length and path_length must be 1-d of equal length")
    if np.any(optimal_length <= 0):
        raise ValueError("optimal lengths must be positive (start and goal must differ)")
    return float(np.mean(success * optimal_length / np.maximum(path_length, optimal_length)))


def summarize(episodes: list[Episode], pairs: EvaluationSet) -> dict[str, float]:
    """Success rate (%), SPL, mean steps of successful episodes and milliseconds per decision.

    ``near_rate`` is the percentage of episodes that came within :data:`NEAR_DISTANCE` of the
    goal at some step: it separates getting to the goal's neighbourhood from the final approach.
    ``step_ms`` is the mean ``act`` time; ``<part>_ms`` the mean of each part the agent reports.
    """
    if len(episodes) != len(pairs.starts):
        raise ValueError(
            f"expected {len(pairs.starts)} episodes, one per pair; got {len(episodes)}"
        )
    success = np.array([e.success for e in episodes])
    lengths = np.array([e.path_length for e in episodes])
    steps = [e.steps for e in episodes if e.success]
    closest = np.array(
        [
            np.linalg.norm(e.positions - g, axis=1).min()
            for e, g in zip(episodes, pairs.goals, strict=True)
        ]
    )
    summary = {
        "success_rate": 100.0 * float(success.mean()),
        "near_rate": 100.0 * float((closest < NEAR_DISTANCE).mean()),
        "spl": spl(success, pairs.optimal_length, lengths),
        "mean_steps": float(np.mean(steps)) if steps else math.nan,
        "mean_optimal_steps": float(pairs.optimal_steps[success].mean()) if steps else math.nan,
        "step_ms": 1e3 * float(np.mean(np.concatenate([e.step_seconds for e in episodes]))),
    }
    for part in sorted({p for e in episodes for p in e.parts}):
        seconds = np.concatenate([e.parts.get(part, []) for e in episodes])
        summary[f"{part}_ms"] = 1e3 * float(seconds.mean())
    return summary


@with_threads
def evaluate(
    agent: Agent, pairs: EvaluationSet, make_env: EnvFactory | None = None
) -> tuple[list[Episode], dict[str, float]]:
    """Run one episode per pair and summarise; the summary also has the wall ``seconds``.

    ``make_env(maze, budget)`` builds each episode's environment (default: the point maze).
    """
    if not isinstance(agent, Agent):
        raise TypeError(
            f"agent must have reset(goal_image) and act(observation); got {type(agent).__name__}"
        )
    if not isinstance(pairs, EvaluationSet):
        raise TypeError(
            f"pairs must be an EvaluationSet (pl.evaluation_set); got {type(pairs).__name__}"
        )
    if make_env is not None and not callable(make_env):
        raise TypeError(f"make_env must be callable (maze, budget) -> env; got {make_env!r}")
    start = time.perf_counter()
    starts, goals = (pairs.starts, pairs.goals) if pairs.poses is None else pairs.poses
    triples = zip(starts, goals, pairs.budgets, strict=True)
    episodes = [
        run_episode(agent, pairs.maze, s, g, b, make_env)
        for s, g, b in progress(triples, total=len(pairs.starts), desc="episodes")
    ]
    summary = summarize(episodes, pairs)
    summary["seconds"] = time.perf_counter() - start
    return episodes, summary


def mean_and_standard_error(values: list[float] | np.ndarray) -> tuple[float, float]:
    """Mean and standard error (``std / sqrt(n)``, ``ddof = 1``; 0 for a single value)."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        raise ValueError("need at least one value")
    if values.size == 1:
        return float(values[0]), 0.0
    return float(values.mean()), float(values.std(ddof=1) / math.sqrt(values.size))


def arm_pairs(arm: PlanarArm, config: ArmConfig, settings: Settings) -> EvaluationSet:
    """Seeded start and goal poses with end-effectors at least the success radius apart."""
    rng = np.random.default_rng(settings.eval.pair_seed)
    starts, goals = [], []
    while len(starts) < config.pairs:
        a, b = arm.sample_valid(rng, 1)[0], arm.sample_valid(rng, 1)[0]
        if np.linalg.norm(end_effector(a) - end_effector(b)) >= SUCCESS_DISTANCE:
            starts.append(a)
            goals.append(b)
    start_poses, goal_poses = np.array(starts), np.array(goals)
    move = end_effector(goal_poses) - end_effector(start_poses)
    optimal = np.ceil(np.abs(move).max(axis=1) / (ACTION_SCALE * MAX_ACTION)).astype(np.int64)
    budgets = (
        np.ceil(settings.eval.budget_factor * optimal).astype(np.int64) + settings.eval.budget_extra
    )
    return EvaluationSet(
        maze=arm,
        starts=end_effector(start_poses),
        goals=end_effector(goal_poses),
        optimal_steps=optimal,
        optimal_length=np.linalg.norm(move, axis=1),
        budgets=budgets,
        poses=(start_poses, goal_poses),
    )


def arm_env(arm: PlanarArm, budget: int) -> ArmReachEnv:
    """The reaching environment of ``arm`` with a step budget (the harness's ``make_env``)."""
    return ArmReachEnv(max_episode_steps=budget, obstacles=arm.obstacles)
