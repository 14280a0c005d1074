"""Losses, gradient routing, batches, training, checkpoints and the model cache."""

import dataclasses
import json
import math
import os

import numpy as np
import pytest
import torch
from torch import nn

import pclast_lite as pl
import pclast_lite.representation.losses as losses
import pclast_lite.representation.training as training
from pclast_lite.core.config.representation import DataConfig, ModelConfig, TrainConfig
from pclast_lite.representation.losses import (
    action_bins,
    contrastive_loss,
    forward_loss,
    inverse_loss,
)
from pclast_lite.representation.networks import ForwardModel, PclastMap, PclastModel
from pclast_lite.representation.training import (
    SCHEMA_VERSION,
    Batch,
    TrainResult,
    load_model,
    sample_batch,
    save_model,
    train,
    training_step,
)

SMALL = ModelConfig(latent_dim=32, inverse_hidden=32, map_hidden=32, map_dim=4, forward_hidden=32)
TRAIN = TrainConfig(steps=20, batch_size=64, log_every=5)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _config(**overrides):
    fields = {
        "latent_dim": 16,
        "k_max": 5,
        "k_embedding": 6,
        "inverse_hidden": 16,
        "action_bins": 20,
        "map_hidden": 16,
        "map_dim": 3,
        "d_m": 2,
        "forward_hidden": 16,
    }
    fields.update(overrides)
    return ModelConfig(**fields)


@pytest.fixture(scope="module")
def walk300():
    return pl.collect("hallway", 300, seed=0)


@pytest.fixture(scope="module")
def walk2000():
    return pl.collect("hallway", 2000, seed=0)


def _without_time(log):
    return [{k: v for k, v in entry.items() if k != "seconds"} for entry in log]


def _assert_same_state(a, b):
    sa, sb = a.state_dict(), b.state_dict()
    assert sa.keys() == sb.keys()
    for name in sa:
        assert torch.equal(sa[name], sb[name]), name


# ---------------------------------------------------------------------------------------------
# action_bins
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("action", "expected"),
    [(-0.2, 0), (0.2, 19), (0.0, 10), (-0.19, 0), (-0.17, 1), (0.19, 19), (0.17, 18), (0.01, 10)],
)
def test_action_bins_20(action, expected):
    assert action_bins(torch.tensor([[action, action]]), 20).tolist() == [[expected, expected]]


