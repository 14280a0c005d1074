"""Abstraction levels: transition counts, the nucleus filter, Dijkstra next hops, n-level."""

import networkx as nx
import numpy as np
import pytest

from pclast_lite.core.config.planning import AbstractionConfig, PlannerConfig
from pclast_lite.planning.hierarchy import (
    AbstractLevel,
    Hierarchy,
    build_hierarchy,
    build_level,
    nucleus_edges,
    transition_counts,
    waypoint_seconds,
)


def test_transition_counts_skip_self_transitions():
    counts = transition_counts(np.array([0, 0, 1, 1, 2, 1, 0]), 3)
    expected = np.zeros((3, 3), dtype=np.int64)
    expected[0, 1] = expected[1, 2] = expected[2, 1] = expected[1, 0] = 1
    np.testing.assert_array_equal(counts, expected)


@pytest.mark.parametrize(
    ("labels", "k", "match"),
    [
        (np.array([0]), 2, "at least 2"),
        (np.array([0, 3]), 3, r"\[0, 3\)"),
        (np.zeros((2, 2)), 2, "1-d"),
    ],
)
def test_transition_counts_reject_bad_labels(labels, k, match):
    with pytest.raises(ValueError, match=match):
        transition_counts(labels, k)


def test_nucleus_keeps_smallest_prefix_reaching_the_mass():
    # Row 0: shares 0.5, 0.3, 0.15, 0.05 -> 0.5 + 0.3 = 0.8 < 0.9, + 0.15 = 0.95 >= 0.9: keep 3.
    # Row 1: one target holding 95 % -> keep 1. Row 2: shares 0.45, 0.45, 0.1 -> the first two
    # reach 0.9 exactly, so keep 2. Row 3: no outgoing transitions -> no edges. Row 4: one edge.
    counts = np.array(
        [
            [7, 50, 30, 15, 5],
            [0, 0, 95, 5, 0],
            [45, 45, 0, 0, 10],
            [0, 0, 0, 0, 0],
            [0, 0, 0, 1, 0],
        ]
    )
    edges = {(i, j): p for i, j, p in nucleus_edges(counts, 0.9)}
    assert set(edges) == {(0, 1), (0, 2), (0, 3), (1, 2), (2, 0), (2, 1), (4, 3)}
    assert edges[(0, 1)] == pytest.approx(0.5)
    assert edges[(0, 3)] == pytest.approx(0.15)
    assert edges[(1, 2)] == pytest.approx(0.95)
    assert edges[(4, 3)] == pytest.approx(1.0)


def test_nucleus_mass_one_keeps_every_edge():
    counts = np.array([[0, 1, 99], [3, 0, 0], [1, 1, 0]])
    assert len(nucleus_edges(counts, 1.0)) == 5


@pytest.mark.parametrize("mass", [0.0, 1.5])
def test_nucleus_rejects_bad_mass(mass):
    with pytest.raises(ValueError, match=r"mass must be in \(0, 1\]"):
        nucleus_edges(np.ones((2, 2)), mass)


def test_nucleus_rejects_non_square_tables():
    with pytest.raises(ValueError, match="square"):
        nucleus_edges(np.ones((2, 3)))


def _line_level(k: int, weights: dict | None = None) -> AbstractLevel:
    """Clusters at x = 0, 1, .., k-1 on a line graph (both directions)."""
    centroids = np.stack([np.arange(k, dtype=float), np.zeros(k)], axis=1)
    graph = nx.DiGraph()
    graph.add_nodes_from(range(k))
    for i in range(k - 1):
        for a, b in ((i, i + 1), (i + 1, i)):
            graph.add_edge(a, b, weight=(weights or {}).get((a, b), 1.0))
    return AbstractLevel(centroids, graph)


