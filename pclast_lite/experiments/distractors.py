"""Why the distractors stay, measured (issue 34): ACRO's and PCLaSt's φ, trained on notebook 07's
exogenous-noise walk as today and with each remedy of :data:`VARIANTS`, probed for the agent and
the first distractor, with the norms of φ's first layer per pixel group
(:mod:`pclast_lite.experiments.first_layer`) at initialisation, during and after training.

``python -m pclast_lite.experiments.distractors run`` trains and measures every variant (of
``--variants``, for ``--seeds``) that has no current record; ``... status`` prints the records
without building anything. Each variant and seed writes ``<variant>-s<seed>.json`` atomically into
``results/07_distractors/`` (under ``results/<profile>/`` outside the full profile), with the
profile, seed, configuration, metrics, seconds, host facts and the checkpoint it used. A record
that exists, is valid, succeeded and has the current configuration is skipped, so an interrupted
study resumes; a failed variant records its traceback and the others go on.

The probes are notebook 07's (:func:`~pclast_lite.experiments.exo_study.probe_errors`: the agent
and the first distractor, against chance); ACRO is φ, PCLaSt ψ∘φ of the same model.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
import traceback
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pclast_lite.core.cache import describe_checkpoints, trace_checkpoints
from pclast_lite.core.config.representation import ProbeConfig
from pclast_lite.core.config.settings import PROFILES, Settings
from pclast_lite.core.config.studies import ExoConfig
from pclast_lite.core.device import one_thread
from pclast_lite.core.io import json_sha256, write_json
from pclast_lite.core.outputs import results_dir, versions
from pclast_lite.data.exo import ExoDataset, get_exo_dataset
from pclast_lite.experiments.exo_study import probe_errors
from pclast_lite.experiments.first_layer import (
    first_layer_norms,
    group_pixel_norms,
    norm_ratios,
    walk_groups,
)
from pclast_lite.representation.networks import PclastModel
from pclast_lite.representation.registry import inverse_model_configs, model_representation
from pclast_lite.representation.training import get_trained, initial_model

VARIANTS: dict[str, dict[str, Any]] = {
    "today": {},
    "weight-decay-1": {"encoder_weight_decay": 1.0},
    "weight-decay-3": {"encoder_weight_decay": 3.0},
    "weight-decay-10": {"encoder_weight_decay": 10.0},
    "group-lasso-1": {"group_lasso": 1.0},
    "group-lasso-3": {"group_lasso": 3.0},
    "group-lasso-10": {"group_lasso": 10.0},
    "vq-256": {"vq_codes": 256},
    "steps-5000": {"representation_steps": 5000},
}
"""The variants: changes to the profile's :class:`ExoConfig`, cheapest first.

* ``today``: notebook 07's training;
* ``weight-decay-λ``: AdamW's decay λ on φ; each step scales φ's weights by ``1 − lr · λ``
  (``10⁻³ λ``), so over 1500 steps a weight with no consistent gradient keeps e^{−1.5 λ} of
  itself;
* ``group-lasso-λ``: the proximal group lasso on the rows of φ's first layer; each step cuts
  every row's norm by ``lr · λ``, so an unsupported row (norm about 0.8 at initialisation) is
  zero after about 800 / λ steps;