@pytest.mark.parametrize("bins", [2, 5, 7, 20])
def test_action_bins_edges_for_any_count(bins):
    got = action_bins(torch.tensor([-0.2, 0.0, 0.2], dtype=torch.float64), bins).tolist()
    assert got == [0, bins // 2, bins - 1]


def test_action_bins_are_equal_width():
    actions = torch.linspace(-0.2, 0.2, 4001, dtype=torch.float64)
    bins = action_bins(actions, 8)
    counts = torch.bincount(bins, minlength=8)
    assert counts.min() >= 499 and counts.max() <= 502
    assert torch.all(bins[1:] >= bins[:-1])  # monotone


# ---------------------------------------------------------------------------------------------
# Loss formulas against independent NumPy
# ---------------------------------------------------------------------------------------------


def _softplus(x):
    return np.log1p(np.exp(-np.abs(x))) + np.maximum(x, 0.0)


def test_contrastive_loss_hand_computed_identity_map():
    psi = PclastMap(latent_dim=2, hidden_dim=4, out_dim=2)
    psi.net = nn.Identity()
    with torch.no_grad():
        psi.alpha.fill_(math.log(2.0))  # e^α = 2
        psi.beta.fill_(math.log(0.5))  # e^β = 0.5
    s_t = torch.tensor([[0.0, 0.0], [1.0, 1.0]])
    s_pos = torch.tensor([[1.0, 0.0], [1.0, 1.0]])  # d² = 1, 0 -> z = 1.5, 2
    s_neg = torch.tensor([[2.0, 0.0], [1.0, 4.0]])  # d² = 4, 9 -> z = 0, -2.5
    loss, log = contrastive_loss(psi, s_t, s_pos, s_neg)
    expected = 0.5 * (math.log1p(math.exp(-1.5)) + math.log1p(math.exp(-2.0))) + 0.5 * (
        math.log(2.0) + math.log1p(math.exp(-2.5))
    )
    assert loss.item() == pytest.approx(expected, rel=1e-6)
    assert log["map_loss"] == pytest.approx(expected, rel=1e-6)
    # positives: both z > 0; negatives: z = 0 (not < 0) and -2.5 -> 0.5 * (1 + 0.5)
    assert log["map_accuracy"] == pytest.approx(0.75)


def test_contrastive_loss_matches_numpy_from_psi_outputs():
    torch.manual_seed(0)
    psi = PclastMap(latent_dim=8, hidden_dim=12, out_dim=3)
    with torch.no_grad():
        psi.alpha.fill_(0.7)
        psi.beta.fill_(-1.3)
    s_t, s_pos, s_neg = (torch.randn(10, 8) * 3 for _ in range(3))
    loss, _ = contrastive_loss(psi, s_t, s_pos, s_neg)
    with torch.no_grad():
        m_t, m_pos, m_neg = (psi(s).double().numpy() for s in (s_t, s_pos, s_neg))
    d_pos = np.sum((m_t - m_pos) ** 2, axis=1)
    d_neg = np.sum((m_t - m_neg) ** 2, axis=1)
    z_pos = np.exp(0.7) - np.exp(-1.3) * d_pos
    z_neg = np.exp(0.7) - np.exp(-1.3) * d_neg
    expected = np.mean(_softplus(-z_pos)) + np.mean(_softplus(z_neg))
    assert loss.item() == pytest.approx(expected, rel=1e-5)
    # ... and it is -log σ(z⁺) - log(1 - σ(z⁻)), the paper's likelihood
    sigma = 1 / (1 + np.exp(-np.concatenate([z_pos, z_neg])))
    nll = np.mean(-np.log(sigma[:10])) + np.mean(-np.log(1 - sigma[10:]))
    assert loss.item() == pytest.approx(nll, rel=1e-5)


def test_contrastive_loss_is_stable_for_large_distances():
    psi = PclastMap(latent_dim=1, hidden_dim=4, out_dim=1)
    psi.net = nn.Identity()
    s_t = torch.zeros(1, 1)
    loss, _ = contrastive_loss(psi, s_t, torch.full((1, 1), 1e3), torch.full((1, 1), 1e3))
    # z = 1 - 1e6: the positive costs ≈ 1e6, the negative ≈ 0
    assert math.isfinite(loss.item())
    assert loss.item() == pytest.approx(1e6 - 1, rel=1e-6)


def test_forward_loss_matches_numpy():
    torch.manual_seed(0)
    delta = ForwardModel(latent_dim=5, hidden_dim=7)
    with torch.no_grad():  # spread log σ so that the log σ term matters
        delta.net[-1].weight.mul_(20)
    s_t, s_next = torch.randn(9, 5), torch.randn(9, 5)
    a_t = torch.rand(9, 2) * 0.4 - 0.2
    nll, log = forward_loss(delta, s_t, a_t, s_next)
    with torch.no_grad():
        mean, log_std = (t.double().numpy() for t in delta(s_t, a_t))
    x = s_next.double().numpy()
    assert np.ptp(log_std) > 1.0
    expected = np.mean(np.sum(0.5 * ((x - mean) / np.exp(log_std)) ** 2 + log_std, axis=1))
    assert nll.item() == pytest.approx(expected, rel=1e-5)
    assert log["forward_nll"] == pytest.approx(expected, rel=1e-5)
    assert log["forward_mse"] == pytest.approx(np.mean(np.sum((x - mean) ** 2, axis=1)), rel=1e-5)


def _log_softmax(z):
    z = z - z.max(axis=-1, keepdims=True)
    return z - np.log(np.exp(z).sum(axis=-1, keepdims=True))


def test_inverse_loss_matches_numpy():
    torch.manual_seed(0)
    config = _config(action_bins=7, mse_weight=3.0, ce_weight=0.5)
    model = PclastModel(config)
    s_t, s_tk = torch.randn(11, 16), torch.randn(11, 16)
    k = torch.randint(1, config.k_max + 1, (11,))
    a_t = torch.rand(11, 2, dtype=torch.float64).float() * 0.4 - 0.2
    a_t[0] = torch.tensor([-0.2, 0.2])  # the two extreme bins
    loss, log = inverse_loss(model.inverse, model.config, s_t, s_tk, k, a_t)
    with torch.no_grad():
        predicted, logits = (t.double().numpy() for t in model.inverse(s_t, s_tk, k))
    a = a_t.double().numpy()
    mse = np.mean(np.sum((predicted - a) ** 2, axis=1))
    # independent binning: 7 equal bins of [-0.2, 0.2], the top edge in the last bin
    target = np.clip(np.floor((a + 0.2) / 0.4 * 7).astype(int), 0, 6)
    assert target[0].tolist() == [0, 6]
    logp = _log_softmax(logits)  # (B, 2, bins)
    ce = -np.mean(np.take_along_axis(logp, target[..., None], axis=-1))
    assert loss.item() == pytest.approx(3.0 * mse + 0.5 * ce, rel=1e-5)
    assert log["inverse_mse"] == pytest.approx(mse, rel=1e-5)
    assert log["inverse_ce"] == pytest.approx(ce, rel=1e-5)


# ---------------------------------------------------------------------------------------------
# Gradient routing: only the inverse loss reaches φ
# ---------------------------------------------------------------------------------------------


@pytest.fixture
def step_setup(walk300):
    torch.manual_seed(0)
    config = _config()
    model = PclastModel(config)
    model.train()
    batch = sample_batch(len(walk300), config, 48, np.random.default_rng(0))
    return model, walk300, batch


def _pieces(model, dataset, batch):
    """The inputs of the four losses, built exactly as training_step builds them."""
    states, actions = dataset.states, dataset.actions
    s_t = model.encode_batch(states[batch.t])
    s_tk = model.encode_batch(states[batch.t + batch.k])
    with torch.no_grad():
        s_pos = model.encode_batch(states[batch.t + batch.d])
        s_neg = model.encode_batch(states[batch.r])
        s_next = model.encode_batch(states[batch.t + 1])
    a_t = torch.as_tensor(actions[batch.t], dtype=torch.float32)
    k = torch.as_tensor(batch.k)
    true = torch.as_tensor(states[batch.t], dtype=torch.float32)
    return s_t, s_tk, s_pos, s_neg, s_next, a_t, k, true


def _encoder_grads(model):
    return [p.grad for p in model.encoder.parameters()]


def _assert_no_encoder_grad(model):
    for grad in _encoder_grads(model):
        assert grad is None or torch.count_nonzero(grad) == 0


def _has_grad(module):
    return any(p.grad is not None and torch.count_nonzero(p.grad) > 0 for p in module.parameters())


def test_contrastive_loss_gives_no_encoder_gradient(step_setup):
    model, dataset, batch = step_setup
    model.zero_grad(set_to_none=True)
    s_t, _, s_pos, s_neg, *_ = _pieces(model, dataset, batch)
    loss, _ = contrastive_loss(model.map, s_t.detach(), s_pos, s_neg)
    loss.backward()
    _assert_no_encoder_grad(model)
    assert _has_grad(model.map)  # the loss does train ψ


def test_forward_loss_gives_no_encoder_gradient(step_setup):
    model, dataset, batch = step_setup
    model.zero_grad(set_to_none=True)
    s_t, _, _, _, s_next, a_t, _, _ = _pieces(model, dataset, batch)
    loss, _ = forward_loss(model.forward_model, s_t.detach(), a_t, s_next)
    loss.backward()
    _assert_no_encoder_grad(model)
    assert _has_grad(model.forward_model)


def test_probe_loss_gives_no_encoder_gradient(step_setup):
    model, dataset, batch = step_setup
    model.zero_grad(set_to_none=True)
    s_t, *_, true = _pieces(model, dataset, batch)
    loss = (model.probe(s_t.detach()) - true).pow(2).sum(dim=1).mean()
    loss.backward()
    _assert_no_encoder_grad(model)
    assert _has_grad(model.probe)


def test_inverse_loss_does_reach_the_encoder(step_setup):
    model, dataset, batch = step_setup
    model.zero_grad(set_to_none=True)
    s_t, s_tk, _, _, _, a_t, k, _ = _pieces(model, dataset, batch)
    loss, _ = inverse_loss(model.inverse, model.config, s_t, s_tk, k, a_t)
    loss.backward()
    grads = _encoder_grads(model)
    assert all(g is not None for g in grads)
    assert all(torch.count_nonzero(g) > 0 for g in grads)
    assert not _has_grad(model.map)
    assert not _has_grad(model.forward_model)
    assert not _has_grad(model.probe)


def test_training_step_encoder_gradient_is_the_inverse_gradient(step_setup):
    model, dataset, batch = step_setup
    model.zero_grad(set_to_none=True)
    total, log = training_step(model, dataset, batch)
    total.backward()
    from_total = [g.clone() for g in _encoder_grads(model)]
    # the other networks are trained by the same step
    assert _has_grad(model.map) and _has_grad(model.forward_model) and _has_grad(model.probe)

    model.zero_grad(set_to_none=True)
    s_t, s_tk, _, _, _, a_t, k, _ = _pieces(model, dataset, batch)
    inv, _ = inverse_loss(model.inverse, model.config, s_t, s_tk, k, a_t)
    inv.backward()
    from_inverse = _encoder_grads(model)
    assert len(from_total) == len(from_inverse) > 0
    for got, want in zip(from_total, from_inverse, strict=True):
        assert torch.count_nonzero(want) > 0
        assert torch.allclose(got, want, rtol=1e-5, atol=1e-8)
    # the total is the sum of its four parts
    parts = log["map_loss"] + log["forward_nll"] + log["probe_mse"]
    assert total.item() == pytest.approx(inv.item() + parts, rel=1e-5)


def test_contrastive_on_phi_trains_the_encoder_and_psi_is_the_identity(walk300):
    # Table 2's "φ + contrastive": eq. (5) on φ itself. Its gradient reaches φ (all three
    # encodings: anchor, positive and negative); the default's does not.
    batch = sample_batch(len(walk300), _config(), 48, np.random.default_rng(0))
    grads = {}
    for target in ("psi", "phi"):
        torch.manual_seed(0)
        model = PclastModel(_config(contrastive_on=target))
        model.train()
        t = torch.as_tensor(batch.t)
        anchor = model.encode_at(walk300, batch.t)
        anchor = anchor if target == "phi" else anchor.detach()
        loss, _ = losses.map_objective(model, walk300, anchor, batch.t, batch.d, batch.r)
        loss.backward()
        grads[target] = [p.grad for p in model.encoder.parameters()]
        if target == "phi":
            latents = model.encode_at(walk300, t.numpy())
            assert torch.equal(model.map(latents), latents)
            assert list(model.map.net.parameters()) == []
    assert all(g is None or torch.count_nonzero(g) == 0 for g in grads["psi"])
    assert all(g is not None and torch.count_nonzero(g) > 0 for g in grads["phi"])


def test_contrastive_on_phi_training_step_adds_the_map_gradient(step_setup):
    # under "phi" the step's encoder gradient is the inverse loss's plus the contrastive one's
    _, dataset, batch = step_setup
    torch.manual_seed(0)
    model = PclastModel(_config(contrastive_on="phi"))
    model.train()
    total, _ = training_step(model, dataset, batch)
    total.backward()
    from_total = [g.clone() for g in _encoder_grads(model)]

    def encoder_grads(with_map):
        model.zero_grad(set_to_none=True)
        inv, s_t, _ = losses.inverse_objective(model, dataset, batch.t, batch.k)
        if with_map:
            ctr, _ = losses.map_objective(model, dataset, s_t, batch.t, batch.d, batch.r)
            inv = inv + ctr
        inv.backward()
        return _encoder_grads(model)

    both, inverse_only = encoder_grads(True), encoder_grads(False)
    close = [
        torch.allclose(a, b, rtol=1e-4, atol=1e-7) for a, b in zip(from_total, both, strict=True)
    ]
    assert all(close)
    differ = [
        not torch.allclose(a, b, rtol=1e-4, atol=1e-7)
        for a, b in zip(from_total, inverse_only, strict=True)
    ]
    assert any(differ)


def test_contrastive_on_is_validated():
    with pytest.raises(ValueError, match="contrastive_on must be one of"):
        ModelConfig(contrastive_on="both")


def test_k_max_1_is_exactly_a_one_step_inverse_model(walk300):
    # K_max = 1: every k is 1, so eq. (2) is eq. (1) on consecutive pairs (x_t, x_{t+1}), the
    # one-step inverse model that pclast_lite.representation.refine fits on a frozen φ
    config = _config(k_max=1, d_m=1)
    batch = sample_batch(len(walk300), config, 200, np.random.default_rng(3))
    assert np.all(batch.k == 1)
    torch.manual_seed(0)
    model = PclastModel(config)
    assert model.inverse.k_embedding.num_embeddings == 2
    loss, s_t, _ = losses.inverse_objective(model, walk300, batch.t, batch.k)
    s_next = model.encode_at(walk300, batch.t + 1)
    a_t = torch.as_tensor(walk300.actions[batch.t], dtype=torch.float32)
    ones = torch.ones(len(batch.t), dtype=torch.long)
    one_step, _ = inverse_loss(model.inverse, config, s_t, s_next, ones, a_t)
    assert loss.item() == pytest.approx(one_step.item(), rel=1e-6)


def test_training_step_parts_use_the_batch_indices(step_setup):
    # each logged part equals the loss recomputed from the states the batch names:
    # positives at t + d, negatives at r, the forward target at t + 1, the probe target at t
    model, dataset, batch = step_setup
    with torch.no_grad():
        # spread the latents and weight ψ's distances, so that every index matters
        for table in model.encoder.tables:
            table.mul_(30)
        model.map.beta.fill_(6.0)
        _, log = training_step(model, dataset, batch)
        s_t, s_tk, s_pos, s_neg, s_next, a_t, k, true = _pieces(model, dataset, batch)
        _, inv = inverse_loss(model.inverse, model.config, s_t, s_tk, k, a_t)
        _, ctr = contrastive_loss(model.map, s_t, s_pos, s_neg)
        _, fwd = forward_loss(model.forward_model, s_t, a_t, s_next)
        probe = (model.probe(s_t) - true).pow(2).sum(dim=1).mean().item()
    expected = {**inv, **ctr, **fwd, "probe_mse": probe}
    assert set(log) == set(expected)
    for key, value in expected.items():
        assert log[key] == pytest.approx(value, rel=1e-5), key
    # sensitivity: positives at t + k (not t + d) or a target at t (not t + 1) would show
    with torch.no_grad():
        _, wrong_ctr = contrastive_loss(model.map, s_t, s_tk, s_neg)
        _, wrong_fwd = forward_loss(model.forward_model, s_t, a_t, s_t)
    assert abs(wrong_ctr["map_loss"] - ctr["map_loss"]) > 1e-3 * abs(ctr["map_loss"])
    assert abs(wrong_fwd["forward_nll"] - fwd["forward_nll"]) > 1e-3 * abs(fwd["forward_nll"])


def test_training_step_log_keys(step_setup):
    model, dataset, batch = step_setup
    _, log = training_step(model, dataset, batch)
    expected = {"inverse_mse", "inverse_ce", "map_loss", "map_accuracy", "forward_nll"}
    assert expected | {"forward_mse", "probe_mse"} == set(log)


# ---------------------------------------------------------------------------------------------
# sample_batch
# ---------------------------------------------------------------------------------------------


def test_sample_batch_ranges():
    n, config = 40, _config(k_max=5, d_m=3)
    batch = sample_batch(n, config, 20000, np.random.default_rng(0))
    assert isinstance(batch, Batch)
    for name in ("t", "k", "d", "r"):
        assert getattr(batch, name).shape == (20000,)
    # every value of each range is drawn, and nothing outside it
    assert set(batch.t.tolist()) == set(range(0, n - 5 + 1))
    assert set(batch.k.tolist()) == set(range(1, 6))
    assert set(batch.d.tolist()) == set(range(1, 4))
    assert set(batch.r.tolist()) == set(range(0, n + 1))
    assert np.all(batch.t + batch.k <= n)
    assert np.all(batch.t + batch.d <= n)


def test_sample_batch_indices_fit_the_walk(walk300):
    config = _config(k_max=10, d_m=4)
    batch = sample_batch(len(walk300), config, 5000, np.random.default_rng(1))
    n_states = len(walk300.states)
    for index in (batch.t, batch.t + batch.k, batch.t + batch.d, batch.t + 1, batch.r):
        assert index.min() >= 0 and index.max() < n_states


def test_sample_batch_is_seeded():
    config = _config()
    a = sample_batch(100, config, 50, np.random.default_rng(3))
    b = sample_batch(100, config, 50, np.random.default_rng(3))
    c = sample_batch(100, config, 50, np.random.default_rng(4))
    assert all(np.array_equal(getattr(a, f), getattr(b, f)) for f in "tkdr")
    assert not np.array_equal(a.t, c.t)


@pytest.mark.parametrize("n", [1, 4, 5])
def test_sample_batch_rejects_short_walks(n):
    with pytest.raises(ValueError, match="k_max"):
        sample_batch(n, _config(k_max=5), 8, np.random.default_rng(0))


def test_sample_batch_accepts_walk_just_longer_than_k_max():
    batch = sample_batch(6, _config(k_max=5), 200, np.random.default_rng(0))
    assert set(batch.t.tolist()) == {0, 1}


# ---------------------------------------------------------------------------------------------
# Training and determinism
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def trained(walk2000):
    return train(walk2000, SMALL, TRAIN)


def test_train_log(trained):
    assert isinstance(trained, TrainResult)
    assert [entry["step"] for entry in trained.log] == [5, 10, 15, 20]
    keys = {"inverse_mse", "map_loss", "forward_nll", "probe_mse", "alpha", "beta", "seconds"}
    for entry in trained.log:
        assert keys <= set(entry)
        assert all(math.isfinite(v) for v in entry.values())
    seconds = [entry["seconds"] for entry in trained.log]
    assert seconds == sorted(seconds) and seconds[0] >= 0
    assert trained.seconds >= seconds[-1]
    assert not trained.model.training
    assert trained.model.config == SMALL


def test_train_changes_the_weights(trained):
    torch.manual_seed(TRAIN.seed)
    fresh = PclastModel(SMALL)
    changed = [
        name
        for name, value in fresh.state_dict().items()
        if not torch.equal(value, trained.model.state_dict()[name])
    ]
    assert any(name.startswith("encoder.") for name in changed)
    assert any(name.startswith("map.") for name in changed)
    assert "map.alpha" in changed and "map.beta" in changed


def test_train_is_deterministic(walk2000, trained):
    again = train(walk2000, SMALL, TRAIN)
    _assert_same_state(trained.model, again.model)
    # the log is identical except for the wall-clock "seconds"
    assert _without_time(again.log) == _without_time(trained.log)


def test_training_does_not_depend_on_the_thread_count(walk2000, monkeypatch):
    # The full profile's network sizes and batch, where two threads do split the work.
    config, steps = ModelConfig(), TrainConfig(steps=3, batch_size=512, log_every=3)
    seen = []
    real_step = training.training_step

    def counting_step(*args, **kwargs):
        seen.append(torch.get_num_threads())
        return real_step(*args, **kwargs)

    monkeypatch.setattr(training, "training_step", counting_step)
    results = {}
    for threads in ("1", "2"):
        monkeypatch.setenv("PCLAST_THREADS", threads)
        results[threads] = train(walk2000, config, steps)
    assert seen == [1] * 3 + [2] * 3
    _assert_same_state(results["1"].model, results["2"].model)
    assert _without_time(results["1"].log) == _without_time(results["2"].log)


def test_train_other_seed_differs(walk2000, trained):
    other = train(walk2000, SMALL, TrainConfig(steps=20, batch_size=64, log_every=5, seed=1))
    sa, sb = trained.model.state_dict(), other.model.state_dict()
    assert any(not torch.equal(sa[name], sb[name]) for name in sa)
    assert _without_time(other.log) != _without_time(trained.log)


def test_train_logs_the_last_step(walk300):
    result = train(walk300, _config(), TrainConfig(steps=3, batch_size=16, log_every=2))
    assert [entry["step"] for entry in result.log] == [2, 3]


# ---------------------------------------------------------------------------------------------
# Checkpoints
# ---------------------------------------------------------------------------------------------

META = {"maze": pl.HALLWAY.to_dict(), "train_config": TRAIN.to_dict(), "note": "test"}


@pytest.fixture
def checkpoint(tmp_path, trained):
    return save_model(trained, tmp_path / "ckpt" / "model.pt", META)


def _rewrite(path, edit):
    payload = torch.load(path, weights_only=True)
    edit(payload)
    torch.save(payload, path)


def test_checkpoint_round_trip(checkpoint, trained):
    assert checkpoint.is_file()
    loaded = load_model(checkpoint, expect=META)
    _assert_same_state(loaded.model, trained.model)
    assert loaded.log == trained.log
    assert loaded.seconds == trained.seconds
    assert loaded.model.config == trained.model.config
    assert not loaded.model.training
    positions = pl.HALLWAY.sample_free(np.random.default_rng(0), 20)
    np.testing.assert_array_equal(
        loaded.model.encode_positions(positions), trained.model.encode_positions(positions)
    )


def test_checkpoint_holds_only_tensors_and_json(checkpoint):
    payload = torch.load(checkpoint, weights_only=True)
    assert set(payload) == {"meta", "state_dict"}
    record = json.loads(payload["meta"])
    assert record["schema_version"] == SCHEMA_VERSION
    assert record["note"] == "test"
    assert record["model_config"] == SMALL.to_dict()
    assert all(isinstance(v, torch.Tensor) for v in payload["state_dict"].values())


def test_checkpoint_atomic_write_leaves_no_tmp(checkpoint):
    assert [p.name for p in checkpoint.parent.iterdir()] == ["model.pt"]


def test_checkpoint_failed_write_keeps_old_file(checkpoint, trained, monkeypatch):
    before = checkpoint.read_bytes()

    def broken_save(obj, handle):
        handle.write(b"half a checkpoint")
        raise OSError("disk full")

    monkeypatch.setattr(training.torch, "save", broken_save)
    with pytest.raises(OSError, match="disk full"):
        save_model(trained, checkpoint, META)
    monkeypatch.undo()
    assert checkpoint.read_bytes() == before
    assert [p.name for p in checkpoint.parent.iterdir()] == ["model.pt"]


@pytest.mark.parametrize("key", ["maze", "train_config", "note"])
def test_load_model_expect_mismatch(checkpoint, key):
    wrong = {"maze": pl.ROOMS.to_dict(), "train_config": {"steps": 1}, "note": "other"}[key]
    with pytest.raises(ValueError, match=key):
        load_model(checkpoint, expect={key: wrong})


def test_load_model_expect_missing_key(checkpoint):
    with pytest.raises(ValueError, match="dataset_sha256"):
        load_model(checkpoint, expect={"dataset_sha256": "abc"})


def test_load_model_corrupted_middle(checkpoint):
    data = bytearray(checkpoint.read_bytes())
    middle = len(data) // 2
    data[middle : middle + 64] = bytes(64)
    data[middle + 64 : middle + 128] = b"\xff" * 64
    checkpoint.write_bytes(bytes(data))
    with pytest.raises(ValueError):
        load_model(checkpoint)


@pytest.mark.parametrize("content", [b"", b"garbage" * 100, b"PK\x03\x04" + b"\x00" * 50])
def test_load_model_garbage(tmp_path, content):
    path = tmp_path / "bad.pt"
    path.write_bytes(content)
    with pytest.raises(ValueError, match="not a readable"):
        load_model(path)


def test_load_model_truncated(checkpoint):
    data = checkpoint.read_bytes()
    checkpoint.write_bytes(data[: len(data) // 3])
    with pytest.raises(ValueError):
        load_model(checkpoint)


def test_load_model_edited_weights(checkpoint):
    def edit(payload):
        name = sorted(payload["state_dict"])[0]
        payload["state_dict"][name] += 1

    _rewrite(checkpoint, edit)
    with pytest.raises(ValueError, match="checksum"):
        load_model(checkpoint)


@pytest.mark.parametrize("version", [SCHEMA_VERSION + 1, 0, None, "1"])
def test_load_model_wrong_schema_version(checkpoint, version):
    def edit(payload):
        record = json.loads(payload["meta"])
        record["schema_version"] = version
        payload["meta"] = json.dumps(record)

    _rewrite(checkpoint, edit)
    with pytest.raises(ValueError, match="schema version"):
        load_model(checkpoint)


def test_load_model_architecture_mismatch(checkpoint):
    def edit(payload):  # weights intact (checksum valid) but a different recorded architecture
        record = json.loads(payload["meta"])
        record["model_config"]["latent_dim"] = 8
        payload["meta"] = json.dumps(record)

    _rewrite(checkpoint, edit)
    with pytest.raises(ValueError, match="architecture"):
        load_model(checkpoint)


def test_load_model_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_model(tmp_path / "nope.pt")


# ---------------------------------------------------------------------------------------------
# get_model
# ---------------------------------------------------------------------------------------------

CACHE_MODEL = _config()
CACHE_DATA = DataConfig(num_transitions=2000)


def test_get_model_caches(tmp_cache, monkeypatch):
    calls = []
    real_train = training.train

    def counting_train(*args, **kwargs):
        calls.append(args)
        return real_train(*args, **kwargs)

    monkeypatch.setattr(training, "train", counting_train)
    config = TrainConfig(steps=3, batch_size=16, log_every=1)
    first = training.get_model("hallway", CACHE_MODEL, config, CACHE_DATA)
    assert len(calls) == 1
    files = sorted((tmp_cache / "models").glob("*.pt"))
    assert len(files) == 1
    assert files[0].name.startswith("hallway-")

    def no_train(*args, **kwargs):
        raise AssertionError("get_model trained although a checkpoint was cached")

    monkeypatch.setattr(training, "train", no_train)
    second = training.get_model("hallway", CACHE_MODEL, config, CACHE_DATA)
    _assert_same_state(first.model, second.model)
    assert second.log == first.log
    assert second.model.config == CACHE_MODEL

    monkeypatch.setattr(training, "train", counting_train)
    other = training.get_model(
        "hallway", CACHE_MODEL, TrainConfig(steps=4, batch_size=16, log_every=1), CACHE_DATA
    )
    assert len(calls) == 2
    assert len(list((tmp_cache / "models").glob("*.pt"))) == 2
    assert [entry["step"] for entry in other.log] == [1, 2, 3, 4]
    assert not list((tmp_cache / "models").glob("*.tmp"))


def test_get_model_key_covers_model_config(tmp_cache):
    config = TrainConfig(steps=2, batch_size=16, log_every=1)
    a = training.get_model("hallway", CACHE_MODEL, config, CACHE_DATA)
    b = training.get_model("hallway", _config(map_dim=5), config, CACHE_DATA)
    assert len(list((tmp_cache / "models").glob("*.pt"))) == 2
    assert a.model.config.map_dim == 3 and b.model.config.map_dim == 5


def test_numpy_conveniences_accept_float64_latents():
    # k-means centres and other scikit-learn outputs are float64
    model = PclastModel(SMALL)
    phi = model.encode_positions(np.array([[0.1, 0.1], [0.9, 0.9]])).astype(np.float64)
    assert model.map_latents(phi).shape == (2, SMALL.map_dim)
    assert model.predict(phi, np.zeros((2, 2))).shape == (2, SMALL.latent_dim)
    assert model.probe_positions(phi).shape == (2, 2)


def test_get_model_takes_the_walk_it_is_given(tmp_cache, monkeypatch):
    config = TrainConfig(steps=2, batch_size=16, log_every=1)
    walk = pl.get_dataset("hallway", CACHE_DATA)

    def no_load(*args, **kwargs):
        raise AssertionError("get_model loaded the walk although it was given")

    monkeypatch.setattr(training, "get_dataset", no_load)
    given = training.get_model("hallway", CACHE_MODEL, config, CACHE_DATA, dataset=walk)
    assert given.model.config == CACHE_MODEL
    other = pl.collect("hallway", 2000, seed=1)
    with pytest.raises(ValueError, match="is not the walk"):
        training.get_model("hallway", CACHE_MODEL, config, CACHE_DATA, dataset=other)


def test_planning_model_uses_the_settings_planning_stage(tmp_cache, monkeypatch):
    seen = []
    monkeypatch.setattr(
        training,
        "get_model",
        lambda maze, model, train, data, dataset=None: (
            seen.append((train, data)) or TrainResult(model=PclastModel(SMALL))
        ),
    )
    settings = pl.Settings.for_profile("quick")
    training.planning_model("hallway", 2, settings)
    train_config, data_config = seen[0]
    assert train_config == dataclasses.replace(settings.planning_train, seed=2)
    assert data_config == settings.planning_data == pl.Settings.for_profile("full").data


_CONCURRENT_TRAIN = """
import sys
import pclast_lite as pl
from pclast_lite.representation import training
from tests.test_training import CACHE_DATA, CACHE_MODEL
trained = []
real = training.train
training.train = lambda *a: trained.append(1) or real(*a)
training.get_model("hallway", CACHE_MODEL, pl.TrainConfig(steps=40, batch_size=64), CACHE_DATA)
print(len(trained))
"""


def test_two_processes_asking_for_one_model_train_it_once(tmp_cache):
    import subprocess
    import sys
    from pathlib import Path

    pl.get_dataset("hallway", CACHE_DATA)  # both processes then start training at once
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PCLAST_CACHE_DIR": str(tmp_cache), "PYTHONPATH": str(root)}
    workers = [
        subprocess.Popen([sys.executable, "-c", _CONCURRENT_TRAIN], env=env, stdout=subprocess.PIPE)
        for _ in range(2)
    ]
    trained = sorted(int(worker.communicate()[0]) for worker in workers)
    assert trained == [0, 1]
    assert len(list((tmp_cache / "models").glob("*.pt"))) == 1
