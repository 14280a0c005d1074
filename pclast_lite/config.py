"""Profiles, per-stage configuration and the one :class:`Settings` object that holds them all.

``PCLAST_PROFILE`` chooses the profile: ``full`` (the paper's protocol; the default) or ``quick``
(small sizes for tests). Each stage has one frozen dataclass whose defaults are the paper's
settings where it states them; a profile changes sizes only, and every size a profile sets is
in :data:`PROFILE_SIZES`, the one table of profiles. :meth:`Settings.for_profile` builds every
stage's configuration from it once, and that object is passed down to whatever runs a stage.
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, ClassVar

from pclast_lite.envs.exo_maze import check_layout

PROFILE_SIZES: dict[str, dict[str, dict[str, Any]]] = {
    "full": {
        "data": {"num_transitions": 500_000},
        "train": {"steps": 5000},
        "probe": {"steps": 8000},
        "eval": {"pairs": 100, "training_seeds": (0, 1, 2)},
        "ppo": {"image_steps": 1_000_000, "representation_steps": 100_000},
        "cql": {"gradient_steps": 20_000},
        "rig": {"env_steps": 50_000},
        "planning_data": {"num_transitions": 500_000},
        "planning_train": {"steps": 5000},
        "refine": {"forward_steps": 20_000, "inverse_steps": 5000},
        "map_fit": {"steps": 5000},
        "forward_study": {"lengths": (5000, 20_000, 50_000), "design_steps": 20_000},
        "exo": {
            "walk_transitions": 200_000,
            "quality_transitions": 100_000,
            "representation_steps": 1500,
            "cql_steps": 1500,
            "probe_steps": 3000,
            "pairs": 100,
        },
    },
    "quick": {
        "data": {"num_transitions": 100_000},
        "train": {"steps": 1000},
        "probe": {"steps": 2000},
        "eval": {"pairs": 50, "training_seeds": (0,), "mazes": ("hallway",)},
        "ppo": {"image_steps": 4096, "representation_steps": 4096, "curve_points": 2},
        "cql": {"gradient_steps": 200, "curve_points": 2},
        "rig": {"env_steps": 1500, "learning_starts": 500, "vae_steps": 200, "curve_points": 2},
        # The planner's model is the full one in every profile: a 1000-step model cannot plan
        # (README, "Deviations"), so quick trims mazes, seeds and pairs instead.
        "planning_data": {"num_transitions": 500_000},
        "planning_train": {"steps": 5000},
        "refine": {"forward_steps": 3000, "inverse_steps": 3000},
        "map_fit": {"steps": 200},
        "ablation": {
            "mazes": ("hallway",),
            "seeds": (0,),
            # table2's "psi" would repeat kmax 10's run: the same model scored by the same planner.
            "studies": ("clusters", "maps", "kmax"),
            "cluster_counts": (8, 32),
            "map_variants": ("joint", "quasimetric"),
            "k_max_values": (10,),
            "random_pairs": 500,
            "local_pairs": 500,
            "wall_pairs": 300,
            "fragmentation_states": 20_000,
        },
        "forward_study": {"lengths": (500, 1000, 3000), "design_steps": 500},
        "exo": {
            "walk_transitions": 30_000,
            "quality_transitions": 5000,
            "representation_steps": 200,
            "cql_steps": 20,
            "probe_steps": 500,
            "pairs": 10,
        },
        "arm": {
            "walk_transitions": 30_000,
            "train_steps": 400,
            "batch_size": 128,
            "compare_steps": 30,
            "probe_steps": 500,
            "probe_states": 5000,
            "cluster_states": 5000,
            "pairs": 5,
            "planner_rows": ("2-level + PCLaSt",),
            "baseline_seeds": (),
        },
    },
}
"""The profiles: for each, the fields each stage's configuration sets away from its defaults."""

ENCODER_NAMES = ("compact", "mixer", "pooled", "cnn")
"""The accepted :attr:`ModelConfig.encoder` values."""

CONTRASTIVE_TARGETS = ("psi", "phi")
"""The accepted :attr:`ModelConfig.contrastive_on` values."""

PROFILES = tuple(PROFILE_SIZES)
"""The accepted values of ``PCLAST_PROFILE``."""

DEFAULT_PROFILE = PROFILES[0]
"""The profile when ``PCLAST_PROFILE`` is unset: the paper's protocol. Its figures and results
are the committed ones; any other profile writes beneath a folder named after itself."""


def current_profile() -> str:
    """The profile named by ``PCLAST_PROFILE`` (:data:`DEFAULT_PROFILE` when unset or empty)."""
    value = os.environ.get("PCLAST_PROFILE", "").strip().lower() or DEFAULT_PROFILE
    if value not in PROFILES:
        raise ValueError(f"PCLAST_PROFILE must be one of {PROFILES}; got {value!r}")
    return value


