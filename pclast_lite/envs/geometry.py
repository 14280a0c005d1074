"""Geodesic ground truth: shortest free-space distances and optimal step counts (beyond the paper).

The paper judges clusters and plans by eye; we measure them against the maze's true geometry.
The free space is discretised on the observation grid (100x100 cells of side 0.01):

* a **node** is a cell whose centre is free (farther than the wall radius from every wall);
* two nodes at most 3 cells apart in each coordinate (offsets such as (1, 0), (1, 1), (2, 1),
  (3, 1), (3, 2): 32 directions) are joined by an edge of their centre distance when the
  straight move between the centres keeps clear of every wall. With 32 directions a shortest
  grid path is at most 1/cos(9.2°) − 1 ≈ 1.3 % longer than the straight line it follows (an
  8-connected grid would be up to 8 % longer);
* a position is **anchored** to the nearest node in its 5x5 neighbourhood that it can see
  without crossing a wall's centre line.

The geodesic distance between two positions is their straight-line distance when the straight
move is clear, else link + Dijkstra distance between anchors + link. In open space the grid
error is at most 1.3 %; around the end of a wall paths must pass through cell centres that keep
clear of the rounded wall end, which adds about 0.02 per wall end passed (measured by hand:
Hallway (0.2, 0.5) → (0.3, 0.5) is 0.634 long, the oracle says 0.657; Rooms (0.3, 0.38) →
(0.3, 0.42) is 0.230, the oracle says 0.249). :meth:`GeodesicOracle.optimal_steps` counts
the fewest environment steps (each a straight, clear move of at most 0.2 per coordinate),
by breadth-first search over node centres; it is exact up to one step.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from pclast_lite.envs.maze import MAX_ACTION, Maze, get_maze
from pclast_lite.envs.observation import GRID_SIZE, pixel_center, position_to_pixel

_CHUNK = 512

_GRID_OFFSETS = tuple(
    (dr, dc)
    for dr in range(0, 4)
    for dc in range(-3, 4)
    if (dr > 0 or dc > 0) and math.gcd(dr, abs(dc)) == 1
)
"""Half of the 32 primitive grid directions within 3 cells; edges are added both ways."""


def _cross(ox: np.ndarray, oy: np.ndarray, ax: np.ndarray, ay: np.ndarray) -> np.ndarray:
    return ox * ay - oy * ax


def segments_intersect(p: np.ndarray, q: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """True where segment ``p[i]-q[i]`` properly intersects or touches any wall centre line."""
    p = np.asarray(p, dtype=np.float64).reshape(-1, 1, 2)
    q = np.asarray(q, dtype=np.float64).reshape(-1, 1, 2)
    walls = np.asarray(walls, dtype=np.float64).reshape(1, -1, 4)
    if walls.shape[1] == 0:
        return np.zeros(p.shape[0], dtype=bool)
    a, b = walls[..., :2], walls[..., 2:]
    d1 = _cross(*(b - a).transpose(2, 0, 1), *(p - a).transpose(2, 0, 1))
    d2 = _cross(*(b - a).transpose(2, 0, 1), *(q - a).transpose(2, 0, 1))
    d3 = _cross(*(q - p).transpose(2, 0, 1), *(a - p).transpose(2, 0, 1))
    d4 = _cross(*(q - p).transpose(2, 0, 1), *(b - p).transpose(2, 0, 1))
    return np.any((d1 * d2 <= 0) & (d3 * d4 <= 0), axis=1)


def _point_segment_distance(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(np.sum((x - a) * ab, axis=-1) / np.maximum(np.sum(ab * ab, axis=-1), 1e-300), 0, 1)
    return np.linalg.norm(x - (a + t[..., None] * ab), axis=-1)


def segment_clearance(p: np.ndarray, q: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """Smallest distance between segment ``p[i]-q[i]`` and any wall centre line (inf if none)."""
    p = np.asarray(p, dtype=np.float64).reshape(-1, 1, 2)
    q = np.asarray(q, dtype=np.float64).reshape(-1, 1, 2)
    walls = np.asarray(walls, dtype=np.float64).reshape(1, -1, 4)
    if walls.shape[1] == 0:
        return np.full(p.shape[0], np.inf)
    a, b = walls[..., :2], walls[..., 2:]
    dist = np.minimum.reduce(
        [
            _point_segment_distance(p, a, b),
            _point_segment_distance(q, a, b),
            _point_segment_distance(a, p, q),
            _point_segment_distance(b, p, q),
        ]
    )
    hits = segments_intersect(p, q, walls[0])
    return np.where(hits, 0.0, np.min(dist, axis=1))


def offset_pairs(dr: int, dc: int, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flat indices of every pair (cell, cell + (dr, dc)) with both cells inside the grid and in
    the boolean mask ``cells`` ``(10000,)``."""
    rows, cols = np.divmod(np.arange(GRID_SIZE * GRID_SIZE), GRID_SIZE)
    r2, c2 = rows + dr, cols + dc
    inside = (r2 >= 0) & (r2 < GRID_SIZE) & (c2 >= 0) & (c2 < GRID_SIZE)
    src = np.flatnonzero(inside & cells)
    dst = r2[src] * GRID_SIZE + c2[src]
    keep = cells[dst]
    return src[keep], dst[keep]


