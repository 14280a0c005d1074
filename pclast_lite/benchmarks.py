"""The micro-benchmarks' workloads (:mod:`pclast_lite.bench` is their command line): each
``bench_*`` function measures one thing and returns its rows."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable

import numpy as np
import pymunk
import torch

from pclast_lite.baselines.cql import CQL, RelabelledWalk
from pclast_lite.baselines.features import PIXELS
from pclast_lite.core.config.baselines import CQLConfig
from pclast_lite.core.config.planning import PlannerConfig
from pclast_lite.core.config.representation import ModelConfig
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.device import gradient_step, one_thread, torch_threads
from pclast_lite.data.arm import collect_arm
from pclast_lite.data.maze import collect
from pclast_lite.envs import HALLWAY, PRESETS, PointMazeEnv, render_observations
from pclast_lite.envs.arm import PlanarArm
from pclast_lite.envs.arm_kinematics import (
    JOINT_LIMITS,
    LINK_LENGTHS,
    LINK_RADIUS,
    end_effector,
    forward_kinematics,
)
from pclast_lite.envs.arm_reach import ArmReachEnv
from pclast_lite.envs.arm_render import render_arm
from pclast_lite.envs.exo_maze import (
    EXO_DISTRACTORS,
    EXO_GRID,
    ExoMazeEnv,
    exo_index,
    render_exo,
    tile_layout,
)
from pclast_lite.planning.planner import Planner
from pclast_lite.representation.networks import (
    ForwardModel,
    InverseModel,
    PclastModel,
    RefinedNetworks,
)
from pclast_lite.representation.training import sample_batch, training_step


def bench_env(num_transitions: int = 500_000) -> list[dict[str, float | str]]:
    """Measure the environment on each preset; returns one row per maze."""
    rows = []
    for name, maze in PRESETS.items():
        start = time.perf_counter()
        dataset = collect(maze, num_transitions, seed=0)
        collect_s = time.perf_counter() - start

        env = PointMazeEnv(maze)
        env.reset(seed=0)
        actions = np.random.default_rng(0).uniform(-0.2, 0.2, size=(20_000, 2))
        start = time.perf_counter()
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        env_rate = len(actions) / (time.perf_counter() - start)

        start = time.perf_counter()
        for chunk in range(0, 200_000, 512):
            render_observations(dataset.states[chunk : chunk + 512])
        render_rate = 200_000 / (time.perf_counter() - start)
        rows.append(
            {
                "maze": name,
                "maze_steps_per_s": num_transitions / collect_s,
                "dataset_s": collect_s,
                "env_steps_per_s": env_rate,
                "renders_per_s": render_rate,
            }
        )
    return rows


def bench_cql(updates: int = 100) -> list[dict[str, float | str]]:
    """Milliseconds per CQL update on one thread, batch 256; returns one row per setting.

    The representation tables are random: an update's cost depends on their width, not values.
    """
    dataset = collect(HALLWAY, 20_000, seed=0)
    rng = np.random.default_rng(0)
    sweep = Settings.for_profile().cql
    d3rlpy_sizes = CQLConfig(gradient_steps=1, hidden=256, conservative_samples=10)
    settings = (
        ("d3rlpy's defaults (2 x 256, 10 samples), 64-d input", 32, d3rlpy_sizes),
        ("the sweep's, PCLaSt rows (64-d input)", 32, sweep),
        ("the sweep's, ACRO rows (512-d input)", 256, sweep),
        ("the sweep's, image rows", None, sweep),
    )
    rows: list[dict[str, float | str]] = []
    with one_thread():
        for label, width, config in settings:
            table = None if width is None else rng.normal(size=(PIXELS, width)).astype(np.float32)
            learner = CQL(table, config)
            walk = RelabelledWalk(dataset, config)
            for _ in range(5):  # warm-up: the first calls allocate
                learner.update(walk.sample(config.batch_size, rng))
            # Sampling is timed too, as d3rlpy's fit() draws its minibatches inside its loop.
            start = time.perf_counter()
            for _ in range(updates):
                learner.update(walk.sample(config.batch_size, rng))
            seconds = time.perf_counter() - start
            rows.append({"setting": label, "ms_per_update": 1000 * seconds / updates})
    return rows


BUSY_LOOP = "while True: pass"
"""What the competing process runs: one core's worth of pure-Python work."""


