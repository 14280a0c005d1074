"""Bad input to the newer parts is refused with a clear error before any work or state change.

Each case is a regression test of one way a careful user broke the library: the error says what
was wrong and what is accepted, no file is written and no environment, generator or cache
changes.
"""

import dataclasses
import zipfile

import numpy as np
import pytest

import pclast_lite as pl
from pclast_lite.core.config.planning import AbstractionConfig, EvalConfig, PlannerConfig
from pclast_lite.core.config.settings import Settings
from pclast_lite.core.config.studies import AblationConfig, ArmConfig, ExoConfig
from pclast_lite.core.outputs import save_figure
from pclast_lite.data import arm as arm_data
from pclast_lite.data import exo as exo_data
from pclast_lite.data import maze as maze_data
from pclast_lite.envs.arm import PlanarArm
from pclast_lite.envs.arm_reach import ArmReachEnv
from pclast_lite.envs.exo_maze import ExoMazeEnv
from pclast_lite.evaluation.metrics import kmeans
from pclast_lite.experiments import planner_rows
from pclast_lite.experiments.ablations import AblationRun
from pclast_lite.planning.hierarchy import build_hierarchy

QUICK = Settings.for_profile("quick")
EXO = dataclasses.replace(QUICK.exo, walk_transitions=200, quality_transitions=200)


