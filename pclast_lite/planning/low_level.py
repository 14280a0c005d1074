"""The low-level planner: trajectory optimisation through the latent forward model δ.

Paper Appendix "Low-level planner", problem (app_traj_opt)::

    minimise_{a_0..a_{T-1}}  Σ_{t=1}^{T} ‖ψ(ŝ_t) − s̄*‖²   subject to  ŝ_{t+1} = δ(ŝ_t, a_t)

(the paper's sum also has the t = 0 term, a constant). Two solvers:

* :func:`cem`, the cross-entropy method of paper Algorithm 3: sample action sequences from a
  diagonal Gaussian, keep the ``elites`` cheapest, refit, repeat;
* :func:`adam_plan`, the first-order alternative of the Appendix's comparison: gradient descent
  with Adam on the action sequence, squashed into the action box with ``tanh``.

Two costs: :class:`PclastCost` (the one above) and :class:`AcroCost` (``‖ŝ_t − ŝ*‖²`` in the
raw latent space, which the paper shows failing). Actions stay in ``[-0.2, 0.2]²``. In model
predictive control the first action is executed and the rest warm-starts the next solve.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import torch

from pclast_lite.core.config.planning import PlannerConfig
from pclast_lite.envs.maze import MAX_ACTION
from pclast_lite.representation.networks import ForwardModel, PclastModel


def rollout(
    forward_model: ForwardModel, start: torch.Tensor, actions: torch.Tensor
) -> torch.Tensor:
    """Latents ŝ_1..ŝ_T ``(M, T, latent)`` predicted by δ's mean from ŝ_0 ``(latent,)``.

    ``actions`` is ``(M, T, 2)``: ``M`` candidate sequences of ``T`` actions.
    """
    state = start.expand(actions.shape[0], -1)
    states = []
    for t in range(actions.shape[1]):
        state, _ = forward_model(state, actions[:, t])
        states.append(state)
    return torch.stack(states, dim=1)


@dataclass
class PclastCost:
    """``Σ_t ‖ψ(ŝ_t) − s̄*‖²`` for a target ``s̄*`` in ψ-space (a waypoint or ψ(φ(x_goal)))."""

    model: PclastModel
    target: torch.Tensor

    def __call__(self, latents: torch.Tensor) -> torch.Tensor:
        """Cost ``(M,)`` of predicted latents ``(M, T, latent)``."""
        mapped = self.model.map(latents.flatten(0, 1)).view(*latents.shape[:2], -1)
        return (mapped - self.target).pow(2).sum(dim=(1, 2))


@dataclass
class AcroCost:
    """``Σ_t ‖ŝ_t − ŝ*‖²`` for a target latent ``ŝ*`` = φ(x_goal): no map, no neighbourhoods."""

    target: torch.Tensor

    def __call__(self, latents: torch.Tensor) -> torch.Tensor:
        """Cost ``(M,)`` of predicted latents ``(M, T, latent)``."""
        return (latents - self.target).pow(2).sum(dim=(1, 2))


Cost = PclastCost | AcroCost


Objective = Callable[[torch.Tensor], torch.Tensor]
"""Maps candidate action sequences ``(M, T, 2)`` to their costs ``(M,)``."""


def latent_objective(forward_model: ForwardModel, start: torch.Tensor, cost: Cost) -> Objective:
    """The objective of problem (app_traj_opt): ``cost`` of δ's rollout from ŝ_0 = ``start``."""
    return lambda actions: cost(rollout(forward_model, start, actions))


def _initial_mean(config: PlannerConfig, warm_start: torch.Tensor | None) -> torch.Tensor:
    if warm_start is None:
        return torch.zeros(config.horizon, 2)
    if warm_start.shape != (config.horizon, 2):
        raise ValueError(
            f"warm_start must have shape ({config.horizon}, 2); got {tuple(warm_start.shape)}"
        )
    return warm_start.detach().clone()


@dataclass
class CEMIteration:
    """One refit of CEM: the samples, their costs, the elites and the refitted Gaussian."""

    samples: torch.Tensor
    """Candidate action sequences ``(samples, horizon, 2)``, clipped to the action box."""

    costs: torch.Tensor
    """Their costs ``(samples,)``."""

    elites: torch.Tensor
    """The ``elites`` cheapest sequences ``(elites, horizon, 2)``."""

    mean: torch.Tensor
    """Mean of the elites ``(horizon, 2)``: the next iteration's mean."""

    std: torch.Tensor
    """Standard deviation of the elites ``(horizon, 2)``: the next iteration's."""


@torch.inference_mode()
def cem_iterations(
    objective: Objective,
    config: PlannerConfig,
    generator: torch.Generator,
    warm_start: torch.Tensor | None = None,
) -> Iterator[CEMIteration]:
    """The loop of paper Algorithm 3, one :class:`CEMIteration` per refit (``iterations`` in all).

    Starts from ``warm_start`` (or zeros) with standard deviation ``config.init_std``; samples
    are clipped to the action box.
    """
    mean = _initial_mean(config, warm_start)
    std = torch.full_like(mean, config.init_std)
    shape = (config.samples, config.horizon, 2)
    for _ in range(config.iterations):
        noise = torch.randn(shape, generator=generator)
        actions = (mean + std * noise).clamp(-MAX_ACTION, MAX_ACTION)
        costs = objective(actions)
        elites = actions[costs.topk(config.elites, largest=False).indices]
        mean, std = elites.mean(dim=0), elites.std(dim=0)
        yield CEMIteration(actions, costs, elites, mean, std)


@torch.inference_mode()
def cem(
    objective: Objective,
    config: PlannerConfig,
    generator: torch.Generator,
    warm_start: torch.Tensor | None = None,
) -> torch.Tensor:
    """Paper Algorithm 3: an action sequence ``(horizon, 2)`` after ``iterations`` refits.

    The output is drawn from the final Gaussian, as the paper does (``config.sample_output``),
    or is its mean.
    """
    *_, last = cem_iterations(objective, config, generator, warm_start)
    mean = last.mean
    if config.sample_output:
        mean = mean + last.std * torch.randn(mean.shape, generator=generator)
    return mean.clamp(-MAX_ACTION, MAX_ACTION)


def adam_plan(
    objective: Objective,
    config: PlannerConfig,
    generator: torch.Generator,
    warm_start: torch.Tensor | None = None,
) -> torch.Tensor:
    """Gradient descent with Adam on ``a = 0.2·tanh(u)``: the action sequence ``(horizon, 2)``.

    ``u`` starts at ``atanh`` of the warm start (or small Gaussian noise, since the zero
    sequence is a saddle of symmetric costs) and takes ``config.adam_steps`` steps. Gradients
    are taken with respect to ``u`` only, so a model inside ``objective`` is left untouched.
    """
    if warm_start is None:
        init = 0.1 * torch.randn((config.horizon, 2), generator=generator)
    else:
        init = torch.atanh((_initial_mean(config, warm_start) / MAX_ACTION).clamp(-0.99, 0.99))
    u = init.clone().requires_grad_(True)
    optimizer = torch.optim.Adam([u], lr=config.adam_lr)
    for _ in range(config.adam_steps):
        loss = objective((MAX_ACTION * torch.tanh(u))[None]).sum()
        (u.grad,) = torch.autograd.grad(loss, [u])
        optimizer.step()
    return (MAX_ACTION * torch.tanh(u)).detach()


SOLVERS = {"cem": cem, "adam": adam_plan}
"""The low-level solvers by the name :class:`~pclast_lite.core.config.planning.PlannerConfig`
uses."""