def _workloads(repeats: int) -> dict[str, Callable[[], None]]:
    """Each workload is one unit of heavy work at the full profile's sizes, ``repeats`` times."""
    dataset = collect(HALLWAY, 20_000, seed=0)
    rng = np.random.default_rng(0)
    model_config = ModelConfig()
    model = PclastModel(model_config)
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)

    def train_steps() -> None:
        for _ in range(repeats):
            batch = sample_batch(len(dataset), model_config, 512, rng)
            loss, _ = training_step(model, dataset, batch)
            gradient_step(optimizer, loss)

    # The default planner's networks; untrained ones cost the same per step.
    refined = RefinedNetworks(
        ForwardModel(model_config.latent_dim), InverseModel(model_config.latent_dim, 1)
    )
    planner = Planner(
        model.eval(), PlannerConfig(), levels=1, cost="pclast", seed=0, refined=refined
    )
    planner.reset(dataset.observations(np.array([0]))[0])
    images = dataset.observations(np.arange(1, repeats + 1))

    def plan_steps() -> None:
        for image in images:
            planner.act(image)

    cql_config = Settings.for_profile().cql
    table = rng.normal(size=(PIXELS, 32)).astype(np.float32)
    learner, walk = CQL(table, cql_config), RelabelledWalk(dataset, cql_config)

    def cql_updates() -> None:
        for _ in range(repeats):
            learner.update(walk.sample(cql_config.batch_size, rng))

    return {"training step": train_steps, "planning step": plan_steps, "sweep update": cql_updates}


def bench_threads(repeats: int = 20, cores: int | None = None) -> list[dict[str, float | str]]:
    """Milliseconds per unit of each workload with 1 and ``cores`` threads, alone and loaded.

    "Loaded" runs it beside a child process spinning on one core (:data:`BUSY_LOOP`), as when
    a notebook runs while another job or test suite does.
    """
    cores = cores or os.cpu_count() or 1
    workloads = _workloads(repeats)
    counts = sorted({1, cores})
    rows: list[dict[str, float | str]] = []
    for name, work in workloads.items():
        row: dict[str, float | str] = {"workload": name}
        for loaded in (False, True):
            busy = subprocess.Popen([sys.executable, "-c", BUSY_LOOP]) if loaded else None
            try:
                for count in counts:
                    with torch_threads(count):
                        work()  # warm-up: first calls allocate
                        start = time.perf_counter()
                        work()
                    key = f"{count}_threads_{'loaded' if loaded else 'alone'}_ms"
                    row[key] = 1000 * (time.perf_counter() - start) / repeats
            finally:
                if busy is not None:
                    busy.kill()
                    busy.wait()
        rows.append(row)
    return rows


def bench_exo(repeats: int = 200) -> list[dict[str, float | str]]:
    """Milliseconds to render 512 noisy observations (images, indices) and per ``env.step``."""
    rng = np.random.default_rng(0)
    agent = HALLWAY.sample_free(rng, 512)
    exo = HALLWAY.sample_free(rng, 512 * EXO_DISTRACTORS).reshape(512, EXO_DISTRACTORS, 2)
    tiles = tile_layout(EXO_GRID, EXO_DISTRACTORS, 0)
    rows = []
    for what, render in (("images", render_exo), ("indices", exo_index)):
        start = time.perf_counter()
        for _ in range(repeats):
            render(agent, exo, tiles, EXO_GRID)
        ms = 1e3 * (time.perf_counter() - start) / repeats
        rows.append({"workload": f"render 512 observations ({what})", "ms": ms})
    env = ExoMazeEnv(HALLWAY)
    env.reset(seed=0)
    actions = rng.uniform(-0.2, 0.2, size=(5000, 2))
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    ms = 1e3 * (time.perf_counter() - start) / len(actions)
    rows.append({"workload": "ExoMazeEnv.step", "ms": ms})
    return rows


def _steps_per_second(env: PointMazeEnv | ArmReachEnv, steps: int) -> float:
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-0.2, 0.2, size=(steps, 2))
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


