"""Worked solutions to the "Try this" exercises of notebook 07, exogenous noise.

Run every exercise with ``python notebooks/solutions/07_exogenous_noise.py``, or one of them
with ``python notebooks/solutions/07_exogenous_noise.py 2``. The sizes are those of the profile
that ``PCLAST_PROFILE`` names: ``full`` (the default, the notebook's ``ExoConfig``) or
``quick`` (the tests'), where the representations, probes and PPO get the still smaller
budgets of :data:`QUICK`: representations of a few dozen steps, far from what the notebook's
claims need, so the quick profile checks the plumbing and the parts of each answer that hold at
any budget.
"""

from __future__ import annotations

import dataclasses
import sys
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces

import pclast_lite as pl
from pclast_lite.baselines.agent import Scorer
from pclast_lite.baselines.features import Standardiser
from pclast_lite.baselines.goal_env import scaled_action
from pclast_lite.baselines.ppo import fit_ppo
from pclast_lite.core.config.studies import ExoConfig
from pclast_lite.core.device import gradient_step, torch_threads
from pclast_lite.data.exo import ExoDataset, get_exo_dataset
from pclast_lite.envs.exo_maze import ExoMazeEnv
from pclast_lite.experiments import exo_study
from pclast_lite.representation.registry import Representation, get_representation
from pclast_lite.representation.training import sample_batch, training_step

QUICK = {
    "exo": {"representation_steps": 20, "batch_size": 64, "probe_steps": 100},
    "probe": {"batch_size": 256},
    "ppo": {"representation_steps": 512, "n_steps": 64},
}
"""Changes to the quick profile's ``exo``, ``probe`` and ``ppo``: seconds per representation,
probe and learner."""

LONGER = 5000 / 1500
"""How much longer exercise 1 trains: the exercise's 5000 steps over the notebook's 1500."""


def exo_config(settings: pl.Settings, **changes: object) -> ExoConfig:
    """The notebook's ``ExoConfig`` (full profile) or :data:`QUICK`'s (others), with
    ``changes``."""
    if settings.profile != pl.DEFAULT_PROFILE:
        changes = {**QUICK["exo"], **changes}
    return dataclasses.replace(settings.exo, **changes)


def random_walk(exo: ExoConfig) -> ExoDataset:
    """The noisy random walk every representation of ``exo`` is trained on (cached)."""
    return get_exo_dataset(pl.get_maze(exo.maze), "random", exo.walk_transitions, exo, exo.seed)


def probes(representation: Representation, walk: ExoDataset, settings: pl.Settings) -> dict:
    """The notebook's probes of the agent and of the first distractor (with chance levels)."""
    changes = {} if settings.profile == pl.DEFAULT_PROFILE else QUICK["probe"]
    config = dataclasses.replace(settings.probe, steps=exo_config(settings).probe_steps, **changes)
    return exo_study.probe_errors(representation, walk, config)


def exercise_1(settings: pl.Settings) -> dict[str, object]:
    """Train longer: does ACRO's distractor probe move towards chance, and DRIML's stay low?

    ACRO and DRIML (a contrastive objective) are trained on the same noisy walk for the notebook's
    ``representation_steps`` and for :data:`LONGER` times as many (1500 and 5000 in the full
    profile, as the exercise asks); the probes measure what each keeps of a distractor, as a share
    of chance (1: nothing). Whether ACRO's share rises with training is the question the full
    profile answers: nothing in eq. (1) rewards keeping the distractor, but nothing erases its
    pixels' initial weights either. What holds at any length is the ordering: DRIML, which is paid
    to tell next observations apart and finds the distractors as good a cue as the agent, keeps more
    of the distractor than ACRO at both lengths (asserted).
    """
    short = exo_config(settings)
    longer = round(short.representation_steps * LONGER)
    lengths = {"notebook": short, "longer": dataclasses.replace(short, representation_steps=longer)}
    walk = random_walk(short)
    out: dict[str, dict[str, float]] = {}
    for label, exo in lengths.items():
        for name in ("acro", "driml"):
            result = probes(get_representation(name, walk, exo), walk, settings)
            out[f"{name}, {exo.representation_steps} steps"] = {
                "agent_px": result["agent_px"],
                "distractor_share_of_chance": result["distractor_share_of_chance"],
            }
        acro = out[f"acro, {exo.representation_steps} steps"]
        driml = out[f"driml, {exo.representation_steps} steps"]
        assert driml["distractor_share_of_chance"] < acro["distractor_share_of_chance"], (
            label,
            out,
        )
    return out


