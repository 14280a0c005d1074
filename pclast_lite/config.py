"""Profiles and per-stage configuration.

``PCLAST_PROFILE`` chooses the profile: ``full`` (the paper's protocol; the default) or ``quick``
(small sizes for tests). Each stage has one frozen dataclass; a profile changes sizes only.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass
from typing import Any

PROFILES = ("full", "quick")
"""The accepted values of ``PCLAST_PROFILE``."""


def current_profile() -> str:
    """The profile named by ``PCLAST_PROFILE`` (``full`` when unset)."""
    value = os.environ.get("PCLAST_PROFILE", "full").strip().lower() or "full"
    if value not in PROFILES:
        raise ValueError(f"PCLAST_PROFILE must be one of {PROFILES}; got {value!r}")
    return value


def _resolve(profile: str | None) -> str:
    if profile is None:
        return current_profile()
    if profile not in PROFILES:
        raise ValueError(f"profile must be one of {PROFILES}; got {profile!r}")
    return profile


@dataclass(frozen=True)
class DataConfig:
    """How the offline dataset of random-policy transitions is collected (paper §4.1)."""

    num_transitions: int
    """Length of the single random walk: 500K in the paper."""

    seed: int = 0
    """Seed of the walk's start and actions."""

    def __post_init__(self) -> None:
        _positive_int("num_transitions", self.num_transitions)
        _seed("seed", self.seed)

    @classmethod
    def for_profile(cls, profile: str | None = None) -> DataConfig:
        """The paper's 500K transitions in ``full``; 100K in ``quick``."""
        sizes = {"full": 500_000, "quick": 100_000}
        return cls(num_transitions=sizes[_resolve(profile)])

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-ready dict."""
        return asdict(self)


def _positive_int(name: str, value: Any) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        raise ValueError(f"{name} must be a positive int; got {value!r}")


def _seed(name: str, value: Any) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or value < 0:
        raise ValueError(f"{name} must be a non-negative int; got {value!r}")
