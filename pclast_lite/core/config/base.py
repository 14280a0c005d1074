"""The base of every stage's configuration (:class:`_Config` and its ``to_dict``) and
the argument checks they share.
"""

from __future__ import annotations

import math
from dataclasses import asdict, fields
from typing import Any, ClassVar


class _Config:
    """Shared behaviour of the stage configurations."""

    ADDED_LATER: ClassVar[tuple[str, ...]] = ()
    """Fields added after results and caches were first recorded with this configuration:
    :meth:`to_dict` leaves each out while it holds its default (the behaviour from before it
    existed), so the committed records and the cache keys written before it stay valid; loading
    a dict without it gives the default back."""

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-ready dict (without :attr:`ADDED_LATER` fields at default)."""
        values = asdict(self)  # type: ignore[call-overload]
        for item in fields(self):  # type: ignore[arg-type]
            if item.name in self.ADDED_LATER and values[item.name] == item.default:
                del values[item.name]
        return values


def _positive_int(name: str, value: Any) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        raise ValueError(f"{name} must be a positive int; got {value!r}")


def _non_negative_int(name: str, value: Any) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or value < 0:
        raise ValueError(f"{name} must be a non-negative int; got {value!r}")


def _positive_float(name: str, value: Any) -> None:
    if not isinstance(value, float) or not 0.0 < value < math.inf:
        raise ValueError(f"{name} must be a positive, finite float; got {value!r}")


def _non_negative_float(name: str, value: Any) -> None:
    if not isinstance(value, float) or not 0.0 <= value < math.inf:
        raise ValueError(f"{name} must be a non-negative, finite float; got {value!r}")


def expect_type(name: str, value: Any, kind: type) -> None:
    """Raise ``TypeError`` unless ``value`` is a ``kind`` (a configuration passed by mistake)."""
    if not isinstance(value, kind):
        raise TypeError(f"{name} must be a {kind.__name__}; got {type(value).__name__} {value!r}")


def _unit_interval(name: str, value: Any) -> None:
    if not isinstance(value, float) or not 0.0 < value < 1.0:
        raise ValueError(f"{name} must be a float in (0, 1); got {value!r}")


def _distinct_tuple(name: str, value: Any, kind: type) -> None:
    """Refuse ``value`` unless it is a non-empty tuple of distinct ``kind`` items (a string is
    not a tuple of names: it would be read letter by letter)."""
    if not isinstance(value, tuple) or not value:
        raise ValueError(
            f"{name} must be a non-empty tuple of {kind.__name__}; got {type(value).__name__} "
            f"{value!r}"
        )
    if not all(isinstance(v, kind) and not isinstance(v, bool) for v in value):
        raise ValueError(f"{name} must hold only {kind.__name__} items; got {value!r}")
    if len(set(value)) != len(value):
        raise ValueError(f"{name} lists an item twice: {value!r}")
