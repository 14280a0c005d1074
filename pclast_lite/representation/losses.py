"""The paper's losses, one function per equation: :func:`inverse_loss` (eq. 1),
:func:`inverse_objective` (eq. 2), :func:`positive_loss` (eq. 3), :func:`negative_loss` (eq. 4),
:func:`contrastive_loss` (eq. 5), :func:`map_objective` (eq. 6) and :func:`forward_loss` (§3.4),
with :func:`gaussian_nll` and :func:`action_bins` that they use; beyond the paper,
:func:`group_lasso_step`, the proximal step of a group-lasso penalty on φ's first layer.

:func:`pclast_lite.representation.training.training_step` adds them up for one batch.
"""

from __future__ import annotations

import numpy as np
import torch
from torch.nn import functional as F

from pclast_lite.core.config.representation import ModelConfig
from pclast_lite.core.device import DEVICE
from pclast_lite.data.maze import TransitionDataset
from pclast_lite.envs.maze import MAX_ACTION
from pclast_lite.representation.encoders import CompactEncoder
from pclast_lite.representation.networks import ForwardModel, InverseModel, PclastMap, PclastModel

# ---------------------------------------------------------------------------------------------
# Paper eq. (1)-(2): the multi-step inverse model f_AC (ACRO), the only loss that reaches φ
# ---------------------------------------------------------------------------------------------


def action_bins(actions: torch.Tensor, bins: int) -> torch.Tensor:
    """Index of each action coordinate's bin among ``bins`` equal bins of [-0.2, 0.2]."""
    scaled = (actions + MAX_ACTION) / (2 * MAX_ACTION) * bins
    return scaled.long().clamp(0, bins - 1)


def inverse_loss(
    inverse: InverseModel,
    config: ModelConfig,
    s_t: torch.Tensor,
    s_tk: torch.Tensor,
    k: torch.Tensor,
    a_t: torch.Tensor,
) -> tuple[torch.Tensor, dict[str, float]]:
    """Paper eq. (1), L_s = ‖a_t − f_AC(ŝ_t, ŝ_{t+k}; k)‖², weighted 10, plus the Appendix's
    binned head (cross-entropy over 20 bins per coordinate, weighted 0.01); batch means.

    ``config`` gives the two weights and the number of bins.
    """
    cfg = config
    predicted, logits = inverse(s_t, s_tk, k)
    mse = (predicted - a_t).pow(2).sum(dim=1).mean()
    ce = F.cross_entropy(
        logits.reshape(-1, cfg.action_bins), action_bins(a_t, cfg.action_bins).reshape(-1)
    )
    return cfg.mse_weight * mse + cfg.ce_weight * ce, {
        "inverse_mse": mse.item(),
        "inverse_ce": ce.item(),
    }


def inverse_objective(
    model: PclastModel, dataset: TransitionDataset, t: np.ndarray, k: np.ndarray
) -> tuple[torch.Tensor, torch.Tensor, dict[str, float]]:
    """Paper eq. (2): the mean of eq. (1) over pairs ``(x_t, x_{t+k})`` of the walk.

    ``t`` and ``k ~ U(1, K_max)`` come from :func:`sample_batch`. Returns the loss, ŝ_t = φ(x_t)
    (with its gradient, so the caller can detach it for the other losses) and the log.
    """
    s_t = model.encode_at(dataset, t)
    s_tk = model.encode_at(dataset, t + k)
    a_t = torch.as_tensor(dataset.actions[t], dtype=torch.float32, device=DEVICE)
    k_t = torch.as_tensor(k, device=DEVICE)
    loss, log = inverse_loss(model.inverse, model.config, s_t, s_tk, k_t, a_t)
    return loss, s_t, log


# ---------------------------------------------------------------------------------------------
# Paper eq. (3)-(6): the PCLaSt map ψ, a contrastive fit of the random-walk likelihood
# ---------------------------------------------------------------------------------------------


def positive_loss(psi: PclastMap, m_a: torch.Tensor, m_b: torch.Tensor) -> torch.Tensor:
    """Paper eq. (3), L_{m+} = −log σ(e^α − e^β ‖s̄_A − s̄_B‖²) for mapped s̄ = ψ(ŝ); batch mean.

    Written as ``softplus(−z)`` (the same value) so that it never takes the log of 0.
    """
    return F.softplus(-psi.logit(m_a, m_b)).mean()


def negative_loss(psi: PclastMap, m_a: torch.Tensor, m_b: torch.Tensor) -> torch.Tensor:
    """Paper eq. (4), L_{m−} = −log(1 − σ(e^α − e^β ‖s̄_A − s̄_B‖²)), as ``softplus(z)``."""
    return F.softplus(psi.logit(m_a, m_b)).mean()


