import hashlib
import json

import numpy as np
import pytest

import pclast_lite as pl
import pclast_lite.data.maze as data
from pclast_lite import HALLWAY, ROOMS, SPIRAL, DataConfig, Maze
from pclast_lite.core.io import arrays_sha256, json_sha256
from pclast_lite.data.maze import SCHEMA_VERSION, collect, dataset_path, get_dataset, load, save

N = 2000


@pytest.fixture(scope="module")
def hallway_data():
    return collect(HALLWAY, N, seed=7)


def _meta(path):
    with np.load(path) as archive:
        return json.loads(str(archive["meta"]))


def _arrays(path):
    with np.load(path) as archive:
        return {k: archive[k] for k in archive.files}


def _resave(path, **arrays):
    # Re-sign an edited meta record, so that a test reaches the check behind the checksum.
    if "meta" in arrays:
        meta = json.loads(str(arrays["meta"]))
        meta["meta_sha256"] = json_sha256({k: v for k, v in meta.items() if k != "meta_sha256"})
        arrays["meta"] = np.array(json.dumps(meta))
    with open(path, "wb") as handle:
        np.savez_compressed(handle, **arrays)


def test_collect_shapes_and_consistency(hallway_data):
    ds = hallway_data
    assert len(ds) == N
    assert ds.states.shape == (N + 1, 2)
    assert ds.actions.shape == (N, 2)
    assert ds.states.dtype == ds.actions.dtype == np.float64
    assert np.all(np.abs(ds.actions) <= 0.2)
    np.testing.assert_array_equal(ds.positions, ds.states[:-1])
    np.testing.assert_array_equal(ds.next_positions, ds.states[1:])
    # the walk is the maze's own dynamics
    np.testing.assert_array_equal(HALLWAY.walk(ds.states[0], ds.actions), ds.states)
    assert ds.observations(np.array([0, 5])).shape == (2, 1, 100, 100)


def test_collect_is_deterministic(tmp_path, hallway_data):
    again = collect("hallway", N, seed=7)
    assert again.states.tobytes() == hallway_data.states.tobytes()
    assert again.actions.tobytes() == hallway_data.actions.tobytes()
    first = save(hallway_data, tmp_path / "a.npz")
    second = save(again, tmp_path / "b.npz")
    assert _meta(first)["sha256"] == _meta(second)["sha256"] == hallway_data.sha256
    a, b = _arrays(first), _arrays(second)
    assert arrays_sha256([a["states"], a["actions"]]) == arrays_sha256([b["states"], b["actions"]])


def test_different_seed_differs(hallway_data):
    other = collect(HALLWAY, N, seed=8)
    assert not np.array_equal(other.actions, hallway_data.actions)
    assert not np.array_equal(other.states[0], hallway_data.states[0])
    assert other.sha256 != hallway_data.sha256


def test_save_load_round_trip(tmp_path, hallway_data):
    path = save(hallway_data, tmp_path / "sub" / "d.npz")
    assert path == tmp_path / "sub" / "d.npz"
    loaded = load(path, maze=HALLWAY)
    np.testing.assert_array_equal(loaded.states, hallway_data.states)
    np.testing.assert_array_equal(loaded.actions, hallway_data.actions)
    assert loaded.seed == 7
    assert loaded.maze == HALLWAY
    assert load(path).maze == HALLWAY
    meta = _meta(path)
    assert meta["schema_version"] == SCHEMA_VERSION
    assert meta["num_transitions"] == N
    assert meta["maze"] == HALLWAY.to_dict()


def test_atomic_write_leaves_no_temp_files(tmp_path, hallway_data):
    save(hallway_data, tmp_path / "d.npz")
    save(hallway_data, tmp_path / "d.npz")  # overwrite too
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.npz"]
    assert not list(tmp_path.rglob("*.tmp"))


def test_load_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        load(tmp_path / "nothing.npz")


@pytest.mark.parametrize(
    "content",
    [
        b"",
        b"PK\x03\x04 this is not really a zip",
        b"hello, I am a text file\n",
    ],
    ids=["empty", "bad-zip", "text"],
)
def test_load_non_npz_file(tmp_path, content):
    path = tmp_path / "bad.npz"
    path.write_bytes(content)
    with pytest.raises(ValueError) as error:
        load(path)
    assert "bad.npz" in str(error.value)
    assert "npz" in str(error.value).replace("bad.npz", "")


def test_load_npy_file_is_a_value_error(tmp_path):
    path = tmp_path / "bad.npy"
    np.save(path, np.zeros((3, 2)))
    with pytest.raises(ValueError, match=r"bad\.npy"):
        load(path)


@pytest.mark.parametrize("drop", ["states", "actions", "meta"])
def test_load_missing_arrays(tmp_path, hallway_data, drop):
    path = save(hallway_data, tmp_path / "d.npz")
    arrays = _arrays(path)
    del arrays[drop]
    _resave(path, **arrays)
    with pytest.raises(ValueError, match=drop):
        load(path)


def test_load_wrong_schema_version(tmp_path, hallway_data):
    path = save(hallway_data, tmp_path / "d.npz")
    arrays = _arrays(path)
    meta = json.loads(str(arrays["meta"]))
    meta["schema_version"] = SCHEMA_VERSION + 1
    arrays["meta"] = np.array(json.dumps(meta))
    _resave(path, **arrays)
    with pytest.raises(ValueError, match="schema version"):
        load(path)


def test_load_shape_mismatch(tmp_path, hallway_data):
    path = save(hallway_data, tmp_path / "d.npz")
    arrays = _arrays(path)
    arrays["states"] = arrays["states"][:-1]
    _resave(path, **arrays)
    with pytest.raises(ValueError, match=r"expected states"):
        load(path)


