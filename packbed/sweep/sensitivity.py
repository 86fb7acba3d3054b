"""One knob at a time: how far each knob moves each quantity from the baseline, ranked (the tornado plot).

A sweep is a sensitivity design when, per base pipeline, one group changes
nothing (the baseline: its matrix values name the pipeline alone) and every
other group changes exactly one key. A knob's effect on a quantity is the
group means' differences from the baseline mean, over the knob's values; its
bar spans the lowest to the highest (zero, the baseline itself, included).
Knobs are ranked by the largest absolute difference. A difference counts as
beyond the seed scatter when it exceeds the combined 95 % half-widths of the
two means, sqrt(h_base^2 + h_group^2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from packbed.sweep.groups import GroupResult, tagged

def quantities(groups: list[GroupResult]) -> list[tuple[str, str, float, str]]:
    """(scalar key, label, display factor, display unit) of the scalars the analysers declare for the
    sensitivity ranking (tag ``sensitivity``), in declaration order."""
    out = []
    for scalar in tagged(groups, "sensitivity"):
        d = scalar.declared
        out.append((scalar.key, d.label, d.scale, d.display_unit if d.display_unit is not None else d.unit))
    return out


@dataclass
class Effect:
    base: str  # the base pipeline's stem (c1, c4)
    knob: str  # the dotted key
    quantity: str
    baseline: float
    points: list[tuple[Any, float, float, float]]  # (value, mean, difference, combined half-width)

    @property
    def low(self) -> tuple[Any, float]:
        """The knob's value at the bar's low end and its difference; (None, 0) where that end is the baseline."""
        value, _, diff, _ = min(self.points, key=lambda p: p[2])
        return (value, diff) if diff < 0.0 else (None, 0.0)

    @property
    def high(self) -> tuple[Any, float]:
        value, _, diff, _ = max(self.points, key=lambda p: p[2])
        return (value, diff) if diff > 0.0 else (None, 0.0)

    @property
    def size(self) -> float:
        return max((abs(p[2]) for p in self.points if math.isfinite(p[2])), default=math.nan)

    @property
    def beyond_scatter(self) -> bool:
        return any(math.isfinite(p[3]) and abs(p[2]) > p[3] for p in self.points)


def _half(stats: dict[str, float]) -> float:
    return stats["ci_hi"] - stats["mean"] if stats["n"] > 1 else math.nan


def design(groups: list[GroupResult]) -> dict[str, tuple[GroupResult, list[tuple[str, GroupResult]]]]:
    """Per base pipeline stem: its baseline group and its one-knob groups; empty if the sweep is not one-at-a-time."""
    out: dict[str, tuple[GroupResult, list[tuple[str, GroupResult]]]] = {}
    baselines = {}
    for g in groups:
        if not [k for k in g.values if k != "pipeline"]:
            baselines[Path(str(g.values.get("pipeline", "base"))).stem] = g
    for g in groups:
        knobs = [k for k in g.values if k != "pipeline"]
        stem = Path(str(g.values.get("pipeline", "base"))).stem
        if len(knobs) > 1 or stem not in baselines:
            return {}
        if knobs:
            out.setdefault(stem, (baselines[stem], []))[1].append((knobs[0], g))
    return out


def effects(groups: list[GroupResult]) -> list[Effect]:
    """Every (base, knob, quantity) effect, largest first within each base and quantity."""
    out = []
    for stem, (baseline, changed) in design(groups).items():
        for key, _, _, _ in quantities(groups):
            b = baseline.scalars[key]
            if b["n"] == 0:
                continue
            by_knob: dict[str, list] = {}
            for knob, g in changed:
                s = g.scalars[key]
                if s["n"] == 0:
                    continue
                half = math.sqrt(_half(b) ** 2 + _half(s) ** 2)
                by_knob.setdefault(knob, []).append((g.values[knob], s["mean"], s["mean"] - b["mean"], half))
            found = [Effect(stem, knob, key, b["mean"], points) for knob, points in by_knob.items()]
            out += sorted(found, key=lambda e: -e.size if math.isfinite(e.size) else 0.0)
    return out


def knob_label(knob: str) -> str:
    return knob.replace("settle.", "").replace("particles[0].", "")


def tornado(found: list[Effect], path: Path, groups: list[GroupResult] | None = None) -> Path | None:
    """One panel per (base, quantity): a bar per knob from its lowest to its highest difference, largest on top."""
    from matplotlib.figure import Figure

    from packbed.output.plots import save_figure

    declared = quantities(groups or [])
    order = [q[0] for q in declared]
    panels = sorted({(e.base, e.quantity) for e in found},
                    key=lambda p: (p[0], order.index(p[1]) if p[1] in order else len(order), p[1]))
    if not panels:
        return None
    bases = sorted({p[0] for p in panels})
    cols = max(sum(1 for p in panels if p[0] == b) for b in bases)
    knobs = max(sum(1 for e in found if (e.base, e.quantity) == p) for p in panels)
    fig = Figure(figsize=(5.2 * cols, 0.42 * knobs * len(bases) + 1.6 * len(bases)), layout="constrained")
    axes = fig.subplots(len(bases), cols, squeeze=False)
    units = {q[0]: (q[1], q[2], q[3]) for q in declared}
    for r, base in enumerate(bases):
        for c, (_, quantity) in enumerate(p for p in panels if p[0] == base):
            ax = axes[r][c]
            label, factor, unit = units.get(quantity, (quantity, 1.0, ""))
            rows = [e for e in found if e.base == base and e.quantity == quantity][::-1]  # largest on top
            for y, e in enumerate(rows):
                (lo_value, lo), (hi_value, hi) = e.low, e.high
                colour = "tab:red" if e.beyond_scatter else "tab:grey"
                ax.barh(y, factor * (hi - lo), left=factor * lo, color=colour, alpha=0.8, height=0.6)
                if lo_value is not None:
                    ax.text(factor * lo, y, f"{lo_value} ", ha="right", va="center", fontsize=7)
                if hi_value is not None:
                    ax.text(factor * hi, y, f" {hi_value}", ha="left", va="center", fontsize=7)
            ax.axvline(0.0, color="black", lw=0.8)
            ax.set_yticks(range(len(rows)), [knob_label(e.knob) for e in rows], fontsize=8)
            baseline = rows[0].baseline * factor if rows else math.nan
            ax.set_xlabel(f"change from the baseline ({baseline:.4g}{' ' + unit if unit else ''})", fontsize=8)
            ax.set_title(f"{base}: {label}", fontsize=9)
            ax.grid(axis="x", alpha=0.3)
            # a bar's left end is a sticky edge, which would cancel the margin there and clip its label
            ax.use_sticky_edges = False
            ax.margins(x=0.25)
        for c in range(sum(1 for p in panels if p[0] == base), cols):
            axes[r][c].set_visible(False)
    fig.suptitle("Knobs ranked by effect, one at a time (red: beyond the seed scatter, 95 %)", fontsize=10)
    return save_figure(fig, path)


def effect_rows(found: list[Effect]) -> list[list[Any]]:
    """Rows for tornado.csv: base, knob, quantity, value, group mean, difference, combined 95 % half-width."""
    return [[e.base, e.knob, e.quantity, value, mean, diff, None if not math.isfinite(half) else half]
            for e in found for value, mean, diff, half in e.points]

