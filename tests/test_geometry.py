import numpy as np
import pytest

from pclast_lite import HALLWAY, GeodesicOracle, Maze
from pclast_lite.envs.geometry import RECENT_ANSWERS
from pclast_lite.envs.observation import position_to_pixel

OPEN = Maze(walls=[], name="open")
GRID_ERROR = 0.02
DOOR_LOW = 0.80 + HALLWAY.radius  # lowest y at which the mass passes the wall x = 0.25


@pytest.fixture(scope="module")
def open_oracle():
    return GeodesicOracle(OPEN)


@pytest.fixture(scope="module")
def hallway_oracle():
    return GeodesicOracle(HALLWAY)


def test_open_geodesic_is_euclidean(open_oracle):
    rng = np.random.default_rng(0)
    a, b = OPEN.sample_free(rng, 300), OPEN.sample_free(rng, 300)
    distance = open_oracle.distance(a, b)
    assert distance.shape == (300,)
    np.testing.assert_allclose(distance, np.linalg.norm(a - b, axis=1), atol=GRID_ERROR)


# Exact geodesic (0.1, 0.5) -> (0.3, 0.5) in HALLWAY, computed by hand: tangent from the start to
# the wall's end cap (circle at (0.25, 0.8), radius 0.009), arc over the top, tangent to the goal.
EXACT_DETOUR = 0.66242


def _detour(hallway_oracle):
    door = np.array([0.25, DOOR_LOW])
    bound = np.linalg.norm(np.array([0.1, 0.5]) - door) + np.linalg.norm(door - [0.3, 0.5])
    distance = hallway_oracle.distance(np.array([[0.1, 0.5]]), np.array([[0.3, 0.5]]))[0]
    return bound, distance


def test_hallway_detour_through_door(hallway_oracle):
    bound, distance = _detour(hallway_oracle)
    assert distance > 3 * 0.2
    assert distance >= bound - GRID_ERROR


def test_hallway_detour_not_much_longer_than_exact(hallway_oracle):
    bound, distance = _detour(hallway_oracle)
    assert distance <= bound + 0.05
    assert distance == pytest.approx(EXACT_DETOUR, abs=GRID_ERROR)


def test_open_distance_field_is_euclidean(open_oracle):
    source = np.array([0.105, 0.105])
    field = open_oracle.distance_field(source)
    target = np.array([0.905, 0.505])  # cell centre at row 49, col 90
    assert field[49, 90] == pytest.approx(np.linalg.norm(target - source), abs=GRID_ERROR)


def test_hallway_straight_line_where_clear(hallway_oracle):
    a, b = np.array([[0.05, 0.1]]), np.array([[0.2, 0.9]])
    np.testing.assert_allclose(hallway_oracle.distance(a, b), np.linalg.norm(a - b, axis=1))
    # the second door (x = 0.5, y in (0.2, 0.3)) is a short detour
    a, b = np.array([[0.45, 0.25]]), np.array([[0.55, 0.25]])
    np.testing.assert_allclose(hallway_oracle.distance(a, b), [0.1], atol=1e-12)


def test_distance_symmetric(hallway_oracle):
    rng = np.random.default_rng(1)
    a, b = HALLWAY.sample_free(rng, 200), HALLWAY.sample_free(rng, 200)
    forward, backward = hallway_oracle.distance(a, b), hallway_oracle.distance(b, a)
    np.testing.assert_allclose(forward, backward, atol=GRID_ERROR)
    assert np.all(forward >= np.linalg.norm(a - b, axis=1) - 1e-12)


