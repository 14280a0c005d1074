"""Point-mass mazes in the unit square, backed by pymunk (paper Appendix "Maze-2D point mass").

A maze is data: a tuple of wall segments ``(x1, y1, x2, y2)`` inside ``[0, 1]^2``. The square's
boundary is always added. Walls are pymunk static segments with a radius of half the wall
thickness, so a wall is a capsule around its centre line.

Dynamics (paper Appendix): the state is the position ``s``; an action ``a = (dx, dy)`` with
``||a||_inf <= 0.2`` moves the mass along ``a`` until it would touch a wall, where it stops just
before the contact point. It never slides along walls and never leaves the square.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
import pymunk

MAX_ACTION = 0.2
"""Bound on each action coordinate (paper §4.1: the action change is bounded by [-0.2, 0.2])."""

DEFAULT_WALL_THICKNESS = 0.018
"""Total wall thickness: about two pixels of the 100x100 observation."""

STOP_GAP = 1e-5
"""How far from the wall surface a blocked move stops, along the contact normal."""

_QUERY_FILTER = pymunk.ShapeFilter()

_BOUNDARY = (
    (0.0, 0.0, 1.0, 0.0),
    (1.0, 0.0, 1.0, 1.0),
    (1.0, 1.0, 0.0, 1.0),
    (0.0, 1.0, 0.0, 0.0),
)


NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$")
"""Accepted maze names: they become part of cache file names, so no paths, dots or spaces."""

_FREE_CHECK_GRID = 200
"""Side of the grid of probe points on which a new maze must have at least one free point."""

_SAMPLE_ROUNDS = 1000
"""Rejection-sampling rounds :meth:`Maze.sample_free` tries before it gives up."""


def as_real_array(value: Any, shape: tuple[int, ...], what: str) -> np.ndarray:
    """``value`` as a finite float64 array of ``shape``, or a ``ValueError`` saying what is wrong.

    Booleans, complex numbers and strings are refused rather than converted (NumPy would turn
    ``True`` into 1.0 and drop an imaginary part).
    """
    raw = np.asarray(value)
    # A list or tuple is read element by element: NumPy would silently make (True, 0.1) floats.
    listed = isinstance(value, list | tuple)
    elements = np.asarray(value, dtype=object).ravel() if listed or raw.dtype == object else ()
    odd_element = any(isinstance(v, (bool, np.bool_, complex, str, bytes)) for v in elements)
    if odd_element or (raw.dtype.kind not in "iuf" and raw.dtype != object):
        raise ValueError(
            f"{what} must hold real numbers (not booleans, complex numbers or strings); "
            f"got {value!r}"
        )
    try:
        array = raw.astype(np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{what} must hold real numbers; got {value!r}") from error
    if array.shape != shape:
        raise ValueError(f"{what} must have shape {shape}; got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{what} must be finite (no NaN or inf); got {array.tolist()}")
    return array


def _validate_walls(walls: Any) -> tuple[tuple[float, float, float, float], ...]:
    """Return ``walls`` as a tuple of float 4-tuples, or raise a ``ValueError`` saying why not."""
    expected = f"walls must be a list of (x1, y1, x2, y2) segments of numbers; got {walls!r}"
    try:
        raw = np.asarray(walls, dtype=object)
    except ValueError as error:  # ragged rows NumPy cannot even hold
        raise ValueError(expected) from error
    ragged = raw.ndim == 1 and any(isinstance(v, (list, tuple, np.ndarray)) for v in raw)
    if raw.ndim == 0 or ragged:
        raise ValueError(expected)
    if raw.ndim == 1 and raw.size == 0:
        return ()
    if raw.ndim != 2 or raw.shape[1] != 4:
        raise ValueError(
            f"walls must have shape (n, 4), one (x1, y1, x2, y2) row per segment; "
            f"got shape {raw.shape}"
        )
    bad = [v for v in raw.ravel() if isinstance(v, (bool, np.bool_)) or not _is_real(v)]
    if bad:
        raise ValueError(f"{expected}, which holds {type(bad[0]).__name__} {bad[0]!r}")
    array = raw.astype(np.float64)
    for index, row in enumerate(array):
        if not np.all(np.isfinite(row)):
            raise ValueError(
                f"wall {index} {tuple(row.tolist())} contains NaN or inf; use finite numbers"
            )
        if np.any(row < 0.0) or np.any(row > 1.0):
            raise ValueError(
                f"wall {index} {tuple(row.tolist())} leaves the unit square; "
                "coordinates must be in [0, 1]"
            )
        if math.hypot(row[2] - row[0], row[3] - row[1]) <= 1e-9:
            raise ValueError(
                f"wall {index} {tuple(row.tolist())} has zero length; give two distinct ends"
            )
    return tuple(tuple(float(v) for v in row) for row in array)


def _is_real(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating))


@dataclass(frozen=True)
class Maze:
    """A wall layout in the unit square with pymunk-backed point-mass dynamics.

    Example: ``Maze(walls=[(0.5, 0.0, 0.5, 0.6)], name="one-wall")`` is a maze with one wall.
    """

    walls: tuple[tuple[float, float, float, float], ...]
    """Interior wall centre lines as ``(x1, y1, x2, y2)``; the square's boundary is implicit."""

    name: str = "custom"
    """A label used in plots, file names and cache keys."""

    wall_thickness: float = DEFAULT_WALL_THICKNESS
    """Total thickness of every wall, including the boundary."""

    _space: pymunk.Space = field(init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "walls", _validate_walls(self.walls))
        if not isinstance(self.name, str) or not NAME_PATTERN.fullmatch(self.name):
            raise ValueError(
                "name must be 1-64 letters, digits, '-' or '_', starting with a letter or digit "
                f"(it becomes part of cache file names); got {self.name!r}"
            )
        if not (isinstance(self.wall_thickness, (int, float)) and 0 < self.wall_thickness < 0.1):
            raise ValueError(
                f"wall_thickness must be a number in (0, 0.1); got {self.wall_thickness!r}"
            )
        space = pymunk.Space()
        for x1, y1, x2, y2 in self.walls + _BOUNDARY:
            space.add(pymunk.Segment(space.static_body, (x1, y1), (x2, y2), self.radius))
            # Chipmunk's segment query misses a rounded end when the ray starts beside the end
            # inside the wall's slab, so a long random walk would enter walls there; a circle at
            # each end catches exactly those hits (tests/test_maze.py checks random walks).
            for end in ((x1, y1), (x2, y2)):
                space.add(pymunk.Circle(space.static_body, self.radius, offset=end))
        object.__setattr__(self, "_space", space)
        side = _FREE_CHECK_GRID
        probe = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2) + 0.5
        if not np.any(self.is_free(probe / side)):
            raise ValueError(
                f"maze {self.name!r} has no free space: every point of a {side}x{side} grid over "
                f"the unit square lies within {self.radius} of a wall; leave room for the mass"
            )

    @property
    def radius(self) -> float:
        """Half the wall thickness: the capsule radius around each wall centre line."""
        return self.wall_thickness / 2.0

    @cached_property
    def segments(self) -> np.ndarray:
        """All wall centre lines including the boundary, shape ``(n, 4)``."""
        return np.asarray(self.walls + _BOUNDARY, dtype=np.float64).reshape(-1, 4)

    @cached_property
    def interior_segments(self) -> np.ndarray:
        """Interior wall centre lines only, shape ``(n, 4)``."""
        return np.asarray(self.walls, dtype=np.float64).reshape(-1, 4)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description from which :meth:`from_dict` rebuilds the maze."""
        return {
            "name": self.name,
            "walls": [list(w) for w in self.walls],
            "wall_thickness": self.wall_thickness,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Maze:
        """Rebuild a maze written by :meth:`to_dict`."""
        missing = {"name", "walls", "wall_thickness"} - set(data)
        if missing:
            raise ValueError(f"maze description lacks {sorted(missing)}; got keys {sorted(data)}")
        return cls(
            walls=data["walls"], name=data["name"], wall_thickness=float(data["wall_thickness"])
        )

    @cached_property
    def fingerprint(self) -> str:
        """A short hash of the layout, used as a cache key."""
        text = json.dumps(self.to_dict(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    @cached_property
    def dynamics_fingerprint(self) -> str:
        """A short hash of what :meth:`step` does here, used to reject walks from older code.

        The layout fingerprint cannot see a change to the stepping code itself (a fixed wall-end
        case changes walks without changing walls), so this hashes the outcome of fixed probe
        steps: random ones across the maze and ones aimed at every wall end, where the stepping
        rules have their special cases.
        """
        rng = np.random.default_rng(0)
        starts = [self.sample_free(rng, 512)]
        angles = np.linspace(0.0, 2.0 * np.pi, 16, endpoint=False)
        ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        for end in self.interior_segments.reshape(-1, 2):
            for gap in (1.2, 2.0, 4.0):
                starts.append(end + gap * self.radius * ring)
        points = np.concatenate(starts)
        points = points[self.is_free(points)]
        actions = rng.uniform(-MAX_ACTION, MAX_ACTION, size=(len(points), 2))
        moved = [self._step(x, y, dx, dy) for (x, y), (dx, dy) in zip(points, actions, strict=True)]
        # Rounding keeps the hash stable against last-bit differences between platforms' libm.
        data = np.round(np.asarray(moved), 9).tobytes()
        return hashlib.sha256(data).hexdigest()[:12]

    def wall_distance(self, points: np.ndarray) -> np.ndarray:
        """Distance from each point ``(n, 2)`` to the nearest wall centre line (boundary too)."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        seg = self.segments
        a = seg[None, :, :2]
        ab = seg[None, :, 2:] - seg[None, :, :2]
        ap = pts[:, None, :] - a
        t = np.clip(np.sum(ap * ab, axis=-1) / np.sum(ab * ab, axis=-1), 0.0, 1.0)
        nearest = a + t[..., None] * ab
        return np.min(np.linalg.norm(pts[:, None, :] - nearest, axis=-1), axis=1)

    def is_free(self, points: np.ndarray) -> np.ndarray:
        """True where a point ``(n, 2)`` is a position the mass can occupy (outside every wall)."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        inside = np.all((pts > 0.0) & (pts < 1.0), axis=1)
        return inside & (self.wall_distance(pts) > self.radius)

    def sample_free(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Draw ``n`` positions uniformly from free space (rejection sampling), shape ``(n, 2)``."""
        if n < 0:
            raise ValueError(f"n must be >= 0; got {n}")
        out = np.empty((0, 2))
        for _ in range(_SAMPLE_ROUNDS):
            if len(out) >= n:
                return out[:n]
            candidates = rng.uniform(0.0, 1.0, size=(max(2 * (n - len(out)), 16), 2))
            out = np.concatenate([out, candidates[self.is_free(candidates)]])
        if len(out) >= n:
            return out[:n]
        raise ValueError(
            f"maze {self.name!r}: free space is too small to sample {n} positions "
            f"({len(out)} found in {_SAMPLE_ROUNDS} rounds of rejection sampling)"
        )

    def step(self, position: Any, action: Any) -> np.ndarray:
        """Move from the free ``position`` ``(x, y)`` along ``action`` ``(dx, dy)``; stop at walls.

        ``action`` must lie in ``[-0.2, 0.2]²`` (the environment clips; this does not). Anything
        else, a position inside a wall or outside the square included, is a ``ValueError``.
        """
        point = as_real_array(position, (2,), "position")
        move = as_real_array(action, (2,), "action")
        if np.any(np.abs(move) > MAX_ACTION):
            raise ValueError(
                f"action {tuple(move.tolist())} must lie in [-{MAX_ACTION}, {MAX_ACTION}] per "
                "coordinate; clip it first"
            )
        if not self.is_free(point)[0]:
            raise ValueError(
                f"position {tuple(point.tolist())} is not a free position of maze {self.name!r} "
                "(inside a wall or outside the unit square)"
            )
        return np.array(self._step(point[0], point[1], move[0], move[1]))

    def _step(self, x: float, y: float, dx: float, dy: float) -> tuple[float, float]:
        space = self._space
        hit = space.segment_query_first((x, y), (x + dx, y + dy), 0.0, _QUERY_FILTER)
        if hit is None:
            return x + dx, y + dy
        px, py = hit.point
        nx, ny = hit.normal
        candidate = (px + nx * STOP_GAP, py + ny * STOP_GAP)
        # The normal offset is refused when it would move against the action (a start closer
        # than STOP_GAP to the wall) or land near another wall (a concave corner); then back off
        # along the ray, and if even that is too close to a wall, stay: that is always legal.
        forward = (candidate[0] - x) * dx + (candidate[1] - y) * dy >= 0.0
        if forward and self._clear(candidate):
            return candidate
        length = math.hypot(px - x, py - y)
        if length > STOP_GAP:
            back = 1.0 - STOP_GAP / length
            candidate = (x + (px - x) * back, y + (py - y) * back)
            if self._clear(candidate):
                return candidate
        return x, y

    def _clear(self, point: tuple[float, float]) -> bool:
        """True when ``point`` is at least ``STOP_GAP / 2`` outside every wall."""
        return self._space.point_query_nearest(point, STOP_GAP / 2, _QUERY_FILTER) is None

    def walk(self, start: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Roll out ``actions`` ``(n, 2)`` from ``start``; returns the ``n + 1`` visited states."""
        actions = np.asarray(actions, dtype=np.float64)
        if actions.ndim != 2 or actions.shape[1] != 2:
            raise ValueError(f"actions must have shape (n, 2); got {actions.shape}")
        if np.any(np.abs(actions) > MAX_ACTION) or not np.all(np.isfinite(actions)):
            raise ValueError(f"actions must be finite and within [-{MAX_ACTION}, {MAX_ACTION}]")
        start = np.asarray(start, dtype=np.float64).reshape(2)
        if not self.is_free(start)[0]:
            raise ValueError(
                f"start {tuple(start.tolist())} is inside a wall or outside the square"
            )
        states = np.empty((len(actions) + 1, 2))
        states[0] = start
        x, y = float(start[0]), float(start[1])
        step = self._step
        for i, (dx, dy) in enumerate(actions.tolist(), start=1):
            x, y = step(x, y, dx, dy)
            states[i, 0] = x
            states[i, 1] = y
        return states


HALLWAY = Maze(
    name="hallway",
    walls=(
        (0.25, 0.00, 0.25, 0.80),
        (0.25, 0.90, 0.25, 1.00),
        (0.50, 0.00, 0.50, 0.20),
        (0.50, 0.30, 0.50, 1.00),
        (0.75, 0.00, 0.75, 0.45),
        (0.75, 0.55, 0.75, 1.00),
    ),
)
"""Maze-Hallway: three vertical walls, each with one door."""

ROOMS = Maze(
    name="rooms",
    walls=(
        (0.50, 0.00, 0.50, 0.40),
        (0.50, 0.60, 0.50, 1.00),
        (0.20, 0.40, 0.80, 0.40),
        (0.20, 0.60, 0.80, 0.60),
    ),
)
"""Maze-Rooms: four rooms around a central cross-shaped corridor."""

SPIRAL = Maze(
    name="spiral",
    walls=(
        (0.20, 0.00, 0.20, 0.75),
        (0.20, 0.75, 0.80, 0.75),
        (0.80, 0.25, 0.80, 0.75),
        (0.40, 0.25, 0.80, 0.25),
        (0.40, 0.25, 0.40, 0.50),
        (0.40, 0.50, 0.60, 0.50),
    ),
)
"""Maze-Spiral: a corridor that winds inwards (paper Fig. 1)."""

PRESETS: dict[str, Maze] = {m.name: m for m in (HALLWAY, ROOMS, SPIRAL)}
"""The paper's three layouts by name."""


def get_maze(maze: Maze | str) -> Maze:
    """Return ``maze`` itself, or the preset of that name (``hallway``, ``rooms``, ``spiral``)."""
    if isinstance(maze, Maze):
        return maze
    if isinstance(maze, str) and maze.lower() in PRESETS:
        return PRESETS[maze.lower()]
    raise ValueError(f"unknown maze {maze!r}; use a Maze or one of {sorted(PRESETS)}")
