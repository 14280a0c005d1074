"""The shipped pretrained models: the cache prefers them, the switch, damage, pack and verify."""

import json

import numpy as np
import pytest
import torch

import pclast_lite as pl
import pclast_lite.representation.training as training
from pclast_lite import pretrained
from pclast_lite.core import cache
from pclast_lite.core.cache import load_or_build, shipped_path, trace_checkpoints
from pclast_lite.core.config.representation import DataConfig, ModelConfig, TrainConfig
from pclast_lite.experiments import shipped as shipped_models
from pclast_lite.representation.training import get_trained

pytestmark = pytest.mark.usefixtures("one_torch_thread")

TINY_MODEL = ModelConfig(
    latent_dim=16, inverse_hidden=16, map_hidden=16, map_dim=4, forward_hidden=16
)
TINY_TRAIN = TrainConfig(steps=6, batch_size=32, log_every=3)
TINY_DATA = DataConfig(num_transitions=1500, seed=3)


@pytest.fixture
def shipped(tmp_path, monkeypatch):
    """An empty shipped folder in place of the repository's."""
    folder = tmp_path / "weights"
    monkeypatch.setattr(cache, "shipped_dir", lambda: folder)
    return folder


def _tiny() -> shipped_models.Artifact:
    def build():
        return get_trained(pl.get_dataset("hallway", TINY_DATA), TINY_MODEL, TINY_TRAIN).model

    def metric(model):
        return float(model.encode_positions([[0.5, 0.5]]).sum())

    return shipped_models.Artifact("tiny-model", ("01",), build, metric, "a latent sum")


def test_pack_ships_float16_files_that_the_cache_then_prefers(tmp_cache, shipped):
    manifest = shipped / "MANIFEST.json"
    record = pretrained.pack([_tiny()], manifest)
    entry = record["artifacts"]["tiny-model"]
    [name] = entry["files"]
    file = shipped / name
    assert entry["files"][name] == {
        "sha256": pretrained.file_sha256(file),
        "bytes": file.stat().st_size,
    }
    assert json.loads(manifest.read_text()) == record
    state = torch.load(file, weights_only=True)["state_dict"]
    assert {t.dtype for t in state.values() if t.is_floating_point()} == {torch.float16}
    check = entry["precision_check"]
    assert check["float16"] == pytest.approx(check["float32"], rel=0.01, abs=1e-3)
    with trace_checkpoints() as found:
        model = _tiny().build()
    assert [how for _, how in found] == ["shipped"]
    assert {p.dtype for p in model.parameters()} == {torch.float32}  # cast back on load


def test_verify_retrains_bit_for_bit_and_says_so(tmp_cache, shipped):
    manifest = shipped / "MANIFEST.json"
    pretrained.pack([_tiny()], manifest)
    cached = {p: p.stat().st_mtime_ns for p in tmp_cache.rglob("*.pt")}
    [row] = pretrained.verify([_tiny()], manifest)
    assert row["identical"], row
    assert row["shipped_log"] == row["rebuilt_log"] | {"seconds": row["shipped_log"]["seconds"]}
    assert row["host_differences"] == {}
    assert {p: p.stat().st_mtime_ns for p in tmp_cache.rglob("*.pt")} == cached  # untouched


def test_verify_tells_a_different_training_apart(tmp_cache, shipped, monkeypatch):
    manifest = shipped / "MANIFEST.json"
    pretrained.pack([_tiny()], manifest)
    real = training.train

    def noisy(*args):
        result = real(*args)
        with torch.no_grad():
            next(result.model.parameters()).add_(1e-3)
        return result

    monkeypatch.setattr(pl.representation.training, "train", noisy)
    [row] = pretrained.verify([_tiny()], manifest)
    assert not row["identical"]


def _dummy_build(path, built):
    def build():
        built.append(path)
        cache.write_checkpoint(path, {"schema_version": 1, "log": []}, {"w": torch.ones(3)})
        return "built"

    return build


def _dummy_load(found):
    cache.read_checkpoint(found, 1, ("log",), {})
    return str(found)


