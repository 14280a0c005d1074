"""The archive format every dataset shares: a compressed ``.npz`` of named arrays and a JSON
``meta`` record that carries the schema version and its own SHA-256, so that an edited seed,
size or maze is refused as surely as corrupt bytes."""

from __future__ import annotations

import json
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from pclast_lite.core.io import atomic_write, json_sha256

SCHEMA_VERSION = 3
"""Version of the dataset file layout; every reader refuses any other."""


def archive_path(path: Any) -> Path:
    """``path`` as a :class:`~pathlib.Path`; a clear ``TypeError`` unless it is a ``str`` or a
    path (an int or ``None`` would otherwise reach the file system's own errors)."""
    if not isinstance(path, str | Path) or (isinstance(path, str) and not path):
        raise TypeError(f"path must be a non-empty str or pathlib.Path; got {path!r}")
    return Path(path)


def read_archive(path: str | Path, names: tuple[str, ...]) -> tuple[dict[str, np.ndarray], dict]:
    """The arrays ``names`` and the validated ``meta`` record (schema version, its checksum) of a
    dataset archive; any defect is a ``ValueError`` that names the file."""
    path = archive_path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no dataset file at {path}")
    try:
        archive = np.load(path, allow_pickle=False)
    except (zipfile.BadZipFile, zlib.error, OSError, EOFError, ValueError) as error:
        raise ValueError(f"{path} is not a readable .npz dataset: {error}") from error
    if not isinstance(archive, np.lib.npyio.NpzFile):
        raise ValueError(f"{path} holds a single .npy array, not a pclast_lite dataset archive")
    with archive:
        missing = {*names, "meta"} - set(archive.files)
        if missing:
            raise ValueError(
                f"{path} is not a pclast_lite dataset: it lacks {sorted(missing)} "
                f"(has {sorted(archive.files)})"
            )
        try:
            arrays = {name: archive[name] for name in names}
            meta = json.loads(str(archive["meta"]))
        except (ValueError, zipfile.BadZipFile, zlib.error, OSError, EOFError) as error:
            raise ValueError(
                f"{path}: its arrays or meta record cannot be read ({error})"
            ) from error
    if not isinstance(meta, dict):
        raise ValueError(
            f"{path}: the meta record must be a JSON object; got {type(meta).__name__}"
        )
    version = meta.get("schema_version")
    if version != SCHEMA_VERSION:
        raise ValueError(
            f"{path} has schema version {version!r}; this pclast_lite reads version "
            f"{SCHEMA_VERSION}. Delete the file to collect it again."
        )
    body = {k: v for k, v in meta.items() if k != "meta_sha256"}
    if meta.get("meta_sha256") != json_sha256(body):
        raise ValueError(
            f"{path}: meta record checksum mismatch; its maze, seed or size was edited "
            "or the file is corrupt"
        )
    return arrays, meta


def write_archive(path: str | Path, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> Path:
    """Write ``arrays`` and ``meta`` (which must carry the schema version) to ``path`` atomically,
    with the SHA-256 of ``meta`` added as its ``meta_sha256`` (what :func:`read_archive` checks)."""
    path = archive_path(path)
    if meta.get("schema_version") != SCHEMA_VERSION:
        raise ValueError(f"meta must carry schema_version {SCHEMA_VERSION}; got {meta!r}")
    record = {**meta, "meta_sha256": json_sha256(meta)}

    def write(handle: Any) -> None:
        np.savez_compressed(handle, **arrays, meta=np.array(json.dumps(record)))

    return atomic_write(path, write)
