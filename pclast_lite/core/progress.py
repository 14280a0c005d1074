"""Progress bars for long work: shown in interactive use, silent under tests and reproduce runs."""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from typing import TypeVar

from tqdm.auto import tqdm

T = TypeVar("T")


def quiet() -> bool:
    """True when ``PCLAST_QUIET`` is set to anything but ``0`` (tests and reproduce runs set it)."""
    return os.environ.get("PCLAST_QUIET", "0") not in ("", "0")


def progress_bar(total: int, desc: str = "") -> tqdm:
    """A tqdm bar to advance by hand (``bar.update(n)``), hidden when :func:`quiet`."""
    return tqdm(total=total, desc=desc, disable=quiet(), leave=False)


def progress(iterable: Iterable[T], total: int | None = None, desc: str = "") -> Iterator[T]:
    """Wrap ``iterable`` in a tqdm bar unless :func:`quiet`."""
    return iter(tqdm(iterable, total=total, desc=desc, disable=quiet(), leave=False))
