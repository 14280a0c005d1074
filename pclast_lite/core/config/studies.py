"""The studies' configurations: the ablation grid (:class:`AblationConfig`), the exogenous-noise
experiment (:class:`ExoConfig`) and the planar arm (:class:`ArmConfig`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from pclast_lite.core.config.base import (
    _Config,
    _distinct_tuple,
    _non_negative_float,
    _non_negative_int,
    _positive_float,
    _positive_int,
    _unit_interval,
)
from pclast_lite.core.config.planning import PLANNER_ROWS
from pclast_lite.core.config.representation import (
    CONTRASTIVE_TARGETS,
    DataConfig,
    ProbeConfig,
    TrainConfig,
)
from pclast_lite.envs.arm import PlanarArm
from pclast_lite.envs.exo_maze import check_layout
from pclast_lite.envs.maze import PRESETS

STUDIES = ("clusters", "maps", "kmax", "table2")
"""The studies of the ablation sweep (:mod:`pclast_lite.experiments.ablations`), cheapest first."""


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
        self._check_grid()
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

    def _check_grid(self) -> None:
        """The grid's tuples hold distinct, accepted entries: a string would be read letter by
        letter, and a repeat would make the same run twice."""
        for name, kind in (
            ("mazes", str),
            ("seeds", int),
            ("studies", str),
            ("cluster_counts", int),
            ("map_variants", str),
            ("k_max_values", int),
            ("contrastive_targets", str),
        ):
            _distinct_tuple(name, getattr(self, name), kind)
        if not isinstance(self.one_seed_studies, tuple):
            raise ValueError(
                f"one_seed_studies must be a tuple of study names (may be empty); got "
                f"{self.one_seed_studies!r}"
            )
        if self.one_seed_studies:
            _distinct_tuple("one_seed_studies", self.one_seed_studies, str)
        for name, accepted in (
            ("mazes", tuple(sorted(PRESETS))),
            ("studies", STUDIES),
            ("one_seed_studies", STUDIES),
            ("map_variants", tuple(MAP_VARIANTS)),
            ("contrastive_targets", CONTRASTIVE_TARGETS),
        ):
            unknown = [v for v in getattr(self, name) if v not in accepted]
            if unknown:
                raise ValueError(f"{name} must be taken from {list(accepted)}; got {unknown}")
        for seed in self.seeds:
            _non_negative_int("seeds entry", seed)
        if any(k < 2 for k in self.cluster_counts):
            raise ValueError(f"cluster_counts must be ints >= 2; got {self.cluster_counts!r}")
        for k in self.k_max_values:
            _positive_int("k_max_values entry", k)


DISTRACTOR_VARIANTS: dict[str, dict[str, Any]] = {
    "today": {},
    "weight-decay-1": {"encoder_weight_decay": 1.0},
    "weight-decay-3": {"encoder_weight_decay": 3.0},
    "weight-decay-10": {"encoder_weight_decay": 10.0},
    "group-lasso-1": {"group_lasso": 1.0},
    "group-lasso-3": {"group_lasso": 3.0},
    "group-lasso-10": {"group_lasso": 10.0},
    "vq-256": {"vq_codes": 256},
    "steps-5000": {"representation_steps": 5000},
}
"""The variants of the distractor study (:mod:`pclast_lite.experiments.distractors`): changes
to the profile's :class:`ExoConfig`, cheapest first.

* ``today``: notebook 07's training;
* ``weight-decay-λ``: AdamW's decay λ on φ; each step scales φ's weights by ``1 − lr · λ``
  (``10⁻³ λ``), so over 1500 steps a weight with no consistent gradient keeps e^{−1.5 λ} of
  itself;
* ``group-lasso-λ``: the proximal group lasso on the rows of φ's first layer; each step cuts
  every row's norm by ``lr · λ``, so an unsupported row (norm about 0.8 at initialisation) is
  zero after about 800 / λ steps;
