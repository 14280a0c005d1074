"""Issue 34: the first-layer diagnostics, the remedies for kept distractors (weight decay, group
lasso, vector quantisation) with their defaults unchanged, and the distractor study's runner."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import torch

import pclast_lite as pl
from pclast_lite.__main__ import main as command_line
from pclast_lite.core.config.representation import ModelConfig, TrainConfig
from pclast_lite.core.config.studies import ExoConfig
from pclast_lite.core.io import json_sha256
from pclast_lite.data.exo import collect_exo
from pclast_lite.envs.exo_maze import tile_layout
from pclast_lite.experiments import distractors, first_layer, runner
from pclast_lite.experiments.distractors import DistractorRun
from pclast_lite.experiments.first_layer import (
    AGENT,
    EMPTY,
    SHARED,
    first_layer_norms,
    group_pixel_norms,
    lit_pixels,
    norm_ratios,
    pixel_groups,
    pixel_weights,
    tile_pixels,
    walk_groups,
)
from pclast_lite.representation.encoders import (
    IMAGE_PIXELS,
    POOL_FACTORS,
    CompactEncoder,
    MixerEncoder,
)
from pclast_lite.representation.losses import group_lasso_step
from pclast_lite.representation.networks import PclastModel, QuantizedEncoder, VectorQuantizer
from pclast_lite.representation.registry import get_representation, inverse_model_configs
from pclast_lite.representation.training import initial_model, sample_batch, train, training_step

pytestmark = pytest.mark.usefixtures("one_torch_thread")

ROOT = Path(__file__).resolve().parents[1]

SMALL = ModelConfig(latent_dim=8, inverse_hidden=8, map_hidden=8, map_dim=3, forward_hidden=8)
"""Small heads; φ's first layer is the full compact encoder's (its rows are what is tested)."""

TINY_EXO = ExoConfig(
    walk_transitions=600, representation_steps=3, batch_size=32, probe_steps=10, distractors=1
)


@pytest.fixture(scope="module")
def walk():
    return collect_exo("hallway", "random", 300, TINY_EXO, seed=0)


def _fine_rows(model):
    """The per-pixel table (pooling factor 1) of φ's first layer, detached."""
    return model.encoder.tables[POOL_FACTORS.index(1)].detach().clone()


# --- defaults: every existing key and result stays valid ---------------------------------------


def test_default_configs_keep_their_digests_and_the_committed_exo_record():
    # Digests of the configurations before the remedies existed: the cache keys of every
    # trained model (exo, planning and ablation models) are built from these dicts.
    assert json_sha256(ModelConfig().to_dict()).startswith("81d8142231ab95a1")
    default_train = TrainConfig(steps=1500, batch_size=512, lr=1e-3, seed=0)
    assert json_sha256(default_train.to_dict()).startswith("bd584ab26ef36f10")
    assert json_sha256(ExoConfig().to_dict()).startswith("db3f83ff5a5d1503")
    record = json.loads((ROOT / "results" / "07_exogenous_noise.json").read_text())
    assert record["config"]["exo"] == ExoConfig().to_dict()
    model_config, train_config = inverse_model_configs("acro", ExoConfig())
    assert model_config == ModelConfig() and train_config == default_train


def test_a_remedy_is_recorded_and_changes_the_model_key():
    exo = ExoConfig(encoder_weight_decay=1.0, group_lasso=2.0, vq_codes=16)
    assert exo.remedies == {"encoder_weight_decay": 1.0, "group_lasso": 2.0, "vq_codes": 16}
    assert ExoConfig().remedies == {}
    model_config, train_config = inverse_model_configs("acro", exo)
    assert model_config.to_dict()["vq_codes"] == 16
    assert train_config.to_dict()["encoder_weight_decay"] == 1.0
    assert train_config.to_dict()["first_layer_group_lasso"] == 2.0
    assert json_sha256(train_config.to_dict()) != json_sha256(
        inverse_model_configs("acro", ExoConfig())[1].to_dict()
    )


