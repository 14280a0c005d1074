import json
import os

import nbformat
import pytest

from pclast_lite import reproduce


def _write_notebook(path, cells):
    notebook = nbformat.v4.new_notebook()
    notebook.cells = [nbformat.v4.new_code_cell(source) for source in cells]
    nbformat.write(notebook, path)


def _stdout(cell):
    return "".join(o.get("text", "") for o in cell.outputs if o.get("output_type") == "stream")


def test_reproduce_runs_notebook_in_profile(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PCLAST_PROFILE", "full")
    monkeypatch.delenv("PCLAST_QUIET")
    path = tmp_path / "00_tiny.ipynb"
    _write_notebook(
        path,
        [
            "import os; print(os.environ['PCLAST_PROFILE'])",
            "print(os.environ['PCLAST_QUIET'], os.getcwd())",
            "import time; time.sleep(1.5)",
        ],
    )
    assert reproduce.main(["--profile", "quick", "--notebooks", str(tmp_path)]) == 0
    notebook = nbformat.read(path, as_version=4)
    assert _stdout(notebook.cells[0]).strip() == "quick"
    quiet, cwd = _stdout(notebook.cells[1]).split()
    assert quiet == "1"
    assert os.path.samefile(cwd, tmp_path)
    record = notebook.metadata["pclast_lite"]
    assert {"profile", "seconds", "date", "versions"} <= set(record)
    assert record["profile"] == "quick"
    # The stamp is the notebook's own run time: at least the 1.5 s it sleeps, and not the
    # whole test session's.
    assert 1.5 <= record["seconds"] < 60
    assert "numpy" in record["versions"]
    # the caller's environment is restored
    assert os.environ["PCLAST_PROFILE"] == "full"
    assert "PCLAST_QUIET" not in os.environ
    assert "00_tiny.ipynb" in capsys.readouterr().out


def test_find_notebooks(tmp_path):
    for name in ("01_b.ipynb", "00_a.ipynb", "notes.ipynb", "2_c.ipynb", "03_d.txt"):
        (tmp_path / name).write_text("{}")
    assert [p.name for p in reproduce.find_notebooks(tmp_path)] == ["00_a.ipynb", "01_b.ipynb"]
    assert [p.name for p in reproduce.find_notebooks(tmp_path, ["1"])] == ["01_b.ipynb"]
    with pytest.raises(ValueError, match="07"):
        reproduce.find_notebooks(tmp_path, ["00", "07"])


def test_main_unknown_only_raises(tmp_path):
    _write_notebook(tmp_path / "00_tiny.ipynb", ["print(1)"])
    with pytest.raises(ValueError, match="42"):
        reproduce.main(["--profile", "quick", "--notebooks", str(tmp_path), "--only", "42"])


def test_run_notebook_bad_profile(tmp_path):
    with pytest.raises(ValueError, match="profile"):
        reproduce.run_notebook(tmp_path / "00_x.ipynb", "medium", timeout=10)


def test_help_is_fast_and_says_it_rewrites_the_notebooks():
    import subprocess
    import sys
    import time

    start = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-m", "pclast_lite.reproduce", "--help"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert time.perf_counter() - start < 5.0  # no torch import before argparse
    assert "REWRITES the tracked notebook files" in out
    assert "default: full" in out and "default: 7200" in out


def test_empty_cache_gives_each_notebook_a_new_cache_and_restores_the_callers(
    tmp_path, monkeypatch
):
    monkeypatch.setenv("PCLAST_CACHE_DIR", str(tmp_path / "mine"))
    for number in ("00", "01"):
        _write_notebook(
            tmp_path / f"{number}_tiny.ipynb",
            ["import os; print(os.environ['PCLAST_CACHE_DIR'])"],
        )
    assert (
        reproduce.main(["--profile", "quick", "--notebooks", str(tmp_path), "--empty-cache"]) == 0
    )
    caches = []
    for number in ("00", "01"):
        notebook = nbformat.read(tmp_path / f"{number}_tiny.ipynb", as_version=4)
        caches.append(_stdout(notebook.cells[0]).strip())
        assert notebook.metadata["pclast_lite"]["empty_cache"] is True
    assert len(set(caches)) == 2 and str(tmp_path / "mine") not in caches
    assert not any(os.path.exists(c) for c in caches)  # removed afterwards
    assert os.environ["PCLAST_CACHE_DIR"] == str(tmp_path / "mine")


def test_record_time_keeps_both_kinds_of_time(tmp_path):
    path = tmp_path / "times.json"
    reproduce.record_time("03", 61.04, True, {"cpu": "x"}, path)
    reproduce.record_time("01", 1900.0, False, {"cpu": "y"}, path)
    reproduce.record_time("03", 2000.0, False, {"cpu": "y"}, path)
    times = json.loads(path.read_text())
    assert list(times["notebooks"]) == ["01", "03"]
    assert times["notebooks"]["03"] == {"shipped_seconds": 61.0, "retrain_seconds": 2000.0}
    assert times["notebooks"]["01"] == {"shipped_seconds": None, "retrain_seconds": 1900.0}
    assert times["versions"] == {"cpu": "y"}
