"""The planning stages' configurations: the abstraction levels (:class:`AbstractionConfig`), the
low-level planner (:class:`PlannerConfig`), notebook 04's forward-model study
(:class:`ForwardStudyConfig`) and the harness (:class:`EvalConfig`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from pclast_lite.core.config.base import (
    _Config,
    _distinct_tuple,
    _non_negative_int,
    _positive_float,
    _positive_int,
)


@dataclass(frozen=True)
class AbstractionConfig(_Config):
    """The abstraction levels of the n-level planner (paper §4.4, Appendix)."""

    clusters: tuple[int, ...] = (32, 16, 8, 4)
    """k of each level, finest first: level i + 2 of the paper has ``clusters[i]`` clusters."""

    nucleus: float = 0.9
    """Share of a cluster's outgoing transitions its kept edges must reach (paper: 0.9)."""

    seed: int = 0
    """Seed of k-means."""

    def __post_init__(self) -> None:
        _distinct_tuple("clusters", self.clusters, int)
        if any(k < 2 for k in self.clusters):
            raise ValueError(f"clusters must be ints >= 2; got {self.clusters!r}")
        if list(self.clusters) != sorted(set(self.clusters), reverse=True):
            raise ValueError(
                f"clusters must be strictly decreasing (finest first); got {self.clusters}"
            )
        if not isinstance(self.nucleus, float) or not 0.0 < self.nucleus <= 1.0:
            raise ValueError(f"nucleus must be a float in (0, 1]; got {self.nucleus!r}")
        _non_negative_int("seed", self.seed)


PLANNER_ROWS: dict[str, tuple[str, int]] = {
    "low-level + ACRO cost": ("acro", 1),
    "low-level + PCLaSt": ("pclast", 1),
    "2-level + PCLaSt": ("pclast", 2),
    "3-level + PCLaSt": ("pclast", 3),
    "4-level + PCLaSt": ("pclast", 4),
    "5-level + PCLaSt": ("pclast", 5),
}
"""The planner rows of paper Table 1 and §4.4: name -> (cost, levels n)."""

SOLVER_NAMES = ("cem", "adam")
"""The accepted values of :attr:`PlannerConfig.solver`."""


PLANNER_CHOICES: dict[str, tuple[str, ...]] = {
    "networks": ("joint", "refined"),
    "finish": ("none", "phi_target", "inverse", "landing"),
    "waypoints": ("centroid", "state"),
    "refinement": ("paper", "corridor"),
    "search": ("dijkstra", "table"),
}
"""The accepted values of :class:`PlannerConfig`'s named options."""


@dataclass(frozen=True)
class PlannerConfig(_Config):
    """The low-level planner: a receding-horizon solve of paper problem (app_traj_opt)."""

    solver: str = "cem"
    """``cem`` (paper Algorithm 3) or ``adam`` (gradient descent, the Appendix's comparison)."""

    horizon: int = 1
    """Planning horizon T: actions per solve (notebook 04 measures 1, 2 and 4)."""

    iterations: int = 3
    """CEM refits per solve (N of Algorithm 3)."""

    samples: int = 100
    """Action sequences sampled per CEM iteration (M)."""

    elites: int = 10
    """Cheapest sequences a CEM refit uses (K); at least 2 for a standard deviation."""

    init_std: float = 0.2
    """Standard deviation of the first CEM iteration, in action units (the box is ±0.2)."""

    sample_output: bool = True
    """Draw CEM's output from its final Gaussian (paper Algorithm 3) instead of taking the mean."""

    adam_steps: int = 30
    """Gradient steps per Adam solve."""

    adam_lr: float = 0.1
    """Adam's learning rate on the unsquashed actions u, where a = 0.2·tanh(u)."""

    networks: str = "refined"
    """``joint``: δ and f_AC as trained with φ (the paper); ``refined``: δ and a one-step inverse
    model refitted on the frozen φ afterwards (:mod:`pclast_lite.representation.refine`, notebook
    04)."""

    finish: str = "inverse"
    """The last step: ``none`` (the paper: the same cost to the end), ``phi_target`` (the
    official code: once in the goal's finest cluster, the cost is ‖ŝ − φ(x_goal)‖²) or
    ``inverse`` (once ψ rates the goal reachable, P(y = 1) > ½ of eq. 3, the action is the
    one-step inverse model's f(φ(x_t), φ(x_goal))) or ``landing`` (the same test, and the
    action of the landing model, which has its own encoder for this one step:
    :mod:`pclast_lite.representation.landing`; needs ``networks = "refined"``)."""

    waypoints: str = "centroid"
    """A cluster's waypoint: its ``centroid`` (the paper) or the ψ of its walk ``state`` nearest
    the centroid."""

    refinement: str = "corridor"
    """Algorithm 1's coarse-to-fine rule: ``paper`` (each level heads for the coarser level's
    waypoint) or ``corridor`` (each level plans to the target's own cluster within the clusters
    of the coarser level's path, so that a level cannot add a detour)."""

    search: str = "dijkstra"
    """``dijkstra`` (a search per step, as the paper times it) or ``table`` (next hops computed
    once per graph; the same answers). Applies to the ``paper`` refinement, whose searches span
    whole levels; a corridor's search runs on the corridor."""

    @classmethod
    def paper(cls, **changes: Any) -> PlannerConfig:
        """The paper's planner: joint networks, no special last step, centroids, Algorithm 1 as
        written, a search per step; ``changes`` override fields (e.g. ``solver="adam"``)."""
        paper = {
            "networks": "joint",
            "finish": "none",
            "waypoints": "centroid",
            "refinement": "paper",
            "search": "dijkstra",
        }
        return cls(**{**paper, **changes})

    def __post_init__(self) -> None:
        if self.solver not in SOLVER_NAMES:
            raise ValueError(f"solver must be one of {SOLVER_NAMES}; got {self.solver!r}")
        for name, accepted in PLANNER_CHOICES.items():
            if getattr(self, name) not in accepted:
                raise ValueError(f"{name} must be one of {accepted}; got {getattr(self, name)!r}")
        if not isinstance(self.sample_output, bool):
            raise ValueError(f"sample_output must be True or False; got {self.sample_output!r}")
        for name in ("horizon", "iterations", "samples", "adam_steps"):
            _positive_int(name, getattr(self, name))
        if not isinstance(self.elites, int) or not 2 <= self.elites <= self.samples:
            raise ValueError(
                f"elites must be an int in [2, samples={self.samples}]; got {self.elites!r}"
            )
        _positive_float("init_std", self.init_std)
        _positive_float("adam_lr", self.adam_lr)
        if self.finish == "landing" and self.networks != "refined":
            raise ValueError(
                "finish='landing' needs networks='refined' (the landing model comes with the "
                f"refitted networks); got networks={self.networks!r}"
            )


