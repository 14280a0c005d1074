"""The cache: where datasets and checkpoints live, and checkpoint files (tensors and one JSON
record, checksummed, validated, and built once).

Everything cached lives under :func:`cache_dir`, one folder per kind (``datasets``, ``models``,
``refined``, ...), named after what made it (:func:`checkpoint_path`).

A checkpoint is one ``.pt`` file holding only tensors and a JSON string, read with
``torch.load(weights_only=True)`` (no pickled code). The record has a schema version, the
SHA-256 of the weights and a SHA-256 of the whole record, so that edited weights, an edited loss
log or an edited configuration are all refused. :func:`load_or_build` caches anything expensive
under such a file and lets concurrent processes build it once.

Shipped checkpoints: the repository carries the full-profile models the lessons use under
``pclast_lite/weights/`` (:func:`shipped_dir`), named exactly as in the cache. Where one
matches the requested checkpoint's name (its kind, name and configuration key) and its record
matches the request, :func:`load_or_build` loads it instead of the cache; ``PCLAST_PRETRAINED=off``
turns this off, so that everything is trained (or read from the cache) again. The shipped files
are validated like any other (a damaged one is an error, never skipped or replaced); the
``pclast_lite.pretrained`` tool packs and verifies them.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path
from typing import Any, TypeVar

import torch

from pclast_lite.core.device import DEVICE
from pclast_lite.core.environ import environment
from pclast_lite.core.io import atomic_write, json_sha256

T = TypeVar("T")

State = dict[str, torch.Tensor]


def cache_dir() -> Path:
    """Where everything is cached: ``PCLAST_CACHE_DIR`` or ``~/.cache/pclast_lite``."""
    return Path(os.environ.get("PCLAST_CACHE_DIR", Path.home() / ".cache" / "pclast_lite"))


def checkpoint_path(kind: str, name: str, key: Any, root: Path | None = None) -> Path:
    """The checkpoint of ``kind`` named ``name`` and keyed by the JSON value ``key`` (its
    configuration): ``<cache>/<kind>/<name>-<first 16 hex digits of key's SHA-256>.pt``."""
    return (root or cache_dir()) / kind / f"{name}-{json_sha256(key)[:16]}.pt"


def shipped_dir() -> Path:
    """The folder of the shipped checkpoints: ``pclast_lite/weights/<kind>/<file>``."""
    return Path(__file__).resolve().parents[1] / "weights"


PRETRAINED_SWITCH = "PCLAST_PRETRAINED"
"""The environment variable that turns the shipped checkpoints off (``off``) or on (``on``, the
default when it is unset or empty)."""


def pretrained_enabled() -> bool:
    """Whether :func:`load_or_build` may load a shipped checkpoint (``PCLAST_PRETRAINED``)."""
    value = os.environ.get(PRETRAINED_SWITCH, "").strip().lower() or "on"
    if value not in ("on", "off"):
        raise ValueError(f"{PRETRAINED_SWITCH} must be 'on' or 'off'; got {value!r}")
    return value == "on"


@contextmanager
def scratch_cache(pretrained: bool = True) -> Iterator[Path]:
    """Within the block, an empty temporary cache (``PCLAST_CACHE_DIR``) that shares the real
    cache's datasets (walks are inputs, not what a check retrains, and collecting one again costs
    minutes); ``pretrained=False`` also turns the shipped checkpoints off, so that every model is
    trained again. Both variables are restored afterwards."""
    datasets = cache_dir() / "datasets"
    datasets.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="pclast-scratch-") as folder:
        (Path(folder) / "datasets").symlink_to(datasets.resolve(), target_is_directory=True)
        values = {"PCLAST_CACHE_DIR": folder, **({} if pretrained else {PRETRAINED_SWITCH: "off"})}
        with environment(values):
            yield Path(folder)


def shipped_path(path: Path) -> Path:
    """Where the shipped counterpart of the cache file ``path`` would be (it may not exist)."""
    return shipped_dir() / path.parent.name / path.name