def test_next_hop_follows_the_weighted_shortest_path():
    # A square 0-1-2-3-0 with a shortcut: 0 -> 3 directly costs 10, 0 -> 1 -> 2 -> 3 costs 3.
    graph = nx.DiGraph()
    for a, b, w in [(0, 1, 1), (1, 2, 1), (2, 3, 1), (0, 3, 10), (3, 0, 1)]:
        graph.add_edge(a, b, weight=w)
    level = AbstractLevel(np.eye(4), graph)
    assert level.next_hop(0, 3) == 1
    assert level.next_hop(3, 2) == 0
    assert level.next_hop(2, 2) == 2


def test_next_hop_is_none_without_a_path():
    graph = nx.DiGraph()
    graph.add_nodes_from(range(3))
    graph.add_edge(0, 1, weight=1.0)
    assert AbstractLevel(np.eye(3), graph).next_hop(1, 0) is None


def test_waypoint_is_next_centroid_or_the_target():
    level = _line_level(5)
    current, target = np.array([0.1, 0.0]), np.array([3.8, 0.2])
    waypoint, node = level.waypoint(current, target)
    assert node == 1
    np.testing.assert_array_equal(waypoint, [1.0, 0.0])
    # Same cluster: the target itself, not the centroid.
    waypoint, node = level.waypoint(np.array([3.6, 0.0]), target)
    assert node == 4
    np.testing.assert_array_equal(waypoint, target)


def test_waypoint_falls_back_to_target_when_cut_off():
    graph = nx.DiGraph()
    graph.add_nodes_from(range(2))
    level = AbstractLevel(np.array([[0.0], [1.0]]), graph)
    waypoint, node = level.waypoint(np.array([0.0]), np.array([0.9]))
    assert node == 1
    np.testing.assert_array_equal(waypoint, [0.9])


def test_assign_checks_the_dimension():
    with pytest.raises(ValueError, match="2 columns"):
        _line_level(3).assign(np.zeros((4, 3)))


def test_n_level_refines_from_the_coarsest_level():
    # Fine: 8 clusters on a line at x = 0..7. Coarse: 2 clusters at x = 1.5 and 5.5.
    fine = _line_level(8)
    coarse = AbstractLevel(np.array([[1.5, 0.0], [5.5, 0.0]]), _line_level(2).graph)
    hierarchy = Hierarchy([fine, coarse])
    current, goal = np.array([0.0, 0.0]), np.array([7.0, 0.0])
    # n = 1: the goal. n = 2: the next fine cluster towards the goal, x = 1.
    np.testing.assert_array_equal(hierarchy.waypoint(current, goal, 1), goal)
    np.testing.assert_array_equal(hierarchy.waypoint(current, goal, 2), [1.0, 0.0])
    # n = 3: coarse waypoint x = 5.5 (fine cluster 5 or 6), then the fine next hop: x = 1.
    np.testing.assert_array_equal(hierarchy.waypoint(current, goal, 3), [1.0, 0.0])
    # From x = 4 the agent is in the goal's coarse cluster (5.5), so the coarse level hands the
    # goal down and the fine level hops from cluster 4 to 5.
    np.testing.assert_array_equal(hierarchy.waypoint(np.array([4.0, 0.0]), goal, 3), [5.0, 0.0])
    # Inside the goal's coarse and fine clusters: the goal.
    np.testing.assert_array_equal(hierarchy.waypoint(np.array([6.9, 0.0]), goal, 3), goal)


def test_n_level_only_searches_a_few_hops_per_level():
    # On a 64-node line the flat search from 0 to 63 expands ~64 nodes; with a coarse level the
    # fine search only goes to the coarse waypoint's cluster.
    fine = _line_level(64)
    coarse_centres = np.stack([np.arange(4, 64, 8, dtype=float), np.zeros(8)], axis=1)
    coarse = AbstractLevel(coarse_centres, _line_level(8).graph)
    hierarchy = Hierarchy([fine, coarse])
    visited = []
    original = fine.next_hop

    def spy(source, target, table=False):
        visited.append((source, target))
        return original(source, target, table)

    fine.next_hop = spy
    hierarchy.waypoint(np.array([0.0, 0.0]), np.array([63.0, 0.0]), 3)
    assert visited == [(0, 12)]


