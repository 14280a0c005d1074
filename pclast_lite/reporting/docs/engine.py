"""The template engine: placeholders, filters, the blocks' registry and the context they read.

The syntax is described in :mod:`pclast_lite.reporting.docs`. Only light imports: the reporting
tables (torch and the experiment grids) are imported by the blocks that use them.
"""

from __future__ import annotations

import functools
import inspect
import json
import re
import statistics
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pclast_lite.core.config.settings import DEFAULT_PROFILE, Settings

if TYPE_CHECKING:
    from pclast_lite.reporting.ablation_tables import AblationRecords

_PLACEHOLDER = re.compile(r"\{\{(.*?)\}\}")
_EXPRESSION = re.compile(
    r"(?P<source>[\w/]+)(?P<keys>(?:\[[^\]]*\])*)(?P<filters>(?:\s*\|\s*\w+)*)\s*(?::(?P<spec>.*))?"
)


class DocsError(ValueError):
    """A template, or the data it asks for, cannot be rendered."""


@dataclass(frozen=True)
class Span:
    """A range of numbers, printed ``low-high`` (once when both print alike)."""

    low: float
    high: float


@dataclass(frozen=True)
class Listing:
    """Items printed ``a, b and c``."""

    items: tuple[Any, ...]


def _each(value: Any, apply: Callable[[float], float]) -> Any:
    return [apply(v) for v in value] if isinstance(value, list) else apply(value)


FILTERS: dict[str, Callable[[Any], Any]] = {
    "pct": lambda v: _each(v, lambda x: 100 * x),
    "minutes": lambda v: _each(v, lambda x: x / 60),
    "hours": lambda v: _each(v, lambda x: x / 3600),
    "ratio": lambda v: v[0] / v[1],
    "sum": sum,
    "mean": statistics.fmean,
    "median": statistics.median,
    "min": min,
    "max": max,
    "count": len,
    "range": lambda v: Span(min(v), max(v)),
    "and": lambda v: Listing(tuple(v)),
}
"""The filters a placeholder may apply, by name."""


def format_value(value: Any, spec: str = "") -> str:
    """``value`` as a template prints it: numbers with ``spec``, lists joined by " / "."""
    if isinstance(value, Span):
        low, high = format(value.low, spec), format(value.high, spec)
        return low if low == high else f"{low}-{high}"
    if isinstance(value, Listing):
        items = [format_value(v, spec) for v in value.items]
        return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]
    if isinstance(value, list | tuple):
        return " / ".join(format_value(v, spec) for v in value)
    return format(value, spec)


def _child(value: Any, key: str) -> Any:
    try:
        return value[int(key)] if isinstance(value, list | tuple) else value[key]
    except (KeyError, IndexError, ValueError, TypeError):
        known = list(value)[:12] if isinstance(value, dict) else f"{type(value).__name__}"
        raise DocsError(f"no key {key!r} (have {known})") from None


def select(value: Any, keys: list[str]) -> Any:
    """Follow ``keys`` into ``value``: see the module docstring for ``*`` and ``a,b``."""
    found, many = [value], False
    for key in keys:
        if key == "*":
            found = [
                v for item in found for v in (item.values() if isinstance(item, dict) else item)
            ]
            many = True
        elif "," in key and not all(isinstance(item, dict) and key in item for item in found):
            found = [_child(item, part.strip()) for item in found for part in key.split(",")]
            many = True
        else:
            found = [_child(item, key) for item in found]
    return found if many else found[0]


