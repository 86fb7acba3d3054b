"""A sweep's answer: per group of the matrix, each quantity's mean, spread and confidence over the seeds.

The members of a group differ only by seed, so their scatter is the
bed-to-bed scatter. For every scalar the members' analysers declare
(:class:`packbed.plugin.analyser.Scalar`: the geometric plateau, the interior Monte
Carlo porosity, a third-party analyser's value, ...) and the run's element
count and fill time, a group gets the mean, the sample standard deviation
and the 95 % confidence interval of the mean, ``mean ± t(0.975,
n−1)·sd/√n`` (Student t, so a handful of seeds is not over-trusted). Every
declared curve (:class:`packbed.plugin.analyser.Curve`: ε(h), the radial and axial
profiles, ...) is averaged point by point over the members' common range,
with the same band. Nothing here knows an analyser by name.
The analysers' own standard errors (Monte Carlo noise) are not added in:
they are far below the seed scatter at the default point counts, and the
seed scatter already contains them.
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from packbed.runs.report import load_report, spread
from packbed.sweep.groups import GroupResult, tagged
from packbed.sweep.spec import load_description
from packbed.output.tables import write_table

CONFIDENCE = 0.95


def _result(report: dict[str, Any], analyser: str) -> dict[str, Any] | None:
    """The first result of the analyser named ``analyser`` (a page script's own reading of a known analyser)."""
    for key, result in report.get("analysers", {}).items():
        if result.get("analyser", key) == analyser:
            return result
    return None


@dataclass(frozen=True)
class Scalar:
    """One number per member that the aggregate gives mean, sd and confidence interval for."""

    key: str
    label: str
    read: Callable[[dict[str, Any]], float | None]
    declared: Any = None  # the analyser's packbed.plugin.analyser.Scalar; None for a run's own counts and timings


#: What every run reports whatever its analysers: aggregated after the analysers' declared scalars.
RUN_SCALARS: tuple[Scalar, ...] = (
    Scalar("elements", "elements", lambda r: float(r.get("counts", {}).get("elements", math.nan))),
    Scalar("fill_seconds", "fill time / s", lambda r: float(r.get("timings", {}).get("fill", math.nan))),
)


@dataclass(frozen=True)
class Curve:
    """A declared curve over the members: its file stem and how each member's (x, y) is read."""

    stem: str
    xlabel: str
    ylabel: str
    title: str
    declared: Any  # packbed.plugin.analyser.Curve


def _reader(analyser_key: str, declared: Any) -> Callable[[dict[str, Any]], float | None]:
    from packbed.plugin.analyser import number

    def read(report: dict[str, Any]) -> float | None:
        found = resolved(report).get(analyser_key)
        return None if found is None else number(found.data, declared.path)

    return read


def declared(reports: Sequence[dict[str, Any]]) -> tuple[list[Scalar], list[Curve]]:
    """The scalars and curves the members' analysers declare, in order of first appearance (the members'
    results resolved by :func:`resolve` first)."""
    from packbed.plugin.analyser import Curve as DeclaredCurve
    from packbed.plugin.analyser import Scalar as DeclaredScalar

    scalars: dict[str, Scalar] = {}
    curves: dict[str, Curve] = {}
    for report in reports:
        for result in resolved(report).values():
            for output in result.outputs:
                key = result.output_key(output.name)
                if isinstance(output, DeclaredScalar) and key not in scalars:
                    unit = f" / {output.unit}" if output.unit else ""
                    scalars[key] = Scalar(key, output.label + unit, _reader(result.key, output), output)
                elif isinstance(output, DeclaredCurve) and key not in curves:
                    curves[key] = Curve(key, output.x.axis_label(), output.y.axis_label(),
                                        f"{output.title or output.y.label}, mean over seeds", output)
    return list(scalars.values()) + list(RUN_SCALARS), list(curves.values())


class ResolvedReport(dict):
    """A member's report as it was read (a plain dict to every reader, JSON included), with its analyser
    results and their declarations (:class:`packbed.plugin.analyser.Result`) beside it in ``results``."""

    results: dict[str, Any]


def resolve(report: dict[str, Any], plugins: Any = None) -> ResolvedReport:
    """``report`` with its results and what they declare resolved once (:func:`packbed.plugin.analyser.results`)."""
    from packbed.plugin.analyser import results

    out = ResolvedReport(report)
    out.results = {r.key: r for r in results(report, plugins)}
    return out


def resolved(report: dict[str, Any]) -> dict[str, Any]:
    """The resolved results of a report from :func:`resolve`; none for a plain dict."""
    return getattr(report, "results", None) or {}


def curve_points(curve: Curve, report: dict[str, Any]) -> tuple[Sequence[float], Sequence[float]] | None:
    from packbed.output.plots import curve_points as points

    for result in resolved(report).values():
        if result.output_key(curve.declared.name) == curve.stem and curve.declared in result.outputs:
            found = points(curve.declared, result.data)
            if found is not None:
                return found
    return None


def t_quantile(n: int) -> float:
    """Two-sided Student t factor for ``n`` samples at :data:`CONFIDENCE`; NaN below 2 samples."""
    if n < 2:
        return math.nan
    from scipy.stats import t

    return float(t.ppf(0.5 + CONFIDENCE / 2.0, n - 1))


def stats(values: Sequence[float]) -> dict[str, float]:
    """n, mean, sd (n − 1) and the 95 % confidence interval of the mean; NaN where there are too few values."""
    data = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    n = len(data)
    mean = float(data.mean()) if n else math.nan
    sd = float(data.std(ddof=1)) if n > 1 else math.nan
    half = t_quantile(n) * sd / math.sqrt(n) if n > 1 else math.nan
    return {"n": n, "mean": mean, "sd": sd, "ci_lo": mean - half, "ci_hi": mean + half}


def curve_stats(series: list[tuple[Sequence[float], Sequence[float]]]) -> dict[str, np.ndarray] | None:
    """Point-by-point statistics over the members' common x range (the grid of the member with the fewest points)."""
    series = [(np.asarray(x, dtype=float), np.asarray(y, dtype=float)) for x, y in series if len(x)]
    if not series:
        return None
    lo = max(x[0] for x, _ in series)
    hi = min(x[-1] for x, _ in series)
    grid = min((x for x, _ in series), key=len)
    grid = grid[(grid >= lo - 1e-12) & (grid <= hi + 1e-12)]
    if not len(grid):
        return None
    ys = np.array([np.interp(grid, x, y) for x, y in series])  # equal grids: the values themselves
    n = np.sum(np.isfinite(ys), axis=0)
    with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
        # a point no member has a value at (a declared curve may hold nulls) is NaN, said once by the NaN itself
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(np.where(np.isfinite(ys), ys, np.nan), axis=0) if ys.size else grid * np.nan
        sd = np.nanstd(ys, axis=0, ddof=1) if len(series) > 1 else np.full(len(grid), np.nan)
        factor = np.array([t_quantile(int(k)) for k in n])
        half = factor * sd / np.sqrt(n)
    return {"x": grid, "n": n, "mean": mean, "sd": sd, "ci_lo": mean - half, "ci_hi": mean + half}


def _label(values: dict[str, Any]) -> str:
    from packbed.sweep.spec import parse_path

    parts = []
    for key, value in values.items():
        name = "pipeline" if key == "pipeline" else str(parse_path(key)[-1])
        shown = Path(value).stem if key == "pipeline" else value
        parts.append(f"{name}={shown}")
    return " ".join(parts) or "base"


def aggregate(sweep_dir: Path, plugins: Any = None) -> tuple[dict[str, Any], list[GroupResult]]:
    """The sweep's description and, per group, its finished members' reports and scalar statistics.

    The scalars and curves are those the members' analysers declare (:mod:`packbed.plugin.analyser`), the same
    set for every group (a group without a value gets n = 0).
    """
    description = load_description(sweep_dir)
    found = []
    for group in description["groups"]:
        members = [m for m in description["members"] if m["group"] == group["dir"]]
        reports, seeds, missing = [], [], []
        for member in members:
            try:
                reports.append(load_report(Path(sweep_dir) / member["dir"]))
                seeds.append(member["seed"])
            except Exception:  # unfinished or failed: counted, not averaged
                missing.append(member["id"])
        found.append((group["dir"], group["values"], reports, seeds, missing))
    return description, aggregate_groups(found, plugins)


def aggregate_groups(found: Sequence[tuple[str, dict[str, Any], list[dict[str, Any]], list[int], list[str]]],
                     plugins: Any = None) -> list[GroupResult]:
    """Per group ``(dir, matrix values, finished reports, their seeds, unfinished member ids)``: its
    statistics over the scalars and curves the reports' analysers declare (what :func:`aggregate` does
    with a sweep directory's members; also for reports gathered any other way)."""
    if plugins is None:
        from packbed.plugin.manager import get_plugins

        plugins = get_plugins()
    found = [(d, values, [resolve(r, plugins) for r in reports], seeds, missing)
             for d, values, reports, seeds, missing in found]
    scalars, curves = declared([r for _, _, reports, _, _ in found for r in reports])
    groups = []
    for group_dir, values, reports, seeds, missing in found:
        stats_of = {s.key: stats([s.read(r) for r in reports]) for s in scalars}
        groups.append(GroupResult(group_dir, _label(values), values, seeds, missing, reports, stats_of, scalars, curves))
    return groups


def windows(groups: list[GroupResult], tag: str = "table") -> str:
    """Where in the bed the scalars of a view come from (their declared ``where``), for its heading."""
    from packbed.plugin.analyser import described

    parts = []
    for scalar in tagged(groups, tag):
        if not scalar.declared.where:
            continue
        found = sorted({text for g in groups for r in g.reports
                        if (res := resolved(r).get(_analyser_key(r, scalar)))
                        and (text := described(scalar.declared.where, res.data))})
        parts.append(f"{scalar.declared.label}: {', '.join(found) or '–'}")
    return "; ".join(parts) or "no windows declared"


def _analyser_key(report: dict[str, Any], scalar: Scalar) -> str | None:
    for key, result in resolved(report).items():
        if scalar.declared in result.outputs and result.output_key(scalar.declared.name) == scalar.key:
            return key
    return None


def format_table(description: dict[str, Any], groups: list[GroupResult]) -> str:
    finished = sum(len(g.reports) for g in groups)
    total = finished + sum(len(g.missing) for g in groups)
    lines = [f"packbed sweep '{description['name']}': {len(groups)} groups, {finished} of {total} members finished",
             f"  mean ± 95 % confidence half-width (Student t over seeds), sd in brackets; {windows(groups)}"]
    width = max([len(g.label) for g in groups] + [5])
    shown = tagged(groups, "table")
    widths = [max(28, len(s.declared.label)) for s in shown]  # a column is as wide as its declared label
    lines.append((f"  {'group':<{width}}  seeds   " + "  ".join(f"{s.declared.label:<{w}}" for s, w in zip(shown, widths))).rstrip())
    for g in groups:
        cells = []
        for scalar, w in zip(shown, widths):
            s = g.scalars[scalar.key]
            if s["n"] == 0:
                cells.append(f"{'–':<{w}}")
            elif s["n"] == 1:
                cells.append(f"{s['mean']:.4f} (one seed)".ljust(w))
            else:
                cells.append(f"{s['mean']:.4f} ± {spread(s['ci_hi'] - s['mean'])} ({spread(s['sd'])})".ljust(w))
        missing = f"  ({len(g.missing)} unfinished)" if g.missing else ""
        lines.append(f"  {g.label:<{width}}  {len(g.reports):>5}   {'  '.join(cells)}{missing}".rstrip())
    return "\n".join(lines + headline_lines(groups))


def headline_lines(groups: list[GroupResult]) -> list[str]:
    """The run table's headline rule under the sweep's table: which column to quote, or why none (the demo
    sweep's Monte Carlo window is 2 Dp thick); judged on each group's first finished member."""
    from packbed.plugin.manager import get_plugins
    from packbed.runs.report import HEADLINE_RULE, headline

    plugins = get_plugins()
    verdicts: dict[str, int] = {}
    for group in groups:
        if group.reports:
            value, _, where = headline(group.reports[0], plugins)
            verdict = f"the interior Monte Carlo ε column ({where})" if value is not None else f"n/a, {where}"
            verdicts[verdict] = verdicts.get(verdict, 0) + 1
    if not verdicts:
        return []
    if len(verdicts) == 1:
        return [f"  {HEADLINE_RULE}", f"  headline porosity ε: {next(iter(verdicts))}"]
    return [f"  {HEADLINE_RULE}", *(f"  headline porosity ε for {count} group{'s' * (count != 1)}: {verdict}"
                                   for verdict, count in verdicts.items())]


def write_outputs(description: dict[str, Any], groups: list[GroupResult], out_dir: Path) -> list[Path]:
    """``summary.csv`` (one row per group), and per curve a CSV and a PNG overlaying the groups."""
    from packbed.output.plots import save_figure

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    keys = list(description.get("keys", []))
    columns = ["group", *keys, "seeds", "finished", "unfinished"]
    scalars = groups[0].declared if groups else []
    columns += [f"{s.key}_{part}" for s in scalars for part in ("mean", "sd", "ci95_lo", "ci95_hi")]
    rows = []
    for g in groups:
        row = [g.dir, *(g.values.get(k) for k in keys), " ".join(map(str, g.seeds)), len(g.reports), len(g.missing)]
        for s in scalars:
            st = g.scalars[s.key]
            row += [st["mean"], st["sd"], st["ci_lo"], st["ci_hi"]]
        rows.append([None if isinstance(v, float) and math.isnan(v) else v for v in row])
    written = [write_table(out_dir / "summary.csv", columns, rows)]

    from packbed.sweep import sensitivity

    found = sensitivity.effects(groups)
    if found:  # one knob at a time: rank the knobs
        written.append(write_table(out_dir / "tornado.csv", ("base", "knob", "quantity", "value", "mean", "difference",
                                                              "ci95_half_width"), sensitivity.effect_rows(found)))
        plot = sensitivity.tornado(found, out_dir / "tornado.png", groups)
        if plot is not None:
            written.append(plot)

    points = tagged(groups, "porosity")
    if points:
        written.append(save_figure(porosity_figure(groups, points), out_dir / "porosity.png"))

    for curve in groups[0].curves if groups else []:
        per_group = []
        for g in groups:
            series = [pts for r in g.reports if (pts := curve_points(curve, r)) is not None]
            st = curve_stats(series)
            if st is not None:
                per_group.append((g, st))
        if not per_group:
            continue
        written.append(save_figure(curve_figure(curve, per_group), out_dir / f"{curve.stem}.png"))
        table_rows = ((g.dir, *row) for g, st in per_group
                      for row in zip(st["x"].tolist(), st["n"].tolist(), st["mean"].tolist(), st["sd"].tolist(),
                                     st["ci_lo"].tolist(), st["ci_hi"].tolist()))
        clean = ([None if isinstance(v, float) and math.isnan(v) else v for v in row] for row in table_rows)
        written.append(write_table(out_dir / f"{curve.stem}.csv", ("group", "x", "n", "mean", "sd", "ci95_lo", "ci95_hi"),
                                   clean))
    return written


# ---- figures that scale with the number of groups ------------------------------------------------------

#: Groups one curve plot overlays; more are drawn as small multiples (a 46-group overlay was unreadable).
OVERLAY_GROUPS = 8
#: Groups the porosity plot lays out along x; more go down the y axis, one row each, so labels stay legible.
COLUMN_GROUPS = 12


def _shown(key: str, value: Any) -> str:
    return Path(value).stem if key == "pipeline" else str(value)


def _knob(key: str) -> str:
    from packbed.sweep.spec import parse_path

    return "pipeline" if key == "pipeline" else str(parse_path(key)[-1])


def panels(groups: Sequence[GroupResult]) -> list[tuple[str, list[GroupResult], list[str]]]:
    """Small multiples of many groups: ``(title, groups, short labels)`` per panel.

    Groups that set the same matrix keys share a panel (a one-knob-at-a-time sweep: one panel per knob,
    its values side by side); keys every group sets (the pipeline of a sensitivity sweep) split nothing and
    stay in the labels. A panel of more than :data:`OVERLAY_GROUPS` is split in order.
    """
    common = set.intersection(*(set(g.values) for g in groups)) if groups else set()
    by_keys: dict[tuple[str, ...], list[GroupResult]] = {}
    for g in groups:
        by_keys.setdefault(tuple(k for k in g.values if k not in common), []).append(g)
    out = []
    for keys, members in by_keys.items():
        if keys or len(by_keys) > 1:
            name = ", ".join(_knob(k) for k in keys) or "base"
        else:  # every group sets the same keys (a full matrix): name the panels by the keys that vary
            name = ", ".join(_knob(k) for k in groups[0].values if k in common and len({repr(g.values[k]) for g in groups}) > 1)
        chunks = [members[i:i + OVERLAY_GROUPS] for i in range(0, len(members), OVERLAY_GROUPS)]
        for index, chunk in enumerate(chunks):
            part = f" ({index + 1}/{len(chunks)})" if len(chunks) > 1 else ""
            labels = [" ".join(_shown(k, v) for k, v in g.values.items()) or "base" for g in chunk]
            out.append((name + part, chunk, labels))
    return out


def curve_figure(curve: Any, per_group: list[tuple[GroupResult, dict[str, np.ndarray]]]):
    """One overlay of the groups' mean curves with their bands; small multiples, shared axes, for many groups."""
    from matplotlib.figure import Figure

    from packbed.output.plots import legend, panel_grid

    heading = f"{curve.title}\nband: 95 % confidence interval of the mean (Student t)"
    if len(per_group) <= OVERLAY_GROUPS:
        fig = Figure(figsize=(7.0, 4.8), layout="constrained")
        ax = fig.add_subplot()
        for g, st in per_group:
            (line,) = ax.plot(st["x"], st["mean"], lw=1.4, label=f"{g.label} ({len(g.reports)} seeds)")
            ax.fill_between(st["x"], st["ci_lo"], st["ci_hi"], color=line.get_color(), alpha=0.25, lw=0)
        ax.set_xlabel(curve.xlabel)
        ax.set_ylabel(curve.ylabel)
        ax.set_xlim(left=0)
        ax.grid(alpha=0.3)
        ax.set_title(heading, fontsize=10)
        legend(ax, per_group)
        return fig
    stats_of = {id(g): st for g, st in per_group}
    found = panels([g for g, _ in per_group])
    base = next((members for name, members, _ in found if name == "base"), [])
    rows, cols = panel_grid(len(found))
    fig = Figure(figsize=(4.6 * cols, 2.9 * rows + 0.9), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False, sharex=True, sharey=True)
    for ax, (name, members, labels) in zip(axes.flat, found):
        if name != "base":  # the baseline in every panel, so each knob reads against it
            for g, dashes in zip(base, itertools.cycle(("--", ":", "-."))):
                st = stats_of[id(g)]
                ax.plot(st["x"], st["mean"], color="0.35", lw=0.9, ls=dashes,
                        label=f"base {' '.join(_shown(k, v) for k, v in g.values.items())}".strip())
        for g, label in zip(members, labels):
            st = stats_of[id(g)]
            (line,) = ax.plot(st["x"], st["mean"], lw=1.2, label=f"{label} (n={len(g.reports)})")
            ax.fill_between(st["x"], st["ci_lo"], st["ci_hi"], color=line.get_color(), alpha=0.2, lw=0)
        ax.set_title(name, fontsize=9)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, frameon=False)
    for ax in axes.flat[len(found):]:
        ax.set_visible(False)
    for col in range(cols):  # the x axis under each column's lowest panel, which is not the last row's when empty
        lowest = axes[(len(found) - 1 - col) // cols, col] if col < len(found) else None
        if lowest is not None:
            lowest.xaxis.set_tick_params(labelbottom=True)
            lowest.set_xlabel(curve.xlabel, fontsize=8)
    for ax in axes[:, 0]:
        ax.set_ylabel(curve.ylabel, fontsize=8)
    axes[0][0].set_xlim(left=0)
    fig.suptitle(f"{heading}; {len(per_group)} groups, one panel per knob (dashed: base)", fontsize=10)
    return fig


def porosity_figure(groups: list[GroupResult], points: list[Any]):
    """Each group's porosities with their 95 % intervals; many groups go one per row down the y axis."""
    from matplotlib.figure import Figure

    from packbed.output.plots import legend

    positions = np.arange(len(groups))
    horizontal = len(groups) > COLUMN_GROUPS
    size = (7.5, 0.17 * len(groups) + 1.8) if horizontal else (max(6.0, 0.9 * len(groups) + 3.0), 4.8)
    fig = Figure(figsize=size, layout="constrained")
    ax = fig.add_subplot()
    drawn = []
    for index, scalar in enumerate(points):
        offset = 0.24 * (index - 0.5 * (len(points) - 1)) / max(1, len(points) - 1) if len(points) > 1 else 0.0
        s = [g.scalars[scalar.key] for g in groups]
        mean = np.array([v["mean"] for v in s])
        err = np.array([v["ci_hi"] - v["mean"] if v["n"] > 1 else 0.0 for v in s])
        if np.isfinite(mean).any():
            if horizontal:
                ax.errorbar(mean, positions + offset, xerr=err, fmt="o", ms=3, capsize=2, label=scalar.declared.label)
            else:
                ax.errorbar(positions + offset, mean, yerr=err, fmt="o", capsize=3, label=scalar.declared.label)
            drawn.append(scalar)
    labels = [g.label for g in groups]
    if horizontal:
        ax.set_yticks(positions, labels, fontsize=6)
        ax.margins(y=0.01)
        ax.invert_yaxis()  # the first group on top, as the table lists them
        ax.set_xlabel("porosity ε")
        ax.grid(axis="x", alpha=0.3)
    else:
        ax.set_xticks(positions, labels, rotation=30 if len(groups) > 3 else 0,
                      ha="right" if len(groups) > 3 else "center", fontsize=8)
        ax.set_ylabel("porosity ε")
        ax.grid(alpha=0.3)
    ax.set_title(f"Porosity per group, mean and 95 % confidence interval over seeds\n{windows(groups, 'porosity')}",
                 fontsize=10)
    if drawn:
        if horizontal:  # below the title, outside the data: 46 rows leave no free corner
            ax.legend(fontsize=7, loc="lower center", bbox_to_anchor=(0.5, 1.0 + 0.35 / size[1]), ncol=len(drawn),
                      frameon=False)
        else:
            legend(ax, drawn)
    return fig
