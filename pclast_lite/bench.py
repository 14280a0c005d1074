"""Micro-benchmarks: ``python -m pclast_lite bench env | cql | threads | exo | arm``.

The workloads are :mod:`pclast_lite.benchmarks`'; this module is their command line.

``env`` prints raw maze steps per second, Gymnasium ``env.step`` calls per second, the time to
collect a 500K-transition dataset, and observation rendering throughput, per preset maze.
``cql`` prints the milliseconds per update of our CQL on one thread (as in a sweep worker), at
d3rlpy's default sizes and at the sweep's, the measurement behind the README's library choice.
``threads`` times a training step, a planning step and a sweep run's CQL update with one torch
thread and with one per core, each alone and beside another CPU-bound process: the measurement
behind the default of :func:`pclast_lite.core.device.thread_count`.
``exo`` times rendering a batch of 512 exogenous-noise observations (4 x 4 tiles, 3
distractors) as images and as lit-pixel indices, and the exogenous-noise ``env.step``.
``arm`` times the planar arm: collecting its 500K-transition walk, its kinematic step against
pymunk motors tracking the same poses (the measurement behind the arm's kinematic joints),
``env.step`` with rendering, batch rendering, and, as a yardstick of the machine's speed in the
same run, the point maze's ``env.step``.

Each command also writes its rows to ``results/bench/<what>.json`` (with the date, the core
count and the package versions), which is where the README's measured figures come from.
"""

from __future__ import annotations

import argparse
import datetime
import os
import time
from pathlib import Path

from pclast_lite.core.io import write_json
from pclast_lite.core.outputs import output_root, versions


def save_rows(what: str, rows: list[dict[str, float | str]], seconds: float) -> Path:
    """Write ``results/bench/<what>.json``: the rows, the date, the cores and the versions."""
    record = {
        "name": f"bench_{what}",
        "date": datetime.date.today().isoformat(),
        "cpu_count": os.cpu_count(),
        "seconds": round(seconds, 3),
        "versions": versions(),
        "rows": rows,
    }
    return write_json(output_root() / "results" / "bench" / f"{what}.json", record)


def main(argv: list[str] | None = None, prog: str = "python -m pclast_lite bench") -> int:
    """Command-line entry point (``python -m pclast_lite bench``)."""
    parser = argparse.ArgumentParser(prog=prog, description="pclast_lite micro-benchmarks")
    parser.add_argument("what", choices=["env", "cql", "threads", "exo", "arm"])
    parser.add_argument("--transitions", type=int, default=500_000)
    parser.add_argument("--updates", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=20, help="units per threads measurement")
    parser.add_argument("--steps", type=int, default=2000, help="arm steps per arm measurement")
    args = parser.parse_args(argv)
    # The workloads load torch and every stage: only once the arguments are known to be good.
    from pclast_lite.benchmarks import bench_arm, bench_cql, bench_env, bench_exo, bench_threads

    start = time.perf_counter()
    if args.what == "threads":
        rows = bench_threads(args.repeats)
        keys = [k for k in rows[0] if k != "workload"]
        print(f"{'ms per unit':14}" + "".join(f"{k.removesuffix('_ms'):>20}" for k in keys))
        for row in rows:
            print(f"{row['workload']:14}" + "".join(f"{row[k]:20.1f}" for k in keys))
    elif args.what == "exo":
        rows = bench_exo()
        for row in rows:
            print(f"{row['workload']:40} {row['ms']:8.3f} ms")
    elif args.what == "arm":
        rows = bench_arm(args.transitions, args.steps)
        for row in rows:
            print(f"{row['workload']:50} {row['value']:12,.4g}")
    elif args.what == "cql":
        rows = bench_cql(args.updates)
        for row in rows:
            print(f"{row['setting']:55} {row['ms_per_update']:6.1f} ms per update")
    else:
        rows = bench_env(args.transitions)
        print(
            f"{'maze':8} {'maze steps/s':>13} {'500K dataset s':>15} "
            f"{'env.step/s':>11} {'renders/s':>10}"
        )
        for row in rows:
            print(
                f"{row['maze']:8} {row['maze_steps_per_s']:13,.0f} {row['dataset_s']:15.2f} "
                f"{row['env_steps_per_s']:11,.0f} {row['renders_per_s']:10,.0f}"
            )
    print(f"written to {save_rows(args.what, rows, time.perf_counter() - start)}")
    return 0