@pytest.mark.parametrize(
    "make",
    [
        lambda: TrainConfig(encoder_weight_decay=-1.0),
        lambda: TrainConfig(first_layer_group_lasso=float("nan")),
        lambda: ModelConfig(vq_codes=-1),
        lambda: ModelConfig(vq_codes=8, encoder="mixer"),
        lambda: ExoConfig(group_lasso=1),  # an int where a float is meant
        lambda: ExoConfig(vq_codes=1.5),
    ],
)
def test_bad_remedy_settings_are_refused(make):
    with pytest.raises(ValueError):
        make()


def test_the_contrastive_representations_refuse_a_remedy(walk):
    with pytest.raises(ValueError, match="apply to"):
        get_representation("driml", walk, dataclasses.replace(TINY_EXO, group_lasso=1.0))


# --- the remedies ----------------------------------------------------------------------------


def test_without_a_remedy_nothing_shrinks_the_rows_of_pixels_never_lit(walk):
    unlit = ~lit_pixels(walk.observation_index(np.arange(len(walk.states))))
    start = _fine_rows(initial_model(SMALL, 0)[0])
    trained = _fine_rows(train(walk, SMALL, TrainConfig(steps=4, batch_size=16)).model)
    assert torch.equal(trained[unlit], start[unlit])
    assert not torch.equal(trained[~unlit], start[~unlit])


def test_the_group_lasso_shrinks_each_unlit_row_by_lr_times_strength_per_step(walk):
    steps, lr, strength = 4, 1e-3, 100.0
    unlit = ~lit_pixels(walk.observation_index(np.arange(len(walk.states))))
    start = _fine_rows(initial_model(SMALL, 0)[0])
    config = TrainConfig(steps=steps, batch_size=16, first_layer_group_lasso=strength)
    trained = _fine_rows(train(walk, SMALL, config).model)
    expected = (start[unlit].norm(dim=1) - steps * lr * strength).clamp_min(0.0)
    torch.testing.assert_close(trained[unlit].norm(dim=1), expected, atol=1e-5, rtol=1e-5)
    # The direction of a row is kept: the proximal step only scales it.
    cosine = torch.nn.functional.cosine_similarity(trained[unlit], start[unlit], dim=1)
    assert cosine.min() > 1 - 1e-5


def test_the_group_lasso_step_zeroes_a_row_whose_norm_is_below_the_amount():
    torch.manual_seed(0)
    encoder = CompactEncoder(latent_dim=4, hidden_dim=3)
    with torch.no_grad():
        for table in encoder.tables:
            table.zero_()
            table[0] = torch.tensor([0.3, 0.4, 0.0])  # norm 0.5
            table[1] = torch.tensor([3.0, 4.0, 0.0])  # norm 5
    group_lasso_step(encoder, 1.0)
    for table in encoder.tables:
        assert torch.equal(table[0], torch.zeros(3))
        torch.testing.assert_close(table[1], torch.tensor([2.4, 3.2, 0.0]))
    with pytest.raises(TypeError):
        group_lasso_step(MixerEncoder(latent_dim=4), 1.0)
    with pytest.raises(ValueError):
        group_lasso_step(encoder, -1.0)


def test_weight_decay_shrinks_phi_geometrically_and_leaves_the_other_networks(walk):
    steps, lr, decay = 4, 1e-3, 50.0
    unlit = ~lit_pixels(walk.observation_index(np.arange(len(walk.states))))
    model0 = initial_model(SMALL, 0)[0]
    config = TrainConfig(steps=steps, batch_size=16, encoder_weight_decay=decay)
    model = train(walk, SMALL, config).model
    torch.testing.assert_close(
        _fine_rows(model)[unlit], _fine_rows(model0)[unlit] * (1 - lr * decay) ** steps
    )
    # k ~ U(1, K_max): row 0 of f_AC's k embedding gets no gradient; undecayed, it is unchanged.
    assert torch.equal(model.inverse.k_embedding.weight[0], model0.inverse.k_embedding.weight[0])


