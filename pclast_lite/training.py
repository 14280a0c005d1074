"""Joint training of φ, f_AC, ψ, δ and the probe, with cached, validated checkpoints.

Every step draws one batch of time indices t from the walk and uses it for all four losses
(paper §3.2-3.4: "we jointly optimize all of our architecture components"):

* inverse (paper eq. 1-2): ``k ~ U(1, K_max)``; ``10 · ‖a_t − f_AC(φ(x_t), φ(x_{t+k}); k)‖²``
  plus ``0.01 ·`` cross-entropy of the binned action. The only loss whose gradient reaches φ.
* contrastive map (paper eq. 3-6): positive ``x_{t+d}``, ``d ~ U(1, d_m)``, negative ``x_r``
  with ``r`` uniform over the walk; ψ sees ``φ(·).detach()``.
* forward model (§3.4 and Appendix): Gaussian negative log-likelihood of
  ``φ(x_{t+1}).detach()`` under ``δ(φ(x_t).detach(), a_t)``.
* probe: squared error of the true position from ``φ(x_t).detach()``.

Checkpoints are one ``.pt`` file holding only tensors and a JSON string (loaded with
``weights_only=True``, so no pickled code), with a schema version and a SHA-256 of the weights.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from pclast_lite.config import DataConfig, ModelConfig, TrainConfig
from pclast_lite.data import TransitionDataset, cache_dir, get_dataset
from pclast_lite.device import DEVICE
from pclast_lite.envs.maze import MAX_ACTION, Maze, get_maze
from pclast_lite.envs.observation import position_to_index, render_observations
from pclast_lite.io import atomic_write
from pclast_lite.models import (
    CompactEncoder,
    ForwardModel,
    InverseModel,
    MixerEncoder,
    PclastMap,
    Probe,
)
from pclast_lite.progress import progress
from pclast_lite.seeding import seed_everything

SCHEMA_VERSION = 1
"""Version of the checkpoint layout; :func:`load_model` refuses any other."""


def _float32(array: np.ndarray) -> torch.Tensor:
    # Latents from NumPy or scikit-learn (k-means centres) are often float64; the nets are not.
    return torch.as_tensor(np.asarray(array, dtype=np.float32), device=DEVICE)


class PclastModel(nn.Module):
    """φ, f_AC, ψ, δ and the probe for one maze, with NumPy conveniences for analysis.

    The torch modules are the attributes ``encoder``, ``inverse``, ``map``, ``forward_model``
    and ``probe``; the methods below run them in evaluation mode without gradients.
    """

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        if config.encoder == "compact":
            self.encoder: nn.Module = CompactEncoder(config.latent_dim)
        else:
            self.encoder = MixerEncoder(config.latent_dim)
        self.inverse = InverseModel(
            config.latent_dim,
            config.k_max,
            config.k_embedding,
            config.inverse_hidden,
            config.action_bins,
        )
        self.map = PclastMap(config.latent_dim, config.map_hidden, config.map_dim)
        self.forward_model = ForwardModel(config.latent_dim, config.forward_hidden)
        self.probe = Probe(config.latent_dim)

    def encode_batch(self, states: np.ndarray) -> torch.Tensor:
        """φ of the one-hot observations of positions ``(B, 2)``, as a tensor (with gradients)."""
        if isinstance(self.encoder, CompactEncoder):
            index = torch.as_tensor(position_to_index(states), device=DEVICE)
            return self.encoder.forward_indices(index)
        return self.encoder(torch.as_tensor(render_observations(states), device=DEVICE))

    @torch.no_grad()
    def _batched(self, fn: Any, *arrays: np.ndarray, batch: int = 4096) -> np.ndarray:
        was_training = self.training
        self.eval()
        try:
            parts = [
                fn(*(a[i : i + batch] for a in arrays)) for i in range(0, len(arrays[0]), batch)
            ]
        finally:
            self.train(was_training)
        return torch.cat(parts).cpu().numpy()

    def encode_positions(self, positions: np.ndarray) -> np.ndarray:
        """φ of the observations of positions ``(n, 2)``: latents ``(n, latent_dim)``."""
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        return self._batched(self.encode_batch, positions)

    def encode_images(self, images: np.ndarray) -> np.ndarray:
        """φ of observation images ``(n, 1, 100, 100)`` of any content."""
        return self._batched(lambda x: self.encoder(torch.as_tensor(x, device=DEVICE)), images)

    def map_latents(self, latents: np.ndarray) -> np.ndarray:
        """ψ of latents ``(n, latent_dim)``: PcLast states ``(n, map_dim)``."""
        return self._batched(lambda s: self.map(_float32(s)), latents)

    def predict(self, latents: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Mean of δ's prediction of the next latent, ``(n, latent_dim)``."""
        return self._batched(
            lambda s, a: self.forward_model(_float32(s), _float32(a))[0], latents, actions
        )

    def probe_positions(self, latents: np.ndarray) -> np.ndarray:
        """The probe's estimate of the true position from latents, ``(n, 2)``."""
        return self._batched(lambda s: self.probe(_float32(s)), latents)