_TRACE: ContextVar[list[tuple[Path, str]] | None] = ContextVar("pclast_trace", default=None)
_BYPASS: ContextVar[frozenset[str]] = ContextVar("pclast_bypass", default=frozenset())


@contextmanager
def trace_checkpoints(bypass: frozenset[str] = frozenset()) -> Iterator[list[tuple[Path, str]]]:
    """Within the block, list every checkpoint :func:`load_or_build` returns, as ``(cache path,
    how)`` with ``how`` one of ``shipped``, ``cache`` and ``built``; shipped files whose names are
    in ``bypass`` are not used (the tool that verifies them rebuilds each in turn)."""
    found: list[tuple[Path, str]] = []
    trace_token, bypass_token = _TRACE.set(found), _BYPASS.set(bypass)
    try:
        yield found
    finally:
        _TRACE.reset(trace_token)
        _BYPASS.reset(bypass_token)


def describe_checkpoints(found: list[tuple[Path, str]]) -> list[dict[str, str]]:
    """What :func:`trace_checkpoints` saw, for a record: each checkpoint once, as its file
    (``<kind>/<name>``), where it came from and the digest of the weights it holds."""
    described: dict[str, dict[str, str]] = {}
    for path, how in found:
        used = shipped_path(path) if how == "shipped" else path
        name = f"{path.parent.name}/{path.name}"
        if name not in described:
            described[name] = {
                "file": name,
                "source": how,
                "weights_sha256": _meta(used)["weights_sha256"],
            }
    return list(described.values())


_METAS: dict[tuple[str, int, int], dict[str, Any]] = {}


def _meta(path: Path) -> dict[str, Any]:
    """A checkpoint's record, read once per file version (a sweep's status asks for each
    record's checkpoints, and a model file is 20 MB)."""
    stat = path.stat()
    key = (str(path), stat.st_mtime_ns, stat.st_size)
    if key not in _METAS:
        payload = torch.load(path, map_location="cpu", weights_only=True)
        _METAS[key] = json.loads(payload["meta"])
    return _METAS[key]


def _digests_now(name: str) -> set[str] | None:
    """The weight digests of the checkpoint ``<kind>/<file>`` that :func:`load_or_build` returns
    now (a shipped file's also names the float32 weights it was rounded from), ``None`` if there
    is none yet, or ``set()`` if it cannot be read."""
    kind, _, file = name.partition("/")
    path = cache_dir() / kind / file
    shipped = shipped_path(path)
    found = shipped if pretrained_enabled() and shipped.is_file() else path
    if not found.is_file():
        return None
    try:
        meta = _meta(found)
        rounded_from = meta.get("shipped", {}).get("trained_weights_sha256")
        return {meta["weights_sha256"], rounded_from} - {None}
    except Exception:  # a damaged file: the run that loads it will say what is wrong
        return set()


def stale_checkpoints(described: list[dict[str, str]]) -> list[str]:
    """The files of ``described`` (a record's :func:`describe_checkpoints`) whose checkpoint now
    holds other weights than the record measured: the model was trained again or replaced since.
    A checkpoint that is neither cached nor shipped (on another machine's cache) is not stale."""
    stale = []
    for checkpoint in described:
        now = _digests_now(checkpoint["file"])
        if now is not None and checkpoint["weights_sha256"] not in now:
            stale.append(checkpoint["file"])
    return stale


def _note(path: Path, how: str) -> None:
    found = _TRACE.get()
    if found is not None:
        found.append((path, how))


def weights_sha256(state: State) -> str:
    """SHA-256 over the names, dtypes, shapes and bytes of a state dict's tensors."""
    digest = hashlib.sha256()
    for name in sorted(state):
        tensor = state[name].detach().cpu().contiguous()
        digest.update(f"{name}{tensor.dtype}{tuple(tensor.shape)}".encode())
        digest.update(tensor.numpy().tobytes())
    return digest.hexdigest()