class _Config:
    """Shared behaviour of the stage configurations."""

    ADDED_LATER: ClassVar[tuple[str, ...]] = ()
    """Fields added after results and caches were first recorded with this configuration:
    :meth:`to_dict` leaves each out while it holds its default (the behaviour from before it
    existed), so the committed records and the cache keys written before it stay valid; loading
    a dict without it gives the default back."""

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-ready dict (without :attr:`ADDED_LATER` fields at default)."""
        values = asdict(self)  # type: ignore[call-overload]
        for item in fields(self):  # type: ignore[arg-type]
            if item.name in self.ADDED_LATER and values[item.name] == item.default:
                del values[item.name]
        return values


@dataclass(frozen=True)
class DataConfig(_Config):
    """How the offline dataset of random-policy transitions is collected (paper §4.1)."""

    num_transitions: int
    """Length of the single random walk: 500K in the paper."""

    seed: int = 0
    """Seed of the walk's start and actions."""

    def __post_init__(self) -> None:
        _positive_int("num_transitions", self.num_transitions)
        _non_negative_int("seed", self.seed)


@dataclass(frozen=True)
class ModelConfig(_Config):
    """Architecture and loss weights of φ, f_AC, ψ, δ and the probe (paper Appendix)."""

    ADDED_LATER: ClassVar[tuple[str, ...]] = ("contrastive_on",)

    encoder: str = "compact"
    """For the mazes' one-hot images ``compact`` (linear first layer; fast on CPU) or ``mixer``
    (the paper's MLP-Mixer); for the arm's RGB images ``pooled`` or ``cnn``."""

    latent_dim: int = 256
    """Size of the latent state ŝ = φ(x)."""

    k_max: int = 10
    """Largest look-ahead k of the multi-step inverse model; k ~ U(1, k_max) (paper eq. 2)."""

    k_embedding: int = 45
    """Size of the embedding of k fed to f_AC."""

    inverse_hidden: int = 256
    """Width of f_AC's first layer and residual unit."""

    action_bins: int = 20
    """Bins per action coordinate of f_AC's categorical head."""

    mse_weight: float = 10.0
    """Weight of f_AC's continuous-action squared error (paper eq. 1)."""

    ce_weight: float = 0.01
    """Weight of f_AC's categorical cross-entropy."""

    map_hidden: int = 512
    """Width of the two hidden layers of ψ."""

    map_dim: int = 32
    """Size of the PCLaSt state s̄ = ψ(ŝ)."""

    d_m: int = 2
    """Positives are x_{t+d} with d ~ U(1, d_m) (paper eq. 5)."""

    contrastive_on: str = "psi"
    """``psi``: PCLaSt, eq. (5) fits a separate map ψ on φ(·).detach(); ``phi``: the paper's
    Table 2 ablation, eq. (5) applied to φ itself (ψ is the identity and the loss reaches φ)."""

    forward_hidden: int = 512
    """Width of the three hidden layers of δ."""

    def __post_init__(self) -> None:
        if self.encoder not in ENCODER_NAMES:
            raise ValueError(f"encoder must be one of {ENCODER_NAMES}; got {self.encoder!r}")
        if self.contrastive_on not in CONTRASTIVE_TARGETS:
            raise ValueError(
                f"contrastive_on must be one of {CONTRASTIVE_TARGETS}; got {self.contrastive_on!r}"
            )
        for name in ("latent_dim", "k_max", "k_embedding", "inverse_hidden", "action_bins"):
            _positive_int(name, getattr(self, name))
        for name in ("map_hidden", "map_dim", "d_m", "forward_hidden"):
            _positive_int(name, getattr(self, name))
        for name in ("mse_weight", "ce_weight"):
            _non_negative_float(name, getattr(self, name))


@dataclass(frozen=True)
class TrainConfig(_Config):
    """How φ, f_AC, ψ, δ and the probe are trained, jointly (paper Appendix)."""

    steps: int
    """Gradient steps of the joint objective."""

    batch_size: int = 512
    """Transitions per step (paper: 512)."""

    lr: float = 1e-3
    """Adam learning rate (paper: 1e-3)."""

    seed: int = 0
    """Seed of initialisation and batch sampling."""

    log_every: int = 50
    """Steps between two entries of the loss log."""

    def __post_init__(self) -> None:
        for name in ("steps", "batch_size", "log_every"):
            _positive_int(name, getattr(self, name))
        _non_negative_int("seed", self.seed)
        _positive_float("lr", self.lr)


@dataclass(frozen=True)
class ProbeConfig(_Config):
    """A probe fitted after training on frozen φ, to measure what φ knows about the position."""

    steps: int
    """Adam steps, with a cosine-decaying learning rate."""

    batch_size: int = 1024
    """Latents per step."""

    lr: float = 3e-3
    """Initial learning rate."""

    seed: int = 0
    """Seed of initialisation and batch sampling."""

    def __post_init__(self) -> None:
        _positive_int("steps", self.steps)
        _positive_int("batch_size", self.batch_size)
        _non_negative_int("seed", self.seed)
        _positive_float("lr", self.lr)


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
        if not self.clusters or any(not isinstance(k, int) or k < 2 for k in self.clusters):
            raise ValueError(f"clusters must be ints >= 2; got {self.clusters!r}")
        if list(self.clusters) != sorted(set(self.clusters), reverse=True):
            raise ValueError(
                f"clusters must be strictly decreasing (finest first); got {self.clusters}"
            )
        if not 0.0 < self.nucleus <= 1.0:
            raise ValueError(f"nucleus must be in (0, 1]; got {self.nucleus!r}")
        _non_negative_int("seed", self.seed)


