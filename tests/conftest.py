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


@pytest.fixture(scope="module")
def one_torch_thread():
    # Tiny tensors gain nothing from threads, and on a busy 2-core machine torch's spinning
    # worker threads make a 20-step train() ~40x slower (10 s instead of 0.25 s).
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture
def tiny_model():
    """An untrained PclastModel with 8-wide layers: fast, seeded, for plumbing tests."""
    import torch

    from pclast_lite.core.config.representation import ModelConfig
    from pclast_lite.representation.networks import PclastModel

    torch.manual_seed(0)
    config = ModelConfig(latent_dim=8, inverse_hidden=8, map_hidden=8, map_dim=3, forward_hidden=8)
    return PclastModel(config).eval()


@pytest.fixture
def tiny_exo_settings(tmp_cache, tmp_output):
    """The quick profile with a notebook 07 of seconds: a 400-step walk with one distractor,
    three training and CQL steps, three evaluation pairs, four clusters."""
    import dataclasses

    from pclast_lite.core.config.settings import Settings
    from pclast_lite.core.config.studies import ExoConfig

    exo = ExoConfig(
        walk_transitions=400,
        quality_transitions=200,
        representation_steps=3,
        cql_steps=3,
        probe_steps=5,
        pairs=3,
        batch_size=32,
        episode_steps=20,
        distractors=1,
        clusters=4,
        cluster_states=300,
    )
    return dataclasses.replace(Settings.for_profile("quick"), exo=exo)
