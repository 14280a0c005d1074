"""The README and docs/: rendered from their templates, short where they must be, their
examples run as written, and the names they cite exist."""

import re
from pathlib import Path

import numpy as np
import pytest

from pclast_lite.reporting import docs

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
DOCS = ROOT / "docs"


def _section(path: Path, title: str) -> str:
    """The file from heading ``title`` to the next heading of its level or a higher one."""
    level = len(title.split(" ")[0])
    lines = path.read_text(encoding="utf-8").splitlines()
    first = lines.index(title)
    in_code, last = False, len(lines)
    for number in range(first + 1, len(lines)):
        line = lines[number]
        if line.startswith("```"):
            in_code = not in_code
        heading = re.match(r"(#+) ", line)
        if not in_code and heading and len(heading.group(1)) <= level:
            last = number
            break
    return "\n".join(lines[first:last])


def _python_blocks(path: Path, title: str) -> list[str]:
    blocks = re.findall(r"```python\n(.*?)```", _section(path, title), flags=re.DOTALL)
    assert blocks, f"{path.name} has no python example under {title!r}"
    return blocks


def test_readme_and_docs_are_what_the_generator_writes(capsys):
    # Any hand edit of a rendered file, or a results file newer than the docs, fails here:
    # `make docs` renders them again.
    assert docs.main(["--check"]) == 0, capsys.readouterr().err


def test_readme_is_short_and_starts_with_the_commands():
    lines = README.splitlines()
    assert len(lines) <= 200, len(lines)
    first = "\n".join(lines[:40])
    for command in ("make setup", "make lab", "make test"):
        assert command in first, command


def test_readme_links_every_document():
    for path in sorted(DOCS.glob("*.md")):
        assert f"(docs/{path.name})" in README, path.name


def test_usage_example_runs():
    # The default cache on purpose: the models the notebooks trained in this run are reused.
    api = DOCS / "api.md"
    namespace: dict = {}
    exec(compile(_python_blocks(api, "# Using pclast_lite")[0], str(api), "exec"), namespace)
    assert 0.99 <= namespace["ds"].coverage() <= 1.0
    assert namespace["images"].shape == (512, 1, 100, 100)
    assert namespace["psi"].shape == (1000, namespace["model"].config.map_dim)
    assert namespace["phi_img"].shape == (512, namespace["model"].config.latent_dim)
    assert namespace["longer"].train.steps == 2000 != namespace["settings"].train.steps
    episodes, summary = namespace["episodes"], namespace["summary"]
    assert len(episodes) == 10
    assert summary["success_rate"] == pytest.approx(100 * np.mean([e.success for e in episodes]))
    # the same planner settings and seed give the same episodes, step for step
    pl, ours = namespace["pl"], namespace["ours"]
    again = pl.Planner(
        ours.model, ours.config, ours.hierarchy, levels=5, refined=namespace["refined"]
    )
    for first, second in zip(episodes, pl.evaluate(again, namespace["pairs"])[0], strict=True):
        np.testing.assert_array_equal(first.positions, second.positions)
    record = namespace["record"]
    assert record["status"] == "ok", record["error"]
    assert 0.0 <= record["metrics"]["success_rate"] <= 100.0


def test_own_maze_example_runs(tmp_cache):
    api = DOCS / "api.md"
    namespace: dict = {}
    exec(compile(_python_blocks(api, "## Your own maze")[0], str(api), "exec"), namespace)
    episodes, summary = namespace["episodes"], namespace["summary"]
    maze = namespace["maze"]
    assert len(episodes) == 3 and all(maze.is_free(e.positions).all() for e in episodes)
    assert summary["success_rate"] == pytest.approx(100 * np.mean([e.success for e in episodes]))
    assert sorted(p.name for p in tmp_cache.iterdir()) == ["datasets", "models", "pairs", "refined"]


def _resolve(dotted: str) -> object:
    """The object ``pclast_lite.<dotted>``: the longest importable module, then attributes."""
    import importlib

    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            value = importlib.import_module(".".join(["pclast_lite", *parts[:cut]]))
        except ModuleNotFoundError:
            continue
        for name in parts[cut:]:
            value = getattr(value, name)
        return value
    raise AssertionError(f"pclast_lite.{dotted} does not exist")


def test_paper_to_code_table_names_real_objects():
    section = _section(DOCS / "paper_to_code.md", "# From the paper to the code")
    rows = [line for line in section.splitlines() if line.startswith("| ") and "---" not in line]
    names = [
        name
        for row in rows[1:]
        for name in re.findall(r"`([a-z_]+(?:\.[A-Za-z_]+)+)`", row.split("|")[2])
    ]
    assert len(names) > 40, names
    for name in names:
        assert _resolve(name) is not None, name


def test_layout_lists_every_package_and_module():
    block = re.search(
        r"```\n(pclast_lite/.*?)```", _section(DOCS / "layout.md", "# Layout"), flags=re.DOTALL
    )
    entries = dict(
        re.findall(r"^  (\w+/|[\w., ]+\.py)\s+(.*?)(?=^  \S|^\S)", block.group(1), re.M | re.S)
    )
    package = ROOT / "pclast_lite"
    folders = sorted(p.name + "/" for p in package.iterdir() if (p / "__init__.py").is_file())
    assert sorted(k for k in entries if k.endswith("/")) == folders
    for folder in folders:
        words = set(re.findall(r"[\w]+/?", entries[folder]))
        for path in sorted((package / folder).iterdir()):
            stem = path.stem if path.suffix == ".py" else path.name + "/"
            if stem != "__init__" and path.name != "__pycache__":
                assert stem in words, f"the layout of {folder} does not name {stem}"
    tools = {p.name for p in package.glob("*.py")} - {"__init__.py"}
    assert {t.strip() for k in entries if k.endswith(".py") for t in k.split(",")} == tools