def test_the_switch_turns_shipped_files_off(tmp_cache, shipped, monkeypatch):
    path = cache.checkpoint_path("models", "demo", {"a": 1})
    ship = shipped_path(path)
    cache.write_checkpoint(ship, {"schema_version": 1, "log": []}, {"w": torch.zeros(3)})
    built = []
    assert load_or_build(path, _dummy_load, _dummy_build(path, built)) == str(ship)
    monkeypatch.setenv("PCLAST_PRETRAINED", "off")
    assert load_or_build(path, _dummy_load, _dummy_build(path, built)) == "built"
    assert built == [path]
    monkeypatch.setenv("PCLAST_PRETRAINED", "maybe")
    with pytest.raises(ValueError, match="PCLAST_PRETRAINED must be 'on' or 'off'; got 'maybe'"):
        load_or_build(path, _dummy_load, _dummy_build(path, built))


def test_a_damaged_shipped_file_is_an_error_never_replaced(tmp_cache, shipped):
    path = cache.checkpoint_path("models", "demo", {"a": 1})
    ship = shipped_path(path)
    cache.write_checkpoint(ship, {"schema_version": 1, "log": []}, {"w": torch.arange(64.0)})
    data = bytearray(ship.read_bytes())
    data[len(data) // 2] ^= 0xFF
    ship.write_bytes(bytes(data))
    built = []
    with pytest.raises(ValueError, match=str(ship)):
        load_or_build(path, _dummy_load, _dummy_build(path, built))
    assert built == [] and ship.read_bytes() == bytes(data)


def test_half_state_keeps_what_float16_cannot_hold():
    state = {
        "small": torch.tensor([0.5, -2.0]),
        "huge": torch.tensor([1e6]),
        "n": torch.tensor([3]),
    }
    half = pretrained.half_state(state)
    assert half["small"].dtype == torch.float16 and half["huge"].dtype == torch.float32
    assert half["n"].dtype == torch.int64


def test_the_shipped_files_match_their_manifest_and_fit_the_budget():
    manifest = pretrained.read_manifest()
    assert set(manifest["artifacts"]) <= set(shipped_models.artifacts())
    for entry in manifest["artifacts"].values():
        for name, facts in entry["files"].items():
            file = cache.shipped_dir() / name
            assert facts == {"sha256": pretrained.file_sha256(file), "bytes": file.stat().st_size}
    assert pretrained.shipped_bytes(manifest) <= pretrained.SIZE_LIMIT
    on_disk = {str(p.relative_to(cache.shipped_dir())) for p in cache.shipped_dir().glob("*/*.pt")}
    listed = {name for entry in manifest["artifacts"].values() for name in entry["files"]}
    assert on_disk == listed


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["verify", "nope"], "unknown artifacts ['nope']"),
        (["pack", "hallway-model", "hallway-model"], "an artifact named twice"),
        (["list", "hallway-model"], "list takes no artifact names"),
        (["remove"], "invalid choice: 'remove'"),
    ],
)
def test_the_command_line_refuses_bad_usage(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        pretrained.main(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_the_quick_profile_loads_the_shipped_model_of_every_preset(monkeypatch):
    # The notebooks' models are the paper's in both profiles, so the tests never train them.
    monkeypatch.delenv(cache.PRETRAINED_SWITCH, raising=False)
    quick = pl.Settings.for_profile("quick")
    with trace_checkpoints() as found:
        for name in pl.PRESETS:
            pl.get_model(name, quick.model, quick.train, quick.data)
    assert [(path.parent.name, how) for path, how in found] == [("models", "shipped")] * 3


def test_notebook_06_loads_the_shipped_vae_table(monkeypatch):
    from pclast_lite.baselines.vae import get_vae_table

    monkeypatch.delenv(cache.PRETRAINED_SWITCH, raising=False)
    full = pl.Settings.for_profile("full")
    with trace_checkpoints() as found:
        table, losses = get_vae_table(pl.get_dataset("hallway", full.planning_data), full.rig, 0)
    assert [(path.parent.name, how) for path, how in found] == [("baselines", "shipped")]
    assert table.shape == (100 * 100, full.rig.vae_latent) and table.dtype == np.float32
    assert set(losses) == {"reconstruction", "kl"}
