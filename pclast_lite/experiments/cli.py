"""The command line a grid shares (``python -m pclast_lite table1 | ablations``): ``run``,
``status`` or ``verify``, the profile, the workers and the grid's own filters, with usage errors
that exit 2."""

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
    """The command line of a grid: ``run``, ``status`` or ``verify``, ``--profile``, ``--jobs``
    and the grid's own filters (``add_filters``); ``runs_of`` builds the runs the arguments select.

    A bad argument, or filters that select an invalid or empty grid, is a usage error: one line
    on stderr and exit code 2, never a traceback.
    """
    parser = argparse.ArgumentParser(
        prog=prog, description=description, formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    parser.add_argument(
        "command",
        choices=("run", "status", "verify"),
        help="run the grid, count it, or train the selected runs again and compare each with "
        "its committed record (narrow the grid with the filters: each run trains its model)",
    )
    parser.add_argument(
        "--profile",
        choices=PROFILES,
        default=None,
        help="default: the current profile, as Settings.for_profile() reads it",
    )
    parser.add_argument("--jobs", type=int, default=1, help="parallel worker processes")
    add_filters(parser)
    parser.add_argument(
        "--ids", nargs="+", metavar="RUN_ID", help="only these runs (their record files' names)"
    )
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
    if args.ids is not None:
        unknown = sorted(set(args.ids) - {run.run_id for run in runs})
        if unknown:
            parser.error(f"--ids names runs the other filters do not select: {unknown}")
        runs = [run for run in runs if run.run_id in args.ids]
    folder = runs[0].folder(settings)
    if args.command == "status":
        print_status(status(runs, folder), folder)
        return 0
    if args.command == "verify":
        from pclast_lite.experiments.verify import print_reports, save_reports, verify_runs

        try:
            reports = verify_runs(runs, settings)
        except ValueError as error:  # a selected run has no valid committed record
            parser.error(f"{error}; verify compares committed records: select runs that have one")
        print_reports(reports)
        print(f"written to {save_reports(reports, settings)}")
        return 0 if all(report["metrics_identical"] for report in reports) else 1
    return run_and_report(runs, settings, folder, args.jobs)
