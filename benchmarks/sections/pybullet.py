"""Against a general physics engine: PyBullet fills the C1 column (benchmarks/pybullet_fill.py), packbed fills
as many elements with every preset right after it, and packbed's overlap analyser measures both beds."""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from ..fills import Context, analyse, case_data, load_case, median_summary, overlap_entry, timed_repeats
from ..report import fmt, reduced, table, verdict
from ..settings import FAST, PRESETS, REFERENCE, Scale

NAME = "pybullet"

def measure(ctx: Context) -> dict[str, Any]:
    s = ctx.scale
    try:
        import pybullet  # noqa: F401
    except ImportError:
        return {"skipped": "pybullet is not installed (pip install 'packbed[bench]')"}
    from .. import pybullet_fill as pb

    diameter = float(load_case("c1")["column"]["diameter"])
    settings = pb.BulletSettings(diameter=diameter, fill_height=s.pybullet_fill, seed=1)
    c0 = time.process_time()
    bullet = pb.fill(settings)
    bullet_cpu = time.process_time() - c0
    volume = math.pi * pb.CYLINDER_RADIUS**2 * pb.CYLINDER_HEIGHT
    # packbed fills the same number of elements (PyBullet's cost per element grows with the bodies it
    # simulates), and both porosities are read on a plane inside both beds, below their rough tops
    h = 0.75 * s.pybullet_fill
    rows = [{
        "engine": "PyBullet", "elements": bullet.elements, "wall": bullet.seconds, "cpu": bullet_cpu,
        "per_element": bullet.seconds / bullet.elements, "cpu_per_element": bullet_cpu / bullet.elements,
        "porosity": pb.geometric_porosity(bullet.centres, diameter, volume, h),
        "bullet_penetration_mean": float(bullet.penetration.mean()), "bullet_penetration_max": float(bullet.penetration.max()),
        "steps": bullet.steps, "batches": bullet.batches, "capped_batches": bullet.capped_batches,
    }]
    ctx.log(f"  PyBullet: {bullet.elements} el, {bullet.seconds:.1f} s, {bullet.seconds / bullet.elements:.3f} s/el")
    # packbed's own overlap analyser on PyBullet's bed: the same measure for both engines
    bed = _bullet_bed(bullet, diameter, ctx)
    rows[0].update(_overlap_of_bed(ctx, bed))
    presets = [p for p in PRESETS if not ctx.unavailable.get(p)]
    datas = [case_data("c1", p, fill_height=None, max_elements=bullet.elements, seed=1) for p in presets]
    # timed right after PyBullet, under the same machine load
    groups = dict(zip(presets, timed_repeats(ctx, datas, [s.trade_repeats] * len(datas), fresh=True)))
    for preset in PRESETS:
        if preset not in groups:
            rows.append({"engine": f"packbed {preset}", "unavailable": ctx.unavailable[preset]})
            continue
        fill = groups[preset][0]
        results, _ = analyse(ctx.filler, fill, [overlap_entry(s)])
        rows.append({"engine": f"packbed {preset}", **median_summary(groups[preset]),
                     "porosity": pb.geometric_porosity(fill.bed().centres, diameter, volume, h),
                     "overlap_mean": results["overlap"]["mean"], "overlap_max": results["overlap"]["max"]})
    for r in rows[1:]:
        if "per_element" in r:
            r["speedup"] = rows[0]["per_element"] / r["per_element"]
            r["cpu_speedup"] = rows[0]["cpu_per_element"] / r["cpu_per_element"]
    return {"diameter": diameter, "fill_height": s.pybullet_fill, "h": h, "elements": bullet.elements,
            "settings": bullet.settings, "rows": rows}


def _bullet_bed(bullet, diameter: float, ctx: Context):
    from packbed.bed import Bed

    shape = {"shape": "cylinder", "diameter": 1.0, "height": 1.0}
    return Bed(column_diameter=diameter, kind_table=[shape], kinds=np.zeros(bullet.elements, np.int64),
               centres=bullet.centres, quats=bullet.quats, status=np.zeros(bullet.elements, np.int8),
               meta={"pipeline": "pybullet"})


