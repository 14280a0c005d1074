"""The harness: evaluation pairs, SPL on hand-computed paths, episodes, summaries, timing."""

import dataclasses
import math
import time

import numpy as np
import pytest

from pclast_lite.core.config.planning import EvalConfig
from pclast_lite.data.archive import read_archive, write_archive
from pclast_lite.envs.maze import HALLWAY, Maze
from pclast_lite.envs.observation import pixel_center
from pclast_lite.evaluation import harness
from pclast_lite.evaluation.harness import (
    Agent,
    Episode,
    evaluate,
    evaluation_set,
    mean_and_standard_error,
    outcome,
    run_episode,
    spl,
    summarize,
    truncate,
)


def test_spl_on_hand_computed_paths():
    # Episode 1: success on the optimal path (1). Episode 2: success on a path twice as long
    # (0.5). Episode 3: failure (0). Episode 4: success, path shorter than the geodesic
    # (it stopped within the success radius): capped at 1.
    success = np.array([True, True, False, True])
    optimal = np.array([0.5, 0.4, 0.3, 0.2])
    taken = np.array([0.5, 0.8, 0.1, 0.18])
    assert spl(success, optimal, taken) == pytest.approx((1 + 0.5 + 0 + 1) / 4)


def test_spl_validates_its_inputs():
    with pytest.raises(ValueError, match="equal length"):
        spl(np.ones(2), np.ones(3), np.ones(2))
    with pytest.raises(ValueError, match="positive"):
        spl(np.ones(2), np.array([1.0, 0.0]), np.ones(2))


def test_mean_and_standard_error():
    assert mean_and_standard_error([3.0]) == (3.0, 0.0)
    mean, se = mean_and_standard_error([1.0, 2.0, 3.0, 4.0])
    assert mean == 2.5
    assert se == pytest.approx(np.std([1, 2, 3, 4], ddof=1) / 2)
    with pytest.raises(ValueError, match="at least one"):
        mean_and_standard_error([])


def test_evaluation_set_is_fixed_valid_and_budgeted():
    config = EvalConfig(pairs=30, training_seeds=(0,))
    a, b = evaluation_set("rooms", config), evaluation_set("rooms", config)
    np.testing.assert_array_equal(a.starts, b.starts)
    np.testing.assert_array_equal(a.goals, b.goals)
    assert a.starts.shape == a.goals.shape == (30, 2)
    assert np.all(a.maze.is_free(a.starts)) and np.all(a.maze.is_free(a.goals))
    assert np.all(np.linalg.norm(a.starts - a.goals, axis=1) >= 0.03)
    np.testing.assert_array_equal(a.budgets, np.ceil(2.0 * a.optimal_steps).astype(int) + 10)
    assert np.all(a.optimal_length >= np.linalg.norm(a.starts - a.goals, axis=1) - 1e-9)
    other = evaluation_set("rooms", EvalConfig(pairs=30, training_seeds=(0,), pair_seed=1))
    assert not np.array_equal(other.starts, a.starts)


class StraightLine:
    """A scripted agent: reads its pixel and the goal's pixel and moves straight at the goal.

    It reports a made-up split of each step's time, as a planner reports encode / search /
    solve, so that the harness's bookkeeping of parts can be checked.
    """

    def __init__(self) -> None:
        self.step_parts = {"think": 0.001, "look": 0.0005}

    @staticmethod
    def _where(image: np.ndarray) -> np.ndarray:
        row, col = np.argwhere(image[0])[0]
        return pixel_center(np.array([row]), np.array([col]))[0]

    def reset(self, goal_image: np.ndarray) -> None:
        self.goal = self._where(goal_image)

    def act(self, observation: np.ndarray) -> np.ndarray:
        return np.clip(self.goal - self._where(observation), -0.2, 0.2)


OPEN = Maze(walls=[], name="open")


