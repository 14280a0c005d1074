"""δ and the one-step inverse model refitted on a frozen φ: training, caching, validation."""

import dataclasses

import numpy as np
import pytest
import torch

import pclast_lite as pl
from pclast_lite.core.config.planning import ForwardStudyConfig
from pclast_lite.core.config.representation import (
    DataConfig,
    ModelConfig,
    RefineConfig,
    TrainConfig,
)
from pclast_lite.envs.observation import position_to_index
from pclast_lite.representation import refine
from pclast_lite.representation.training import train

pytestmark = pytest.mark.usefixtures("one_torch_thread")

OPEN = pl.Maze(walls=[], name="open")
SMALL = ModelConfig(latent_dim=16, inverse_hidden=32, map_hidden=16, map_dim=4, forward_hidden=16)


def first_model(settings):
    return pl.planning_model("hallway", 0, settings)


@pytest.fixture(scope="module")
def trained():
    walk = pl.collect(OPEN, 20_000, seed=0)
    result = train(walk, SMALL, TrainConfig(steps=400, batch_size=256, log_every=50))
    return result.model, walk


def walk_arrays(model, walk):
    """The arguments of the two fitting functions: φ of every pixel, the walk's pixels, actions."""
    with torch.no_grad():
        table = refine.pixel_latents(model)
    pixels = torch.as_tensor(position_to_index(walk.states))
    return table, pixels, torch.as_tensor(walk.actions, dtype=torch.float32)


def one_step_error(model, delta):
    """δ's mean squared error on φ(x_{t+1}) for fresh moves in the open maze."""
    rng = np.random.default_rng(5)
    starts = OPEN.sample_free(rng, 2000) * 0.8 + 0.1
    actions = rng.uniform(-0.1, 0.1, (2000, 2))
    after = model.encode_positions(starts + actions)
    now = torch.as_tensor(model.encode_positions(starts))
    with torch.no_grad():
        predicted = delta(now, torch.as_tensor(actions, dtype=torch.float32))[0].numpy()
    return ((predicted - after) ** 2).sum(1).mean()


def test_refitting_fits_both_networks_on_the_frozen_encoder(trained):
    model, walk = trained
    before = [p.detach().clone() for p in model.encoder.parameters()]
    config = RefineConfig(forward_steps=600, inverse_steps=600, forward_hidden=32, log_every=100)
    arrays = walk_arrays(model, walk)
    delta, forward_log = refine.fit_forward_model(*arrays, config)
    one_step, inverse_log = refine.fit_one_step_inverse(model, *arrays, config)
    for old, new in zip(before, model.encoder.parameters(), strict=True):
        assert torch.equal(old, new)  # φ is frozen
    for name, log in (("forward", forward_log), ("inverse", inverse_log)):
        assert [e["step"] for e in log] == list(range(100, 601, 100))
        assert log[-1]["loss"] < log[0]["loss"], (name, log)
    # the refitted δ predicts φ(x_{t+1}) better than the jointly trained one, on fresh moves
    refined_error, joint_error = (
        one_step_error(model, delta),
        one_step_error(model, model.forward_model),
    )
    assert refined_error < joint_error, (refined_error, joint_error)
    assert one_step.k_embedding.num_embeddings == 2  # k = 1 only


@pytest.mark.parametrize(
    "design",
    [{"forward_loss": "nll"}, {"forward_residual": False}, {"forward_horizon": 3}],
    ids=["likelihood", "direct mean", "rollout loss"],
)
def test_every_design_of_delta_learns(trained, design):
    model, walk = trained
    config = RefineConfig(
        forward_steps=600, inverse_steps=1, forward_hidden=32, log_every=100, **design
    )
    delta, log = refine.fit_forward_model(*walk_arrays(model, walk), config)
    assert log[-1]["loss"] < log[0]["loss"], log
    assert delta.residual == config.forward_residual
    assert one_step_error(model, delta) < one_step_error(model, model.forward_model)


def test_refine_config_fields_are_all_in_a_cache_key():
    fields = {f.name for f in dataclasses.fields(RefineConfig)}
    assert set(refine.FORWARD_FIELDS) | set(refine.INVERSE_FIELDS) == fields


