"""Worked solutions to the "Try this" exercises of notebook 01, ACRO's multi-step inverse model.

Run every exercise with ``python notebooks/solutions/01_acro_multistep_inverse.py``, or one of
them with ``python notebooks/solutions/01_acro_multistep_inverse.py 2``. The sizes are those of
the profile that ``PCLAST_PROFILE`` names: ``full`` (the default, the notebook's own sizes) or
``quick`` (the tests'), where every model these exercises train gets the :data:`QUICK` budget.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass

import numpy as np
import torch

import pclast_lite as pl
from pclast_lite.evaluation import metrics
from pclast_lite.representation.refine import pixel_latents

SEED = 0


@dataclass(frozen=True)
class Budget:
    """What the models of these exercises get: the notebook's sizes in the full profile,
    :data:`QUICK` in any other (seconds, not minutes; such a φ is far from converged, so the
    quick profile checks the plumbing and the robust part of each answer)."""

    train: pl.TrainConfig
    """Joint training of every model an exercise trains."""
    probe: pl.ProbeConfig
    """The probe fitted on frozen φ."""
    probe_states: int
    """Walk states the probe is fitted on (a quarter as many fresh positions test it)."""
    kmeans_fit: int
    """States k-means is fitted on, of the 50K it clusters."""


QUICK = {"steps": 30, "batch_size": 64, "probe_steps": 200, "probe_batch": 256}
"""The quick profile's training and probe (its probe is fitted on 2000 walk states, and its
k-means on 2500)."""


def budget(settings: pl.Settings) -> Budget:
    """The :class:`Budget` of ``settings``' profile."""
    if settings.profile == pl.DEFAULT_PROFILE:
        return Budget(settings.train, settings.probe, 200_000, 50_000)
    return Budget(
        dataclasses.replace(settings.train, steps=QUICK["steps"], batch_size=QUICK["batch_size"]),
        dataclasses.replace(
            settings.probe, steps=QUICK["probe_steps"], batch_size=QUICK["probe_batch"]
        ),
        2000,
        2500,
    )