@dataclass
class Context:
    """What a template reads: the files under one root, loaded once."""

    root: Path
    """The repository (or a copy of its templates and results)."""

    _loaded: dict[str, Any] = field(default_factory=dict, repr=False)

    def record(self, name: str) -> Any:
        """``results/<name>.json``; a notebook's results (``NN_...``) must be the default
        profile's."""
        if name not in self._loaded:
            path = self.root / "results" / f"{name}.json"
            if not path.is_file():
                raise DocsError(f"{path} does not exist")
            record = json.loads(path.read_text(encoding="utf-8"))
            if re.fullmatch(r"\d\d_\w+", name) and record.get("profile") != DEFAULT_PROFILE:
                raise DocsError(f"{path} is not a {DEFAULT_PROFILE}-profile record")
            self._loaded[name] = record
        return self._loaded[name]

    def metrics(self, name: str) -> Any:
        """``metrics`` of ``results/<name>.json``."""
        return self.record(name)["metrics"]

    @functools.cached_property
    def settings(self) -> Settings:
        """The default profile's settings: the committed results' profile."""
        return Settings.for_profile(DEFAULT_PROFILE)

    @functools.cached_property
    def stamps(self) -> dict[str, dict[str, Any]]:
        """Each notebook's ``metadata["pclast_lite"]`` stamp by its number (``{}`` if none)."""
        stamps = {}
        for path in sorted((self.root / "notebooks").glob("[0-9][0-9]_*.ipynb")):
            metadata = json.loads(path.read_text(encoding="utf-8"))["metadata"]
            stamps[path.name[:2]] = metadata.get("pclast_lite", {})
        return stamps

    @functools.cached_property
    def notebook_times(self) -> dict[str, dict[str, float | None]] | None:
        """``results/notebook_times.json``'s notebooks, or ``None`` before it is recorded."""
        path = self.root / "results" / "notebook_times.json"
        if not path.is_file():
            return None
        return json.loads(path.read_text(encoding="utf-8"))["notebooks"]

    @functools.cached_property
    def table1_records(self) -> list[dict[str, Any]]:
        """Every validated record of the Table 1 sweep (``results/table1/``)."""
        from pclast_lite.experiments import runner, table1

        return [runner.read_record(run, self.settings) for run in table1.table1_runs(self.settings)]

    @functools.cached_property
    def table1(self) -> dict[tuple[str, str], tuple[float, float]]:
        """Table 1 as notebook 06 assembles it: the sweep's cells and the planner rows."""
        from pclast_lite.reporting import tables

        planners = tables.planner_cells(self.settings)
        if planners is None:
            raise DocsError("results/05_planning.json is missing or ran on other pairs")
        arm = tables.arm_planner_cells(self.settings) or {}
        return {**tables.sweep_cells(self.table1_records), **planners, **arm}

    @functools.cached_property
    def ablations(self) -> AblationRecords:
        """The ablation sweep's records (:class:`~pclast_lite.reporting.ablation_tables.
        AblationRecords`), every run of the grid present."""
        from pclast_lite.reporting.ablation_tables import AblationRecords

        records = AblationRecords.load(self.settings)
        if records.missing:
            raise DocsError(f"the ablation grid has no record of {records.missing[:5]} ...")
        return records


BLOCKS: dict[str, Callable[..., Any]] = {}
"""Placeholder name -> function of ``(context, *arguments)`` that renders it."""


def block(function: Callable[..., Any]) -> Callable[..., Any]:
    """Register ``function`` in :data:`BLOCKS` under its name."""
    BLOCKS[function.__name__] = function
    return function


def render(text: str, context: Context, template: str = "<text>") -> str:
    """``text`` with every placeholder replaced; errors name ``template`` and the placeholder."""

    def replace(match: re.Match[str]) -> str:
        try:
            return evaluate(match.group(1), context)
        except DocsError as error:
            raise DocsError(f"{template}: {{{{{match.group(1)}}}}}: {error}") from None

    return _PLACEHOLDER.sub(replace, text)


def evaluate(expression: str, context: Context) -> str:
    """One placeholder's text (without its braces)."""
    match = _EXPRESSION.fullmatch(expression.strip())
    if match is None:
        raise DocsError("not a placeholder: SOURCE[key]... | filter ... :spec")
    keys = re.findall(r"\[([^\]]*)\]", match["keys"])
    source = match["source"]
    if source in BLOCKS:
        try:
            inspect.signature(BLOCKS[source]).bind(context, *keys)
        except TypeError as error:
            raise DocsError(f"{source}: {error}") from None
        try:
            value = BLOCKS[source](context, *keys)
        except DocsError:
            raise
        except (KeyError, IndexError, ValueError) as error:
            raise DocsError(f"{source}{''.join(f'[{k}]' for k in keys)}: {error!r}") from None
    else:
        value = select(context.record(source), keys)
    for name in re.findall(r"\w+", match["filters"]):
        if name not in FILTERS:
            raise DocsError(f"unknown filter {name!r}; have {sorted(FILTERS)}")
        try:
            value = FILTERS[name](value)
        except (TypeError, ValueError, IndexError, ZeroDivisionError, statistics.StatisticsError):
            raise DocsError(f"the filter {name} cannot take {value!r}") from None
    try:
        return format_value(value, match["spec"] or "")
    except (TypeError, ValueError) as error:
        raise DocsError(f"cannot format {value!r}: {error}") from None
