"""How figures read on the page: numbers, verdicts, Markdown tables and blank figures."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def fmt(x: Any, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    if isinstance(x, (int, np.integer)):
        return f"{x:,}"
    if x != 0 and (abs(x) < 10 ** -(digits - 1) or abs(x) >= 1e5):
        return f"{x:.{digits - 1}e}"
    return f"{x:.{digits}g}" if abs(x) < 1 else f"{x:,.{max(digits - int(math.log10(abs(x))) - 1, 0)}f}"


def verdict(ok: bool | None, scaled: str = "") -> str:
    """'met', '**not met**' or 'not measured'; ``scaled`` names a reduced scale the figure was measured at."""
    if ok is None:
        return "not measured"
    text = "met" if ok else "**not met**"
    return f"{text} ({scaled} scale)" if scaled else text


#: The status of a row that gives a figure beside a target judged in another row.
FOR_REFERENCE = "for reference"
#: Issue 12's C6 target ("≤ 20 s on this 2-core machine") is judged on both cores, by the parallel section's
#: two-thread fill, whose bed is the one-thread bed bit for bit; sections that fill C6 on one thread give that
#: figure under this row.
ONE_THREAD_ROW = ("C6 (fast preset) fill to 20 Dp on one thread (issue 12's ≤ 20 s on this 2-core machine is "
                  "judged on both cores: the parallel section's row)")


def reduced(scale) -> str:
    """The scale's name where its fills are smaller than the issue's, else ''."""
    return "" if scale.name == "full" else scale.name


def table(header: list[str], rows: list[list[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    lines += ["| " + " | ".join(x if isinstance(x, str) else fmt(x) for x in row) + " |" for row in rows]
    return "\n".join(lines)


def figure(width: float, height: float, panels: int = 1):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    return fig, [fig.add_subplot(1, panels, k + 1) for k in range(panels)]
