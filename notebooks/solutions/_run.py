"""Run a solution file's exercises: ``python notebooks/solutions/NN_topic.py [N ...]``.

Each solution file ends by calling :func:`run` with its exercises; the profile is the one
``PCLAST_PROFILE`` names (``full``, the notebooks' sizes, by default).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import pclast_lite as pl


def run(exercises: Sequence[Callable[[pl.Settings], dict[str, object]]], argv: list[str]) -> int:
    """Run the exercises numbered in ``argv`` (all when empty) and print what each returns."""
    settings = pl.Settings.for_profile()
    numbers = range(1, len(exercises) + 1)
    chosen = [int(arg) for arg in argv if arg.isdigit()]
    if len(chosen) != len(argv) or not set(chosen) <= set(numbers):
        print(f"exercises are numbered {list(numbers)}; got {argv}")
        return 2
    for number in chosen or numbers:
        print(f"exercise {number}:", exercises[number - 1](settings))
    return 0
