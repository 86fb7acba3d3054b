"""A sweep's answer: per group of the matrix, each quantity's mean, spread and confidence over the seeds.

The members of a group differ only by seed, so their scatter is the
bed-to-bed scatter. For every scalar (the geometric plateau, the interior
Monte Carlo porosity, ...) a group gets the mean, the sample standard
deviation and the 95 % confidence interval of the mean, ``mean ± t(0.975,
n−1)·sd/√n`` (Student t, so a handful of seeds is not over-trusted). Curves
(ε(h), the radial and axial profiles, the radial centre density) are
averaged point by point over the members' common range, with the same band.
The analysers' own standard errors (Monte Carlo noise) are not added in:
they are far below the seed scatter at the default point counts, and the
seed scatter already contains them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from packbed.runs.report import load_report
from packbed.sweep.groups import GroupResult
from packbed.sweep.spec import load_description
from packbed.output.tables import write_table

CONFIDENCE = 0.95


def _result(report: dict[str, Any], analyser: str) -> dict[str, Any] | None:
    for key, result in report.get("analysers", {}).items():
        if result.get("analyser", key) == analyser:
            return result
    return None


def _get(analyser: str, *path: str) -> Callable[[dict[str, Any]], float | None]:
    def read(report: dict[str, Any]) -> float | None:
        value: Any = _result(report, analyser)
        for key in path:
            value = value.get(key) if isinstance(value, dict) else None
        return float(value) if isinstance(value, (int, float)) else None

    return read


def first_minimum(xi: Sequence[float], porosity: Sequence[float], within: float = 1.0) -> tuple[float, float] | None:
    """(ξ, ε) of the lowest ring within ``within`` Dp of the wall: the radial profile's first minimum (about
    0.5 Dp from the wall for cylinders and spheres of Dp = 1)."""
    x = np.asarray(xi, dtype=float)
    y = np.asarray([math.nan if v is None else v for v in porosity], dtype=float)
    near = np.flatnonzero((x <= within) & np.isfinite(y))
    if not len(near):
        return None
    i = near[np.argmin(y[near])]
    return float(x[i]), float(y[i])


def _radial_min(part: int) -> Callable[[dict[str, Any]], float | None]:
    def read(report: dict[str, Any]) -> float | None:
        result = _result(report, "radial") or {}
        found = first_minimum(result["xi"], result["porosity"]) if result.get("xi") and result.get("porosity") else None
        return None if found is None else found[part]

    return read


@dataclass(frozen=True)
class Scalar:
    key: str
    label: str
    read: Callable[[dict[str, Any]], float | None]


SCALARS: tuple[Scalar, ...] = (
    Scalar("plateau", "geometric plateau ε", _get("geometric", "plateau", "porosity")),
    Scalar("montecarlo", "interior Monte Carlo ε", _get("montecarlo", "porosity")),
    Scalar("eps_fill_height", "geometric ε at the fill height", _get("geometric", "porosity")),
    Scalar("radial_mean", "radial ring mean ε", _get("radial", "mean")),
    Scalar("radial_min", "radial profile's first minimum ε (lowest ring within 1 Dp of the wall)", _radial_min(1)),
    Scalar("radial_min_xi", "wall distance of that minimum ξ / Dp", _radial_min(0)),
    Scalar("overlap_mean", "mean overlap / Dp", _get("overlap", "mean")),
    Scalar("elements", "elements", lambda r: float(r.get("counts", {}).get("elements", math.nan))),
    Scalar("fill_seconds", "fill time / s", lambda r: float(r.get("timings", {}).get("fill", math.nan))),
)


@dataclass(frozen=True)
class Curve:
    stem: str
    analyser: str
    xlabel: str
    ylabel: str
    title: str
    points: Callable[[dict[str, Any]], tuple[Sequence[float], Sequence[float]] | None]


def _pairs(x: str, y: str) -> Callable[[dict[str, Any]], tuple[Sequence[float], Sequence[float]] | None]:
    def read(result: dict[str, Any]):
        xs, ys = result.get(x), result.get(y)
        return (xs, ys) if xs and ys else None

    return read


def _height(result):
    curve = result.get("curve") or {}
    return (curve["h"], curve["porosity"]) if curve.get("h") else None


def _centres(result):
    radial = result.get("radial") or {}
    if not radial.get("xi_lo"):
        return None
    mid = [0.5 * (a + b) for a, b in zip(radial["xi_lo"], radial["xi_hi"])]
    return mid, [math.nan if d is None else d for d in radial["density"]]


CURVES: tuple[Curve, ...] = (
    Curve("porosity_height", "geometric", "height of the plane h / Dp", "porosity ε(h) below the plane",
          "Global porosity below height h, mean over seeds", _height),
    Curve("radial_porosity", "radial", "distance from the wall ξ = (Rc − r) / Dp", "porosity ε of the ring",
          "Radial porosity profile, mean over seeds", _pairs("xi", "porosity")),
    Curve("axial_porosity", "axial", "height z / Dp", "porosity ε of the slice",
          "Axial porosity profile, mean over seeds", _pairs("z", "porosity")),
    Curve("centres_radial", "centres", "distance of the centre from the wall ξ / Dp", "centres per unit volume / Dp⁻³",
          "Radial distribution of element centres, mean over seeds", _centres),
)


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
    with np.errstate(invalid="ignore", divide="ignore"):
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


def aggregate(sweep_dir: Path) -> tuple[dict[str, Any], list[GroupResult]]:
    """The sweep's description and, per group, its finished members' reports and scalar statistics."""
    description = load_description(sweep_dir)
    groups = []
    for group in description["groups"]:
        members = [m for m in description["members"] if m["group"] == group["dir"]]
        reports, seeds, missing = [], [], []
        for member in members:
            try:
                reports.append(load_report(Path(sweep_dir) / member["dir"]))
                seeds.append(member["seed"])
            except Exception:  # unfinished or failed: counted, not averaged
                missing.append(member["id"])
        scalars = {s.key: stats([s.read(r) for r in reports]) for s in SCALARS}
        groups.append(GroupResult(group["dir"], _label(group["values"]), group["values"], seeds, missing, reports, scalars))
    return description, groups


def windows(groups: list[GroupResult]) -> str:
    """The plateau and Monte Carlo windows the members used, for the table's heading."""
    plateau = {(p["z_min"], p["z_max"]) for g in groups for r in g.reports
               if (p := (_result(r, "geometric") or {}).get("plateau"))}
    mc = {(m["z_min"], m["z_max"]) for g in groups for r in g.reports
          if (m := _result(r, "montecarlo")) and m.get("porosity") is not None}
    text = lambda found: ", ".join(f"{a:.3g}–{b:.3g}" for a, b in sorted(found)) or "–"
    return f"plateau window z {text(plateau)} Dp; Monte Carlo window z {text(mc)} Dp"


