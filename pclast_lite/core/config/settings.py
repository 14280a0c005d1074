"""Profiles and the one :class:`Settings` object that holds every stage's configuration.

``PCLAST_PROFILE`` chooses the profile: ``full`` (the paper's protocol; the default) or ``quick``
(small sizes for tests). Each stage has one frozen dataclass whose defaults are the paper's
settings, so the full profile is ``Settings()``; another profile is built from it by typed
``dataclasses.replace`` calls that change sizes only (:func:`_quick`). :meth:`Settings.for_profile`
builds every stage's configuration once, and that object is passed down to whatever runs a stage.
This module is the one reader of ``PCLAST_PROFILE`` (:func:`current_profile`).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import MISSING, dataclass, field, fields, replace

from pclast_lite.core.config.base import expect_type
from pclast_lite.core.config.baselines import CQLConfig, PPOConfig, RIGConfig
from pclast_lite.core.config.planning import (
    AbstractionConfig,
    EvalConfig,
    ForwardStudyConfig,
    PlannerConfig,
)
from pclast_lite.core.config.representation import (
    DataConfig,
    LandingConfig,
    MapFitConfig,
    ModelConfig,
    ProbeConfig,
    RefineConfig,
    TrainConfig,
)
from pclast_lite.core.config.studies import (
    AblationConfig,
    ArmConfig,
    ExoConfig,
)

DEFAULT_PROFILE = "full"
"""The profile when ``PCLAST_PROFILE`` is unset: the paper's protocol. Its figures and results
are the committed ones; any other profile writes beneath a folder named after itself."""


def current_profile() -> str:
    """The profile named by ``PCLAST_PROFILE`` (:data:`DEFAULT_PROFILE` when unset or empty)."""
    value = os.environ.get("PCLAST_PROFILE", "").strip().lower() or DEFAULT_PROFILE
    if value not in PROFILES:
        raise ValueError(f"PCLAST_PROFILE must be one of {PROFILES}; got {value!r}")
    return value


@dataclass(frozen=True)
class Settings:
    """Every stage's configuration for one profile; build it with :meth:`for_profile`.

    A function that runs a stage takes that stage's configuration; one that runs several (a
    sweep run, a notebook's grid of planners) takes this object, so the profile is expanded
    into configurations once, here, and travels as configurations, never as a name.
    """

    profile: str = DEFAULT_PROFILE
    """The profile these settings were built for (recorded with every result)."""

    data: DataConfig = field(default_factory=DataConfig)
    """The offline walk of the representation notebooks (01-03)."""

    model: ModelConfig = field(default_factory=ModelConfig)
    """The networks of φ, f_AC, ψ, δ and the probe (the same in every profile)."""

    train: TrainConfig = field(default_factory=TrainConfig)
    """Joint training of the representation notebooks' models."""

    probe: ProbeConfig = field(default_factory=ProbeConfig)
    """The probe fitted on frozen φ."""

    planning_data: DataConfig = field(default_factory=DataConfig)
    """The walk of the planners' and baselines' models and of their abstractions."""

    planning_train: TrainConfig = field(default_factory=TrainConfig)
    """Training of the planners' and baselines' models; its seed is set per training seed."""

    refine: RefineConfig = field(default_factory=RefineConfig)
    """δ and the one-step inverse model refitted on the planning models' frozen φ."""

    landing: LandingConfig = field(default_factory=LandingConfig)
    """The landing model of the planner's last step (``PlannerConfig(finish="landing")``)."""

    map_fit: MapFitConfig = field(default_factory=MapFitConfig)
    """Maps ψ refitted on the planning models' frozen φ (the ablations)."""

    ablation: AblationConfig = field(default_factory=AblationConfig)
    """The ablation sweep's grid and measurements (:mod:`pclast_lite.experiments.ablations`)."""

    forward_study: ForwardStudyConfig = field(default_factory=ForwardStudyConfig)
    """Notebook 04's study of refitted forward models."""

    abstraction: AbstractionConfig = field(default_factory=AbstractionConfig)
    """The abstraction levels of the n-level planner."""

    planner: PlannerConfig = field(default_factory=PlannerConfig)
    """The low-level planner."""

    eval: EvalConfig = field(default_factory=EvalConfig)
    """The harness: evaluation pairs, step budget, mazes and training seeds."""

    ppo: PPOConfig = field(default_factory=PPOConfig)
    """The PPO rows of Table 1."""

    cql: CQLConfig = field(default_factory=CQLConfig)
    """The CQL rows of Table 1."""

    rig: RIGConfig = field(default_factory=RIGConfig)
    """The RIG rows of Table 1."""

    exo: ExoConfig = field(default_factory=ExoConfig)
    """Notebook 07's exogenous-noise experiment."""

    arm: ArmConfig = field(default_factory=ArmConfig)
    """Notebook 08's planar arm."""

    def __post_init__(self) -> None:
        if self.profile not in PROFILES:
            raise ValueError(f"profile must be one of {PROFILES}; got {self.profile!r}")
        for item in fields(self):
            if item.default_factory is not MISSING:  # each stage's field: its configuration class
                expect_type(item.name, getattr(self, item.name), item.default_factory)

    @classmethod
    def for_profile(cls, profile: str | None = None) -> Settings:
        """The settings of ``profile`` (default: the ``PCLAST_PROFILE`` environment variable)."""
        profile = current_profile() if profile is None else profile
        if profile not in PROFILES:
            raise ValueError(f"profile must be one of {PROFILES}; got {profile!r}")
        return replace(_BUILDERS[profile](), profile=profile)

    @property
    def output_subfolder(self) -> str:
        """Where under ``figures/`` and ``results/`` this profile writes (the default: nowhere)."""
        return "" if self.profile == DEFAULT_PROFILE else self.profile

    def planning_train_for(self, seed: int) -> TrainConfig:
        """:attr:`planning_train` with the training seed ``seed``."""
        return replace(self.planning_train, seed=seed)


