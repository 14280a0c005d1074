"""The resumable grid runner: any grid of :class:`RunSpec` runs, with validated records.

A grid is a list of runs, each a frozen dataclass that implements :class:`RunSpec`: Table 1's
baselines (:mod:`pclast_lite.experiments.table1`) and the ablations
(:mod:`pclast_lite.experiments.ablations`) are the two. :func:`run_sweep` runs the unfinished
ones and writes one ``<run-id>.json`` record per run into the grid's folder:

* **Resumable**: a run whose record exists, succeeded and has the same configuration is skipped,
  so an interrupted sweep continues where it stopped; a changed setting reruns the run.
* **Failure isolation**: a run that raises writes a ``failed`` record with the traceback and the
  other runs go on; the next sweep retries it.
* **Provenance**: a record carries the host facts (``versions``) and every checkpoint the run
  used (``checkpoints``: its file, whether it was shipped, cached or trained, and the digest of
  its weights), so two records that disagree can be traced to their models and hosts.
* **Parallel**: joblib workers, each single-threaded. The ``Parallel`` call takes its backend from
  the caller's ``joblib.parallel_config``, so the same sweep runs on a Ray cluster unchanged
  (README, "Running the sweep on several machines").
"""

from __future__ import annotations

import dataclasses
import json
import time
import traceback
from dataclasses import asdict
from pathlib import Path
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from pclast_lite.core.cache import (
    describe_checkpoints,
    exclusive,
    stale_checkpoints,
    trace_checkpoints,
)
from pclast_lite.core.config.settings import PROFILES, Settings
from pclast_lite.core.device import one_thread, run_parallel
from pclast_lite.core.io import json_sha256, write_json
from pclast_lite.core.outputs import versions
from pclast_lite.envs.maze import PRESETS

SCHEMA_VERSION = 1
"""Version of the run-record layout; :func:`load_record` refuses any other."""

RECORD_KEYS = tuple(
    "schema_version run_id run profile status config seed versions metrics curve curve_unit "
    "seconds error sha256".split()
)
"""The keys every run record has."""


class Walk(Protocol):
    """What a run trains on: any dataset with a checksum (a maze's, the arm's, the exo walks)."""

    @property
    def sha256(self) -> str:
        """SHA-256 of the walk's arrays."""
        ...


@runtime_checkable
class RunSpec(Protocol):
    """One cell of a grid, as the runner sees it; implementations are frozen dataclasses, so that
    ``dataclasses.asdict(run)`` is the run's identity in its record."""

    headline_metric: ClassVar[str]
    """The metric every ``ok`` record of the grid holds as a number at the top of its
    ``metrics`` (``success_rate`` for the planning grids); :func:`load_record` checks it."""

    seed: int
    """The run's seed."""

    @property
    def run_id(self) -> str:
        """File-name-safe identifier, unique in the grid's folder."""
        ...

    @property
    def row(self) -> str:
        """The row of the grid's table the run belongs to (:func:`~.grid_report.status` counts
        by it)."""
        ...

    @property
    def walk_key(self) -> str:
        """Runs with the same key train on the same walk (the runner loads it once)."""
        ...

    @property
    def cost_rank(self) -> int:
        """Smaller runs longer; the sweep starts the longest first."""
        ...

    def folder(self, settings: Settings) -> Path:
        """Where the grid's records live."""
        ...

    def walk(self, settings: Settings) -> Walk:
        """The walk the run trains on (loaded or collected, cached)."""
        ...

    def record_config(self, settings: Settings, dataset_sha256: str) -> dict[str, Any]:
        """Everything the run's result depends on, and nothing else."""
        ...

    def execute(self, settings: Settings, dataset: Any) -> dict[str, Any]:
        """Train and score the run: its ``metrics`` (and ``curve``, ``curve_unit`` if any)."""
        ...


