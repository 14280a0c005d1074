import json

import matplotlib.pyplot as plt
import numpy as np
import pytest

from pclast_lite.core.config.settings import Settings
from pclast_lite.core.io import arrays_sha256, atomic_write, write_json
from pclast_lite.core.outputs import output_root, save_figure, save_results

RESULT_KEYS = {"name", "profile", "seeds", "config", "metrics", "seconds", "versions"}


def test_atomic_write_writes_and_replaces(tmp_path):
    path = tmp_path / "deep" / "file.bin"
    assert atomic_write(path, lambda h: h.write(b"one")) == path
    assert path.read_bytes() == b"one"
    atomic_write(path, lambda h: h.write(b"two"))
    assert path.read_bytes() == b"two"
    assert [p.name for p in path.parent.iterdir()] == ["file.bin"]


def test_atomic_write_failure_keeps_old_file(tmp_path):
    path = tmp_path / "file.bin"
    path.write_bytes(b"old")

    def fail(handle):
        handle.write(b"half")
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError, match="disk on fire"):
        atomic_write(path, fail)
    assert path.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["file.bin"]


def test_write_json(tmp_path):
    data = {"b": [1, 2.5], "a": {"z": None, "y": "text"}}
    path = write_json(tmp_path / "x.json", data)
    text = path.read_text()
    assert json.loads(text) == data
    assert text.endswith("\n")
    assert text.index('"a"') < text.index('"b"')  # sorted keys


def test_arrays_sha256():
    a = np.arange(6, dtype=np.float64)
    b = np.ones((2, 2))
    digest = arrays_sha256([a, b])
    assert len(digest) == 64
    assert arrays_sha256([a.copy(), b.copy()]) == digest
    changed = a.copy()
    changed[3] += 1e-12
    assert arrays_sha256([changed, b]) != digest
    assert arrays_sha256([a.reshape(2, 3), b]) != digest  # same bytes, other shape
    assert arrays_sha256([a.astype(np.int64), b]) != arrays_sha256([a.astype(np.float64), b])
    assert arrays_sha256([b, a]) != digest  # order matters
    assert arrays_sha256([a[::2]]) == arrays_sha256([np.ascontiguousarray(a[::2])])


QUICK, FULL = Settings.for_profile("quick"), Settings.for_profile("full")


def test_output_root_env(tmp_output):
    assert output_root() == tmp_output


def test_save_results(tmp_output):
    path = save_results(
        "03_demo", QUICK, metrics={"acc": 0.5}, config={"n": 3}, seeds=(1, 2), seconds=1.23456
    )
    assert path == tmp_output / "results" / "quick" / "03_demo.json"
    record = json.loads(path.read_text())
    assert set(record) == RESULT_KEYS
    assert record["name"] == "03_demo"
    assert record["profile"] == "quick"
    assert record["seeds"] == [1, 2]
    assert record["config"] == {"n": 3}
    assert record["metrics"] == {"acc": 0.5}
    assert record["seconds"] == 1.235
    assert {"python", "numpy", "torch", "gymnasium"} <= set(record["versions"])
    assert {"cpu", "cpu_capability", "torch_threads"} <= set(record["versions"])


def test_save_results_full_profile_not_in_subfolder(tmp_output):
    path = save_results("03_demo", FULL, metrics={}, config={}, seeds=[0], seconds=0)
    assert path == tmp_output / "results" / "03_demo.json"
    assert json.loads(path.read_text())["profile"] == "full"


def test_save_figure(tmp_output):
    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    try:
        path = save_figure(fig, "01_line_plot", QUICK)
    finally:
        plt.close(fig)
    assert path == tmp_output / "figures" / "quick" / "01_line_plot.png"
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in path.parent.iterdir()] == ["01_line_plot.png"]


@pytest.mark.parametrize(
    "name", ["fig", "1_fig", "01_Fig", "01-fig", "01_", "01_fig.png", "001_fig"]
)
def test_bad_names(tmp_output, name):
    fig = plt.figure()
    try:
        with pytest.raises(ValueError, match="NN_topic"):
            save_figure(fig, name, QUICK)
    finally:
        plt.close(fig)
    with pytest.raises(ValueError, match="NN_topic"):
        save_results(name, QUICK, metrics={}, config={}, seeds=[], seconds=0)
    assert not tmp_output.exists()
