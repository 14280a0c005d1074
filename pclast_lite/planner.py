"""The planning agent: encode, choose a waypoint, solve the low-level problem, act (MPC).

Each step of model predictive control (paper Algorithm 1 and §3.5):

1. encode the observation and (once per episode) the goal image: ŝ_t = φ(x_t), ŝ* = φ(x_goal);
2. high level: the n-level planner turns ψ(ŝ*) into a waypoint a few clusters ahead
   (``levels = 1`` skips this: the low-level planner heads for the goal itself);
3. low level: CEM (or Adam) through δ minimises the cost towards the waypoint;
4. execute the first action only; the rest of the sequence warm-starts the next solve.

The cost is ``pclast`` (``‖ψ(ŝ_t) − s̄*‖²``) or ``acro`` (``‖ŝ_t − ŝ*‖²`` in φ's raw latent
space, a paper row that has no high level, since the paper does not cluster ACRO).
"""

from __future__ import annotations

import time

import numpy as np
import torch

from pclast_lite.config import PlannerConfig
from pclast_lite.hierarchy import Hierarchy
from pclast_lite.low_level import SOLVERS, AcroCost, Cost, PclastCost, latent_objective
from pclast_lite.models import PclastModel

COSTS = ("pclast", "acro")
"""The accepted low-level costs."""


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
    ) -> None:
        if cost not in COSTS:
            raise ValueError(f"cost must be one of {COSTS}; got {cost!r}")
        if not isinstance(levels, int) or levels < 1:
            raise ValueError(f"levels must be a positive int (1 = low level only); got {levels!r}")
        if levels > 1 and hierarchy is None:
            raise ValueError(f"levels={levels} needs a hierarchy; pass one or use levels=1")
        if levels > 1 and cost != "pclast":
            raise ValueError("the hierarchy's waypoints are PCLaSt states; use cost='pclast'")
        if hierarchy is not None and not 1 <= levels <= len(hierarchy.levels) + 1:
            raise ValueError(f"levels must be in [1, {len(hierarchy.levels) + 1}]; got {levels}")
        self.model = model.eval()
        self.config = config
        self.hierarchy = hierarchy
        self.levels = levels
        self.cost = cost
        self.generator = torch.Generator().manual_seed(seed)
        self.solve = SOLVERS[config.solver]
        self.step_parts: dict[str, float] = {}
        self._goal_latent: torch.Tensor | None = None
        self._goal_mapped: np.ndarray | None = None
        self._plan: torch.Tensor | None = None

    @torch.no_grad()
    def _encode(self, image: np.ndarray) -> torch.Tensor:
        image = np.asarray(image)
        if image.shape != (1, 100, 100):
            raise ValueError(
                f"observations must be images of shape (1, 100, 100); got {image.shape}"
            )
        return self.model.encoder(torch.as_tensor(image[None]))[0]

    @torch.no_grad()
    def _mapped(self, latent: torch.Tensor) -> np.ndarray:
        return self.model.map(latent[None])[0].double().numpy()

    def reset(self, goal_image: np.ndarray) -> None:
        """Start an episode towards the goal observation ``(1, 100, 100)``."""
        self._goal_latent = self._encode(goal_image)
        self._goal_mapped = self._mapped(self._goal_latent)
        self._plan = None

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The action ``(2,)`` for the current observation image ``(1, 100, 100)``."""
        if self._goal_latent is None or self._goal_mapped is None:
            raise RuntimeError("call reset(goal_image) before act()")
        begin = time.perf_counter()
        latent = self._encode(observation)
        mapped = self._mapped(latent)
        encoded = time.perf_counter()
        target = self._goal_mapped
        if self.levels > 1 and self.hierarchy is not None:
            target = self.hierarchy.waypoint(mapped, target, self.levels)
        searched = time.perf_counter()
        if self.cost == "acro":
            cost: Cost = AcroCost(self._goal_latent)
        else:
            cost = PclastCost(self.model, torch.as_tensor(target, dtype=torch.float32))
        objective = latent_objective(self.model, latent, cost)
        plan = self.solve(objective, self.config, self.generator, self._plan)
        solved = time.perf_counter()
        self.step_parts = {
            "encode": encoded - begin,
            "search": searched - encoded,
            "solve": solved - searched,
        }
        # Receding horizon: shift the sequence by one step and repeat the last action.
        self._plan = torch.cat([plan[1:], plan[-1:]])
        return plan[0].double().numpy()
