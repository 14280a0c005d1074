"""The blocks of times: notebook minutes, sweep and benchmark seconds, the shipped models,
the timed test command and the records checked by training them again."""

from __future__ import annotations

import json
from typing import Any

from pclast_lite.core.config.settings import DEFAULT_PROFILE
from pclast_lite.reporting.docs.common import (
    MAZES,
    markdown_table,
    minutes_text,
    span_text,
)
from pclast_lite.reporting.docs.engine import (
    Context,
    DocsError,
    block,
    format_value,
)

# Notebook times.


def _stamp(context: Context, number: str) -> dict[str, Any]:
    stamp = context.stamps.get(number)
    if not stamp or "seconds" not in stamp:
        raise DocsError(f"notebook {number} has no metadata['pclast_lite'] stamp")
    if stamp.get("profile") != DEFAULT_PROFILE:
        raise DocsError(f"notebook {number}'s stamp is not from the {DEFAULT_PROFILE} profile")
    return stamp


@block
def minutes(context: Context, number: str) -> str:
    """Notebook ``number``'s minutes: with the shipped models / retraining everything
    (``results/notebook_times.json``), else its stamp's (a warm-cache run)."""
    if context.notebook_times is None:
        return minutes_text(_stamp(context, number)["seconds"])
    if number not in context.notebook_times:
        return f"{minutes_text(_stamp(context, number)['seconds'])} (warm cache)"
    entry = context.notebook_times[number]
    # Either run may not have been measured yet (reproduce --empty-cache records one at a time).
    shipped, retrain = entry.get("shipped_seconds"), entry.get("retrain_seconds")
    return " / ".join(
        "-" if seconds is None else minutes_text(seconds) for seconds in (shipped, retrain)
    )


@block
def minutes_heading(context: Context) -> str:
    """The heading of the :func:`minutes` column."""
    if context.notebook_times is None:
        return "minutes (warm cache)"
    return "minutes (shipped models / all retrained)"


@block
def minutes_note(context: Context) -> str:
    """Where the :func:`minutes` come from."""
    if context.notebook_times is not None:
        return (
            "Minutes on a 2-core CPU from `results/notebook_times.json`: each notebook run in "
            "the full profile from an empty cache, as on a fresh clone, once with the shipped "
            "models and once with `PCLAST_PRETRAINED=off`, which trains everything again (- "
            "where that run is not recorded yet). A notebook not yet timed so shows its stamp's "
            "minutes, from a run with its datasets and models already in the cache (warm cache)."
        )
    training = [context.metrics("01_acro")[m]["train_seconds"] for m in MAZES]
    return (
        'Minutes are each notebook\'s stamp (`metadata["pclast_lite"]["seconds"]`) from its '
        "committed full-profile run on a 2-core CPU, with the datasets and models it loads "
        "already in the cache: warm-cache times. Training a maze's model adds "
        f"{span_text([t / 60 for t in training], '.0f')} minutes (notebook 01)."
    )


@block
def stamp_seconds(context: Context, number: str = "*") -> Any:
    """The seconds of notebook ``number``'s stamp, or (``*``) a list of every notebook's."""
    if number != "*":
        return _stamp(context, number)["seconds"]
    return [_stamp(context, n)["seconds"] for n in context.stamps]


# Records of the sweeps and the benchmarks.


def _parts(argument: str) -> set[str] | None:
    return None if argument == "*" else {part.strip() for part in argument.split(",")}


@block
def sweep_seconds(
    context: Context, where: str, method: str = "*", representation: str = "*"
) -> list[float]:
    """The seconds of the Table 1 sweep's records on ``mazes`` or the ``arm``, of ``method``
    and ``representation`` (``*`` any; ``a,b`` either)."""
    from pclast_lite.experiments.table1 import ARM

    if where not in ("mazes", "arm"):
        raise DocsError(f"sweep_seconds takes mazes or arm; got {where!r}")
    methods, representations = _parts(method), _parts(representation)
    return [
        record["seconds"]
        for record in context.table1_records
        if (record["run"]["maze"] == ARM) == (where == "arm")
        and (methods is None or record["run"]["method"] in methods)
        and (representations is None or record["run"]["representation"] in representations)
    ]


@block
def ablation_seconds(
    context: Context, study: str, values: str = "*", seeds: str = "*"
) -> list[float]:
    """The seconds of the ablation sweep's records of ``study``, ``values`` and ``seeds``."""
    if study not in context.settings.ablation.studies:
        raise DocsError(f"no ablation study {study!r}")
    chosen, chosen_seeds = _parts(values), _parts(seeds)
    return [
        record["seconds"]
        for (s, value, _, seed), record in context.ablations.items()
        if s == study
        and (chosen is None or value in chosen)
        and (chosen_seeds is None or str(seed) in chosen_seeds)
    ]


@block
def bench_seconds(context: Context) -> list[float]:
    """The seconds each micro-benchmark record (``results/bench/*.json``) took."""
    folder = context.root / "results" / "bench"
    return [
        context.record(f"bench/{path.stem}")["seconds"] for path in sorted(folder.glob("*.json"))
    ]


@block
def pretrained(context: Context) -> str:
    """What ``pclast_lite/weights/MANIFEST.json`` ships, or that nothing is shipped yet."""
    path = context.root / "pclast_lite" / "weights" / "MANIFEST.json"
    shipped = json.loads(path.read_text(encoding="utf-8"))["artifacts"] if path.is_file() else {}
    if not shipped:
        return (
            "No models are shipped yet (`pclast_lite/weights/MANIFEST.json` lists none), so "
            "for now every notebook trains what it needs on first use and caches it."
        )
    rows = []
    for name, entry in shipped.items():
        size = sum(f["bytes"] for f in entry["files"].values()) / 1e6
        check = entry["precision_check"]
        rows.append(
            [
                f"`{name}`",
                ", ".join(entry["notebooks"]),
                f"{size:.1f}",
                f"{check['metric']}: {check['float32']:.4g} → {check['float16']:.4g}",
            ]
        )
    header = ["shipped", "notebooks", "MB", "its metric with float32 → float16 weights"]
    return markdown_table(header, rows)


