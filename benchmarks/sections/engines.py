"""Against general physics engines, filled the strongest way a practitioner would (issue 12).

PyBullet at dt = 1/120 s and 1/240 s (benchmarks/pybullet_fill.py) and MuJoCo
(benchmarks/mujoco_fill.py) fill the C1 column: batches of about one layer,
settled in 0.1 s blocks to rest, bodies buried 5 Dp below the bed top made
static. packbed then fills as many elements with every preset, right after,
in the same process. Every bed's overlap is measured by packbed's own overlap
analyser, so accuracy is compared on one measure. Ratios are of CPU time per
element (the machine is shared: CPU seconds are the process's own), all
within this one run.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..fills import Context, analyse, case_data, load_case, median_summary, overlap_entry, timed_repeats
from ..report import fmt, reduced, table, verdict
from ..settings import FAST, PRESETS, REFERENCE, Scale

NAME = "engines"

#: The yardstick of the issue's targets: PyBullet at dt = 1/120 s.
YARDSTICK = "PyBullet 1/120 s"
EXACT = "exact"


def _engines() -> list[tuple[str, Any, Any, float]]:
    """(label, module, settings class, dt) of each engine fill this machine can run, with the reason for each it cannot."""
    out, missing = [], []
    try:
        import pybullet  # noqa: F401

        from .. import pybullet_fill

        out += [(f"PyBullet 1/{round(1 / dt)} s", pybullet_fill, pybullet_fill.BulletSettings, dt)
                for dt in (1.0 / 120.0, 1.0 / 240.0)]
    except ImportError:
        missing.append("PyBullet is not installed (pip install 'packbed[bench]')")
    try:
        import mujoco  # noqa: F401

        from .. import mujoco_fill

        out.append(("MuJoCo 1/120 s", mujoco_fill, mujoco_fill.MujocoSettings, 1.0 / 120.0))
    except ImportError:
        missing.append("MuJoCo is not installed (pip install 'packbed[bench]')")
    return out, missing


def _version(label: str) -> str:
    """The installed distribution of an engine: its speed moves between releases (and an older PyBullet wheel
    built for NumPy 1 does not import beside NumPy 2)."""
    from importlib.metadata import PackageNotFoundError, version

    name = label.split()[0].lower()
    try:
        return version(name)
    except PackageNotFoundError:
        return "?"


def _bed(result, diameter: float):
    from packbed.solids.bed import Bed

    shape = {"shape": "cylinder", "diameter": 1.0, "height": 1.0}
    return Bed(column_diameter=diameter, kind_table=[shape], kinds=np.zeros(result.elements, np.int64),
               centres=result.centres, quats=result.quats, status=np.zeros(result.elements, np.int8),
               meta={"pipeline": "engine fill"})


def _overlap_of_bed(ctx: Context, bed) -> dict[str, Any]:
    from packbed.plugin.analyser import AnalysisContext
    from packbed.solids.geometry import BedGeometry

    analyser = ctx.plugins.analysers.get("overlap")(points=ctx.scale.overlap_points)
    context = AnalysisContext(bed=bed, geometry=BedGeometry.from_bed(bed, bed.shapes(ctx.plugins)), fill_height=0.0, seed=1)
    result = analyser.analyse(context)
    return {"overlap_mean": result["mean"], "overlap_max": result["max"]}


def measure(ctx: Context) -> dict[str, Any]:
    from ..batches import CYLINDER_VOLUME, geometric_porosity

    s = ctx.scale
    engines, missing = _engines()
    if not any(label == YARDSTICK for label, *_ in engines):
        return {"skipped": "; ".join(missing)}
    diameter = float(load_case("c1")["column"]["diameter"])
    # porosities on a plane inside every bed, below their rough tops
    h = 0.75 * s.pybullet_fill
    rows = []
    for label, module, settings, dt in engines:
        result = module.fill(settings(diameter=diameter, fill_height=s.pybullet_fill, seed=1, time_step=dt))
        row = {"engine": label, "version": _version(label), "dt": dt, "elements": result.elements,
               "wall": result.seconds, "cpu": result.cpu,
               "per_element": result.seconds / result.elements, "cpu_per_element": result.cpu / result.elements,
               "porosity": geometric_porosity(result.centres, diameter, CYLINDER_VOLUME, h),
               "own_penetration_mean": float(result.penetration.mean()),
               "own_penetration_max": float(result.penetration.max()),
               "steps": result.steps, "batches": result.batches, "capped_batches": result.capped_batches,
               "made_static": result.made_static, "settings": result.settings}
        row.update(_overlap_of_bed(ctx, _bed(result, diameter)))
        rows.append(row)
        ctx.log(f"  {label}: {result.elements} el, {result.cpu:.1f} s CPU, {1e3 * row['cpu_per_element']:.1f} ms/el CPU, "
                f"overlap mean {row['overlap_mean']:.5f} max {row['overlap_max']:.4f}")
    n = next(r["elements"] for r in rows if r["engine"] == YARDSTICK)
    presets = [p for p in PRESETS if not ctx.unavailable.get(p)]
    datas = [case_data("c1", p, fill_height=None, max_elements=n, seed=1) for p in presets]
    # the published preset is the slow one and enters no target; the others are medians of repeats
    repeats = [1 if p == REFERENCE else s.trade_repeats for p in presets]
    groups = dict(zip(presets, timed_repeats(ctx, datas, repeats, fresh=True)))
    packbed = []
    for preset in PRESETS:
        if preset not in groups:
            packbed.append({"engine": f"packbed {preset}", "unavailable": ctx.unavailable[preset]})
            continue
        fill = groups[preset][0]
        results, _ = analyse(ctx.filler, fill, [overlap_entry(s)])
        row = {"engine": f"packbed {preset}", **median_summary(groups[preset]),
               "porosity": geometric_porosity(fill.bed().centres, diameter, CYLINDER_VOLUME, h),
               "overlap_mean": results["overlap"]["mean"], "overlap_max": results["overlap"]["max"]}
        row["cpu_ratio"] = {e["engine"]: e["cpu_per_element"] / row["cpu_per_element"] for e in rows}
        row["wall_ratio"] = {e["engine"]: e["per_element"] / row["per_element"] for e in rows}
        packbed.append(row)
        ctx.log(f"  packbed {preset}: {1e3 * row['cpu_per_element']:.2f} ms/el CPU, {row['cpu_ratio'][YARDSTICK]:.1f}x "
                f"{YARDSTICK}")
    return {"diameter": diameter, "fill_height": s.pybullet_fill, "h": h, "elements": n, "engines": rows,
            "packbed": packbed, "yardstick": YARDSTICK, "missing": missing}


def rows_by_engine(res: dict[str, Any]) -> dict[str, dict[str, Any]]:
    e = res.get(NAME)
    if not e or "skipped" in e:
        return {}
    return {r["engine"]: r for r in e["engines"] + e["packbed"]}


def targets(res: dict[str, Any], scale: Scale) -> list[tuple[str, str, str, str]]:
    """Both verdict columns judge CPU time: the engines and packbed ran minutes apart under different loads,
    so their wall times do not compare (the wall ratio is shown, not judged)."""
    e = res[NAME]
    if "skipped" in e:
        return [(f"fast ≥ 50× and exact ≥ 10× the strongest PyBullet ({YARDSTICK})", e["skipped"], "not measured",
                 "not measured")]
    scaled = reduced(scale)
    by = rows_by_engine(res)
    bullet = by[YARDSTICK]
    column = f"C1 column, Dc = {e['diameter']:g}, {e['elements']:,} elements"
    rows = []
    fast = by.get(f"packbed {FAST}", {})
    if "cpu_ratio" in fast:
        others = ", ".join(f"{fmt(v)}× {k}" for k, v in fast["cpu_ratio"].items() if k != YARDSTICK)
        rows.append((f"issue 12: fast ≥ 50× the strongest PyBullet ({YARDSTICK}) per element ({column})",
                     f"{fmt(fast['cpu_ratio'][YARDSTICK])}× on CPU time (judged; {fmt(fast['wall_ratio'][YARDSTICK])}× wall); "
                     f"{fmt(1e3 * fast['cpu_per_element'])} against {fmt(1e3 * bullet['cpu_per_element'])} CPU ms per "
                     f"element; {others}",
                     *[verdict(fast["cpu_ratio"][YARDSTICK] >= 50.0, scaled)] * 2))
        rows.append((f"issue 4: ≥ 5× faster than PyBullet per element, now its strongest fill ({YARDSTICK})",
                     f"fast {fmt(fast['cpu_ratio'][YARDSTICK])}× on CPU time ({fmt(fast['wall_ratio'][YARDSTICK])}× wall)",
                     *[verdict(fast["cpu_ratio"][YARDSTICK] >= 5.0, scaled)] * 2))
    exact = by.get(f"packbed {EXACT}", {})
    if "cpu_ratio" in exact:
        accurate = exact["overlap_mean"] <= bullet["overlap_mean"] and exact["overlap_max"] <= bullet["overlap_max"]
        rows.append((f"issue 12: exact ≥ 10× {YARDSTICK} per element, mean and max overlap no worse ({column})",
                     f"{fmt(exact['cpu_ratio'][YARDSTICK])}× on CPU time (judged; {fmt(exact['wall_ratio'][YARDSTICK])}× wall); "
                     f"overlap mean {fmt(100 * exact['overlap_mean'])} % vs {fmt(100 * bullet['overlap_mean'])} %, max "
                     f"{fmt(100 * exact['overlap_max'])} % vs {fmt(100 * bullet['overlap_max'])} % Dp (packbed's overlap "
                     "analyser on both beds)",
                     *[verdict(accurate and exact["cpu_ratio"][YARDSTICK] >= 10.0, scaled)] * 2))
    return rows


def page(res: dict[str, Any], scale: Scale) -> str | None:
    e = res[NAME]
    if "skipped" in e:
        return f"## Against general physics engines\n\nNot measured: {e['skipped']}."
    labels = [r["engine"] for r in e["engines"]]
    head = ["engine", "elements", "wall s", "CPU s", "CPU ms/el", *[f"{k} ÷ this (CPU)" for k in labels], "ε geom.",
            "mean overlap % Dp", "max overlap % Dp", "engine's own max penetration % Dp"]
    rows = []
    for r in e["engines"] + e["packbed"]:
        if "cpu_per_element" not in r:
            rows.append([r["engine"], "not available", *[""] * (len(head) - 2)])
            continue
        ratios = [x["cpu_per_element"] / r["cpu_per_element"] for x in e["engines"]]
        rows.append([r["engine"], r["elements"], r["wall"], r["cpu"], 1e3 * r["cpu_per_element"], *ratios, r["porosity"],
                     100 * r["overlap_mean"], 100 * r["overlap_max"],
                     100 * r["own_penetration_max"] if "own_penetration_max" in r else "–"])
    runs = "; ".join(f"{r['engine']}{' (' + r['version'] + ')' if r.get('version') else ''}: {r['batches']} batches ({r['capped_batches']} hit the cap), {r['steps']:,} steps, "
                     f"{r['made_static']:,} bodies made static" for r in e["engines"])
    st = e["engines"][0]["settings"]
    packbed_repeats = next((r.get("repeats", 1) for r in e["packbed"] if r.get("engine") == f"packbed {FAST}"), 1)
    missing = f" Not run: {'; '.join(e['missing'])}." if e.get("missing") else ""
    return (f"## Against general physics engines\n\nThe C1 column (Dc = {e['diameter']:g}) filled to {e['fill_height']:g} Dp "
            "by each engine the strongest way a practitioner would (`benchmarks/pybullet_fill.py`, "
            f"`benchmarks/mujoco_fill.py`, the plan in `benchmarks/batches.py`): batches of "
            f"{st['layer_density']:g} elements per unit cross-section area placed without overlap "
            f"{st['spawn_clearance']:g} Dp above the bed, settled in blocks of {st['block_time']:g} s until every active "
            f"body's surface moves slower than {st['rest_speed']:g} Dp/s (spin about its own axis left out), at most "
            f"{st['batch_time_cap']:g} s per batch; bodies more than {st['static_depth']:g} Dp below the bed top made "
            "static. PyBullet: friction √0.5 on every body (Bullet multiplies the two), rolling friction "
            f"{st.get('rolling_friction')}; MuJoCo: friction 0.5 (it takes the larger), its CG solver, condim 3. "
            f"{runs}. packbed: case C1, seed 1, stopped at the {YARDSTICK} bed's {e['elements']:,} elements, each "
            f"preset filled right after the engines in the same process ({packbed_repeats} interleaved repeats, medians; "
            "the published preset once). Ratios are engine CPU time per element over packbed's, in this one run (the "
            "machine is shared, so CPU time, not wall time, is the measure). ε from the centres with the geometric "
            f"formula at h = {e['h']:g} Dp; overlaps by packbed's overlap analyser ({scale.overlap_points:,} points per "
            f"element) on every bed.{missing}\n\n" + table(head, rows))


def figures(res: dict[str, Any], directory) -> None:
    """No figure of its own: the trade section's front shows the engines as stars."""

