"""Shapes and exact identities of the networks in :mod:`pclast_lite.representation.networks`."""

import numpy as np
import pytest
import torch

import pclast_lite as pl
from pclast_lite.core.config.representation import ModelConfig
from pclast_lite.envs.observation import position_to_index, render_observations
from pclast_lite.representation.encoders import POOL_FACTORS, CompactEncoder, MixerEncoder
from pclast_lite.representation.networks import (
    ForwardModel,
    InverseModel,
    PclastMap,
    PclastModel,
    Probe,
)

B = 6
LATENT = 16


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _small_config(**overrides):
    fields = {
        "latent_dim": LATENT,
        "k_max": 4,
        "k_embedding": 5,
        "inverse_hidden": 12,
        "action_bins": 7,
        "map_hidden": 10,
        "map_dim": 3,
        "forward_hidden": 9,
    }
    fields.update(overrides)
    return ModelConfig(**fields)


def _random_positions(n, seed=0):
    positions = np.random.default_rng(seed).uniform(0.0, 1.0, size=(n, 2))
    # the image's edges and corners, including the clipped x = 1 and y = 1
    extra = np.array([[0.0, 0.0], [0.999, 0.0], [0.0, 0.999], [1.0, 1.0], [0.5, 0.5]])
    return np.concatenate([positions, extra])


def _images(positions):
    return torch.as_tensor(render_observations(positions))


# ---------------------------------------------------------------------------------------------
# CompactEncoder
# ---------------------------------------------------------------------------------------------


@pytest.fixture
def compact():
    torch.manual_seed(0)
    return CompactEncoder(latent_dim=LATENT, hidden_dim=24)


def test_compact_shapes(compact):
    positions = _random_positions(B - 5)
    assert _images(positions).shape == (B, 1, 100, 100)
    assert compact(_images(positions)).shape == (B, LATENT)
    index = torch.as_tensor(position_to_index(positions))
    assert compact.forward_indices(index).shape == (B, LATENT)