def test_the_quantizer_returns_codes_with_the_straight_through_gradient():
    torch.manual_seed(0)
    quantizer = VectorQuantizer(codes=4, dim=3).train()
    z = torch.randn(10, 3, requires_grad=True)
    out = quantizer(z)
    assert out.shape == (10, 3) and bool(quantizer.initialised)
    # Initialised from the first batch: every code is one of its latents.
    assert all((quantizer.codebook[i] == z.detach()).all(dim=1).any() for i in range(4))
    # Every output is a code (up to the rounding of z + (e − z)).
    assert torch.cdist(out.detach(), quantizer.codebook.detach()).min(dim=1).values.max() < 1e-6
    out.sum().backward()
    torch.testing.assert_close(z.grad, torch.ones(10, 3))
    loss = quantizer.take_loss()
    assert loss.item() > 0 and quantizer.take_loss().item() == 0.0
    with torch.no_grad():
        quantizer(z)
    assert quantizer.pending == []


def test_the_quantizer_loss_is_a_coordinate_mean_and_idle_codes_restart():
    torch.manual_seed(0)
    quantizer = VectorQuantizer(codes=2, dim=4, commitment=0.5).train()
    with torch.no_grad():
        quantizer(torch.zeros(3, 4))  # initialises the codebook: every code at 0
        quantizer.codebook[1] = 100.0  # far from every latent: never chosen
    z = torch.ones(3, 4, requires_grad=True)
    quantizer(z)
    # Code 0 (at 0) for every latent at 1: both terms are mean((1 − 0)²) = 1.
    assert quantizer.take_loss().item() == pytest.approx(1.0 + 0.5)
    for _ in range(quantizer.patience - 1):  # code 1 stays idle for `patience` passes in all
        quantizer(z)
    assert quantizer.codebook[1, 0].item() == 100.0
    quantizer(z)  # one pass more: it restarts at a latent of the batch
    assert torch.equal(quantizer.codebook[1].detach(), torch.ones(4))


def test_a_quantized_model_trains_and_its_features_are_codes(walk, tmp_cache):
    config = dataclasses.replace(SMALL, vq_codes=5)
    model = PclastModel(config)
    assert isinstance(model.encoder, QuantizedEncoder)
    index = torch.as_tensor(walk.observation_index(np.arange(40)))
    assert model.encoder.forward_indices(index).shape == (40, SMALL.latent_dim)
    exo = dataclasses.replace(TINY_EXO, vq_codes=5)
    representation = get_representation("acro", walk, exo)
    assert "vq_loss" in representation.log[-1]
    features = representation.features(walk.observation_index(np.arange(len(walk.states))))
    assert features.shape == (len(walk.states), ModelConfig().latent_dim)
    assert len(np.unique(features, axis=0)) <= 5
    # Reloaded from the cache, the codebook comes back with the weights.
    again = get_representation("acro", walk, exo)
    torch.testing.assert_close(
        again.encoder.quantizer.codebook, representation.encoder.quantizer.codebook
    )


def test_training_step_adds_the_quantizer_loss(walk):
    torch.manual_seed(0)
    model = PclastModel(dataclasses.replace(SMALL, vq_codes=3)).train()
    batch = sample_batch(len(walk), model.config, 16, np.random.default_rng(0))
    loss, log = training_step(model, walk, batch)
    assert log["vq_loss"] > 0 and model.encoder.quantizer.pending == []
    parts = 10 * log["inverse_mse"] + 0.01 * log["inverse_ce"] + log["map_loss"]
    parts += log["forward_nll"] + log["probe_mse"] + log["vq_loss"]
    assert loss.item() == pytest.approx(parts, rel=1e-5)


# --- the first-layer diagnostics -------------------------------------------------------------


