"""Check committed run records: train each run again from its seed and compare.

A record says what made it: its configuration, its host facts (``versions``: CPU model,
instruction set torch dispatches to, thread count, package versions) and, since records carry
them, the digest of every checkpoint's weights. :func:`verify_runs` executes the runs again in
one scratch cache with the shipped checkpoints off, so that every model is trained again from
its seed, and reports for each record whether its metrics and weights are reproduced, and in
which host facts this host differs from the one that wrote it. The same seed gives the same
numbers on the same host and versions; another CPU's kernels may round differently, and a
different model can then score differently.

Runs that share a model (two studies that train one configuration) train it once here, so
two records that disagree are both compared with the same retrained model: the check says which
of them this host reproduces.
"""

from __future__ import annotations

import json
import math
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from pclast_lite.core.cache import scratch_cache
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.io import write_json
from pclast_lite.core.outputs import results_dir, versions
from pclast_lite.experiments.runner import RunSpec, check_runs, read_record, run_one


def is_timing(key: str) -> bool:
    """Whether a metric is a time (``..._ms``, ``...seconds``): it varies from run to run on any
    host, so it is reported but never part of "reproduced"."""
    return key.endswith("_ms") or key.endswith("seconds")


# Two floats this close are one result summed in another order (a mean over 100 episodes moves by
# a few units in the last place when its terms are added the other way round), not two results.
ROUNDING = 1e-12


def is_rounding(then: Any, now: Any) -> bool:
    """Whether two metric values differ only in float rounding (both finite floats within a
    relative :data:`ROUNDING`)."""
    floats = all(isinstance(v, float) and math.isfinite(v) for v in (then, now))
    return floats and then != now and math.isclose(then, now, rel_tol=ROUNDING, abs_tol=0.0)


def compare_records(committed: dict[str, Any], again: dict[str, Any]) -> dict[str, Any]:
    """How ``again`` (the same run, executed now) differs from ``committed``: the metrics that
    changed (committed, now; times and float rounding apart), each recorded checkpoint's weights
    (identical, or ``None`` where the committed record predates weight digests) and the host
    facts that differ."""
    differ = {
        key: (value, again["metrics"].get(key))
        for key, value in committed["metrics"].items()
        if again["metrics"].get(key) != value
    }
    times = {key: pair for key, pair in differ.items() if is_timing(key)}
    rounded = {key: pair for key, pair in differ.items() if key not in times and is_rounding(*pair)}
    changed = {key: pair for key, pair in differ.items() if key not in times and key not in rounded}
    fresh = {c["file"]: c["weights_sha256"] for c in again.get("checkpoints", [])}
    weights = {
        c["file"]: fresh.get(c["file"]) == c["weights_sha256"]
        for c in committed.get("checkpoints", [])
    }
    host = again["versions"]
    return {
        "run_id": committed["run_id"],
        "status": again["status"],
        "metrics_identical": not changed and again["status"] == "ok",
        "changed_metrics": changed,
        "changed_times": times,
        "rounded_metrics": rounded,
        "weights_identical": weights or None,
        # A fact the committed record lacks (written before it was recorded) shows as None.
        "host_differences": {
            key: (committed["versions"].get(key), host.get(key))
            for key in {**committed["versions"], **host}
            if host.get(key) != committed["versions"].get(key)
        },
    }


def verify_runs(runs: list[RunSpec], settings: Settings) -> list[dict[str, Any]]:
    """Execute each run of ``runs`` again (one scratch cache, every model trained again, the
    records written to a temporary folder) and compare it with its committed record
    (:func:`compare_records`); the committed records are read, never changed."""
    runs = check_runs(runs)
    committed = [read_record(run, settings) for run in runs]  # a missing record fails first
    reports = []
    with scratch_cache(pretrained=False), tempfile.TemporaryDirectory() as folder:
        for run, record in zip(runs, committed, strict=True):
            start = time.perf_counter()
            again = run_one(run, settings, Path(folder))
            report = compare_records(record, again)
            report["seconds"] = round(time.perf_counter() - start, 1)
            reports.append(report)
    return reports


def checks_path(settings: Settings) -> Path:
    """``results/record_checks.json`` of ``settings``' profile: the latest check of each record."""
    return results_dir(settings) / "record_checks.json"


def save_reports(reports: list[dict[str, Any]], settings: Settings) -> Path:
    """Add ``reports`` to :func:`checks_path`, each stamped with the date and this host's facts
    (a record checked again replaces its earlier check)."""
    path = checks_path(settings)
    checks = json.loads(path.read_text(encoding="utf-8"))["checks"] if path.exists() else {}
    stamp = {"date": datetime.now(UTC).isoformat(timespec="seconds"), "versions": versions()}
    checks.update({report["run_id"]: {**report, **stamp} for report in reports})
    return write_json(path, {"profile": settings.profile, "checks": dict(sorted(checks.items()))})


def print_reports(reports: list[dict[str, Any]]) -> None:
    """One paragraph per report: identical or not, what changed and which host facts differ."""
    here = versions()
    print(f"this host: {here.get('cpu')} ({here.get('cpu_capability')}), torch {here['torch']}")
    for report in reports:
        verdict = "reproduced" if report["metrics_identical"] else "NOT reproduced"
        print(f"{report['run_id']}: {verdict} (status {report['status']})")
        for key, (then, now) in report["changed_metrics"].items():
            print(f"  {key}: committed {then}, now {now}")
        if report.get("rounded_metrics"):
            rounded = ", ".join(report["rounded_metrics"])
            print(f"  equal up to float rounding (summation order): {rounded}")
        if report["changed_times"]:
            print(f"  times (never compared): {', '.join(report['changed_times'])}")
        weights = report["weights_identical"]
        if weights is None:
            print("  weights: the committed record has no weight digests (written before them)")
        for file, same in (weights or {}).items():
            print(f"  weights of {file}: {'identical' if same else 'different'}")
        for key, (then, now) in report["host_differences"].items():
            print(f"  host differs: {key} was {then!r}, here {now!r}")
