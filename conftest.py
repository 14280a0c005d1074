"""Test-wide settings, loaded by pytest for any test path (``notebooks/``, ``tests/`` or both).

The environment is set at import, before nbval starts any notebook kernel, so kernels inherit
it: the quick profile, no progress bars and one thread for what the library does not size.
(No MPLBACKEND here: kernels must keep the inline backend so that figures appear as the same
outputs the committed notebooks hold.)

With pytest-xdist (the README's test command runs ``-n 2 --dist loadscope``) each notebook is
one scope, so that its cells run in order in one kernel on one worker. Before the workers
start, the controller loads or builds what several notebooks share (the shipped seed-0 model of
each maze, the walks behind them and Hallway's refitted planner networks) with every core, so
that no worker waits for another's.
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


def pytest_sessionstart(session: pytest.Session) -> None:
    """Warm the shared caches once, in the controller, when notebooks are in the run."""
    config = session.config
    if hasattr(config, "workerinput") or not config.getoption("nbval", default=False):
        return
    if not any("notebooks" in str(arg) or str(arg).endswith(".ipynb") for arg in config.args):
        return
    import pclast_lite as pl
    from pclast_lite.representation.refine import get_refined

    settings = pl.Settings.for_profile()
    # Every core for the warm-up alone; the workers, started after it, keep one thread each.
    before = os.environ.get("PCLAST_THREADS")
    os.environ["PCLAST_THREADS"] = str(os.cpu_count() or 1)
    try:
        for name in pl.PRESETS:
            pl.get_model(name, settings.model, settings.train, settings.data)
        get_refined("hallway", settings.eval.training_seeds[0], settings)
    finally:
        if before is None:
            del os.environ["PCLAST_THREADS"]
        else:
            os.environ["PCLAST_THREADS"] = before