def probe_px(model: pl.PclastModel, dataset: pl.TransitionDataset, plan: Budget) -> float:
    """Notebook 01's converged probe: fitted on frozen φ of walk states, tested on fresh free
    positions; RMSE in pixels."""
    rng = np.random.default_rng(SEED)
    fit = dataset.states[rng.choice(len(dataset.states), plan.probe_states)]
    fresh = dataset.maze.sample_free(rng, plan.probe_states // 4)
    probe = metrics.fit_probe(model.encode_positions(fit), fit, plan.probe)
    with torch.no_grad():
        predicted = probe(torch.as_tensor(model.encode_positions(fresh))).numpy()
    return metrics.probe_rmse(predicted, fresh)


def acro_fragmentation(model: pl.PclastModel, dataset: pl.TransitionDataset, plan: Budget) -> float:
    """Notebook 03's fragmentation of a 16-cluster k-means of φ over 50K walk states (φ read from
    a table of the 10,000 pixels, since it takes one value per pixel: what ``encode_positions``
    computes, with fewer passes)."""
    pick = np.random.default_rng(SEED).choice(len(dataset.states), 50_000, replace=False)
    positions = dataset.states[pick]
    with torch.no_grad():
        table = pixel_latents(model).cpu().numpy()
    labels, _ = pl.kmeans(table[pl.position_to_index(positions)], 16, SEED, plan.kmeans_fit)
    return metrics.fragmentation(dataset.maze, positions, labels)["overall"]


def exercise_1(settings: pl.Settings) -> dict[str, object]:
    """K_max = 1 and 20 on the Spiral, beside the default 10, trained alike.

    Each model is ``get_model`` with ``ModelConfig(k_max=...)`` (cached per configuration); in the
    quick profile all three get the :data:`QUICK` budget, so they compare with each other, not with
    the notebook's model. The converged probe on frozen φ measures what φ knows of the position; the
    fragmentation of φ's k-means clusters measures how much they straddle walls. Whatever K_max,
    ACRO's clusters straddle the Spiral's walls (asserted: more than 5 % of the points are cut off
    from their cluster by a wall, for every K_max): the inverse objective never asks which states
    are reachable. The ablation records of notebook 09 find φ's position error growing with K_max at
    full training; whether K_max = 1 reads the position best here is the question the printed probe
    errors answer.
    """
    dataset = pl.get_dataset("spiral", settings.data)
    plan = budget(settings)
    out: dict[str, object] = {}
    for k_max in (1, 10, 20):
        config = dataclasses.replace(settings.model, k_max=k_max)
        run = pl.get_model("spiral", config, plan.train, settings.data, dataset=dataset)
        out[f"k_max {k_max}"] = {
            "probe_px": probe_px(run.model, dataset, plan),
            "fragmentation": acro_fragmentation(run.model, dataset, plan),
            "inverse_mse": run.log[-1]["inverse_mse"],
        }
    for key, value in out.items():
        assert value["fragmentation"] > 0.05, (key, out)
    return out


def exercise_2(settings: pl.Settings) -> dict[str, object]:
    """The paper's MLP-Mixer against the compact encoder, at the same wall-clock budget.

    The exercise puts 300 Mixer steps at about the wall-clock time of 5000 compact ones. Here the
    compact encoder gets the profile's training (the :data:`QUICK` budget outside the full profile)
    and the Mixer 300/5000 of its steps, with the same batch; the converged probe then reads the
    position from each frozen φ. The compact encoder's probe error is the lower (asserted): the
    Mixer has a free weight for every pixel of every patch, and a pixel's weight only learns when
    the mass stands on it, so in the same time it learns far less; the compact encoder's pooled
    grids share each weight between neighbouring pixels. The measured seconds per step are returned
    too.
    """
    dataset = pl.get_dataset("hallway", settings.data)
    plan = budget(settings)
    compact_train = plan.train
    mixer_train = dataclasses.replace(
        compact_train, steps=max(1, compact_train.steps * 300 // 5000)
    )
    out: dict[str, object] = {}
    for name, train_config in (("compact", compact_train), ("mixer", mixer_train)):
        config = dataclasses.replace(settings.model, encoder=name)
        run = pl.get_model("hallway", config, train_config, settings.data, dataset=dataset)
        out[name] = {
            "steps": train_config.steps,
            "seconds_per_step": run.seconds / train_config.steps,
            "probe_px": probe_px(run.model, dataset, plan),
        }
    assert out["compact"]["probe_px"] < out["mixer"]["probe_px"], out
    return out


def exercise_3(settings: pl.Settings) -> dict[str, object]:
    """A random second pixel switched on: how far does φ move, and what does the probe read?

    ``model.encode_images`` encodes any image, so each clean observation gets a copy with a
    distractor pixel at a random free position. φ was never trained on such images, and its first
    layer is linear in the pixels: the distractor adds its own pixel's features to the agent's, so φ
    moves (by a share of the typical distance between two clean states, returned as
    ``shift_over_spread``) and the joint probe reads the position worse from the noisy φ than from
    the clean one (asserted). Trained on a walk whose images carry an uncontrolled second pixel, eq.
    (1) would have no use for it: the action a_t is independent of the distractor given the agent's
    pixels, so f_AC cannot predict a_t better by reading it, and nothing in the loss pays φ to keep
    it. Nothing forces φ to drop it either; notebook 07 measures how much of it such a φ keeps.
    """
    model = pl.get_model("hallway", settings.model, settings.train, settings.data).model
    rng = np.random.default_rng(SEED)
    positions = pl.HALLWAY.sample_free(rng, 2000)
    clean = pl.render_observations(positions)
    noisy = clean.copy()
    rows, cols = pl.position_to_pixel(pl.HALLWAY.sample_free(rng, len(positions)))
    noisy[np.arange(len(positions)), 0, rows, cols] = 1
    phi_clean, phi_noisy = model.encode_images(clean), model.encode_images(noisy)
    shift = np.linalg.norm(phi_noisy - phi_clean, axis=1)
    spread = np.linalg.norm(phi_clean - phi_clean[rng.permutation(len(positions))], axis=1)
    out = {
        "shift_over_spread": float(np.median(shift) / np.median(spread)),
        "probe_px_clean": metrics.probe_rmse(model.probe_positions(phi_clean), positions),
        "probe_px_noisy": metrics.probe_rmse(model.probe_positions(phi_noisy), positions),
    }
    assert out["probe_px_noisy"] > out["probe_px_clean"], out
    return out


EXERCISES = (exercise_1, exercise_2, exercise_3)


if __name__ == "__main__":
    from _run import run

    sys.exit(run(EXERCISES, sys.argv[1:]))