def _flip_a_compressed_byte(path):
    # A byte in the middle of the first array's compressed data: the archive still opens, and
    # only inflating that member fails (zlib.error before the fix).
    with zipfile.ZipFile(path) as archive:
        info = archive.infolist()[0]
    data = bytearray(path.read_bytes())
    data[info.header_offset + 30 + len(info.filename) + info.compress_size // 2] ^= 0xFF
    path.write_bytes(bytes(data))


@pytest.mark.parametrize(
    ("save", "load"),
    [
        (lambda p: maze_data.save(pl.collect("hallway", 300, 0), p), maze_data.load),
        (
            lambda p: exo_data.save_exo(exo_data.collect_exo("hallway", "random", 300, EXO, 0), p),
            exo_data.load_exo,
        ),
        (
            lambda p: arm_data.save_arm(arm_data.collect_arm(PlanarArm(), 300, 0), p),
            arm_data.load_arm,
        ),
    ],
    ids=["maze", "exo", "arm"],
)
def test_a_corrupt_byte_in_any_dataset_is_a_value_error_naming_the_file(tmp_path, save, load):
    path = tmp_path / "walk.npz"
    save(path)
    _flip_a_compressed_byte(path)
    with pytest.raises(ValueError, match=r"walk\.npz"):
        load(path)


def _no_work(*args, **kwargs):
    raise AssertionError("work started before the arguments were checked")


@pytest.mark.parametrize(
    ("rows", "settings", "error", "match"),
    [
        (["7-level + PCLaSt"], QUICK, ValueError, "unknown planner rows"),
        ([], QUICK, ValueError, "non-empty list"),
        ("5-level + PCLaSt", QUICK, ValueError, "non-empty list"),
        (["2-level + PCLaSt", "2-level + PCLaSt"], QUICK, ValueError, "twice"),
        (
            ["5-level + PCLaSt"],
            dataclasses.replace(QUICK, abstraction=AbstractionConfig(clusters=(8,))),
            ValueError,
            "more levels than the 2",
        ),
        (["2-level + PCLaSt"], None, TypeError, "settings must be a Settings"),
    ],
)
def test_planner_rows_are_checked_before_any_dataset_or_model(
    rows, settings, error, match, monkeypatch
):
    monkeypatch.setattr(planner_rows, "get_dataset", _no_work)
    monkeypatch.setattr(planner_rows, "planner_networks", _no_work)
    with pytest.raises(error, match=match):
        planner_rows.evaluate_rows("hallway", 0, rows, settings)


def test_a_refused_exo_step_moves_no_distractor_and_draws_nothing():
    env = ExoMazeEnv("hallway")
    env.reset(seed=0)
    before, state = env.distractor_positions.copy(), env.np_random.bit_generator.state
    with pytest.raises(ValueError, match="finite"):
        env.step([np.nan, 0.0])
    np.testing.assert_array_equal(env.distractor_positions, before)
    assert env.np_random.bit_generator.state == state


@pytest.mark.parametrize(
    ("env", "good_goal", "bad_goal"),
    [
        (pl.PointMazeEnv("hallway"), (0.9, 0.1), (0.5, 0.5)),
        (ArmReachEnv(), None, (0.0, 0.0, 0.0)),
    ],
    ids=["maze", "arm"],
)
def test_a_refused_reset_leaves_the_episode_as_it_was(env, good_goal, bad_goal):
    env.reset(seed=0, options={} if good_goal is None else {"goal": good_goal})
    env.step(np.array([0.1, 0.0]))
    env.step(np.array([0.0, 0.1]))
    position, goal, steps = env.position, env.goal, env._steps
    state = env.np_random.bit_generator.state
    with pytest.raises(ValueError, match="goal"):
        env.reset(seed=5, options={"goal": bad_goal})
    np.testing.assert_array_equal(env.position, position)
    np.testing.assert_array_equal(env.goal, goal)
    assert env._steps == steps and env.np_random.bit_generator.state == state


@pytest.mark.parametrize(
    ("options", "error", "match"),
    [
        ({"start": ("0.1", "0.1")}, ValueError, "real numbers"),
        ({"start": (0.1 + 1j, 0.1)}, ValueError, "real numbers"),
        ({"start": (True, 0.1)}, ValueError, "real numbers"),
        ("start", TypeError, "options must be a dict"),
    ],
)
def test_reset_options_must_be_real_points_in_a_dict(options, error, match):
    env = pl.PointMazeEnv("hallway")
    with pytest.raises(error, match=match):
        env.reset(options=options)


def test_a_step_before_the_first_reset_is_refused():
    from gymnasium.error import ResetNeeded

    for env in (pl.PointMazeEnv("hallway"), ExoMazeEnv("hallway"), ArmReachEnv()):
        with pytest.raises(ResetNeeded, match="reset"):
            env.step(np.zeros(2))


def test_a_walk_saved_under_another_path_is_never_returned(tmp_cache):
    for seed in (0, 1):
        assert exo_data.get_exo_dataset("hallway", "random", 200, EXO, seed=seed).seed == seed
    path_0, path_1 = (next((tmp_cache / "exo").glob(f"*-s{s}-*.npz")) for s in (0, 1))
    path_0.write_bytes(path_1.read_bytes())  # the seed-1 walk under the seed-0 name
    with pytest.raises(ValueError, match="seed 1"):
        exo_data.get_exo_dataset("hallway", "random", 200, EXO, seed=0)

    box = PlanarArm(((0.55, 0.45, 0.75, 0.6),))
    config = pl.DataConfig(num_transitions=200, seed=0)
    arm_data.get_arm_dataset(box, config)
    plain_path = next((tmp_cache / "arm").glob("*.npz"))
    arm_data.get_arm_dataset(PlanarArm(), config)
    plain = next(p for p in (tmp_cache / "arm").glob("*.npz") if p != plain_path)
    plain.write_bytes(plain_path.read_bytes())  # the obstacle arm's walk under the plain name
    with pytest.raises(ValueError, match="obstacles"):
        arm_data.get_arm_dataset(PlanarArm(), config)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: EvalConfig(budget_factor=1e300), "budget_factor"),
        (lambda: EvalConfig(budget_extra=2**70), "budget_extra"),
        (lambda: EvalConfig(budget_extra=True), "budget_extra"),
        (lambda: EvalConfig(mazes="hallway"), "tuple of str"),
        (lambda: EvalConfig(training_seeds=(0, 0)), "twice"),
        (lambda: AblationConfig(mazes="hallway"), "tuple of str"),
        (lambda: AblationConfig(mazes=("nope",)), "taken from"),
        (lambda: AblationConfig(seeds=(0, 0)), "twice"),
        (lambda: AblationConfig(cluster_counts=()), "non-empty"),
        (lambda: AblationConfig(map_variants=()), "non-empty"),
        (lambda: AblationConfig(k_max_values=()), "non-empty"),
        (lambda: ExoConfig(maze="nope"), "presets"),
        (lambda: ArmConfig(obstacles=((2, 2, 3, 3),)), "x_min"),
        (lambda: ArmConfig(planner_rows=("x",)), "planner_rows must be taken from"),
        (lambda: ArmConfig(planner_rows="2-level + PCLaSt"), "tuple of str"),
        (lambda: ArmConfig(planner_rows=("2-level + PCLaSt",) * 2), "twice"),
        (lambda: ExoMazeEnv("hallway", layout_seed=-1), "layout_seed"),
        (lambda: ExoMazeEnv("hallway", layout_seed=1.5), "layout_seed"),
        (lambda: ExoMazeEnv("hallway", layout_seed=None), "layout_seed"),
        (lambda: ExoMazeEnv("hallway", layout_seed="a"), "layout_seed"),
        (lambda: ExoMazeEnv("hallway", layout_seed=True), "layout_seed"),
        (lambda: pl.Maze(walls=[], name="nl\n"), "name"),
        (lambda: PlanarArm(((0.0, 0.0, 1.0, 1.0),)), "base"),
        (lambda: ArmReachEnv(obstacles=((0.4, 0.0, 0.6, 0.05),)), "base"),
        (lambda: kmeans(np.zeros((100, 2)), 4, seed=0), "distinct"),
        (lambda: kmeans(np.zeros((100, 2)), 0, seed=0), "positive int"),
    ],
)
def test_configs_and_constructors_refuse_nonsense(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_figure_names_with_a_newline_are_refused(tmp_output):
    import matplotlib.pyplot as plt

    fig = plt.figure()
    with pytest.raises(ValueError, match="NN_topic"):
        save_figure(fig, "00_name\n", QUICK)
    plt.close(fig)
    assert not tmp_output.exists() or not any(tmp_output.rglob("*.png"))


def test_wrong_types_are_type_errors_that_name_the_argument(tiny_model):
    walk = np.random.default_rng(0).normal(size=(500, 4))
    cases = [
        (lambda: pl.Planner(tiny_model, "paper"), "config must be a PlannerConfig"),
        (lambda: pl.Planner(tiny_model, QUICK), "config must be a PlannerConfig"),
        (lambda: pl.Planner(None, PlannerConfig()), "model must be a PclastModel"),
        (lambda: pl.evaluation_set("hallway", None), "config must be a EvalConfig"),
        (lambda: build_hierarchy(walk, None), "config must be a AbstractionConfig"),
        (lambda: exo_data.get_exo_dataset("hallway", "random", 200, None), "config must be"),
        (lambda: AblationRun("clusters", 8, "hallway", 0), "value must be a str"),
    ]
    for make, match in cases:
        with pytest.raises(TypeError, match=match):
            make()


def test_the_planner_refuses_nan_images(tiny_model):
    planner = pl.Planner(tiny_model, PlannerConfig(networks="joint"))
    image = np.zeros(tiny_model.observation_shape, dtype=np.float32)
    planner.reset(image)
    image[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        planner.act(image)
    with pytest.raises(ValueError, match="NaN"):
        planner.reset(image)