def test_compact_tables_follow_pool_factors(compact):
    assert [tuple(t.shape) for t in compact.tables] == [((100 // f) ** 2, 24) for f in POOL_FACTORS]


def test_compact_one_hot_forward_equals_forward_indices(compact):
    positions = _random_positions(200, seed=1)
    from_images = compact(_images(positions))
    from_index = compact.forward_indices(torch.as_tensor(position_to_index(positions)))
    assert torch.allclose(from_images, from_index, atol=1e-5)
    # not trivially equal: different positions give different latents
    assert not torch.allclose(from_index[0], from_index[1], atol=1e-3)


def test_compact_forward_indices_matches_float_images(compact):
    positions = _random_positions(20, seed=2)
    images = torch.as_tensor(render_observations(positions, dtype=np.float32))
    index = torch.as_tensor(position_to_index(positions))
    assert torch.allclose(compact(images), compact.forward_indices(index), atol=1e-5)


def _hidden(encoder, images):
    """The first layer's output (the input of LeakyReLU) of ``encoder`` on ``images``."""
    seen = []
    handle = encoder.rest.register_forward_pre_hook(lambda _m, args: seen.append(args[0]))
    try:
        out = encoder(images)
    finally:
        handle.remove()
    return seen[0], out


def test_compact_forward_on_two_pixel_image_is_linear_first_layer(compact):
    positions = np.array([[0.13, 0.77], [0.81, 0.05]])
    one_hot = _images(positions).float()
    both = one_hot.sum(dim=0, keepdim=True)
    assert both.sum() == 2
    hidden_both, out = _hidden(compact, both)
    assert out.shape == (1, LATENT)
    assert torch.isfinite(out).all()
    hidden_single, _ = _hidden(compact, one_hot)
    # the first layer is linear in the image: h(x1 + x2) = h(x1) + h(x2) - bias
    expected = hidden_single[0] + hidden_single[1] - compact.bias
    assert torch.allclose(hidden_both[0], expected, atol=1e-5)


def test_compact_forward_on_random_image(compact):
    images = torch.rand(3, 1, 100, 100, generator=torch.Generator().manual_seed(0))
    out = compact(images)
    assert out.shape == (3, LATENT)
    assert torch.isfinite(out).all()
    assert not torch.allclose(out, compact(torch.zeros(3, 1, 100, 100)), atol=1e-4)


# ---------------------------------------------------------------------------------------------
# MixerEncoder
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["train", "eval"])
def test_mixer_forward_shape_patch5(mode):
    # patch 5 gives 400 tokens, which GroupNorm(8, .) accepts
    torch.manual_seed(0)
    encoder = MixerEncoder(latent_dim=LATENT, channels=16, patch=5)
    encoder.train(mode == "train")
    out = encoder(_images(_random_positions(4, seed=3)[:4]))
    assert out.shape == (4, LATENT)
    assert torch.isfinite(out).all()


@pytest.mark.parametrize("mode", ["train", "eval"])
def test_mixer_forward_shape_default_patch(mode):
    torch.manual_seed(0)
    encoder = MixerEncoder(latent_dim=LATENT, channels=16)
    encoder.train(mode == "train")
    out = encoder(_images(_random_positions(4, seed=3)[:4]))
    assert out.shape == (4, LATENT)
    assert torch.isfinite(out).all()


def test_mixer_rejects_patch_not_dividing_grid():
    with pytest.raises(ValueError, match="patch"):
        MixerEncoder(latent_dim=LATENT, patch=3)


# ---------------------------------------------------------------------------------------------
# Heads
# ---------------------------------------------------------------------------------------------


def test_inverse_model_shapes():
    torch.manual_seed(0)
    model = InverseModel(latent_dim=LATENT, k_max=4, k_embedding=5, hidden_dim=12, bins=7)
    s_t, s_tk = torch.randn(B, LATENT), torch.randn(B, LATENT)
    k = torch.tensor([1, 2, 3, 4, 1, 4])
    action, logits = model(s_t, s_tk, k)
    assert action.shape == (B, 2)
    assert logits.shape == (B, 2, 7)
    # k matters: the same latents with another k give another action
    other, _ = model(s_t, s_tk, torch.full((B,), 2))
    assert not torch.allclose(action, other)


def test_pclast_map_shapes_and_logit_formula():
    torch.manual_seed(0)
    psi = PclastMap(latent_dim=LATENT, hidden_dim=10, out_dim=3)
    m_a, m_b = psi(torch.randn(B, LATENT)), psi(torch.randn(B, LATENT))
    assert m_a.shape == (B, 3)
    with torch.no_grad():
        psi.alpha.fill_(0.3)
        psi.beta.fill_(-0.4)
    logit = psi.logit(m_a, m_b)
    assert logit.shape == (B,)
    a, b = m_a.detach().numpy().astype(np.float64), m_b.detach().numpy().astype(np.float64)
    expected = np.exp(0.3) - np.exp(-0.4) * np.sum((a - b) ** 2, axis=1)
    np.testing.assert_allclose(logit.detach().numpy(), expected, rtol=1e-5, atol=1e-6)


def test_pclast_map_alpha_beta_are_learnable_scalars():
    psi = PclastMap(latent_dim=LATENT, hidden_dim=10, out_dim=3)
    names = {name for name, _ in psi.named_parameters()}
    assert {"alpha", "beta"} <= names
    assert psi.alpha.shape == psi.beta.shape == ()


def test_forward_model_shapes_and_residual_mean():
    torch.manual_seed(0)
    delta = ForwardModel(latent_dim=LATENT, hidden_dim=9)
    s, a = torch.randn(B, LATENT), torch.rand(B, 2) * 0.4 - 0.2
    mean, log_std = delta(s, a)
    assert mean.shape == log_std.shape == (B, LATENT)
    raw = delta.net(torch.cat([s, a], dim=1))
    assert torch.allclose(mean, s + raw[:, :LATENT])
    assert torch.allclose(log_std, raw[:, LATENT:].clamp(-6, 2))


def test_forward_model_log_std_is_clamped():
    torch.manual_seed(0)
    delta = ForwardModel(latent_dim=LATENT, hidden_dim=9)
    with torch.no_grad():
        last = delta.net[-1]
        last.weight.mul_(1e4)
        last.bias.mul_(1e4)
    s, a = torch.randn(64, LATENT) * 10, torch.rand(64, 2) * 0.4 - 0.2
    raw = delta.net(torch.cat([s, a], dim=1))[:, LATENT:]
    assert raw.min() < -6 and raw.max() > 2  # the clamp has work to do
    _, log_std = delta(s, a)
    assert log_std.min().item() == -6.0
    assert log_std.max().item() == 2.0


def test_probe_shape():
    probe = Probe(latent_dim=LATENT, hidden_dim=8)
    assert probe(torch.randn(B, LATENT)).shape == (B, 2)


# ---------------------------------------------------------------------------------------------
# PclastModel
# ---------------------------------------------------------------------------------------------


def _check_model(model, config):
    positions = _random_positions(B - 5, seed=4)
    latents = model.encode_positions(positions)
    assert latents.shape == (B, config.latent_dim)
    assert model.encode_images(render_observations(positions)).shape == (B, config.latent_dim)
    assert model.map_latents(latents).shape == (B, config.map_dim)
    actions = np.zeros((B, 2))
    assert model.predict(latents, actions).shape == (B, config.latent_dim)
    assert model.probe_positions(latents).shape == (B, 2)
    assert model.encode_batch(positions).shape == (B, config.latent_dim)


def test_pclast_model_compact():
    torch.manual_seed(0)
    config = _small_config(encoder="compact")
    model = PclastModel(config)
    assert isinstance(model.encoder, CompactEncoder)
    assert isinstance(model.inverse, InverseModel)
    assert isinstance(model.map, PclastMap)
    assert isinstance(model.forward_model, ForwardModel)
    assert isinstance(model.probe, Probe)
    assert model.inverse.bins == config.action_bins
    assert model.map.net[-1].out_features == config.map_dim
    model.train()
    _check_model(model, config)
    assert model.training  # the NumPy helpers restore the mode
    positions = _random_positions(30, seed=5)
    np.testing.assert_allclose(
        model.encode_positions(positions),
        model.encode_images(render_observations(positions)),
        atol=1e-5,
    )


def test_pclast_model_encode_positions_batches():
    torch.manual_seed(0)
    model = PclastModel(_small_config())
    positions = pl.HALLWAY.sample_free(np.random.default_rng(0), 10)
    whole = model.encode_positions(positions)
    parts = model._batched(model.encode_batch, positions, batch=3)
    np.testing.assert_allclose(whole, parts, atol=1e-6)


def test_pclast_model_mixer():
    torch.manual_seed(0)
    config = _small_config(encoder="mixer")
    model = PclastModel(config)
    assert isinstance(model.encoder, MixerEncoder)
    model.eval()
    _check_model(model, config)
    assert not model.training
