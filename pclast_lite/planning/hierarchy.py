"""Abstract transition graphs over PCLaSt states and the high-level planners over them.

* An abstraction level (paper §3.5 and Appendix "Transition Model Generation"): k-means with
  ``k`` clusters over ψ(φ(x)) of the offline walk; an edge ``c_i → c_j`` when the walk moves
  from cluster ``i`` to cluster ``j``, keeping only the *nucleus* of each cluster's outgoing
  edges (the most frequent ones whose share first reaches 90 %), which drops the spurious
  transitions that clustering errors create.
* The high-level planner (paper Algorithm 2): the clusters ``c`` of the current state and ``c*``
  of the target; if they differ, the next node on the Dijkstra shortest path from ``c`` to
  ``c*``, whose centroid is the waypoint; otherwise the target itself.
* The n-level planner (paper Algorithm 1): levels from coarsest to finest, each refining the
  previous level's waypoint, so that each Dijkstra call only spans a few hops.

Waypoints live in ψ-space: the centroids are means of ψ(φ(x)), which is what the low-level
cost ``‖ψ(ŝ_t) − s̄*‖²`` compares against.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field
from functools import cached_property

import networkx as nx
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path

from pclast_lite.core.config.base import expect_type
from pclast_lite.core.config.planning import AbstractionConfig, PlannerConfig
from pclast_lite.data.maze import TransitionDataset
from pclast_lite.envs.observation import position_to_index
from pclast_lite.evaluation.metrics import kmeans
from pclast_lite.representation.networks import PclastModel


def transition_counts(labels: np.ndarray, k: int) -> np.ndarray:
    """``counts[i, j]`` = number of walk steps from cluster ``i`` to a different cluster ``j``.

    ``labels`` are the clusters of the walk's consecutive states ``(n + 1,)``; steps that stay
    in their cluster are not transitions of the abstract graph and are not counted.
    """
    labels = np.asarray(labels)
    if labels.ndim != 1 or len(labels) < 2:
        raise ValueError(f"labels must be a 1-d walk of at least 2 states; got {labels.shape}")
    if labels.min() < 0 or labels.max() >= k:
        raise ValueError(f"labels must lie in [0, {k}); got [{labels.min()}, {labels.max()}]")
    counts = np.zeros((k, k), dtype=np.int64)
    np.add.at(counts, (labels[:-1], labels[1:]), 1)
    np.fill_diagonal(counts, 0)
    return counts


def nucleus_edges(counts: np.ndarray, mass: float = 0.9) -> list[tuple[int, int, float]]:
    """The edges ``(i, j, p_ij)`` kept by the nucleus filter of the paper's Appendix.

    For each source ``i`` the targets are sorted by their share ``p_ij`` of the outgoing
    transitions (ties by index) and the smallest prefix whose shares sum to at least ``mass`` is
    kept: ``N* = argmin_k Σ_{j≤k} p_ij ≥ mass``.
    """
    counts = np.asarray(counts)
    if counts.ndim != 2 or counts.shape[0] != counts.shape[1]:
        raise ValueError(f"counts must be a square (k, k) table; got shape {counts.shape}")
    if np.any(counts < 0):
        raise ValueError("counts must be non-negative")
    if not 0.0 < mass <= 1.0:
        raise ValueError(f"mass must be in (0, 1]; got {mass}")
    edges: list[tuple[int, int, float]] = []
    for i, row in enumerate(counts):
        total = row.sum() - row[i]
        if total == 0:
            continue
        order = sorted((j for j in range(len(row)) if j != i and row[j] > 0), key=lambda j: -row[j])
        kept = 0.0
        for j in order:
            share = float(row[j] / total)
            edges.append((i, j, share))
            kept += share
            # A small tolerance keeps 0.9 reached by shares that sum to 0.8999999999.
            if kept >= mass - 1e-12:
                break
    return edges


@dataclass
class AbstractLevel:
    """One abstraction level: ``k`` centroids in ψ-space and the directed transition graph.

    Edge weights are the ψ-space distance between the two centroids, so that Dijkstra prefers
    short hops; ``share`` on each edge is its ``p_ij``. ``representatives`` are, per cluster,
    the ψ of the walk state nearest its centroid: a place the agent has really been, which a
    centroid (a mean over a curved cluster) need not be.
    """

    centroids: np.ndarray
    graph: nx.DiGraph
    representatives: np.ndarray | None = None

    @property
    def k(self) -> int:
        """Number of clusters."""
        return len(self.centroids)

    def assign(self, mapped: np.ndarray) -> np.ndarray:
        """Cluster of each PCLaSt state ``(n, map_dim)``: the nearest centroid (paper φ_d)."""
        mapped = np.atleast_2d(np.asarray(mapped, dtype=np.float64))
        if mapped.shape[1] != self.centroids.shape[1]:
            raise ValueError(
                f"states must have {self.centroids.shape[1]} columns (ψ-space); got {mapped.shape}"
            )
        squared = ((mapped[:, None, :] - self.centroids[None, :, :]) ** 2).sum(axis=2)
        return squared.argmin(axis=1)

    def path(self, source: int, target: int, allowed: set[int] | None = None) -> list[int] | None:
        """The Dijkstra shortest path from ``source`` to ``target``; ``None`` if there is none.

        With ``allowed``, only those nodes (and the two ends) may be on the path.
        """
        graph = self.graph
        if allowed is not None:
            graph = graph.subgraph(allowed | {source, target})
        try:
            return [int(node) for node in nx.dijkstra_path(graph, source, target, "weight")]
        except nx.NetworkXNoPath:
            return None

    @cached_property
    def next_hops(self) -> np.ndarray:
        """``next_hops[i, j]``: the node after ``i`` on a shortest path to ``j`` (``j`` when
        ``i == j``, -1 when there is no path), for every pair at once, computed on first use.

        One all-pairs Dijkstra per graph replaces one search per planning step.
        """
        k = self.k
        weights = nx.to_scipy_sparse_array(self.graph, nodelist=range(k), weight="weight")
        _, predecessors = shortest_path(csr_matrix(weights), return_predecessors=True)
        nodes = np.arange(k)
        first = np.where(predecessors == nodes[:, None], nodes[None, :], -1)
        # Follow each path back from its target: the first hop to j is the first hop to j's
        # predecessor, so every sweep settles the targets one hop further out.
        for _ in range(k):
            todo = (first < 0) & (predecessors >= 0)
            if not todo.any():
                break
            rows, cols = np.nonzero(todo)
            first[rows, cols] = first[rows, predecessors[rows, cols]]
        np.fill_diagonal(first, nodes)
        return first

    def next_hop(self, source: int, target: int, table: bool = False) -> int | None:
        """The node after ``source`` on the shortest path to ``target``; ``None`` if unreachable.

        ``table`` looks it up in :attr:`next_hops` instead of searching the graph.
        """
        if source == target:
            return target
        if table:
            hop = int(self.next_hops[source, target])
            return None if hop < 0 else hop
        path = self.path(source, target)
        return None if path is None else path[1]

    def place(self, node: int, real_states: bool = False) -> np.ndarray:
        """The waypoint of ``node``: its centroid, or (``real_states``) its representative."""
        if real_states and self.representatives is not None:
            return self.representatives[node]
        return self.centroids[node]

    def waypoint(
        self, current: np.ndarray, target: np.ndarray, config: PlannerConfig | None = None
    ) -> tuple[np.ndarray, int]:
        """Paper Algorithm 2 on PCLaSt states ``(map_dim,)``: the waypoint and its node.

        When no path leads to the target's cluster (the nucleus filter can cut the graph) the
        target itself is returned, so the low-level planner still heads for it. ``config``
        chooses the search and the waypoints (default: the paper's Dijkstra and centroids).
        """
        config = config or PlannerConfig.paper()
        c, c_star = self.assign(np.stack([current, target]))
        if c == c_star:
            return np.asarray(target, dtype=np.float64), int(c_star)
        hop = self.next_hop(int(c), int(c_star), table=config.search == "table")
        if hop is None:
            return np.asarray(target, dtype=np.float64), int(c_star)
        return self.place(hop, config.waypoints == "state"), hop


def build_level(
    mapped_walk: np.ndarray, k: int, seed: int, mass: float = 0.9
) -> tuple[AbstractLevel, np.ndarray]:
    """k-means over the walk's PCLaSt states ``(n + 1, map_dim)`` and the nucleus graph.

    Returns the level and the walk's cluster labels.
    """
    labels, centroids = kmeans(mapped_walk, k, seed)
    graph = nx.DiGraph()
    graph.add_nodes_from(range(k))
    for i, j, share in nucleus_edges(transition_counts(labels, k), mass):
        weight = float(np.linalg.norm(centroids[i] - centroids[j]))
        graph.add_edge(i, j, weight=weight, share=share)
    representatives = np.empty_like(centroids)
    for cluster in range(k):
        members = mapped_walk[labels == cluster]
        nearest = ((members - centroids[cluster]) ** 2).sum(axis=1).argmin()
        representatives[cluster] = members[nearest]
    return AbstractLevel(centroids, graph, representatives), labels


@dataclass
class Hierarchy:
    """Abstraction levels from finest to coarsest (``levels[0]`` is level 2 of the paper).

    ``parents[i]`` maps each cluster of ``levels[i]`` to the cluster of ``levels[i + 1]`` that
    holds most of its walk states (the levels are separate k-means runs, so they do not nest).
    """

    levels: list[AbstractLevel]
    parents: list[np.ndarray] = field(default_factory=list)

    def waypoint(
        self,
        current: np.ndarray,
        target: np.ndarray,
        n: int,
        config: PlannerConfig | None = None,
    ) -> np.ndarray:
        """Paper Algorithm 1 with ``n`` levels: refine the waypoint from level ``n`` down to 2.

        ``n = 1`` is the low-level planner alone and returns ``target``. ``config.refinement``
        is the paper's rule (each level heads for the coarser level's waypoint) or
        ``corridor`` (each level's shortest path to the target itself, kept inside the
        clusters of the coarser level's path), see :meth:`_corridor`.
        """
        if not 1 <= n <= len(self.levels) + 1:
            raise ValueError(
                f"n must be in [1, {len(self.levels) + 1}] for this hierarchy; got {n}"
            )
        config = config or PlannerConfig.paper()
        if config.refinement == "corridor" and n > 1:
            return self._corridor(current, target, n, config)
        waypoint = np.asarray(target, dtype=np.float64)
        for level in reversed(self.levels[: n - 1]):
            waypoint, _ = level.waypoint(current, waypoint, config)
        return waypoint

    def _corridor(
        self, current: np.ndarray, target: np.ndarray, n: int, config: PlannerConfig
    ) -> np.ndarray:
        """Coarse-to-fine search without detours: every level plans to the *target*'s cluster.

        The coarsest level's shortest path marks a corridor; the next level plans to the
        target's cluster using only its clusters whose parent is on that path; and so on down.
        The finest level's next hop is the waypoint. When the corridor leaves no path (the
        levels' boundaries disagree) that level plans without it; when a coarse level's own
        graph has no path (the nucleus filter cut it between the two clusters) it gives no
        corridor and the next finer level plans freely. Only a finest level without a path
        leaves the low-level planner heading for the target itself.
        """
        allowed: set[int] | None = None
        pair = np.stack([current, target])
        for index in reversed(range(n - 1)):
            level = self.levels[index]
            c, c_star = (int(v) for v in level.assign(pair))
            path = level.path(c, c_star, allowed)
            if path is None and allowed is not None:
                path = level.path(c, c_star)
            if path is None:
                if index == 0:
                    return np.asarray(target, dtype=np.float64)
                allowed = None
                continue
            if index == 0:
                if len(path) == 1:
                    return np.asarray(target, dtype=np.float64)
                return level.place(path[1], config.waypoints == "state")
            allowed = set(np.flatnonzero(np.isin(self.parents[index - 1], path)).tolist())
        raise AssertionError("unreachable: the finest level always returns")


def mapped_walk(model: PclastModel, dataset: TransitionDataset) -> np.ndarray:
    """ψ(φ(x)) of every state of the walk ``(n + 1, map_dim)``: what the abstraction clusters.

    An observation shows only the agent's pixel, so two states on one pixel have one φ: the map
    is computed once per visited pixel (at most 10,000 rows instead of the walk's 500,001) and
    gathered, the same numbers about 40 times faster.
    """
    expect_type("model", model, PclastModel)
    expect_type("dataset", dataset, TransitionDataset)
    _, first, visit = np.unique(
        position_to_index(dataset.states), return_index=True, return_inverse=True
    )
    per_pixel = model.map_latents(model.encode_positions(dataset.states[first]))
    return per_pixel[visit.reshape(-1)]


def build_hierarchy(mapped_walk: np.ndarray, config: AbstractionConfig) -> Hierarchy:
    """One :class:`AbstractLevel` per entry of ``config.clusters`` (finest first)."""
    expect_type("config", config, AbstractionConfig)
    walk = np.asarray(mapped_walk)
    if walk.ndim != 2 or walk.dtype.kind not in "iuf":
        raise ValueError(f"mapped_walk must be a real (n, d) array; got {walk.dtype} {walk.shape}")
    built = [build_level(mapped_walk, k, config.seed, config.nucleus) for k in config.clusters]
    parents = []
    for (fine, fine_labels), (coarse, coarse_labels) in itertools.pairwise(built):
        votes = np.zeros((fine.k, coarse.k), dtype=np.int64)
        np.add.at(votes, (fine_labels, coarse_labels), 1)
        parents.append(votes.argmax(axis=1))
    return Hierarchy([level for level, _ in built], parents)


def waypoint_seconds(
    hierarchy: Hierarchy,
    currents: np.ndarray,
    targets: np.ndarray,
    n: int,
    config: PlannerConfig | None = None,
) -> np.ndarray:
    """Seconds of each :meth:`Hierarchy.waypoint` call for the pairs ``(currents[i], targets[i])``.

    The calls run once untimed first, so that every timed call finds networkx (and any next-hop
    table) ready.
    """
    currents, targets = np.atleast_2d(currents), np.atleast_2d(targets)
    if currents.shape != targets.shape:
        raise ValueError(f"currents {currents.shape} and targets {targets.shape} must match")
    hierarchy.waypoint(currents[0], targets[0], n, config)
    seconds = np.empty(len(currents))
    for i, (current, target) in enumerate(zip(currents, targets, strict=True)):
        start = time.perf_counter()
        hierarchy.waypoint(current, target, n, config)
        seconds[i] = time.perf_counter() - start
    return seconds
