"""The 100,000-element bed (issue 12): cost per element in deciles, peak memory, the largest bed in the machine's RAM.

Case: C1-like (equilateral cylinders, gravity only, so the cheapest per element) in a Dc = 50 column,
fast preset, stopped by element count. No analyser runs: the section times the fill alone.
Memory is the process's resident set (``/proc/self/statm``, sampled as the bed grows, and
``getrusage``'s peak): it covers numpy's arrays, numba's and Python's alike, where tracemalloc would
see Python's allocations only and slow the fill it measures.
"""

from __future__ import annotations

import os
import resource
import time
from typing import Any

import numpy as np

from ..fills import Context, build, case_data
from ..report import fmt, table, verdict
from ..settings import FAST, Scale

NAME = "scale"

#: (column diameter, elements) per scale: the issue's bed at full scale, smaller ones to check the section runs.
SIZES = {"smoke": (10.0, 300), "quick": (50.0, 10_000), "full": (50.0, 100_000)}
DECILES = 10
#: RSS samples over the fill (the memory slope per element is fitted to them).
SAMPLES = 50


def rss_bytes() -> int:
    """The process's resident set now (Linux), or 0 where /proc is missing."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:
        return 0


def peak_rss_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # kB on Linux


def ram_bytes() -> int:
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def measure(ctx: Context) -> dict[str, Any]:
    from packbed.engine import Run

    diameter, elements = SIZES[ctx.scale.name]
    data = case_data("c1", FAST, fill_height=None, max_elements=elements)
    data["column"] = {"diameter": diameter}
    data["analysers"] = []
    data["name"] = f"scale-dc{diameter:g}-fast"
    pipeline = build(data, ctx.plugins)
    every = max(elements // SAMPLES, 1)
    wall, cpu, samples = np.empty(elements), np.empty(elements), []
    rss_start, peak_start = rss_bytes(), peak_rss_bytes()
    t0, c0 = time.perf_counter(), time.process_time()
    run = Run(pipeline, ctx.plugins)
    init, cpu_init = time.perf_counter() - t0, time.process_time() - c0
    count = [0]
    budget = ctx.shared.get("scale_budget")

    def progress(r):
        i = count[0]
        wall[i] = time.perf_counter() - t0
        if budget is not None and wall[i] > budget:  # a shared machine's deadline: keep what was reached
            r.state.finished, r.state.stop_reason = True, "budget"
        cpu[i] = time.process_time() - c0
        count[0] = i + 1
        if count[0] % every == 0:
            samples.append((count[0], rss_bytes()))
            if count[0] % (10 * every) == 0:
                ctx.log(f"    {count[0]:,} elements, {wall[i]:.0f} s, RSS {samples[-1][1] / 2**20:.0f} MiB")

    run.fill(progress=progress)
    n = count[0]
    wall, cpu = wall[:n], cpu[:n]
    per_wall = np.diff(np.concatenate([[init], wall]))
    per_cpu = np.diff(np.concatenate([[cpu_init], cpu]))
    edges = np.linspace(0, n, DECILES + 1).astype(int)
    deciles = [{"first": int(a) + 1, "last": int(b), "wall": float(per_wall[a:b].mean()), "cpu": float(per_cpu[a:b].mean()),
                "median_wall": float(np.median(per_wall[a:b]))} for a, b in zip(edges[:-1], edges[1:])]
    counts = np.array([s[0] for s in samples], dtype=float)
    rss = np.array([s[1] for s in samples], dtype=float)
    # the slope over the second half of the samples: the first ones carry the set-up's one-off allocations
    half = len(counts) // 2
    slope = float(np.polyfit(counts[half:], rss[half:], 1)[0]) if len(counts) - half >= 2 else float("nan")
    peak = peak_rss_bytes()
    ram = ram_bytes()
    fixed = float(rss[-1] - slope * counts[-1]) if len(rss) else float("nan")
    largest = int((ram - fixed) / slope) if slope > 0 else None
    records = run.state.records
    z = np.array([r["z"] for r in records])
    steps = np.array([sum(s["steps"] for s in r["stages"]) for r in records], dtype=float)
    result = {
        "diameter": diameter, "elements": n, "target": elements, "budget": budget, "preset": FAST, "case": "c1 (cylinders D = H = 1, gravity only)",
        "seed": pipeline.seed, "height": float(z.max()), "init": init,
        "wall": float(wall[-1]), "cpu": float(cpu[-1]),
        "deciles": deciles,
        "ratio_wall": deciles[-1]["wall"] / deciles[0]["wall"], "ratio_cpu": deciles[-1]["cpu"] / deciles[0]["cpu"],
        "ratio_median": deciles[-1]["median_wall"] / deciles[0]["median_wall"],
        "step_capped": int(sum(r["status"] == 1 for r in records)), "steps_per_element": float(steps.mean()),
        "rss_start": rss_start, "peak_start": peak_start, "rss_end": rss_bytes(), "peak_rss": peak,
        "rss_samples": samples, "bytes_per_element": slope, "fixed_bytes": fixed, "ram": ram, "largest": largest,
        "cpus": os.cpu_count(),
    }
    ctx.log(f"  {n:,} elements to {result['height']:.1f} Dp in {result['wall']:.0f} s wall ({result['cpu']:.0f} s CPU); "
            f"last/first decile {result['ratio_wall']:.3f} wall, {result['ratio_cpu']:.3f} CPU; peak RSS "
            f"{peak / 2**30:.2f} GiB, {slope / 1024:.1f} KiB per element")
    return result


def _gib(x: float) -> str:
    return f"{x / 2**30:.2f} GiB"


def targets(res: dict[str, Any], scale: Scale) -> list[tuple[str, str, str, str]]:
    s = res[NAME]
    target = s.get("target", s["elements"])
    small = "" if target >= 100_000 else scale.name
    largest = f"{s['largest']:,}" if s["largest"] else "–"
    measured = (f"{s['elements']:,} elements (Dc = {s['diameter']:g}, C1 fast, to {s['height']:.1f} Dp): last/first "
                f"decile {fmt(s['ratio_wall'])}× wall, {fmt(s['ratio_cpu'])}× CPU; peak RSS {_gib(s['peak_rss'])}; "
                f"{s['bytes_per_element'] / 1024:.1f} KiB per element, so about {largest} elements fit in "
                f"{_gib(s['ram'])}")
    reached = s["elements"] >= target

    def judged(ratio: float) -> str:
        if ratio > 1.2 or reached:
            return verdict(ratio <= 1.2, small)
        return f"not measured: {s['elements']:,} of {target:,} elements in the {s['budget']:g} s budget"

    if not reached:
        measured = f"stopped by the time budget at {s['elements']:,} of {target:,} elements: " + measured
    return [("issue 12: 100,000 elements (e.g. Dc = 50 to about 40 Dp) with the fast preset, last 10 % ≤ 1.2× the "
             "first 10 % per element, peak memory, the largest bed that fits in 24 GiB",
             measured, judged(s["ratio_wall"]), judged(s["ratio_cpu"]))]


def page(res: dict[str, Any], scale: Scale) -> str:
    s = res[NAME]
    head = ["elements", "wall ms/el", "CPU ms/el", "median wall ms/el"]
    rows = [[f"{d['first']:,}–{d['last']:,}", 1e3 * d["wall"], 1e3 * d["cpu"], 1e3 * d["median_wall"]]
            for d in s["deciles"]]
    largest = f"{s['largest']:,}" if s["largest"] else "–"
    return (
        f"## A 100,000-element bed\n\n{s['case']}, fast preset, Dc = {s['diameter']:g}, stopped at "
        + (f"{s['elements']:,} elements" if s["elements"] >= s.get("target", 0) else
           f"{s['elements']:,} of its {s['target']:,} elements by the run's time budget ({s['budget']:g} s wall: "
           "the machine was shared, see the load above)")
        + f" (seed {s['seed']}; the top centre reached {s['height']:.1f} Dp). Chosen as the "
        "cheapest case per element (one stage); no analyser runs. Fill: "
        f"{s['wall']:.0f} s wall, {s['cpu']:.0f} s CPU (set-up {s['init']:.1f} s), {s['steps_per_element']:.0f} steps "
        f"per element, {s['step_capped']} element(s) at the step cap.\n\n"
        f"Cost per element, by tenths of the fill: last/first **{fmt(s['ratio_wall'])}× wall, "
        f"{fmt(s['ratio_cpu'])}× CPU** ({fmt(s['ratio_median'])}× on the median element).\n\n"
        + table(head, rows)
        + f"\n\nMemory (resident set of the benchmark process, which holds the warm-up's compiled kernels): "
        f"{_gib(s['rss_start'])} before the fill, {_gib(s['rss_end'])} after it, peak {_gib(s['peak_rss'])}. "
        f"The resident set grows by {s['bytes_per_element'] / 1024:.1f} KiB per element (a straight-line fit over the "
        f"second half of the fill's {len(s['rss_samples'])} samples), from {_gib(s['fixed_bytes'])} at zero; "
        f"extrapolated, about **{largest} elements** fit in this machine's {_gib(s['ram'])} of RAM "
        "(the per-element records the run keeps for its report are part of that slope).\n"
    )


def figures(res: dict[str, Any], directory) -> None:
    return None
