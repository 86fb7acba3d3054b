"""The trade: marker counts and presets against time and accuracy, on one case, with the speed-accuracy front."""

from __future__ import annotations

from typing import Any

from . import engines
from ..fills import Context, analyse, case_data, geometric_entry, load_case, median_summary, overlap_entry, stop_label, timed_repeats
from ..report import figure, fmt, reduced, table, verdict
from ..settings import FAST, MARKERS, PRESETS, REFERENCE, TIER1, TIER2, Scale

NAME = "trade"

def measure(ctx: Context) -> dict[str, Any]:
    s = ctx.scale
    rows, datas, repeats = [], [], []
    for preset in PRESETS:
        if ctx.unavailable.get(preset):
            rows.append({"preset": preset, "unavailable": ctx.unavailable[preset]})
            continue
        # a preset not swept runs with the markers it chooses itself (None: the preset's or the default 750)
        for markers in (MARKERS if preset in s.trade_sweep else (None,)):
            datas.append(case_data(s.trade_case, preset, fill_height=s.trade_fill, max_elements=s.trade_elements,
                                   markers=markers))
            # the published sweep is the costly one; its rows enter no target's ratio
            repeats.append(1 if preset == REFERENCE else s.trade_repeats)
            rows.append({"preset": preset, "markers": markers})
    fills = iter(timed_repeats(ctx, datas, repeats))
    for row in rows:
        if "unavailable" in row:
            continue
        group = next(fills)
        results, _ = analyse(ctx.filler, group[0], [geometric_entry(s.trade_elements, s), overlap_entry(s)])
        ov = results["overlap"]
        row["markers"] = int(group[0].run.pipeline.particles[0].markers)
        row.update(median_summary(group), porosity=results["geometric"]["porosity"], overlap_mean=ov["mean"],
                   overlap_max=ov["max"], grid_spacing=next(iter(ov.get("grid_spacing", {}).values()), None))
        ctx.log(f"  {row['preset']} {row['markers']} markers: {1e3 * row['per_element']:.2f} ms/el (median of "
                f"{row['repeats']}), overlap mean {ov['mean']:.5f} max {ov['max']:.4f}")
    ref = next((r for r in rows if r.get("preset") == FAST and r.get("markers") == 750), None)
    for r in rows:
        if ref and "per_element" in r:
            r["time_ratio"] = r["per_element"] / ref["per_element"]
            r["cpu_ratio"] = r["cpu_per_element"] / ref["cpu_per_element"]
    return {"case": s.trade_case, "stop": stop_label(s.trade_fill, s.trade_elements), "seed": int(load_case(s.trade_case)["seed"]),
            "rows": rows}


def targets(res: dict[str, Any], scale: Scale) -> list[tuple[str, str, str, str]]:
    """The accuracy tiers; tier 2's speed is read against the engines section's PyBullet fill, when it ran."""
    tr = res[NAME]
    scaled = reduced(scale)
    rows: list[tuple[str, str, str, str]] = []
    tier1 = next((r for r in tr["rows"] if r["preset"] == TIER1), None)
    if tier1 and "per_element" in tier1:
        accurate = tier1["overlap_mean"] <= 0.01 and tier1["overlap_max"] <= 0.03
        rows.append((f"tier 1 ('{TIER1}'): mean overlap ≤ 1 % Dp, max ≤ 3 %, ≤ 1.5× the 750-marker time",
                     f"mean {fmt(100 * tier1['overlap_mean'])} %, max {fmt(100 * tier1['overlap_max'])} %, "
                     f"{fmt(tier1['time_ratio'])}× time ({fmt(tier1['cpu_ratio'])}× CPU)",
                     verdict(accurate and tier1["time_ratio"] <= 1.5, scaled),
                     verdict(accurate and tier1["cpu_ratio"] <= 1.5, scaled)))
    elif tier1:
        rows.append((f"tier 1 ('{TIER1}')", tier1["unavailable"], "**not met** (not available)", "–"))
    by_engine = engines.rows_by_engine(res)
    exact = next((r for r in tr["rows"] if r["preset"] == "exact" and "per_element" in r), None)
    if exact:
        rows.append(("issue 12: exact costs at most 2× fast per element",
                     f"{fmt(exact['time_ratio'])}× wall, {fmt(exact['cpu_ratio'])}× CPU ({tr['case'].upper()}, "
                     f"{tr['stop']}, against fast at 750 markers)",
                     verdict(exact["time_ratio"] <= 2.0, scaled), verdict(exact["cpu_ratio"] <= 2.0, scaled)))
    for name in TIER2:
        tier2 = next((r for r in tr["rows"] if r["preset"] == name), None)
        if tier2 is None:
            continue
        kind = "the issue's exact contact model" if name == "exact" else "a marker preset, not an exact contact model"
        if "per_element" not in tier2:
            rows.append((f"tier 2 ('{name}', {kind}): mean overlap ≤ 0.1 %, max ≤ 1 %, ≥ 5× faster than PyBullet",
                         tier2["unavailable"], "**not met** (not available)", "–"))
            continue
        versus = by_engine.get(f"packbed {name}", {})
        wall = versus.get("wall_ratio", {}).get(engines.YARDSTICK)
        cpu = versus.get("cpu_ratio", {}).get(engines.YARDSTICK)
        accurate = tier2["overlap_mean"] <= 0.001 and tier2["overlap_max"] <= 0.01
        rows.append((f"tier 2 ('{name}', {kind}): mean overlap ≤ 0.1 %, max ≤ 1 %, ≥ 5× faster than PyBullet",
                     f"mean {fmt(100 * tier2['overlap_mean'])} %, max {fmt(100 * tier2['overlap_max'])} %, "
                     f"{fmt(cpu)}× {engines.YARDSTICK} on CPU time ({fmt(wall)}× wall)",
                     verdict(accurate and (wall or 0) >= 5.0, scaled),
                     verdict(accurate and (cpu or 0) >= 5.0, scaled)))
    return rows