# ---------------------------------------------------------------------------------------------
# The losses
# ---------------------------------------------------------------------------------------------


def action_bins(actions: torch.Tensor, bins: int) -> torch.Tensor:
    """Index of each action coordinate's bin among ``bins`` equal bins of [-0.2, 0.2]."""
    scaled = (actions + MAX_ACTION) / (2 * MAX_ACTION) * bins
    return scaled.long().clamp(0, bins - 1)


def inverse_loss(
    model: PclastModel, s_t: torch.Tensor, s_tk: torch.Tensor, k: torch.Tensor, a_t: torch.Tensor
) -> tuple[torch.Tensor, dict[str, float]]:
    """Paper eq. (1): ``10·‖a_t − f_AC(ŝ_t, ŝ_{t+k}; k)‖² + 0.01·CE(bins)``, batch mean."""
    cfg = model.config
    predicted, logits = model.inverse(s_t, s_tk, k)
    mse = (predicted - a_t).pow(2).sum(dim=1).mean()
    ce = F.cross_entropy(
        logits.reshape(-1, cfg.action_bins), action_bins(a_t, cfg.action_bins).reshape(-1)
    )
    return cfg.mse_weight * mse + cfg.ce_weight * ce, {
        "inverse_mse": mse.item(),
        "inverse_ce": ce.item(),
    }


def contrastive_loss(
    psi: PclastMap, s_t: torch.Tensor, s_pos: torch.Tensor, s_neg: torch.Tensor
) -> tuple[torch.Tensor, dict[str, float]]:
    """Paper eq. (3)-(6): ``−log σ(z⁺) − log(1 − σ(z⁻))`` with ``z = e^α − e^β‖ψ(ŝ_A) − ψ(ŝ_B)‖²``.

    Written with softplus (``−log σ(z) = softplus(−z)``, ``−log(1 − σ(z)) = softplus(z)``) for
    numerical stability.
    """
    m_t = psi(s_t)
    z_pos = psi.logit(m_t, psi(s_pos))
    z_neg = psi.logit(m_t, psi(s_neg))
    loss = F.softplus(-z_pos).mean() + F.softplus(z_neg).mean()
    accuracy = 0.5 * ((z_pos > 0).float().mean() + (z_neg < 0).float().mean())
    return loss, {"map_loss": loss.item(), "map_accuracy": accuracy.item()}


def forward_loss(
    delta: ForwardModel, s_t: torch.Tensor, a_t: torch.Tensor, s_next: torch.Tensor
) -> tuple[torch.Tensor, dict[str, float]]:
    """Gaussian negative log-likelihood of ŝ_{t+1} under δ(ŝ_t, a_t), constant dropped.

    §3.4 writes the squared error; the Appendix says δ "outputs a Gaussian distribution", whose
    likelihood is this (with unit variance it reduces to §3.4's loss).
    """
    mean, log_std = delta(s_t, a_t)
    nll = (0.5 * ((s_next - mean) / log_std.exp()).pow(2) + log_std).sum(dim=1).mean()
    return nll, {
        "forward_nll": nll.item(),
        "forward_mse": (s_next - mean).pow(2).sum(dim=1).mean().item(),
    }


