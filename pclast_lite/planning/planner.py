"""The planning agent: encode, choose a waypoint, solve the low-level problem, act (MPC).

Each step of model predictive control (paper Algorithm 1 and §3.5):

1. encode the observation and (once per episode) the goal image: ŝ_t = φ(x_t), ŝ* = φ(x_goal);
2. high level: the n-level planner turns ψ(ŝ*) into a waypoint a few clusters ahead
   (``levels = 1`` skips this: the low-level planner heads for the goal itself);
3. low level: CEM (or Adam) through δ minimises the cost towards the waypoint;
4. execute the first action only; the rest of the sequence warm-starts the next solve.

Beyond the paper (:class:`~pclast_lite.core.config.planning.PlannerConfig`, notebook 04 measures
each): δ may be the one refitted on the frozen φ (``networks = "refined"``), and the last step may
be taken by a one-step inverse model once ψ rates the goal reachable (``finish = "inverse"``): the
goal is then one action away, and an inverse model answers "which action gets me there" directly,
where the cost through δ only ranks candidate actions by δ's imprecise predictions. With
``finish = "landing"`` that action comes from the landing model instead, which reads the two
images with its own encoder (:mod:`pclast_lite.representation.landing`, notebook 10).

The cost is ``pclast`` (``‖ψ(ŝ_t) − s̄*‖²``) or ``acro`` (``‖ŝ_t − ŝ*‖²`` in φ's raw latent
space, a paper row that has no high level, since the paper does not cluster ACRO).
"""

from __future__ import annotations

import time

import numpy as np
import torch

from pclast_lite.core.config.base import expect_type
from pclast_lite.core.config.planning import PlannerConfig
from pclast_lite.envs.maze import MAX_ACTION
from pclast_lite.planning.hierarchy import Hierarchy
from pclast_lite.planning.low_level import (
    SOLVERS,
    AcroCost,
    Cost,
    Objective,
    PclastCost,
    latent_objective,
)
from pclast_lite.representation.networks import PclastModel, RefinedNetworks

COSTS = ("pclast", "acro")
"""The accepted low-level costs."""


def _check_arguments(
    model: PclastModel,
    config: PlannerConfig,
    hierarchy: Hierarchy | None,
    levels: int,
    cost: str,
    seed: int,
    refined: RefinedNetworks | None,
) -> None:
    """Refuse :class:`Planner`'s arguments unless they fit together (a clear error otherwise)."""
    expect_type("model", model, PclastModel)
    expect_type("config", config, PlannerConfig)
    for name, value, kind in (
        ("hierarchy", hierarchy, Hierarchy),
        ("refined", refined, RefinedNetworks),
    ):
        if value is not None:
            expect_type(name, value, kind)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be a non-negative int; got {seed!r}")
    if cost not in COSTS:
        raise ValueError(f"cost must be one of {COSTS}; got {cost!r}")
    if isinstance(levels, bool) or not isinstance(levels, int) or levels < 1:
        raise ValueError(f"levels must be a positive int (1 = low level only); got {levels!r}")
    if levels > 1 and hierarchy is None:
        raise ValueError(f"levels={levels} needs a hierarchy; pass one or use levels=1")
    if levels > 1 and cost != "pclast":
        raise ValueError("the hierarchy's waypoints are PCLaSt states; use cost='pclast'")
    if hierarchy is not None and not 1 <= levels <= len(hierarchy.levels) + 1:
        raise ValueError(f"levels must be in [1, {len(hierarchy.levels) + 1}]; got {levels}")
    if config.networks == "refined" and refined is None:
        raise ValueError(
            "PlannerConfig.networks='refined' needs the refined networks "
            "(pclast_lite.representation.refine.get_refined); pass refined=..., or use "
            "networks='joint'"
        )
    if config.finish == "landing" and (refined is None or refined.landing is None):
        raise ValueError(
            "PlannerConfig.finish='landing' needs the landing model in the refined networks "
            "(planner_rows.planner_networks adds it; or RefinedNetworks(..., landing="
            "representation.landing.get_landing(...)))"
        )
    if config.finish == "phi_target" and hierarchy is None:
        raise ValueError("finish='phi_target' needs a hierarchy: its trigger is the goal's cluster")