class _MotorArm:
    """The arm as dynamic pymunk bodies on pivot joints with limits, each joint driven by a
    ``SimpleMotor`` whose rate closes the remaining angle error in the sub-steps left: the
    alternative to :class:`PlanarArm`'s kinematic step that ``bench arm`` measures."""

    def __init__(self, q: np.ndarray, substeps: int, duration: float = 0.1) -> None:
        self.space = pymunk.Space()
        self.space.iterations = 30
        self.substeps, self.dt = substeps, duration / substeps
        joints, heading = forward_kinematics(np.asarray(q)), np.cumsum(q)
        previous = self.space.static_body
        self.bodies: list[pymunk.Body] = []
        self.motors: list[pymunk.SimpleMotor] = []
        for i, length in enumerate(LINK_LENGTHS):
            moment = pymunk.moment_for_segment(1.0, (0, 0), (length, 0), LINK_RADIUS)
            body = pymunk.Body(1.0, moment)
            body.position, body.angle = tuple(joints[i]), float(heading[i])
            shape = pymunk.Segment(body, (0, 0), (length, 0), LINK_RADIUS)
            shape.filter = pymunk.ShapeFilter(group=1)
            motor = pymunk.SimpleMotor(previous, body, 0.0)
            motor.max_force = 1e6
            low, high = JOINT_LIMITS[i]
            self.space.add(body, shape, motor, pymunk.RotaryLimitJoint(previous, body, low, high))
            self.space.add(pymunk.PivotJoint(previous, body, tuple(joints[i])))
            self.bodies.append(body)
            self.motors.append(motor)
            previous = body

    def pose(self) -> np.ndarray:
        """The joint angles, relative as in :class:`PlanarArm`."""
        angles = [body.angle for body in self.bodies]
        return np.array([angles[0], angles[1] - angles[0], angles[2] - angles[1]])

    def track(self, target: np.ndarray) -> None:
        """Drive the joints to ``target`` over one step's sub-steps, then stop the bodies."""
        for k in range(self.substeps):
            left = (self.substeps - k) * self.dt
            for motor, error in zip(self.motors, target - self.pose(), strict=True):
                motor.rate = -error / left  # the motor holds w_a - w_b at its rate
            self.space.step(self.dt)
        for body in self.bodies:
            body.velocity, body.angular_velocity = (0.0, 0.0), 0.0


def bench_arm(num_transitions: int = 500_000, steps: int = 2000) -> list[dict[str, float | str]]:
    """The arm's walk, ``env.step`` and rendering, with the point maze's ``env.step`` beside;
    and pymunk motors tracking the kinematic poses of a ``steps``-step walk with 5 and 20
    sub-steps per step (microseconds per step and the largest end-effector error). ``env.step``
    is timed over ``steps`` steps, the point maze's over ten times as many."""
    arm = PlanarArm()
    start = time.perf_counter()
    collect_arm(arm, num_transitions, seed=0)
    walk_s = time.perf_counter() - start
    poses = arm.sample_valid(np.random.default_rng(1), 2048)
    start = time.perf_counter()
    render_arm(arm, poses)
    render_us = 1e6 * (time.perf_counter() - start) / len(poses)
    rng = np.random.default_rng(2)
    poses = arm.walk(arm.sample_valid(rng, 1)[0], rng.uniform(-0.2, 0.2, size=(steps, 2)))
    start = time.perf_counter()
    arm.walk(poses[0], rng.uniform(-0.2, 0.2, size=(steps, 2)))
    kinematic_us = 1e6 * (time.perf_counter() - start) / steps
    motor_rows = []
    for substeps in (5, 20):
        motors = _MotorArm(poses[0], substeps)
        errors = []
        start = time.perf_counter()
        for target in poses[1:]:
            motors.track(target)
            errors.append(np.linalg.norm(end_effector(motors.pose()) - end_effector(target)))
        motor_us = 1e6 * (time.perf_counter() - start) / (len(poses) - 1)
        motor_rows += [
            {"workload": f"pymunk motors, {substeps} sub-steps (us/step)", "value": motor_us},
            {"workload": f"pymunk motors, {substeps} sub-steps (max error)", "value": max(errors)},
        ]
    return [
        {"workload": f"arm walk of {num_transitions:,} transitions (s)", "value": walk_s},
        {"workload": "PlanarArm kinematic step (us/step)", "value": kinematic_us},
        *motor_rows,
        {
            "workload": "ArmReachEnv.step with rendering (steps/s)",
            "value": _steps_per_second(ArmReachEnv(), steps),
        },
        {"workload": "render_arm, batch of 2048 (us/image)", "value": render_us},
        {
            "workload": "PointMazeEnv.step, same run (steps/s)",
            "value": _steps_per_second(PointMazeEnv(HALLWAY), 10 * steps),
        },
    ]