def test_n_level_rejects_too_many_levels():
    with pytest.raises(ValueError, match=r"n must be in \[1, 2\]"):
        Hierarchy([_line_level(3)]).waypoint(np.zeros(2), np.ones(2), 3)


def test_build_level_on_a_walk_along_a_line():
    # A walk back and forth along x in [0, 1]: clusters are intervals, edges join neighbours.
    rng = np.random.default_rng(0)
    x = np.clip(np.cumsum(rng.uniform(-0.05, 0.05, 20000)) % 2.0, 0, 2)
    x = np.where(x > 1, 2 - x, x)
    walk = np.stack([x, np.zeros_like(x)], axis=1)
    level, labels = build_level(walk, 5, seed=0)
    assert labels.shape == (len(walk),)
    order = np.argsort(level.centroids[:, 0])
    rank = {int(node): r for r, node in enumerate(order)}
    for a, b in level.graph.edges:
        assert abs(rank[a] - rank[b]) == 1
    assert nx.is_strongly_connected(level.graph)


def test_build_hierarchy_levels_follow_the_config():
    rng = np.random.default_rng(1)
    walk = np.cumsum(rng.normal(0, 0.05, (5000, 2)), axis=0)
    hierarchy = build_hierarchy(walk, AbstractionConfig(clusters=(12, 6, 3)))
    assert [level.k for level in hierarchy.levels] == [12, 6, 3]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"clusters": (4, 8)}, "strictly decreasing"),
        ({"clusters": ()}, "non-empty tuple"),
        ({"clusters": [8, 4]}, "tuple of int"),
        ({"nucleus": True}, "nucleus"),
        ({"clusters": (8, 1)}, "ints >= 2"),
        ({"nucleus": 0.0}, "nucleus"),
    ],
)
def test_abstraction_config_validates(kwargs, match):
    with pytest.raises(ValueError, match=match):
        AbstractionConfig(**kwargs)


def test_waypoint_seconds_times_every_pair():
    hierarchy = Hierarchy([_line_level(16)])
    currents = np.stack([np.arange(5, dtype=float), np.zeros(5)], axis=1)
    seconds = waypoint_seconds(hierarchy, currents, currents[::-1], 2)
    assert seconds.shape == (5,)
    assert np.all(seconds > 0)
    with pytest.raises(ValueError, match="must match"):
        waypoint_seconds(hierarchy, currents, currents[:2], 2)


def test_path_is_the_weighted_shortest_path_or_none():
    level = _line_level(4, weights={(1, 2): 5.0})
    assert level.path(0, 3) == [0, 1, 2, 3]
    assert level.path(2, 2) == [2]
    level.graph.remove_edge(1, 2)
    assert level.path(0, 3) is None


def test_next_hop_tables_give_dijkstras_answers():
    rng = np.random.default_rng(3)
    for _ in range(5):
        k = 25
        graph = nx.gnp_random_graph(k, 0.15, seed=int(rng.integers(1 << 30)), directed=True)
        for a, b in graph.edges:
            graph.edges[a, b]["weight"] = float(rng.uniform(0.1, 1.0))
        level = AbstractLevel(rng.normal(size=(k, 3)), graph)
        for i in range(k):
            for j in range(k):
                assert level.next_hop(i, j, table=True) == level.next_hop(i, j), (i, j)


def _walk_hierarchy():
    """Levels over a walk along a U-shaped corridor, in 'ψ' coordinates that are positions."""
    down = np.column_stack([np.zeros(200), np.linspace(1, 0, 200)])
    across = np.column_stack([np.linspace(0, 1, 200), np.zeros(200)])
    up = np.column_stack([np.ones(200), np.linspace(0, 1, 200)])
    walk = np.concatenate([down, across, up, up[::-1], across[::-1], down[::-1]])
    return walk, build_hierarchy(walk, AbstractionConfig(clusters=(24, 6, 3, 2)))


