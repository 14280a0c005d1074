"""The Table 1 sweep: every model-free baseline row × environment × seed, resumable and parallel.

The environments are the three mazes and the planar arm (``arm``, notebook 08's Sawyer-Reach
stand-in, whose baselines are :mod:`pclast_lite.baselines.arm`'s).

``python -m pclast_lite.sweep table1 --profile full --jobs 2`` runs the whole grid; options pick a
subset (``--methods``, ``--representations``, ``--rewards``, ``--mazes``, ``--seeds``) and
``python -m pclast_lite.sweep status`` summarises the records (done, failed, missing per row)
without loading or training anything. Each run trains one baseline, scores it with the harness
(same pairs, budget and success rule as the planners) and writes ``<run-id>.json`` atomically
into :func:`results_folder` (``results/table1/`` in the default profile).

* **Resumable**: a run whose record exists, succeeded and has the same configuration is skipped,
  so an interrupted sweep continues where it stopped; a changed setting reruns the run.
* **Failure isolation**: a run that raises writes a ``failed`` record with the traceback and the
  other runs go on; the next sweep retries it.
* **Parallel**: joblib workers, each single-threaded. The ``Parallel`` call takes its backend from
  the caller's ``joblib.parallel_config``, so the same sweep runs on a Ray cluster unchanged
  (README, "Running the sweep on several machines").

The record machinery (:func:`run_one`, :func:`load_record`, :func:`is_finished`,
:func:`run_sweep`, :func:`status`) serves any grid whose runs provide what :class:`Run` does:
``run_id``, ``row``, ``maze``, ``seed``, ``cost_rank``, ``folder(settings)``,
``record_config(settings, dataset_sha256)`` and ``execute(settings, dataset)``;
:mod:`pclast_lite.ablations` is the other one.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import traceback
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pclast_lite import arm_study
from pclast_lite.arm_data import ArmDataset
from pclast_lite.baselines.agent import Scorer, curve_pairs
from pclast_lite.baselines.arm import train_arm_baseline
from pclast_lite.baselines.cql import train_cql
from pclast_lite.baselines.features import PRETRAINED, representation_table
from pclast_lite.baselines.ppo import ppo_steps, train_ppo
from pclast_lite.baselines.rig import train_rig
from pclast_lite.baselines.vae import train_vae
from pclast_lite.config import PROFILES, Settings
from pclast_lite.data import TransitionDataset, get_dataset
from pclast_lite.device import one_thread, run_parallel
from pclast_lite.envs.maze import PRESETS
from pclast_lite.harness import evaluation_set
from pclast_lite.io import json_sha256, write_json
from pclast_lite.report import results_dir, versions
from pclast_lite.seeding import seed_everything
from pclast_lite.training import planning_model

SCHEMA_VERSION = 1
"""Version of the run-record layout; :func:`load_record` refuses any other."""

TABLE1_ROWS: dict[str, tuple[str, str, str]] = {
    "PPO (dense)": ("ppo", "image", "dense"),
    "PPO + ACRO (dense)": ("ppo", "acro", "dense"),
    "PPO + PCLaSt (dense)": ("ppo", "pclast", "dense"),
    "PPO (sparse)": ("ppo", "image", "sparse"),
    "PPO + ACRO (sparse)": ("ppo", "acro", "sparse"),
    "PPO + PCLaSt (sparse)": ("ppo", "pclast", "sparse"),
    "CQL (sparse)": ("cql", "image", "sparse"),
    "CQL + ACRO (sparse)": ("cql", "acro", "sparse"),
    "CQL + PCLaSt (sparse)": ("cql", "pclast", "sparse"),
    "RIG": ("rig", "vae", "none"),
    "RIG + ACRO": ("rig", "acro", "none"),
    "RIG + PCLaSt": ("rig", "pclast", "none"),
}
"""The model-free rows of paper Table 1: name -> (method, representation, reward)."""

# Longest runs first, so that the workers finish at about the same time.
_COST_RANK = {("ppo", "image"): 0, ("rig", "vae"): 1, ("rig", "acro"): 1, ("rig", "pclast"): 1}

RECORD_KEYS = (
    "schema_version",
    "run_id",
    "run",
    "profile",
    "status",
    "config",
    "seed",
    "versions",
    "metrics",
    "curve",
    "curve_unit",
    "seconds",
    "error",
    "sha256",
)
"""The keys every run record has."""


ARM = "arm"
"""The planar arm's name in the grid (a :class:`Run`'s ``maze``)."""

ENVIRONMENTS = (*sorted(PRESETS), ARM)
"""Where Table 1's runs train: the preset mazes and the arm."""


