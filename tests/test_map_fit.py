"""Maps ψ refitted on a frozen φ: the quasimetric objective, hard negatives, caching."""

import dataclasses

import numpy as np
import pytest
import torch

import pclast_lite as pl
from pclast_lite.core.config.representation import (
    DataConfig,
    MapFitConfig,
    ModelConfig,
    TrainConfig,
)
from pclast_lite.representation import map_fit
from pclast_lite.representation.networks import PclastMap

pytestmark = pytest.mark.usefixtures("one_torch_thread")

SMALL = ModelConfig(latent_dim=16, inverse_hidden=32, map_hidden=16, map_dim=4, forward_hidden=16)


def chain_walk(length, seed=0):
    """A random walk on the 3-state chain 0 - 1 - 2 (each step to a neighbour)."""
    rng = np.random.default_rng(seed)
    states = [1]
    for _ in range(length):
        here = states[-1]
        states.append(1 if here != 1 else int(rng.choice([0, 2])))
    return torch.as_tensor(states)


def test_the_quasimetric_map_learns_step_counts_on_a_three_state_chain():
    # States 0 - 1 - 2: transitions are one step apart, 0 and 2 two steps. The constraint holds
    # every transition within 1 and random pairs are pushed apart, so the distances are 1, 1, 2.
    table = torch.eye(3)
    config = MapFitConfig(
        steps=1500, objective="quasimetric", tolerance=0.02, batch_size=64, lr=1e-2, log_every=100
    )
    psi, log = map_fit.fit_map(table, chain_walk(2000), config, hidden=32, out_dim=2)
    with torch.no_grad():
        points = psi(table)
    d = torch.cdist(points, points).numpy()
    assert d[0, 1] == pytest.approx(1.0, abs=0.05)
    assert d[1, 2] == pytest.approx(1.0, abs=0.05)
    assert d[0, 2] == pytest.approx(2.0, abs=0.1)
    assert log[-1]["violation"] < 0.02**2 * 4
    # α = β = 0 afterwards: the logit 1 − d² says "one step away" exactly for d < 1
    assert psi.alpha.item() == psi.beta.item() == 0.0
    assert psi.logit(points[:1], points[:1] * 0.99 + points[1:2] * 0.01).item() > 0
    assert psi.logit(points[:1], points[2:3]).item() < 0


def test_the_contrastive_refit_pulls_positives_and_pushes_negatives():
    # On the same chain with d_m = 1: neighbours are positives, random states negatives, so
    # 0 and 2 (never one step apart) end up further apart than either neighbour pair.
    config = MapFitConfig(steps=800, d_m=1, batch_size=64, lr=3e-3, log_every=100)
    psi, log = map_fit.fit_map(torch.eye(3), chain_walk(2000), config, hidden=32, out_dim=2)
    with torch.no_grad():
        points = psi(torch.eye(3))
    d = torch.cdist(points, points).numpy()
    assert d[0, 2] > max(d[0, 1], d[1, 2])
    assert log[-1]["map_accuracy"] > log[0]["map_accuracy"] - 1e-9


def test_hard_negatives_are_the_candidates_psi_places_closest():
    torch.manual_seed(0)
    psi = PclastMap(4, 8, 3)
    anchors, candidates = torch.randn(5, 4), torch.randn(5, 6, 4)
    chosen = map_fit.hard_negatives(psi, anchors, candidates)
    with torch.no_grad():
        distance = (psi(candidates.flatten(0, 1)).view(5, 6, 3) - psi(anchors)[:, None]).norm(dim=2)
    for i in range(5):
        assert torch.equal(chosen[i], candidates[i, int(distance[i].argmin())])


