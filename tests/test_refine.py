"""δ and the one-step inverse model refitted on a frozen φ: training, caching, validation."""

import dataclasses

import numpy as np
import pytest
import torch

import pclast_lite as pl
from pclast_lite import refine
from pclast_lite.config import DataConfig, ModelConfig, RefineConfig, TrainConfig

pytestmark = pytest.mark.usefixtures("one_torch_thread")

OPEN = pl.Maze(walls=[], name="open")
SMALL = ModelConfig(latent_dim=16, inverse_hidden=32, map_hidden=16, map_dim=4, forward_hidden=16)


@pytest.fixture(scope="module")
def trained():
    walk = pl.collect(OPEN, 20_000, seed=0)
    result = pl.training.train(walk, SMALL, TrainConfig(steps=400, batch_size=256, log_every=50))
    return result.model, walk


def test_refine_fits_both_networks_on_the_frozen_encoder(trained):
    model, walk = trained
    before = [p.detach().clone() for p in model.encoder.parameters()]
    config = RefineConfig(forward_steps=600, inverse_steps=600, forward_hidden=32, log_every=100)
    nets = refine.refine(model, walk, config)
    for old, new in zip(before, model.encoder.parameters(), strict=True):
        assert torch.equal(old, new)  # φ is frozen
    for name in ("forward", "inverse"):
        log = nets.log[name]
        assert [e["step"] for e in log] == list(range(100, 601, 100))
        assert log[-1]["loss"] < log[0]["loss"], (name, log)
    # the refitted δ predicts φ(x_{t+1}) better than the jointly trained one, on fresh moves
    rng = np.random.default_rng(5)
    starts = OPEN.sample_free(rng, 2000) * 0.8 + 0.1
    actions = rng.uniform(-0.1, 0.1, (2000, 2))
    after = model.encode_positions(starts + actions)
    now = torch.as_tensor(model.encode_positions(starts))
    moves = torch.as_tensor(actions, dtype=torch.float32)
    with torch.no_grad():
        refined_error = ((nets.forward_model(now, moves)[0].numpy() - after) ** 2).sum(1).mean()
        joint_error = ((model.forward_model(now, moves)[0].numpy() - after) ** 2).sum(1).mean()
    assert refined_error < joint_error, (refined_error, joint_error)
    assert nets.one_step_inverse.k_embedding.num_embeddings == 2  # k = 1 only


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
    real = refine.refine
    monkeypatch.setattr(refine, "refine", lambda *a: calls.append(1) or real(*a))
    _, first = refine.get_refined("hallway", 0, settings)
    _, second = refine.get_refined("hallway", 0, settings)
    assert calls == [1]
    pairs = zip(first.forward_model.parameters(), second.forward_model.parameters(), strict=True)
    assert all(torch.equal(a, b) for a, b in pairs)
    (path,) = (tmp_cache / "refined").glob("*.pt")
    payload = torch.load(path, weights_only=True)
    payload["state_dict"] = {k: v + 1 for k, v in payload["state_dict"].items()}
    torch.save(payload, path)
    with pytest.raises(ValueError, match="checksum"):
        refine.get_refined("hallway", 0, settings)