def check_maze_and_seed(maze: str, seed: int, accepted: tuple[str, ...] = tuple(PRESETS)) -> None:
    """Raise a ValueError unless ``maze`` is one of ``accepted`` (by default a preset maze's
    exact name) and ``seed`` a non-negative int (the fields every grid's runs share)."""
    if maze not in accepted:
        # Exact names only: "Hallway" would otherwise make a second record of the same run.
        raise ValueError(f"maze must be one of {sorted(accepted)}; got {maze!r}")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed must be a non-negative int; got {seed!r}")


@dataclass(frozen=True)
class Run:
    """One cell of the grid: a Table 1 row on one maze with one seed."""

    method: str
    """``ppo``, ``cql`` or ``rig``."""

    representation: str
    """``image``, ``acro``, ``pclast`` or (RIG only) ``vae``."""

    reward: str
    """``dense``, ``sparse`` or (RIG) ``none``."""

    maze: str
    """Where it trains: a preset maze (``hallway``, ``rooms``, ``spiral``) or :data:`ARM`."""

    seed: int
    """Seed of the baseline; the ACRO/PCLaSt representation is the model of the same seed."""

    def __post_init__(self) -> None:
        row = (self.method, self.representation, self.reward)
        if row not in TABLE1_ROWS.values():
            accepted = sorted(set(TABLE1_ROWS.values()))
            raise ValueError(
                f"(method, representation, reward) {row} is not a Table 1 row; accepted: {accepted}"
            )
        check_maze_and_seed(self.maze, self.seed, ENVIRONMENTS)

    @property
    def run_id(self) -> str:
        """File-name-safe identifier, e.g. ``ppo-pclast-dense-hallway-s0``."""
        return f"{self.method}-{self.representation}-{self.reward}-{self.maze}-s{self.seed}"

    @property
    def row(self) -> str:
        """The Table 1 row name."""
        return next(
            k
            for k, v in TABLE1_ROWS.items()
            if v == (self.method, self.representation, self.reward)
        )

    @property
    def cost_rank(self) -> int:
        """Smaller runs longer; the sweep starts the longest first."""
        return _COST_RANK.get((self.method, self.representation), 2)

    @staticmethod
    def folder(settings: Settings) -> Path:
        """Where this grid's records live (:func:`results_folder`)."""
        return results_folder(settings)

    def record_config(self, settings: Settings, dataset_sha256: str) -> dict[str, Any]:
        """What the run's result depends on (:func:`run_config`)."""
        return run_config(self, settings, dataset_sha256)

    def execute(
        self, settings: Settings, dataset: TransitionDataset | ArmDataset
    ) -> dict[str, Any]:
        """Train and score the run (:func:`execute`)."""
        return execute(self, settings, dataset)


def table1_runs(
    settings: Settings,
    methods: list[str] | None = None,
    representations: list[str] | None = None,
    rewards: list[str] | None = None,
    mazes: list[str] | None = None,
    seeds: list[int] | None = None,
) -> list[Run]:
    """The grid of ``settings``, optionally filtered: its mazes with its training seeds, and the
    arm (:data:`ARM`) with ``settings.arm.baseline_seeds``.

    A filter left at ``None`` keeps everything (``seeds`` then defaults per environment); an
    empty list selects nothing, which is an error.
    """
    chosen_mazes = list((*settings.eval.mazes, ARM) if mazes is None else mazes)

    def seeds_of(maze: str) -> tuple[int, ...]:
        if seeds is not None:
            return tuple(seeds)
        return settings.arm.baseline_seeds if maze == ARM else settings.eval.training_seeds

    runs = [
        Run(method, representation, reward, maze, seed)
        for method, representation, reward in TABLE1_ROWS.values()
        if (methods is None or method in methods)
        and (representations is None or representation in representations)
        and (rewards is None or reward in rewards)
        for maze in chosen_mazes
        for seed in seeds_of(maze)
    ]
    if not runs:
        raise ValueError("the filters select no run; see `python -m pclast_lite.sweep --help`")
    return runs


def results_folder(settings: Settings) -> Path:
    """Where the records of ``settings``' profile live: ``<results>/table1``."""
    return results_dir(settings) / "table1"


# Settings of EvalConfig that choose which runs make the grid, not what one run computes.
_GRID_FIELDS = ("training_seeds", "mazes")

# The ArmConfig fields an arm run reads: the walk, the representation model, the pairs.
_ARM_FIELDS = (
    "walk_transitions",
    "seed",
    "obstacles",
    "encoder",
    "train_steps",
    "batch_size",
    "pairs",
)