def check_runs(runs: Any) -> list[RunSpec]:
    """``runs`` as a list after checking that each is a :class:`RunSpec` dataclass; a clear
    ``TypeError`` otherwise."""
    if isinstance(runs, str | bytes) or not hasattr(runs, "__iter__"):
        raise TypeError(f"runs must be a list of RunSpec runs; got {type(runs).__name__}")
    runs = list(runs)
    for run in runs:
        if not isinstance(run, RunSpec) or not dataclasses.is_dataclass(run):
            raise TypeError(
                "each run must be a frozen dataclass implementing RunSpec (table1.Run, "
                f"ablations.AblationRun, ...); got {type(run).__name__} {run!r}"
            )
    return runs


def check_maze_and_seed(maze: str, seed: int, accepted: tuple[str, ...] = tuple(PRESETS)) -> None:
    """Raise a ValueError unless ``maze`` is one of ``accepted`` (by default a preset maze's
    exact name) and ``seed`` a non-negative int (the fields every grid's runs share)."""
    if maze not in accepted:
        # Exact names only: "Hallway" would otherwise make a second record of the same run.
        raise ValueError(f"maze must be one of {sorted(accepted)}; got {maze!r}")
    check_seed(seed)


def check_seed(seed: int) -> None:
    """Raise a ValueError unless ``seed`` is a non-negative int (every grid run's seed)."""
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed must be a non-negative int; got {seed!r}")


def _checksum(record: dict[str, Any]) -> str:
    return json_sha256({k: v for k, v in record.items() if k != "sha256"})


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def _new_record(run: RunSpec, profile: str) -> dict[str, Any]:
    return {
        "schema_version": SCHEMA_VERSION,
        "run_id": run.run_id,
        "run": asdict(run),
        "profile": profile,
        "seed": run.seed,
        "versions": versions(),
        "config": {},
        "metrics": {},
        "curve": {"steps": [], "success_rate": []},
        "curve_unit": "",
        "error": None,
    }


def _write_record(record: dict[str, Any], folder: Path) -> dict[str, Any]:
    record = _jsonable(record)
    record["sha256"] = _checksum(record)
    write_json(folder / f"{record['run_id']}.json", record)
    return record


def run_one(run: RunSpec, settings: Settings, folder: Path | None = None) -> dict[str, Any]:
    """Execute ``run`` (a :class:`Run` or another grid's run, see the module docstring) and
    write its record (``ok`` or ``failed``) atomically into ``folder`` (default: its grid's);
    return it.

    The run uses one torch thread wherever it executes, so that a record does not depend on
    whether it came from a worker or from this process. Its walk is loaded once and serves the
    configuration's checksum, the representation model and the learner.
    """
    folder = run.folder(settings) if folder is None else folder
    start = time.perf_counter()
    with one_thread(), trace_checkpoints() as used:
        record = _new_record(run, settings.profile)  # its host facts as the run sees them
        try:
            dataset = run.walk(settings)
            record["config"] = run.record_config(settings, dataset.sha256)
            record.update(run.execute(settings, dataset))
            record["status"] = "ok"
        except Exception:  # one failed run must not stop the sweep
            record["status"] = "failed"
            record["error"] = traceback.format_exc()
    record["seconds"] = round(time.perf_counter() - start, 3)
    record["checkpoints"] = describe_checkpoints(used)
    return _write_record(record, folder)


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def load_record(path: str | Path, run_type: type[RunSpec]) -> dict[str, Any]:
    """Read and validate one run record (schema version, keys, checksum) of ``run_type``'s
    grid."""
    path = Path(path)
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{path} is not a readable JSON run record: {error}") from error
    if not isinstance(record, dict):
        raise ValueError(f"{path}: a run record must be a JSON object")
    if record.get("schema_version") != SCHEMA_VERSION:
        raise ValueError(
            f"{path} has schema version {record.get('schema_version')!r}; this pclast_lite reads "
            f"version {SCHEMA_VERSION}. Delete it to rerun the run."
        )
    missing = [k for k in RECORD_KEYS if k not in record]
    if missing:
        raise ValueError(f"{path} lacks the keys {missing}")
    if record["sha256"] != _checksum(record):
        raise ValueError(f"{path}: checksum mismatch; the record is corrupt or was edited")
    if record["status"] not in ("ok", "failed"):
        raise ValueError(f"{path}: status must be 'ok' or 'failed'; got {record['status']!r}")
    try:
        run = run_type(**record["run"])
    except (TypeError, ValueError) as error:
        raise ValueError(f"{path}: the record's run is malformed ({error})") from error
    if (record["run_id"], record["seed"]) != (run.run_id, run.seed):
        raise ValueError(
            f"{path}: run_id {record['run_id']!r} and seed {record['seed']!r} disagree with its "
            f"run {run.run_id!r}"
        )
    if record["profile"] not in PROFILES:
        raise ValueError(f"{path}: profile must be one of {PROFILES}; got {record['profile']!r}")
    _check_results(path, record, run_type.headline_metric)
    return record


