"""Test-wide settings, loaded by pytest for any test path (``notebooks/``, ``tests/`` or both).

The environment is set at import, before nbval starts any notebook kernel, so kernels inherit
it: the quick profile and no progress bars. (No MPLBACKEND here: kernels must keep the inline
backend so that figures appear as the same outputs the committed notebooks hold.)

With pytest-xdist (the README's test command runs ``-n 2 --dist loadscope``) each notebook is
one scope, so that its cells run in order in one kernel on one worker. Before the workers
start, the controller trains what several notebooks and tests share (the quick models of
notebooks 01-03 and the quick refits of the planning notebooks, fitted on the shipped
full-profile Hallway model) with every core, so that no worker waits for another's training.
"""

import os

import pytest

os.environ["PCLAST_PROFILE"] = "quick"
os.environ["PCLAST_QUIET"] = "1"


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
