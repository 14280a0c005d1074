"""The command line a grid shares (``python -m pclast_lite table1 | ablations``): ``run`` or
``status``, the profile, the workers and the grid's own filters, with usage errors that exit 2."""

from __future__ import annotations

import argparse
from collections.abc import Callable

from pclast_lite.core.config.settings import PROFILES, Settings
from pclast_lite.experiments.runner import RunSpec, print_status, run_and_report, status


def grid_command(
    argv: list[str] | None,
    prog: str,
    description: str,
    add_filters: Callable[[argparse.ArgumentParser], None],
    runs_of: Callable[[Settings, argparse.Namespace], list[RunSpec]],
) -> int:
    """The command line of a grid: ``run`` or ``status``, ``--profile``, ``--jobs`` and the
    grid's own filters (``add_filters``); ``runs_of`` builds the runs the arguments select.

    A bad argument, or filters that select an invalid or empty grid, is a usage error: one line
    on stderr and exit code 2, never a traceback.
    """
    parser = argparse.ArgumentParser(
        prog=prog, description=description, formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    parser.add_argument("command", choices=("run", "status"), help="run the grid, or count it")
    parser.add_argument(
        "--profile",
        choices=PROFILES,
        default=None,
        help="default: the current profile, as Settings.for_profile() reads it",
    )
    parser.add_argument("--jobs", type=int, default=1, help="parallel worker processes")
    add_filters(parser)
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs must be at least 1; got {args.jobs}")
    for name, value in vars(args).items():
        if isinstance(value, list) and len(set(value)) != len(value):
            parser.error(f"--{name} lists a value twice: {value}")
    settings = Settings.for_profile(args.profile)
    try:
        runs = runs_of(settings, args)
    except ValueError as error:
        parser.error(str(error))
    folder = runs[0].folder(settings)
    if args.command == "status":
        print_status(status(runs, folder), folder)
        return 0
    return run_and_report(runs, settings, folder, args.jobs)