def test_run_episode_reaches_a_goal_in_open_space():
    episode = run_episode(StraightLine(), OPEN, np.array([0.1, 0.1]), np.array([0.7, 0.4]), 20)
    assert episode.success
    # Clipped moves (0.2, 0.2), (0.2, 0.1), (0.2, 0.0), up to the pixel centres' half pixel.
    assert episode.steps == 3
    assert episode.path_length == pytest.approx(
        0.2 * np.sqrt(2) + np.hypot(0.2, 0.1) + 0.2, abs=0.01
    )
    assert len(episode.step_seconds) == 3 and all(s > 0 for s in episode.step_seconds)
    assert episode.parts == {"think": [0.001] * 3, "look": [0.0005] * 3}


def test_run_episode_stops_at_the_budget():
    episode = run_episode(StraightLine(), OPEN, np.array([0.1, 0.1]), np.array([0.9, 0.9]), 2)
    assert not episode.success
    assert episode.steps == 2


def test_straight_line_fails_behind_a_wall_and_the_summary_says_so():
    pairs = evaluation_set(HALLWAY, EvalConfig(pairs=40, training_seeds=(0,)))
    episodes = [
        run_episode(StraightLine(), pairs.maze, s, g, b)
        for s, g, b in zip(pairs.starts, pairs.goals, pairs.budgets, strict=True)
    ]
    summary = summarize(episodes, pairs)
    assert 0 < summary["success_rate"] < 100
    # Stuck at a wall still counts as near when the wall is within 0.1 of the goal.
    assert summary["success_rate"] <= summary["near_rate"] <= 100
    assert 0 < summary["spl"] < summary["success_rate"] / 100
    assert summary["think_ms"] == pytest.approx(1.0) and summary["look_ms"] == pytest.approx(0.5)
    assert summary["step_ms"] > 0
    assert summary["mean_steps"] >= summary["mean_optimal_steps"]


def test_summarize_wants_one_episode_per_pair():
    pairs = evaluation_set(HALLWAY, EvalConfig(pairs=3, training_seeds=(0,)))
    with pytest.raises(ValueError, match="one per pair"):
        summarize([Episode(np.zeros((1, 2)), False)], pairs)


def test_summary_of_all_failures_has_nan_steps():
    pairs = evaluation_set(HALLWAY, EvalConfig(pairs=2, training_seeds=(0,)))
    episodes = [Episode(np.stack([s, s]), False, [0.0]) for s in pairs.starts]
    summary = summarize(episodes, pairs)
    assert summary["success_rate"] == 0.0 and summary["spl"] == 0.0
    assert math.isnan(summary["mean_steps"])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"pairs": 0}, "pairs must be a positive int"),
        ({"training_seeds": ()}, "training_seeds must be a non-empty tuple"),
        ({"budget_factor": 0.5}, "budget_factor"),
        ({"budget_extra": -1}, "budget_extra"),
        ({"mazes": ()}, "mazes must be a non-empty tuple"),
    ],
)
def test_eval_config_validates(kwargs, match):
    fields = {"pairs": 5, "training_seeds": (0,)} | kwargs
    with pytest.raises(ValueError, match=match):
        EvalConfig(**fields)


class Sleeper(StraightLine):
    """Takes a known time per decision, so the harness's clock can be checked against it."""

    def __init__(self) -> None:
        self.step_parts: dict[str, float] = {}

    def act(self, observation: np.ndarray) -> np.ndarray:
        time.sleep(0.02)
        return super().act(observation)


def test_harness_times_each_decision():
    episode = run_episode(Sleeper(), OPEN, np.array([0.1, 0.1]), np.array([0.7, 0.4]), 20)
    assert all(0.02 <= s < 0.2 for s in episode.step_seconds)
    assert episode.parts == {}


def test_evaluate_accepts_any_agent_and_refuses_other_objects():
    pairs = evaluation_set(OPEN, EvalConfig(pairs=3, training_seeds=(0,)))
    assert isinstance(StraightLine(), Agent)
    _, summary = evaluate(StraightLine(), pairs)
    assert summary["success_rate"] == 100.0
    with pytest.raises(TypeError, match="reset"):
        evaluate(object(), pairs)