class Planner:
    """An n-level MPC agent over a trained :class:`PclastModel`.

    ``levels`` is the paper's n: 1 for the low-level planner alone, 2..len(hierarchy)+1 for the
    hierarchy. After each :meth:`act`, :attr:`step_parts` holds the seconds it spent encoding the
    observation, searching the graphs for a waypoint and solving the low-level problem (the
    harness averages them per episode).
    """

    def __init__(
        self,
        model: PclastModel,
        config: PlannerConfig,
        hierarchy: Hierarchy | None = None,
        levels: int = 1,
        cost: str = "pclast",
        seed: int = 0,
        refined: RefinedNetworks | None = None,
    ) -> None:
        _check_arguments(model, config, hierarchy, levels, cost, seed, refined)
        self.model = model.eval()
        self.config = config
        if config.networks == "refined" and refined is not None:
            self.forward_model, self.one_step = refined.forward_model, refined.one_step_inverse
        else:
            self.forward_model, self.one_step = model.forward_model, model.inverse
        self.landing = refined.landing if config.finish == "landing" and refined else None
        self.hierarchy = hierarchy
        self.levels = levels
        self.cost = cost
        self.generator = torch.Generator().manual_seed(seed)
        self.solve = SOLVERS[config.solver]
        self.step_parts: dict[str, float] = {}
        self._goal_latent: torch.Tensor | None = None
        self._goal_image: torch.Tensor | None = None
        self._observation: np.ndarray | None = None
        self._goal_mapped: np.ndarray | None = None
        self._plan: torch.Tensor | None = None

    @torch.no_grad()
    def _encode(self, image: np.ndarray) -> torch.Tensor:
        image = np.asarray(image)
        shape = self.model.observation_shape
        if image.shape != shape:
            raise ValueError(f"observations must be images of shape {shape}; got {image.shape}")
        if image.dtype.kind not in "uif" or (
            image.dtype.kind == "f" and not np.isfinite(image).all()
        ):
            problem = " with NaN or inf" if image.dtype.kind == "f" else ""
            raise ValueError(
                f"observations must be real, finite images; got dtype {image.dtype}{problem}"
            )
        return self.model.encoder(torch.as_tensor(image[None]))[0]

    @torch.no_grad()
    def _mapped(self, latent: torch.Tensor) -> np.ndarray:
        return self.model.map(latent[None])[0].double().numpy()

    def reset(self, goal_image: np.ndarray) -> None:
        """Start an episode towards the goal observation (an image of the model's
        ``observation_shape``: ``(1, 100, 100)`` on a maze, ``(3, 84, 84)`` on the arm)."""
        self._goal_image = torch.as_tensor(np.asarray(goal_image)[None])
        self._goal_latent = self._encode(goal_image)
        self._goal_mapped = self._mapped(self._goal_latent)
        self._goal_mapped_tensor = torch.as_tensor(self._goal_mapped[None]).float()
        if self.hierarchy is not None:
            self._goal_cluster = int(self.hierarchy.levels[0].assign(self._goal_mapped)[0])
        self._plan = None

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The action ``(2,)`` for the current observation image."""
        if self._goal_latent is None or self._goal_mapped is None:
            raise RuntimeError("call reset(goal_image) before act()")
        begin = time.perf_counter()
        latent = self._encode(observation)
        self._observation = observation
        mapped = self._mapped(latent)
        encoded = time.perf_counter()
        finish = self._finish(latent, mapped)
        if finish is not None:
            self.step_parts = {"encode": encoded - begin, "search": 0.0}
            self.step_parts["solve"] = time.perf_counter() - encoded
            self._plan = None
            return finish
        # The finish rule's check counts as solving, so that "search" is the graph search alone.
        searching = time.perf_counter()
        target = self._waypoint(mapped)
        searched = time.perf_counter()
        if self.cost == "acro" or self._in_goal_cluster(mapped, "phi_target"):
            cost: Cost = AcroCost(self._goal_latent)
        else:
            cost = PclastCost(self.model, torch.as_tensor(target, dtype=torch.float32))
        plan = self.solve(self._objective(latent, cost), self.config, self.generator, self._plan)
        solved = time.perf_counter()
        self.step_parts = {
            "encode": encoded - begin,
            "search": searched - searching,
            "solve": (solved - searched) + (searching - encoded),
        }
        # Receding horizon: shift the sequence by one step and repeat the last action.
        self._plan = torch.cat([plan[1:], plan[-1:]])
        return plan[0].double().numpy()

    def _waypoint(self, mapped: np.ndarray) -> np.ndarray:
        """The high level's target in ψ-space: the n-level waypoint, or the goal itself."""
        if self.levels > 1 and self.hierarchy is not None:
            return self.hierarchy.waypoint(mapped, self._goal_mapped, self.levels, self.config)
        return self._goal_mapped

    def _objective(self, latent: torch.Tensor, cost: Cost) -> Objective:
        """What the low-level solver minimises: ``cost`` of δ's rollout from ``latent``."""
        return latent_objective(self.forward_model, latent, cost)

    def _in_goal_cluster(self, mapped: np.ndarray, finish: str) -> bool:
        """The official code's trigger: the current state is in the goal's finest cluster."""
        if self.config.finish != finish or self.hierarchy is None:
            return False
        finest = self.hierarchy.levels[0]
        return bool(finest.assign(np.stack([mapped, self._goal_mapped]))[0] == self._goal_cluster)

    def _finish(self, latent: torch.Tensor, mapped: np.ndarray) -> np.ndarray | None:
        """The inverse-model last step, when ψ rates the goal reachable (P(y = 1) > ½, eq. 3)."""
        if self.config.finish not in ("inverse", "landing") or not self._reachable(mapped):
            return None
        return self._inverse_action(latent)

    @torch.no_grad()
    def _reachable(self, mapped: np.ndarray) -> bool:
        """ψ's reachability test of eq. 3: P(y = 1 | ψ(ŝ_t), ψ(ŝ*)) > ½."""
        here = torch.as_tensor(mapped[None]).float()
        return self.model.map.logit(here, self._goal_mapped_tensor).item() > 0.0

    @torch.no_grad()
    def _inverse_action(self, latent: torch.Tensor) -> np.ndarray:
        """The last step's action, inside the action box: the landing model's on the two
        images, or the one-step inverse model's f(φ(x_t), φ(x_goal))."""
        if self.landing is not None:
            here = torch.as_tensor(np.asarray(self._observation)[None])
            action = self.landing(here, self._goal_image)
        else:
            action, _ = self.one_step(
                latent[None], self._goal_latent[None], torch.ones(1, dtype=torch.long)
            )
        return action[0].double().numpy().clip(-MAX_ACTION, MAX_ACTION)