* ``vq-256``: a vector-quantisation bottleneck of 256 codes after φ;
* ``steps-5000``: the main models' 5000 steps instead of 1500.
"""

REPRESENTATIONS = ("acro", "pclast")
"""The representations probed: φ and ψ∘φ of the same model."""

SCHEMA_VERSION = 1
"""Version of the record layout; :func:`load_record` refuses any other."""

RECORD_KEYS = (
    "schema_version",
    "run_id",
    "run",
    "profile",
    "seed",
    "status",
    "config",
    "metrics",
    "seconds",
    "versions",
    "checkpoints",
    "error",
    "sha256",
)
"""The keys every record has."""

FOLDER = "07_distractors"
"""The records' folder under the profile's ``results/``."""

VQ_STATES = 20_000
"""Walk states whose quantised latents are counted for ``vq_codes_used``."""


@dataclass(frozen=True)
class DistractorRun:
    """One variant of :data:`VARIANTS` with one training seed."""

    variant: str
    """A name of :data:`VARIANTS`."""

    seed: int = 0
    """Seed of the walk, the training and the probes' split (``ExoConfig.seed``)."""

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"variant must be one of {list(VARIANTS)}; got {self.variant!r}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise ValueError(f"seed must be a non-negative int; got {self.seed!r}")

    @property
    def run_id(self) -> str:
        """The record's file name without ``.json``."""
        return f"{self.variant}-s{self.seed}"

    def exo(self, settings: Settings) -> ExoConfig:
        """The profile's :class:`ExoConfig` with this seed and the variant's changes."""
        return dataclasses.replace(settings.exo, seed=self.seed, **VARIANTS[self.variant])


def results_folder(settings: Settings) -> Path:
    """``results/07_distractors/`` of ``settings``' profile."""
    return results_dir(settings) / FOLDER


def probe_config(settings: Settings, exo: ExoConfig) -> ProbeConfig:
    """Notebook 07's probe: the profile's :class:`ProbeConfig` with ``exo.probe_steps``."""
    return dataclasses.replace(settings.probe, steps=exo.probe_steps)


def walk_of(exo: ExoConfig) -> ExoDataset:
    """The noisy random walk every variant of ``exo``'s seed trains on (cached); the remedies do
    not change it."""
    return get_exo_dataset(exo.maze, "random", exo.walk_transitions, exo, exo.seed)


def run_config(run: DistractorRun, settings: Settings, dataset_sha256: str) -> dict[str, Any]:
    """Everything a run's result depends on: its ExoConfig, the model and training configs it
    gives, the probe and the walk's checksum."""
    exo = run.exo(settings)
    model_config, train_config = inverse_model_configs("acro", exo)
    return {
        "exo": exo.to_dict(),
        "model": model_config.to_dict(),
        "train": train_config.to_dict(),
        "probe": probe_config(settings, exo).to_dict(),
        "dataset_sha256": dataset_sha256,
    }


def _norm_log(log: list[dict[str, float]]) -> list[dict[str, Any]]:
    """The monitored norms of the training log: ``{"step", "pixel": {group: norm}}`` per entry."""
    prefix = "pixel_norm/"
    return [
        {
            "step": int(entry["step"]),
            "pixel": {k[len(prefix) :]: v for k, v in entry.items() if k.startswith(prefix)},
        }
        for entry in log
        if any(k.startswith(prefix) for k in entry)
    ]


def execute(run: DistractorRun, settings: Settings, walk: ExoDataset) -> dict[str, Any]:
    """Train (or load) the run's model and measure it: the probes of ACRO and PCLaSt, the
    first-layer norms per group at initialisation and trained, and their log during training."""
    exo = run.exo(settings)
    model_config, train_config = inverse_model_configs("acro", exo)
    groups = walk_groups(walk)
    initial, _ = initial_model(model_config, train_config.seed)
    before = first_layer_norms(initial.encoder, groups)

    def monitor(model: PclastModel) -> dict[str, float]:
        norms = group_pixel_norms(model.encoder, groups)
        return {f"pixel_norm/{name}": value for name, value in norms.items()}

    result = get_trained(walk, model_config, train_config, monitor=monitor)
    after = first_layer_norms(result.model.encoder, groups)
    start = time.perf_counter()
    config = probe_config(settings, exo)
    probes = {
        name: probe_errors(model_representation(name, result), walk, config)
        for name in REPRESENTATIONS
    }
    metrics: dict[str, Any] = {
        "probes": probes,
        "first_layer": {
            "initial": before,
            "trained": after,
            "trained_over_initial": norm_ratios(after, before),
        },
        "norm_log": _norm_log(result.log),
        "group_pixels": {name: len(pixels) for name, pixels in groups.items()},
        "training_seconds": result.seconds,
        "probe_seconds": time.perf_counter() - start,
    }
    if exo.vq_codes:
        states = np.arange(min(VQ_STATES, len(walk.states)))
        latents = model_representation("acro", result).features(walk.observation_index(states))
        metrics["vq_codes_used"] = len(np.unique(latents, axis=0))
    return metrics