SOLVER_NAMES = ("cem", "adam")
"""The accepted values of :attr:`PlannerConfig.solver`."""

PLANNER_CHOICES: dict[str, tuple[str, ...]] = {
    "networks": ("joint", "refined"),
    "finish": ("none", "phi_target", "inverse"),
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
    model refitted on the frozen φ afterwards (:mod:`pclast_lite.refine`, notebook 04)."""

    finish: str = "inverse"
    """The last step: ``none`` (the paper: the same cost to the end), ``phi_target`` (the
    official code: once in the goal's finest cluster, the cost is ‖ŝ − φ(x_goal)‖²) or
    ``inverse`` (once ψ rates the goal reachable, P(y = 1) > ½ of eq. 3, the action is the
    one-step inverse model's f(φ(x_t), φ(x_goal)))."""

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


@dataclass(frozen=True)
class RefineConfig(_Config):
    """δ and a one-step inverse model refitted on the trained, frozen φ (beyond the paper)."""

    forward_steps: int
    """Adam steps of δ (notebook 04 measures 5K, 20K and 50K)."""

    inverse_steps: int
    """Adam steps of the one-step inverse model (eq. 1 with k = 1)."""

    batch_size: int = 512
    """Transitions per step (the joint training's)."""

    lr: float = 1e-3
    """Initial learning rate; it decays to 0 on a cosine."""

    forward_hidden: int = 512
    """Width of δ's hidden layers (the paper's δ)."""

    forward_loss: str = "mse"
    """``mse``: §3.4's squared error; ``nll``: the Gaussian likelihood of the joint training."""

    forward_residual: bool = True
    """Predict φ(x_{t+1}) as φ(x_t) + Δ (the joint δ's form) or directly."""

    forward_horizon: int = 1
    """Steps of δ's own rollout the loss covers: 1 is one-step prediction; H > 1 feeds δ its
    predictions along H consecutive walk actions and sums the errors, so that it learns what
    planning asks of it (a multi-step rollout loss)."""

    seed: int = 0
    """Seed of initialisation and batch sampling."""

    log_every: int = 500
    """Steps between two entries of the loss logs."""

    def __post_init__(self) -> None:
        for name in ("forward_steps", "inverse_steps", "batch_size", "forward_hidden"):
            _positive_int(name, getattr(self, name))
        _positive_int("forward_horizon", self.forward_horizon)
        if self.forward_loss not in ("mse", "nll"):
            raise ValueError(f"forward_loss must be 'mse' or 'nll'; got {self.forward_loss!r}")
        if not isinstance(self.forward_residual, bool):
            raise ValueError(
                f"forward_residual must be True or False; got {self.forward_residual!r}"
            )
        _positive_int("log_every", self.log_every)
        _non_negative_int("seed", self.seed)
        _positive_float("lr", self.lr)


MAP_OBJECTIVES = ("contrastive", "quasimetric")
"""The accepted :attr:`MapFitConfig.objective` values."""

NEGATIVES = ("random", "hard")
"""The accepted :attr:`MapFitConfig.negatives` values."""


@dataclass(frozen=True)
class MapFitConfig(_Config):
    """A map ψ refitted on a trained, frozen φ (:mod:`pclast_lite.map_fit`; the ablations)."""

    steps: int
    """Adam steps (the joint training's ψ gets 5000)."""

    objective: str = "contrastive"
    """``contrastive``: the paper's eq. (3)-(6); ``quasimetric``: distances of at most one per
    transition with random pairs pushed apart (beyond the paper, after QRL)."""

    d_m: int = 2
    """Contrastive positives are x_{t+d} with d ~ U(1, d_m) (paper eq. 5)."""

    negatives: str = "random"
    """Contrastive negatives: ``random`` (x_r, r uniform over the walk; the paper) or ``hard``
    (of :attr:`hard_candidates` random states, the one ψ currently places closest)."""

    hard_candidates: int = 8
    """Random states a hard negative is chosen from."""

    offset: float = 40.0
    """Quasimetric: distances (in steps) beyond which random pairs are no longer pushed apart;
    well above the longest shortest path of the mazes (about 11, 8 and 15 steps of 0.2 in
    Hallway, Rooms and Spiral), so no true distance saturates."""

    tolerance: float = 0.25
    """Quasimetric: the constraint E[relu(d(x_t, x_{t+1}) − 1)²] ≤ tolerance² (QRL's ε)."""

    batch_size: int = 512
    """Anchors per step (the joint training's)."""

    lr: float = 1e-3
    """Initial learning rate; it decays to 0 on a cosine."""

    seed: int = 0
    """Seed of initialisation and batch sampling."""

    log_every: int = 500
    """Steps between two entries of the loss log."""

    def __post_init__(self) -> None:
        for name in ("steps", "d_m", "hard_candidates", "batch_size", "log_every"):
            _positive_int(name, getattr(self, name))
        if self.objective not in MAP_OBJECTIVES:
            raise ValueError(f"objective must be one of {MAP_OBJECTIVES}; got {self.objective!r}")
        if self.negatives not in NEGATIVES:
            raise ValueError(f"negatives must be one of {NEGATIVES}; got {self.negatives!r}")
        for name in ("offset", "tolerance", "lr"):
            _positive_float(name, getattr(self, name))
        _non_negative_int("seed", self.seed)


STUDIES = ("clusters", "maps", "kmax", "table2")
"""The studies of the ablation sweep (:mod:`pclast_lite.ablations`), cheapest first."""

MAP_VARIANTS: dict[str, dict[str, Any] | None] = {
    "joint": None,
    "dm1": {"d_m": 1},
    "dm2": {},
    "dm4": {"d_m": 4},
    "dm8": {"d_m": 8},
    "dm2-hard": {"negatives": "hard"},
    "quasimetric": {"objective": "quasimetric"},
}
"""The maps the ``maps`` study compares: ``joint`` is the ψ trained with φ; every other is a ψ
refitted on the frozen φ with ``Settings.map_fit`` changed by these fields."""


@dataclass(frozen=True)
class AblationConfig(_Config):
    """The ablation sweep (paper §4.7, and a quasimetric map beyond it): its grid and the
    measurements every run takes."""

    mazes: tuple[str, ...] = ("hallway", "rooms", "spiral")
    """Mazes of the grid."""

    seeds: tuple[int, ...] = (0, 1, 2)
    """Training seeds of the grid (the paper's 3, which the full profile runs), but see
    :attr:`one_seed_studies`."""

    one_seed_studies: tuple[str, ...] = ("maps",)
    """Studies run on the first of :attr:`seeds` only: ``maps``, which the paper does not run,
    compares ψ's settings with each other on one planning model (README "Deviations")."""

    studies: tuple[str, ...] = STUDIES
    """Which of :data:`STUDIES` the grid holds."""

    cluster_counts: tuple[int, ...] = (8, 16, 32, 64, 128, 256)
    """``clusters``: the 2-level planner's k (paper Fig. 9)."""

    map_variants: tuple[str, ...] = tuple(MAP_VARIANTS)
    """``maps``: the maps compared (names of :data:`MAP_VARIANTS`)."""

    k_max_values: tuple[int, ...] = (1, 2, 5, 10, 20, 50)
    """``kmax``: K_max of the multi-step inverse model (paper Fig. 8; 1 is a one-step model)."""

    contrastive_targets: tuple[str, ...] = CONTRASTIVE_TARGETS
    """``table2``: where eq. (5) is applied (paper Table 2: ψ on φ.detach(), or φ itself)."""

    trained_planner: str = "paper"
    """The planner that scores the models ``kmax`` and ``table2`` train: ``paper``
    (:meth:`PlannerConfig.paper`, the joint networks, as the paper's Fig. 8 and Table 2) or
    ``default`` (``Settings.planner``: refitted δ and f₁, about 40 more minutes per model)."""

    random_pairs: int = 2000
    """Uniform pairs of free positions for the Spearman correlation with the geodesic."""

    local_pairs: int = 2000
    """Pairs within :attr:`local_radius` of geodesic distance (the local Spearman)."""

    local_radius: float = 0.3
    """Largest geodesic distance of a local pair."""

    wall_pairs: int = 1000
    """Pairs closer than 0.15 whose straight segment crosses a wall (as in notebook 02)."""

    fragmentation_states: int = 100_000
    """Walk states clustered for the fragmentation (notebook 03's measure)."""

    fragmentation_clusters: int = 16
    """k of the k-means whose fragmentation is measured."""

    def __post_init__(self) -> None:
        if not self.mazes or not self.seeds:
            raise ValueError("mazes and seeds must each name at least one entry")
        for seed in self.seeds:
            _non_negative_int("seeds entry", seed)
        if not self.studies:
            raise ValueError(f"studies must be taken from {STUDIES}; got {self.studies!r}")
        for name in ("studies", "one_seed_studies"):
            chosen = getattr(self, name)
            if any(s not in STUDIES for s in chosen):
                raise ValueError(f"{name} must be taken from {STUDIES}; got {chosen!r}")
        for k in self.cluster_counts:
            if not isinstance(k, int) or k < 2:
                raise ValueError(f"cluster_counts must be ints >= 2; got {self.cluster_counts!r}")
        for name in self.map_variants:
            if name not in MAP_VARIANTS:
                raise ValueError(
                    f"map_variants must be taken from {list(MAP_VARIANTS)}; got {name!r}"
                )
        for k in self.k_max_values:
            _positive_int("k_max_values entry", k)
        for target in self.contrastive_targets:
            if target not in CONTRASTIVE_TARGETS:
                raise ValueError(
                    f"contrastive_targets must be taken from {CONTRASTIVE_TARGETS}; got {target!r}"
                )
        for name in (
            "random_pairs",
            "local_pairs",
            "wall_pairs",
            "fragmentation_states",
            "fragmentation_clusters",
        ):
            _positive_int(name, getattr(self, name))
        _positive_float("local_radius", self.local_radius)
        if self.trained_planner not in ("paper", "default"):
            raise ValueError(
                f"trained_planner must be 'paper' or 'default'; got {self.trained_planner!r}"
            )


@dataclass(frozen=True)
class ForwardStudyConfig(_Config):
    """Notebook 04's study of the refitted δ: training lengths and the designs' length."""

    lengths: tuple[int, ...]
    """Refitting steps of the length ladder (the full profile: 5K, 20K, 50K)."""

    design_steps: int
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


@dataclass(frozen=True)
class EvalConfig(_Config):
    """The planning harness: evaluation pairs, step budget and training seeds."""

    pairs: int
    """Start/goal pairs per maze, drawn uniformly from free space (paper: 100)."""

    training_seeds: tuple[int, ...]
    """Seeds of the trained models a result averages over (paper: 5; the full profile: 3)."""

    mazes: tuple[str, ...] = ("hallway", "rooms", "spiral")
    """Mazes the planning notebooks evaluate."""

    pair_seed: int = 2024
    """Seed of the evaluation pairs; the same pairs serve every planner and model."""

    budget_factor: float = 2.0
    """An episode may take ``ceil(budget_factor · optimal) + budget_extra`` steps."""

    budget_extra: int = 10
    """Added to the scaled optimum, so that short trips still leave room to correct."""

    def __post_init__(self) -> None:
        _positive_int("pairs", self.pairs)
        if not self.training_seeds:
            raise ValueError("training_seeds must name at least one seed")
        for seed in self.training_seeds:
            _non_negative_int("training_seeds entry", seed)
        if not self.mazes or not all(isinstance(m, str) for m in self.mazes):
            raise ValueError(f"mazes must name at least one maze; got {self.mazes!r}")
        _non_negative_int("pair_seed", self.pair_seed)
        if not isinstance(self.budget_factor, float) or not 1.0 <= self.budget_factor < math.inf:
            raise ValueError(
                f"budget_factor must be a finite float >= 1; got {self.budget_factor!r}"
            )
        if not isinstance(self.budget_extra, int) or self.budget_extra < 0:
            raise ValueError(f"budget_extra must be a non-negative int; got {self.budget_extra!r}")


@dataclass(frozen=True)
class PPOConfig(_Config):
    """Goal-conditioned PPO (stable-baselines3) for the PPO rows of paper Table 1."""

    image_steps: int
    """Environment steps of PPO on images (paper §4.2: 1M)."""

    representation_steps: int
    """Environment steps of PPO on a frozen ACRO or PCLaSt representation (paper: 100K)."""

    n_envs: int = 8
    """Environments stepped together; each update uses ``n_envs · n_steps`` transitions."""

    n_steps: int = 256
    """Steps per environment between updates."""

    batch_size: int = 256
    """Minibatch size of the PPO update."""

    epochs: int = 10
    """Passes over each rollout."""

    learning_rate: float = 3e-4
    """Adam's learning rate."""

    gamma: float = 0.99
    """Discount factor."""

    hidden: int = 256
    """Width of the two hidden layers of the policy and the value network."""

    episode_steps: int = 100
    """Length of a training episode (the environment's default truncation)."""

    curve_points: int = 10
    """Evaluations along training that make the learning curve."""

    def __post_init__(self) -> None:
        for name in ("image_steps", "representation_steps", "n_envs", "n_steps"):
            _positive_int(name, getattr(self, name))
        for name in ("batch_size", "epochs", "hidden", "episode_steps", "curve_points"):
            _positive_int(name, getattr(self, name))
        _positive_float("learning_rate", self.learning_rate)
        _unit_interval("gamma", self.gamma)
        if self.batch_size > self.n_envs * self.n_steps:
            raise ValueError(
                f"batch_size must be at most n_envs · n_steps, the transitions of one rollout; "
                f"got {self.batch_size} > {self.n_envs} · {self.n_steps}"
            )


@dataclass(frozen=True)
class CQLConfig(_Config):
    """Goal-conditioned conservative Q-learning (Kumar et al., 2020) on the offline walk."""

    gradient_steps: int
    """Updates of the critics and the actor."""

    batch_size: int = 256
    """Transitions per update."""

    hidden: int = 128
    """Width of the two hidden layers of the actor and of each critic (the CQL paper: 256)."""

    critic_lr: float = 3e-4
    """Adam's learning rate of the twin critics."""

    actor_lr: float = 1e-4
    """Adam's learning rate of the actor and of the entropy temperature."""

    gamma: float = 0.99
    """Discount factor."""

    tau: float = 0.005
    """Polyak rate of the target critics."""

    conservative_weight: float = 5.0
    """Weight of the CQL(H) term ``logsumexp_a Q(s, a) − Q(s, a_data)``; 0 gives offline SAC."""

    conservative_samples: int = 4
    """Actions per state, per source (uniform, π at s, π at s'), in the log-sum-exp (paper: 10)."""

    entropy_in_target: bool = False
    """Back up SAC's entropy bonus ``−α log π`` in the Bellman target. Off by default, as in the
    CQL authors' ``ConservativeSAC``: with a reward of 1 that ends the episode, the bonus earned
    on every step of the ``1 / (1 − γ)``-step horizon outweighs reaching the goal."""

    relabel_next: float = 0.2
    """Share of goals set to the transition's own next state (reward 1)."""

    relabel_future: float = 0.5
    """Share of goals set to a later state of the walk, ``k ~ Geometric(1 − gamma)`` ahead."""

    curve_points: int = 10
    """Evaluations along training that make the learning curve."""

    def __post_init__(self) -> None:
        for name in ("gradient_steps", "batch_size", "hidden", "conservative_samples"):
            _positive_int(name, getattr(self, name))
        _positive_int("curve_points", self.curve_points)
        for name in ("critic_lr", "actor_lr"):
            _positive_float(name, getattr(self, name))
        # 0 is allowed: CQL without its conservative term is plain offline SAC, the ablation.
        _non_negative_float("conservative_weight", self.conservative_weight)
        for name in ("gamma", "tau"):
            _unit_interval(name, getattr(self, name))
        if not isinstance(self.entropy_in_target, bool):
            value = self.entropy_in_target
            raise ValueError(f"entropy_in_target must be True or False; got {value!r}")
        for name in ("relabel_next", "relabel_future"):
            value = getattr(self, name)
            if not isinstance(value, float) or not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be a float in [0, 1]; got {value!r}")
        if self.relabel_next + self.relabel_future > 1.0:
            raise ValueError(
                "relabel_next + relabel_future must be at most 1 (the rest are random goals); "
                f"got {self.relabel_next} + {self.relabel_future}"
            )


@dataclass(frozen=True)
class RIGConfig(_Config):
    """RL with Imagined Goals (Nair et al., 2018): SAC with hindsight goals in a latent space."""

    env_steps: int
    """Environment steps of SAC."""

    learning_starts: int = 1000
    """Random-action steps before the first update."""

    update_every: int = 2
    """Environment steps per SAC update (stable-baselines3's ``train_freq``)."""

    batch_size: int = 256
    """Transitions per SAC update."""

    hidden: int = 256
    """Width of the two hidden layers of the actor and the critics."""

    learning_rate: float = 3e-4
    """Adam's learning rate of SAC."""

    gamma: float = 0.98
    """Discount factor (shorter than PPO's: the episodes are 50 steps)."""

    relabelled_goals: int = 4
    """Hindsight goals per real one (HER's ``future`` strategy)."""

    episode_steps: int = 50
    """Length of a training episode; RIG has no reward signal to end one earlier."""

    vae_latent: int = 16
    """Size of the VAE's latent code (the RIG row's representation)."""

    vae_steps: int = 3000
    """Training steps of the VAE on images of the offline walk."""

    vae_batch: int = 256
    """Images per VAE step."""

    vae_hidden: int = 256
    """Width of the VAE's encoder and decoder hidden layers (φ's encoder width)."""

    vae_lr: float = 1e-3
    """Adam's learning rate of the VAE."""

    vae_beta: float = 0.1
    """Weight of the VAE's KL term. Not 1: for a one-hot image the ELBO is −log(free pixels)
    with or without a code, so at 1 nothing rewards a code that identifies the pixel and the
    VAE can collapse to the marginal, keeping no position."""

    curve_points: int = 10
    """Evaluations along training that make the learning curve."""

    def __post_init__(self) -> None:
        for name in ("env_steps", "update_every", "batch_size", "hidden", "relabelled_goals"):
            _positive_int(name, getattr(self, name))
        for name in ("episode_steps", "vae_latent", "vae_steps", "vae_batch", "curve_points"):
            _positive_int(name, getattr(self, name))
        _positive_int("vae_hidden", self.vae_hidden)
        _positive_float("vae_lr", self.vae_lr)
        _non_negative_int("learning_starts", self.learning_starts)
        _positive_float("learning_rate", self.learning_rate)
        if self.learning_starts < self.episode_steps:
            raise ValueError(
                "learning_starts must be at least episode_steps: hindsight goals come from "
                f"finished episodes; got {self.learning_starts} < {self.episode_steps}"
            )
        _positive_float("vae_beta", self.vae_beta)
        _unit_interval("gamma", self.gamma)


@dataclass(frozen=True)
class ExoConfig(_Config):
    """The exogenous-noise experiment of notebook 07 (paper §4.6, on a maze)."""

    walk_transitions: int
    """Length of the random walk every representation is trained on."""

    quality_transitions: int
    """Length of each offline-RL dataset (expert, medium, medium-expert)."""

    representation_steps: int
    """Gradient steps of every representation (the same budget for all six)."""

    cql_steps: int
    """CQL updates per (representation, dataset quality)."""

    probe_steps: int
    """Adam steps of each probe fitted on frozen features (agent, distractor)."""

    pairs: int
    """Start/goal pairs of every evaluation (offline RL and planner)."""

    maze: str = "hallway"
    """The maze the agent moves in; the distractors walk in the same layout."""

    grid: int = 4
    """Tiles per side of the observation (paper: 4 × 4); must divide 100."""

    distractors: int = 3
    """Exogenous point masses, each in its own tile (paper: 3)."""

    layout_seed: int = 0
    """Seed of the distractors' tiles, shared by the datasets and the evaluation environment."""

    episode_steps: int = 100
    """Longest episode of the expert and medium policies before a new goal is drawn."""

    random_share: float = 0.5
    """Probability that the medium policy takes a uniformly random action."""

    batch_size: int = 512
    """Transitions per representation step (as φ's training)."""

    lr: float = 1e-3
    """Adam's learning rate of every representation (as φ's training)."""

    temperature: float = 0.1
    """Temperature of the InfoNCE losses (DRIML, CURL)."""

    curl_shift: int = 4
    """Largest shift in pixels of CURL's random-translation augmentation."""

    curl_momentum: float = 0.95
    """Polyak rate of CURL's key encoder (its exponential moving average keeps this share)."""

    clusters: int = 16
    """k of the k-means clusters whose fragmentation is measured."""

    seed: int = 0
    """Seed of the datasets, of every training and of the evaluation environment."""

    def __post_init__(self) -> None:
        for name in ("walk_transitions", "quality_transitions", "representation_steps"):
            _positive_int(name, getattr(self, name))
        for name in ("cql_steps", "probe_steps", "pairs", "episode_steps", "batch_size"):
            _positive_int(name, getattr(self, name))
        for name in ("grid", "clusters"):
            _positive_int(name, getattr(self, name))
        for name in ("distractors", "layout_seed", "curl_shift", "seed"):
            _non_negative_int(name, getattr(self, name))
        check_layout(self.grid, self.distractors)  # the environment's own rule
        _unit_interval("random_share", self.random_share)
        _unit_interval("curl_momentum", self.curl_momentum)
        _positive_float("lr", self.lr)
        _positive_float("temperature", self.temperature)


@dataclass(frozen=True)
class ArmConfig(_Config):
    """Notebook 08's planar arm (the Sawyer-Reach column of paper Table 1)."""

    walk_transitions: int = 500_000
    """Length of the arm's random walk (the mazes' 500K, paper §4.1)."""

    encoder: str = "pooled"
    """φ's encoder of the RGB images: ``pooled`` or ``cnn`` (notebook 08 measures both)."""

    train_steps: int = 2500
    """Joint training steps of φ, f_AC, ψ, δ and the probe on the arm's walk."""

    batch_size: int = 256
    """Transitions per training step (each renders five batches of images)."""

    compare_steps: int = 400
    """Training steps of the encoder comparison (both encoders, same data and seed)."""

    probe_steps: int = 3000
    """Adam steps of the end-effector probe on frozen φ."""

    probe_states: int = 30_000
    """Walk states the probe is fitted (80 %) and tested (20 %) on."""

    cluster_states: int = 50_000
    """Walk states clustered for the figures and the purity measure."""

    clusters: int = 16
    """k of the figures' k-means on ψ."""

    pairs: int = 50
    """Start and goal poses of the planner evaluation (half the mazes' 100: each of the eight
    planner runs renders and encodes an image per step)."""

    planner_rows: tuple[str, ...] = (
        "low-level + ACRO cost",
        "low-level + PCLaSt",
        "2-level + PCLaSt",
        "5-level + PCLaSt",
    )
    """The planner rows of Table 1 run on the arm (names of ``planning.PLANNER_ROWS``)."""

    obstacles: tuple[tuple[float, float, float, float], ...] = ()
    """Boxes on the table (none in the Sawyer-Reach stand-in)."""

    seed: int = 0
    """Seed of the walk and of training."""

    baseline_seeds: tuple[int, ...] = (0,)
    """Seeds of the arm's Table 1 baseline runs (:mod:`pclast_lite.sweep`); each trains the arm
    model of its seed for the ACRO and PCLaSt inputs. Empty: the grid leaves the arm out (the
    quick profile, whose arm rows the unit tests run)."""

    def __post_init__(self) -> None:
        if not isinstance(self.baseline_seeds, tuple):
            raise ValueError(f"baseline_seeds must be a tuple of ints; got {self.baseline_seeds!r}")
        for seed in self.baseline_seeds:
            _non_negative_int("baseline_seeds entry", seed)
        for name in ("walk_transitions", "train_steps", "batch_size", "compare_steps"):
            _positive_int(name, getattr(self, name))
        for name in ("probe_steps", "probe_states", "cluster_states", "clusters", "pairs"):
            _positive_int(name, getattr(self, name))
        _non_negative_int("seed", self.seed)
        if not self.planner_rows:
            raise ValueError("planner_rows must name at least one planner row")
        if self.encoder not in ("pooled", "cnn"):
            raise ValueError(
                f"encoder must be 'pooled' or 'cnn' (RGB encoders); got {self.encoder!r}"
            )

    @property
    def data(self) -> DataConfig:
        """The walk's :class:`DataConfig`."""
        return DataConfig(num_transitions=self.walk_transitions, seed=self.seed)

    def train(self, seed: int | None = None, steps: int | None = None) -> TrainConfig:
        """The :class:`TrainConfig` of the arm's model (``seed`` defaults to :attr:`seed`)."""
        return TrainConfig(
            steps=self.train_steps if steps is None else steps,
            batch_size=self.batch_size,
            seed=self.seed if seed is None else seed,
        )

    @property
    def probe(self) -> ProbeConfig:
        """The end-effector probe's :class:`ProbeConfig`."""
        return ProbeConfig(steps=self.probe_steps, seed=self.seed)


@dataclass(frozen=True)
class Settings:
    """Every stage's configuration for one profile; build it with :meth:`for_profile`.

    A function that runs a stage takes that stage's configuration; one that runs several (a
    sweep run, a notebook's grid of planners) takes this object, so the profile is expanded
    into configurations once, here, and travels as configurations, never as a name.
    """

    profile: str
    """The profile these settings were built for (recorded with every result)."""

    data: DataConfig
    """The offline walk of the representation notebooks (01-03)."""

    model: ModelConfig
    """The networks of φ, f_AC, ψ, δ and the probe (the same in every profile)."""

    train: TrainConfig
    """Joint training of the representation notebooks' models."""

    probe: ProbeConfig
    """The probe fitted on frozen φ."""

    planning_data: DataConfig
    """The walk of the planners' and baselines' models and of their abstractions."""

    planning_train: TrainConfig
    """Training of the planners' and baselines' models; its seed is set per training seed."""

    refine: RefineConfig
    """δ and the one-step inverse model refitted on the planning models' frozen φ."""

    map_fit: MapFitConfig
    """Maps ψ refitted on the planning models' frozen φ (the ablations)."""

    ablation: AblationConfig
    """The ablation sweep's grid and measurements (:mod:`pclast_lite.ablations`)."""

    forward_study: ForwardStudyConfig
    """Notebook 04's study of refitted forward models."""

    abstraction: AbstractionConfig
    """The abstraction levels of the n-level planner."""

    planner: PlannerConfig
    """The low-level planner."""

    eval: EvalConfig
    """The harness: evaluation pairs, step budget, mazes and training seeds."""

    ppo: PPOConfig
    """The PPO rows of Table 1."""

    cql: CQLConfig
    """The CQL rows of Table 1."""

    rig: RIGConfig
    """The RIG rows of Table 1."""

    exo: ExoConfig
    """Notebook 07's exogenous-noise experiment."""

    arm: ArmConfig
    """Notebook 08's planar arm."""

    @classmethod
    def for_profile(cls, profile: str | None = None) -> Settings:
        """The settings of ``profile`` (default: ``PCLAST_PROFILE``), from :data:`PROFILE_SIZES`."""
        profile = current_profile() if profile is None else profile
        if profile not in PROFILES:
            raise ValueError(f"profile must be one of {PROFILES}; got {profile!r}")
        sizes = PROFILE_SIZES[profile]
        return cls(
            profile=profile,
            data=DataConfig(**sizes["data"]),
            model=ModelConfig(**sizes.get("model", {})),
            train=TrainConfig(**sizes["train"]),
            probe=ProbeConfig(**sizes["probe"]),
            planning_data=DataConfig(**sizes["planning_data"]),
            planning_train=TrainConfig(**sizes["planning_train"]),
            refine=RefineConfig(**sizes["refine"]),
            map_fit=MapFitConfig(**sizes["map_fit"]),
            ablation=AblationConfig(**sizes.get("ablation", {})),
            forward_study=ForwardStudyConfig(**sizes["forward_study"]),
            abstraction=AbstractionConfig(**sizes.get("abstraction", {})),
            planner=PlannerConfig(**sizes.get("planner", {})),
            eval=EvalConfig(**sizes["eval"]),
            ppo=PPOConfig(**sizes["ppo"]),
            cql=CQLConfig(**sizes["cql"]),
            rig=RIGConfig(**sizes["rig"]),
            exo=ExoConfig(**sizes["exo"]),
            arm=ArmConfig(**sizes.get("arm", {})),
        )

    @property
    def output_subfolder(self) -> str:
        """Where under ``figures/`` and ``results/`` this profile writes (the default: nowhere)."""
        return "" if self.profile == DEFAULT_PROFILE else self.profile

    def planning_train_for(self, seed: int) -> TrainConfig:
        """:attr:`planning_train` with the training seed ``seed``."""
        return replace(self.planning_train, seed=seed)


def _positive_int(name: str, value: Any) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        raise ValueError(f"{name} must be a positive int; got {value!r}")


def _non_negative_int(name: str, value: Any) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or value < 0:
        raise ValueError(f"{name} must be a non-negative int; got {value!r}")


def _positive_float(name: str, value: Any) -> None:
    if not isinstance(value, float) or not 0.0 < value < math.inf:
        raise ValueError(f"{name} must be a positive, finite float; got {value!r}")


def _non_negative_float(name: str, value: Any) -> None:
    if not isinstance(value, float) or not 0.0 <= value < math.inf:
        raise ValueError(f"{name} must be a non-negative, finite float; got {value!r}")


def expect_type(name: str, value: Any, kind: type) -> None:
    """Raise ``TypeError`` unless ``value`` is a ``kind`` (a configuration passed by mistake)."""
    if not isinstance(value, kind):
        raise TypeError(f"{name} must be a {kind.__name__}; got {type(value).__name__} {value!r}")


def _unit_interval(name: str, value: Any) -> None:
    if not isinstance(value, float) or not 0.0 < value < 1.0:
        raise ValueError(f"{name} must be a float in (0, 1); got {value!r}")