def run_config(run: Run, settings: Settings, dataset_sha256: str) -> dict[str, Any]:
    """Everything the result of ``run`` depends on, and nothing else.

    ``dataset_sha256`` is the checksum of the run's walk (``settings.planning_data``). A stored
    record with another configuration is stale and reruns. Settings the run does not read stay
    out, so that adding seeds or mazes to the grid, or changing the VAE, keeps the finished runs
    it does not affect.
    """
    method = {"ppo": settings.ppo, "cql": settings.cql, "rig": settings.rig}[run.method].to_dict()
    if run.representation != "vae":
        method = {k: v for k, v in method.items() if not k.startswith("vae_")}
    evaluation = settings.eval.to_dict()
    config: dict[str, Any] = {
        "method": method,
        "eval": {k: v for k, v in evaluation.items() if k not in _GRID_FIELDS},
        "data": settings.planning_data.to_dict(),
        "dataset_sha256": dataset_sha256,
    }
    if run.maze == ARM:
        arm = settings.arm.to_dict()
        config["data"] = {k: arm[k] for k in _ARM_FIELDS}
        if run.representation in PRETRAINED:
            config["representation_model"] = {"model": settings.model.to_dict()}
    elif run.representation in PRETRAINED:
        config["representation_model"] = {
            "model": settings.model.to_dict(),
            "train": settings.planning_train.to_dict(),
        }
    return config


def execute(
    run: Run, settings: Settings, dataset: TransitionDataset | ArmDataset
) -> dict[str, Any]:
    """Train and score ``run`` on its walk: metrics (the harness's summary) and learning curve."""
    if run.maze == ARM:
        return _execute_arm(run, settings, dataset)
    seed_everything(run.seed)
    maze = dataset.maze
    pairs, curve_set = evaluation_set(maze, settings.eval), curve_pairs(maze, settings.eval)
    extra: dict[str, Any] = {}
    if run.representation == "vae":
        table, extra["vae_losses"] = train_vae(dataset, settings.rig, run.seed)
    elif run.representation in PRETRAINED:
        model = planning_model(maze, run.seed, settings, dataset)
        table = representation_table(model, run.representation, maze)
    else:
        table = None
    if run.method == "ppo":
        config = settings.ppo
        policy, curve, extra["env_steps"] = train_ppo(
            maze, table, run.reward, ppo_steps(table, config), config, run.seed, curve_set
        )
        unit = "environment steps"
    elif run.method == "cql":
        policy, curve, extra["losses"] = train_cql(
            dataset, table, settings.cql, run.seed, curve_set
        )
        unit = "gradient steps"
    else:
        assert table is not None, "Run validation admits RIG only with a representation"
        policy, curve = train_rig(maze, table, settings.rig, run.seed, curve_set)
        extra["env_steps"] = settings.rig.env_steps
        unit = "environment steps"
    summary = Scorer(pairs)(policy)
    return {"metrics": {**summary, **extra}, "curve": curve.to_dict(), "curve_unit": unit}


def _execute_arm(run: Run, settings: Settings, dataset: ArmDataset) -> dict[str, Any]:
    policy, inputs, curve, extra = train_arm_baseline(
        run.method, run.representation, run.reward, dataset, settings, run.seed
    )
    pairs = arm_study.arm_pairs(dataset.arm, settings.arm, settings)
    summary = Scorer(pairs, inputs, arm_study.arm_env)(policy)
    unit = "gradient steps" if run.method == "cql" else "environment steps"
    return {"metrics": {**summary, **extra}, "curve": curve.to_dict(), "curve_unit": unit}


def run_walk(run: Any, settings: Settings) -> TransitionDataset | ArmDataset:
    """The walk ``run`` trains on: its maze's (``settings.planning_data``) or the arm's."""
    if run.maze == ARM:
        return arm_study.arm_dataset(settings.arm)
    return get_dataset(run.maze, settings.planning_data)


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


def _new_record(run: Any, profile: str) -> dict[str, Any]:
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