def _checksum(record: dict[str, Any]) -> str:
    return json_sha256({k: v for k, v in record.items() if k != "sha256"})


def _write_record(record: dict[str, Any], folder: Path) -> dict[str, Any]:
    # Through JSON once, so that the checksum is of exactly what a reader will load.
    record = json.loads(json.dumps(record))
    record["sha256"] = _checksum(record)
    write_json(folder / f"{record['run_id']}.json", record)
    return record


def run_one(run: DistractorRun, settings: Settings, folder: Path | None = None) -> dict[str, Any]:
    """Execute ``run`` with one torch thread and write its record (``ok`` or ``failed``, with the
    traceback) atomically into ``folder`` (default: :func:`results_folder`); return it."""
    folder = results_folder(settings) if folder is None else folder
    start = time.perf_counter()
    record: dict[str, Any] = {
        "schema_version": SCHEMA_VERSION,
        "run_id": run.run_id,
        "run": asdict(run),
        "profile": settings.profile,
        "seed": run.seed,
        "config": {},
        "metrics": {},
        "error": None,
    }
    with one_thread(), trace_checkpoints() as used:
        record["versions"] = versions()  # the host facts as the run sees them (one thread)
        try:
            walk = walk_of(run.exo(settings))
            record["config"] = run_config(run, settings, walk.sha256)
            record["metrics"] = execute(run, settings, walk)
            record["status"] = "ok"
        except Exception:  # one failed variant must not stop the study
            record["status"] = "failed"
            record["error"] = traceback.format_exc()
    record["seconds"] = round(time.perf_counter() - start, 3)
    record["checkpoints"] = describe_checkpoints(used)
    return _write_record(record, folder)


def load_record(path: str | Path) -> dict[str, Any]:
    """Read and validate one record (schema version, keys, checksum, run, status)."""
    path = Path(path)
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{path} is not a readable JSON record: {error}") from error
    if not isinstance(record, dict) or record.get("schema_version") != SCHEMA_VERSION:
        raise ValueError(f"{path}: not a version-{SCHEMA_VERSION} record; delete it to rerun")
    missing = [k for k in RECORD_KEYS if k not in record]
    if missing:
        raise ValueError(f"{path} lacks the keys {missing}")
    if record["sha256"] != _checksum(record):
        raise ValueError(f"{path}: checksum mismatch; the record is corrupt or was edited")
    if record["status"] not in ("ok", "failed") or record["profile"] not in PROFILES:
        raise ValueError(f"{path}: bad status {record['status']!r} or profile")
    try:
        run = DistractorRun(**record["run"])
    except (TypeError, ValueError) as error:
        raise ValueError(f"{path}: the record's run is malformed ({error})") from error
    if record["run_id"] != run.run_id:
        raise ValueError(f"{path}: run_id {record['run_id']!r} is not its run's {run.run_id!r}")
    return record


def is_finished(run: DistractorRun, settings: Settings, folder: Path, dataset_sha256: str) -> bool:
    """True when ``run`` has a valid ``ok`` record of this profile and its current
    configuration in ``folder``."""
    path = folder / f"{run.run_id}.json"
    if not path.is_file():
        return False
    try:
        record = load_record(path)
    except ValueError:
        return False
    current = json.loads(json.dumps(run_config(run, settings, dataset_sha256)))
    same = record["run"] == asdict(run) and record["profile"] == settings.profile
    return same and record["status"] == "ok" and record["config"] == current