def _quick() -> Settings:
    """Small sizes for tests; every other setting is the paper's.

    The models stay the paper's: the joint model of notebooks 01-03 (``data``, ``train``), the
    planners' model (``planning_data``, ``planning_train``) and its refitted networks
    (``refine``). A 1000-step model cannot plan (README, "Deviations"), and the paper's models of
    seed 0 are shipped (:mod:`pclast_lite.pretrained`), so this profile loads them instead of
    training and trims what is measured on them: mazes, seeds, pairs, probes and budgets. The
    training itself is tested on small models by the unit tests.
    """
    paper = Settings()
    return replace(
        paper,
        probe=ProbeConfig(steps=2000),
        # A failed planner episode runs to the long budget: 30 steps instead of 100 halves the
        # planner grids' time (their success at 100 steps is read on the full records).
        eval=EvalConfig(pairs=25, training_seeds=(0,), mazes=("hallway",), long_budget=30),
        # The baselines' quick runs only show that each one trains, scores and records (Table 1's
        # claims are checked on the full records): one PPO rollout, a few updates each. The VAE
        # keeps 200 steps: notebook 06 asserts its reconstruction beats a know-nothing guess.
        ppo=PPOConfig(image_steps=2048, representation_steps=2048, curve_points=2),
        cql=CQLConfig(gradient_steps=100, curve_points=2),
        rig=RIGConfig(env_steps=600, learning_starts=200, vae_steps=200, curve_points=2),
        map_fit=MapFitConfig(steps=200),
        # The ladder ends at the paper's refit, the shipped one (nothing to train).
        forward_study=ForwardStudyConfig(lengths=(100, 20_000), design_steps=100),
        **_quick_studies(),
    )


def _quick_studies() -> dict[str, AblationConfig | ExoConfig | ArmConfig]:
    """The quick profile's sizes of the studies: the ablation grid, notebook 07 and notebook 08."""
    return {
        "ablation": AblationConfig(
            mazes=("hallway",),
            seeds=(0,),
            # One run per study (notebook 09 compares the joint map's measures with the
            # committed record and with kmax 10's, the same model); the claims are checked on
            # the committed full-profile records. table2's "psi" would repeat kmax 10's run.
            studies=("clusters", "maps", "kmax"),
            cluster_counts=(8,),
            map_variants=("joint",),
            k_max_values=(10,),
            random_pairs=500,
            local_pairs=500,
            wall_pairs=300,
            fragmentation_states=20_000,
        ),
        "exo": ExoConfig(
            walk_transitions=30_000,
            quality_transitions=5000,
            representation_steps=200,
            # Half the paper's batch halves the three inverse-model trainings of the quick grid
            # (17 s each instead of 33-37 s) and notebook 07's quick claims still hold: at 256,
            # ACRO's agent probe 12.7 px against the bound of 14.2 (12.3 at 512), the inverse
            # family's distractor share 2.27 times the contrastive one's against 2 (2.50).
            batch_size=256,
            cql_steps=20,
            probe_steps=500,
            pairs=10,
            # k-means on a third of the quick walk: its fragmentation is shown, not asserted.
            cluster_states=10_000,
        ),
        "arm": ArmConfig(
            walk_transitions=30_000,
            train_steps=400,
            batch_size=128,
            compare_steps=30,
            probe_steps=500,
            probe_states=5000,
            cluster_states=5000,
            pairs=5,
            planner_rows=("2-level + PCLaSt",),
            baseline_seeds=(),
        ),
    }


_BUILDERS: dict[str, Callable[[], Settings]] = {DEFAULT_PROFILE: Settings, "quick": _quick}
"""The profiles: the paper's is every stage's defaults; the others are typed
``dataclasses.replace`` calls on it."""

PROFILES = tuple(_BUILDERS)
"""The accepted values of ``PCLAST_PROFILE``."""
