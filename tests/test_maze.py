import json

import numpy as np
import pymunk
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pclast_lite.envs.maze import (
    HALLWAY,
    MAX_ACTION,
    PRESETS,
    ROOMS,
    SPIRAL,
    STOP_GAP,
    Maze,
    get_maze,
)

# ---------------------------------------------------------------------------------------------
# Independent geometry, written here on purpose (no pclast_lite.envs.geometry).


def _orient(ax, ay, bx, by, cx, cy):
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


def crossings(p, q, segments):
    """Bool (n, m): closed segment p[i]-q[i] meets closed segment segments[j] (touching counts)."""
    px, py, qx, qy = p[:, 0:1], p[:, 1:2], q[:, 0:1], q[:, 1:2]
    ax, ay, bx, by = (segments[None, :, k] for k in range(4))
    o1 = _orient(ax, ay, bx, by, px, py)
    o2 = _orient(ax, ay, bx, by, qx, qy)
    o3 = _orient(px, py, qx, qy, ax, ay)
    o4 = _orient(px, py, qx, qy, bx, by)
    # Bounding boxes must overlap too: this makes the collinear case exact.
    boxes = (
        (np.minimum(px, qx) <= np.maximum(ax, bx))
        & (np.minimum(ax, bx) <= np.maximum(px, qx))
        & (np.minimum(py, qy) <= np.maximum(ay, by))
        & (np.minimum(ay, by) <= np.maximum(py, qy))
    )
    return (o1 * o2 <= 0) & (o3 * o4 <= 0) & boxes


def point_segment_distance(points, segments):
    """Float (n, m): distance from points[i] to the closed segment segments[j]."""
    a = segments[None, :, :2]
    ab = segments[None, :, 2:] - a
    ap = points[:, None, :] - a
    t = np.clip(np.sum(ap * ab, axis=-1) / np.sum(ab * ab, axis=-1), 0.0, 1.0)
    return np.linalg.norm(points[:, None, :] - (a + t[..., None] * ab), axis=-1)


def test_independent_helpers_detect_what_they_should():
    seg = np.array([[0.5, 0.0, 0.5, 1.0]])
    p = np.array([[0.4, 0.5], [0.4, 0.5], [0.5, 1.2], [0.6, 0.5]])
    q = np.array([[0.6, 0.5], [0.45, 0.5], [0.5, 1.1], [0.5, 0.5]])
    assert crossings(p, q, seg)[:, 0].tolist() == [True, False, False, True]
    d = point_segment_distance(np.array([[0.3, 0.5], [0.5, 1.5]]), seg)[:, 0]
    np.testing.assert_allclose(d, [0.2, 0.5])


# ---------------------------------------------------------------------------------------------
# Construction and validation.


@pytest.mark.parametrize("maze", [HALLWAY, ROOMS, SPIRAL])
def test_presets_construct(maze):
    assert maze.walls
    assert maze.segments.shape == (len(maze.walls) + 4, 4)
    assert maze.interior_segments.shape == (len(maze.walls), 4)
    assert 0 < maze.radius < 0.05
    assert PRESETS[maze.name] is maze


@pytest.mark.parametrize(
    ("walls", "pattern"),
    [
        ([(np.nan, 0.1, 0.5, 0.5)], "NaN or inf"),
        ([(0.1, 0.1, np.inf, 0.5)], "NaN or inf"),
        ([(0.1, 0.1, 0.5, -np.inf)], "NaN or inf"),
        ([(0.1, 0.1, 1.5, 0.5)], "unit square"),
        ([(-0.01, 0.1, 0.5, 0.5)], "unit square"),
        ([(0.5, 0.5, 0.5, 0.5)], "zero length"),
        ([(0.1, 0.2, 0.3)], r"shape \(n, 4\)"),
        ([0.1, 0.2, 0.3, 0.4], r"shape \(n, 4\)"),
        ([(0.1, 0.2, 0.3, 0.4), (0.1, 0.2)], "segments of numbers"),
        ([("a", "b", "c", "d")], "segments of numbers"),
        ("abcd", "segments of numbers"),
    ],
)
def test_bad_walls_raise_helpful_value_error(walls, pattern):
    with pytest.raises(ValueError, match=pattern):
        Maze(walls=walls)


def test_bad_wall_message_names_the_wall():
    with pytest.raises(ValueError, match="wall 1"):
        Maze(walls=[(0.1, 0.1, 0.2, 0.2), (0.3, 0.3, 1.3, 0.3)])


@pytest.mark.parametrize("walls", [[], ()])
def test_empty_walls_allowed(walls):
    maze = Maze(walls=walls)
    assert maze.walls == ()
    assert maze.segments.shape == (4, 4)
    assert maze.interior_segments.shape == (0, 4)


