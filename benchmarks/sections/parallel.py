"""Parallel settling (settle.threads, issue 12): speed-up against column diameter and threads, the share of
repeats, and the bed against the one-thread bed by hash; then C6 fast to 20 Dp on two threads (the ≤ 20 s target).

The diameter sweep fills C1's elements and stage (equilateral cylinders, gravity alone, fast preset) in
columns of Dc = 10, 20 and 40 to one fill height, so that the columns differ in width only. Every fill of a
row runs in this process after a warm-up, one after the other, so the ratios are of one machine state.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Any

from ..fills import Context, build, case_data
from ..report import fmt, table, verdict
from ..settings import FAST, Scale

NAME = "parallel"

#: scale -> (column diameters, bed height of the sweep (sweep_elements), thread counts, C6 stop: None = the file's 20 Dp)
SIZES = {
    "smoke": ((10.0, 20.0), 0.5, (1, 2), {"max_elements": 30}),
    "quick": ((10.0, 20.0, 40.0), 1.0, (1, 2, 4), {"fill_height": 4.0}),
    "full": ((10.0, 20.0, 40.0), 2.0, (1, 2, 4), None),
}
C6_THREADS = (1, 2)


def _hash(bed: Any) -> str:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from bed_hash import bed_hash

    return bed_hash(bed)


def _fill(ctx: Context, data: dict[str, Any], threads: int) -> dict[str, Any]:
    from packbed.engine import Run

    data = {**data, "settle": {**data["settle"], "threads": threads}}
    pipeline = build(data, ctx.plugins)
    t0, c0 = time.perf_counter(), time.process_time()
    run = Run(pipeline, ctx.plugins)
    bed = run.fill()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    tally = run.parallel_tally or {"settles": len(bed), "repeats": 0, "top": 0, "reach": 0}
    row = {"threads": threads, "elements": len(bed), "wall": wall, "cpu": cpu, "hash": _hash(bed),
           "settles": tally["settles"], "repeats": tally["repeats"], "repeats_top": tally["top"],
           "repeats_reach": tally["reach"],
           "height": float(bed.centres[:, 2].max()) if len(bed) else 0.0}
    ctx.log(f"  {data['name']} threads {threads}: {len(bed)} elements, {wall:.1f} s wall, {cpu:.1f} s CPU, "
            f"{tally['repeats']} repeats, bed {row['hash']}")
    return row


def sweep_elements(diameter: float, height: float) -> int:
    """Elements of a bed about ``height`` Dp high in a column of ``diameter``: unit cylinders at porosity 0.4.

    An element count, not ``stop.fill_height``: that stops at the first centre to reach the height, which in
    a wide column comes long before the bed is that high across it."""
    return int(round(0.6 * diameter**2 * height))


def _sweep_data(diameter: float, fill_height: float) -> dict[str, Any]:
    data = case_data("c1", FAST, max_elements=sweep_elements(diameter, fill_height))
    data["column"] = {**data["column"], "diameter": diameter}
    data["name"] = f"c1-fast-dc{diameter:g}"
    data["analysers"] = []
    return data


def _c6_data(stop: dict[str, Any] | None) -> dict[str, Any]:
    data = case_data("c6", FAST, fill_height=stop.get("fill_height") if stop else None,
                     max_elements=stop.get("max_elements") if stop else None)
    data["analysers"] = []
    return data


def _compare(rows: list[dict[str, Any]]) -> None:
    base = rows[0]
    for row in rows:
        row["speedup_wall"] = base["wall"] / row["wall"]
        row["cpu_ratio"] = row["cpu"] / base["cpu"]
        row["repeat_share"] = row["repeats"] / row["elements"] if row["elements"] else 0.0
        row["same_bed"] = row["hash"] == base["hash"] and row["elements"] == base["elements"]


def measure(ctx: Context) -> dict[str, Any]:
    diameters, height, threads, c6_stop = SIZES.get(ctx.scale.name, SIZES["quick"])
    warm = [{**_sweep_data(10.0, height), "stop": {"fill_height": None, "max_elements": 4}},
            {**_c6_data(None), "stop": {"fill_height": None, "max_elements": 4}}]
    for data in warm:  # compile or load the kernels outside the clocks, the threads' path too
        for t in (1, 2):
            _fill(ctx, data, t)
    sweep = []
    for diameter in diameters:
        rows = [_fill(ctx, _sweep_data(diameter, height), t) for t in threads]
        _compare(rows)
        sweep.append({"diameter": diameter, "rows": rows})
    c6 = [_fill(ctx, _c6_data(c6_stop), t) for t in C6_THREADS]
    _compare(c6)
    return {"fill_height": height, "sweep": sweep, "c6": c6, "c6_stop": c6_stop or {"fill_height": 20.0},
            "cores": os.cpu_count()}


def targets(res: dict[str, Any], scale: Scale) -> list[tuple[str, str, str, str]]:
    p = res[NAME]
    small = "" if scale.name == "full" else scale.name
    identical = all(row["same_bed"] for block in p["sweep"] for row in block["rows"]) and all(r["same_bed"] for r in p["c6"])
    two = [(block["diameter"], next((r for r in block["rows"] if r["threads"] == 2), None)) for block in p["sweep"]]
    two = [(d, r) for d, r in two if r is not None]
    widest = two[-1][1] if two else None
    figures = "; ".join(f"Dc = {d:g}: {fmt(r['speedup_wall'])}× wall, {fmt(r['cpu_ratio'])}× the CPU time, "
                        f"{fmt(100 * r['repeat_share'])} % repeats" for d, r in two)
    rows = [("issue 12: settle in parallel where elements cannot interact, bit for bit the sequential bed; speed-up "
             "against Dc = 10, 20, 40 and threads, share of repeats",
             f"beds {'identical to the one-thread bed (hash) in every row' if identical else 'NOT identical'}; "
             f"2 threads: {figures}",
             verdict(identical and widest is not None and widest["speedup_wall"] > 1.0, small),
             verdict(identical and widest is not None and widest["cpu_ratio"] < 2.0, small))]
    c1, c2 = p["c6"][0], p["c6"][-1]
    reached = "fill_height" in p["c6_stop"] and p["c6_stop"]["fill_height"] >= 20.0
    rows.append(("issue 12: C6 (fast preset) fill to 20 Dp ≤ 20 s on this 2-core machine, the same beds",
                 f"{fmt(c2['wall'])} s wall ({fmt(c2['cpu'])} s CPU) on {c2['threads']} threads, {c2['elements']:,} "
                 f"elements, against {fmt(c1['wall'])} s ({fmt(c1['cpu'])} s CPU) on one in the same run "
                 f"({fmt(c2['speedup_wall'])}×); bed {'identical' if c2['same_bed'] else 'NOT identical'}",
                 verdict(c2["same_bed"] and c2["wall"] <= 20.0, "" if reached else small),
                 verdict(c2["same_bed"] and c2["cpu"] / c2["threads"] <= 20.0, "" if reached else small)))
    return rows


def page(res: dict[str, Any], scale: Scale) -> str:
    p = res[NAME]
    head = ["Dc", "threads", "elements", "wall s", "CPU s", "cores used (CPU / wall)", "speed-up (wall)", "CPU / one thread's",
            "repeats", "of them: bed top rose", "read where one froze", "bed hash", "same bed"]
    rows = []
    for block in p["sweep"]:
        for r in block["rows"]:
            rows.append([block["diameter"], r["threads"] if r["threads"] <= (p["cores"] or 2) else
                         f"{r['threads']} (more than the {p['cores']} cores)", r["elements"], r["wall"], r["cpu"],
                         r["cpu"] / r["wall"], r["speedup_wall"], r["cpu_ratio"], f"{r['repeats']} ({fmt(100 * r['repeat_share'])} %)",
                         r["repeats_top"], r["repeats_reach"], f"`{r['hash']}`",
                         "yes" if r["same_bed"] else "**no**"])
    c6_rows = [[r["threads"], r["elements"], r["wall"], r["cpu"], r["cpu"] / r["wall"], r["speedup_wall"], r["cpu_ratio"],
                f"{r['repeats']} ({fmt(100 * r['repeat_share'])} %)", f"`{r['hash']}`",
                "yes" if r["same_bed"] else "**no**"] for r in p["c6"]]
    stop = p["c6_stop"]
    c6_stop = f"{stop['fill_height']:g} Dp" if "fill_height" in stop else f"{stop['max_elements']} elements"
    return ("## Parallel settling\n\n"
            "`settle.threads: N` settles waiting elements on N threads against the bed as it stands and freezes "
            "them in their order; an element whose spawn height (the bed top) or whose grid reads an earlier one "
            "changed is settled again (a *repeat*), so the bed is the sequential one bit for bit "
            "(docs/engine.md, *Parallel settling*). Speed-up: one thread's wall time over N threads', in the same "
            "run; the CPU column counts every thread (and the settles thrown away). *Cores used* is the CPU time over "
            "the wall time: where it stays the same for 2 threads as for 1, the machine gave the process no more "
            "core time for its second thread (other jobs held the cores), and the wall speed-up cannot show; the CPU "
            "ratio is then the measure of what parallel settling costs (repeats, threads), and on cores of its own "
            "the speed-up would be at most N over that ratio.\n\n"
            f"C1's cylinders and stage (gravity alone), fast preset, in columns of Dc = 10, 20, 40, each filled with "
            f"0.6 Dc² × {p['fill_height']:g} elements (a bed about {p['fill_height']:g} Dp high):\n\n" + table(head, rows)
            + f"\n\nC6 (fast preset) to {c6_stop}:\n\n"
            + table(["threads", "elements", "wall s", "CPU s", "cores used (CPU / wall)", "speed-up (wall)", "CPU / one thread's", "repeats",
                     "bed hash", "same bed"], c6_rows))


def figures(res: dict[str, Any], directory) -> None:
    """No figure: the table holds every figure."""