def test_pixel_groups_partition_the_image_by_tile():
    tiles = tile_layout(4, 3, 0)
    groups = pixel_groups(4, tiles)
    assert list(groups) == [AGENT, "distractor_0", "distractor_1", "distractor_2", EMPTY]
    every = np.concatenate(list(groups.values()))
    assert len(every) == IMAGE_PIXELS and len(np.unique(every)) == IMAGE_PIXELS
    assert set(groups[AGENT].tolist()) == set(tile_pixels(4, 0).tolist())
    assert 0 in groups[AGENT] and 99 * 100 + 99 in groups["distractor_2"]  # tile 15: bottom right
    lit = np.zeros(IMAGE_PIXELS, dtype=bool)
    lit[[0, 1]] = True
    cut = pixel_groups(4, tiles, lit)
    assert cut[AGENT].tolist() == [0, 1] and len(cut[EMPTY]) == len(groups[EMPTY])


def test_walk_groups_hold_the_pixels_each_walker_lights(walk):
    groups = walk_groups(walk)
    index = walk.observation_index(np.arange(len(walk.states)))
    assert set(groups[AGENT].tolist()) == set(index[:, 0].tolist())
    assert set(groups["distractor_0"].tolist()) == set(index[:, 1].tolist())


def test_pixel_weights_are_the_first_layer_of_a_one_hot_image():
    torch.manual_seed(0)
    encoder = CompactEncoder(latent_dim=4, hidden_dim=6).eval()
    weights = pixel_weights(encoder)
    assert weights.shape == (IMAGE_PIXELS, 6)
    index = torch.tensor([[17, 4321], [9999, 0]])
    with torch.no_grad():
        direct = encoder.rest(encoder.bias + weights[index].sum(dim=1))
        torch.testing.assert_close(direct, encoder.forward_indices(index))


def test_first_layer_norms_report_each_group_and_the_shared_cells():
    encoder = CompactEncoder(latent_dim=4, hidden_dim=2)
    groups = pixel_groups(4, np.array([6, 11, 15]))
    with torch.no_grad():
        for table in encoder.tables:
            table.zero_()
        fine = encoder.tables[POOL_FACTORS.index(1)]
        fine[torch.as_tensor(groups["distractor_0"])] = torch.tensor([3.0, 4.0])
    norms = first_layer_norms(encoder, groups)
    assert set(norms) == {"pixel"} | {f"pool{f}" for f in POOL_FACTORS}
    assert norms["pixel"]["distractor_0"] == pytest.approx(5.0)
    assert norms["pixel"][AGENT] == 0.0 and norms["pool1"]["distractor_0"] == pytest.approx(5.0)
    # 25-pixel tiles: 20-pixel cells straddle them, 1-pixel cells never do.
    assert SHARED in norms["pool20"] and SHARED not in norms["pool1"]
    assert group_pixel_norms(encoder, groups) == norms["pixel"]
    with torch.no_grad():
        fine.mul_(0.5)
    ratios = norm_ratios(first_layer_norms(encoder, groups), norms)
    assert ratios["pixel"]["distractor_0"] == pytest.approx(0.5)


@pytest.mark.parametrize(
    ("call", "error"),
    [
        (lambda e: first_layer_norms(MixerEncoder(latent_dim=4), pixel_groups(4, [6])), TypeError),
        (lambda e: first_layer_norms(e, {"a": np.array([1, 2]), "b": np.array([2])}), ValueError),
        (lambda e: first_layer_norms(e, {"a": np.array([IMAGE_PIXELS])}), ValueError),
        (lambda e: first_layer_norms(e, {}), TypeError),
        (lambda e: first_layer_norms(e, {SHARED: np.array([1])}), ValueError),
        (lambda e: pixel_groups(3, np.array([1])), ValueError),
        (lambda e: pixel_groups(4, np.array([0, 5])), ValueError),
        (lambda e: pixel_groups(4, np.array([5]), lit=np.ones(10, dtype=bool)), ValueError),
        (lambda e: tile_pixels(4, 16), ValueError),
        (lambda e: lit_pixels(np.array([1.5])), ValueError),
        (lambda e: walk_groups("walk"), TypeError),
        (lambda e: norm_ratios({"pixel": {"a": 1.0}}, {"pixel": {"b": 1.0}}), ValueError),
    ],
)
def test_the_diagnostics_refuse_bad_input(call, error):
    with pytest.raises(error):
        call(CompactEncoder(latent_dim=4, hidden_dim=2))


