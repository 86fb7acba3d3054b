"""Cost against bed size: a 5,000-element C6 fast fill, late elements against early ones; it also gives the
C6 fill time to 20 Dp, and plots cost against column diameter from the C1–C6 table."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..fills import Context, Fill, case_data, load_case
from ..report import FOR_REFERENCE, ONE_THREAD_ROW, figure, fmt, table, verdict
from ..settings import FAST, REFERENCE, Scale

NAME = "growth"

def window_cost(fill: Fill, lo: int, hi: int) -> tuple[float, float, float]:
    """Seconds per element over elements lo+1..hi (wall, CPU, and the median of per-element seconds)."""
    hi = min(hi, fill.n)
    wall = (fill.wall[hi - 1] - fill.wall[lo - 1]) / (hi - lo)
    cpu = (fill.cpu[hi - 1] - fill.cpu[lo - 1]) / (hi - lo)
    median = float(np.median(np.diff(fill.wall)[lo - 1: hi - 1]))
    return float(wall), float(cpu), median


def measure(ctx: Context) -> dict[str, Any]:
    s = ctx.scale
    base_seed = int(load_case("c6")["seed"])
    c6_height = float(load_case("c6")["stop"]["fill_height"])
    runs = []
    early, late = (400, 500), (4000, 5000)
    if s.growth_elements < late[1]:  # the smoke scale: same idea, smaller bed
        early, late = (s.growth_elements // 10, s.growth_elements // 5), (4 * s.growth_elements // 5, s.growth_elements)
    for k in range(s.growth_seeds):
        data = case_data("c6", FAST, fill_height=None, max_elements=s.growth_elements, seed=base_seed + k)
        fill = ctx.filler.fill(data)
        ctx.growth_fill = ctx.growth_fill or fill
        e_wall, e_cpu, e_med = window_cost(fill, *early)
        l_wall, l_cpu, l_med = window_cost(fill, *late)
        n20 = fill.stop_at(c6_height)
        reached = bool(fill.z.max() >= c6_height)
        per = np.diff(np.concatenate([[fill.init], fill.wall]))
        per_cpu = np.diff(np.concatenate([[fill.cpu[0] - per[0]], fill.cpu]))
        edges = np.arange(0, fill.n + 1, 100)
        binned = [float(per[a:b].mean()) for a, b in zip(edges[:-1], edges[1:])]
        binned_cpu = [float(per_cpu[a:b].mean()) for a, b in zip(edges[:-1], edges[1:])]
        runs.append({
            "seed": base_seed + k, "elements": fill.n, "early": early, "late": late,
            "early_wall": e_wall, "late_wall": l_wall, "ratio_wall": l_wall / e_wall,
            "early_cpu": e_cpu, "late_cpu": l_cpu, "ratio_cpu": l_cpu / e_cpu, "ratio_median": l_med / e_med,
            "c6_elements": n20, "c6_reached": reached, "c6_wall": float(fill.wall[n20 - 1]), "c6_cpu": float(fill.cpu[n20 - 1]),
            "c6_summary": fill.summary(n20), "bins": {"start": edges[:-1].tolist(), "seconds": binned, "cpu": binned_cpu},
        })
        ctx.log(f"  seed {base_seed + k}: late/early {l_wall / e_wall:.3f} (CPU {l_cpu / e_cpu:.3f}); C6 to "
                f"{c6_height:g} Dp: {n20} elements, {fill.wall[n20 - 1]:.1f} s")
    return {"runs": runs, "c6_height": c6_height,
            "ratio_wall": float(np.median([r["ratio_wall"] for r in runs])),
            "ratio_cpu": float(np.median([r["ratio_cpu"] for r in runs])),
            "c6_wall": float(np.median([r["c6_wall"] for r in runs])),
            "c6_cpu": float(np.median([r["c6_cpu"] for r in runs])),
            "c6_reached": all(r["c6_reached"] for r in runs)}


def targets(res: dict[str, Any], scale: Scale) -> list[tuple[str, str, str, str]]:
    g = res[NAME]
    small = scale.name if scale.growth_elements < 5000 else ""
    r0 = g["runs"][0]
    return [
        ("C6 (fast preset) fill to 20 Dp ≤ 60 s wall, warm start",
         f"{fmt(g['c6_wall'])} s wall ({fmt(g['c6_cpu'])} s CPU), {r0['c6_elements']:,} elements, "
         f"median of {len(g['runs'])} seed(s)" + ("" if g["c6_reached"] else "; 20 Dp not reached"),
         verdict(g["c6_reached"] and g["c6_wall"] <= 60.0, small),
         verdict(g["c6_reached"] and g["c6_cpu"] <= 60.0, small)),
        (ONE_THREAD_ROW,
         f"{fmt(g['c6_wall'])} s wall ({fmt(g['c6_cpu'])} s CPU) on one thread (settle.threads: 1), median of "
         f"{len(g['runs'])} seed(s)" + ("" if g["c6_reached"] else "; 20 Dp not reached"),
         FOR_REFERENCE, FOR_REFERENCE),
        (f"cost per element flat: elements {r0['late'][0]:,}–{r0['late'][1]:,} ≤ 1.2× elements "
         f"{r0['early'][0]}–{r0['early'][1]}",
         f"{fmt(g['ratio_wall'])}× wall, {fmt(g['ratio_cpu'])}× CPU (C6 fast, {r0['elements']:,} elements, "
         f"median of {len(g['runs'])} seed(s))",
         verdict(g["ratio_wall"] <= 1.2, small), verdict(g["ratio_cpu"] <= 1.2, small)),
    ]


def page(res: dict[str, Any], scale: Scale) -> str:
    g = res[NAME]
    head = ["seed", "elements", "early ms/el", "late ms/el", "late/early wall", "late/early CPU", "late/early median",
            "C6 elements to 20 Dp", "C6 wall s", "C6 CPU s"]
    rows = [[r["seed"], r["elements"], 1e3 * r["early_wall"], 1e3 * r["late_wall"], r["ratio_wall"], r["ratio_cpu"],
             r["ratio_median"], r["c6_elements"], r["c6_wall"], r["c6_cpu"]] for r in g["runs"]]
    r0 = g["runs"][0]
    return (f"## Cost against bed size\n\nC6 (fast preset) filled to {r0['elements']:,} elements; early = "
            f"elements {r0['early'][0]}–{r0['early'][1]}, late = {r0['late'][0]}–{r0['late'][1]}. The same "
            f"fill gives the C6 bed at {g['c6_height']:g} Dp: the wall time is read at the element whose "
            "centre first reaches the fill height, where `stop.fill_height` ends a C6 run (set-up included, "
            "analysis not).\n\n" + table(head, rows) + "\n\n![cost against bed size](performance_growth.png)")


def figures(res: dict[str, Any], directory) -> None:
    """performance_growth.png: cost against bed size (this section) and against column diameter (cases)."""
    g, c = res.get("growth"), res.get("cases")
    if not g and not c:
        return
    fig, (ax_n, ax_d) = figure(11, 4.2, 2)
    for r in (g or {}).get("runs", []):
        x = np.array(r["bins"]["start"]) + 50
        line, = ax_n.plot(x, 1e3 * np.array(r["bins"]["seconds"]), "-", label=f"C6 fast, seed {r['seed']}: wall")
        ax_n.plot(x, 1e3 * np.array(r["bins"]["cpu"]), ":", color=line.get_color(), label=f"seed {r['seed']}: CPU")
        for lo, hi in (r["early"], r["late"]):
            ax_n.axvspan(lo, hi, color="grey", alpha=0.15)
    ax_n.set_xlabel("element index")
    ax_n.set_ylabel("ms per element (mean over 100)")
    ax_n.set_ylim(bottom=0)
    ax_n.set_title("cost against bed size (shaded: the compared windows)", fontsize=9)
    ax_n.grid(True, alpha=0.3)
    if g:
        ax_n.legend(fontsize=8)
    for preset in (FAST, REFERENCE):
        for dense, style in ((False, "o-"), (True, "s--")):
            rows = [r for r in (c or {}).get("rows", []) if r["preset"] == preset and (r["stages"] > 1) == dense]
            if rows:
                ax_d.plot([r["diameter"] for r in rows], [1e3 * r["cpu_per_element"] for r in rows], style,
                          label=f"{preset}, {'dense' if dense else 'loose'}")
    ax_d.set_yscale("log")
    ax_d.set_xlabel("column diameter Dc / Dp")
    ax_d.set_ylabel("CPU ms per element")
    ax_d.set_title("cost against column diameter (C1-C6 table)", fontsize=9)
    ax_d.grid(True, which="both", alpha=0.3)
    ax_d.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(directory / "performance_growth.png", dpi=120)