@pytest.mark.parametrize("kwargs", [{"name": ""}, {"wall_thickness": 0.0}, {"wall_thickness": 0.5}])
def test_bad_name_or_thickness(kwargs):
    with pytest.raises(ValueError):
        Maze(walls=[], **kwargs)


# ---------------------------------------------------------------------------------------------
# Property test: a random walk never crosses a wall, never leaves the square.

N_ACTIONS = 2000


def _check_walk(maze, seed):
    rng = np.random.default_rng(seed)
    start = maze.sample_free(rng, 1)[0]
    actions = rng.uniform(-MAX_ACTION, MAX_ACTION, size=(N_ACTIONS, 2))
    states = maze.walk(start, actions)
    assert states.shape == (N_ACTIONS + 1, 2)
    np.testing.assert_array_equal(states[0], start)
    segments = maze.segments

    # (a) no step crosses (or touches) a wall centre line, boundary included
    hits = crossings(states[:-1], states[1:], segments)
    assert not hits.any(), f"step {np.argwhere(hits)[0]} crosses a wall (seed {seed})"

    # (b) strictly inside the open unit square
    assert np.all((states > 0.0) & (states < 1.0))

    # (c) never inside a wall capsule
    clearance = point_segment_distance(states, segments).min(axis=1)
    assert clearance.min() >= maze.radius, f"state {np.argmin(clearance)} inside a wall"

    # (d) displacement bounded and along the action
    disp = np.diff(states, axis=0)
    assert np.all(np.abs(disp) <= MAX_ACTION + 1e-12)
    norm_a = np.linalg.norm(actions, axis=1)
    # Off the action's ray by at most STOP_GAP: a blocked move is placed STOP_GAP from the wall
    # along the contact normal (maze.py, documented), which is the only off-ray component.
    off_ray = np.abs(disp[:, 0] * actions[:, 1] - disp[:, 1] * actions[:, 0]) / norm_a
    assert off_ray.max() <= STOP_GAP * (1 + 1e-6)
    along = np.sum(disp * actions, axis=1) / norm_a
    # never against the action: the normal offset is refused when it would move backwards
    assert along.min() >= 0.0
    assert np.all(along <= norm_a * (1 + 1e-12))


@pytest.mark.parametrize("maze", [HALLWAY, ROOMS, SPIRAL], ids=lambda m: m.name)
def test_walk_never_crosses_walls(maze):
    @settings(max_examples=50, deadline=None, database=None)
    @given(seed=st.integers(min_value=0, max_value=2**32 - 1))
    def check(seed):
        _check_walk(maze, seed)

    check()


def test_blocked_step_never_moves_against_the_action():
    start = (0.05, 0.009 + 2e-6)  # free: just above the bottom boundary capsule (radius 0.009)
    assert HALLWAY.is_free(np.array(start))[0]
    end = HALLWAY.step(start, (0.0, -0.1))
    assert end[1] <= start[1]


# ---------------------------------------------------------------------------------------------
# Single steps.


def test_free_step_moves_exactly_by_action():
    end = HALLWAY.step((0.1, 0.5), (0.05, -0.1))
    np.testing.assert_array_equal(end, [0.1 + 0.05, 0.5 - 0.1])
    end = Maze(walls=[]).step((0.5, 0.5), (-0.2, 0.2))
    np.testing.assert_array_equal(end, [0.5 - 0.2, 0.5 + 0.2])


def test_step_into_wall_stops_just_before_it():
    surface = 0.25 - HALLWAY.radius
    end = HALLWAY.step((0.2, 0.5), (0.1, 0.0))
    assert surface - 1e-4 < end[0] < surface
    assert end[1] == pytest.approx(0.5, abs=1e-12)
    assert HALLWAY.is_free(end)[0]


def test_step_into_corner_stays_inside():
    maze = Maze(walls=[])
    end = maze.step((0.05, 0.05), (-0.2, -0.2))
    assert np.all(end > 0.0)
    assert np.all(end <= maze.radius + 2 * STOP_GAP)
    assert maze.wall_distance(end)[0] >= maze.radius


def test_step_into_corner_ends_at_a_free_position():
    maze = Maze(walls=[])
    end = maze.step((0.02, 0.02), (-0.2, -0.2))
    assert maze.is_free(end)[0]
    maze.walk(end, np.zeros((1, 2)))


@pytest.mark.parametrize("start", [(0.25, 0.5), (0.5, 0.5), (1.2, 0.5), (0.0, 0.5), (0.5, 0.001)])
def test_walk_rejects_start_not_free(start):
    with pytest.raises(ValueError, match="inside a wall or outside"):
        HALLWAY.walk(np.array(start), np.zeros((3, 2)))


