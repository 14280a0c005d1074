"""φ's first layer by pixel group: how much weight the compact encoder gives to the pixels of the
agent's tile, of each distractor's tile and of the empty tiles (issue 34, "why the distractors
stay").

:class:`~pclast_lite.representation.encoders.CompactEncoder`'s first layer is one linear map of
the image, stored as one table per pooling factor (a row per cell of the 100², 50², 25², 10² and
5² grids). A pixel's own row of that map (its *effective* weight) is the sum of the rows of the
cells it falls in (:func:`pixel_weights`). A probe can read a distractor from φ only through the
rows of the pixels that distractor lights, so their norms say what φ keeps of it:

* :func:`pixel_groups`: the flat pixel indices of each group, from the tile layout (``agent``,
  ``distractor_<i>``, ``empty``), optionally only the pixels a walk lights (:func:`walk_groups`);
* :func:`group_pixel_norms`: the mean norm of the effective rows of each group's pixels;
* :func:`first_layer_norms`: that, and per table the mean row norm of the cells that lie in one
  group only (``shared``: the cells that straddle two groups);
* :func:`norm_ratios`: trained over initial norms, entry by entry;
* :func:`gradient_rms`: how hard one batch of the training loss pushes each group's pixel rows;
* :func:`adam_noise_drift`: how far Adam carries a row whose gradient is pure noise.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from pclast_lite.data.exo import ExoDataset
from pclast_lite.envs.exo_maze import AGENT_TILE, check_layout
from pclast_lite.envs.observation import GRID_SIZE
from pclast_lite.representation.encoders import IMAGE_PIXELS, POOL_FACTORS, CompactEncoder
from pclast_lite.representation.networks import PclastModel
from pclast_lite.representation.training import sample_batch, training_step

AGENT = "agent"
"""The group of the agent's tile."""

EMPTY = "empty"
"""The group of the tiles that neither the agent nor a distractor occupies."""

SHARED = "shared"
"""In a table's entry of :func:`first_layer_norms`: the cells whose pixels lie in two groups."""


def distractor_group(i: int) -> str:
    """The name of distractor ``i``'s group (``distractor_<i>``)."""
    return f"distractor_{i}"


def tile_pixels(grid: int, tile: int) -> np.ndarray:
    """Flat pixel indices of ``tile`` in a ``grid × grid`` tiling (tiles numbered row by row, as
    :func:`~pclast_lite.envs.exo_maze.tile_pixel` draws them)."""
    check_layout(grid, 0)
    if isinstance(tile, bool) or not isinstance(tile, int | np.integer) or not 0 <= tile < grid**2:
        raise ValueError(f"tile must be an int in [0, {grid * grid}); got {tile!r}")
    side = GRID_SIZE // grid
    row, col = divmod(int(tile), grid)
    rows = np.arange(row * side, (row + 1) * side)
    cols = np.arange(col * side, (col + 1) * side)
    return (rows[:, None] * GRID_SIZE + cols[None, :]).reshape(-1)


def lit_pixels(index: np.ndarray) -> np.ndarray:
    """Boolean mask ``(10000,)`` of the pixels lit in any of the observations ``index``
    ``(n, m)`` (lit pixels, as ``ExoDataset.observation_index`` gives them)."""
    index = np.asarray(index)
    if not np.issubdtype(index.dtype, np.integer) or index.ndim != 2:
        raise ValueError(f"index must be an int array (n, m); got {index.dtype} {index.shape}")
    if index.size and (index.min() < 0 or index.max() >= IMAGE_PIXELS):
        raise ValueError(f"pixel indices must lie in [0, {IMAGE_PIXELS})")
    mask = np.zeros(IMAGE_PIXELS, dtype=bool)
    mask[index.reshape(-1)] = True
    return mask


def pixel_groups(
    grid: int, tiles: np.ndarray, lit: np.ndarray | None = None
) -> dict[str, np.ndarray]:
    """Flat pixel indices per group: ``agent`` (the agent's tile), ``distractor_<i>`` (the tile
    ``tiles[i]``) and ``empty`` (every other tile).

    With ``lit`` (a boolean mask ``(10000,)``), the agent's and the distractors' groups keep only
    their lit pixels (those of walls are never lit, so their rows say nothing); ``empty`` keeps
    all of its tiles.
    """
    tiles = np.asarray(tiles)
    if tiles.ndim != 1 or not np.issubdtype(tiles.dtype, np.integer):
        raise ValueError(f"tiles must be a 1-d int array; got {tiles.dtype} {tiles.shape}")
    check_layout(grid, len(tiles))
    if len(set(tiles.tolist())) != len(tiles) or AGENT_TILE in tiles.tolist():
        raise ValueError(f"tiles must be distinct and never the agent's ({AGENT_TILE}): {tiles}")
    if lit is not None:
        lit = np.asarray(lit)
        if lit.dtype != bool or lit.shape != (IMAGE_PIXELS,):
            raise ValueError(f"lit must be a boolean mask ({IMAGE_PIXELS},); got {lit.shape}")
    occupied = [AGENT_TILE, *tiles.tolist()]
    groups: dict[str, np.ndarray] = {}
    for name, tile in zip(
        [AGENT, *map(distractor_group, range(len(tiles)))], occupied, strict=True
    ):
        pixels = tile_pixels(grid, tile)
        groups[name] = pixels if lit is None else pixels[lit[pixels]]
    others = [tile_pixels(grid, t) for t in range(grid * grid) if t not in occupied]
    if others:
        groups[EMPTY] = np.concatenate(others)
    return groups