def write_checkpoint(path: str | Path, record: dict[str, Any], state: State) -> Path:
    """Write ``state`` with ``record`` (plus both checksums) to ``path`` atomically."""
    state = {k: v.detach().cpu() for k, v in state.items()}
    record = {**record, "weights_sha256": weights_sha256(state)}
    record["record_sha256"] = json_sha256(record)
    payload = {"meta": json.dumps(record), "state_dict": state}
    return atomic_write(path, lambda handle: torch.save(payload, handle))


def read_checkpoint(
    path: str | Path, schema_version: int, required: tuple[str, ...], expect: dict[str, Any]
) -> tuple[dict[str, Any], State]:
    """Read a checkpoint and check its schema, keys, checksums and the ``expect`` entries.

    Any problem is a ``ValueError`` that names the file and says what is wrong.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {path}")
    try:
        payload = torch.load(path, map_location=DEVICE, weights_only=True)
    except Exception as error:  # torch raises many kinds for a damaged file
        raise ValueError(f"{path} is not a readable pclast_lite checkpoint: {error}") from error
    if not isinstance(payload, dict) or not {"meta", "state_dict"} <= set(payload):
        raise ValueError(f"{path} is not a pclast_lite checkpoint: it lacks 'meta' or 'state_dict'")
    try:
        record = json.loads(payload["meta"])
    except (TypeError, json.JSONDecodeError) as error:
        raise ValueError(f"{path}: the checkpoint's meta record is not JSON ({error})") from error
    state = payload["state_dict"]
    if not isinstance(record, dict):
        raise ValueError(f"{path}: the meta record must be a JSON object")
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise ValueError(f"{path}: the state dict must map names to tensors")
    if record.get("schema_version") != schema_version:
        raise ValueError(
            f"{path} has schema version {record.get('schema_version')!r}; this pclast_lite "
            f"reads {schema_version}. Delete it to build it again."
        )
    missing = [key for key in (*required, "weights_sha256") if key not in record]
    if missing:
        raise ValueError(f"{path}: the checkpoint's meta record lacks {missing}")
    body = {k: v for k, v in record.items() if k != "record_sha256"}
    if record.get("record_sha256") != json_sha256(body):
        raise ValueError(f"{path}: record checksum mismatch; its log or settings were edited")
    if weights_sha256(state) != record["weights_sha256"]:
        raise ValueError(f"{path}: checksum mismatch; the weights are corrupt or were edited")
    for key, value in expect.items():
        if record.get(key) != value:
            raise ValueError(
                f"{path} was built with {key}={record.get(key)!r}, not the requested {value!r}; "
                "move or delete the file to build it again"
            )
    return record, state


@contextmanager
def exclusive(path: Path, wait: bool = True) -> Iterator[bool]:
    """Hold an exclusive lock on ``path.lock`` (an advisory ``flock``) for the block; the block
    gets ``True``. With ``wait=False`` a lock that another holder has is not waited for: the
    block then gets ``False`` and holds nothing."""
    lock = path.with_name(path.name + ".lock")
    lock.parent.mkdir(parents=True, exist_ok=True)
    with open(lock, "a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX if wait else fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            yield False
            return
        try:
            yield True
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def load_or_build(path: Path, load: Callable[[Path], T], build: Callable[[], T]) -> T:
    """The checkpoint of the cache path ``path``: ``load(shipped)`` if a shipped file of that
    name exists (and ``PCLAST_PRETRAINED`` is not ``off``), else ``load(path)`` if it is cached,
    else ``build()`` (which must save it at ``path``).

    Two processes that ask for the same missing file (two test workers, two sweep workers on a
    shared cache) build it once: the second waits for the first's lock and then loads.
    """
    shipped = shipped_path(path)
    if pretrained_enabled() and shipped.name not in _BYPASS.get() and shipped.is_file():
        _note(path, "shipped")
        return load(shipped)
    if path.exists():
        _note(path, "cache")
        return load(path)
    with exclusive(path):
        if path.exists():  # another process built it while this one waited
            _note(path, "cache")
            return load(path)
        result = build()
        _note(path, "built")
        return result
