"""The measurements of notebook 07: what each representation keeps of the exogenous noise, and
what it is worth downstream (paper §4.6 and Fig. 7, on a maze).

* :func:`fit_position_probes` and :func:`position_errors` (both: :func:`probe_errors`): a probe
  fitted on frozen features to the agent's position and to the first distractor's, each against
  chance (the error of predicting the mean position);
* :func:`agent_readings`: where the agent probe reads the agent with the distractors on and off;
* :func:`cluster_fragmentation`: notebook 03's metric for k-means clusters of the features;
* :class:`ExoEnvFactory`: the evaluation episodes' noisy environments, seeded in turn;
* :func:`offline_rl`: goal-conditioned CQL (:mod:`pclast_lite.baselines.cql`, sparse reward,
  hindsight goals) on one dataset quality with a frozen representation, scored by the harness
  in the noisy environment;
* :func:`planner_success`: the n-level planner of notebook 05 (the paper's configuration) on a
  PCLaSt model trained on the exogenous-noise walk, in the noisy environment.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import torch

from pclast_lite.baselines.agent import Scorer
from pclast_lite.baselines.cql import RelabelledWalk, fit_cql
from pclast_lite.baselines.features import Standardiser
from pclast_lite.core.config.base import expect_type
from pclast_lite.core.config.baselines import CQLConfig
from pclast_lite.core.config.planning import EvalConfig, PlannerConfig
from pclast_lite.core.config.representation import ProbeConfig
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.config.studies import ExoConfig
from pclast_lite.data.exo import ExoDataset
from pclast_lite.envs.exo_maze import ExoMazeEnv
from pclast_lite.envs.maze import Maze
from pclast_lite.evaluation.harness import EvaluationSet, evaluate
from pclast_lite.evaluation.metrics import fit_probe, fragmentation, kmeans, probe_rmse
from pclast_lite.planning.hierarchy import build_hierarchy
from pclast_lite.planning.planner import Planner
from pclast_lite.representation.networks import PclastModel
from pclast_lite.representation.registry import Representation

PROBE_FIT = 20_000
"""States of the walk a probe is fitted on (fewer if the walk is shorter)."""

PROBE_TEST = 5000
"""Held-out states a probe is scored on."""


class ExoEnvFactory:
    """Builds each evaluation episode's :class:`ExoMazeEnv`, seeded in turn, so that a whole
    evaluation (its distractors' walks included) repeats exactly."""

    def __init__(self, config: ExoConfig, distractors: int | None = None) -> None:
        self.config = config
        self.distractors = config.distractors if distractors is None else distractors
        self.episodes = 0

    def __call__(self, maze: Maze, budget: int) -> ExoMazeEnv:
        """The environment of the next episode (the harness's ``make_env``)."""
        env = ExoMazeEnv(
            maze,
            max_episode_steps=budget,
            grid=self.config.grid,
            distractors=self.distractors,
            layout_seed=self.config.layout_seed,
        )
        # Seeds the generator the distractors walk by; the harness's reset then draws from it.
        env.reset(seed=1_000_003 * self.config.seed + self.episodes)
        self.episodes += 1
        return env


def eval_config(settings: Settings, config: ExoConfig) -> EvalConfig:
    """Notebook 07's evaluation: the profile's :class:`EvalConfig` with ``config.pairs`` pairs."""
    return replace(settings.eval, pairs=config.pairs)


def _split(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    order = np.random.default_rng(seed).permutation(n)
    test = min(PROBE_TEST, n // 5)
    return order[test : test + PROBE_FIT], order[:test]


@torch.no_grad()
def _predict(probe: torch.nn.Module, features: np.ndarray) -> np.ndarray:
    return probe(torch.as_tensor(features, dtype=torch.float32)).numpy()


@dataclass(frozen=True)
class PositionProbes:
    """Probes fitted on a representation's frozen features to the agent's position and (with
    distractors) the first distractor's, and the walk states they were fitted and scored on."""

    probes: dict[str, torch.nn.Module]
    """``agent`` and, if the walk has distractors, ``distractor``."""

    fit: np.ndarray
    """Indices of the walk states the probes were fitted on."""

    test: np.ndarray
    """Indices of the held-out states they are scored on."""

    test_features: np.ndarray = field(repr=False)
    """The representation's features ``(len(test), d)`` of the held-out states."""

    def predict(self, target: str, features: np.ndarray) -> np.ndarray:
        """Positions ``(n, 2)`` that the ``target`` probe reads from ``features`` ``(n, d)``."""
        return _predict(self.probes[target], features)


def _targets(dataset: ExoDataset) -> dict[str, np.ndarray]:
    targets = {"agent": dataset.states}
    if dataset.distractors:
        targets["distractor"] = dataset.exo_states[:, 0]
    return targets


def fit_position_probes(
    representation: Representation, dataset: ExoDataset, config: ProbeConfig
) -> PositionProbes:
    """Fit :class:`PositionProbes` on :data:`PROBE_FIT` states of the walk, :data:`PROBE_TEST`
    others held out."""
    fit, test = _split(len(dataset.states), config.seed)
    features = representation.features(dataset.observation_index(np.concatenate([fit, test])))
    f_fit = features[: len(fit)]
    probes = {name: fit_probe(f_fit, t[fit], config) for name, t in _targets(dataset).items()}
    return PositionProbes(probes, fit, test, features[len(fit) :])


def position_errors(fitted: PositionProbes, dataset: ExoDataset) -> dict[str, float]:
    """Probe RMSE (px) of the agent's and the first distractor's position on the held-out
    states, and chance for each: the RMSE of always answering the fitting states' mean."""
    out: dict[str, float] = {}
    for name, target in _targets(dataset).items():
        reading = fitted.predict(name, fitted.test_features)
        out[f"{name}_px"] = probe_rmse(reading, target[fitted.test])
        mean = np.broadcast_to(target[fitted.fit].mean(axis=0), (len(fitted.test), 2))
        out[f"{name}_chance_px"] = probe_rmse(mean, target[fitted.test])
    if dataset.distractors:
        out["distractor_share_of_chance"] = out["distractor_px"] / out["distractor_chance_px"]
    return out


def probe_errors(
    representation: Representation, dataset: ExoDataset, config: ProbeConfig
) -> dict[str, float]:
    """:func:`position_errors` of the probes :func:`fit_position_probes` fits."""
    return position_errors(fit_position_probes(representation, dataset, config), dataset)


def agent_readings(
    representation: Representation, probes: PositionProbes, dataset: ExoDataset
) -> dict[str, np.ndarray]:
    """Where the agent probe reads the agent ``(n, 2)`` on every held-out state, with the
    distractors ``on`` and ``off`` (the same observations with only the agent's pixel lit)."""
    noisy = dataset.observation_index(probes.test)
    return {
        "on": probes.predict("agent", representation.features(noisy)),
        "off": probes.predict("agent", representation.features(noisy[:, :1])),
    }


def clustered_states(dataset: ExoDataset, config: ExoConfig, seed: int) -> np.ndarray:
    """Indices of the ``config.cluster_states`` walk states :func:`cluster_fragmentation`
    clusters, in its order."""
    expect_type("config", config, ExoConfig)
    return np.random.default_rng(seed).permutation(len(dataset.states))[: config.cluster_states]


def cluster_fragmentation(
    representation: Representation, dataset: ExoDataset, config: ExoConfig, seed: int
) -> tuple[float, np.ndarray, np.ndarray]:
    """Fragmentation (notebook 03) of ``config.clusters`` k-means clusters of the features of
    ``config.cluster_states`` walk states, with the positions ``(n, 2)`` and cluster labels
    ``(n,)`` it was measured on."""
    pick = clustered_states(dataset, config, seed)
    features = representation.features(dataset.observation_index(pick))
    labels, _ = kmeans(features, config.clusters, seed)
    positions = dataset.states[pick]
    return float(fragmentation(dataset.maze, positions, labels)["overall"]), positions, labels


def offline_rl(
    representation: Representation,
    dataset: ExoDataset,
    config: CQLConfig,
    pairs: EvaluationSet,
    make_env: ExoEnvFactory,
    seed: int,
) -> dict[str, float]:
    """CQL on ``dataset`` with frozen ``representation`` features; the harness's summary."""
    rows = representation.features(dataset.observation_index(np.arange(len(dataset.states))))
    standardise = Standardiser(rows)
    walk = RelabelledWalk(dataset, config, index=np.arange(len(dataset.states)))
    learner, _ = fit_cql(walk, standardise(rows), config, seed)
    score = Scorer(
        pairs, lambda images: standardise(representation.image_features(images)), make_env
    )
    return score(learner.policy())


def walk_latents(model: PclastModel, walk: ExoDataset) -> np.ndarray:
    """φ of every observation of ``walk``, distractors as they were: ``(len(walk.states),
    latent)``."""
    return model.encode_observations(walk.observation_index(np.arange(len(walk.states))))


def planner_success(
    model: PclastModel,
    dataset: ExoDataset,
    settings: Settings,
    pairs: EvaluationSet,
    make_env: ExoEnvFactory,
    levels: int,
    seed: int,
) -> dict[str, float]:
    """The paper's n-level planner on ``model`` (trained on ``dataset``): the harness's summary.

    The abstraction clusters ψ(φ(x)) of every observation of the walk, distractors included.
    """
    latents = walk_latents(model, dataset)
    hierarchy = build_hierarchy(model.map_latents(latents), settings.abstraction)
    planner = Planner(model, PlannerConfig.paper(), hierarchy, levels=levels, seed=seed)
    _, summary = evaluate(planner, pairs, make_env)
    return summary
