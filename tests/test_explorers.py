"""The notebooks' explorers: each view on its own, and the widgets that redraw it."""

import dataclasses

import matplotlib.figure
import numpy as np
import pytest
import torch

import pclast_lite as pl
from pclast_lite.core.config.planning import AbstractionConfig, PlannerConfig
from pclast_lite.evaluation.harness import Episode
from pclast_lite.planning import low_level
from pclast_lite.planning.hierarchy import build_hierarchy
from pclast_lite.reporting import explorers, planner_explorer
from pclast_lite.reporting.ablation_tables import AblationRecords

pytestmark = pytest.mark.usefixtures("one_torch_thread")

SMALL = pl.ModelConfig(
    latent_dim=16, inverse_hidden=16, map_hidden=16, map_dim=4, forward_hidden=16
)


@pytest.fixture(scope="module")
def model():
    torch.manual_seed(0)
    return pl.PclastModel(SMALL).eval()


def test_walk_view_counts_the_cells_a_walk_visits():
    states = pl.HALLWAY.sample_free(np.random.default_rng(0), 3000)
    explorer = explorers.walk_explorer(pl.HALLWAY, states)
    assert explorer.values() == {"steps": 3000}
    free = pl.HALLWAY.is_free(explorers._pixel_centres())
    seen = np.zeros(len(free), bool)
    seen[pl.position_to_index(states[:500])] = True
    assert explorer.set(steps=500) == f"500 steps visit {seen[free].mean():.1%} of the free cells"
    with pytest.raises(ValueError, match=r"steps must be in \[1, 3000\]"):
        explorer.draw(matplotlib.figure.Figure(), steps=0)


def test_cluster_view_redraws_for_each_setting_and_refuses_unknown_features(model):
    explorer = explorers.cluster_explorer(model, pl.HALLWAY)
    first = explorer.summary.value
    assert first.startswith("the picked state's cluster holds")
    explorer.set(clusters=4)
    share = float(explorer.summary.value.split("holds ")[1].split("%")[0])
    assert share > 10.0  # four clusters: the picked one holds a large share
    explorer.set(features="ACRO", x=0.9, y=0.9)
    assert "ACRO distances" in explorer.summary.value
    assert len(explorer.figure().axes) == 2
    with pytest.raises(ValueError, match="features must be one of"):
        explorer.draw(matplotlib.figure.Figure(), features="VAE", clusters=4, x=0.1, y=0.1)
    with pytest.raises(ValueError, match="no control named"):
        explorer.set(colour="red")


def test_describe_depends_only_on_the_controls(model):
    text = explorers.cluster_explorer(model, pl.HALLWAY).describe()
    other = pl.PclastModel(SMALL)
    assert text == explorers.cluster_explorer(other, pl.HALLWAY).describe()
    assert (
        "clusters: a slider from 2; now 16" in text
        and "features: one of ['PCLaSt', 'ACRO']" in text
    )


def test_cem_view_shows_the_refits_narrowing():
    target = torch.tensor([0.3, -0.1])

    def cost(actions):
        return (actions.cumsum(dim=1) - target).pow(2).sum(dim=(1, 2))

    config = PlannerConfig(horizon=5, samples=100, elites=10, iterations=6)
    steps = list(low_level.cem_iterations(cost, config, torch.Generator().manual_seed(0)))
    explorer = explorers.cem_explorer(steps, target.numpy())
    costs = [float(explorer.set(iteration=i).split("best cost ")[1].split(",")[0]) for i in (1, 6)]
    assert costs[1] < costs[0]
    with pytest.raises(ValueError, match=r"iteration must be in \[1, 6\]"):
        explorer.draw(matplotlib.figure.Figure(), iteration=7, shown=10)


def test_abstract_paths_follow_each_levels_graph(model):
    rng = np.random.default_rng(0)
    walk = rng.normal(size=(2000, SMALL.map_dim))
    hierarchy = build_hierarchy(walk, AbstractionConfig(clusters=(8, 4)))
    node_xy = [rng.uniform(size=(level.k, 2)) for level in hierarchy.levels]
    mapped = walk[[0, 1999]]
    paths = planner_explorer.abstract_paths(hierarchy, mapped, node_xy, 0, 1)
    for level, xy, path in zip(hierarchy.levels, node_xy, paths, strict=True):
        labels = level.assign(mapped)
        expected = level.path(int(labels[0]), int(labels[1]))
        assert (path is None) == (expected is None)
        if path is not None:
            np.testing.assert_array_equal(path, xy[expected])


def test_planner_episodes_run_each_pair_once_with_profile_free_names(model):
    walk = pl.get_dataset("hallway", pl.DataConfig(num_transitions=3000, seed=0))
    mapped = model.map_latents(model.encode_positions(walk.states))
    hierarchy = build_hierarchy(mapped, AbstractionConfig(clusters=(8, 4)))
    pairs = pl.evaluation_set("hallway", pl.EvalConfig(pairs=12, training_seeds=(0,)))
    node_xy = planner_explorer.node_positions(hierarchy, mapped, walk.states)
    assert [len(xy) for xy in node_xy] == [8, 4]
    config = dataclasses.replace(
        PlannerConfig(), samples=10, elites=2, finish="none", networks="joint"
    )
    episodes = planner_explorer.PlannerEpisodes(model, config, hierarchy, pairs, None, 0, node_xy)
    longest = episodes.names["the longest"]
    assert pairs.optimal_steps[longest] == pairs.optimal_steps.max()
    assert pairs.optimal_steps[episodes.names["the shortest"]] == pairs.optimal_steps.min()
    first, start, goal = episodes("the shortest", 3)
    assert episodes("the shortest", 3)[0] is first  # remembered, not run again
    np.testing.assert_array_equal(first.positions[0], start)
    assert len(first.positions) - 1 <= pairs.budgets[episodes.names["the shortest"]]
    assert len(episodes.waypoints(start, goal)) == 2
    with pytest.raises(ValueError, match="pair must be one of"):
        episodes("the nearest", 2)


