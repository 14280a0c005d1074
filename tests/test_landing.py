"""The landing model of the planner's last step: its fit, its cache and the planner's use of it."""

import dataclasses

import numpy as np
import pytest
import torch

import pclast_lite as pl
from pclast_lite.core.config.planning import PlannerConfig
from pclast_lite.core.config.representation import LandingConfig, ModelConfig
from pclast_lite.core.config.settings import Settings
from pclast_lite.data.maze import collect
from pclast_lite.envs.observation import GRID_SIZE, pixel_center, render_observations
from pclast_lite.evaluation.harness import run_episode
from pclast_lite.experiments import planner_rows
from pclast_lite.planning.planner import Planner
from pclast_lite.representation.landing import LandingModel, fit_landing, get_landing
from pclast_lite.representation.networks import (
    ForwardModel,
    InverseModel,
    PclastModel,
    RefinedNetworks,
)

pytestmark = pytest.mark.usefixtures("one_torch_thread")

TINY = LandingConfig(
    steps=600, batch_size=64, latent_dim=8, hidden_dim=16, head_hidden=16, log_every=100
)
OPEN = pl.Maze(walls=[], name="open")


class _ExactLanding(LandingModel):
    """The displacement between the two images' pixel centres: what a perfect model answers."""

    def forward(self, images, goals):
        def where(batch):
            index = batch.reshape(len(batch), -1).argmax(dim=1).numpy()
            return torch.as_tensor(pixel_center(*np.divmod(index, GRID_SIZE)))

        return (where(goals) - where(images)).float()


def _refined(model, landing):
    config = model.config
    return RefinedNetworks(
        ForwardModel(config.latent_dim, 8),
        InverseModel(config.latent_dim, 1, config.k_embedding, 8, config.action_bins),
        landing=landing,
    )


def test_the_fit_lowers_the_loss_and_is_repeatable():
    walk = collect(OPEN, 3000, seed=0)
    model, log = fit_landing(walk, TINY, seed=1)
    again, _ = fit_landing(walk, TINY, seed=1)
    # Predicting the mean action scores the actions' variance; the fit must halve it.
    assert log[-1]["loss"] < 0.5 * walk.actions.var(axis=0).mean(), log
    for a, b in zip(model.state_dict().values(), again.state_dict().values(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)


def test_images_and_pixel_indices_give_the_same_actions():
    model = LandingModel(TINY).eval()
    points = OPEN.sample_free(np.random.default_rng(0), 6)
    images = torch.as_tensor(render_observations(points))
    index = images.reshape(6, -1).argmax(dim=1)
    with torch.no_grad():
        by_image = model(images[:3], images[3:])
        by_index = model.forward_indices(index[:3], index[3:])
    torch.testing.assert_close(by_image, by_index, rtol=1e-5, atol=1e-6)


def test_it_is_cached_per_walk_config_and_seed(tmp_cache):
    settings = dataclasses.replace(
        Settings.for_profile("quick"), planning_data=pl.DataConfig(2000), landing=TINY
    )
    first = get_landing(OPEN, 0, settings)
    files = sorted(p.name for p in (tmp_cache / "refined").glob("open-landing-*.pt"))
    assert len(files) == 1
    again = get_landing(OPEN, 0, settings)
    for a, b in zip(first.state_dict().values(), again.state_dict().values(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    wider = dataclasses.replace(TINY, latent_dim=9)
    other_walk = pl.DataConfig(2000, seed=1)
    for changed in (
        settings,
        dataclasses.replace(settings, landing=wider),
        dataclasses.replace(settings, planning_data=other_walk),
    ):
        get_landing(OPEN, 1 if changed is settings else 0, changed)
    # a new file for a new seed, a new config and a new walk
    assert len(list((tmp_cache / "refined").glob("open-landing-*.pt"))) == 4
    with pytest.raises(ValueError, match="training_seed"):
        get_landing(OPEN, -1, settings)


def test_the_planner_lands_within_the_radius_from_a_tenth_away(tiny_model):
    refined = _refined(tiny_model, _ExactLanding(TINY))
    config = PlannerConfig(finish="landing", samples=10, elites=2)
    planner = Planner(tiny_model, config, levels=1, refined=refined)
    # An untrained ψ rates any goal reachable or none; make it say "reachable" here.
    with torch.no_grad():
        tiny_model.map.alpha.fill_(5.0)
        tiny_model.map.beta.fill_(-5.0)
    start, goal = np.array([0.3, 0.4]), np.array([0.37, 0.47])
    episode = run_episode(planner, OPEN, start, goal, budget=1)
    assert episode.success and episode.steps == 1
    assert np.linalg.norm(episode.positions[-1] - goal) < 0.015  # within one pixel's diagonal


def test_landing_needs_refined_networks_and_the_model():
    with pytest.raises(ValueError, match="networks='refined'"):
        PlannerConfig(finish="landing", networks="joint")
    model = PclastModel(ModelConfig(latent_dim=8, inverse_hidden=8, map_hidden=8, map_dim=3))
    config = PlannerConfig(finish="landing", samples=10, elites=2)
    with pytest.raises(ValueError, match="landing model"):
        Planner(model, config, refined=_refined(model, None))


@pytest.mark.parametrize(
    "field", ["steps", "batch_size", "latent_dim", "hidden_dim", "head_hidden"]
)
def test_bad_sizes_are_refused(field):
    with pytest.raises(ValueError, match=field):
        LandingConfig(**{field: 0})


def test_planner_networks_add_the_landing_model_when_the_planner_needs_it(monkeypatch):
    calls = []
    monkeypatch.setattr(planner_rows, "get_refined", lambda *a: ("model", _refined_stub()))
    monkeypatch.setattr(planner_rows, "get_landing", lambda *a: calls.append(a) or "landing")
    settings = Settings.for_profile("quick")
    _, refined = planner_rows.planner_networks(pl.get_maze("hallway"), 0, settings, None)
    assert refined.landing is None and not calls
    landing = dataclasses.replace(settings, planner=PlannerConfig(finish="landing"))
    _, refined = planner_rows.planner_networks(pl.get_maze("hallway"), 0, landing, None)
    assert refined.landing == "landing" and len(calls) == 1


def _refined_stub():
    return RefinedNetworks(ForwardModel(8, 8), InverseModel(8, 1, 45, 8, 20))