def test_corridor_refinement_stays_on_the_finest_shortest_path():
    walk, hierarchy = _walk_hierarchy()
    finest = hierarchy.levels[0]
    corridor = PlannerConfig(refinement="corridor")
    rng = np.random.default_rng(0)
    for _ in range(200):
        current, target = walk[rng.integers(len(walk), size=2)]
        c, c_star = finest.assign(np.stack([current, target]))
        path = finest.path(int(c), int(c_star))
        for n in (2, 3, 4, 5):
            waypoint = hierarchy.waypoint(current, target, n, corridor)
            if c == c_star:
                np.testing.assert_array_equal(waypoint, target)
            else:  # the next node of the finest level's own shortest path, whatever n is
                np.testing.assert_array_equal(waypoint, finest.centroids[path[1]])


def test_corridor_skips_a_coarse_level_whose_graph_is_cut():
    # Cut every coarse level's graph (no edges at all): the corridor must still follow the
    # finest level's shortest path instead of giving up and returning the target.
    walk, hierarchy = _walk_hierarchy()
    finest = hierarchy.levels[0]
    for level in hierarchy.levels[1:]:
        level.graph.remove_edges_from(list(level.graph.edges))
    corridor = PlannerConfig(refinement="corridor")
    rng = np.random.default_rng(1)
    checked = 0
    for _ in range(100):
        current, target = walk[rng.integers(len(walk), size=2)]
        c, c_star = finest.assign(np.stack([current, target]))
        if c == c_star:
            continue
        path = finest.path(int(c), int(c_star))
        for n in (3, 5):
            waypoint = hierarchy.waypoint(current, target, n, corridor)
            np.testing.assert_array_equal(waypoint, finest.centroids[path[1]])
        checked += 1
    assert checked > 50
    # With the finest graph cut too, the low-level planner heads for the target itself.
    finest.graph.remove_edges_from(list(finest.graph.edges))
    current, target = walk[0], walk[-300]
    np.testing.assert_array_equal(hierarchy.waypoint(current, target, 5, corridor), target)


def test_paper_refinement_can_send_the_agent_off_the_shortest_path():
    # A random walk in an open square: a coarse cluster's centroid lies inside it, off the
    # straight line between two places near its edge.
    steps = np.random.default_rng(1).uniform(-0.03, 0.03, (30_000, 2))
    walk = np.abs(np.cumsum(steps, axis=0) % 2.0)
    walk = np.where(walk > 1, 2 - walk, walk)
    hierarchy = build_hierarchy(walk, AbstractionConfig(clusters=(36, 4, 3, 2)))
    finest = hierarchy.levels[0]
    rng = np.random.default_rng(0)
    off_path = 0
    for _ in range(200):
        current, target = walk[rng.integers(len(walk), size=2)]
        c, c_star = finest.assign(np.stack([current, target]))
        if c == c_star:
            continue
        path = finest.path(int(c), int(c_star))
        waypoint = hierarchy.waypoint(current, target, 5, PlannerConfig.paper())
        off_path += int(finest.assign(waypoint[None])[0] not in path)
    assert off_path > 0  # the detours the corridor removes


def test_state_waypoints_are_states_of_the_walk():
    walk, hierarchy = _walk_hierarchy()
    for level in hierarchy.levels:
        distances = ((level.representatives[:, None] - walk[None]) ** 2).sum(axis=2).min(axis=1)
        assert np.all(distances == 0)
        assert np.all(level.assign(level.representatives) == np.arange(level.k))
    assert [len(p) for p in hierarchy.parents] == [24, 6, 3]


def test_mapped_walk_maps_each_pixel_once_and_equals_the_state_by_state_map(tiny_model):
    import pclast_lite as pl
    from pclast_lite.planning.hierarchy import mapped_walk

    walk = pl.collect("hallway", 3000, 0)
    direct = tiny_model.map_latents(tiny_model.encode_positions(walk.states))
    mapped = mapped_walk(tiny_model, walk)
    assert mapped.shape == (len(walk.states), tiny_model.config.map_dim)
    np.testing.assert_array_equal(mapped, direct)
    # the walk revisits pixels, so the shortcut has work to skip
    assert len(np.unique(pl.position_to_index(walk.states))) < 0.7 * len(walk.states)