def run_study(
    runs: list[DistractorRun], settings: Settings, folder: Path | None = None
) -> list[dict[str, Any]]:
    """Run every unfinished run of ``runs`` in turn (one process, one thread), printing one line
    as each ends; return all their records."""
    if not isinstance(runs, list) or not all(isinstance(r, DistractorRun) for r in runs):
        raise TypeError(f"runs must be a list of DistractorRun; got {runs!r}")
    folder = results_folder(settings) if folder is None else folder
    records = []
    for run in runs:
        path = folder / f"{run.run_id}.json"
        if is_finished(run, settings, folder, walk_of(run.exo(settings)).sha256):
            records.append(load_record(path))
            print(f"{run.run_id}: current record kept", flush=True)
        else:
            records.append(run_one(run, settings, folder))
            record = records[-1]
            print(f"{run.run_id}: {record['status']} in {record['seconds']:.0f} s", flush=True)
    return records


def summary_rows(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per ok record: the variant, seed and its headline numbers."""
    rows = []
    for record in records:
        if record["status"] != "ok":
            continue
        probes, metrics = record["metrics"]["probes"], record["metrics"]
        row = {"variant": record["run"]["variant"], "seed": record["seed"]}
        for name in REPRESENTATIONS:
            row[f"{name}_distractor_px"] = probes[name]["distractor_px"]
            row[f"{name}_share"] = probes[name]["distractor_share_of_chance"]
            row[f"{name}_agent_px"] = probes[name]["agent_px"]
        row["training_s"] = metrics["training_seconds"]
        row["seconds"] = record["seconds"]
        rows.append(row)
    return rows


def print_status(runs: list[DistractorRun], folder: Path) -> None:
    """Print each run's record state and, for ``ok`` ones, the headline numbers."""
    print(f"records in {folder}")
    header = (
        f"{'run':22}{'status':>9}{'ACRO dis px':>13}{'/chance':>9}{'agent px':>10}"
        f"{'PCLaSt dis px':>15}{'/chance':>9}{'agent px':>10}{'train s':>9}"
    )
    print(header)
    for run in runs:
        path = folder / f"{run.run_id}.json"
        if not path.is_file():
            print(f"{run.run_id:22}{'missing':>9}")
            continue
        try:
            record = load_record(path)
        except ValueError:
            print(f"{run.run_id:22}{'invalid':>9}")
            continue
        rows = summary_rows([record])
        if not rows:
            print(f"{run.run_id:22}{record['status']:>9}")
            continue
        r = rows[0]
        print(
            f"{run.run_id:22}{'ok':>9}{r['acro_distractor_px']:13.2f}{r['acro_share']:9.2f}"
            f"{r['acro_agent_px']:10.2f}{r['pclast_distractor_px']:15.2f}{r['pclast_share']:9.2f}"
            f"{r['pclast_agent_px']:10.2f}{r['training_s']:9.0f}"
        )


def main(argv: list[str] | None = None, prog: str | None = None) -> int:
    """The command line: ``run`` or ``status``; usage errors exit 2, a failed run exits 1."""
    parser = argparse.ArgumentParser(
        prog=prog or "python -m pclast_lite.experiments.distractors",
        description="Train ACRO/PCLaSt on notebook 07's noisy walk as today and with each "
        "remedy for kept distractors; probe and measure φ's first layer per pixel group.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("command", choices=("run", "status"))
    parser.add_argument("--profile", choices=PROFILES, default=None, help="default: current")
    parser.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0])
    args = parser.parse_args(argv)
    for name in ("variants", "seeds"):
        values = getattr(args, name)
        if len(set(values)) != len(values):
            parser.error(f"--{name} lists a value twice: {values}")
    if any(seed < 0 for seed in args.seeds):
        parser.error(f"--seeds must be non-negative; got {args.seeds}")
    settings = Settings.for_profile(args.profile)
    runs = [DistractorRun(v, s) for s in args.seeds for v in args.variants]
    folder = results_folder(settings)
    if args.command == "status":
        print_status(runs, folder)
        return 0
    records = run_study(runs, settings, folder)
    print_status(runs, folder)
    failed = [r["run_id"] for r in records if r["status"] != "ok"]
    for run_id in failed:
        print(f"failed: {run_id}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
