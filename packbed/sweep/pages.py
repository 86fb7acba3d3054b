"""What the documentation pages made from sweeps share: how a path and a group's statistic are shown.

scripts/validation_page.py and scripts/sensitivity_page.py write docs/*.md
from a finished sweep; both must show the commands that made them without a
path of the machine they ran on, and both print a mean with its 95 %
half-width the same way.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence


def shown_path(path: str | Path, anchors: Sequence[Path] = ()) -> str:
    """``path`` relative to the first anchor (the repository) or the working directory that holds it, else
    its name alone: never an absolute path of this machine."""
    path = Path(path).resolve()
    for anchor in (*anchors, Path.cwd()):
        try:
            return path.relative_to(Path(anchor).resolve()).as_posix()
        except ValueError:
            continue
    return path.name


def cell(stats: dict[str, float], factor: float = 1.0, digits: str = ".4g") -> str:
    """``mean ± half-width`` of an ensemble statistic (:func:`packbed.sweep.ensemble.stats`), scaled by ``factor``."""
    if stats["n"] == 0 or not math.isfinite(stats["mean"]):
        return "–"
    if stats["n"] == 1:
        return f"{factor * stats['mean']:{digits}} (1 seed)"
    return f"{factor * stats['mean']:{digits}} ± {factor * (stats['ci_hi'] - stats['mean']):.2g}"
