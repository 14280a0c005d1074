"""Test-wide settings, loaded by pytest for any test path (``notebooks/``, ``tests/`` or both).

The environment is set at import, before nbval starts any notebook kernel, so kernels inherit
it: the quick profile, no progress bars and one thread for what the library does not size.
(No MPLBACKEND here: kernels must keep the inline backend so that figures appear as the same
outputs the committed notebooks hold.)

With pytest-xdist (the README's test command runs ``-n 2 --dist loadscope``) each notebook is
one scope, so that its cells run in order in one kernel on one worker; notebook 06 shares 05's
scope (:data:`FOLLOWS`) and the longest notebooks start first (:data:`LONGEST_FIRST`). Before
the workers start, the controller loads or builds what several notebooks share (the shipped
seed-0 model of each maze, the walks behind them, Hallway's refitted planner networks and its
landing model) with every core, so that no worker waits for another's.
"""

import os

import pytest

os.environ["PCLAST_PROFILE"] = "quick"
os.environ["PCLAST_QUIET"] = "1"
# One thread per process for the work the library does not size itself (torch on small tensors
# in tests and notebook cells, k-means' OpenMP): two workers already fill two cores, and torch's
# spinning threads beside a busy process make small steps 10-40x slower (a 300-update CQL test:
# 92 s with two threads, 5 s with one). Heavy library work still takes PCLAST_THREADS threads.
for _variable in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")


def pytest_configure(config: pytest.Config) -> None:
    """Under pytest-xdist, cap each sweep's worker processes (``PCLAST_JOBS``) at the cores per
    pytest worker, before the workers start: with ``-n 2`` on two cores a notebook's sweep then
    runs in its own kernel instead of starting two more processes (each importing torch and
    loading the models again) beside two busy workers."""
    workers = config.getoption("numprocesses", default=None)
    if hasattr(config, "workerinput") or not isinstance(workers, int) or workers < 1:
        return
    os.environ.setdefault("PCLAST_JOBS", str(max(1, (os.cpu_count() or 1) // workers)))


def pytest_sessionstart(session: pytest.Session) -> None:
    """Warm the shared caches once, in the controller, when notebooks are in the run."""
    config = session.config
    if hasattr(config, "workerinput") or not config.getoption("nbval", default=False):
        return
    if not any("notebooks" in str(arg) or str(arg).endswith(".ipynb") for arg in config.args):
        return
    import pclast_lite as pl
    from pclast_lite.representation.landing import get_landing
    from pclast_lite.representation.refine import get_refined

    settings = pl.Settings.for_profile()
    # Every core for the warm-up alone; the workers, started after it, keep one thread each.
    before = os.environ.get("PCLAST_THREADS")
    os.environ["PCLAST_THREADS"] = str(os.cpu_count() or 1)
    try:
        for name in pl.PRESETS:
            pl.get_model(name, settings.model, settings.train, settings.data)
        get_refined("hallway", settings.eval.training_seeds[0], settings)
        get_landing("hallway", settings.eval.training_seeds[0], settings)
    finally:
        if before is None:
            del os.environ["PCLAST_THREADS"]
        else:
            os.environ["PCLAST_THREADS"] = before


LONGEST_FIRST = ("05_", "06_", "04_", "07_", "09_")
"""Notebooks that start first, longest first (by the timed run of the test command at fd292bc,
results/test_command.json: 05 and 06 together 360 s of worker time, 04 250 s, 07 230 s, 09 90 s;
every other notebook under 90 s), so that no long notebook starts last and leaves the other
worker idle at the end."""

SOLUTIONS = "tests/test_solutions.py::test_exercise["
"""The node ids of the solutions' exercises, ``...test_exercise[<notebook>-<number>]``."""

FOLLOWS = {"06_baselines_table1.ipynb": "05_hierarchical_planning.ipynb"}
"""Notebooks that run on the same worker right after another: 06 reads the planner rows that
05 writes in this profile and would evaluate them all again (about 350 s) if 05 had not run."""


def _rank(item: pytest.Item) -> int:
    name = item.path.name
    return next((i for i, p in enumerate(LONGEST_FIRST) if name.startswith(p)), len(LONGEST_FIRST))


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Put the long notebooks first; a stable sort keeps each notebook's cells in order."""
    items.sort(key=_rank)


def pytest_xdist_make_scheduler(config: pytest.Config, log: object) -> object | None:
    """``--dist loadscope``, with the scopes in collection order and :data:`FOLLOWS` applied."""
    if config.getoption("dist") != "loadscope":
        return None
    from xdist.scheduler import LoadScopeScheduling

    class NotebookScheduling(LoadScopeScheduling):
        def _split_scope(self, nodeid: str) -> str:
            # The solutions' exercises (about 200 s in all) are one scope per notebook, so that
            # both workers share them instead of one module running them all at the end.
            if nodeid.startswith(SOLUTIONS):
                return SOLUTIONS + nodeid.removeprefix(SOLUTIONS).rpartition("-")[0]
            scope = super()._split_scope(nodeid)
            name = scope.rpartition("/")[2]
            return scope.removesuffix(name) + FOLLOWS[name] if name in FOLLOWS else scope

    # xdist would otherwise order the scopes by their number of tests, not by their cost.
    config.option.loadscopereorder = False
    return NotebookScheduling(config, log)
