"""Atomic file writes and checksums, shared by datasets, results and checkpoints.

A write goes to a temporary file beside its target, named ``.<target>.<host>.<pid>.<random>.tmp``,
and is renamed over the target when complete, so a reader never sees half a file. A writer
killed mid-write (out of memory, ``SIGKILL``) leaves its temporary file behind; the next write
to the same target removes it once its writer is known to be gone: a process of this host that
no longer exists, or any temporary file older than :data:`STALE_SECONDS`. Finished files get
the permissions the umask allows (``0644`` under the usual ``022``), not ``mkstemp``'s private
``0600``, so a results or cache folder can be shared by the machines of a cluster.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import tempfile
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import IO, Any

import numpy as np

STALE_SECONDS = 24 * 3600.0
"""A temporary file this old is an orphan whatever host wrote it."""

_HOST = socket.gethostname().replace(".", "_")


def _umask() -> int:
    # os.umask can only be read by setting it; set it straight back.
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, owned by someone else
        return True
    return True


def remove_orphans(path: str | Path) -> list[Path]:
    """Delete temporary files of earlier, dead writers of ``path``; return what was deleted."""
    path = Path(path)
    removed = []
    if not path.parent.is_dir():
        return removed
    now = time.time()
    for tmp in path.parent.glob(f".{path.name}.*.tmp"):
        parts = tmp.name[len(path.name) + 2 : -len(".tmp")].split(".")
        try:
            age = now - tmp.stat().st_mtime
        except FileNotFoundError:  # its writer just renamed or removed it
            continue
        dead = len(parts) == 3 and parts[0] == _HOST and parts[1].isdigit()
        dead = dead and not _pid_alive(int(parts[1]))
        if dead or age > STALE_SECONDS:
            tmp.unlink(missing_ok=True)
            removed.append(tmp)
    return removed


def atomic_write(path: str | Path, write: Callable[[IO[bytes]], None]) -> Path:
    """Call ``write`` on a temporary file beside ``path``, then rename it over ``path``.

    A reader never sees a half-written file, and a crash leaves the old file intact.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_orphans(path)
    prefix = f".{path.name}.{_HOST}.{os.getpid()}."
    fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_json(path: str | Path, data: Any) -> Path:
    """Write ``data`` as indented JSON, atomically."""
    text = json.dumps(data, indent=2, sort_keys=True) + "\n"
    return atomic_write(path, lambda handle: handle.write(text.encode()))


def json_sha256(data: Any) -> str:
    """SHA-256 of ``data`` as canonical JSON (sorted keys), the checksum of every JSON record."""
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def arrays_sha256(arrays: Iterable[np.ndarray]) -> str:
    """SHA-256 over the dtype, shape and bytes of each array, in order."""
    digest = hashlib.sha256()
    for array in arrays:
        array = np.ascontiguousarray(array)
        digest.update(f"{array.dtype.str}{array.shape}".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()