@pytest.mark.parametrize("negatives", ["random", "hard"])
def test_fit_map_is_seeded(negatives):
    config = MapFitConfig(steps=30, negatives=negatives, batch_size=32, log_every=10)
    walk = chain_walk(500)
    first, _ = map_fit.fit_map(torch.eye(3), walk, config, hidden=8, out_dim=2)
    again, _ = map_fit.fit_map(torch.eye(3), walk, config, hidden=8, out_dim=2)
    other, _ = map_fit.fit_map(
        torch.eye(3), walk, dataclasses.replace(config, seed=1), hidden=8, out_dim=2
    )
    for a, b in zip(first.state_dict().values(), again.state_dict().values(), strict=True):
        assert torch.equal(a, b)
    assert not torch.equal(first.net[0].weight, other.net[0].weight)


def test_fit_map_rejects_bad_inputs():
    config = MapFitConfig(steps=5, d_m=4)
    with pytest.raises(ValueError, match="table must be"):
        map_fit.fit_map(torch.eye(3)[0], chain_walk(50), config)
    with pytest.raises(ValueError, match="longer than d_m=4"):
        map_fit.fit_map(torch.eye(3), chain_walk(3), config)


@pytest.mark.parametrize(
    "bad, match",
    [
        ({"objective": "metric"}, "objective must be one of"),
        ({"negatives": "semi-hard"}, "negatives must be one of"),
        ({"d_m": 0}, "d_m must be a positive int"),
        ({"offset": 0.0}, "offset must be a positive"),
        ({"tolerance": -1.0}, "tolerance must be a positive"),
        ({"hard_candidates": 0}, "hard_candidates must be a positive int"),
    ],
)
def test_map_fit_config_is_validated(bad, match):
    with pytest.raises(ValueError, match=match):
        MapFitConfig(**{"steps": 10, **bad})


def test_with_map_swaps_psi_only(tiny_model):
    psi = PclastMap(8, 8, 3)
    swapped = map_fit.with_map(tiny_model, psi)
    assert swapped.map is not tiny_model.map
    assert torch.equal(swapped.map.net[0].weight, psi.net[0].weight)
    for a, b in zip(swapped.encoder.parameters(), tiny_model.encoder.parameters(), strict=True):
        assert torch.equal(a, b)
    with pytest.raises(ValueError, match="psi reads 5-d latents"):
        map_fit.with_map(tiny_model, PclastMap(5, 8, 3))


def test_get_fitted_map_fits_once_and_keys_on_the_config(tmp_cache, monkeypatch):
    settings = dataclasses.replace(
        pl.Settings.for_profile("quick"),
        model=SMALL,
        planning_data=DataConfig(3000),
        planning_train=TrainConfig(steps=20, batch_size=64),
    )
    calls = []
    real = map_fit.fit_map
    monkeypatch.setattr(map_fit, "fit_map", lambda *a: calls.append(a[2]) or real(*a))
    config = MapFitConfig(steps=20, batch_size=32, log_every=10)
    model, log, seconds = map_fit.get_fitted_map("hallway", 0, config, settings)
    again, log_again, _ = map_fit.get_fitted_map("hallway", 0, config, settings)
    assert calls == [config] and log == log_again and seconds > 0
    latents = model.encode_positions(np.array([[0.1, 0.1], [0.9, 0.5]]))
    np.testing.assert_array_equal(model.map_latents(latents), again.map_latents(latents))
    base = pl.planning_model("hallway", 0, settings)
    np.testing.assert_array_equal(
        latents, base.encode_positions(np.array([[0.1, 0.1], [0.9, 0.5]]))
    )
    assert not np.allclose(model.map_latents(latents), base.map_latents(latents))
    other = dataclasses.replace(config, objective="quasimetric")
    map_fit.get_fitted_map("hallway", 0, other, settings)
    assert calls == [config, other]
    files = sorted((tmp_cache / "maps").glob("*.pt"))
    assert len(files) == 2
    # an edited checkpoint is refused with a clear error
    for file in files:
        file.write_bytes(file.read_bytes()[:-10])
    with pytest.raises(ValueError, match="not a readable pclast_lite checkpoint"):
        map_fit.get_fitted_map("hallway", 0, config, settings)