# --- the study's runner ----------------------------------------------------------------------


@pytest.fixture
def tiny_settings(tmp_cache, tmp_output):
    return dataclasses.replace(pl.Settings.for_profile("quick"), exo=TINY_EXO)


def test_the_study_writes_one_record_per_variant_and_resumes(tiny_settings, monkeypatch):
    runs = [DistractorRun("today"), DistractorRun("group-lasso-10")]
    assert all(isinstance(run, runner.RunSpec) for run in runs)
    records = runner.run_sweep(runs, tiny_settings)
    folder = distractors.results_folder(tiny_settings)
    assert folder.parts[-3:] == ("results", "quick", "07_distractors")
    for run, record in zip(runs, records, strict=True):
        assert record["status"] == "ok", record["error"]
        assert set(runner.RECORD_KEYS) <= set(record)
        assert record == runner.load_record(folder / f"{run.run_id}.json", DistractorRun)
        probes = record["metrics"]["probes"]
        assert (
            record["metrics"]["acro_distractor_share"]
            == probes["acro"]["distractor_share_of_chance"]
        )
        assert set(probes) == {"acro", "pclast"}
        assert {"agent_px", "distractor_px", "distractor_share_of_chance"} <= set(probes["acro"])
        layer = record["metrics"]["first_layer"]
        assert set(layer) == {"initial", "trained", "trained_over_initial"}
        assert record["metrics"]["norm_log"][-1]["step"] == TINY_EXO.representation_steps
        assert record["versions"]["torch_threads"] == "1"
        assert record["config"]["exo"] == run.exo(tiny_settings).to_dict()
    lasso = records[1]["metrics"]["first_layer"]["trained_over_initial"]["pixel"]
    assert records[1]["config"]["train"]["first_layer_group_lasso"] == 10.0
    # Three steps of the group lasso cut every row by 0.03; nothing cuts the rows of today's.
    assert (
        lasso[EMPTY] < records[0]["metrics"]["first_layer"]["trained_over_initial"]["pixel"][EMPTY]
    )

    def must_not_run(*args):
        raise AssertionError("a finished run was run again")

    monkeypatch.setattr(runner, "run_one", must_not_run)
    assert runner.run_sweep(runs, tiny_settings) == records


def test_a_failed_variant_records_its_error_and_a_tampered_record_is_refused(
    tiny_settings, monkeypatch
):
    def broken(*args):
        raise RuntimeError("boom")

    monkeypatch.setattr(distractors, "execute", broken)
    (record,) = runner.run_sweep([DistractorRun("today")], tiny_settings)
    assert record["status"] == "failed" and "boom" in record["error"]
    path = distractors.results_folder(tiny_settings) / "today-s0.json"
    data = json.loads(path.read_text())
    data["seed"] = 3
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="checksum"):
        runner.load_record(path, DistractorRun)


@pytest.mark.parametrize(
    "argv",
    [
        ["bogus"],
        ["status", "--variants", "nope"],
        ["status", "--variants", "today", "today"],
        ["status", "--seeds", "-1"],
        ["status", "--seeds", "0", "0"],
        ["run", "--profile", "huge"],
    ],
)
def test_the_command_line_exits_2_on_usage_errors(argv, capsys):
    with pytest.raises(SystemExit) as exit_info:
        command_line(["distractors", *argv])
    assert exit_info.value.code == 2
    assert "usage" in capsys.readouterr().err


def test_status_reads_the_records_without_building_anything(tmp_output, capsys, monkeypatch):
    monkeypatch.setattr(distractors, "walk_of", lambda exo: pytest.fail("status built a walk"))
    argv = ["distractors", "status", "--profile", "quick", "--variants", "today"]
    assert command_line(argv) == 0
    out = capsys.readouterr().out
    assert "today" in out and "missing" in out