# ---------------------------------------------------------------------------------------------
# Batches and the training loop
# ---------------------------------------------------------------------------------------------


@dataclass
class Batch:
    """Indices into the walk's states for one step of the joint objective."""

    t: np.ndarray
    k: np.ndarray
    d: np.ndarray
    r: np.ndarray


def sample_batch(
    n_transitions: int, config: ModelConfig, batch_size: int, rng: np.random.Generator
) -> Batch:
    """Draw t ~ U(0, n − H), k ~ U(1, K_max), d ~ U(1, d_m), r ~ U(0, n) (paper eq. 2, 6).

    ``H = max(K_max, d_m)`` keeps both x_{t+k} and x_{t+d} inside the walk.
    """
    horizon = max(config.k_max, config.d_m)
    if n_transitions <= horizon:
        raise ValueError(
            f"the walk ({n_transitions} steps) must be longer than max(k_max, d_m)={horizon}"
        )
    return Batch(
        t=rng.integers(0, n_transitions - horizon + 1, size=batch_size),
        k=rng.integers(1, config.k_max + 1, size=batch_size),
        d=rng.integers(1, config.d_m + 1, size=batch_size),
        r=rng.integers(0, n_transitions + 1, size=batch_size),
    )


def training_step(
    model: PclastModel, dataset: TransitionDataset, batch: Batch
) -> tuple[torch.Tensor, dict[str, float]]:
    """The joint loss of one batch and its parts; only the inverse loss reaches φ."""
    states, actions = dataset.states, dataset.actions
    s_t, s_tk = model.encode_batch(states[batch.t]), model.encode_batch(states[batch.t + batch.k])
    with torch.no_grad():
        s_pos = model.encode_batch(states[batch.t + batch.d])
        s_neg = model.encode_batch(states[batch.r])
        s_next = model.encode_batch(states[batch.t + 1])
    a_t = torch.as_tensor(actions[batch.t], dtype=torch.float32, device=DEVICE)
    k = torch.as_tensor(batch.k, device=DEVICE)
    inv, log = inverse_loss(model, s_t, s_tk, k, a_t)
    anchor = s_t.detach()
    ctr, log_map = contrastive_loss(model.map, anchor, s_pos, s_neg)
    fwd, log_fwd = forward_loss(model.forward_model, anchor, a_t, s_next)
    true = torch.as_tensor(states[batch.t], dtype=torch.float32, device=DEVICE)
    probe = (model.probe(anchor) - true).pow(2).sum(dim=1).mean()
    log.update(log_map, **log_fwd, probe_mse=probe.item())
    return inv + ctr + fwd + probe, log


@dataclass
class TrainResult:
    """A trained model with its loss log and the seconds training took."""

    model: PclastModel
    log: list[dict[str, float]] = field(default_factory=list)
    seconds: float = 0.0


def train(
    dataset: TransitionDataset, model_config: ModelConfig, train_config: TrainConfig
) -> TrainResult:
    """Train all networks jointly on ``dataset`` with Adam (paper Appendix)."""
    rng = seed_everything(train_config.seed)
    model = PclastModel(model_config).to(DEVICE)
    model.train()
    optimizer = torch.optim.Adam(model.parameters(), lr=train_config.lr, fused=True)
    log: list[dict[str, float]] = []
    start = time.perf_counter()
    window: list[dict[str, float]] = []
    for step in progress(range(1, train_config.steps + 1), total=train_config.steps, desc="train"):
        batch = sample_batch(len(dataset), model_config, train_config.batch_size, rng)
        loss, parts = training_step(model, dataset, batch)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        window.append(parts)
        if step % train_config.log_every == 0 or step == train_config.steps:
            entry = {key: float(np.mean([w[key] for w in window])) for key in window[0]}
            entry.update(
                step=step,
                alpha=model.map.alpha.item(),
                beta=model.map.beta.item(),
                seconds=time.perf_counter() - start,
            )
            log.append(entry)
            window = []
    model.eval()
    return TrainResult(model=model, log=log, seconds=time.perf_counter() - start)


