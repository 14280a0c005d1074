"""A planar robot arm on a table, seen from above: the Sawyer-Reach stand-in (paper §4.1, Table 1).

The paper's fourth environment is Sawyer-Reach (Nair et al. 2018): an arm whose end-effector
moves in the plane of a table, observed as an 84 × 84 RGB image, with 2-d actions that move the
end-effector. Ours is a three-link planar arm with the same interface:

* the table is the unit square; the base is fixed at :data:`BASE` on its near edge; the links
  (:data:`LINK_LENGTHS`) are capsules of radius :data:`LINK_RADIUS` joined by revolute joints
  with limits (:data:`JOINT_LIMITS`); the state is the joint angles ``q`` and the task is about
  the end-effector ``e = FK(q)``;
* an action ``a ∈ [-0.2, 0.2]²`` asks the end-effector to move by :data:`ACTION_SCALE` ``· a``;
  the joints follow by damped least squares, ``Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ Δe`` iterated to the
  target and clamped to the limits;
* three joints for a 2-d end-effector leave one degree of freedom, the self-motion that leaves
  the end-effector in place. Each iteration also moves the pose along the Jacobian's null space
  ``n`` towards a preferred pose (:data:`POSTURE`): ``Δq += n nᵀ (q_rest − q) / ‖n‖²``, the
  classic redundancy resolution of Liégeois (1977). The pose is then, nearly everywhere on
  the table, a function of the end-effector alone (notebook 08 measures how nearly), as
  Sawyer-Reach's arm, whose joints follow a motion-capture target, behaves. Without it the
  posture drifts with the walk's history: two images of the same end-effector show different
  arms, and a goal image may ask for a posture that no end-effector move controls;
* the move is checked along the way in :data:`SWEEP_CHECKS`
  equal steps of ``q``: a pose whose end-effector leaves the table, whose joints leave the
  square, or whose links touch each other or an obstacle ends the move at the last valid pose;
* pymunk holds the links (kinematic bodies with segment shapes) and the optional obstacles
  (static boxes) and answers the contact queries; tests re-check every pose with plain geometry.

The joints follow kinematically, not by pymunk motors driving dynamic bodies, by measurement
(``python -m pclast_lite bench arm``, ``results/bench/arm.json``): motors that track the same
poses cost several times as much per step and, with few physics sub-steps, miss them by a
visible fraction of the success radius; the kinematic step lands on its target (to 1e-6)
unless a joint limit holds it short, or on the last valid pose of the move.

:func:`pclast_lite.envs.arm_render.render_arm` draws it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pymunk

from pclast_lite.envs import arm_kinematics as kinematics
from pclast_lite.envs.arm_kinematics import (
    BASE,
    IK_TOLERANCE,
    JOINT_LIMITS,
    LINK_LENGTHS,
    LINK_RADIUS,
    POSTURE,
    POSTURE_TOLERANCE,
    _joint_points,
    end_effector,
    solve_ik,
)
from pclast_lite.envs.maze import MAX_ACTION, as_real_array

IMAGE_SIZE = 84
"""Side of the RGB observation in pixels, as Sawyer-Reach's."""

FOLD_CLEAR = math.pi - math.asin((LINK_LENGTHS[2] + 2 * LINK_RADIUS) / LINK_LENGTHS[1])
"""Below this elbow angle |q2| (2.03 rad) the last link cannot reach the first: the wrist is then
farther than its length plus a link width from the first link (its distance to it is
``L2 · sin |q2|`` past 90°). Contact queries run only beyond it, or with obstacles."""

ACTION_SCALE = 0.5
"""End-effector displacement per unit of action: ``a = 0.2`` asks for 0.1 of the table."""

TABLE_MARGIN = 0.03
"""The end-effector stays in ``[margin, 1 - margin]²``."""

RESOLVE_ITERATIONS = 400
"""Iterations that bring :data:`POSTURE` to an end-effector position anywhere on the table
(:meth:`PlanarArm.pose_for`); a step's iterations start next to their answer and need few."""

