"""The worked solutions of the notebooks' "Try this" exercises (``notebooks/solutions/``).

Every notebook with a "## Try this" section has a solution file of the same stem with one
``exercise_N`` function per numbered exercise, and every exercise runs in the quick profile
and returns its measurements. The solutions use the normal cache, so that they reuse the quick
models the notebooks and the other tests train.
"""

from __future__ import annotations

import importlib.util
import inspect
import json
import re
import sys
from pathlib import Path
from types import ModuleType

import pytest
from threadpoolctl import threadpool_limits

import pclast_lite as pl

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
SOLUTIONS = NOTEBOOKS / "solutions"

EXERCISE = re.compile(r"exercise_(\d+)")
NUMBERED = re.compile(r"^(\d+)\.\s")


def try_this_section(notebook: Path) -> str | None:
    """The markdown of a notebook's "## Try this" section (up to the next ``## `` heading), or
    ``None`` when it has none."""
    for cell in json.loads(notebook.read_text())["cells"]:
        source = "".join(cell["source"])
        if cell["cell_type"] != "markdown" or "## Try this" not in source:
            continue
        section = source.split("## Try this", 1)[1]
        return re.split(r"^## ", section, flags=re.MULTILINE)[0]
    return None


def exercise_numbers(section: str) -> list[int]:
    """The numbers of the section's exercises: its lines that start with ``N.`` (the items of
    its numbered list; their code snippets are indented, so they never match)."""
    return [int(m.group(1)) for line in section.splitlines() if (m := NUMBERED.match(line))]


def load(path: Path) -> ModuleType:
    """Import a solution file; their names start with digits, so by location."""
    name = f"solutions_{path.stem}"
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None, path
    module = importlib.util.module_from_spec(spec)
    # Registered before it runs: dataclasses look their module up in sys.modules.
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def exercises(module: ModuleType) -> dict[int, object]:
    """The module's ``exercise_N`` functions by N."""
    found = {}
    for name, function in inspect.getmembers(module, inspect.isfunction):
        match = EXERCISE.fullmatch(name)
        if match and function.__module__ == module.__name__:
            found[int(match.group(1))] = function
    return found


NOTEBOOKS_WITH_EXERCISES = {
    path.stem: numbers
    for path in sorted(NOTEBOOKS.glob("*.ipynb"))
    if (section := try_this_section(path)) is not None and (numbers := exercise_numbers(section))
}
MODULES = {path.stem: load(path) for path in sorted(SOLUTIONS.glob("[0-9][0-9]_*.py"))}
CASES = [(stem, n) for stem, module in MODULES.items() for n in sorted(exercises(module))]


def test_every_try_this_section_is_numbered_from_one() -> None:
    # Every notebook has a section of three to six exercises: fewer means the parser missed some.
    assert len(NOTEBOOKS_WITH_EXERCISES) == len(list(NOTEBOOKS.glob("*.ipynb")))
    for stem, numbers in NOTEBOOKS_WITH_EXERCISES.items():
        assert numbers == list(range(1, len(numbers) + 1)) and len(numbers) >= 3, (stem, numbers)


@pytest.mark.parametrize("stem", sorted(NOTEBOOKS_WITH_EXERCISES))
def test_a_solution_per_exercise(stem: str) -> None:
    assert stem in MODULES, f"notebooks/solutions/{stem}.py is missing"
    module = MODULES[stem]
    assert sorted(exercises(module)) == NOTEBOOKS_WITH_EXERCISES[stem], stem
    assert module.__doc__ and f"{stem}.py" in module.__doc__, stem
    for function in exercises(module).values():
        assert function.__doc__, function.__name__


def test_no_solution_without_a_notebook() -> None:
    assert set(MODULES) <= set(NOTEBOOKS_WITH_EXERCISES), sorted(MODULES)


@pytest.mark.parametrize(("stem", "number"), CASES, ids=[f"{s}-{n}" for s, n in CASES])
def test_exercise(stem: str, number: int) -> None:
    function = exercises(MODULES[stem])[number]
    # One BLAS/OpenMP thread, as torch gets: beside another busy process sklearn's k-means
    # threads spin and make its fits several times slower.
    with threadpool_limits(limits=1):
        result = function(pl.Settings.for_profile("quick"))
    assert isinstance(result, dict) and result, result