def format_table(description: dict[str, Any], groups: list[GroupResult]) -> str:
    finished = sum(len(g.reports) for g in groups)
    total = finished + sum(len(g.missing) for g in groups)
    lines = [f"packbed sweep '{description['name']}': {len(groups)} groups, {finished} of {total} members finished",
             f"  mean ± 95 % confidence half-width (Student t over seeds), sd in brackets; {windows(groups)}"]
    width = max([len(g.label) for g in groups] + [5])
    lines.append(f"  {'group':<{width}}  seeds   geometric plateau ε           interior Monte Carlo ε        ε at fill height")
    for g in groups:
        cells = []
        for key in ("plateau", "montecarlo", "eps_fill_height"):
            s = g.scalars[key]
            if s["n"] == 0:
                cells.append(f"{'–':<28}")
            elif s["n"] == 1:
                cells.append(f"{s['mean']:.4f} (one seed)".ljust(28))
            else:
                cells.append(f"{s['mean']:.4f} ± {s['ci_hi'] - s['mean']:.4f} ({s['sd']:.4f})".ljust(28))
        missing = f"  ({len(g.missing)} unfinished)" if g.missing else ""
        lines.append(f"  {g.label:<{width}}  {len(g.reports):>5}   {'  '.join(cells)}{missing}".rstrip())
    return "\n".join(lines)


