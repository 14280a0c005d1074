"""What ``python -m pclast_lite <grid> status | run`` prints: a grid's records counted per row,
and a sweep's outcome with the failed runs named (:mod:`pclast_lite.experiments.cli`)."""

from __future__ import annotations

import sys
import time
from dataclasses import asdict
from pathlib import Path

from pclast_lite.core.config.settings import Settings
from pclast_lite.experiments.runner import RunSpec, load_record, run_sweep


def status(runs: list[RunSpec], folder: Path) -> dict[str, dict[str, int]]:
    """Per row of the grid: how many of ``runs`` have an ``ok`` record, a ``failed`` one, or none.

    It reads the records only (no dataset, model or configuration is built), so it answers at
    once on an empty cache; ``invalid`` counts records that fail validation. Whether an ``ok``
    record is still current is decided when the sweep runs (a changed setting reruns it).
    """
    counts: dict[str, dict[str, int]] = {}
    for run in runs:
        row = counts.setdefault(run.row, {"ok": 0, "failed": 0, "missing": 0, "invalid": 0})
        path = folder / f"{run.run_id}.json"
        if not path.is_file():
            row["missing"] += 1
            continue
        try:
            record = load_record(path, type(run))
        except ValueError:
            row["invalid"] += 1
            continue
        row["ok" if record["status"] == "ok" and record["run"] == asdict(run) else "failed"] += 1
    return counts


def print_status(counts: dict[str, dict[str, int]], folder: Path) -> None:
    """Print :func:`status`'s counts as a table, one line per row and a total."""
    columns = ("ok", "failed", "invalid", "missing")
    print(f"records in {folder}")
    print(f"{'row':24}" + "".join(f"{c:>9}" for c in columns))
    for row, count in counts.items():
        print(f"{row:24}" + "".join(f"{count[c]:9d}" for c in columns))
    totals = {c: sum(count[c] for count in counts.values()) for c in columns}
    print(f"{'total':24}" + "".join(f"{totals[c]:9d}" for c in columns))


def run_and_report(runs: list[RunSpec], settings: Settings, folder: Path, n_jobs: int) -> int:
    """:func:`run_sweep`, then print how many runs are ok and name the failed ones; the exit
    code of the command lines (1 if any run failed)."""
    start = time.perf_counter()
    records = run_sweep(runs, settings, folder, n_jobs=n_jobs)
    failed = [r["run_id"] for r in records if r["status"] != "ok"]
    seconds = time.perf_counter() - start
    print(f"{len(records) - len(failed)} of {len(records)} runs ok in {seconds:.0f} s")
    for run_id in failed:
        print(f"failed: {run_id}", file=sys.stderr)
    return 1 if failed else 0
