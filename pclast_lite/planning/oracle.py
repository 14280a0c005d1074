"""The planner with parts replaced by the truth: where its missing points go (beyond the paper).

The default planner is learned end to end: φ encodes, ψ measures, δ predicts and the abstract
graph plans. An :class:`OraclePlanner` swaps chosen parts for the maze's ground truth on the same
harness and pairs, so that the success each part costs is read off as a row (notebook 10):

* ``dynamics``: every candidate action sequence is simulated from the true position by the maze
  itself, and its cost is taken on φ of the observations it would produce, instead of on δ's
  prediction;
* ``reach``: the goal test uses the true position: the last step is taken once the goal is
  one straight action away, instead of when ψ's reachability test (eq. 3) says so;
* ``last_step``: the last step is the exact move to the goal (clipped to the action box),
  instead of the one-step inverse model's action; with ``reach`` too, the goal test and the
  last step are both the truth's;
* ``geodesic``: the high level's waypoint is the farthest point of the true shortest path that
  one action reaches (ψ∘φ of its observation), instead of the abstract graph's next cluster.

With all four, only ψ's metric and φ's encoding stay learned. :class:`GeodesicAgent` has no
learned part at all: it moves along the true shortest path, so its success is the most these
actions and this budget allow.

Observations are one-hot images, so φ of any position is φ of its pixel: :class:`PixelTable`
holds φ and ψ∘φ of all 100x100 pixels, and every truth's learned part is a look-up in it.
The harness tells these agents the true state through
:class:`~pclast_lite.evaluation.harness.StateAware`.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import torch

from pclast_lite.core.config.planning import PlannerConfig
from pclast_lite.envs.geometry import GeodesicOracle, GoalTree, oracle
from pclast_lite.envs.maze import MAX_ACTION, Maze, get_maze
from pclast_lite.envs.observation import position_to_index
from pclast_lite.planning.hierarchy import Hierarchy
from pclast_lite.planning.low_level import Cost, Objective
from pclast_lite.planning.planner import Planner
from pclast_lite.representation.networks import PclastModel, RefinedNetworks
from pclast_lite.representation.refine import pixel_latents

TRUTHS = ("dynamics", "reach", "last_step", "geodesic")
"""The parts an :class:`OraclePlanner` can take from the truth (see the module docstring)."""


def check_truths(truths: Iterable[str]) -> tuple[str, ...]:
    """``truths`` as a tuple in :data:`TRUTHS` order; a ValueError names any unknown one."""
    if isinstance(truths, str) or not isinstance(truths, Iterable):
        raise ValueError(f"truths must be a collection of {TRUTHS}; got {truths!r}")
    chosen = set(truths)
    unknown = sorted(chosen - set(TRUTHS))
    if unknown:
        raise ValueError(f"unknown truths {unknown}; accepted: {TRUTHS}")
    return tuple(t for t in TRUTHS if t in chosen)


class PixelTable:
    """φ and ψ∘φ of the observation of every pixel: exact, since observations are one-hot."""

    def __init__(self, model: PclastModel) -> None:
        self.latents = pixel_latents(model).float().cpu()
        """φ of each pixel's observation ``(10000, latent_dim)``, by flat pixel index."""
        self.mapped = model.map_latents(self.latents.numpy()).astype(np.float64)
        """ψ∘φ of each pixel's observation ``(10000, map_dim)``."""

    def mapped_at(self, position: np.ndarray) -> np.ndarray:
        """ψ(φ(x)) of the observation of ``position`` ``(2,)``."""
        return self.mapped[int(position_to_index(position)[0])].copy()


class _TrueState:
    """The state the harness reports, and the goal's shortest-path tree (built once per goal)."""

    def __init__(self, geodesic: GeodesicOracle) -> None:
        self.geodesic = geodesic
        self.position: np.ndarray | None = None
        self.goal: np.ndarray | None = None
        self._tree: GoalTree | None = None

    def observe(self, position: np.ndarray, goal: np.ndarray) -> None:
        self.position = np.asarray(position, dtype=np.float64).reshape(2)
        goal = np.asarray(goal, dtype=np.float64).reshape(2)
        if self.goal is None or not np.array_equal(goal, self.goal):
            self.goal, self._tree = goal, None

    def forget(self) -> None:
        self.position = self.goal = self._tree = None

    def check(self, agent: str) -> tuple[np.ndarray, np.ndarray]:
        if self.position is None or self.goal is None:
            raise RuntimeError(
                f"{agent} needs the true state before each act: run it in the harness "
                "(evaluate / run_episode), which calls observe_state(position, goal)"
            )
        return self.position, self.goal

    def reach(self, actions: int = 1) -> np.ndarray:
        """The farthest point of the true shortest path that ``actions`` straight actions reach
        from here, one after the other (the goal, once in reach)."""
        if self._tree is None:
            self._tree = self.geodesic.goal_tree(self.goal)
        point = self.position
        for _ in range(actions):
            point = self._tree.reach(point)
            if np.array_equal(point, self.goal):
                break
        return point


