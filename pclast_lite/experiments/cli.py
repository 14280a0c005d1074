"""The command line a grid shares (``python -m pclast_lite table1 | ablations | forward-study |
planner-grid | decomposition | distractors | representation-grid | offline-grid | conv-ppo``):
``run``, ``status`` or ``verify``, the profile, the workers and the grid's own filters, with usage
errors that exit 2.

The parsers import nothing heavy: a grid's module (and torch with it) is imported only once the
arguments are parsed, so that ``--help`` and a usage error answer at once.
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pclast_lite.core.config.settings import PROFILES, Settings
from pclast_lite.core.config.studies import DISTRACTOR_VARIANTS, STUDIES
from pclast_lite.envs.maze import PRESETS

ARM = "arm"
"""The planar arm's name in Table 1's grid (a run's ``maze``)."""

TABLE1_ENVIRONMENTS = (*sorted(PRESETS), ARM)
"""Where Table 1's runs train: the preset mazes and the arm."""


@dataclass(frozen=True)
class Grid:
    """One grid's command line."""

    module: str
    """The module whose ``grid_runs(settings, args)`` builds the runs the arguments select."""

    description: str
    """What ``--help`` says the grid is."""

    filters: Callable[[argparse.ArgumentParser], None]
    """Adds the grid's own filter options to the parser."""


def _maze_and_seed_filters(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--mazes", nargs="+", choices=sorted(PRESETS))
    parser.add_argument("--seeds", nargs="+", type=int)


def _planner_grid_filters(parser: argparse.ArgumentParser) -> None:
    planners = ("paper", "default", "state-waypoints", "no-finish", "phi-target-finish", "cem-mean")
    parser.add_argument("--planners", nargs="+", choices=planners)
    _maze_and_seed_filters(parser)


def _ablation_filters(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--studies", nargs="+", choices=STUDIES)
    _maze_and_seed_filters(parser)


def _table1_filters(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--methods", nargs="+", choices=("ppo", "cql", "rig"))
    parser.add_argument("--representations", nargs="+", choices=("image", "acro", "pclast", "vae"))
    parser.add_argument("--rewards", nargs="+", choices=("dense", "sparse", "none"))
    parser.add_argument("--mazes", nargs="+", choices=TABLE1_ENVIRONMENTS, help="mazes, or arm")
    parser.add_argument("--seeds", nargs="+", type=int)


def _distractor_filters(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--variants", nargs="+", choices=list(DISTRACTOR_VARIANTS))
    parser.add_argument("--seeds", nargs="+", type=int, help="default: ExoConfig.seed")


def _representation_filters(parser: argparse.ArgumentParser) -> None:
    representations = ("acro", "pclast", "inverse", "driml", "homer", "curl")
    parser.add_argument("--representations", nargs="+", choices=representations)
    parser.add_argument("--noise", nargs="+", choices=("noisy", "noise-free"))
    parser.add_argument("--seeds", nargs="+", type=int, help="default: ExoConfig.seed")


def _noisy_planner_filters(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--noise", nargs="+", choices=("noisy", "noise-free"))
    parser.add_argument("--seeds", nargs="+", type=int, help="default: ExoConfig.seed")


def _offline_filters(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--qualities", nargs="+", choices=("medium", "medium-expert", "expert"))
    representations = ("acro", "pclast", "inverse", "driml", "homer", "curl")
    parser.add_argument("--representations", nargs="+", choices=representations)
    parser.add_argument("--seeds", nargs="+", type=int, help="default: ExoConfig.seed")


def _conv_ppo_filters(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--environments", nargs="+", choices=("arm", "hallway", "rooms", "spiral"))
    parser.add_argument("--rewards", nargs="+", choices=("dense", "sparse"))
    parser.add_argument("--seeds", nargs="+", type=int, help="default: 0")
    parser.add_argument(
        "--steps",
        type=int,
        default=100_000,
        help="environment steps per run (default: the grid and its longer runs)",
    )


GRIDS: dict[str, Grid] = {
    "table1": Grid(
        "pclast_lite.experiments.table1",
        "The Table 1 sweep: every model-free baseline row × environment × seed, as a resumable "
        "grid.",
        _table1_filters,
    ),
    "ablations": Grid(
        "pclast_lite.experiments.ablations",
        "The ablation sweep: what makes a latent plannable (paper §4.7, and a quasimetric map).",
        _ablation_filters,
    ),
    "forward-study": Grid(
        "pclast_lite.experiments.forward_study",
        "Notebook 04's study of the refitted δ: the default design at each training length, then "
        "three designs, each refit measured against the true dynamics.",
        _maze_and_seed_filters,
    ),
    "planner-grid": Grid(
        "pclast_lite.experiments.planner_grid",
        "The planner rows of notebooks 04 and 05: each planner (the paper's settings, the default, "
        "the default with walk states as waypoints or another last step) on every maze and "
        "training seed.",
        _planner_grid_filters,
    ),
    "decomposition": Grid(
        "pclast_lite.experiments.decomposition",
        "Where the planner's last points go: the default n-level planner with parts replaced by "
        "the truth.",
        _maze_and_seed_filters,
    ),
    "distractors": Grid(
        "pclast_lite.experiments.distractors",
        "Why the distractors stay: ACRO and PCLaSt on notebook 07's noisy walk, as today and with "
        "each remedy, probed, with φ's first-layer norms per pixel group.",
        _distractor_filters,
    ),
    "representation-grid": Grid(
        "pclast_lite.experiments.representation_grid",
        "Notebook 07's representations: each trained on the noisy walk (ACRO and PCLaSt also "
        "without the distractors), probed, clustered and, for PCLaSt, planned with.",
        _representation_filters,
    ),
    "noisy-planner": Grid(
        "pclast_lite.experiments.noisy_planner",
        "The default planner on notebook 07's noisy maze (δ and f₁ refitted on the noisy φ) "
        "beside the paper's, on PCLaSt trained with and without the distractors.",
        _noisy_planner_filters,
    ),
    "offline-grid": Grid(
        "pclast_lite.experiments.offline_grid",
        "Notebook 07's offline RL (the paper's Fig. 7): CQL on each dataset quality of the noisy "
        "maze with each frozen representation.",
        _offline_filters,
    ),
    "conv-ppo": Grid(
        "pclast_lite.experiments.conv_ppo",
        "PPO on images with a convolutional encoder (NatureCNN), beside Table 1's PPO rows.",
        _conv_ppo_filters,
    ),
}
"""The grids by command name."""


def select_runs(
    runs: list[Any], args: argparse.Namespace, fields: dict[str, str], command: str
) -> list[Any]:
    """The ``runs`` whose attribute ``fields[option]`` is among the values given for each
    ``option`` of ``args`` (an option not given selects everything); a ValueError that names
    ``command``'s help if none is left."""
    for option, field in fields.items():
        chosen = getattr(args, option)
        if chosen:
            runs = [run for run in runs if getattr(run, field) in chosen]
    if not runs:
        raise ValueError(f"the filters select no run; see `python -m pclast_lite {command} -h`")
    return runs


def _parser(grid: Grid, prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=prog,
        description=grid.description,
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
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
    grid.filters(parser)
    parser.add_argument(
        "--ids", nargs="+", metavar="RUN_ID", help="only these runs (their record files' names)"
    )
    return parser


def grid_command(argv: list[str] | None, prog: str, name: str) -> int:
    """The command line of grid ``name`` of :data:`GRIDS`: ``run``, ``status`` or ``verify``,
    ``--profile``, ``--jobs``, ``--ids`` and the grid's own filters.

    A bad argument, or filters that select an invalid or empty grid, is a usage error: one line
    on stderr and exit code 2, never a traceback.
    """
    grid = GRIDS[name]
    parser = _parser(grid, prog)
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs must be at least 1; got {args.jobs}")
    for option, value in vars(args).items():
        if isinstance(value, list) and len(set(value)) != len(value):
            parser.error(f"--{option} lists a value twice: {value}")
    settings = Settings.for_profile(args.profile)
    from pclast_lite.experiments.grid_report import print_status, run_and_report, status

    try:
        runs = importlib.import_module(grid.module).grid_runs(settings, args)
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
    if args.command == "run":
        return run_and_report(runs, settings, folder, args.jobs)
    from pclast_lite.experiments.verify import print_reports, save_reports, verify_runs

    try:
        reports = verify_runs(runs, settings)
    except ValueError as error:  # a selected run has no valid committed record
        parser.error(f"{error}; verify compares committed records: select runs that have one")
    print_reports(reports)
    print(f"written to {save_reports(reports, settings)}")
    return 0 if all(report["metrics_identical"] for report in reports) else 1
