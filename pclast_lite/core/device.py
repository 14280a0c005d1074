"""The torch device, the thread count of heavy work, and worker processes.

Everything runs on the CPU unless ``PCLAST_DEVICE`` names another torch device.

Threads: the library's heavy calls (training, probes, evaluation, baselines) run with
:func:`thread_count` torch threads, one unless ``PCLAST_THREADS`` says otherwise, and put the
caller's count back when they return, so importing pclast_lite changes nothing global. One is
the default because it is fast whatever else the machine is doing: torch's threads spin while
they wait, and beside one other busy process a second thread makes a training step several times
slower instead of faster (``python -m pclast_lite bench threads`` measures this; the README
gives the figures). :func:`run_parallel` spreads independent tasks over joblib workers, one
thread each, so that workers never compete for the same cores; ``PCLAST_JOBS`` caps how many
(:func:`job_limit`).
"""

from __future__ import annotations

import functools
import os
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any, TypeVar

import torch
from joblib import Parallel, delayed

R = TypeVar("R")
F = TypeVar("F", bound=Callable[..., Any])

DEVICE = torch.device(os.environ.get("PCLAST_DEVICE", "cpu"))
"""The device every model and tensor of pclast_lite lives on."""


def thread_count() -> int:
    """Torch threads for heavy work: ``PCLAST_THREADS`` (a positive int) or 1."""
    value = os.environ.get("PCLAST_THREADS", "").strip() or "1"
    if not value.isdigit() or int(value) < 1:
        raise ValueError(f"PCLAST_THREADS must be a positive integer; got {value!r}")
    return int(value)


def job_limit() -> int | None:
    """The most worker processes :func:`run_parallel` starts: ``PCLAST_JOBS`` (a positive int),
    or ``None`` (no limit) when it is unset. The test command sets 1: its two pytest workers
    already fill two cores, and a sweep's own workers would each import torch and load the
    models again, beside them."""
    value = os.environ.get("PCLAST_JOBS", "").strip()
    if not value:
        return None
    if not value.isdigit() or int(value) < 1:
        raise ValueError(f"PCLAST_JOBS must be a positive integer (or unset); got {value!r}")
    return int(value)


@contextmanager
def torch_threads(count: int | None = None) -> Iterator[None]:
    """Run the block with ``count`` torch threads (default :func:`thread_count`), then restore."""
    count = thread_count() if count is None else count
    before = torch.get_num_threads()
    if count != before:
        torch.set_num_threads(count)
    try:
        yield
    finally:
        if torch.get_num_threads() != before:
            torch.set_num_threads(before)


def one_thread() -> Any:
    """Run the block with one torch thread, then restore the previous count."""
    return torch_threads(1)


def with_threads(function: F) -> F:
    """Decorator: run ``function`` inside :func:`torch_threads` (a heavy public entry point)."""

    @functools.wraps(function)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with torch_threads():
            return function(*args, **kwargs)

    return wrapper  # type: ignore[return-value]


def _single_threaded(function: Callable[..., R], args: Sequence[Any]) -> R:
    with one_thread():
        return function(*args)


def run_parallel(
    function: Callable[..., R], calls: Sequence[Sequence[Any]], n_jobs: int
) -> list[R]:
    """``[function(*args) for args in calls]`` in ``n_jobs`` joblib workers, one thread each.

    ``n_jobs == 1`` runs in this process (with its thread count). :func:`job_limit` lowers
    ``n_jobs``; limited to one, the calls run in this process with one thread each, as a worker
    would run them. The backend is the caller's ``joblib.parallel_config`` (processes by default;
    Ray works unchanged).
    """
    if n_jobs == 1 or not calls:
        return [function(*args) for args in calls]
    limit = job_limit()
    n_jobs = n_jobs if limit is None else min(n_jobs, limit)
    if n_jobs == 1:
        return [_single_threaded(function, args) for args in calls]
    with warnings.catch_warnings():
        # loky retires idle workers and warns when tasks are still queued; our tasks take
        # minutes, so the warning is expected and changes nothing.
        warnings.filterwarnings("ignore", message="A worker stopped", category=UserWarning)
        return Parallel(n_jobs=n_jobs)(delayed(_single_threaded)(function, a) for a in calls)


def gradient_step(
    optimizer: torch.optim.Optimizer,
    loss: torch.Tensor,
    schedule: torch.optim.lr_scheduler.LRScheduler | None = None,
) -> None:
    """One step of ``optimizer`` on ``loss``: clear the gradients, backpropagate, step (and step
    the learning-rate ``schedule``, if any). Every training loop of the library takes it."""
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    optimizer.step()
    if schedule is not None:
        schedule.step()
