"""The pretrained models shipped with the repository: list, pack and verify them.

The lessons' full-profile models live in ``pclast_lite/weights/`` (the cache's layout:
``<kind>/<name>-<key>.pt``) and are loaded instead of training whenever the requested
configuration is theirs (:func:`pclast_lite.core.cache.load_or_build`); ``PCLAST_PRETRAINED=off``
trains everything again. ``MANIFEST.json`` lists each shipped artifact: its files with their
SHA-256 and size, the notebooks that use it, and how far reduced precision moves its metric.

Weights are stored as float16 (half the bytes; they are cast back to float32 on load). Each
shipped record keeps the configuration, seed and training log of its checkpoint and adds the
digest of the float32 weights it was rounded from, the commit of the code and the host facts.

examples:
  python -m pclast_lite.pretrained list                 what is shipped, for which notebooks
  python -m pclast_lite.pretrained verify hallway-model retrain one from its seed and compare
  python -m pclast_lite.pretrained pack                 train what is missing and ship it
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

# Light imports only: `--help` and `list` must answer at once; torch and the library's stages
# are imported by the commands that need them.
from pclast_lite.core.cli import docstring_parser
from pclast_lite.core.io import write_json
from pclast_lite.experiments.shipped import Artifact, artifacts

MANIFEST_SCHEMA = 1
"""Version of ``MANIFEST.json``'s layout."""

SIZE_LIMIT = 60_000_000
"""Bytes the shipped files may take in all."""


def manifest_path() -> Path:
    """``pclast_lite/weights/MANIFEST.json``."""
    from pclast_lite.core.cache import shipped_dir

    return shipped_dir() / "MANIFEST.json"


def read_manifest(path: Path | None = None) -> dict[str, Any]:
    """The manifest (an empty one if nothing is shipped), its schema checked."""
    path = manifest_path() if path is None else path
    if not path.is_file():
        return {"schema_version": MANIFEST_SCHEMA, "artifacts": {}}
    manifest = json.loads(path.read_text(encoding="utf-8"))
    if manifest.get("schema_version") != MANIFEST_SCHEMA:
        raise ValueError(
            f"{path} has schema version {manifest.get('schema_version')!r}; "
            f"this pclast_lite reads {MANIFEST_SCHEMA}"
        )
    return manifest


def file_sha256(path: Path) -> str:
    """SHA-256 of a file's bytes."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _commit() -> str:
    """The code's commit (with ``+dirty`` when the tree has changes), or ``unknown``."""
    root = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--", "pclast_lite"],
            cwd=root,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