def test_many_points_to_one_goal_match_one_pair_at_a_time(hallway_oracle):
    # Many starts and one goal search from the goal once; each answer is that of its own pair.
    rng = np.random.default_rng(3)
    points = HALLWAY.sample_free(rng, 300)
    goal = np.repeat(HALLWAY.sample_free(rng, 1), len(points), axis=0)
    for many, one in (
        ((points, goal), lambda i: (points[i : i + 1], goal[:1])),
        ((goal, points), lambda i: (goal[:1], points[i : i + 1])),
    ):
        batch = hallway_oracle.distance(*many)
        alone = [hallway_oracle.distance(*one(i))[0] for i in range(0, len(points), 15)]
        np.testing.assert_allclose(batch[::15], alone, rtol=1e-12, atol=1e-12)
    steps = hallway_oracle.optimal_steps(points, goal)
    alone = [
        hallway_oracle.optimal_steps(points[i : i + 1], goal[:1])[0] for i in range(0, 300, 15)
    ]
    np.testing.assert_array_equal(steps[::15], alone)


def test_distance_triangle_inequality(hallway_oracle):
    rng = np.random.default_rng(2)
    a, b, c = (HALLWAY.sample_free(rng, 100) for _ in range(3))
    ab, bc, ac = (hallway_oracle.distance(p, q) for p, q in ((a, b), (b, c), (a, c)))
    assert np.all(ac <= ab + bc + 2 * GRID_ERROR)


@pytest.mark.parametrize("name", ["open", "hallway"])
def test_distance_field(name, open_oracle, hallway_oracle):
    oracle = {"open": open_oracle, "hallway": hallway_oracle}[name]
    source = np.array([0.1, 0.5])
    field = oracle.distance_field(source)
    assert field.shape == (100, 100)
    np.testing.assert_array_equal(np.isinf(field).reshape(-1), ~oracle.is_node)
    row, col = (int(v[0]) for v in position_to_pixel(source))
    assert field[row, col] < 0.01
    assert np.unravel_index(np.argmin(field), field.shape) == (row, col)
    # the field agrees with distance() at a far cell centre
    target = np.array([[0.305, 0.505]])
    trow, tcol = (int(v[0]) for v in position_to_pixel(target))
    expected = oracle.distance(source[None], target)[0]
    assert field[trow, tcol] == pytest.approx(expected, abs=GRID_ERROR)


def test_is_node_matches_wall_radius(hallway_oracle):
    # column of x = 0.245 (centre 0.245, 0.005 from the wall line) is not a node at y = 0.5
    assert not hallway_oracle.is_node[49 * 100 + 24]
    assert hallway_oracle.is_node[49 * 100 + 20]
    assert hallway_oracle.is_node.sum() < 10000


def test_optimal_steps_open(open_oracle):
    a = np.array([[0.3, 0.3], [0.3, 0.3], [0.1, 0.5], [0.1, 0.1], [0.1, 0.1]])
    b = np.array([[0.3, 0.3], [0.5, 0.45], [0.3, 0.7], [0.9, 0.1], [0.9, 0.9]])
    steps = open_oracle.optimal_steps(a, b)
    assert steps.dtype == np.int64
    assert steps[:3].tolist() == [0, 1, 1]
    assert 3 <= steps[3] <= 5
    assert 3 <= steps[4] <= 5
    assert open_oracle.optimal_steps(np.array([0.1, 0.1]), np.array([0.35, 0.1]))[0] == 2


def test_optimal_steps_through_wall(hallway_oracle):
    a, b = np.array([[0.1, 0.5]]), np.array([[0.3, 0.5]])
    assert np.max(np.abs(a - b)) <= 0.2  # one step if the wall were not there
    steps = hallway_oracle.optimal_steps(a, b)[0]
    # Linf path via the door: >= 0.309 + 0.309 > 3 * 0.2, so 4 steps, up to one step of error
    assert 3 <= steps <= 6
    assert hallway_oracle.optimal_steps(a, a)[0] == 0
    assert hallway_oracle.optimal_steps(a, np.array([[0.2, 0.6]]))[0] == 1


@pytest.mark.parametrize(
    "bad",
    [np.array([0.5]), np.array([[0.1, 0.2, 0.3]]), np.zeros((2, 2, 2)), np.array([0.25, 0.5])],
)
def test_bad_points_raise(hallway_oracle, bad):
    good = np.array([0.1, 0.5])
    with pytest.raises(ValueError):
        hallway_oracle.distance(bad, good)
    with pytest.raises(ValueError):
        hallway_oracle.distance(good, bad)
    with pytest.raises(ValueError):
        hallway_oracle.optimal_steps(bad, good)
    with pytest.raises(ValueError):
        hallway_oracle.distance_field(bad)