def test_load_dtype_mismatch(tmp_path, hallway_data):
    path = save(hallway_data, tmp_path / "d.npz")
    arrays = _arrays(path)
    arrays["actions"] = arrays["actions"].astype(np.float32)
    _resave(path, **arrays)
    with pytest.raises(ValueError, match="float64"):
        load(path)


@pytest.mark.parametrize("which", ["states", "actions"])
def test_load_checksum_mismatch(tmp_path, hallway_data, which):
    path = save(hallway_data, tmp_path / "d.npz")
    arrays = _arrays(path)
    arrays[which] = arrays[which].copy()
    arrays[which][10, 0] += 1e-9
    _resave(path, **arrays)
    with pytest.raises(ValueError, match="checksum"):
        load(path)


def test_load_wrong_maze(tmp_path, hallway_data):
    path = save(hallway_data, tmp_path / "d.npz")
    with pytest.raises(ValueError, match="rooms"):
        load(path, maze=ROOMS)
    renamed = Maze(walls=HALLWAY.walls, name="other")
    with pytest.raises(ValueError):
        load(path, maze=renamed)


def test_get_dataset_caches(tmp_cache, monkeypatch):
    config = DataConfig(num_transitions=N, seed=3)
    first = get_dataset("rooms", config)
    path = dataset_path(ROOMS, N, 3)
    assert path.is_file()
    assert tmp_cache in path.parents
    digest = hashlib.sha256(path.read_bytes()).hexdigest()

    def boom(*args, **kwargs):
        raise AssertionError("collect called although the dataset is cached")

    monkeypatch.setattr(data, "collect", boom)
    second = get_dataset(ROOMS, config)
    np.testing.assert_array_equal(second.states, first.states)
    np.testing.assert_array_equal(second.actions, first.actions)
    assert hashlib.sha256(path.read_bytes()).hexdigest() == digest
    # a different seed is a different file, so it must collect
    with pytest.raises(AssertionError, match="collect called"):
        get_dataset(ROOMS, DataConfig(num_transitions=N, seed=4))


def test_get_dataset_explicit_root(tmp_path, tmp_cache):
    get_dataset(SPIRAL, DataConfig(num_transitions=50, seed=0), root=tmp_path / "root")
    assert dataset_path(SPIRAL, 50, 0, tmp_path / "root").is_file()
    assert not tmp_cache.exists()


def test_get_dataset_corrupt_cache_raises(tmp_cache):
    config = DataConfig(num_transitions=100, seed=0)
    path = dataset_path(HALLWAY, 100, 0)
    path.parent.mkdir(parents=True)
    path.write_bytes(b"corrupt")
    with pytest.raises(ValueError):
        get_dataset(HALLWAY, config)
    assert path.read_bytes() == b"corrupt"


def test_load_rejects_walk_from_other_dynamics(tmp_path, hallway_data):
    path = save(hallway_data, tmp_path / "d.npz")
    assert _meta(path)["dynamics"] == HALLWAY.dynamics_fingerprint
    arrays = _arrays(path)
    meta = json.loads(str(arrays["meta"]))
    meta["dynamics"] = "0" * 12
    arrays["meta"] = np.array(json.dumps(meta))
    _resave(path, **arrays)
    with pytest.raises(ValueError, match="another version of the stepping code"):
        load(path)


def test_dataset_path_names():
    a = dataset_path(HALLWAY, 10, 1)
    fingerprints = f"{HALLWAY.fingerprint}-{HALLWAY.dynamics_fingerprint}"
    assert a.name == f"hallway-{fingerprints}-n10-s1.npz"
    assert a != dataset_path(HALLWAY, 10, 2) != dataset_path(HALLWAY, 11, 1)


def test_coverage_and_visits(hallway_data):
    coverage = hallway_data.coverage()
    assert 0.0 < coverage <= 1.0
    visits = hallway_data.visits()
    assert visits.shape == (100, 100)
    assert visits.sum() == N + 1
    x, y = hallway_data.states[0]
    assert visits[99 - int(y * 100), int(x * 100)] >= 1
    longer = collect(HALLWAY, 4 * N, seed=7)  # same start and prefix, more cells
    assert longer.coverage() >= coverage


def test_coverage_of_tiny_walk_is_small():
    tiny = collect(Maze(walls=[]), 1, seed=0)
    free_cells = 98 * 98  # the open square's border cells have centres inside the boundary wall
    assert round(tiny.coverage() * free_cells) in (1, 2)


def test_dataset_states_are_free(hallway_data):
    assert np.all(HALLWAY.is_free(hallway_data.states))
    for maze in (ROOMS, SPIRAL):
        assert np.all(maze.is_free(collect(maze, N, seed=1).states))


@pytest.mark.parametrize(("n", "seed"), [(0, 0), (-5, 0), (10, -1), (2.5, 0)])
def test_collect_bad_arguments(n, seed):
    with pytest.raises(ValueError):
        collect(HALLWAY, n, seed)


def test_get_dataset_without_a_config_is_the_papers_walk_in_any_profile(tmp_cache, monkeypatch):
    # No environment fallback: the default is the paper's 500K walk with seed 0,
    # whatever PCLAST_PROFILE says; a short stand-in walk keeps the test fast.
    asked = []

    def short_walk(maze, num_transitions, seed):
        asked.append((num_transitions, seed))
        return collect(maze, 50, seed)

    monkeypatch.setattr(data, "collect", short_walk)
    monkeypatch.setattr(data, "save", lambda dataset, path: path)
    for profile in ("quick", "full"):
        monkeypatch.setenv("PCLAST_PROFILE", profile)
        walk = pl.get_dataset("hallway")
        assert len(walk) == 50 and walk.maze == pl.HALLWAY
    assert asked == [(500_000, 0)] * 2