def test_the_committed_records_are_valid_runner_records():
    folder = distractors.results_folder(pl.Settings.for_profile("full"))
    runs = distractors.distractor_runs(pl.Settings.for_profile("full"))
    for run in runs:
        record = runner.load_record(folder / f"{run.run_id}.json", DistractorRun)
        assert record["status"] == "ok" and record["run"] == {"variant": run.variant, "seed": 0}


# --- why the distractors stay: the push and Adam's drift -------------------------------------


def test_the_push_is_zero_on_unlit_pixels_and_its_average_never_exceeds_one_batch(walk):
    model, _ = initial_model(SMALL, 0)
    groups = walk_groups(walk)
    push = first_layer.gradient_rms(model, walk, groups, 32, 4, seed=0)
    assert set(push) == set(groups)
    assert push[EMPTY] == {"rms": 0.0, "mean_rms": 0.0}
    for name in (AGENT, "distractor_0"):
        assert 0 < push[name]["mean_rms"] <= push[name]["rms"]
    assert all(p.grad is None or not p.grad.any() for p in model.parameters())  # left clean
    with pytest.raises(ValueError, match="batches"):
        first_layer.gradient_rms(model, walk, groups, 32, 1, seed=0)
    with pytest.raises(TypeError, match="PclastModel"):
        first_layer.gradient_rms(model.encoder, walk, groups, 32, 4, seed=0)


def test_adams_drift_on_pure_noise_ignores_the_noises_size_and_decay_stops_it():
    def drift(decay, scale):
        return first_layer.adam_noise_drift(1.0, 64, 1e-3, decay, 300, scale, seed=0, rows=8)

    assert drift(0.0, 1e-6) == pytest.approx(drift(0.0, 1.0), rel=0.02)
    assert drift(0.0, 1.0) > 1.0  # the walk moves the row away from its start
    norms = [drift(decay, 1.0) for decay in (0.0, 3.0, 10.0)]
    assert norms == sorted(norms, reverse=True) and norms[-1] < 1.0
    with pytest.raises(ValueError, match="scale > 0"):
        drift(0.0, 0.0)


def test_probe_cells_average_the_seeds_of_each_variant_and_name_bad_keys():
    def metrics(share):
        probe = {"agent_px": 4.0, "distractor_share_of_chance": share}
        return {"probes": {"acro": probe, "pclast": probe}}

    summaries = {("today", 0): metrics(0.5), ("today", 1): metrics(0.7), ("vq-256", 0): metrics(1)}
    cells = distractors.probe_cells(summaries, "acro", "distractor_share_of_chance")
    assert cells["today"] == pytest.approx((0.6, 0.1, 2))
    assert cells["vq-256"][0] == 1.0 and np.isnan(cells["vq-256"][1]) and cells["vq-256"][2] == 1
    with pytest.raises(ValueError, match="metric must be one of"):
        distractors.probe_cells(summaries, "acro", "agent")
    with pytest.raises(ValueError, match="representation must be one of"):
        distractors.probe_cells(summaries, "curl", "agent_px")


def test_distractor_rows_average_the_distractor_groups():
    pixel = {"agent": 9.0, "distractor_0": 1.0, "distractor_1": 3.0, "empty": 7.0}
    metrics = {"first_layer": {"initial": {"pixel": pixel}, "trained": {"pixel": pixel}}}
    assert distractors.distractor_rows(metrics, "trained") == 2.0
    with pytest.raises(ValueError, match="when must be"):
        distractors.distractor_rows(metrics, "final")


def test_the_three_seed_records_read_without_building_a_walk(monkeypatch):
    monkeypatch.setattr(distractors, "walk_of", lambda exo: pytest.fail("built a walk"))
    full = pl.Settings.for_profile("full")
    summaries = distractors.distractor_summaries(full, list(distractors.SEED_VARIANTS), [0, 1, 2])
    assert len(summaries) == 3 * len(distractors.SEED_VARIANTS)
    for (variant, seed), metrics in summaries.items():
        assert metrics["probes"]["acro"]["distractor_share_of_chance"] > 0, (variant, seed)