def test_mismatched_shapes_raise(open_oracle):
    with pytest.raises(ValueError, match="same shape"):
        open_oracle.distance(np.array([[0.1, 0.5], [0.2, 0.5]]), np.array([[0.3, 0.5]]))
    with pytest.raises(ValueError, match="same shape"):
        open_oracle.optimal_steps(np.array([[0.1, 0.5], [0.2, 0.5]]), np.array([[0.3, 0.5]]))


def test_distance_limit_keeps_near_distances_exact(hallway_oracle):
    rng = np.random.default_rng(3)
    a = HALLWAY.sample_free(rng, 400)
    b = a + rng.uniform(-0.3, 0.3, a.shape)
    free = HALLWAY.is_free(b)
    a, b = a[free], b[free]
    exact = hallway_oracle.distance(a, b)
    limited = hallway_oracle.distance(a, b, limit=0.2)
    near = exact <= 0.2
    assert 50 < near.sum() < len(a)  # both kinds of pair are present
    np.testing.assert_array_equal(limited[near], exact[near])
    assert np.all(limited[~near] > 0.2)
    assert np.isinf(limited[~near]).any()  # the searches did stop early


@pytest.mark.parametrize("limit", [0.0, -1.0, float("nan")])
def test_distance_bad_limit_raises(hallway_oracle, limit):
    with pytest.raises(ValueError, match="limit must be a positive distance"):
        hallway_oracle.distance(np.array([0.1, 0.5]), np.array([0.2, 0.5]), limit=limit)


def test_a_repeated_distance_question_is_answered_from_memory():
    oracle = GeodesicOracle("hallway")
    rng = np.random.default_rng(0)
    a, b = HALLWAY.sample_free(rng, 50), HALLWAY.sample_free(rng, 50)
    first = oracle.distance(a, b)
    assert oracle.distance(a.copy(), b.copy()) is first  # the same bytes: no new search
    assert not first.flags.writeable  # a caller cannot change the kept answer
    np.testing.assert_array_equal(first, GeodesicOracle("hallway").distance(a, b))
    assert oracle.distance(b, a) is not first  # another question is searched
    np.testing.assert_allclose(oracle.distance(b, a), first)
    limited = oracle.distance(a, b, limit=0.3)
    near = np.isfinite(limited)
    assert limited is not first and near.any() and not near.all()
    np.testing.assert_allclose(limited[near], first[near])
    for _ in range(RECENT_ANSWERS + 1):
        oracle.distance(HALLWAY.sample_free(rng, 50), b)
    assert len(oracle._recent) == RECENT_ANSWERS


@pytest.mark.parametrize("name", ["hallway", "rooms", "spiral"])
def test_a_move_is_clear_exactly_when_every_wall_is_farther_than_the_radius(name):
    # The graphs test each move against the walls its box touches only; the rule they stand
    # for is the distance to every wall. Moves up to a step long from every free cell.
    from pclast_lite import get_maze
    from pclast_lite.envs.geometry import offset_pairs, segment_clearance

    oracle = GeodesicOracle(get_maze(name))
    blocked = 0
    for dr, dc in [(0, 1), (1, -1), (3, 2), (7, -12), (20, 20), (20, -20), (0, 20), (13, 5)]:
        src, dst = offset_pairs(dr, dc, oracle.is_node)
        p, q = oracle.centres[src], oracle.centres[dst]
        every_wall = segment_clearance(p, q, oracle._walls) > oracle.maze.radius
        assert np.array_equal(oracle._clear(src, dst), every_wall), (dr, dc)
        blocked += int((~every_wall).sum())
    assert blocked > 1000  # the long moves cross walls: the rule is exercised both ways
