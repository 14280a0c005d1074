"""What a baseline sees: the current and the goal observation, through one representation.

Observations are one-hot images, so every function of an observation is a function of the agent's
pixel. The baselines therefore pass **pixel indices** around (two numbers per observation pair
instead of 20,000) and turn them into features inside the network:

* ``image``: a linear layer on the raw current and goal images, learned end to end. On one-hot
  images ``W @ x`` is column ``W[:, pixel]``, so :class:`PixelLinear` looks the column up; it is the
  same function as ``nn.Linear(10000, n)`` at a fraction of the cost.
* ``acro`` / ``pclast`` / ``vae``: a frozen table of the pretrained representation for all 10,000
  pixels (φ for ACRO, ψ∘φ for PCLaSt, the VAE's mean code for RIG), computed once per model by
  :func:`representation_table` and looked up by :class:`PairFeatures`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from pclast_lite.envs.maze import Maze
from pclast_lite.envs.observation import GRID_SIZE, pixel_center, position_to_index
from pclast_lite.representation.networks import PclastModel

PIXELS = GRID_SIZE * GRID_SIZE
"""Number of observation pixels, hence of distinct one-hot observations."""

PRETRAINED = ("acro", "pclast")
"""Representations read from a trained :class:`PclastModel`."""


def pixel_positions() -> np.ndarray:
    """The centre of every pixel, in flat-index order, shape ``(10000, 2)``."""
    rows, cols = np.divmod(np.arange(PIXELS), GRID_SIZE)
    return pixel_center(rows, cols)


def image_index(images: np.ndarray) -> np.ndarray:
    """Flat pixel index of each one-hot image ``(n, 1, 100, 100)`` or ``(1, 100, 100)``."""
    images = np.asarray(images)
    flat = images.reshape(-1, PIXELS) if images.shape[-2:] == (GRID_SIZE, GRID_SIZE) else None
    if flat is None or images.ndim not in (3, 4) or images.shape[-3] != 1:
        raise ValueError(
            f"expected one-hot images (n, 1, 100, 100) or (1, 100, 100); got {images.shape}"
        )
    if not np.all(flat.sum(axis=1) == 1):
        raise ValueError("each image must be one-hot: exactly one pixel set to 1, all others 0")
    return flat.argmax(axis=1)


def check_table(table: np.ndarray) -> np.ndarray:
    """``table`` as a float array, after checking it has one row per pixel, ``(10000, d)``."""
    table = np.asarray(table)
    if table.ndim != 2 or table.shape[0] != PIXELS:
        raise ValueError(f"table must have shape ({PIXELS}, d); got {table.shape}")
    return table


def normalise_table(table: np.ndarray, maze: Maze) -> np.ndarray:
    """Centre ``table`` on the free pixels' mean and scale it to unit mean square per dimension.

    One scalar scale for all dimensions, so distances keep their geometry (RIG's reward is a
    distance in this space); only the units change, which the networks' initialisation expects.
    """
    table = check_table(table).astype(np.float64)
    free = table[maze.is_free(pixel_positions())]
    centred = table - free.mean(axis=0)
    scale = math.sqrt(
        float(np.mean(np.sum((free - free.mean(axis=0)) ** 2, axis=1))) / table.shape[1]
    )
    if not scale > 0:
        raise ValueError("the representation is constant over the maze; it cannot be normalised")
    return (centred / scale).astype(np.float32)


def representation_table(model: PclastModel, name: str, maze: Maze) -> np.ndarray:
    """The normalised table ``(10000, d)`` of ``acro`` (φ) or ``pclast`` (ψ∘φ) for every pixel."""
    if name not in PRETRAINED:
        raise ValueError(f"representation must be one of {PRETRAINED}; got {name!r}")
    latents = model.encode_positions(pixel_positions())
    if name == "pclast":
        latents = model.map_latents(latents)
    return normalise_table(latents, maze)


def position_index(position: np.ndarray) -> int:
    """Flat pixel index of one position ``(2,)``."""
    return int(position_to_index(np.asarray(position))[0])


_PIXEL_ROWS = "pixel_rows"
"""Attribute that marks a :class:`PixelLinear` weight for :class:`PixelAdam`'s row updates."""


