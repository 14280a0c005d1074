"""The planar arm's renderer: :func:`render_arm` draws batches of poses as ``uint8`` images
``(n, 3, 84, 84)``: grey table, dark obstacles, three colored links, black joints and a yellow
end-effector (the ``*_COLOR`` constants).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from pclast_lite.envs.arm import IMAGE_SIZE, PlanarArm
from pclast_lite.envs.arm_kinematics import LINK_LENGTHS, LINK_RADIUS, forward_kinematics

TABLE_COLOR = (205, 205, 200)
OBSTACLE_COLOR = (60, 60, 60)
LINK_COLORS = ((214, 96, 77), (92, 160, 90), (70, 120, 200))
"""Red, green and blue links, base outwards."""
JOINT_COLOR = (20, 20, 20)
EFFECTOR_COLOR = (250, 210, 40)

EFFECTOR_RADIUS = 0.03
"""Radius of the end-effector's disc in the image (the success radius)."""

_PAD = 3
_SIDE = IMAGE_SIZE + 2 * _PAD
_PLANE = _SIDE * _SIDE
_CHANNEL_OFFSETS = np.arange(3)[:, None] * _PLANE


def _disc(radius_px: float) -> np.ndarray:
    """Offsets, in the padded canvas's flat layout, of the pixels of a disc."""
    r = math.ceil(radius_px)
    dy, dx = np.mgrid[-r : r + 1, -r : r + 1]
    keep = dx * dx + dy * dy <= radius_px * radius_px
    if r > _PAD:
        raise ValueError(f"a disc of radius {radius_px:.1f} px does not fit the {_PAD}-px padding")
    return (dy[keep] * _SIDE + dx[keep]).astype(np.int64)


_LINK_DISC = _disc(LINK_RADIUS * IMAGE_SIZE)
_JOINT_DISC = _disc(0.6 * LINK_RADIUS * IMAGE_SIZE)
_EFFECTOR_DISC = _disc(EFFECTOR_RADIUS * IMAGE_SIZE)
_LINK_SAMPLES = tuple(
    np.linspace(0.0, 1.0, max(2, math.ceil(length * IMAGE_SIZE))) for length in LINK_LENGTHS
)


_LINK_BOUNDS = np.cumsum([0, *(len(f) for f in _LINK_SAMPLES)])


def _sample_weights() -> np.ndarray:
    # Every point drawn is a fixed mix of the four joints: the links' samples, then the three
    # joints and the tip; one matrix product places them all.
    weights = np.zeros((_LINK_BOUNDS[-1] + 4, 4))
    for link, fractions in enumerate(_LINK_SAMPLES):
        rows = slice(_LINK_BOUNDS[link], _LINK_BOUNDS[link + 1])
        weights[rows, link] = 1.0 - fractions
        weights[rows, link + 1] = fractions
    weights[_LINK_BOUNDS[-1] :] = np.eye(4)
    return weights


_SAMPLE_WEIGHTS = _sample_weights()
_TO_PIXELS = np.array([IMAGE_SIZE, -IMAGE_SIZE])
"""(x, y) in table units to (column, row) in pixels, with :data:`_PIXEL_ORIGIN`: row 0 is the
far edge."""
_PIXEL_ORIGIN = np.array([0.0, IMAGE_SIZE])


def _paint(canvas: np.ndarray, centres: np.ndarray, disc: np.ndarray, color: tuple) -> None:
    # One assignment for the three channels: the same pixels, one plane apart.
    index = (centres[:, :, None] + disc).reshape(1, -1) + _CHANNEL_OFFSETS
    canvas[index] = np.asarray(color, dtype=np.uint8)[:, None]


@functools.lru_cache(maxsize=16)
def _background(arm: PlanarArm) -> np.ndarray:
    """The empty table of ``arm``, padded for :func:`render_arm` (flat ``uint8``)."""
    padded = np.zeros((3, _SIDE, _SIDE), dtype=np.uint8)
    padded[:, _PAD:-_PAD, _PAD:-_PAD] = table_image(arm)
    return padded.reshape(-1)


def table_image(arm: PlanarArm) -> np.ndarray:
    """The empty table with its obstacles, ``(3, 84, 84)`` ``uint8``."""
    image = np.empty((IMAGE_SIZE, IMAGE_SIZE, 3), dtype=np.uint8)
    image[:] = TABLE_COLOR
    centres = (np.arange(IMAGE_SIZE) + 0.5) / IMAGE_SIZE
    for x0, y0, x1, y1 in arm.obstacles:
        cols = (centres >= x0) & (centres <= x1)
        rows = ((1.0 - centres) >= y0) & ((1.0 - centres) <= y1)
        image[np.ix_(rows, cols)] = OBSTACLE_COLOR
    return np.ascontiguousarray(image.transpose(2, 0, 1))


def render_arm(arm: PlanarArm, poses: np.ndarray) -> np.ndarray:
    """Top-down RGB images ``(n, 3, 84, 84)`` (``uint8``) of poses ``(n, 3)``; row 0: far edge."""
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    return _render_joints(arm, forward_kinematics(poses))


def _render_joints(arm: PlanarArm, joints: np.ndarray) -> np.ndarray:
    """:func:`render_arm` from the joint positions ``(n, 4, 2)`` (``env.step`` has them)."""
    n = len(joints)
    pixels = (np.matmul(_SAMPLE_WEIGHTS, joints) * _TO_PIXELS + _PIXEL_ORIGIN).astype(np.int64)
    centres = pixels[..., 1] * _SIDE + pixels[..., 0]
    centres += (np.arange(n) * (3 * _PLANE) + (_PAD * _SIDE + _PAD))[:, None]
    # A padded canvas lets every disc stamp its offsets without clipping at the border; the
    # joints never leave the table (PlanarArm keeps them in the unit square).
    canvas = np.empty((n, 3 * _PLANE), dtype=np.uint8)
    canvas[:] = _background(arm)
    flat = canvas.reshape(-1)
    for link, color in enumerate(LINK_COLORS):
        part = centres[:, _LINK_BOUNDS[link] : _LINK_BOUNDS[link + 1]]
        _paint(flat, part, _LINK_DISC, color)
    _paint(flat, centres[:, -4:-1], _JOINT_DISC, JOINT_COLOR)
    _paint(flat, centres[:, -1:], _EFFECTOR_DISC, EFFECTOR_COLOR)
    canvas = canvas.reshape(n, 3, _SIDE, _SIDE)
    return np.ascontiguousarray(canvas[:, :, _PAD:-_PAD, _PAD:-_PAD])