SWEEP_CHECKS = 4
"""Poses checked along each move, so that no link jumps through another or an obstacle."""

_OBSTACLE_CATEGORY = 1 << 8


def _check_obstacles(obstacles: Any) -> tuple[tuple[float, float, float, float], ...]:
    boxes = []
    for box in obstacles:
        values = tuple(float(v) for v in box)
        if len(values) != 4 or not all(math.isfinite(v) for v in values):
            raise ValueError(f"an obstacle is (x_min, y_min, x_max, y_max); got {box!r}")
        x0, y0, x1, y1 = values
        if not (0.0 <= x0 < x1 <= 1.0 and 0.0 <= y0 < y1 <= 1.0):
            raise ValueError(
                f"obstacle {box!r} must satisfy 0 <= x_min < x_max <= 1 and 0 <= y_min < y_max <= 1"
            )
        # A box at the base touches the first link in every pose: no pose would be valid.
        gap = math.hypot(max(x0 - BASE[0], 0.0, BASE[0] - x1), max(y0 - BASE[1], 0.0, BASE[1] - y1))
        if gap <= LINK_RADIUS:
            raise ValueError(
                f"obstacle {box!r} covers or touches the arm's base at {BASE}; it must keep more "
                f"than {LINK_RADIUS} (the links' radius) away from it"
            )
        boxes.append(values)
    return tuple(boxes)


