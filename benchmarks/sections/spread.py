"""A 1:5 size spread: spheres whose diameter is drawn per element (lognormal, 0.4 to 2.0 Dp), filled with
the neighbour grid sized by the kinds' typical (median) radius and, in the same run, with the single-level
grid of before (cells twice the largest bounding radius), so each figure is a ratio on one machine."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..fills import Context, build
from ..report import fmt, table, verdict

NAME = "spread"

#: elements per fill and timed repeats of each grid, by scale
SIZES = {"smoke": (40, 1), "quick": (600, 2), "full": (2000, 3)}
DIAMETER = {"distribution": "lognormal", "median": 0.7, "sigma": 0.45, "min": 0.4, "max": 2.0}
GRIDS = ("largest", "typical")


def pipeline_data(elements: int) -> dict[str, Any]:
    return {"name": "spread", "seed": 17, "column": {"diameter": 10.0},
            "particles": [{"shape": "sphere", "diameter": DIAMETER, "markers": 300}],
            "settle": {"preset": "fast"}, "stop": {"fill_height": None, "max_elements": elements}, "analysers": []}


def candidates(geometry: Any, skin: float) -> tuple[np.ndarray, np.ndarray]:
    """Per frozen element, as a mover at its own place: the elements its neighbour query visits in the
    grid's cells, and those it keeps (bounding spheres within reach; the same on every grid)."""
    from packbed.kernels.grid import gather_box

    g = geometry
    n = g.n
    scratch = np.empty(max(n, 1), dtype=np.int64)
    visited, kept = np.zeros(n, np.int64), np.zeros(n, np.int64)
    centres, brad = g.centres[:n], g.brad[:n]
    for j in range(n):
        x, y, z = centres[j]
        box = brad[j] + 2.0 * skin + g.reach  # what gather_near asks of the grid
        visited[j] = gather_box(x - box, y - box, z - box, x + box, y + box, z + box, g.head, g.next,
                                g.origin, g.cell, scratch)
        limit = brad[j] + brad + 2.0 * skin
        kept[j] = int(np.count_nonzero(np.sum((centres - centres[j]) ** 2, axis=1) < limit**2))
    return visited, kept


def measure(ctx: Context) -> dict[str, Any]:
    from packbed.engine import Run

    elements, repeats = SIZES.get(ctx.scale.name, SIZES["quick"])
    pipeline = build(pipeline_data(elements), ctx.plugins)
    largest = pipeline.particles[0].largest_radius
    cells = {"largest": largest, "typical": None}  # None: the engine's default, the typical radius
    warm = build(pipeline_data(3), ctx.plugins)
    for grid in GRIDS:
        Run(warm, ctx.plugins, grid_cell_radius=cells[grid]).fill()
    rows: dict[str, Any] = {grid: {"wall": [], "cpu": []} for grid in GRIDS}
    beds = {}
    for repeat in range(repeats):
        for grid in GRIDS:  # alternated, so a change in the machine's load falls on both
            run = Run(pipeline, ctx.plugins, grid_cell_radius=cells[grid])
            t0, c0 = time.perf_counter(), time.process_time()
            bed = run.fill()
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            rows[grid]["wall"].append(wall / len(bed))
            rows[grid]["cpu"].append(cpu / len(bed))
            rows[grid]["cell"] = run.geometry.cell
            rows[grid]["rebuilds"] = float(np.mean([sum(s["neighbour_rebuilds"] for s in r["stages"])
                                                    for r in run.state.records]))
            beds[grid] = (run, bed)
            ctx.log(f"  {grid} grid (cell {run.geometry.cell:.3g} Dp), repeat {repeat + 1}: "
                    f"{1e3 * wall / len(bed):.2f} ms/element")
    skin = pipeline.settle.skin
    for grid in GRIDS:
        run, bed = beds[grid]
        visited, kept = candidates(run.geometry, skin)
        small = run.geometry.brad[: run.geometry.n] < np.median(run.geometry.brad[: run.geometry.n])
        rows[grid].update(
            wall_median=float(np.median(rows[grid]["wall"])), cpu_median=float(np.median(rows[grid]["cpu"])),
            visited=float(visited.mean()), kept=float(kept.mean()),
            visited_small=float(visited[small].mean()), kept_small=float(kept[small].mean()),
            bed_height=float(bed.centres[:, 2].max()), mean_height=float(bed.centres[:, 2].mean()))
    a, b = beds["largest"][1], beds["typical"][1]
    radii = beds["typical"][0].geometry.brad[: len(b)]
    return {"grids": rows, "elements": elements, "repeats": repeats, "diameter": DIAMETER,
            "radius_range": [float(radii.min()), float(radii.max())],
            "same_bed": bool(np.array_equal(a.centres, b.centres) and np.array_equal(a.quats, b.quats)),
            "largest_radius": largest}


def targets(res: dict[str, Any], scale) -> list[tuple[str, str, str, str]]:
    sp = res[NAME]
    old, new = sp["grids"]["largest"], sp["grids"]["typical"]
    wall, cpu = new["wall_median"] / old["wall_median"], new["cpu_median"] / old["cpu_median"]
    visits = new["visited_small"] / old["visited_small"]
    return [("1:5 size spread: a small element's neighbour query visits fewer elements than on a grid sized "
             "for the largest, at no more time per element",
             f"{fmt(visits)} × the visits; {fmt(wall)} × wall, {fmt(cpu)} × CPU time per element",
             verdict(visits < 1.0 and wall <= 1.05), verdict(visits < 1.0 and cpu <= 1.05))]


def page(res: dict[str, Any], scale) -> str:
    sp = res[NAME]
    rows = []
    for grid in GRIDS:
        r = sp["grids"][grid]
        rows.append([f"{grid} radius", r["cell"], 1e3 * r["wall_median"], 1e3 * r["cpu_median"], r["visited"],
                     r["visited_small"], r["kept_small"], r["rebuilds"], r["mean_height"]])
    d = sp["diameter"]
    return ("## Size spread (1:5)\n\n"
            f"Spheres with a lognormal diameter (median {d['median']:g}, sigma {d['sigma']:g}, cut to "
            f"{d['min']:g}–{d['max']:g} Dp; 300 markers, fast preset) fill a Dc = 10 column, "
            f"{sp['elements']:,} elements, with each grid in turn ({sp['repeats']} timed repeats each, "
            "alternating; median per element). *largest*: cells twice the largest bounding radius (the grid "
            "before size distributions); *typical*: cells twice the kind's median-shape radius, every query "
            "padded by the largest radius. Visits: elements in the cells a neighbour-list rebuild reads, per "
            "element of the finished bed standing as a mover at its own place (all, and the smaller half); "
            "kept: those whose bounding spheres come within reach (the same on both grids). Beds identical: "
            f"{'yes' if sp['same_bed'] else 'no (neighbours are summed in another order)'}.\n\n"
            + table(["grid cell", "cell / Dp", "ms / element", "CPU ms / element", "visits", "visits (small)",
                     "kept (small)", "rebuilds / element", "mean centre height / Dp"], rows))


def figures(res: dict[str, Any], directory) -> None:
    """No figure: two rows read best as numbers."""