def symmetric_graph(src: np.ndarray, dst: np.ndarray, weight: np.ndarray) -> csr_matrix:
    """The undirected grid graph with an edge ``src[i] – dst[i]`` of ``weight[i]`` each way."""
    n = GRID_SIZE * GRID_SIZE
    return csr_matrix(
        (
            np.concatenate([weight, weight]),
            (np.concatenate([src, dst]), np.concatenate([dst, src])),
        ),
        shape=(n, n),
    )


@dataclass(frozen=True, eq=False)
class GoalTree:
    """Every node's shortest grid path to one goal (one Dijkstra search from the goal).

    Built by :meth:`GeodesicOracle.goal_tree`; :meth:`path` follows it from any free position
    and :meth:`reach` finds how far along that path one straight action can go.
    """

    oracle: GeodesicOracle
    """The maze's oracle (its grid, anchors and walls)."""
    goal: np.ndarray
    """The goal position ``(2,)``."""
    goal_node: int
    """The goal's anchor node, where every grid path ends."""
    predecessors: np.ndarray
    """Each node's next node towards :attr:`goal_node` (``-9999`` where there is none)."""

    def path(self, point: np.ndarray) -> np.ndarray:
        """The shortest path ``(m, 2)`` from the free ``point``: the point, the node centres
        of the grid path, the goal."""
        node = int(self.oracle.anchor(point)[0][0])
        nodes = [node]
        while self.predecessors[nodes[-1]] >= 0:
            nodes.append(int(self.predecessors[nodes[-1]]))
        if nodes[-1] != self.goal_node:
            raise ValueError(f"no free path leads from {tuple(np.ravel(point))} to the goal")
        start = np.asarray(point, dtype=np.float64).reshape(1, 2)
        return np.concatenate([start, self.oracle.centres[nodes], self.goal[None]])

    def reach(self, point: np.ndarray) -> np.ndarray:
        """The farthest point of :meth:`path` that one action from ``point`` reaches: the goal
        itself when it is in reach; at least the first grid node."""
        path = self.path(point)
        start = path[:1]
        if self.oracle.one_step(start, self.goal[None])[0]:
            return self.goal.copy()
        ahead = path[1:]
        ok = self.oracle.one_step(np.repeat(start, len(ahead), axis=0), ahead)
        # Stop at the first miss, so that the chosen point never skips past a wall end the path
        # turns around. The anchor is seen without crossing a wall but may be closer to one than
        # the agent's radius: then it is still the target, and the maze stops the move short.
        misses = np.flatnonzero(~ok)
        last = (misses[0] if len(misses) else len(ahead)) - 1
        return ahead[max(last, 0)].copy()


RECENT_ANSWERS = 4
"""How many :meth:`GeodesicOracle.distance` answers an oracle keeps."""