def test_planner_view_reports_the_episode_it_draws():
    start, goal = np.array([0.1, 0.1]), np.array([0.3, 0.1])
    calls = []

    def episodes(pair, levels):
        calls.append((pair, levels))
        path = np.linspace(start, goal, 5 + levels)
        return Episode(positions=path, success=levels > 1), start, goal

    def waypoints(a, b):
        return [np.stack([a, b]), None]

    pairs = ["near", "far"]
    explorer = planner_explorer.planner_explorer(pl.HALLWAY, episodes, waypoints, pairs, 3)
    assert explorer.summary.value == "near, 2 levels: reached the goal in 6 steps"
    assert explorer.set(levels=1, pair="far") == "far, 1 levels: did not reach the goal in 5 steps"
    assert calls[0] == ("near", 2) and calls[-1] == ("far", 1)
    html = planner_explorer.episode_animation(pl.HALLWAY, episodes("near", 2)[0], start, goal)
    assert "<script" in html and html.count("data:image/png") == 7


def test_records_view_averages_each_value_over_the_seeds():
    def record(success, spl):
        return {"metrics": {"success_rate": success, "spl": spl, "label": "x"}}

    found = {
        ("clusters", "8", "hallway", 0): record(60.0, 0.5),
        ("clusters", "8", "hallway", 1): record(70.0, 0.6),
        ("clusters", "32", "hallway", 0): record(80.0, 0.7),
        ("clusters", "32", "hallway", 1): record(90.0, 0.8),
    }
    records = AblationRecords(pl.Settings(), found, [], {"clusters": [0, 1]})
    explorer = explorers.records_explorer(records)
    assert explorer.controls["metric"].options == ("success_rate", "spl")
    assert explorer.summary.value == "clusters on hallway: the highest success_rate is 32's (85)"
    assert explorer.set(metric="spl") == "clusters on hallway: the highest spl is 32's (0.75)"
    with pytest.raises(ValueError, match="study must be one of"):
        explorer.draw(matplotlib.figure.Figure(), study="kmax", maze="hallway", metric="spl")


def test_every_explorer_renders_headless(model):
    """What nbval and a reader on GitHub see: the default view as a figure."""
    states = pl.HALLWAY.sample_free(np.random.default_rng(0), 500)
    config = dataclasses.replace(PlannerConfig(), samples=20, elites=4)
    steps = list(
        low_level.cem_iterations(
            lambda a: a.pow(2).sum(dim=(1, 2)), config, torch.Generator().manual_seed(0)
        )
    )
    for explorer in (
        explorers.walk_explorer(pl.HALLWAY, states),
        explorers.cluster_explorer(model, pl.HALLWAY),
        explorers.cem_explorer(steps, np.zeros(2)),
    ):
        figure = explorer.figure()
        assert figure.axes and explorer.summary.value
        assert bytes(explorer.image.value).startswith(b"\x89PNG")  # what the widget shows


def test_distractor_view_reads_each_state_with_and_without_the_distractors():
    from pclast_lite.data.exo import collect_exo
    from pclast_lite.reporting import exo_explorer

    exo = dataclasses.replace(pl.Settings.for_profile("quick").exo, walk_transitions=500)
    walk = collect_exo("hallway", "random", 500, exo, 0)
    rng = np.random.default_rng(0)
    states = [3, 50, 7, 400]

    def metrics(shift):
        readings = {key: rng.uniform(0, 1, (4, 2)).tolist() for key in ("on", "off")}
        return {"explorer": {"states": states, **readings}, "switch_off_shift_px": shift}

    noisy = {"acro": metrics(4.5), "curl": metrics(0.25)}
    explorer = exo_explorer.distractor_explorer(noisy, walk)
    assert explorer.values() == {"representation": "acro", "distractors": "on", "state": 0}
    assert "moves its reading by 4.5 px on average" in explorer.summary.value
    error = 100 * np.linalg.norm(np.array(noisy["curl"]["explorer"]["off"][2]) - walk.states[7])
    summary = explorer.set(representation="curl", distractors="off", state=2)
    assert summary.startswith(f"curl: reads the agent {error:.1f} px from the truth")
    assert summary.endswith("moves its reading by 0.2 px on average over the held-out states")
    assert len(explorer.figure().axes) == 2
    with pytest.raises(ValueError, match="distractors must be one of"):
        explorer.draw(matplotlib.figure.Figure(), representation="acro", distractors="x", state=0)
    with pytest.raises(ValueError, match=r"state must be in \[0, 3\]"):
        explorer.draw(matplotlib.figure.Figure(), representation="acro", distractors="on", state=4)
    with pytest.raises(ValueError, match="lack them"):
        exo_explorer.distractor_explorer({"acro": {"agent_px": 1.0}}, walk)
    other = metrics(1.0)
    other["explorer"]["states"] = [1, 2, 3, 4]
    with pytest.raises(ValueError, match="same held-out states"):
        exo_explorer.distractor_explorer({**noisy, "homer": other}, walk)
    beyond = metrics(1.0)
    beyond["explorer"]["states"] = [1, 2, 3, 501]
    with pytest.raises(ValueError, match="not states of the 500-step walk"):
        exo_explorer.distractor_explorer({"acro": beyond}, walk)
