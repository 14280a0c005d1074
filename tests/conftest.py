# The profile and quiet settings come from the repository's conftest.py.
# Agg for this process only. Not os.environ["MPLBACKEND"]: that would be inherited by nbval's
# notebook kernels, which then drop every figure output (see the repository's conftest.py).
import matplotlib

matplotlib.use("Agg")

import pytest


@pytest.fixture
def tmp_cache(tmp_path, monkeypatch):
    path = tmp_path / "cache"
    monkeypatch.setenv("PCLAST_CACHE_DIR", str(path))
    return path


@pytest.fixture
def tmp_output(tmp_path, monkeypatch):
    path = tmp_path / "output"
    monkeypatch.setenv("PCLAST_OUTPUT_DIR", str(path))
    return path
