"""Analyser throughput: the point-depth kernel on millions of random points in a 4,800-element C6 bed."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..fills import Context, case_data
from ..report import fmt, verdict
from ..settings import CACHE, FAST, ROOT, Scale

NAME = "throughput"


def measure(ctx: Context) -> dict[str, Any]:
    from packbed.solids.bed import Bed
    from packbed.solids.geometry import BedGeometry
    from packbed.kernels.points import depths

    s = ctx.scale
    n = s.throughput_elements
    CACHE.mkdir(exist_ok=True)
    path = CACHE / f"throughput_bed_c6_fast_{n}.npz"
    source = ""
    if ctx.growth_fill is not None and ctx.growth_fill.n >= n:
        bed = ctx.growth_fill.bed(n)
        source = f"the first {n:,} elements of this run's C6 fast fill"
        bed.save(path)
    elif path.exists():
        bed = Bed.load(path)
        source = f"{path.relative_to(ROOT)} (a C6 fast fill saved by an earlier benchmark run)"
    else:
        data = case_data("c6", FAST, fill_height=None, max_elements=n)
        bed = ctx.filler.fill(data).bed()
        bed.save(path)
        source = f"a C6 fast fill of {n} elements made for this section"
    geometry = BedGeometry.from_bed(bed, bed.shapes(ctx.plugins))
    rng = np.random.default_rng(7)
    rc, top = geometry.column_radius, float(bed.centres[:, 2].max())

    def points(m: int) -> np.ndarray:
        u = rng.random((m, 3))
        r = rc * np.sqrt(u[:, 0])
        return np.column_stack([r * np.cos(2 * np.pi * u[:, 1]), r * np.sin(2 * np.pi * u[:, 1]), top * u[:, 2]])

    depths(geometry, points(100_000))  # warm-up: load the compiled kernel and start its threads
    cloud = points(s.throughput_points)
    times, cpu, void = [], [], 0.0
    for _ in range(s.throughput_repeats):
        start, c0 = time.perf_counter(), time.process_time()
        d = depths(geometry, cloud)
        times.append(time.perf_counter() - start)
        cpu.append(time.process_time() - c0)
        void = float(np.mean(d <= 0.0))
    median = float(np.median(times))
    ctx.log(f"  {s.throughput_points:,} points: median {median:.2f} s, {s.throughput_points / median / 1e6:.2f} M/s")
    # diagnostic, not the target: the same points in grid-cell order show what memory locality is worth
    cells = np.floor((cloud - geometry.origin) / geometry.cell).astype(np.int64)
    ordered = np.ascontiguousarray(cloud[np.lexsort((cells[:, 2], cells[:, 1], cells[:, 0]))])
    sorted_times = []
    for _ in range(s.throughput_repeats):
        start = time.perf_counter()
        depths(geometry, ordered)
        sorted_times.append(time.perf_counter() - start)
    sorted_rate = s.throughput_points / float(np.median(sorted_times))
    ctx.log(f"  same points in cell order: {sorted_rate / 1e6:.2f} M/s")
    return {"elements": len(bed), "source": source, "points": s.throughput_points, "times": times, "median": median,
            "rate": s.throughput_points / median, "cpu": cpu, "cpu_rate": s.throughput_points / float(np.median(cpu)),
            "void_fraction": void, "sorted_times": sorted_times, "sorted_rate": sorted_rate, "height": top,
            "threads": _numba_threads()}


def _numba_threads() -> int:
    import numba

    return int(numba.get_num_threads())


def targets(res: dict[str, Any], scale: Scale) -> list[tuple[str, str, str, str]]:
    t = res[NAME]
    cores_alone = t["cpu_rate"] * t["threads"]
    return [(f"Monte Carlo point tests ≥ 5 M/s ({t['elements']:,}-element bed)",
             f"{fmt(t['rate'] / 1e6)} M/s wall ({t['threads']} threads, median of {len(t['times'])}); "
             f"{fmt(t['cpu_rate'] / 1e6)} M per CPU second, so ≤ {fmt(cores_alone / 1e6)} M/s on "
             f"{t['threads']} free cores", verdict(t["rate"] >= 5e6), verdict(cores_alone >= 5e6))]


def page(res: dict[str, Any], scale: Scale) -> str:
    t = res[NAME]
    return (f"## Analyser throughput\n\n`packbed.kernels.points.depths` on {t['points']:,} random points "
            f"uniform in the column up to the highest centre ({t['height']:.1f} Dp), against {t['source']} "
            f"({t['elements']:,} elements), {t['threads']} numba threads, after a warm-up call. Seconds: "
            f"{', '.join(f'{x:.3f}' for x in t['times'])}; median rate **{t['rate'] / 1e6:.2f} M points/s** "
            f"(CPU seconds {', '.join(f'{x:.3f}' for x in t['cpu'])}: {t['cpu_rate'] / 1e6:.2f} M points per "
            f"CPU second, all threads together). Diagnostic: the same points sorted by grid cell run at "
            f"{t['sorted_rate'] / 1e6:.2f} M points/s (median of {len(t['sorted_times'])}). Void fraction of the "
            f"sampled volume: {t['void_fraction']:.4f}.")


def figures(res: dict[str, Any], directory) -> None:
    """No figure: one rate and its repeats."""