class PixelLinear(nn.Module):
    """``nn.Linear(10000, out_features)`` applied to one-hot images given by their pixel index.

    Train it with :class:`PixelAdam`: its weight is tagged so that only the rows of the pixels in
    a minibatch are updated.
    """

    def __init__(self, out_features: int) -> None:
        super().__init__()
        # nn.Linear's default initialisation for fan-in 10000. (stable-baselines3's orthogonal
        # initialisation touches nn.Linear layers only, so in PPO this layer keeps this one.)
        bound = 1.0 / math.sqrt(PIXELS)
        self.weight = nn.Parameter(torch.empty(PIXELS, out_features).uniform_(-bound, bound))
        setattr(self.weight, _PIXEL_ROWS, True)
        self.bias = nn.Parameter(torch.empty(out_features).uniform_(-bound, bound))

    def forward(self, index: torch.Tensor) -> torch.Tensor:
        """Rows ``(B, out_features)`` for pixel indices ``(B,)``."""
        return nn.functional.embedding(index, self.weight) + self.bias


class PixelAdam(torch.optim.Adam):
    """Adam, with lazy row updates for :class:`PixelLinear` weights (torch's ``SparseAdam`` rule).

    A minibatch of 256 pairs touches at most 512 of a pixel layer's 10,000 rows, yet dense Adam
    rewrites all 2.56M weights and both moment buffers at every step, which came to dominate
    image PPO's update and slowed it as training went on. For a tagged weight it updates the
    moments and the weights of the rows with a non-zero gradient only, with Adam's formula and
    bias correction; a row no minibatch touches keeps its value instead of drifting on old
    momentum. Every other parameter gets ordinary fused Adam. The gradients stay dense, so
    gradient clipping works unchanged.
    """

    def __init__(
        self,
        params: Iterable[nn.Parameter],
        lr: float = 1e-3,
        betas: tuple[float, float] = (0.9, 0.999),
        eps: float = 1e-8,
    ) -> None:
        params = list(params)
        rows = [p for p in params if getattr(p, _PIXEL_ROWS, False)]
        dense = [p for p in params if not getattr(p, _PIXEL_ROWS, False)]
        groups = [{"params": dense, _PIXEL_ROWS: False}]
        if rows:
            groups.append({"params": rows, _PIXEL_ROWS: True})
        super().__init__(groups, lr=lr, betas=betas, eps=eps, fused=True)

    @torch.no_grad()
    def step(self, closure: Callable[[], float] | None = None) -> None:  # type: ignore[override]
        """One update: lazy rows for the tagged weights, fused Adam for the rest."""
        if closure is not None:
            # A closure would recompute the gradients after the rows have used them.
            raise ValueError("PixelAdam.step takes no closure; call backward() before step()")
        for group in self.param_groups:
            if not group[_PIXEL_ROWS]:
                continue
            for param in group["params"]:
                if param.grad is not None:
                    self._row_step(param, group)
                    # Consumed here; Adam.step below skips parameters without a gradient.
                    param.grad = None
        super().step()

    def _row_step(self, param: nn.Parameter, group: dict) -> None:
        state = self.state[param]
        if not state:
            state["rows_step"] = 0
            state["exp_avg"] = torch.zeros_like(param)
            state["exp_avg_sq"] = torch.zeros_like(param)
        state["rows_step"] += 1
        beta1, beta2 = group["betas"]
        rows = param.grad.any(dim=1).nonzero().squeeze(1)
        grad = param.grad[rows]
        exp_avg = state["exp_avg"][rows].mul_(beta1).add_(grad, alpha=1 - beta1)
        exp_avg_sq = state["exp_avg_sq"][rows].mul_(beta2).addcmul_(grad, grad, value=1 - beta2)
        state["exp_avg"][rows] = exp_avg
        state["exp_avg_sq"][rows] = exp_avg_sq
        step = state["rows_step"]
        denominator = (exp_avg_sq / (1 - beta2**step)).sqrt_().add_(group["eps"])
        param.index_add_(0, rows, exp_avg / denominator, alpha=-group["lr"] / (1 - beta1**step))