def exercise_2(settings: pl.Settings) -> dict[str, object]:
    """Harder noise (``grid=5, distractors=8``) and easier noise (``distractors=1``).

    The same walk of the agent (same seed) seen with each layout, ACRO and DRIML trained on each
    alike. The agent probe says what each representation still knows of the agent, the distractor
    probe what it keeps of the noise. A contrastive representation has a budget of features shared
    between agent and distractors, so more distractors leave less for the agent; an inverse model is
    not paid for distractors at all. Which representation's agent probe degrades first from easy to
    hard is the question the returned errors answer at the full profile's budget. Asserted is what
    holds at any budget: with eight distractors DRIML keeps more of the first distractor than ACRO
    does.
    """
    layouts = {"easier": {"distractors": 1}, "harder": {"grid": 5, "distractors": 8}}
    out: dict[str, dict[str, float]] = {}
    for label, change in layouts.items():
        exo = exo_config(settings, **change)
        walk = random_walk(exo)
        for name in ("acro", "driml"):
            result = probes(get_representation(name, walk, exo), walk, settings)
            out[f"{label}, {name}"] = {
                "agent_px": result["agent_px"],
                "distractor_share_of_chance": result["distractor_share_of_chance"],
            }
    hard_acro, hard_driml = out["harder, acro"], out["harder, driml"]
    assert hard_driml["distractor_share_of_chance"] < hard_acro["distractor_share_of_chance"], out
    return out