@pytest.mark.parametrize(
    "actions",
    [
        np.array([[0.21, 0.0]]),
        np.array([[0.0, -0.3]]),
        np.array([[np.nan, 0.0]]),
        np.array([[0.0, np.inf]]),
        np.zeros((3, 3)),
        np.zeros(2),
        np.zeros((2, 2, 1)),
    ],
)
def test_walk_rejects_bad_actions(actions):
    with pytest.raises(ValueError):
        HALLWAY.walk(np.array([0.1, 0.5]), actions)


def test_walk_accepts_empty_and_boundary_actions():
    assert HALLWAY.walk(np.array([0.1, 0.5]), np.zeros((0, 2))).shape == (1, 2)
    states = HALLWAY.walk(np.array([0.1, 0.5]), np.array([[0.1, 0.2], [-0.05, -0.2]]))
    np.testing.assert_allclose(states[-1], [0.15, 0.5], atol=1e-12)


# ---------------------------------------------------------------------------------------------
# Serialisation, lookup, sampling.


@pytest.mark.parametrize("maze", [HALLWAY, ROOMS, SPIRAL, Maze(walls=[], name="open")])
def test_dict_round_trip(maze):
    data = json.loads(json.dumps(maze.to_dict()))
    again = Maze.from_dict(data)
    assert again == maze
    assert again.fingerprint == maze.fingerprint
    assert hash(again) == hash(maze)


def test_from_dict_missing_key():
    data = HALLWAY.to_dict()
    del data["walls"]
    with pytest.raises(ValueError, match="walls"):
        Maze.from_dict(data)


def test_fingerprints_differ():
    prints = {m.fingerprint for m in (HALLWAY, ROOMS, SPIRAL, Maze(walls=[]))}
    assert len(prints) == 4
    moved = Maze(walls=[(*HALLWAY.walls[0][:3], 0.79), *HALLWAY.walls[1:]], name="hallway")
    assert moved.fingerprint != HALLWAY.fingerprint
    assert moved != HALLWAY


def test_dynamics_fingerprint_sees_the_stepping_code():
    """The same layout stepped by different code (here: no wall-end caps) must hash apart."""
    twin = Maze(walls=HALLWAY.walls, name="hallway")
    assert twin.dynamics_fingerprint == HALLWAY.dynamics_fingerprint
    assert len({m.dynamics_fingerprint for m in (HALLWAY, ROOMS, SPIRAL)}) == 3
    space = pymunk.Space()
    for x1, y1, x2, y2 in twin.segments.tolist():
        space.add(pymunk.Segment(space.static_body, (x1, y1), (x2, y2), twin.radius))
    uncapped = Maze(walls=HALLWAY.walls, name="hallway")
    object.__setattr__(uncapped, "_space", space)
    assert uncapped.dynamics_fingerprint != HALLWAY.dynamics_fingerprint


def test_get_maze():
    assert get_maze("Hallway") is HALLWAY
    assert get_maze("SPIRAL") is SPIRAL
    assert get_maze(ROOMS) is ROOMS
    with pytest.raises(ValueError, match="hallway"):
        get_maze("nope")
    with pytest.raises(ValueError):
        get_maze(3)


@pytest.mark.parametrize("maze", [HALLWAY, ROOMS, SPIRAL], ids=lambda m: m.name)
def test_sample_free_returns_free_points(maze):
    points = maze.sample_free(np.random.default_rng(1), 5000)
    assert points.shape == (5000, 2)
    assert np.all((points > 0) & (points < 1))
    assert point_segment_distance(points, maze.segments).min() > maze.radius
    assert len(np.unique(points, axis=0)) == 5000
    # uniform over free space: both halves of the square get points
    assert 0.3 < np.mean(points[:, 0] < 0.5) < 0.7


def test_sample_free_sizes():
    rng = np.random.default_rng(0)
    assert HALLWAY.sample_free(rng, 0).shape == (0, 2)
    with pytest.raises(ValueError):
        HALLWAY.sample_free(rng, -1)
    a = HALLWAY.sample_free(np.random.default_rng(5), 10)
    b = HALLWAY.sample_free(np.random.default_rng(5), 10)
    np.testing.assert_array_equal(a, b)


def test_is_free_and_wall_distance():
    pts = np.array([[0.1, 0.5], [0.25, 0.5], [0.25 + 0.0085, 0.5], [0.25 + 0.0095, 0.5]])
    assert HALLWAY.is_free(pts).tolist() == [True, False, False, True]
    np.testing.assert_allclose(HALLWAY.wall_distance(pts[:1]), [0.1])