def run_one(run: Any, settings: Settings, folder: Path | None = None) -> dict[str, Any]:
    """Execute ``run`` (a :class:`Run` or another grid's run, see the module docstring) and
    write its record (``ok`` or ``failed``) atomically into ``folder`` (default: its grid's);
    return it.

    The run uses one torch thread wherever it executes, so that a record does not depend on
    whether it came from a worker or from this process. Its walk is loaded once and serves the
    configuration's checksum, the representation model and the learner.
    """
    folder = run.folder(settings) if folder is None else folder
    start = time.perf_counter()
    record = _new_record(run, settings.profile)
    try:
        with one_thread():
            dataset = run_walk(run, settings)
            record["config"] = run.record_config(settings, dataset.sha256)
            record.update(run.execute(settings, dataset))
        record["status"] = "ok"
    except Exception:  # one failed run must not stop the sweep
        record["status"] = "failed"
        record["error"] = traceback.format_exc()
    record["seconds"] = round(time.perf_counter() - start, 3)
    return _write_record(record, folder)


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def load_record(path: str | Path, run_type: type = Run) -> dict[str, Any]:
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
    for key in ("config", "metrics", "versions"):
        if not isinstance(record[key], dict):
            raise ValueError(f"{path}: {key} must be a JSON object; got {record[key]!r}")
    metrics = record["metrics"]
    scalars = [v for v in metrics.values() if not isinstance(v, dict | list)]
    success = metrics.get("success_rate")
    if not all(v is None or _is_number(v) for v in scalars) or (
        record["status"] == "ok" and not _is_number(success)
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
    return record


def is_finished(run: Any, settings: Settings, folder: Path, dataset_sha256: str) -> bool:
    """True when ``run`` has a valid ``ok`` record with its current configuration in ``folder``.

    ``dataset_sha256`` is the checksum of the run's walk, as for :func:`run_config`.
    """
    path = folder / f"{run.run_id}.json"
    if not path.is_file():
        return False
    try:
        record = load_record(path, type(run))
    except ValueError:
        return False
    # The file name alone proves nothing: a record copied or renamed from another run, or
    # written in another profile, is not this run's.
    same_run = record["run"] == asdict(run) and record["profile"] == settings.profile
    current = record["config"] == _jsonable(run.record_config(settings, dataset_sha256))
    return same_run and record["status"] == "ok" and current


def walk_checksums(runs: list[Any], settings: Settings) -> dict[str, str]:
    """The checksum of the walk of each maze (or the arm) of ``runs``, loading each walk once."""
    first = {run.maze: run for run in runs}
    return {name: run_walk(first[name], settings).sha256 for name in sorted(first)}


def run_sweep(
    runs: list[Any], settings: Settings, folder: Path | None = None, n_jobs: int = 1
) -> list[dict[str, Any]]:
    """Run every unfinished run of ``runs`` (``n_jobs`` workers); return all their records.

    A run that raises records ``failed`` by itself. If a worker process dies instead (out of
    memory, killed), the pool stops; every run it left without a fresh record then gets a
    ``failed`` record naming the cause, so the next call retries them like any failed run.
    """
    if not runs:
        return []
    folder = runs[0].folder(settings) if folder is None else folder
    checksums = walk_checksums(runs, settings)
    todo = [r for r in runs if not is_finished(r, settings, folder, checksums[r.maze])]
    todo.sort(key=lambda r: r.cost_rank)
    started = time.time()
    try:
        run_parallel(run_one, [(run, settings, folder) for run in todo], n_jobs)
    except Exception:
        error = traceback.format_exc()
        for run in todo:
            path = folder / f"{run.run_id}.json"
            if not path.is_file() or path.stat().st_mtime < started:
                record = _new_record(run, settings.profile)
                record.update(status="failed", seconds=0.0, error=f"the sweep stopped: {error}")
                _write_record(record, folder)
    return [load_record(folder / f"{run.run_id}.json", type(run)) for run in runs]


def status(runs: list[Any], folder: Path) -> dict[str, dict[str, int]]:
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


def _main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m pclast_lite.sweep",
        description=__doc__.split("\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("command", choices=("table1", "status"), help="run the grid, or count it")
    parser.add_argument("--profile", choices=PROFILES, default=None, help="default: PCLAST_PROFILE")
    parser.add_argument("--jobs", type=int, default=1, help="parallel worker processes")
    parser.add_argument("--methods", nargs="+", choices=("ppo", "cql", "rig"))
    parser.add_argument("--representations", nargs="+", choices=("image", "acro", "pclast", "vae"))
    parser.add_argument("--rewards", nargs="+", choices=("dense", "sparse", "none"))
    parser.add_argument("--mazes", nargs="+", choices=ENVIRONMENTS, help="mazes, or arm")
    parser.add_argument("--seeds", nargs="+", type=int)
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs must be at least 1; got {args.jobs}")
    settings = Settings.for_profile(args.profile)
    runs = table1_runs(
        settings, args.methods, args.representations, args.rewards, args.mazes, args.seeds
    )
    folder = results_folder(settings)
    if args.command == "status":
        print_status(status(runs, folder), folder)
        return 0
    return run_and_report(runs, settings, folder, args.jobs)


def run_and_report(runs: list[Any], settings: Settings, folder: Path, n_jobs: int) -> int:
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


if __name__ == "__main__":
    # Workers unpickle the runs and functions by module name; under `python -m` this file is
    # `__main__`, which a worker cannot import, so call the same code under its real name.
    from pclast_lite import sweep

    sys.exit(sweep._main())