class ExoFeatureEnv(gym.Env):
    """The noisy maze for PPO on a frozen representation: the observation is the standardised
    features of the current image and of the goal image, side by side; actions in ``[-1, 1]²`` are
    scaled to the maze's box; reward and episode rules are
    :class:`ExoMazeEnv`'s."""

    def __init__(self, exo: ExoConfig, observe: Any, reward: str, episode_steps: int) -> None:
        self.env = ExoMazeEnv(
            exo.maze, reward, episode_steps, None, exo.grid, exo.distractors, exo.layout_seed
        )
        self.observe = observe
        dim = 2 * observe(self.env.goal_image[None]).shape[1]
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(dim,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._goal = np.zeros(dim // 2, np.float32)

    def _seen(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        here = self.observe(observation["observation"][None])[0]
        return np.concatenate([here, self._goal]).astype(np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """A new start and goal, as the noisy maze draws them."""
        super().reset(seed=seed)
        observation, info = self.env.reset(seed=seed, options=options)
        self._goal = self.observe(info["goal_image"][None])[0].astype(np.float32)
        return self._seen(observation), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One step of ``0.2 · action``."""
        observation, reward, terminated, truncated, info = self.env.step(scaled_action(action))
        return self._seen(observation), reward, terminated, truncated, info


def exercise_3(settings: pl.Settings) -> dict[str, object]:
    """PPO with the dense reward on a frozen representation of the noisy maze.

    ``pclast_lite/HallwayExoDense-v0`` is :class:`ExoMazeEnv` with the dense reward, which
    ``ExoFeatureEnv`` wraps to show PPO (notebook 06's ``fit_ppo``, the profile's PPO budget,
    :data:`QUICK`'s outside the full profile) the standardised ψ∘φ of PCLaSt's noisy model for the
    current and the goal image, as notebook 06's PPO + PCLaSt sees a maze. The policy is scored on
    the notebook's pairs in the noisy environment, distractors walking. How it compares with
    notebook 06's noise-free PPO + PCLaSt is the question the full profile's 100K steps answer;
    asserted is what the run guarantees: PPO took at least its budget of steps, and the policy was
    scored on every pair.
    """
    exo = exo_config(settings)
    walk = random_walk(exo)
    representation = get_representation("pclast", walk, exo)
    standardise = Standardiser(representation.features(walk.observation_index(np.arange(20_000))))

    def observe(images: np.ndarray) -> np.ndarray:
        return standardise(representation.image_features(images))

    config = settings.ppo
    if settings.profile != pl.DEFAULT_PROFILE:
        config = dataclasses.replace(config, **QUICK["ppo"])
    pairs = pl.evaluation_set(exo.maze, dataclasses.replace(settings.eval, pairs=exo.pairs))
    score = Scorer(pairs, observe, exo_study.ExoEnvFactory(exo))
    hidden = config.hidden
    _, curve, steps = fit_ppo(
        lambda: ExoFeatureEnv(exo, observe, "dense", config.episode_steps),
        {"net_arch": [hidden, hidden]},
        config.representation_steps,
        config,
        exo.seed,
        score,
    )
    out = {"steps": steps, "curve_steps": curve.steps, "success_rate": curve.success_rate}
    assert steps >= config.representation_steps and len(curve.steps) == config.curve_points, out
    return out


def train_with_decay(walk: ExoDataset, exo: ExoConfig, decay: float) -> Representation:
    """ACRO's φ trained as ``get_representation("acro", ...)`` trains it, but with decoupled
    weight decay ``decay`` on φ's parameters (AdamW); the other heads are left undecayed."""
    model_config = pl.ModelConfig()
    rng = pl.seed_everything(exo.seed)
    model = pl.PclastModel(model_config)
    model.centre_inputs(walk, rng)
    encoder = list(model.encoder.parameters())
    chosen = {id(p) for p in encoder}
    rest = [p for p in model.parameters() if id(p) not in chosen]
    optimizer = torch.optim.AdamW(
        [{"params": encoder, "weight_decay": decay}, {"params": rest, "weight_decay": 0.0}],
        lr=exo.lr,
    )
    model.train()
    with torch_threads():
        for _ in range(exo.representation_steps):
            batch = sample_batch(len(walk), model_config, exo.batch_size, rng)
            gradient_step(optimizer, training_step(model, walk, batch)[0])
    model.eval()
    return Representation("acro", model.encoder, model=model)


def exercise_4(settings: pl.Settings) -> dict[str, object]:
    """Weight decay on φ: a reason to forget what the inverse loss never asks for.

    ACRO's φ is trained twice with the same budget, seed and data, once as the notebook trains it
    and once with AdamW's decoupled weight decay on φ alone, strong enough that a weight with no
    consistent gradient shrinks e-fold over the training (λ = 1 / (lr · steps)). A distractor
    pixel's weights get only noise from eq. (1), so decay pulls them towards zero, while the agent's
    weights are held up by the loss: the distractor probe moves towards chance (asserted: its share
    of chance rises). The decay also shrinks what φ has learned of the agent; how much that costs
    the agent probe (``agent_share_of_chance``) is the other half of the answer, large in the quick
    profile's short training, where φ has learned little of the agent to hold on to.
    """
    exo = exo_config(settings)
    walk = random_walk(exo)
    decay = 1.0 / (exo.lr * exo.representation_steps)
    trained = {
        "notebook": get_representation("acro", walk, exo),
        "weight decay": train_with_decay(walk, exo, decay),
    }
    out: dict[str, object] = {"weight_decay": decay}
    for label, representation in trained.items():
        result = probes(representation, walk, settings)
        out[label] = {
            "agent_share_of_chance": result["agent_px"] / result["agent_chance_px"],
            "distractor_share_of_chance": result["distractor_share_of_chance"],
        }
    share = {label: out[label]["distractor_share_of_chance"] for label in trained}
    assert share["weight decay"] > share["notebook"], out
    return out


EXERCISES = (exercise_1, exercise_2, exercise_3, exercise_4)


if __name__ == "__main__":
    from _run import run

    sys.exit(run(EXERCISES, sys.argv[1:]))
