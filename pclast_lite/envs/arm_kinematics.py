"""The planar arm's kinematics: forward kinematics and the damped least squares step with
redundancy resolution that moves its joints (:mod:`pclast_lite.envs.arm` has the arm itself).

Three links for a 2-d end-effector leave one degree of freedom, the self-motion that leaves the
end-effector in place; :func:`solve_ik` pulls it towards a preferred pose (:data:`POSTURE`) in
the Jacobian's null space (Liégeois 1977), so that the pose is nearly a function of the
end-effector alone.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

BASE = (0.5, 0.0)
"""The fixed base: the middle of the table's near edge."""

LINK_LENGTHS = (0.42, 0.34, 0.26)
"""Lengths of the three links, base outwards, in table units."""

LINK_RADIUS = 0.022
"""Half the width of a link (about two pixels of the image)."""

JOINT_LIMITS = ((math.radians(5.0), math.radians(175.0)), (-2.6, 2.6), (-2.6, 2.6))
"""``(low, high)`` of each joint angle in radians; the first is absolute, the others relative to
the previous link. ±2.6 rad (149°) keeps adjacent links from folding onto each other."""

DAMPING = 0.05
"""λ of the damped least squares step."""

IK_ITERATIONS = 40
"""Most damped least squares iterations per step."""

IK_TOLERANCE = 1e-6
"""The end-effector's distance to its target below which the iterations may stop (once the
posture has settled too, :data:`POSTURE_TOLERANCE`)."""

POSTURE = (math.pi / 2, 0.8, 0.8)
"""The preferred pose ``q_rest`` of the self-motion: shoulder upright, elbow and wrist bent by
0.8 rad to the same side, a posture that keeps most of the table reachable without folding."""

POSTURE_TOLERANCE = 1e-5
"""The iterations stop once the end-effector is within :data:`IK_TOLERANCE` of its target and
the null-space step is shorter than this (radians)."""

POSTURE_STEP = 0.05
"""Longest step along the self-motion per iteration (radians of the joint vector)."""

_LENGTHS = np.asarray(LINK_LENGTHS)


def forward_kinematics(q: np.ndarray) -> np.ndarray:
    """Joint positions ``(..., 4, 2)`` of poses ``q`` ``(..., 3)``: base, elbow, wrist, tip."""
    q = np.asarray(q, dtype=np.float64)
    heading = np.cumsum(q, axis=-1)
    # Few array operations: env.step renders one pose at a time, where each call's overhead
    # outweighs its arithmetic.
    joints = np.empty((*q.shape[:-1], 4, 2))
    joints[..., 0, :] = BASE
    np.cumsum(np.cos(heading) * _LENGTHS, axis=-1, out=joints[..., 1:, 0])
    np.cumsum(np.sin(heading) * _LENGTHS, axis=-1, out=joints[..., 1:, 1])
    joints[..., 1:, 0] += BASE[0]
    joints[..., 1:, 1] += BASE[1]
    return joints


def end_effector(q: np.ndarray) -> np.ndarray:
    """End-effector positions ``(..., 2)`` of poses ``(..., 3)``."""
    return forward_kinematics(q)[..., -1, :]


def _joint_points(q: Any) -> list[tuple[float, float, float]]:
    """``(x, y, heading of the link ending there)`` of the base, elbow, wrist and tip of one
    pose, in plain floats: the hot-path twin of :func:`forward_kinematics`."""
    x, y = BASE
    heading = 0.0
    points = [(x, y, 0.0)]
    for angle, length in zip(q, LINK_LENGTHS, strict=True):
        heading += angle
        x += length * math.cos(heading)
        y += length * math.sin(heading)
        points.append((x, y, heading))
    return points


def solve_ik(q: list[float], tx: float, ty: float, iterations: int = IK_ITERATIONS) -> list[float]:
    """Joint angles that put the end-effector at ``(tx, ty)`` from ``q``: damped least squares
    (:data:`DAMPING`) with the redundant joint pulled towards :data:`POSTURE` in the Jacobian's
    null space, each joint clipped to its limits; at most ``iterations`` steps."""
    l1, l2, l3 = LINK_LENGTHS
    limits = JOINT_LIMITS
    damping = DAMPING * DAMPING
    r1, r2, r3 = POSTURE
    settled = POSTURE_TOLERANCE * POSTURE_TOLERANCE
    for _ in range(iterations):
        h1 = q[0]
        h2 = h1 + q[1]
        h3 = h2 + q[2]
        c1, c2, c3 = math.cos(h1), math.cos(h2), math.cos(h3)
        s1, s2, s3 = math.sin(h1), math.sin(h2), math.sin(h3)
        ex = BASE[0] + l1 * c1 + l2 * c2 + l3 * c3
        ey = BASE[1] + l1 * s1 + l2 * s2 + l3 * s3
        dx, dy = tx - ex, ty - ey
        close = dx * dx + dy * dy < IK_TOLERANCE * IK_TOLERANCE
        # Columns of the Jacobian d e / d q_j: the links from joint j outwards.
        jx3, jy3 = -l3 * s3, l3 * c3
        jx2, jy2 = jx3 - l2 * s2, jy3 + l2 * c2
        jx1, jy1 = jx2 - l1 * s1, jy2 + l1 * c1
        a = jx1 * jx1 + jx2 * jx2 + jx3 * jx3 + damping
        b = jx1 * jy1 + jx2 * jy2 + jx3 * jy3
        d = jy1 * jy1 + jy2 * jy2 + jy3 * jy3 + damping
        det = a * d - b * b
        ux = (d * dx - b * dy) / det
        uy = (a * dy - b * dx) / det
        # The null space of the 2 × 3 Jacobian is the cross product of its rows; the step
        # along it projects the way to the preferred pose onto the self-motion.
        n1, n2, n3 = jx2 * jy3 - jx3 * jy2, jx3 * jy1 - jx1 * jy3, jx1 * jy2 - jx2 * jy1
        norm2 = n1 * n1 + n2 * n2 + n3 * n3
        pull = 0.0
        if norm2 > 1e-12:
            pull = (n1 * (r1 - q[0]) + n2 * (r2 - q[1]) + n3 * (r3 - q[2])) / norm2
            # A bounded pull: the posture is approached over iterations and steps rather
            # than in one swing of the whole arm, whose first-order null-space step would
            # move the end-effector, and whose joint-space sweep would leave its path.
            length = abs(pull) * math.sqrt(norm2)
            if length > POSTURE_STEP:
                pull *= POSTURE_STEP / length
        q = [
            min(max(q[0] + jx1 * ux + jy1 * uy + pull * n1, limits[0][0]), limits[0][1]),
            min(max(q[1] + jx2 * ux + jy2 * uy + pull * n2, limits[1][0]), limits[1][1]),
            min(max(q[2] + jx3 * ux + jy3 * uy + pull * n3, limits[2][0]), limits[2][1]),
        ]
        if close and pull * pull * norm2 < settled:
            break
    return q