* ``vq-256``: a vector-quantisation bottleneck of 256 codes after φ;
* ``steps-5000``: the main models' 5000 steps instead of 1500.
"""


@dataclass(frozen=True)
class ExoConfig(_Config):
    """The exogenous-noise experiment of notebook 07 (paper §4.6, on a maze).

    The last three fields are remedies for the distractors that ACRO's φ keeps (beyond the paper,
    :mod:`pclast_lite.experiments.distractors` measures them); at their defaults nothing changes.
    They apply to the inverse-model representations (``acro``, ``pclast``, ``inverse``).
    """

    ADDED_LATER: ClassVar[tuple[str, ...]] = (
        "encoder_weight_decay",
        "group_lasso",
        "vq_codes",
        "cluster_states",
    )

    walk_transitions: int = 200_000
    """Length of the random walk every representation is trained on."""

    quality_transitions: int = 100_000
    """Length of each offline-RL dataset (expert, medium, medium-expert)."""

    representation_steps: int = 1500
    """Gradient steps of every representation (the same budget for all six)."""

    cql_steps: int = 1500
    """CQL updates per (representation, dataset quality)."""

    probe_steps: int = 3000
    """Adam steps of each probe fitted on frozen features (agent, distractor)."""

    pairs: int = 100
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

    cluster_states: int = 100_000
    """Walk states whose clusters are measured (all, if the walk is shorter): as notebook 03,
    enough that a cluster's cells touch; with sparse samples every cluster looks fragmented."""

    seed: int = 0
    """Seed of the datasets, of every training and of the evaluation environment."""

    encoder_weight_decay: float = 0.0
    """Decoupled weight decay on φ (:attr:`TrainConfig.encoder_weight_decay`); 0: none."""

    group_lasso: float = 0.0
    """Group lasso on the rows of φ's first layer (:attr:`TrainConfig.first_layer_group_lasso`);
    0: none."""

    vq_codes: int = 0
    """Codes of a vector-quantisation bottleneck after φ (:attr:`ModelConfig.vq_codes`); 0: none."""

    def __post_init__(self) -> None:
        for name in ("walk_transitions", "quality_transitions", "representation_steps"):
            _positive_int(name, getattr(self, name))
        for name in ("cql_steps", "probe_steps", "pairs", "episode_steps", "batch_size"):
            _positive_int(name, getattr(self, name))
        for name in ("grid", "clusters", "cluster_states"):
            _positive_int(name, getattr(self, name))
        for name in ("distractors", "layout_seed", "curl_shift", "seed"):
            _non_negative_int(name, getattr(self, name))
        check_layout(self.grid, self.distractors)  # the environment's own rule
        if not isinstance(self.maze, str) or self.maze not in PRESETS:
            raise ValueError(
                f"maze must be one of the presets {sorted(PRESETS)}; got {self.maze!r}"
            )
        _unit_interval("random_share", self.random_share)
        _unit_interval("curl_momentum", self.curl_momentum)
        _positive_float("lr", self.lr)
        _positive_float("temperature", self.temperature)
        for name in ("encoder_weight_decay", "group_lasso"):
            _non_negative_float(name, getattr(self, name))
        _non_negative_int("vq_codes", self.vq_codes)

    @property
    def remedies(self) -> dict[str, float | int]:
        """The remedy fields set away from their defaults (empty: today's training)."""
        defaults = ExoConfig()
        names = ("encoder_weight_decay", "group_lasso", "vq_codes")
        return {n: getattr(self, n) for n in names if getattr(self, n) != getattr(defaults, n)}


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
    """Seeds of the arm's Table 1 baseline runs (:mod:`pclast_lite.experiments.table1`); each trains
    the arm model of its seed for the ACRO and PCLaSt inputs. Empty: the grid leaves the arm out
    (the quick profile, whose arm rows the unit tests run)."""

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
        _distinct_tuple("planner_rows", self.planner_rows, str)
        unknown = [row for row in self.planner_rows if row not in PLANNER_ROWS]
        if unknown:
            raise ValueError(f"planner_rows must be taken from {list(PLANNER_ROWS)}; got {unknown}")
        if self.encoder not in ("pooled", "cnn"):
            raise ValueError(
                f"encoder must be 'pooled' or 'cnn' (RGB encoders); got {self.encoder!r}"
            )
        if not isinstance(self.obstacles, tuple) or not all(
            isinstance(box, tuple) for box in self.obstacles
        ):
            raise ValueError(
                f"obstacles must be a tuple of (x_min, y_min, x_max, y_max) boxes; got "
                f"{self.obstacles!r}"
            )
        PlanarArm(self.obstacles)  # the arm's own rule: boxes on the table, clear of the base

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