def walk_groups(dataset: ExoDataset) -> dict[str, np.ndarray]:
    """:func:`pixel_groups` of the dataset's layout, the occupied tiles cut to the pixels its
    walk lights."""
    if not isinstance(dataset, ExoDataset):
        raise TypeError(f"dataset must be an ExoDataset; got {type(dataset).__name__}")
    lit = lit_pixels(dataset.observation_index(np.arange(len(dataset.states))))
    return pixel_groups(dataset.grid, dataset.tiles, lit)


def _check_encoder(encoder: object) -> CompactEncoder:
    if not isinstance(encoder, CompactEncoder):
        raise TypeError(
            "the per-pixel weights are defined for the compact encoder (a row per pixel and "
            f"pooled cell); got {type(encoder).__name__}"
        )
    return encoder


def _check_groups(groups: object) -> dict[str, np.ndarray]:
    if not isinstance(groups, dict) or not groups:
        raise TypeError(f"groups must be a non-empty dict of pixel index arrays; got {groups!r}")
    seen = np.zeros(IMAGE_PIXELS, dtype=bool)
    checked = {}
    for name, pixels in groups.items():
        pixels = np.asarray(pixels)
        if not isinstance(name, str) or name == SHARED:
            raise ValueError(f"group names must be strings other than {SHARED!r}; got {name!r}")
        if pixels.ndim != 1 or not len(pixels) or not np.issubdtype(pixels.dtype, np.integer):
            raise ValueError(f"group {name!r} must be a non-empty 1-d int array of pixels")
        if pixels.min() < 0 or pixels.max() >= IMAGE_PIXELS:
            raise ValueError(f"group {name!r} has pixels outside [0, {IMAGE_PIXELS})")
        if seen[pixels].any() or len(np.unique(pixels)) != len(pixels):
            raise ValueError(f"group {name!r} repeats a pixel of its own or of another group")
        seen[pixels] = True
        checked[name] = pixels
    return checked