def _check_results(path: Path, record: dict[str, Any], headline: str) -> None:
    """Raise a ValueError naming ``path`` unless the record's results are well formed (an
    ``ok`` record's ``metrics`` hold ``headline`` as a number)."""
    for key in ("config", "metrics", "versions"):
        if not isinstance(record[key], dict):
            raise ValueError(f"{path}: {key} must be a JSON object; got {record[key]!r}")
    metrics = record["metrics"]
    scalars = [v for v in metrics.values() if not isinstance(v, dict | list)]
    if not all(v is None or _is_number(v) for v in scalars) or (
        record["status"] == "ok" and not _is_number(metrics.get(headline))
    ):
        raise ValueError(f"{path}: metrics must map names to numbers; got {metrics!r}")
    if not _is_number(record["seconds"]) or record["seconds"] < 0:
        raise ValueError(f"{path}: seconds must be a non-negative number")
    curve = record["curve"]
    lists = [curve.get(k) for k in ("steps", "success_rate")] if isinstance(curve, dict) else []
    if (
        len(lists) != 2
        or not all(isinstance(v, list) for v in lists)
        or len(lists[0]) != len(lists[1])
    ):
        raise ValueError(f"{path}: the curve needs equally long 'steps' and 'success_rate' lists")


def is_finished(run: RunSpec, settings: Settings, folder: Path, dataset_sha256: str) -> bool:
    """True when ``run`` has a valid ``ok`` record with its current configuration in ``folder``,
    made with the weights that the cache (or the shipped set) holds now for every checkpoint it
    lists (:func:`~pclast_lite.core.cache.stale_checkpoints`).

    ``dataset_sha256`` is the checksum of the run's walk, as for :func:`run_config`.
    """
    return _current_record(run, settings, folder, dataset_sha256) is not None


def _current_record(
    run: RunSpec, settings: Settings, folder: Path, dataset_sha256: str | None
) -> dict[str, Any] | None:
    """:func:`is_finished`'s record, or None; a ``dataset_sha256`` of None takes the walk's
    checksum from the record itself."""
    path = folder / f"{run.run_id}.json"
    if not path.is_file():
        return None
    try:
        record = load_record(path, type(run))
    except ValueError:
        return None
    # The file name alone proves nothing: a record copied or renamed from another run, or
    # written in another profile, is not this run's.
    same_run = record["run"] == asdict(run) and record["profile"] == settings.profile
    if not same_run or record["status"] != "ok":
        return None
    if dataset_sha256 is None:
        dataset_sha256 = record["config"].get("dataset_sha256", "")
    current = record["config"] == _jsonable(run.record_config(settings, dataset_sha256))
    # The configuration names what was trained, not the weights: a model trained again (another
    # host, changed code) or replaced by a shipped one makes the record stale.
    fresh = not stale_checkpoints(record.get("checkpoints", []))
    return record if current and fresh else None


def walk_checksums(runs: list[RunSpec], settings: Settings) -> dict[str, str]:
    """The checksum of the walk of each :attr:`RunSpec.walk_key` of ``runs``, loading each walk
    once."""
    first = {run.walk_key: run for run in runs}
    return {key: first[key].walk(settings).sha256 for key in sorted(first)}


