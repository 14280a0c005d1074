"""The low-level solvers on a convex toy problem, and the latent objective's plumbing."""

import numpy as np
import pytest
import torch

from pclast_lite.core.config.planning import PlannerConfig
from pclast_lite.planning.low_level import (
    AcroCost,
    PclastCost,
    adam_plan,
    cem,
    cem_iterations,
    latent_objective,
    rollout,
)

pytestmark = pytest.mark.usefixtures("one_torch_thread")

TARGET = torch.tensor([0.3, -0.1])


def point_mass(actions: torch.Tensor) -> torch.Tensor:
    """Σ_t ‖x_t − target‖² for a wall-free point mass x_{t+1} = x_t + a_t from the origin."""
    positions = actions.cumsum(dim=1)
    return (positions - TARGET).pow(2).sum(dim=(1, 2))


# The optimum moves (0.2, -0.1) then (0.1, 0): cost 0.1² after the first step, 0 after.
OPTIMUM = 0.01


def _mean_output(**kwargs) -> PlannerConfig:
    return PlannerConfig(sample_output=False, **kwargs)


def test_cem_solves_the_convex_toy_problem():
    config = PlannerConfig(horizon=5, iterations=8, samples=300, elites=30, sample_output=False)
    plan = cem(point_mass, config, torch.Generator().manual_seed(0))
    assert plan.shape == (5, 2)
    assert point_mass(plan[None]).item() == pytest.approx(OPTIMUM, abs=2e-3)
    np.testing.assert_allclose(plan[0].numpy(), [0.2, -0.1], atol=0.02)


def test_cem_improves_with_iterations():
    generator = torch.Generator().manual_seed(0)
    costs = [
        point_mass(cem(point_mass, _mean_output(horizon=5, iterations=n), generator)[None]).item()
        for n in (1, 6)
    ]
    assert costs[1] < costs[0]


def test_cem_respects_the_action_box():
    far = torch.tensor([5.0, 5.0])

    def objective(actions):
        return (actions.cumsum(dim=1) - far).pow(2).sum(dim=(1, 2))

    config = _mean_output(horizon=3, iterations=8)
    plan = cem(objective, config, torch.Generator().manual_seed(0))
    assert plan.abs().max().item() <= 0.2
    # Every step should push to the box's corner; clipped elites average just below it.
    np.testing.assert_allclose(plan.numpy(), 0.2, atol=0.02)


def test_sampled_output_spreads_around_the_mean():
    # Paper Algorithm 3 draws its output from the final Gaussian: outputs vary, stay in the box
    # and centre on the mean's answer.
    config = PlannerConfig(horizon=5, iterations=8, samples=300, elites=30)
    generator = torch.Generator().manual_seed(0)
    firsts = torch.stack([cem(point_mass, config, generator)[0] for _ in range(20)])
    assert firsts.abs().max().item() <= 0.2 + 1e-6  # float32(0.2) is 0.2000000030
    assert firsts.std(dim=0).max().item() > 0
    np.testing.assert_allclose(firsts.mean(dim=0).numpy(), [0.2, -0.1], atol=0.03)


def test_cem_is_repeatable_with_the_same_generator():
    config = PlannerConfig(horizon=4)
    a = cem(point_mass, config, torch.Generator().manual_seed(7))
    b = cem(point_mass, config, torch.Generator().manual_seed(7))
    torch.testing.assert_close(a, b)


def test_adam_solves_the_convex_toy_problem():
    config = PlannerConfig(solver="adam", horizon=5, adam_steps=200, adam_lr=0.1)
    plan = adam_plan(point_mass, config, torch.Generator().manual_seed(0))
    assert plan.abs().max().item() <= 0.2
    assert point_mass(plan[None]).item() == pytest.approx(OPTIMUM, abs=2e-3)


def test_warm_start_shape_is_checked():
    with pytest.raises(ValueError, match=r"warm_start must have shape \(5, 2\)"):
        cem(point_mass, PlannerConfig(horizon=5), torch.Generator(), torch.zeros(4, 2))


def test_warm_start_is_used():
    # One iteration with a tiny spread stays at the warm start.
    config = PlannerConfig(horizon=2, iterations=1, init_std=1e-6)
    warm = torch.tensor([[0.1, 0.05], [-0.1, 0.0]])
    torch.testing.assert_close(
        cem(point_mass, config, torch.Generator(), warm), warm, atol=1e-5, rtol=0
    )


def test_rollout_chains_the_forward_model(tiny_model):
    model = tiny_model
    start = torch.randn(8)
    actions = torch.rand(3, 4, 2) * 0.4 - 0.2
    states = rollout(model.forward_model, start, actions)
    assert states.shape == (3, 4, 8)
    with torch.no_grad():
        manual = start.expand(3, -1)
        for t in range(4):
            manual = model.forward_model(manual, actions[:, t])[0]
    torch.testing.assert_close(states[:, -1].detach(), manual)


def test_costs_compare_with_their_targets(tiny_model):
    model = tiny_model
    latents = torch.randn(5, 2, 8)
    with torch.no_grad():
        target = model.map(latents[0, 0][None])[0]
        pclast = PclastCost(model, target)(latents)
    expected = (model.map(latents.flatten(0, 1)).view(5, 2, 3) - target).pow(2).sum(dim=(1, 2))
    torch.testing.assert_close(pclast, expected.detach())
    acro = AcroCost(latents[0, 0])(latents)
    torch.testing.assert_close(acro, (latents - latents[0, 0]).pow(2).sum(dim=(1, 2)))


def test_adam_through_the_model_leaves_its_weights_alone(tiny_model):
    model = tiny_model
    before = {k: v.clone() for k, v in model.state_dict().items()}
    objective = latent_objective(model.forward_model, torch.randn(8), AcroCost(torch.randn(8)))
    adam_plan(objective, PlannerConfig(solver="adam", horizon=3, adam_steps=5), torch.Generator())
    for name, value in model.state_dict().items():
        torch.testing.assert_close(value, before[name])
    assert all(p.grad is None for p in model.parameters())


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"solver": "mppi"}, "solver must be one of"),
        ({"elites": 1}, r"elites must be an int in \[2, samples=100\]"),
        ({"elites": 101}, r"elites must be an int in \[2, samples=100\]"),
        ({"horizon": 0}, "horizon must be a positive int"),
        ({"init_std": 0.0}, "init_std must be a positive, finite float"),
    ],
)
def test_planner_config_validates(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PlannerConfig(**kwargs)


def test_cem_iterations_trace_the_solve_that_cem_returns():
    config = PlannerConfig(horizon=3, iterations=4, samples=50, elites=5, sample_output=False)
    trace = list(cem_iterations(point_mass, config, torch.Generator().manual_seed(1)))
    plan = cem(point_mass, config, torch.Generator().manual_seed(1))
    assert len(trace) == 4
    torch.testing.assert_close(plan, trace[-1].mean.clamp(-0.2, 0.2))
    for step in trace:
        assert step.samples.shape == (50, 3, 2) and step.elites.shape == (5, 3, 2)
        assert torch.all(step.costs.topk(5, largest=False).values <= step.costs.median())
    widths = [step.std.mean().item() for step in trace]
    assert widths == sorted(widths, reverse=True)  # the Gaussian narrows
