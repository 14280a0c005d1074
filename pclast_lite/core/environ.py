"""Environment variables set for the length of a block (no heavy imports: the command-line
tools use it before anything else loads)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def environment(values: dict[str, str]) -> Iterator[None]:
    """Within the block, the environment variables ``values`` set; each restored afterwards
    (removed if it was unset), so that a child process or a lookup sees them only here."""
    saved = {name: os.environ.get(name) for name in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value