def cells_of(factor: int) -> np.ndarray:
    """The cell ``(10000,)`` of each pixel in the grid that sum-pools ``factor × factor`` blocks
    (the row of that pixel in the compact encoder's table for ``factor``)."""
    if factor not in POOL_FACTORS:
        raise ValueError(f"factor must be one of {POOL_FACTORS}; got {factor!r}")
    row, col = np.divmod(np.arange(IMAGE_PIXELS), GRID_SIZE)
    return (row // factor) * (GRID_SIZE // factor) + col // factor


@torch.no_grad()
def pixel_weights(encoder: CompactEncoder) -> torch.Tensor:
    """The first layer as one matrix ``(10000, hidden)``: row ``p`` is what pixel ``p`` adds to the
    hidden units when lit, the sum of its cells' rows over every table."""
    encoder = _check_encoder(encoder)
    rows = [
        table[torch.as_tensor(cells_of(f))]
        for f, table in zip(POOL_FACTORS, encoder.tables, strict=True)
    ]
    return torch.stack(rows).sum(dim=0)


def group_pixel_norms(encoder: CompactEncoder, groups: dict[str, np.ndarray]) -> dict[str, float]:
    """Mean norm of the effective first-layer rows (:func:`pixel_weights`) of each group's
    pixels."""
    groups = _check_groups(groups)
    norms = pixel_weights(encoder).norm(dim=1).numpy()
    return {name: float(norms[pixels].mean()) for name, pixels in groups.items()}


@torch.no_grad()
def first_layer_norms(
    encoder: CompactEncoder, groups: dict[str, np.ndarray]
) -> dict[str, dict[str, float]]:
    """Norms of φ's first layer per group: ``pixel`` (:func:`group_pixel_norms`) and, for each
    table ``pool<factor>``, the mean row norm of the cells all of whose grouped pixels lie in one
    group, and under ``shared`` of those that straddle groups (ungrouped pixels are ignored; a
    group with no cell of its own has no entry)."""
    groups = _check_groups(groups)
    out = {"pixel": group_pixel_norms(encoder, groups)}
    label = np.full(IMAGE_PIXELS, -1)
    for i, pixels in enumerate(groups.values()):
        label[pixels] = i
    names = list(groups)
    for factor, table in zip(POOL_FACTORS, _check_encoder(encoder).tables, strict=True):
        norms = table.norm(dim=1).numpy()
        cells, grouped = cells_of(factor), label >= 0
        # Each cell's set of groups: the distinct (cell, group) pairs of its grouped pixels.
        pairs = np.unique(np.stack([cells[grouped], label[grouped]], axis=1), axis=0)
        owners = np.bincount(pairs[:, 0], minlength=len(norms))
        entry: dict[str, float] = {}
        for i, name in enumerate(names):
            own = pairs[(pairs[:, 1] == i) & (owners[pairs[:, 0]] == 1), 0]
            if len(own):
                entry[name] = float(norms[own].mean())
        shared = np.flatnonzero(owners > 1)
        if len(shared):
            entry[SHARED] = float(norms[shared].mean())
        out[f"pool{factor}"] = entry
    return out


def norm_ratios(
    after: dict[str, dict[str, float]], before: dict[str, dict[str, float]]
) -> dict[str, dict[str, float]]:
    """``after / before`` for every entry of two :func:`first_layer_norms` results (trained over
    initial weights: below 1, the training shrank the group's weights)."""
    if not isinstance(after, dict) or not isinstance(before, dict):
        raise TypeError("after and before must be first_layer_norms results (dicts)")
    if set(after) != set(before) or any(set(after[k]) != set(before[k]) for k in after):
        raise ValueError("after and before must have the same tables and groups")
    return {
        table: {
            name: after[table][name] / before[table][name] if before[table][name] else math.inf
            for name in after[table]
        }
        for table in after
    }


def gradient_rms(
    model: PclastModel,
    walk: ExoDataset,
    groups: dict[str, np.ndarray],
    batch_size: int,
    batches: int,
    seed: int,
) -> dict[str, dict[str, float]]:
    """Per group, the gradient of the joint training loss (:func:`training_step`) on the rows of
    its pixels in the finest table (one row per pixel) over ``batches`` batches of
    ``batch_size`` from the training sampler: ``rms`` (the typical size of one batch's push)
    and ``mean_rms`` (the size of the push averaged over the batches). Pure noise gives
    ``mean_rms ≈ rms / √batches``."""
    groups = _check_groups(groups)
    if not isinstance(model, PclastModel):
        raise TypeError(f"model must be a PclastModel; got {type(model).__name__}")
    if not isinstance(batches, int) or batches < 2 or not isinstance(batch_size, int):
        raise ValueError(f"need int batch_size and batches >= 2; got {batch_size!r}, {batches!r}")
    if batch_size < 1:
        raise ValueError(f"batch_size must be at least 1; got {batch_size}")
    table = _check_encoder(model.encoder).tables[0]
    rng = np.random.default_rng(seed)
    index = {name: torch.as_tensor(pixels) for name, pixels in groups.items()}
    # Running sums of the grouped rows only: the whole table's gradients of 30 batches would
    # take 300 MB.
    total = {name: torch.zeros(len(rows), table.shape[1]) for name, rows in index.items()}
    square = dict.fromkeys(index, 0.0)
    for _ in range(batches):
        model.zero_grad()
        batch = sample_batch(len(walk.actions), model.config, batch_size, rng)
        loss, _ = training_step(model, walk, batch)
        loss.backward()
        for name, rows in index.items():
            push = table.grad.detach()[rows]
            total[name] += push
            square[name] += float(push.pow(2).sum())
    model.zero_grad()
    return {
        name: {
            "rms": (square[name] / (batches * total[name].numel())) ** 0.5,
            "mean_rms": float((total[name] / batches).pow(2).mean().sqrt()),
        }
        for name in index
    }


def adam_noise_drift(
    initial_norm: float,
    width: int,
    lr: float,
    weight_decay: float,
    steps: int,
    scale: float,
    seed: int,
    rows: int = 64,
) -> float:
    """Mean norm of ``rows`` rows of ``width`` weights (each starting at ``initial_norm``) after
    ``steps`` Adam steps (AdamW with decoupled ``weight_decay`` when it is positive) whose every
    gradient is independent noise of size ``scale``: the path of a weight no loss pulls. A pixel's
    effective row (:func:`pixel_weights`) sums one row of each of the five tables, each walking on
    its own, so its expected squared norm is that of one row of ``5 × 256`` such weights."""
    if initial_norm < 0 or min(width, steps, rows) < 1 or scale <= 0 or lr <= 0 or weight_decay < 0:
        raise ValueError(
            "need initial_norm >= 0, width, steps and rows >= 1, scale > 0, lr > 0 and "
            f"weight_decay >= 0; got {initial_norm}, {width}, {steps}, {rows}, {scale}, {lr}, "
            f"{weight_decay}"
        )
    generator = torch.Generator().manual_seed(seed)
    start = torch.randn(rows, width, generator=generator)
    weights = torch.nn.Parameter(start / start.norm(dim=1, keepdim=True) * initial_norm)
    optimizer = torch.optim.AdamW([weights], lr=lr, weight_decay=weight_decay)
    for _ in range(steps):
        weights.grad = torch.randn(rows, width, generator=generator) * scale
        optimizer.step()
    return float(weights.detach().norm(dim=1).mean())