class OraclePlanner(Planner):
    """A :class:`Planner` whose ``truths`` (a subset of :data:`TRUTHS`) come from the maze.

    The other arguments are the planner's (those after ``levels`` by keyword); ``maze`` is where
    it runs; ``lookahead`` is how many straight actions ahead along the true path the
    ``geodesic`` waypoint lies. ``dynamics`` needs the CEM solver (the maze's simulation has no
    gradient for Adam).
    """

    def __init__(
        self,
        model: PclastModel,
        config: PlannerConfig,
        maze: Maze | str,
        truths: Iterable[str],
        hierarchy: Hierarchy | None = None,
        levels: int = 1,
        *,
        cost: str = "pclast",
        seed: int = 0,
        refined: RefinedNetworks | None = None,
        lookahead: int = 1,
    ) -> None:
        super().__init__(model, config, hierarchy, levels, cost, seed, refined)
        self.truths = check_truths(truths)
        if isinstance(lookahead, bool) or not isinstance(lookahead, int) or lookahead < 1:
            raise ValueError(f"lookahead must be a positive int (actions); got {lookahead!r}")
        self.lookahead = lookahead
        """Actions ahead along the true path the ``geodesic`` waypoint lies (default 1)."""
        finishing = {"reach", "last_step"} & set(self.truths)
        if finishing and config.finish not in ("inverse", "landing"):
            # The truths replace a learned last step; without one they would add a rule too.
            raise ValueError(
                f"the {sorted(finishing)} truths replace the planner's last step, so they need "
                f"finish='inverse' or 'landing'; got finish={config.finish!r}"
            )
        if "dynamics" in self.truths and config.solver != "cem":
            raise ValueError(
                f"the 'dynamics' truth needs solver='cem' (the maze's simulation has no "
                f"gradient); got solver={config.solver!r}"
            )
        self.maze = get_maze(maze)
        self.table = PixelTable(model)
        self._state = _TrueState(oracle(self.maze))

    def observe_state(self, position: np.ndarray, goal: np.ndarray) -> None:
        """The true position ``(2,)`` and goal ``(2,)``, told by the harness before each act."""
        self._state.observe(position, goal)

    def reset(self, goal_image: np.ndarray) -> None:
        """Start an episode towards the goal observation; the true state comes with each act."""
        super().reset(goal_image)
        self._state.forget()

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The action ``(2,)`` for the observation image (and the true state told before)."""
        self._state.check(type(self).__name__)
        return super().act(observation)

    def _finish(self, latent: torch.Tensor, mapped: np.ndarray) -> np.ndarray | None:
        # With either truth the last step is taken whatever config.finish says.
        if "reach" not in self.truths and "last_step" not in self.truths:
            return super()._finish(latent, mapped)
        position, goal = self._state.position, self._state.goal
        if "reach" in self.truths:
            ready = bool(self._state.geodesic.one_step(position, goal)[0])
        else:
            ready = self._reachable(mapped)
        if not ready:
            return None
        if "last_step" in self.truths:
            return np.clip(goal - position, -MAX_ACTION, MAX_ACTION)
        return self._inverse_action(latent)

    def _waypoint(self, mapped: np.ndarray) -> np.ndarray:
        if "geodesic" not in self.truths:
            return super()._waypoint(mapped)
        point = self._state.reach(self.lookahead)
        if np.array_equal(point, self._state.goal):
            return self._goal_mapped
        return self.table.mapped_at(point)

    def _objective(self, latent: torch.Tensor, cost: Cost) -> Objective:
        if "dynamics" not in self.truths:
            return super()._objective(latent, cost)
        start, walk, latents = self._state.position, self.maze.walk, self.table.latents

        def objective(actions: torch.Tensor) -> torch.Tensor:
            # float32 actions on the box's edge round to just outside it in float64.
            sequences = np.clip(actions.double().numpy(), -MAX_ACTION, MAX_ACTION)
            visited = [walk(start, sequence)[1:] for sequence in sequences]
            index = position_to_index(np.concatenate(visited)).reshape(actions.shape[:2])
            return cost(latents[torch.as_tensor(index)])

        return objective


class GeodesicAgent:
    """The oracle row: one straight action at a time along the true shortest path.

    Each action goes to the farthest point of the shortest path that it reaches (the goal,
    once in reach). It never looks at the images; the harness tells it the true state.
    """

    def __init__(self, maze: Maze | str) -> None:
        self.maze = get_maze(maze)
        self._state = _TrueState(oracle(self.maze))

    def observe_state(self, position: np.ndarray, goal: np.ndarray) -> None:
        """The true position ``(2,)`` and goal ``(2,)``, told by the harness before each act."""
        self._state.observe(position, goal)

    def reset(self, goal_image: np.ndarray) -> None:
        """Start an episode (the goal comes with the true state, not from the image)."""
        self._state.forget()

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The action ``(2,)`` towards the farthest point of the path one action reaches."""
        position, _ = self._state.check(type(self).__name__)
        return np.clip(self._state.reach() - position, -MAX_ACTION, MAX_ACTION)
