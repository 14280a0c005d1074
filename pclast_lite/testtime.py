"""Time the test command as CI runs it: ``python -m pclast_lite testtime [--runs N] [--busy]``.

Each run clones the repository's last commit into a temporary folder and runs ``.ci/run`` there
(a fresh virtual environment from ``environment.txt``, an empty cache, lint, then the README's
test command), as CI does on a clean clone. ``--busy`` runs it beside a CPU-bound process
spinning on one core, as on a laptop doing something else. Each run appends to
``results/test_command.json``: the commit, wall seconds in all, pytest's own seconds, test
counts, the slowest items and the seconds per file (from its JUnit report), the peak memory of
the largest process, whether it ran beside a busy process, its exit status and the host facts.
The README's and docs' test-command times are read from there.

This is a tool, not library: it takes as long as the test command itself, per run.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ElementTree
from pathlib import Path
from typing import Any

from pclast_lite.core.io import write_json

ROOT = Path(__file__).resolve().parents[1]
BUSY_LOOP = "while True: pass"
"""What the competing process runs: one core's worth of pure-Python work."""
SLOWEST = 40
"""How many of the slowest test items a run's entry lists: where to look to make it shorter."""


def results_path() -> Path:
    """``results/test_command.json`` of the repository."""
    return ROOT / "results" / "test_command.json"


def _junit_counts(path: Path) -> dict[str, float]:
    suites = ElementTree.parse(path).getroot()
    suites = [suites] if suites.tag == "testsuite" else list(suites)
    keys = ("tests", "failures", "errors", "skipped")
    counts: dict[str, float] = {key: sum(int(s.get(key, 0)) for s in suites) for key in keys}
    counts["pytest_seconds"] = round(sum(float(s.get("time", 0.0)) for s in suites), 1)
    return counts


def _by_file(path: Path) -> dict[str, float]:
    """Seconds per test file of a JUnit report (its class name: a notebook, or a test module),
    slowest first: what each worker carries."""
    totals: dict[str, float] = {}
    for case in ElementTree.parse(path).getroot().iter("testcase"):
        name = case.get("classname", "")
        totals[name] = totals.get(name, 0.0) + float(case.get("time", 0))
    return {k: round(v, 1) for k, v in sorted(totals.items(), key=lambda kv: -kv[1])}


def _slowest(path: Path, n: int = SLOWEST) -> list[list[Any]]:
    """The ``n`` slowest test items of a JUnit report, as ``[item id, seconds]``, slowest first.

    Strict nbval makes a notebook's cells the items, so a slow notebook shows as its cells."""
    cases = ElementTree.parse(path).getroot().iter("testcase")
    timed = [
        (f"{c.get('classname', '')}::{c.get('name', '')}", float(c.get("time", 0))) for c in cases
    ]
    timed.sort(key=lambda item: -item[1])
    return [[name, round(seconds, 1)] for name, seconds in timed[:n]]


def time_once(busy: bool) -> dict[str, Any]:
    """Clone the last commit, run ``.ci/run`` in it (beside a busy process if ``busy``) and
    return the run's entry."""
    from pclast_lite.core.outputs import versions

    commit = subprocess.run(
        ["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.strip()
    with tempfile.TemporaryDirectory(prefix="pclast-testtime-") as folder:
        clone, junit = Path(folder) / "clone", Path(folder) / "junit.xml"
        subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
        env = {**os.environ, "CI": "true", "PYTEST_ADDOPTS": f"--junitxml={junit}"}
        for name in ("PCLAST_CACHE_DIR", "PCLAST_PROFILE", "VIRTUAL_ENV"):
            env.pop(name, None)  # .ci/run makes its own, as on a fresh machine
        log = Path(folder) / "ci.log"
        spinner = subprocess.Popen([sys.executable, "-c", BUSY_LOOP]) if busy else None
        start = time.perf_counter()
        try:
            with log.open("w") as out:
                status = subprocess.run(
                    ["bash", ".ci/run"], cwd=clone, env=env, stdout=out, stderr=subprocess.STDOUT
                ).returncode
        finally:
            if spinner is not None:
                spinner.kill()
        wall = time.perf_counter() - start
        entry: dict[str, Any] = {
            "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "commit": commit,
            "busy": busy,
            "status": status,
            "wall_seconds": round(wall, 1),
            "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024),
            **(_junit_counts(junit) if junit.is_file() else {}),
            "slowest": _slowest(junit) if junit.is_file() else [],
            "by_file": _by_file(junit) if junit.is_file() else {},
            "versions": versions(),
        }
        if status != 0:
            entry["log_tail"] = log.read_text(errors="replace").splitlines()[-40:]
    return entry


def record(entry: dict[str, Any]) -> Path:
    """Append ``entry`` to :func:`results_path`."""
    path = results_path()
    runs = json.loads(path.read_text(encoding="utf-8"))["runs"] if path.is_file() else []
    return write_json(path, {"runs": [*runs, entry]})


def main(argv: list[str] | None = None, prog: str = "python -m pclast_lite testtime") -> int:
    """Command-line entry point; exit 1 if any run failed."""
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=1, help="runs in a row (default: 1)")
    parser.add_argument("--busy", action="store_true", help="beside a CPU-bound process")
    args = parser.parse_args(argv)
    if args.runs < 1:
        parser.error(f"--runs must be at least 1; got {args.runs}")
    failed = 0
    for _ in range(args.runs):
        entry = time_once(args.busy)
        record(entry)
        failed += entry["status"] != 0
        print(
            f"status {entry['status']}: {entry['wall_seconds']:.0f} s in all, "
            f"{entry.get('pytest_seconds', 0):.0f} s of {entry.get('tests', 0):.0f} tests"
        )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