class PairFeatures(nn.Module):
    """Features of a (current, goal) pair of table rows: a frozen lookup, or a learned layer.

    ``table`` ``(rows, d)`` holds one row per pixel, or one per observation of a walk whose
    images are not one-hot (the exogenous-noise maze, the arm); ``table=None`` stands for a
    maze's one-hot images. Three modes:

    * frozen (``table`` given, ``learned=False``): ``[table[current], table[goal]]`` (``2d``);
    * learned on images (``table=None``): ``ReLU(W_c x_current + W_g x_goal + b)`` (``hidden``
      units), the first layer of an MLP on the two raw one-hot images, by lookup;
    * learned on rows (``table`` given, ``learned=True``): the same layer on the rows, for inputs
      that are vectors computed from an image (the arm's pooled pixels).
    """

    def __init__(
        self, table: np.ndarray | None, hidden: int | None = None, learned: bool = False
    ) -> None:
        super().__init__()
        self.current: PixelLinear | None = None
        self.goal: PixelLinear | None = None
        self.layer: nn.Linear | None = None
        if table is None or learned:
            if not isinstance(hidden, int) or hidden < 1:
                raise ValueError(
                    f"learned image features need a positive int hidden; got {hidden!r}"
                )
            self.out_dim = hidden
        if table is None:
            self.current = PixelLinear(hidden)
            self.goal = PixelLinear(hidden)
            self.register_buffer("table", None)
            return
        table = np.asarray(table, dtype=np.float32)
        if table.ndim != 2:
            raise ValueError(f"table must be 2-d (rows, d); got shape {table.shape}")
        self.register_buffer("table", torch.as_tensor(table))
        if learned:
            # One linear layer on [current, goal]: W_c x_current + W_g x_goal + b.
            self.layer = nn.Linear(2 * table.shape[1], hidden)
        else:
            self.out_dim = 2 * table.shape[1]

    def forward(self, current: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """Features ``(B, out_dim)`` of row (pixel) indices ``current`` and ``goal``."""
        current = current.reshape(-1).round().long()
        goal = goal.reshape(-1).round().long()
        if self.current is None or self.goal is None:
            return self.rows(self.table[current], self.table[goal])
        # The sum of two linear layers is one linear layer on the stacked [current, goal] image.
        return torch.relu(self.current(current) + self.goal(goal))

    def rows(self, current: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """Features ``(B, out_dim)`` of table-like rows ``(B, d)`` given directly (an
        observation that is not in the table); not for the one-hot image mode."""
        if self.table is None:
            raise ValueError("one-hot image features take pixel indices; call the module")
        pair = torch.cat([current, goal], dim=1)
        return pair if self.layer is None else torch.relu(self.layer(pair))


class Standardiser:
    """Centres features on a walk's mean and scales them to unit mean square per dimension.

    One scalar scale for all dimensions, so distances keep their geometry, as in
    :func:`normalise_table`.
    """

    def __init__(self, features: np.ndarray) -> None:
        self.mean = features.mean(axis=0)
        centred = features - self.mean
        self.scale = math.sqrt(float(np.mean(np.sum(centred**2, axis=1))) / features.shape[1])
        if not self.scale > 0:
            raise ValueError("the representation is constant over the walk; it cannot be scaled")

    def __call__(self, features: np.ndarray) -> np.ndarray:
        """``features`` ``(n, d)`` in the walk's units, float32."""
        return ((features - self.mean) / self.scale).astype(np.float32)


class PairIndexExtractor(BaseFeaturesExtractor):
    """stable-baselines3 features extractor for observations ``[current pixel, goal pixel]``."""

    def __init__(
        self, observation_space: gym.spaces.Box, table: np.ndarray | None, hidden: int
    ) -> None:
        features = PairFeatures(table, hidden)
        super().__init__(observation_space, features.out_dim)
        self.features = features

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        """Features of a batch of index pairs ``(B, 2)``."""
        return self.features(observations[:, 0], observations[:, 1])


class GoalDictExtractor(BaseFeaturesExtractor):
    """stable-baselines3 features extractor for the goal dictionaries of :class:`LatentGoalEnv`.

    It reads ``observation`` and ``desired_goal`` (pixel indices); ``achieved_goal`` is the
    current pixel again and is left out.
    """

    def __init__(self, observation_space: gym.spaces.Dict, table: np.ndarray) -> None:
        features = PairFeatures(table)
        super().__init__(observation_space, features.out_dim)
        self.features = features

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        """Features of a batch of goal dictionaries."""
        return self.features(observations["observation"], observations["desired_goal"])