def write_outputs(description: dict[str, Any], groups: list[GroupResult], out_dir: Path) -> list[Path]:
    """``summary.csv`` (one row per group), and per curve a CSV and a PNG overlaying the groups."""
    from matplotlib.figure import Figure

    from packbed.output.plots import save_figure

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    keys = list(description.get("keys", []))
    columns = ["group", *keys, "seeds", "finished", "unfinished"]
    columns += [f"{s.key}_{part}" for s in SCALARS for part in ("mean", "sd", "ci95_lo", "ci95_hi")]
    rows = []
    for g in groups:
        row = [g.dir, *(g.values.get(k) for k in keys), " ".join(map(str, g.seeds)), len(g.reports), len(g.missing)]
        for s in SCALARS:
            st = g.scalars[s.key]
            row += [st["mean"], st["sd"], st["ci_lo"], st["ci_hi"]]
        rows.append([None if isinstance(v, float) and math.isnan(v) else v for v in row])
    written = [write_table(out_dir / "summary.csv", columns, rows)]

    from packbed.sweep import sensitivity

    found = sensitivity.effects(groups)
    if found:  # one knob at a time: rank the knobs
        written.append(write_table(out_dir / "tornado.csv", ("base", "knob", "quantity", "value", "mean", "difference",
                                                              "ci95_half_width"), sensitivity.effect_rows(found)))
        plot = sensitivity.tornado(found, out_dir / "tornado.png")
        if plot is not None:
            written.append(plot)

    fig = Figure(figsize=(max(6.0, 0.9 * len(groups) + 3.0), 4.8), layout="constrained")
    ax = fig.add_subplot()
    positions = np.arange(len(groups))
    for offset, key, label in ((-0.12, "plateau", "geometric plateau"), (0.12, "montecarlo", "interior Monte Carlo")):
        s = [g.scalars[key] for g in groups]
        mean = np.array([v["mean"] for v in s])
        err = np.array([v["ci_hi"] - v["mean"] if v["n"] > 1 else 0.0 for v in s])
        if np.isfinite(mean).any():
            ax.errorbar(positions + offset, mean, yerr=err, fmt="o", capsize=3, label=label)
    ax.set_xticks(positions, [g.label for g in groups], rotation=30 if len(groups) > 3 else 0, ha="right"
                  if len(groups) > 3 else "center", fontsize=8)
    ax.set_ylabel("porosity ε")
    ax.grid(alpha=0.3)
    ax.set_title(f"Porosity per group, mean and 95 % confidence interval over seeds\n{windows(groups)}", fontsize=10)
    ax.legend(fontsize=8)
    written.append(save_figure(fig, out_dir / "porosity.png"))

    for curve in CURVES:
        per_group = []
        for g in groups:
            series = [pts for r in g.reports if (res := _result(r, curve.analyser)) and (pts := curve.points(res))]
            st = curve_stats(series)
            if st is not None:
                per_group.append((g, st))
        if not per_group:
            continue
        fig = Figure(figsize=(7.0, 4.8), layout="constrained")
        ax = fig.add_subplot()
        for g, st in per_group:
            (line,) = ax.plot(st["x"], st["mean"], lw=1.4, label=f"{g.label} ({len(g.reports)} seeds)")
            ax.fill_between(st["x"], st["ci_lo"], st["ci_hi"], color=line.get_color(), alpha=0.25, lw=0)
        ax.set_xlabel(curve.xlabel)
        ax.set_ylabel(curve.ylabel)
        ax.set_xlim(left=0)
        ax.grid(alpha=0.3)
        ax.set_title(f"{curve.title}\nband: 95 % confidence interval of the mean (Student t)", fontsize=10)
        ax.legend(fontsize=8)
        written.append(save_figure(fig, out_dir / f"{curve.stem}.png"))
        table_rows = ((g.dir, *row) for g, st in per_group
                      for row in zip(st["x"].tolist(), st["n"].tolist(), st["mean"].tolist(), st["sd"].tolist(),
                                     st["ci_lo"].tolist(), st["ci_hi"].tolist()))
        clean = ([None if isinstance(v, float) and math.isnan(v) else v for v in row] for row in table_rows)
        written.append(write_table(out_dir / f"{curve.stem}.csv", ("group", "x", "n", "mean", "sd", "ci95_lo", "ci95_hi"),
                                   clean))
    return written