def _overlap_of_bed(ctx: Context, bed) -> dict[str, Any]:
    from packbed.analyser import AnalysisContext
    from packbed.geometry import BedGeometry

    shapes = bed.shapes(ctx.plugins)
    analyser = ctx.plugins.analysers.get("overlap")(points=ctx.scale.overlap_points)
    context = AnalysisContext(bed=bed, geometry=BedGeometry.from_bed(bed, shapes), fill_height=0.0, seed=1)
    result = analyser.analyse(context)
    return {"overlap_mean": result["mean"], "overlap_max": result["max"]}


def targets(res: dict[str, Any], scale: Scale) -> list[tuple[str, str, str, str]]:
    pb = res[NAME]
    if "skipped" in pb:
        return [("≥ 5× faster than PyBullet per element", pb["skipped"], "not measured", "not measured")]
    scaled = reduced(scale)
    by = {r["engine"]: r for r in pb["rows"]}
    fast = by.get(f"packbed {FAST}", {})
    ref = by.get(f"packbed {REFERENCE}", {})
    return [(f"≥ 5× faster than PyBullet per element (Dc = {pb['diameter']:g}, {pb['elements']:,} elements)",
             f"fast {fmt(fast.get('speedup'))}× (CPU {fmt(fast.get('cpu_speedup'))}×); published "
             f"{fmt(ref.get('speedup'))}× (CPU {fmt(ref.get('cpu_speedup'))}×)",
             verdict(fast.get("speedup", 0) >= 5.0, scaled), verdict(fast.get("cpu_speedup", 0) >= 5.0, scaled))]


def page(res: dict[str, Any], scale: Scale) -> str | None:
    pb = res[NAME]
    if "skipped" in pb:
        return None
    head = ["engine", "elements", "wall s", "s/el", "CPU s/el", "PyBullet ÷ this (wall)", "(CPU)", "ε geom.",
            "mean overlap % Dp", "max overlap % Dp"]
    rows = []
    for r in pb["rows"]:
        if "per_element" not in r:
            rows.append([r["engine"], "not available", "", "", "", "", "", "", "", ""])
            continue
        rows.append([r["engine"], r["elements"], r["wall"], r["per_element"], r["cpu_per_element"], r.get("speedup", "–"),
                     r.get("cpu_speedup", "–"), r["porosity"], 100 * r["overlap_mean"], 100 * r["overlap_max"]])
    b = pb["rows"][0]
    st = pb["settings"]
    return (f"## Against a general physics engine\n\nDc = {pb['diameter']:g}, filled to {pb['fill_height']:g} Dp. "
            f"PyBullet (`benchmarks/pybullet_fill.py`): every body dynamic, batches of up to one layer of "
            f"spawn slots dropped together, friction {st['friction']}, rolling friction {st['rolling_friction']}, "
            f"restitution {st['restitution']}, step {st['time_step']:.4g} s, a batch at rest when all its "
            f"bodies move slower than {st['rest_speed']} Dp/s and {st['rest_spin']} rad/s; {b['batches']} "
            f"batches, {b['capped_batches']} hit the {st['batch_time_cap']:g} s cap, {b['steps']:,} steps. "
            f"One PyBullet fill (it takes far longer than packbed's, so one fill averages over the machine's load); "
            f"packbed: case C1 (loose, gravity), seed 1, stopped at the same number of elements, each preset "
            f"filled {pb['rows'][1].get('repeats', 1)} times interleaved right after PyBullet, medians. ε from the "
            f"centres with the geometric formula at h = {pb['h']:g} Dp for both; overlap by packbed's overlap analyser "
            f"on both beds (Bullet's own contact depths: mean {100 * b['bullet_penetration_mean']:.3f} %, "
            f"max {100 * b['bullet_penetration_max']:.3f} % Dp).\n\n" + table(head, rows))


def figures(res: dict[str, Any], directory) -> None:
    """No figure of its own: the trade section's front shows PyBullet as a star."""
