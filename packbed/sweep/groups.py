"""One sweep group's aggregated members: the type the aggregate (ensemble) and the effects (sensitivity) share.

Its own module so that sensitivity needs nothing of ensemble and ensemble can call sensitivity
without an import cycle.
"""

from __future__ import annotations

from dataclasses import dataclass, field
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
    #: what the scalars are (packbed.sweep.ensemble.Scalar), in the order of the table
    declared: list[Any] = field(default_factory=list)
    curves: list[Any] = field(default_factory=list)  # the curves aggregated (packbed.sweep.ensemble.Curve)


def tagged(groups: list[GroupResult], tag: str) -> list[Any]:
    """The declared scalars (packbed.sweep.ensemble.Scalar) that opt into a view (``table``, ``porosity``,
    ``sensitivity``)."""
    return [s for s in (groups[0].declared if groups else []) if s.declared is not None and tag in s.declared.tags]