def _raw(path: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """A checkpoint's record and state, its weights checked against the recorded digest."""
    import torch

    from pclast_lite.core.cache import weights_sha256

    payload = torch.load(path, map_location="cpu", weights_only=True)
    record, state = json.loads(payload["meta"]), payload["state_dict"]
    if weights_sha256(state) != record["weights_sha256"]:
        raise ValueError(f"{path}: checksum mismatch; the weights are corrupt or were edited")
    return record, state


def half_state(state: dict[str, Any]) -> dict[str, Any]:
    """``state`` with its float32 tensors rounded to float16 (others kept as they are); a tensor
    that float16 cannot hold (a value beyond its range) stays float32."""
    import torch

    rounded = {}
    for name, tensor in state.items():
        half = tensor.half() if tensor.dtype == torch.float32 else tensor
        rounded[name] = half if bool(torch.isfinite(half).all()) else tensor
    return rounded


def ship_file(cache_file: Path) -> Path:
    """Round the cache checkpoint ``cache_file`` to float16 and write it where it is shipped."""
    from pclast_lite.core.cache import shipped_path, write_checkpoint
    from pclast_lite.core.outputs import versions

    record, state = _raw(cache_file)
    body = {k: v for k, v in record.items() if k not in ("weights_sha256", "record_sha256")}
    body["shipped"] = {
        "precision": "float16",
        "trained_weights_sha256": record["weights_sha256"],
        "commit": _commit(),
        "versions": versions(),
    }
    return write_checkpoint(shipped_path(cache_file), body, half_state(state))


def pack(chosen: list[Artifact], manifest: Path | None = None) -> dict[str, Any]:
    """Build each artifact (from the cache where it is there), ship its new files and record it.

    Artifacts are packed in order with the shipped ones in use, so refits are fitted on the
    rounded model they will be used with. Returns the updated manifest.
    """
    from pclast_lite.core.cache import exclusive, shipped_dir, trace_checkpoints

    path = manifest_path() if manifest is None else manifest
    for artifact in chosen:
        with trace_checkpoints() as found:
            built = artifact.build()
        new = [cache for cache, how in found if how != "shipped"]
        if not new:
            continue
        exact = artifact.metric(built)
        shipped = [ship_file(cache) for cache in new]
        rounded = artifact.metric(artifact.build())
        entry = {
            "notebooks": list(artifact.notebooks),
            "files": {
                str(file.relative_to(shipped_dir())): {
                    "sha256": file_sha256(file),
                    "bytes": file.stat().st_size,
                }
                for file in shipped
            },
            "precision_check": {
                "metric": artifact.metric_name,
                "float32": exact,
                "float16": rounded,
            },
        }
        with exclusive(path):  # packs of other artifacts may run at the same time
            record = read_manifest(path)
            record["artifacts"][artifact.name] = entry
            order = list(artifacts())
            record["artifacts"] = dict(
                sorted(record["artifacts"].items(), key=lambda item: _rank(order, item[0]))
            )
            write_json(path, record)
    record = read_manifest(path)
    total = shipped_bytes(record)
    if total > SIZE_LIMIT:
        raise ValueError(f"the shipped files take {total:,} bytes; the limit is {SIZE_LIMIT:,}")
    return record


def _rank(order: list[str], name: str) -> int:
    return order.index(name) if name in order else len(order)


def shipped_bytes(manifest: dict[str, Any]) -> int:
    """The bytes of every file the manifest lists."""
    return sum(f["bytes"] for a in manifest["artifacts"].values() for f in a["files"].values())


def verify(chosen: list[Artifact], manifest: Path | None = None) -> list[dict[str, Any]]:
    """Retrain each artifact's files from its seed (in a scratch cache, its inputs shipped) and
    compare the float32 weights with the digest they were shipped from.

    Returns one row per file: whether the weights match bit for bit, the last logged metrics of
    both trainings, and the host facts in which this host differs from the one that packed it.
    """
    from pclast_lite.core.cache import scratch_cache, shipped_dir, trace_checkpoints
    from pclast_lite.core.outputs import versions

    record = read_manifest(manifest)
    rows = []
    for artifact in chosen:
        if artifact.name not in record["artifacts"]:
            raise ValueError(f"{artifact.name!r} is not shipped; `pack` it first")
        files = set(record["artifacts"][artifact.name]["files"])
        with scratch_cache(), trace_checkpoints(frozenset(Path(f).name for f in files)) as found:
            artifact.build()
            rebuilt = {
                str(Path(cache.parent.name) / cache.name): _raw(cache)
                for cache, how in found
                if how == "built"
            }
        for name in sorted(files):
            shipped, _ = _raw(shipped_dir() / name)
            if name not in rebuilt:
                raise ValueError(f"building {artifact.name!r} did not rebuild {name}")
            fresh = rebuilt[name][0]["weights_sha256"]
            here = versions()
            rows.append(
                {
                    "artifact": artifact.name,
                    "file": name,
                    "identical": fresh == shipped["shipped"]["trained_weights_sha256"],
                    "shipped_log": shipped["log"][-1],
                    "rebuilt_log": rebuilt[name][0]["log"][-1],
                    "host_differences": {
                        key: (value, here.get(key))
                        for key, value in shipped["shipped"]["versions"].items()
                        if here.get(key) != value
                    },
                }
            )
    return rows


def _print_list(manifest: dict[str, Any]) -> None:
    known = artifacts()
    print(f"{'artifact':22} {'notebooks':22} {'MB':>6}  float32 -> float16")
    for name in known:
        entry = manifest["artifacts"].get(name)
        if entry is None:
            print(f"{name:22} {'(not shipped)':22}")
            continue
        size = sum(f["bytes"] for f in entry["files"].values()) / 1e6
        check = entry["precision_check"]
        print(
            f"{name:22} {' '.join(entry['notebooks']):22} {size:6.1f}  "
            f"{check['float32']:.4g} -> {check['float16']:.4g} ({check['metric']})"
        )
    print(f"in all {shipped_bytes(manifest) / 1e6:.1f} MB of at most {SIZE_LIMIT / 1e6:.0f} MB")


def main(argv: list[str] | None = None, prog: str = "python -m pclast_lite.pretrained") -> int:
    """Command-line entry point: ``list``, ``pack [NAME ...]`` or ``verify [NAME ...]``."""
    parser = docstring_parser(__doc__, prog)
    parser.add_argument("command", choices=["list", "pack", "verify"])
    parser.add_argument(
        "names", nargs="*", help="artifacts (default: all; for verify, all that are shipped)"
    )
    args = parser.parse_args(argv)
    known = artifacts()
    unknown = [n for n in args.names if n not in known]
    if unknown or len(set(args.names)) != len(args.names):
        what = f"unknown artifacts {unknown}" if unknown else "an artifact named twice"
        parser.error(f"{what}; choose from {list(known)}")
    if args.command == "list":
        if args.names:
            parser.error("list takes no artifact names")
        _print_list(read_manifest())
        return 0
    if args.command == "pack":
        _print_list(pack([known[n] for n in (args.names or known)]))
        return 0
    shipped = read_manifest()["artifacts"]
    rows = verify([known[n] for n in (args.names or [n for n in known if n in shipped])])
    for row in rows:
        verdict = "identical" if row["identical"] else "DIFFERENT"
        print(f"{row['file']}: {verdict} weights")
        for key in sorted(set(row["shipped_log"]) & set(row["rebuilt_log"]) - {"seconds"}):
            shipped, rebuilt = row["shipped_log"][key], row["rebuilt_log"][key]
            print(f"  {key:16} shipped {shipped:.6g}  rebuilt {rebuilt:.6g}")
        for key, (then, now) in row["host_differences"].items():
            print(f"  host: {key} was {then!r}, here {now!r}")
    return 0 if all(row["identical"] for row in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