def page(res: dict[str, Any], scale: Scale) -> str:
    tr = res[NAME]
    head = ["preset", "markers", "repeats", "ms/el", "× time", "CPU ms/el", "× CPU", "steps/el", "mean overlap % Dp",
            "max overlap % Dp", "ε geom.", "capped"]
    rows = []
    for r in tr["rows"]:
        if "per_element" not in r:
            rows.append([r["preset"], "–", "not available", "", "", "", "", "", "", "", "", ""])
            continue
        rows.append([r["preset"], r["markers"], r["repeats"], 1e3 * r["per_element"], r.get("time_ratio"), 1e3 * r["cpu_per_element"],
                     r.get("cpu_ratio"), r["steps_per_element"], 100 * r["overlap_mean"], 100 * r["overlap_max"],
                     r["porosity"], r["step_capped"]])
    return (f"## The trade: markers and presets against time and accuracy\n\n{tr['case'].upper()} (seed "
            f"{tr['seed']}) filled to {tr['stop']} for every row; × time and × CPU are against "
            f"the fast preset at 750 markers. Times are medians over the repeats, run interleaved (round r fills every "
            f"row once); a repeat must give the same bed, bit for bit.\n\n" + table(head, rows)
            + "\n\n![speed-accuracy front](performance_front.png)")


def figures(res: dict[str, Any], directory) -> None:
    """performance_front.png: overlap against CPU time per element, the engines as stars when they ran."""
    tr = res.get("trade")
    if not tr:
        return
    fig, (ax_mean, ax_max) = figure(11, 4.2, 2)
    for preset in PRESETS:
        rows = [r for r in tr["rows"] if r["preset"] == preset and "per_element" in r]
        if not rows:
            continue
        x = [1e3 * r["cpu_per_element"] for r in rows]
        for ax, key in ((ax_mean, "overlap_mean"), (ax_max, "overlap_max")):
            y = [max(100 * r[key], 1e-4) for r in rows]
            ax.plot(x, y, "o-", label=preset)
            for xi, yi, r in zip(x, y, rows):
                ax.annotate(str(r["markers"]), (xi, yi), textcoords="offset points", xytext=(3, 3), fontsize=7)
    for row in (res.get(engines.NAME) or {}).get("engines", []):
        for ax, key in ((ax_mean, "overlap_mean"), (ax_max, "overlap_max")):
            ax.plot([1e3 * row["cpu_per_element"]], [max(100 * row[key], 1e-4)], "*", markersize=11,
                    label=f"{row['engine']} (C1 column, {row['elements']} elements)")
    for ax, key, lines in ((ax_mean, "mean", (1.0, 0.1)), (ax_max, "max", (3.0, 1.0))):
        for value, style in zip(lines, ("--", ":")):
            ax.axhline(value, color="grey", linestyle=style, linewidth=0.8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("CPU ms per element (wall times in the table)")
        ax.set_ylabel(f"{key} overlap (% of Dp)")
        ax.grid(True, which="both", alpha=0.3)
    ax_mean.set_title(f"{tr['case'].upper()}, {tr['stop']}: mean overlap (tiers: -- 1 %, : 0.1 %)", fontsize=9)
    ax_max.set_title("max overlap (tiers: -- 3 %, : 1 %); labels: markers", fontsize=9)
    ax_mean.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(directory / "performance_front.png", dpi=120)