@pytest.mark.parametrize(
    "bad",
    [
        {"forward_loss": "l1"},
        {"forward_residual": 1},
        {"forward_horizon": 0},
        {"forward_steps": 2.5},
    ],
)
def test_refine_config_rejects_bad_values(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        RefineConfig(**{"forward_steps": 10, "inverse_steps": 10, **bad})


@pytest.mark.parametrize("lengths", [(), (5, 5), (10, 5), (0, 5), [5, 10], ("5",)])
def test_forward_study_config_rejects_bad_lengths(lengths):
    with pytest.raises(ValueError, match="lengths"):
        ForwardStudyConfig(lengths=lengths, design_steps=10)


def test_blocked_moves_are_cut_short_by_a_wall():
    rng = np.random.default_rng(0)
    starts, actions, landed = refine.blocked_moves(pl.HALLWAY, rng, 50)
    assert starts.shape == actions.shape == landed.shape == (50, 2)
    moved = np.linalg.norm(landed - starts, axis=1)
    assert (moved < 0.5 * np.linalg.norm(actions, axis=1)).all()
    for start, action, end in zip(starts, actions, landed, strict=True):
        np.testing.assert_array_equal(pl.HALLWAY.step(start, action), end)
    with pytest.raises(ValueError, match="blocked moves"):
        refine.blocked_moves(pl.HALLWAY, rng, 5, within=-1.0)
    with pytest.raises(ValueError, match="n must be"):
        refine.blocked_moves(pl.HALLWAY, rng, 0)


def test_forward_errors_rank_a_good_delta_above_standing_still(trained):
    model, walk = trained
    errors = refine.forward_errors(
        model, model.forward_model, walk, np.random.default_rng(0), rollouts=40, horizon=3
    )
    assert errors.open_loop.shape == errors.probe_floor.shape == errors.no_motion.shape == (3,)
    assert errors.wall_predicted.shape == errors.wall_true.shape == (10, 2)
    assert np.isfinite(errors.wall_error) and errors.wall_error >= 0

    # the same walk with δ replaced by "stay where you are" scores as no motion
    class Still(torch.nn.Module):
        def forward(self, latent, action):
            return latent, torch.zeros_like(latent)

    still = refine.forward_errors(
        model, Still(), walk, np.random.default_rng(0), rollouts=40, horizon=3
    )
    # standing still differs from "no motion" only by the probe's own error
    assert (np.abs(still.open_loop - still.no_motion) <= 1.5 * still.probe_floor).all()
    # it predicts no displacement at walls, so its wall error is the true displacement's size
    np.testing.assert_array_equal(still.wall_predicted, 0.0)
    true_size = np.linalg.norm(still.wall_true, axis=1).mean()
    assert still.wall_error == pytest.approx(refine.PIXELS_PER_UNIT * true_size)
    with pytest.raises(ValueError, match="rollouts"):
        refine.forward_errors(model, model.forward_model, walk, np.random.default_rng(0), 3)


def test_get_refined_trains_once_and_validates(tmp_cache, monkeypatch):
    settings = pl.Settings.for_profile("quick")
    small = {
        "model": SMALL,
        "planning_data": DataConfig(3000),
        "planning_train": TrainConfig(steps=20, batch_size=64),
        "refine": RefineConfig(forward_steps=30, inverse_steps=30, forward_hidden=8, log_every=10),
    }
    settings = dataclasses.replace(settings, **small)
    calls = []
    for name in ("fit_forward_model", "fit_one_step_inverse"):
        real = getattr(refine, name)
        monkeypatch.setattr(refine, name, lambda *a, real=real, n=name: calls.append(n) or real(*a))
    _, first = refine.get_refined("hallway", 0, settings)
    _, second = refine.get_refined("hallway", 0, settings)
    assert calls == ["fit_forward_model", "fit_one_step_inverse"]
    pairs = zip(first.forward_model.parameters(), second.forward_model.parameters(), strict=True)
    assert all(torch.equal(a, b) for a, b in pairs)
    # a variant of δ trains a new δ and reuses f₁
    longer = dataclasses.replace(
        settings, refine=dataclasses.replace(settings.refine, forward_steps=40)
    )
    refine.get_refined("hallway", 0, longer)
    assert calls[2:] == ["fit_forward_model"]
    # the cache holds what the fitting functions give when called directly
    model = first_model(settings)
    arrays = walk_arrays(model, pl.get_dataset("hallway", settings.planning_data))
    delta, _ = refine.fit_forward_model(*arrays, settings.refine)
    one_step, _ = refine.fit_one_step_inverse(model, *arrays, settings.refine)
    for direct, cached in ((delta, first.forward_model), (one_step, first.one_step_inverse)):
        for a, b in zip(direct.parameters(), cached.parameters(), strict=True):
            assert torch.equal(a, b)
    assert first.seconds == pytest.approx(second.seconds)  # the recorded fit time, not the load
    for path in (tmp_cache / "refined").glob("hallway-forward-*.pt"):
        payload = torch.load(path, weights_only=True)
        payload["state_dict"] = {k: v + 1 for k, v in payload["state_dict"].items()}
        torch.save(payload, path)
    with pytest.raises(ValueError, match="checksum"):
        refine.get_refined("hallway", 0, settings)
