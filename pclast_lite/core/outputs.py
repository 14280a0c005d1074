"""Where notebooks put their figures and headline numbers.

Figures go to ``figures/NN_name.png`` and numbers to ``results/NN_name.json`` under the output
root: ``PCLAST_OUTPUT_DIR`` if set, else the nearest folder at or above the working directory
that holds a ``pyproject.toml`` (the repository when a notebook runs from ``notebooks/``), else
the working directory. Runs in a profile other than the default write to ``figures/<profile>/``
and ``results/<profile>/`` (:attr:`Settings.output_subfolder`), so that they never overwrite the
committed results of the paper's protocol. :func:`results_dir` is the one place that rule lives.
"""

from __future__ import annotations

import os
import platform
import re
from pathlib import Path
from typing import Any

import matplotlib.figure

from pclast_lite.core.config.settings import Settings
from pclast_lite.core.io import atomic_write, write_json

_NAME = re.compile(r"^\d\d_[a-z0-9_]+$")


def output_root() -> Path:
    """The folder holding ``figures/`` and ``results/``; see the module docstring."""
    if "PCLAST_OUTPUT_DIR" in os.environ:
        return Path(os.environ["PCLAST_OUTPUT_DIR"])
    cwd = Path.cwd().resolve()
    for folder in (cwd, *cwd.parents):
        if (folder / "pyproject.toml").is_file():
            return folder
    return cwd


def _folder(kind: str, settings: Settings) -> Path:
    return output_root() / kind / settings.output_subfolder


def results_dir(settings: Settings) -> Path:
    """``results/`` of ``settings``' profile: where notebooks and the sweep write their records."""
    return _folder("results", settings)


def figures_dir(settings: Settings) -> Path:
    """``figures/`` of ``settings``' profile."""
    return _folder("figures", settings)


def _check_name(name: str) -> None:
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise ValueError(
            f"name must look like 'NN_topic' (two digits, lower-case words); got {name!r}"
        )


def save_figure(fig: matplotlib.figure.Figure, name: str, settings: Settings) -> Path:
    """Save ``fig`` as ``figures/<name>.png`` of ``settings``' profile, atomically."""
    _check_name(name)
    path = figures_dir(settings) / f"{name}.png"
    return atomic_write(
        path, lambda handle: fig.savefig(handle, format="png", dpi=110, bbox_inches="tight")
    )


def cpu_model() -> str:
    """The CPU's model name (Linux's ``/proc/cpuinfo``, else what ``platform`` reports)."""
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def versions() -> dict[str, str]:
    """Python and key package versions, and the host facts that can move float results: the
    CPU model, the instruction set torch's kernels dispatch to and torch's thread count. Every
    result, record and notebook stamp carries them (the same seed gives the same numbers on the
    same host and versions; another CPU's kernels may differ in the last bits)."""
    import gymnasium
    import numpy
    import pymunk
    import sklearn
    import stable_baselines3
    import torch

    return {
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "pymunk": pymunk.version,
        "scikit-learn": sklearn.__version__,
        "stable-baselines3": stable_baselines3.__version__,
        "cpu": cpu_model(),
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "torch_threads": str(torch.get_num_threads()),
    }


def save_results(
    name: str,
    settings: Settings,
    metrics: dict[str, Any],
    config: dict[str, Any],
    seeds: list[int],
    seconds: float,
) -> Path:
    """Write ``results/<name>.json`` with the profile, seeds, config, metrics and seconds."""
    _check_name(name)
    record = {
        "name": name,
        "profile": settings.profile,
        "seeds": list(seeds),
        "config": config,
        "metrics": metrics,
        "seconds": round(float(seconds), 3),
        "versions": versions(),
    }
    return write_json(results_dir(settings) / f"{name}.json", record)
