"""One sweep group's aggregated members: the type the aggregate (ensemble) and the effects (sensitivity) share.

Its own module so that sensitivity needs nothing of ensemble and ensemble can call sensitivity
without an import cycle.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass
class GroupResult:
    dir: str
    label: str
    values: dict[str, Any]
    seeds: list[int]
    missing: list[str]
    reports: list[dict[str, Any]]
    scalars: dict[str, dict[str, float]]