def _timed_runs(context: Context) -> list[dict[str, Any]]:
    """The runs in ``results/test_command.json`` (:mod:`pclast_lite.testtime`); ``[]`` if none."""
    path = context.root / "results" / "test_command.json"
    return json.loads(path.read_text(encoding="utf-8"))["runs"] if path.is_file() else []


@block
def test_command(context: Context) -> str:
    """The timed runs of the test command on clean clones (``results/test_command.json``)."""
    runs = _timed_runs(context)
    if not runs:
        return "No run of the test command has been timed with `testtime` yet."
    rows = [
        [
            run["date"][:10],
            f"`{run['commit'][:8]}`",
            "beside a busy process" if run["busy"] else "alone",
            "passed" if run["status"] == 0 else f"failed ({run['failures'] + run['errors']:.0f})",
            f"{run['wall_seconds'] / 60:.1f}",
            f"{run['pytest_seconds'] / 60:.1f} ({run['tests']:.0f} tests)",
            f"{run['peak_rss_mb'] / 1024:.1f}",
        ]
        for run in runs[-6:]
    ]
    header = ["date", "commit", "machine", "result", "minutes in all", "pytest minutes", "peak GB"]
    return markdown_table(header, rows)


@block
def test_repeats(context: Context) -> str:
    """The clean-clone runs of the last timed commit: alone, in a row, and beside a busy process
    (the test command's repeatability, in minutes)."""
    runs = _timed_runs(context)
    if not runs:
        return "No run of the test command has been timed with `testtime` yet."
    commit = runs[-1]["commit"]
    mine = [run for run in runs if run["commit"] == commit]

    def minutes(group: list[dict[str, Any]]) -> str:
        passed = sum(run["status"] == 0 for run in group)
        times = " / ".join(f"{run['wall_seconds'] / 60:.1f}" for run in group)
        return f"{passed} of {len(group)} passed ({times} minutes)"

    alone = [run for run in mine if not run["busy"]]
    busy = [run for run in mine if run["busy"]]
    parts = [f"alone, in a row: {minutes(alone)}"] if alone else []
    parts += [f"beside a CPU-bound process: {minutes(busy)}"] if busy else []
    return f"Clean-clone runs of `{commit[:8]}`: " + "; ".join(parts) + "."


@block
def test_minutes(context: Context) -> str:
    """The last timed clean-clone run of the test command that passed alone, in minutes."""
    passed = [run for run in _timed_runs(context) if run["status"] == 0 and not run["busy"]]
    if not passed:
        return "not yet timed"
    return f"{passed[-1]['wall_seconds'] / 60:.0f} minutes"


@block
def record_checks(context: Context) -> str:
    """The committed records checked by training them again (``results/record_checks.json``)."""
    path = context.root / "results" / "record_checks.json"
    if not path.is_file():
        return "No committed record has been checked this way yet."
    rows = []
    for run_id, check in json.loads(path.read_text(encoding="utf-8"))["checks"].items():
        changed = ", ".join(
            f"{key} {format_value(then, '.4g')} → {format_value(now, '.4g')}"
            for key, (then, now) in check["changed_metrics"].items()
            if key in ("success_rate", "spl", "probe_rmse_px")
        )
        rounded = ", ".join(check.get("rounded_metrics", {}))
        verdict = f"differs ({changed or 'metrics'})"
        if check["metrics_identical"]:
            verdict = f"reproduced ({rounded} up to float rounding)" if rounded else "reproduced"
        host = check["versions"]
        rows.append(
            [
                f"`{run_id}`",
                verdict,
                f"{host['cpu']} ({host['cpu_capability']})",
                check["date"][:10],
            ]
        )
    return markdown_table(["record", "trained again here", "host of the check", "date"], rows)


# Benchmarks.


@block
def env_table(context: Context) -> str:
    """``bench env``: maze steps, the 500K dataset, ``env.step`` and renders per maze."""
    rows = [
        [
            row["maze"],
            f"{row['maze_steps_per_s'] / 1e3:.0f}k",
            f"{row['dataset_s']:.1f} s",
            f"{row['env_steps_per_s'] / 1e3:.0f}k",
            f"{row['renders_per_s'] / 1e6:.1f}M",
        ]
        for row in context.record("bench/env")["rows"]
    ]
    header = ["maze", "maze steps/s", "500K dataset", "`env.step`/s", "renders/s"]
    return markdown_table(header, rows)


@block
def threads_table(context: Context) -> str:
    """``bench threads``: milliseconds per unit with 1 or 2 threads, alone or loaded."""
    rows = context.record("bench/threads")["rows"]
    keys = [k for k in rows[0] if k != "workload"]
    header = ["workload"] + [
        f"{k.split('_')[0]} thread{'s' if k[0] != '1' else ''}, "
        + ("alone" if "alone" in k else "beside a busy process")
        for k in keys
    ]
    return markdown_table(
        header, [[row["workload"]] + [f"{row[k]:.0f}" for k in keys] for row in rows]
    )


@block
def bench_value(context: Context, name: str, workload: str) -> float:
    """The value of ``workload``'s row in ``results/bench/<name>.json``."""
    for row in context.record(f"bench/{name}")["rows"]:
        if row.get("workload") == workload or row.get("setting") == workload:
            return next(v for k, v in row.items() if k not in ("workload", "setting"))
    raise DocsError(f"results/bench/{name}.json has no row {workload!r}")
