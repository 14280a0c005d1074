"""Micro-benchmarks: ``python -m pclast_lite.bench env``.

Prints raw maze steps per second, Gymnasium ``env.step`` calls per second, the time to collect
a 500K-transition dataset, and observation rendering throughput, per preset maze.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from pclast_lite.data import collect
from pclast_lite.envs import PRESETS, PointMazeEnv, render_observations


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


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description="pclast_lite micro-benchmarks")
    parser.add_argument("what", choices=["env"])
    parser.add_argument("--transitions", type=int, default=500_000)
    args = parser.parse_args(argv)
    print(
        f"{'maze':8} {'maze steps/s':>13} {'500K dataset s':>15} "
        f"{'env.step/s':>11} {'renders/s':>10}"
    )
    for row in bench_env(args.transitions):
        print(
            f"{row['maze']:8} {row['maze_steps_per_s']:13,.0f} {row['dataset_s']:15.2f} "
            f"{row['env_steps_per_s']:11,.0f} {row['renders_per_s']:10,.0f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