def _episode(path, success=False):
    return Episode(np.asarray(path, dtype=float), success, [0.0] * (len(path) - 1))


def test_outcomes_of_hand_made_episodes():
    goal = np.array([0.9, 0.5])
    assert outcome(_episode([[0.1, 0.5], [0.89, 0.5]], success=True), goal, OPEN) == "success"
    near = [[0.5, 0.5], [0.85, 0.5], [0.86, 0.5]]  # within 0.1, never within 0.03
    assert outcome(_episode(near), goal, OPEN) == "near miss"
    stuck = [[0.5, 0.5]] + [[0.985, 0.1 + 1e-4 * i] for i in range(25)]  # against x = 1
    assert outcome(_episode(stuck), goal, OPEN) == "pinned"
    loitering = [[0.1 + 0.01 * (i % 2), 0.5] for i in range(25)]  # not at a wall
    assert outcome(_episode(loitering), goal, OPEN) == "detour"
    wandering = [[0.1 + 0.02 * i, 0.1] for i in range(30)]
    assert outcome(_episode(wandering), goal, OPEN) == "detour"


def test_truncation_is_the_run_with_a_shorter_budget():
    path = [[0.1, 0.5], [0.3, 0.5], [0.5, 0.5], [0.7, 0.5], [0.89, 0.5]]
    full = Episode(np.array(path), True, [0.1, 0.2, 0.3, 0.4], {"solve": [1.0, 2.0, 3.0, 4.0]})
    assert truncate(full, 4) is full
    short = truncate(full, 2)
    assert not short.success and short.steps == 2 and short.parts == {"solve": [1.0, 2.0]}
    np.testing.assert_array_equal(short.positions, full.positions[:3])


# --- the evaluation sets' disk cache ------------------------------------------------------------


def _small_rooms() -> EvalConfig:
    return EvalConfig(pairs=6, mazes=("rooms",), training_seeds=(0,))


def test_an_evaluation_set_is_cached_and_read_back_without_the_oracle(tmp_cache, monkeypatch):
    config = _small_rooms()
    first = evaluation_set("rooms", config)
    files = list((tmp_cache / "pairs").glob("rooms-*.npz"))
    assert len(files) == 1

    def no_oracle(maze):
        raise AssertionError("the cached set must not rebuild the geodesic oracle")

    real_oracle = harness.oracle
    monkeypatch.setattr(harness, "oracle", no_oracle)
    again = evaluation_set("rooms", config)
    for name in ("starts", "goals", "optimal_steps", "optimal_length", "budgets"):
        assert np.array_equal(getattr(first, name), getattr(again, name)), name
        assert getattr(first, name).dtype == getattr(again, name).dtype, name
    # Another budget rule reuses the same file; another pair count writes its own.
    evaluation_set("rooms", dataclasses.replace(config, budget_extra=3))
    monkeypatch.setattr(harness, "oracle", real_oracle)
    evaluation_set("rooms", dataclasses.replace(config, pairs=7))
    assert len(list((tmp_cache / "pairs").glob("rooms-*.npz"))) == 2


def test_a_damaged_or_edited_cached_evaluation_set_is_refused(tmp_cache):
    config = _small_rooms()
    evaluation_set("rooms", config)
    (path,) = (tmp_cache / "pairs").glob("rooms-*.npz")
    arrays, meta = read_archive(path, harness._PAIR_ARRAYS)
    # Edited optimal steps under the old meta record: the arrays' checksum catches it.
    edited = {**arrays, "optimal_steps": arrays["optimal_steps"] + 1}
    write_archive(path, edited, {k: v for k, v in meta.items() if k != "meta_sha256"})
    with pytest.raises(ValueError, match="delete it to compute them again"):
        evaluation_set("rooms", config)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=str(path.name)):
        evaluation_set("rooms", config)
    assert path.read_bytes() == bytes(data)  # refused, never replaced