def _claim_and_run(
    run: RunSpec, settings: Settings, folder: Path, dataset_sha256: str, wait: bool = True
) -> bool:
    """:func:`run_one`, unless another process finished ``run`` while this sweep waited for it:
    two notebooks' sweeps that share a run (04's and 05's planner rows, on two test workers)
    then compute it once, the second reading the first one's record. With ``wait=False`` a run
    that another process holds is left alone: the result is whether this call dealt with it."""
    with exclusive(folder / f"{run.run_id}.json", wait=wait) as held:
        if held and not is_finished(run, settings, folder, dataset_sha256):
            run_one(run, settings, folder)
    return held


def run_sweep(
    runs: list[RunSpec], settings: Settings, folder: Path | None = None, n_jobs: int = 1
) -> list[dict[str, Any]]:
    """Run every unfinished run of ``runs`` (``n_jobs`` workers); return all their records.

    A run that raises records ``failed`` by itself. If a worker process dies instead (out of
    memory, killed), the pool stops; every run it left without a fresh record then gets a
    ``failed`` record naming the cause, so the next call retries them like any failed run.
    """
    runs = check_runs(runs)
    if not runs:
        return []
    folder = runs[0].folder(settings) if folder is None else folder
    checksums = walk_checksums(runs, settings)
    todo = [r for r in runs if not is_finished(r, settings, folder, checksums[r.walk_key])]
    todo.sort(key=lambda r: r.cost_rank)
    started = time.time()
    try:
        calls = [(run, settings, folder, checksums[run.walk_key]) for run in todo]
        # Runs that another process is computing come last, so that two sweeps over the same
        # runs share them instead of one waiting for each run the other holds.
        held = run_parallel(_claim_and_run, [(*call, False) for call in calls], n_jobs)
        busy = [call for call, done in zip(calls, held, strict=True) if not done]
        run_parallel(_claim_and_run, busy, n_jobs)
    except Exception:
        error = traceback.format_exc()
        for run in todo:
            path = folder / f"{run.run_id}.json"
            if not path.is_file() or path.stat().st_mtime < started:
                record = _new_record(run, settings.profile)
                record.update(status="failed", seconds=0.0, error=f"the sweep stopped: {error}")
                _write_record(record, folder)
    return [load_record(folder / f"{run.run_id}.json", type(run)) for run in runs]


def ok_records(
    runs: list[RunSpec], settings: Settings, n_jobs: int = 1, rebuild_walks: bool = True
) -> list[dict[str, Any]]:
    """:func:`run_sweep`'s records of ``runs``, in their order, after checking that every one is
    ``ok``: a failed run is a ``RuntimeError`` naming it (its record says why).

    ``rebuild_walks=False`` first takes every record that is current in all but the walk's
    checksum, which it reads from the record instead of collecting the walk again: for grids
    whose walks take minutes to collect (notebook 07's expert datasets). A walk is a seeded
    function of the configuration the record is compared on; ``verify`` rebuilds it. Only the
    runs left without such a record go through :func:`run_sweep`.
    """
    runs = check_runs(runs)
    found: dict[str, dict[str, Any]] = {}
    if not rebuild_walks and runs:
        folder = runs[0].folder(settings)
        for run in runs:
            record = _current_record(run, settings, folder, None)
            if record is not None:
                found[run.run_id] = record
    todo = [run for run in runs if run.run_id not in found]
    found.update((r["run_id"], r) for r in run_sweep(todo, settings, n_jobs=n_jobs))
    records = [found[run.run_id] for run in runs]
    failed = [r["run_id"] for r in records if r["status"] != "ok"]
    if failed:
        raise RuntimeError(f"runs failed (their records say why): {failed}")
    return records


def read_record(run: RunSpec, settings: Settings) -> dict[str, Any]:
    """The validated record of ``run`` in its grid's folder for ``settings``' profile."""
    return load_record(run.folder(settings) / f"{run.run_id}.json", type(run))