def contrastive_loss(
    psi: PclastMap, s_t: torch.Tensor, s_pos: torch.Tensor, s_neg: torch.Tensor
) -> tuple[torch.Tensor, dict[str, float]]:
    """Paper eq. (5), L_ψ = L_{m+}(ψ(ŝ_t), ψ(ŝ_{t+d})) + L_{m−}(ψ(ŝ_t), ψ(ŝ_r)), batch means.

    The log has the loss and the accuracy of the classifier ``z > 0`` ("reachable").
    """
    m_t, m_pos, m_neg = psi(s_t), psi(s_pos), psi(s_neg)
    loss = positive_loss(psi, m_t, m_pos) + negative_loss(psi, m_t, m_neg)
    with torch.no_grad():
        reached = (psi.logit(m_t, m_pos) > 0).float().mean()
        apart = (psi.logit(m_t, m_neg) < 0).float().mean()
        accuracy = 0.5 * (reached + apart)
    return loss, {"map_loss": loss.item(), "map_accuracy": accuracy.item()}


def map_objective(
    model: PclastModel,
    dataset: TransitionDataset,
    anchor: torch.Tensor,
    t: np.ndarray,
    d: np.ndarray,
    r: np.ndarray,
) -> tuple[torch.Tensor, dict[str, float]]:
    """Paper eq. (6): the mean of eq. (5) over positives ``x_{t+d}`` and negatives ``x_r``.

    ``d ~ U(1, d_m)`` and ``r`` uniform over the walk come from :func:`sample_batch`;
    ``anchor`` is ψ's input φ(x_t). For PCLaSt (``contrastive_on = "psi"``) it is detached and
    the partners are encoded without gradient, so L_ψ never reaches φ (paper §3.3: a
    contrastive φ could pick up exogenous noise). For Table 2's ``"phi"`` the anchor keeps its
    gradient and the partners are encoded with theirs: the loss trains φ.
    """
    if model.config.contrastive_on == "phi":
        s_pos, s_neg = model.encode_at(dataset, t + d), model.encode_at(dataset, r)
    else:
        with torch.no_grad():
            s_pos = model.encode_at(dataset, t + d)
            s_neg = model.encode_at(dataset, r)
    return contrastive_loss(model.map, anchor, s_pos, s_neg)


# ---------------------------------------------------------------------------------------------
# Paper §3.4: the latent forward model δ, and the probe
# ---------------------------------------------------------------------------------------------


def gaussian_nll(target: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """Per-coordinate negative log-likelihood of ``target`` under N(mean, exp(log_std)²).

    The constant ½ log 2π is dropped.
    """
    return 0.5 * ((target - mean) / log_std.exp()).pow(2) + log_std


def forward_loss(
    delta: ForwardModel, s_t: torch.Tensor, a_t: torch.Tensor, s_next: torch.Tensor
) -> tuple[torch.Tensor, dict[str, float]]:
    """Paper §3.4, L_δ: the Gaussian negative log-likelihood of ŝ_{t+1} under δ(ŝ_t, a_t).

    §3.4 writes the squared error; the Appendix says δ "outputs a Gaussian distribution", whose
    likelihood is this (with unit variance it reduces to §3.4's loss). Constants are dropped.
    """
    mean, log_std = delta(s_t, a_t)
    nll = gaussian_nll(s_next, mean, log_std).sum(dim=1).mean()
    return nll, {
        "forward_nll": nll.item(),
        "forward_mse": (s_next - mean).pow(2).sum(dim=1).mean().item(),
    }


# ---------------------------------------------------------------------------------------------
# Beyond the paper: a group-lasso penalty on φ's first layer (TrainConfig.first_layer_group_lasso)
# ---------------------------------------------------------------------------------------------


@torch.no_grad()
def group_lasso_step(encoder: CompactEncoder, amount: float) -> None:
    """The proximal step of ``amount · Σ ‖row‖₂`` over the rows of the compact encoder's
    first-layer tables (one row per pixel or pooled cell): each row is scaled by
    ``max(0, 1 − amount / ‖row‖)``, so its norm drops by ``amount`` or to exactly zero.

    A proximal step rather than the penalty's gradient because Adam rescales every gradient: a
    row with no other gradient would move by about ``lr`` per entry and step whatever the
    strength, and never reach zero.
    """
    if not isinstance(encoder, CompactEncoder):
        raise TypeError(
            "the group lasso acts on the compact encoder's first-layer tables; got "
            f"{type(encoder).__name__}"
        )
    if not isinstance(amount, float) or not 0.0 <= amount < float("inf"):
        raise ValueError(f"amount must be a non-negative, finite float; got {amount!r}")
    for table in encoder.tables:
        norms = table.norm(dim=1, keepdim=True)
        table.mul_((1.0 - amount / norms.clamp_min(1e-12)).clamp_min(0.0))