@dataclass(frozen=True)
class PlanarArm:
    """The arm's geometry, kinematics and contact checks; ``obstacles`` are boxes on the table."""

    obstacles: tuple[tuple[float, float, float, float], ...] = ()
    """Axis-aligned boxes ``(x_min, y_min, x_max, y_max)`` the links may not touch."""

    _space: pymunk.Space = field(init=False, repr=False, compare=False, hash=False)
    _links: tuple[pymunk.Segment, ...] = field(init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "obstacles", _check_obstacles(self.obstacles))
        space = pymunk.Space()
        links = []
        for i, length in enumerate(LINK_LENGTHS):
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            shape = pymunk.Segment(body, (0.0, 0.0), (length, 0.0), LINK_RADIUS)
            # A link meets its neighbours at the joints by design; it may touch neither the
            # links beyond them nor an obstacle.
            others = [j for j in range(len(LINK_LENGTHS)) if abs(i - j) > 1]
            mask = _OBSTACLE_CATEGORY | sum(1 << j for j in others)
            shape.filter = pymunk.ShapeFilter(categories=1 << i, mask=mask)
            space.add(body, shape)
            links.append(shape)
        for x0, y0, x1, y1 in self.obstacles:
            box = pymunk.Poly.create_box_bb(space.static_body, pymunk.BB(x0, y0, x1, y1))
            box.filter = pymunk.ShapeFilter(categories=_OBSTACLE_CATEGORY)
            space.add(box)
        object.__setattr__(self, "_space", space)
        object.__setattr__(self, "_links", tuple(links))

    @property
    def fingerprint(self) -> str:
        """A short text that identifies the geometry and controller (cache keys use it)."""
        # The controller's constants are read from their module when asked, so that a student who
        # changes one (notebook 08's exercise 5) gets a walk and a cache key of their own.
        parts = [
            *(f"{v:g}" for v in (*BASE, *LINK_LENGTHS, LINK_RADIUS, ACTION_SCALE, TABLE_MARGIN)),
            *(f"{lo:.4f}:{hi:.4f}" for lo, hi in JOINT_LIMITS),
            f"dls{kinematics.DAMPING:g}x{kinematics.IK_ITERATIONS}s{SWEEP_CHECKS}",
            "rest" + ",".join(f"{v:.4f}" for v in kinematics.POSTURE),
            f"t{kinematics.IK_TOLERANCE:g},{kinematics.POSTURE_TOLERANCE:g}"
            f"m{kinematics.POSTURE_STEP:g}r{RESOLVE_ITERATIONS}",
            *(",".join(f"{v:g}" for v in box) for box in self.obstacles),
        ]
        return "arm-" + "-".join(parts)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready record of the arm (its obstacles and the geometry's fingerprint)."""
        return {"obstacles": [list(box) for box in self.obstacles], "fingerprint": self.fingerprint}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PlanarArm:
        """The arm of a :meth:`to_dict` record; a record of other geometry is a ``ValueError``."""
        arm = cls(tuple(tuple(box) for box in data["obstacles"]))
        if data.get("fingerprint") != arm.fingerprint:
            raise ValueError(
                f"the record describes arm {data.get('fingerprint')!r}, but this pclast_lite "
                f"builds {arm.fingerprint!r}: it comes from another version of the arm"
            )
        return arm

    def within_limits(self, q: np.ndarray) -> np.ndarray:
        """Whether each pose ``(..., 3)`` respects the joint limits."""
        q = np.asarray(q, dtype=np.float64)
        low, high = np.array(JOINT_LIMITS).T
        return np.all((q >= low) & (q <= high), axis=-1)

    def _valid(self, q: tuple[float, float, float]) -> bool:
        joints = _joint_points(q)
        if not all(0.0 <= x <= 1.0 and 0.0 <= y <= 1.0 for x, y, _ in joints[1:]):
            return False
        x, y, _ = joints[-1]
        if not (
            TABLE_MARGIN <= x <= 1.0 - TABLE_MARGIN and TABLE_MARGIN <= y <= 1.0 - TABLE_MARGIN
        ):
            return False
        if not self.obstacles and abs(q[1]) < FOLD_CLEAR:
            return True
        space = self._space
        for (x, y, _), (_, _, heading), shape in zip(joints, joints[1:], self._links, strict=False):
            body = shape.body
            body.position = (x, y)
            body.angle = heading
            space.reindex_shapes_for_body(body)
        # Without obstacles only the first link can touch a non-neighbour (the last link).
        for shape in self._links if self.obstacles else self._links[:1]:
            if space.shape_query(shape):
                return False
        return True

    def is_valid(self, q: Any) -> bool:
        """Whether pose ``q`` ``(3,)`` is allowed: limits, table, no contact."""
        q = as_real_array(q, (3,), "pose (q1, q2, q3)")
        return bool(self.within_limits(q)) and self._valid(tuple(q.tolist()))

    def sample_valid(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` valid poses ``(n, 3)`` in the arm's resolved posture (:data:`POSTURE`).

        End-effector positions are those of joint angles drawn uniformly within the limits
        among the valid poses; each is then given the pose the arm takes there
        (:meth:`pose_for`), so that a drawn pose is one the arm's own steps hold.
        """
        low, high = np.array(JOINT_LIMITS).T
        out = np.empty((n, 3))
        filled = 0
        # Each round draws every pose still missing; most of the joint box is valid and almost
        # every end-effector there is resolved, so a hundred rounds is far beyond what it takes.
        for _ in range(100):
            if filled == n:
                return out
            candidates = rng.uniform(low, high, size=(n - filled, 3))
            keep = [self._valid(tuple(c)) for c in candidates.tolist()]
            poses, resolved = self._resolve(end_effector(candidates[keep]))
            for pose in poses[resolved]:
                out[filled] = pose
                filled += 1
        raise RuntimeError(
            "could not sample valid arm poses; are the obstacles covering the table?"
        )

    def _resolve(self, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:func:`solve_ik` from :data:`POSTURE` for end-effector targets ``(n, 2)``: the poses
        ``(n, 3)`` and whether each reached its target, came to rest and is valid."""
        poses = np.empty((len(targets), 3))
        resolved = np.empty(len(targets), dtype=bool)
        for i, (tx, ty) in enumerate(np.asarray(targets, dtype=np.float64).tolist()):
            q = solve_ik(list(POSTURE), tx, ty, RESOLVE_ITERATIONS)
            # Settled: one more iteration neither moves the end-effector nor the posture.
            again = solve_ik(q, tx, ty, 1)
            ex, ey, _ = _joint_points(q)[-1]
            resolved[i] = (
                math.hypot(ex - tx, ey - ty) < 10 * IK_TOLERANCE
                and max(abs(u - v) for u, v in zip(again, q, strict=True)) < 10 * POSTURE_TOLERANCE
                and self._valid(tuple(q))
            )
            poses[i] = q
        return poses, resolved

    def pose_for(self, effector: Any) -> np.ndarray:
        """The pose ``(3,)`` the arm takes with its end-effector at ``effector`` ``(2,)``: the
        resolved posture there (see the module docstring). A position the arm cannot reach
        in a valid pose is a ``ValueError``."""
        target = as_real_array(effector, (2,), "end-effector position (x, y)")
        poses, resolved = self._resolve(target[None])
        if not resolved[0]:
            low, high = TABLE_MARGIN, 1.0 - TABLE_MARGIN
            raise ValueError(
                f"end-effector position {tuple(target.tolist())} has no resolved pose: accepted "
                f"are positions in [{low:g}, {high:g}]² within the arm's reach where the posture "
                "settles (it may not near the base or at full stretch) and no link touches "
                "another or an obstacle"
            )
        return poses[0]

    def _step(self, q: list[float], ax: float, ay: float) -> list[float]:
        ex, ey, _ = _joint_points(q)[-1]
        low, high = TABLE_MARGIN, 1.0 - TABLE_MARGIN
        tx = min(max(ex + ACTION_SCALE * ax, low), high)
        ty = min(max(ey + ACTION_SCALE * ay, low), high)
        target = solve_ik(list(q), tx, ty)
        last = q
        for i in range(1, SWEEP_CHECKS + 1):
            f = i / SWEEP_CHECKS
            # The last pose is the target itself: q + 1.0 * (target - q) may round past a limit.
            pose = (
                target if i == SWEEP_CHECKS else [q[j] + f * (target[j] - q[j]) for j in range(3)]
            )
            if not self._valid(tuple(pose)):
                return last
            last = pose
        return last

    def step(self, q: Any, action: Any) -> np.ndarray:
        """The pose after ``action`` ``(2,)``, in ``[-0.2, 0.2]²``, from valid pose ``q``."""
        q = as_real_array(q, (3,), "pose (q1, q2, q3)")
        a = as_real_array(action, (2,), "action (dx, dy)")
        if np.any(np.abs(a) > MAX_ACTION):
            raise ValueError(
                f"action {tuple(a.tolist())} must lie in [-{MAX_ACTION}, {MAX_ACTION}]²"
            )
        if not self.is_valid(q):
            raise ValueError(f"pose {tuple(q.tolist())} is not a valid pose of the arm")
        return np.array(self._step(q.tolist(), float(a[0]), float(a[1])))

    def walk(self, start: Any, actions: np.ndarray) -> np.ndarray:
        """Roll out ``actions`` ``(n, 2)`` from valid pose ``start``; the ``n + 1`` poses."""
        actions = np.asarray(actions, dtype=np.float64)
        if actions.ndim != 2 or actions.shape[1] != 2:
            raise ValueError(f"actions must have shape (n, 2); got {actions.shape}")
        if np.any(np.abs(actions) > MAX_ACTION) or not np.all(np.isfinite(actions)):
            raise ValueError(f"actions must be finite and within [-{MAX_ACTION}, {MAX_ACTION}]")
        start = as_real_array(start, (3,), "start pose")
        if not self.is_valid(start):
            raise ValueError(f"start pose {tuple(start.tolist())} is not a valid pose of the arm")
        poses = np.empty((len(actions) + 1, 3))
        poses[0] = start
        q = start.tolist()
        step = self._step
        for i, (ax, ay) in enumerate(actions.tolist(), start=1):
            q = step(q, ax, ay)
            poses[i] = q
        return poses