# ---------------------------------------------------------------------------------------------
# Checkpoints and the cache
# ---------------------------------------------------------------------------------------------


def _weights_sha256(state: dict[str, torch.Tensor]) -> str:
    digest = hashlib.sha256()
    for name in sorted(state):
        tensor = state[name].detach().cpu().contiguous()
        digest.update(f"{name}{tensor.dtype}{tuple(tensor.shape)}".encode())
        digest.update(tensor.numpy().tobytes())
    return digest.hexdigest()


def save_model(result: TrainResult, path: str | Path, meta: dict[str, Any]) -> Path:
    """Write the model's state dict, configs and loss log to ``path`` atomically."""
    state = {k: v.detach().cpu() for k, v in result.model.state_dict().items()}
    record = {
        "schema_version": SCHEMA_VERSION,
        "model_config": result.model.config.to_dict(),
        "log": result.log,
        "seconds": result.seconds,
        "sha256": _weights_sha256(state),
        **meta,
    }
    payload = {"meta": json.dumps(record), "state_dict": state}
    return atomic_write(path, lambda handle: torch.save(payload, handle))


def load_model(path: str | Path, expect: dict[str, Any] | None = None) -> TrainResult:
    """Read and validate a checkpoint; ``expect`` lists meta entries that must match exactly."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {path}")
    try:
        payload = torch.load(path, map_location=DEVICE, weights_only=True)
        record = json.loads(payload["meta"])
        state = payload["state_dict"]
    except Exception as error:  # torch raises many kinds for a damaged file
        raise ValueError(f"{path} is not a readable pclast_lite checkpoint: {error}") from error
    if record.get("schema_version") != SCHEMA_VERSION:
        raise ValueError(
            f"{path} has schema version {record.get('schema_version')!r}; this pclast_lite "
            f"reads {SCHEMA_VERSION}"
        )
    if _weights_sha256(state) != record.get("sha256"):
        raise ValueError(f"{path}: checksum mismatch; the weights are corrupt or were edited")
    for key, value in (expect or {}).items():
        if record.get(key) != value:
            raise ValueError(
                f"{path} was trained with {key}={record.get(key)!r}, not the requested {value!r}; "
                "move or delete the file to train again"
            )
    model = PclastModel(ModelConfig(**record["model_config"])).to(DEVICE)
    try:
        model.load_state_dict(state)
    except RuntimeError as error:
        raise ValueError(
            f"{path}: weights do not fit the recorded architecture: {error}"
        ) from error
    model.eval()
    return TrainResult(model=model, log=record["log"], seconds=float(record["seconds"]))


def get_model(
    maze: Maze | str,
    model_config: ModelConfig | None = None,
    train_config: TrainConfig | None = None,
    data_config: DataConfig | None = None,
    root: Path | None = None,
) -> TrainResult:
    """Load the cached model for these settings, or train and cache it.

    Defaults come from the current profile. The cache key covers the maze, the dataset's
    checksum, both configs and the seed, so a changed setting trains a new model instead of
    reusing (or overwriting) another one.
    """
    maze = get_maze(maze)
    model_config = model_config or ModelConfig()
    train_config = train_config or TrainConfig.for_profile()
    dataset = get_dataset(maze, data_config, root)
    expect = {
        "maze": maze.to_dict(),
        "dataset_sha256": dataset.sha256,
        "model_config": model_config.to_dict(),
        "train_config": train_config.to_dict(),
    }
    key = hashlib.sha256(json.dumps(expect, sort_keys=True).encode()).hexdigest()[:16]
    path = (root or cache_dir()) / "models" / f"{maze.name}-{key}.pt"
    if path.exists():
        return load_model(path, expect)
    result = train(dataset, model_config, train_config)
    save_model(result, path, {k: v for k, v in expect.items() if k != "model_config"})
    return result
