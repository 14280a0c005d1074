"""The shape of the library: who imports whom, where the profile lives, global state."""

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

import pclast_lite as pl
from pclast_lite.core import device

PACKAGE = Path(pl.__file__).resolve().parent

LAYERS = {
    "envs": 0,
    "core": 1,
    "data": 2,
    "representation": 3,
    "evaluation": 4,
    "planning": 5,
    "baselines": 5,
    "experiments": 6,
    "reporting": 7,
}
"""Each package's layer, bottom up: a module imports only its own package and lower layers;
planning and baselines share a layer and know nothing of each other."""

TOOLS = {
    "pclast_lite.__main__",
    "pclast_lite.bench",
    "pclast_lite.benchmarks",
    "pclast_lite.pretrained",
    "pclast_lite.reproduce",
    "pclast_lite.testtime",
}
"""The command line and the commands the Makefile calls (bench with its workloads, benchmarks):
they may import anything, and no module of the library imports them."""


def _modules() -> list[str]:
    return sorted(
        ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts).removesuffix(".__init__")
        for path in PACKAGE.rglob("*.py")
    )


_KNOWN = set(_modules())


def _imports(module: str) -> set[str]:
    """Every pclast_lite module ``module`` imports anywhere in its source, lazily or not."""
    relative = Path(*module.split(".")[1:])
    path = PACKAGE / relative / "__init__.py"
    path = path if path.is_file() else (PACKAGE / relative).with_suffix(".py")
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module:
            found |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
    return {name for name in found if name in _KNOWN and name != module}


def _layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 2 or (len(parts) == 2 and parts[1] in LAYERS) else None


def test_every_module_belongs_to_a_layer_or_is_a_tool():
    loose = [m for m in _modules() if m != "pclast_lite" and _layer(m) not in LAYERS]
    assert set(loose) == TOOLS, loose


def test_the_layer_rules_hold_for_every_import_of_every_module():
    broken = []
    for module in _modules():
        layer = _layer(module)
        for target in _imports(module):
            if module in TOOLS:
                continue
            assert target not in TOOLS, f"{module} imports the tool {target}"
            if layer is None:
                continue
            other = _layer(target)
            if other is None or other == layer:
                continue
            if LAYERS[other] >= LAYERS[layer]:
                broken.append(f"{module} ({layer}) imports {target} ({other})")
    assert not broken, "\n".join(broken)


_IMPORT_EACH_ALONE = r"""
import importlib, json, os, sys
def run_alone(name):
    read, write = os.pipe()
    if os.fork() == 0:
        os.close(read)
        try:
            importlib.import_module(name)
            out = sorted(m for m in sys.modules if m.startswith("pclast_lite"))
        except BaseException as error:
            out = {"error": repr(error)}
        os.write(write, json.dumps(out).encode())
        os._exit(0)
    os.close(write)
    with os.fdopen(read) as pipe:
        result = json.loads(pipe.read())
    os.wait()
    return result
# Load every third-party module that any pclast_lite module needs, once, in this parent.
code = "import sys, importlib\nfor n in sys.argv[1:]: importlib.import_module(n)\n"
code += "print(' '.join(m for m in sys.modules if not m.startswith('pclast_lite')))"
import subprocess
third = subprocess.run([sys.executable, "-c", code, *sys.argv[1:]], capture_output=True,
                       text=True, check=True).stdout.split()
for m in third:
    try:
        importlib.import_module(m)
    except Exception:
        pass
print(json.dumps({name: run_alone(name) for name in sys.argv[1:]}))
"""


def test_every_module_imports_on_its_own_and_loads_only_lower_layers():
    # Forked children share the parent's third-party imports but start with no pclast_lite
    # module loaded, so each module is imported alone, as a student's first import would be.
    modules = _modules()
    out = subprocess.run(
        [sys.executable, "-c", _IMPORT_EACH_ALONE, *modules],
        capture_output=True,
        text=True,
        check=True,
    )
    results = json.loads(out.stdout)
    errors = {m: r["error"] for m, r in results.items() if isinstance(r, dict)}
    assert not errors, errors
    for module in modules:
        layer = _layer(module)
        if layer is None:
            continue
        above = [
            m
            for m in results[module]
            if _layer(m) is not None and _layer(m) != layer and LAYERS[_layer(m)] >= LAYERS[layer]
        ]
        assert not above, (module, above)


def test_the_baselines_stand_on_the_harness_not_the_planner():
    loaded = _loaded_after("import pclast_lite.baselines.arm, pclast_lite.baselines")
    assert "pclast_lite.evaluation.harness" in loaded
    assert not {m for m in loaded if m.startswith("pclast_lite.planning")}, sorted(loaded)


def _loaded_after(statement: str) -> set[str]:
    code = f"import sys, json; {statement}; print(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return {m for m in json.loads(out.stdout) if m.startswith("pclast_lite")}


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
    settings_file = "core/config/settings.py"
    assert found and all(file == settings_file for file, _ in found), found
    source = (PACKAGE / settings_file).read_text().splitlines()
    allowed = {
        number
        for number, text in enumerate(source, 1)
        if text.startswith(("DEFAULT_PROFILE =", "_BUILDERS: "))
    }
    assert {line for _, line in found} <= allowed, (found, allowed)


def test_importing_sets_no_thread_count():
    code = "import torch; n = torch.get_num_threads(); import pclast_lite.representation.training; "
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


MODULE_LINES, FUNCTION_LINES, CELL_LINES = 400, 50, 30
"""The largest module, function (``def`` to its last line) and notebook code cell a reader meets."""


def test_no_module_function_or_notebook_cell_is_too_long_to_read():
    long_modules, long_functions = [], []
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        if len(text.splitlines()) > MODULE_LINES:
            long_modules.append(str(path.relative_to(PACKAGE)))
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                if node.end_lineno - node.lineno + 1 > FUNCTION_LINES:
                    long_functions.append(f"{path.relative_to(PACKAGE)}:{node.name}")
    long_cells = []
    for notebook in sorted((PACKAGE.parent / "notebooks").glob("*.ipynb")):
        cells = json.loads(notebook.read_text(encoding="utf-8"))["cells"]
        code = [c for c in cells if c["cell_type"] == "code"]
        for number, cell in enumerate(code):
            if len("".join(cell["source"]).splitlines()) > CELL_LINES:
                long_cells.append(f"{notebook.name}::Cell {number}")
    assert not long_modules and not long_functions and not long_cells, (
        long_modules,
        long_functions,
        long_cells,
    )