@dataclass(frozen=True)
class ForwardStudyConfig(_Config):
    """Notebook 04's study of the refitted δ: training lengths and the designs' length."""

    lengths: tuple[int, ...] = (5000, 20_000, 50_000)
    """Refitting steps of the length ladder (the full profile: 5K, 20K, 50K)."""

    design_steps: int = 20_000
    """Refitting steps of each design variant (likelihood, direct mean, rollout loss)."""

    def __post_init__(self) -> None:
        accepted = "a non-empty tuple of strictly increasing positive ints"
        if not isinstance(self.lengths, tuple) or not self.lengths:
            raise ValueError(f"lengths must be {accepted}; got {self.lengths!r}")
        for length in self.lengths:
            _positive_int("lengths entry", length)
        if list(self.lengths) != sorted(set(self.lengths)):
            raise ValueError(f"lengths must be {accepted}; got {self.lengths!r}")
        _positive_int("design_steps", self.design_steps)


FIXED_BUDGET = 30
"""The official code's fixed episode length: a planner row's success is also read at it."""

LONG_BUDGET = 100
"""The full protocol's long budget (:attr:`EvalConfig.long_budget`; the arm's rows use it too)."""


@dataclass(frozen=True)
class EvalConfig(_Config):
    """The planning harness: evaluation pairs, step budget and training seeds."""

    ADDED_LATER: ClassVar[tuple[str, ...]] = ("long_budget",)

    pairs: int = 100
    """Start/goal pairs per maze, drawn uniformly from free space (paper: 100)."""

    training_seeds: tuple[int, ...] = (0, 1, 2)
    """Seeds of the trained models a result averages over (paper: 5; the full profile: 3)."""

    mazes: tuple[str, ...] = ("hallway", "rooms", "spiral")
    """Mazes the planning notebooks evaluate."""

    pair_seed: int = 2024
    """Seed of the evaluation pairs; the same pairs serve every planner and model."""

    budget_factor: float = 2.0
    """An episode may take ``ceil(budget_factor · optimal) + budget_extra`` steps."""

    budget_extra: int = 10
    """Added to the scaled optimum, so that short trips still leave room to correct."""

    long_budget: int = LONG_BUDGET
    """A planner row's episodes may run this many steps (or their own budget, if larger), and
    success is read off the same episodes at their budget, at :data:`FIXED_BUDGET` and at this
    one (:attr:`long_rate_key`). At least :data:`FIXED_BUDGET`; the quick profile uses it, since
    a failed episode runs to this budget."""

    @property
    def long_rate_key(self) -> str:
        """The summary key of success at :attr:`long_budget`: ``success_rate_<long_budget>``."""
        return f"success_rate_{self.long_budget}"

    def __post_init__(self) -> None:
        _positive_int("pairs", self.pairs)
        _distinct_tuple("training_seeds", self.training_seeds, int)
        for seed in self.training_seeds:
            _non_negative_int("training_seeds entry", seed)
        _distinct_tuple("mazes", self.mazes, str)
        _non_negative_int("pair_seed", self.pair_seed)
        # Bounded so that a budget is always a modest positive step count.
        if not isinstance(self.budget_factor, float) or not 1.0 <= self.budget_factor <= 100.0:
            raise ValueError(
                f"budget_factor must be a float in [1, 100]; got {self.budget_factor!r}"
            )
        if (
            isinstance(self.budget_extra, bool)
            or not isinstance(self.budget_extra, int)
            or not 0 <= self.budget_extra <= 10_000
        ):
            raise ValueError(
                f"budget_extra must be an int in [0, 10000]; got {self.budget_extra!r}"
            )
        if (
            isinstance(self.long_budget, bool)
            or not isinstance(self.long_budget, int)
            or not FIXED_BUDGET <= self.long_budget <= 10_000
        ):
            raise ValueError(
                f"long_budget must be an int in [{FIXED_BUDGET}, 10000]; got {self.long_budget!r}"
            )
