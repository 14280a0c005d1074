"""What the command-line tools share: a parser whose help is the module's docstring.

Light on purpose (the standard library only): ``--help`` must answer before torch loads.
"""

from __future__ import annotations

import argparse


def docstring_parser(doc: str | None, prog: str) -> argparse.ArgumentParser:
    """An argument parser for ``prog`` described by a module docstring ``doc``: the text before
    its ``examples:`` line is the description, that line and what follows the epilog."""
    description, found, examples = (doc or "").partition("examples:")
    return argparse.ArgumentParser(
        prog=prog,
        description=description.strip(),
        epilog=(found + examples).rstrip() or None,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