class GeodesicOracle:
    """Shortest free-space distances and step counts in one maze; see the module docstring."""

    def __init__(self, maze: Maze | str) -> None:
        """Build the free-space grid graph of ``maze`` (see the module docstring)."""
        self.maze = get_maze(maze)
        rows, cols = np.divmod(np.arange(GRID_SIZE * GRID_SIZE), GRID_SIZE)
        self.centres = pixel_center(rows, cols)
        """Centre of every cell, indexed like the observation's flat pixel index."""
        self.is_node = self.maze.wall_distance(self.centres) > self.maze.radius
        """Whether each cell's centre is free, shape ``(10000,)``."""
        self._walls = self.maze.interior_segments
        self.graph = self._grid_graph()
        """Sparse weighted adjacency of the 32-direction grid (CSR, 10000x10000)."""
        self._recent: dict[bytes, np.ndarray] = {}

    def _offset_pairs(self, dr: int, dc: int) -> tuple[np.ndarray, np.ndarray]:
        return offset_pairs(dr, dc, self.is_node)

    def _clear(self, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
        p, q = self.centres[src], self.centres[dst]
        r = self.maze.radius
        walls = self._walls
        clear = np.ones(len(src), dtype=bool)
        if len(walls) == 0:
            return clear
        # Most moves are nowhere near a wall: a bounding-box test skips the exact distance there.
        lo, hi = np.minimum(p, q)[:, None, :], np.maximum(p, q)[:, None, :]
        wall_lo = np.minimum(walls[:, :2], walls[:, 2:])[None] - r
        wall_hi = np.maximum(walls[:, :2], walls[:, 2:])[None] + r
        near = np.all((lo <= wall_hi) & (hi >= wall_lo), axis=2)
        # Wall by wall, and only where the move is still clear: a move's exact distance is
        # computed to the one or two walls its box touches instead of to every wall, which
        # halves the step graph's build (the same graph: a farther wall is more than r away).
        for w in range(len(walls)):
            rows = np.flatnonzero(near[:, w] & clear)
            clear[rows] = segment_clearance(p[rows], q[rows], walls[w : w + 1]) > r
        return clear

    def _grid_graph(self) -> csr_matrix:
        srcs, dsts = [], []
        for dr, dc in _GRID_OFFSETS:
            src, dst = self._offset_pairs(dr, dc)
            keep = self._clear(src, dst)
            srcs.append(src[keep])
            dsts.append(dst[keep])
        src, dst = np.concatenate(srcs), np.concatenate(dsts)
        weight = np.linalg.norm(self.centres[src] - self.centres[dst], axis=1)
        return symmetric_graph(src, dst, weight)

    @cached_property
    def step_graph(self) -> csr_matrix:
        """Unweighted graph joining node centres one environment step apart (built on first use)."""
        reach = round(MAX_ACTION * GRID_SIZE)
        srcs, dsts = [], []
        for dr in range(0, reach + 1):
            for dc in range(-reach, reach + 1):
                if dr == 0 and dc <= 0:
                    continue
                src, dst = self._offset_pairs(dr, dc)
                keep = self._clear(src, dst)
                srcs.append(src[keep])
                dsts.append(dst[keep])
        src, dst = np.concatenate(srcs), np.concatenate(dsts)
        return symmetric_graph(src, dst, np.ones(len(src)))

    def _check_points(self, points: np.ndarray, what: str) -> np.ndarray:
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim == 1:
            pts = pts.reshape(1, -1)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"{what} must have shape (2,) or (n, 2); got {np.shape(points)}")
        free = self.maze.is_free(pts)
        if not np.all(free):
            bad = pts[np.flatnonzero(~free)[0]]
            raise ValueError(f"{what} contains {tuple(bad.tolist())}, which is not a free position")
        return pts

    def anchor(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Node index and link length of each free position ``(n, 2)``."""
        pts = self._check_points(points, "points")
        rows, cols = position_to_pixel(pts)
        best = np.full(len(pts), -1)
        best_len = np.full(len(pts), np.inf)
        for dr in range(-2, 3):
            for dc in range(-2, 3):
                r, c = rows + dr, cols + dc
                inside = (r >= 0) & (r < GRID_SIZE) & (c >= 0) & (c < GRID_SIZE)
                node = np.where(inside, r * GRID_SIZE + c, 0)
                length = np.linalg.norm(self.centres[node] - pts, axis=1)
                ok = inside & self.is_node[node] & (length < best_len)
                ok[ok] &= ~segments_intersect(pts[ok], self.centres[node[ok]], self._walls)
                best = np.where(ok, node, best)
                best_len = np.where(ok, length, best_len)
        if np.any(best < 0):
            bad = pts[np.flatnonzero(best < 0)[0]]
            raise ValueError(f"position {tuple(bad.tolist())} has no free grid cell in reach")
        return best, best_len

    def _straight(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return segment_clearance(a, b, self._walls) > self.maze.radius

    def one_step(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Whether one action moves from ``a[i]`` exactly to ``b[i]`` (both ``(n, 2)``): within
        the action box and along a straight move that keeps clear of every wall."""
        a = np.asarray(a, dtype=np.float64).reshape(-1, 2)
        b = np.asarray(b, dtype=np.float64).reshape(-1, 2)
        return (np.max(np.abs(a - b), axis=1) <= MAX_ACTION) & self._straight(a, b)

    def goal_tree(self, goal: np.ndarray) -> GoalTree:
        """Shortest grid paths from every node to the free position ``goal`` (one search)."""
        goal = self._check_points(goal, "goal")[0]
        node, _ = self.anchor(goal)
        _, predecessors = dijkstra(self.graph, indices=int(node[0]), return_predecessors=True)
        return GoalTree(self, goal, int(node[0]), predecessors)

    def distance_field(self, point: np.ndarray) -> np.ndarray:
        """Geodesic distance from ``point`` to every cell centre, image layout ``(100, 100)``.

        Cells whose centre is not free are ``inf``.
        """
        node, link = self.anchor(point)
        field = dijkstra(self.graph, indices=int(node[0])) + link[0]
        field[~self.is_node] = np.inf
        return field.reshape(GRID_SIZE, GRID_SIZE)

    def _pairwise(
        self,
        graph: csr_matrix,
        a: np.ndarray,
        b: np.ndarray,
        unweighted: bool,
        limit: float = np.inf,
    ) -> np.ndarray:
        node_a, _ = self.anchor(a)
        node_b, _ = self.anchor(b)
        # The searches are undirected, so they may start from whichever side has fewer distinct
        # cells: every free pixel to one goal is one search, not one per pixel.
        if len(np.unique(node_b)) < len(np.unique(node_a)):
            node_a, node_b = node_b, node_a
        out = np.empty(len(a))
        sources, inverse = np.unique(node_a, return_inverse=True)
        for start in range(0, len(sources), _CHUNK):
            chunk = sources[start : start + _CHUNK]
            # A finite limit (near-pair queries) stops each search there, skipping most of it.
            dist = dijkstra(
                graph, directed=False, indices=chunk, unweighted=unweighted, limit=limit
            )
            mask = (inverse >= start) & (inverse < start + len(chunk))
            out[mask] = dist[inverse[mask] - start, node_b[mask]]
        return out

    def distance(self, a: np.ndarray, b: np.ndarray, limit: float = np.inf) -> np.ndarray:
        """Geodesic distance between positions ``a[i]`` and ``b[i]``, shape ``(n,)``.

        With a finite ``limit`` every distance up to ``limit`` is exact and a longer one may
        come back as ``inf``: the grid searches stop at ``limit``, which is much faster when
        only near pairs matter.
        """
        a = self._check_points(a, "a")
        b = self._check_points(b, "b")
        if a.shape != b.shape:
            raise ValueError(f"a and b must have the same shape; got {a.shape} and {b.shape}")
        if not limit > 0:
            raise ValueError(f"limit must be a positive distance (or inf); got {limit!r}")
        # One search per source costs about 4 ms; a study that scores φ and ψ on the same pairs
        # asks twice, so the last few answers are kept (by the exact bytes of the question).
        key = hashlib.sha256(a.tobytes() + b.tobytes() + np.float64(limit).tobytes()).digest()
        if key not in self._recent:
            _, link_a = self.anchor(a)
            _, link_b = self.anchor(b)
            grid = self._pairwise(self.graph, a, b, unweighted=False, limit=limit)
            via_grid = link_a + grid + link_b
            straight = np.linalg.norm(a - b, axis=1)
            answer = np.where(self._straight(a, b), straight, np.maximum(via_grid, straight))
            answer.flags.writeable = False
            if len(self._recent) >= RECENT_ANSWERS:
                del self._recent[next(iter(self._recent))]
            self._recent[key] = answer
        return self._recent[key]

    def optimal_steps(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Fewest environment steps from ``a[i]`` to exactly ``b[i]`` (exact up to one step)."""
        a = self._check_points(a, "a")
        b = self._check_points(b, "b")
        if a.shape != b.shape:
            raise ValueError(f"a and b must have the same shape; got {a.shape} and {b.shape}")
        one_step = self.one_step(a, b)
        hops = self._pairwise(self.step_graph, a, b, unweighted=True)
        steps = np.where(one_step, 1.0, np.maximum(hops, 2.0))
        steps[np.all(a == b, axis=1)] = 0.0
        if not np.all(np.isfinite(steps)):
            raise ValueError("some goals are unreachable from their starts in this maze")
        return steps.astype(np.int64)


@lru_cache(maxsize=8)
def oracle(maze: Maze) -> GeodesicOracle:
    """The geodesic oracle of ``maze``, built once per process (the step graph takes seconds)."""
    return GeodesicOracle(maze)
