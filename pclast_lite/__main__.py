"""The command line: ``python -m pclast_lite <command> [options]``.

Each command is one module's ``main``, imported only when it is chosen, so that ``--help``
answers at once: ``table1`` (the Table 1 baselines sweep), ``ablations`` (the ablation sweep),
``forward-study`` (notebook 04's refits of δ), ``planner-grid`` (notebooks 04-05's planner rows),
``decomposition`` (the planner with parts replaced by the truth), ``distractors`` (why the
exogenous noise stays in φ), ``representation-grid`` (notebook 07's representations measured),
``noisy-planner`` (the default planner on notebook 07's noisy maze),
``offline-grid`` (notebook 07's offline RL), ``conv-ppo`` (PPO with a convolutional encoder),
``reproduce`` (run every notebook in the full profile), ``bench`` (the micro-benchmarks),
``pretrained`` (the shipped models: list, pack, verify), ``docs`` (render the README and
docs) and ``testtime`` (time the test command on a clean clone).
"""

from __future__ import annotations

import importlib
import sys

GRID = "pclast_lite.experiments.cli"
"""The module of the grids' shared command line (:data:`pclast_lite.experiments.cli.GRIDS`)."""

COMMANDS: dict[str, tuple[str, str]] = {
    "table1": (GRID, "the Table 1 baselines sweep: run, status or verify"),
    "ablations": (GRID, "the ablation sweep: run, status or verify"),
    "forward-study": (GRID, "notebook 04's refits of δ: run, status or verify"),
    "planner-grid": (GRID, "notebooks 04-05's planner rows: run, status or verify"),
    "decomposition": (GRID, "the planner with parts replaced by the truth: run, status or verify"),
    "distractors": (GRID, "the distractor study of notebook 07's noise: run, status or verify"),
    "representation-grid": (GRID, "notebook 07's representations measured: run, status or verify"),
    "noisy-planner": (
        GRID,
        "the default planner on notebook 07's noisy maze: run, status or verify",
    ),
    "offline-grid": (GRID, "notebook 07's offline RL by quality: run, status or verify"),
    "conv-ppo": (GRID, "PPO with a convolutional image encoder: run, status or verify"),
    "reproduce": ("pclast_lite.reproduce", "run the notebooks top to bottom and stamp them"),
    "bench": ("pclast_lite.bench", "the environment, CQL, thread, exo and arm benchmarks"),
    "pretrained": ("pclast_lite.pretrained", "the shipped models: list, pack or verify"),
    "docs": ("pclast_lite.reporting.docs", "render README.md and docs/*.md from the templates"),
    "testtime": ("pclast_lite.testtime", "time the test command on a clean clone, as CI runs it"),
}
"""Command name -> (module whose ``main(argv, prog)`` runs it, or :data:`GRID` for a grid, whose
``grid_command(argv, prog, name)`` does; one-line description)."""

USAGE = "usage: python -m pclast_lite {" + ",".join(COMMANDS) + "} [options]"


def main(argv: list[str] | None = None) -> int:
    """Dispatch to a command's ``main``; its exit code (2 for a usage error)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] in (["-h"], ["--help"]):
        lines = [USAGE, "", "commands:"]
        lines += [f"  {name:13} {text}" for name, (_, text) in COMMANDS.items()]
        lines += ["", "python -m pclast_lite COMMAND --help describes a command's options."]
        print("\n".join(lines))
        return 0
    if not argv or argv[0] not in COMMANDS:
        got = f"unknown command {argv[0]!r}" if argv else "a command is required"
        print(f"{USAGE}\npython -m pclast_lite: error: {got}", file=sys.stderr)
        return 2
    name, prog = argv[0], f"python -m pclast_lite {argv[0]}"
    module = importlib.import_module(COMMANDS[name][0])
    if COMMANDS[name][0] == GRID:
        return module.grid_command(argv[1:], prog, name)
    return module.main(argv[1:], prog=prog)


if __name__ == "__main__":
    sys.exit(main())
