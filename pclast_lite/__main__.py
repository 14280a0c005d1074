"""The command line: ``python -m pclast_lite <command> [options]``.

Each command is one module's ``main``, imported only when it is chosen, so that ``--help``
answers at once: ``table1`` (the Table 1 baselines sweep), ``ablations`` (the ablation sweep),
``decomposition`` (the planner with parts replaced by the truth),
``reproduce`` (run every notebook in the full profile), ``bench`` (the micro-benchmarks),
``pretrained`` (the shipped models: list, pack, verify), ``docs`` (render the README and
docs) and ``testtime`` (time the test command on a clean clone).
"""

from __future__ import annotations

import importlib
import sys

COMMANDS: dict[str, tuple[str, str]] = {
    "table1": ("pclast_lite.experiments.table1", "the Table 1 baselines sweep: run or status"),
    "ablations": ("pclast_lite.experiments.ablations", "the ablation sweep: run or status"),
    "decomposition": (
        "pclast_lite.experiments.decomposition",
        "the planner with parts replaced by the truth: run or status",
    ),
    "reproduce": ("pclast_lite.reproduce", "run the notebooks top to bottom and stamp them"),
    "bench": ("pclast_lite.bench", "the environment, CQL, thread, exo and arm benchmarks"),
    "pretrained": ("pclast_lite.pretrained", "the shipped models: list, pack or verify"),
    "docs": ("pclast_lite.reporting.docs", "render README.md and docs/*.md from the templates"),
    "testtime": ("pclast_lite.testtime", "time the test command on a clean clone, as CI runs it"),
}
"""Command name -> (module whose ``main(argv, prog)`` runs it, one-line description)."""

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
    module = importlib.import_module(COMMANDS[argv[0]][0])
    return module.main(argv[1:], prog=f"python -m pclast_lite {argv[0]}")


if __name__ == "__main__":
    sys.exit(main())
