"""Contact treatments: how the particles are changed where they touch, so a mesher meets no degenerate gap.

``shrink:F``  every particle scaled by F (0 < F < 1) about its centroid;
``caps:GAP``  at every contact closer than GAP (Dp), both bodies cut flat by planes normal to the
              contact, GAP apart (at the wall: the particle cut GAP from the wall);
``bridges:R`` every contact closer than the contact tolerance joined by a cylinder of diameter R·Dp
              along the contact normal (at the wall: the bridge runs into the wall);
``none``      the particles as they are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from packbed.errors import PackbedError

KINDS = ("none", "shrink", "caps", "bridges")
#: Smallest value of each treatment: below it the geometry degenerates (shrink:1e-320 made zero-size bodies and
#: failed with exit 1) and no mesher could use the result anyway.
SMALLEST = {"shrink": 0.1, "caps": 1e-4, "bridges": 1e-3}
ALLOWED = ("none, shrink:F (0.1 <= F < 1), caps:GAP (1e-4 <= GAP < 0.5 Dp) or bridges:R (1e-3 <= R < 1, "
           "diameter / Dp)")


@dataclass(frozen=True)
class Treatment:
    kind: str
    value: float | None = None

    def __str__(self) -> str:
        return self.kind if self.value is None else f"{self.kind}:{self.value:g}"


def parse_treatment(spec: str | None) -> Treatment:
    """``--treat`` as given on the command line; a bad one is one line naming the option and what is allowed."""
    if spec is None or spec.strip() in ("", "none"):
        return Treatment("none")
    kind, sep, text = spec.strip().partition(":")
    if kind in KINDS[1:] and not sep:
        raise PackbedError(f"--treat: {kind} needs a value, as in {kind}:{ {'shrink': 0.99, 'caps': 0.02, 'bridges': 0.2}[kind]}; allowed: {ALLOWED}")
    if kind not in KINDS[1:]:
        raise PackbedError(f"--treat: {spec!r} is not a treatment; allowed: {ALLOWED}")
    try:
        value = float(text)
    except ValueError:
        raise PackbedError(f"--treat: {kind} needs a number after ':', got {text!r}; allowed: {ALLOWED}") from None
    limit = {"shrink": 1.0, "caps": 0.5, "bridges": 1.0}[kind]
    if not (math.isfinite(value) and SMALLEST[kind] <= value < limit):
        raise PackbedError(f"--treat: {kind}:{text} is out of range; allowed: {ALLOWED}")
    return Treatment(kind, value)
