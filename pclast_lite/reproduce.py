"""Run the notebooks top to bottom, in order, and save them with their new outputs in place.

Each notebook runs in a fresh kernel from the notebooks folder, with PCLAST_PROFILE set to the
chosen profile and PCLAST_QUIET=1 (no progress bars in saved outputs). Its metadata gets a
"pclast_lite" record: the profile, the seconds it took, whether the cache started empty, whether
the shipped models were used, the date and the package versions.

With --empty-cache each notebook starts from a new, empty cache (PCLAST_CACHE_DIR), as on a fresh
clone: its seconds are then what a student waits, and in the full profile they are also written
to results/notebook_times.json (as shipped_seconds, or retrain_seconds when PCLAST_PRETRAINED=off).

This REWRITES the tracked notebook files: their committed outputs are replaced by this run's.

examples:
  python -m pclast_lite.reproduce                  every notebook, full profile
  python -m pclast_lite.reproduce --only 00 02     notebooks 00 and 02
  python -m pclast_lite.reproduce --profile quick  the test profile (outputs not for committing)
  python -m pclast_lite.reproduce --empty-cache    every notebook as on a fresh clone, timed
"""

from __future__ import annotations

import datetime
import json
import sys
import tempfile
import time
from pathlib import Path

# Only light imports here: `--help` must answer at once. nbformat, nbclient and the package's
# version report are imported when a notebook actually runs.
from pclast_lite.core.cli import docstring_parser
from pclast_lite.core.config.settings import DEFAULT_PROFILE, PROFILES

DEFAULT_NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"

DEFAULT_TIMEOUT = 7200
"""Seconds a single cell may run before the notebook fails."""

TIMES = Path(__file__).resolve().parents[1] / "results" / "notebook_times.json"
"""The full profile's empty-cache times per notebook (written by ``--empty-cache``)."""


def find_notebooks(folder: Path, only: list[str] | None = None) -> list[Path]:
    """The ``NN_*.ipynb`` notebooks in ``folder``, sorted; ``only`` keeps those numbers."""
    notebooks = sorted(p for p in folder.glob("[0-9][0-9]_*.ipynb"))
    if only:
        wanted = {n.zfill(2) for n in only}
        unknown = wanted - {p.name[:2] for p in notebooks}
        if unknown:
            raise ValueError(
                f"no notebook numbered {sorted(unknown)} in {folder}; "
                f"have {[p.name[:2] for p in notebooks]}"
            )
        notebooks = [p for p in notebooks if p.name[:2] in wanted]
    return notebooks


def run_notebook(path: Path, profile: str, timeout: int, empty_cache: bool = False) -> float:
    """Execute ``path`` in place in ``profile``, stamp its metadata, return the seconds taken.

    ``empty_cache`` runs it with a new, empty ``PCLAST_CACHE_DIR`` (removed afterwards).
    """
    if profile not in PROFILES:
        raise ValueError(f"profile must be one of {PROFILES}; got {profile!r}")
    import nbformat
    from nbclient import NotebookClient

    from pclast_lite.core.cache import pretrained_enabled
    from pclast_lite.core.environ import environment
    from pclast_lite.core.outputs import versions

    notebook = nbformat.read(path, as_version=4)
    with tempfile.TemporaryDirectory(prefix="pclast-cache-") as scratch:
        values = {"PCLAST_PROFILE": profile, "PCLAST_QUIET": "1"}
        start = time.perf_counter()
        with environment({**values, **({"PCLAST_CACHE_DIR": scratch} if empty_cache else {})}):
            client = NotebookClient(
                notebook,
                timeout=timeout,
                kernel_name="python3",
                resources={"metadata": {"path": str(path.parent)}},
                # An explorer's state is its images: hundreds of KB per run in git, and the
                # widgets come back when a student runs the notebook.
                store_widget_state=False,
            )
            client.execute()
        seconds = time.perf_counter() - start
    notebook.metadata["pclast_lite"] = {
        "profile": profile,
        "seconds": round(seconds, 1),
        "empty_cache": empty_cache,
        "pretrained": pretrained_enabled(),
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "versions": versions(),
    }
    nbformat.write(notebook, path)
    if empty_cache and profile == DEFAULT_PROFILE:
        record_time(path.name[:2], seconds, pretrained_enabled(), versions())
    return seconds


def record_time(
    number: str, seconds: float, pretrained: bool, host: dict[str, str], path: Path = TIMES
) -> Path:
    """Write notebook ``number``'s empty-cache seconds into the times file ``path``."""
    from pclast_lite.core.io import write_json

    times = json.loads(path.read_text(encoding="utf-8")) if path.is_file() else {"notebooks": {}}
    entry = times["notebooks"].setdefault(
        number, {"shipped_seconds": None, "retrain_seconds": None}
    )
    entry["shipped_seconds" if pretrained else "retrain_seconds"] = round(seconds, 1)
    times["notebooks"] = dict(sorted(times["notebooks"].items()))
    times["versions"] = host
    return write_json(path, times)


def main(argv: list[str] | None = None, prog: str = "python -m pclast_lite.reproduce") -> int:
    """Command-line entry point (also ``python -m pclast_lite reproduce``)."""
    parser = docstring_parser(__doc__, prog)
    parser.add_argument(
        "--profile", choices=PROFILES, default=DEFAULT_PROFILE, help="default: %(default)s"
    )
    parser.add_argument(
        "--only", nargs="+", metavar="NN", help="notebook numbers to run (default: all)"
    )
    parser.add_argument(
        "--notebooks", type=Path, default=DEFAULT_NOTEBOOKS, help="default: %(default)s"
    )
    parser.add_argument(
        "--timeout",
        type=int,
        default=DEFAULT_TIMEOUT,
        help="seconds allowed per cell (default: %(default)s)",
    )
    parser.add_argument(
        "--empty-cache",
        action="store_true",
        help="run each notebook from a new, empty cache and record its time",
    )
    args = parser.parse_args(argv)
    total = 0.0
    for path in find_notebooks(args.notebooks, args.only):
        print(f"running {path.name} ({args.profile}) ...", flush=True)
        seconds = run_notebook(path, args.profile, args.timeout, args.empty_cache)
        total += seconds
        print(f"  done in {seconds:.1f} s", flush=True)
    print(f"all done in {total:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
