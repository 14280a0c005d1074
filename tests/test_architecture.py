"""The shape of the library: who imports whom, where the profile lives, global state."""

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

import pclast_lite as pl
from pclast_lite import device

PACKAGE = Path(pl.__file__).resolve().parent

PLANNING_MODULES = {
    "pclast_lite.planner",
    "pclast_lite.planning",
    "pclast_lite.hierarchy",
    "pclast_lite.low_level",
    "pclast_lite.training",
}


def _loaded_after(statement: str) -> set[str]:
    code = f"import sys, json; {statement}; print(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return {m for m in json.loads(out.stdout) if m.startswith("pclast_lite")}


def test_the_baselines_stand_on_the_harness_not_the_planner():
    loaded = _loaded_after("import pclast_lite.baselines")
    assert "pclast_lite.harness" in loaded and "pclast_lite.models" in loaded
    assert not loaded & PLANNING_MODULES, sorted(loaded & PLANNING_MODULES)


def test_the_harness_knows_no_planner():
    assert not _loaded_after("import pclast_lite.harness") & PLANNING_MODULES


def test_importing_the_package_is_light_and_registers_the_environments():
    loaded = _loaded_after("import pclast_lite, gymnasium as g; g.make('pclast_lite/Rooms-v0')")
    assert loaded <= {
        "pclast_lite",
        "pclast_lite.envs",
        "pclast_lite.envs.goal_reach",
        "pclast_lite.envs.maze",
        "pclast_lite.envs.observation",
        "pclast_lite.envs.point_maze",
    }, loaded
    assert "torch" not in _loaded_after_all("import pclast_lite.reproduce")


def _loaded_after_all(statement: str) -> set[str]:
    code = f"import sys, json; {statement}; print(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return set(json.loads(out.stdout))


def test_every_public_name_resolves():
    for name in pl.__all__:
        assert getattr(pl, name) is not None, name
    with pytest.raises(AttributeError, match="no attribute"):
        pl.no_such_thing  # noqa: B018


def _string_constants(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    docstrings = {
        id(node.body[0].value)
        for node in ast.walk(tree)
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef)
        and node.body
        and isinstance(node.body[0], ast.Expr)
        and isinstance(node.body[0].value, ast.Constant)
    }
    return [
        (node.lineno, node.value)
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant) and isinstance(node.value, str)
        if id(node) not in docstrings
    ]


def test_profile_names_appear_only_in_the_profile_table():
    # A profile changes sizes only: no code may branch on a profile's name.
    found = [
        (str(path.relative_to(PACKAGE)), line)
        for path in sorted(PACKAGE.rglob("*.py"))
        for line, value in _string_constants(path)
        if value in pl.PROFILES
    ]
    table_lines = {line for file, line in found if file == "config.py"}
    assert found and all(file == "config.py" for file, _ in found), found
    source = (PACKAGE / "config.py").read_text().splitlines()
    start = next(i for i, text in enumerate(source, 1) if text.startswith("PROFILE_SIZES"))
    end = next(i for i, text in enumerate(source, 1) if text.startswith("PROFILES ="))
    assert all(start <= line < end for line in table_lines), (start, end, table_lines)


def test_importing_sets_no_thread_count():
    code = "import torch; n = torch.get_num_threads(); import pclast_lite.training; "
    code += "print(n == torch.get_num_threads())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True"


def test_heavy_calls_use_the_configured_threads_and_restore(monkeypatch):
    seen = []

    @device.with_threads
    def heavy():
        seen.append(torch.get_num_threads())

    monkeypatch.delenv("PCLAST_THREADS", raising=False)
    before = torch.get_num_threads()
    heavy()
    monkeypatch.setenv("PCLAST_THREADS", "2")
    heavy()
    assert seen == [1, 2] and torch.get_num_threads() == before
    for bad in ("0", "two", "-1", "1.5"):
        monkeypatch.setenv("PCLAST_THREADS", bad)
        with pytest.raises(ValueError, match="PCLAST_THREADS"):
            device.thread_count()
