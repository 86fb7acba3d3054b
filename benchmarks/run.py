"""packbed's benchmark (issue 4): speed, and the speed-accuracy trade, measured side by side in one run.

    /work/venv/bin/python benchmarks/run.py --quick     # small fills, a few minutes: for development
    /work/venv/bin/python benchmarks/run.py --full      # the real figures (hours on 2 cores)

It writes docs/performance.md (tables, one row per target of the issue with
met / not met) and docs/performance_*.png, and keeps the raw figures in
benchmarks/.cache/last_<scale>.json. ``--sections`` runs a subset.

How it times things, so that a shared machine does not fool it:

* every fill runs in this process after a warm-up, so the numba kernels are
  compiled and loaded before any clock starts ("warm start");
* wall time and CPU time (``time.process_time``) are both recorded; CPU time
  is what the process itself used and changes little when other jobs share
  the cores, the wall time is what a user waits;
* comparisons (PyBullet against packbed, the trade table against the
  750-marker run, late against early elements) are ratios within one run;
* start-up and throughput figures are medians of repeats.

Sequential filling freezes element i for good before element i+1 exists, so
the first n elements of a longer fill are the very bed a fill stopped after n
elements gives (same seed, same random stream). The benchmark uses that: a
5,000-element C6 fill also yields the C6 bed at 20 Dp and its wall time up to
the element at which ``stop.fill_height`` would have ended the run.
"""

from __future__ import annotations

import argparse
import copy
import datetime as _dt
import json
import math
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
CACHE = HERE / ".cache"
sys.path.insert(0, str(HERE))

# --------------------------------------------------------------------------------------------
# What is compared. Extend these tables; nothing below needs to change.
# --------------------------------------------------------------------------------------------

#: The settle presets benchmarked. ``settle`` replaces the case file's settle keys that a
#: packbed preset decides; ``particles`` is merged into every particle kind. A row whose
#: preset this packbed does not know is reported as "not available" (never dropped).
PRESETS: dict[str, dict[str, Any]] = {
    "published": {"settle": {"preset": "published"}, "about": "fixed dt = 1e-3, the published method step for step"},
    "fast": {"settle": {"preset": "fast"}, "about": "adaptive step, same rest test (docs/engine.md)"},
    "accurate": {"settle": {"preset": "accurate"}, "about": "adaptive + edge check + rim markers x2 (accuracy tier 1)"},
    "precise": {"settle": {"preset": "precise"}, "about": "adaptive, k = 1000, 3,000 markers, rims x4, edge check"},
    "exact": {"settle": {"preset": "exact"}, "about": "exact contact model plugin (accuracy tier 2)"},
}
REFERENCE, FAST, TIER1 = "published", "fast", "accurate"
#: Candidates for accuracy tier 2, each judged on its own row; the issue asks for an exact contact model.
TIER2 = ("exact", "precise")

#: Marker counts of the trade table (the issue's list).
MARKERS = (100, 250, 750, 1500, 3000, 6000)

CASES = ("c1", "c2", "c3", "c4", "c5", "c6")
SECTIONS = ("cases", "equivalence", "trade", "growth", "pybullet", "startup", "throughput")


@dataclass(frozen=True)
class Scale:
    """How big each section's fills are. ``None`` as a fill height means the case file's (20 Dp)."""

    name: str
    case_fill: float | None  # fill height of the C1-C6 table, fast presets
    case_reference_elements: int | None  # published preset in the C1-C6 table: stop after this many (None: fill)
    equivalence_case: str
    equivalence_fill: float | None
    equivalence_elements: int | None  # stop after this many elements instead (then eps at porosity_h)
    seeds: int
    radial_window: tuple[float, float] | None  # (z_min, z_max) of the radial profile; None: analyser default
    global_window: tuple[float, float]  # (z_min, z_max) of the Monte Carlo global porosity (SPEC section 5)
    trade_case: str
    trade_fill: float | None
    trade_elements: int | None
    porosity_h: float | None  # plane of the geometric porosity for element-count stops (inside the bed)
    trade_sweep: tuple[str, ...]  # presets whose marker count is swept; the others run at 750 only
    trade_repeats: int  # timed repeats of each trade row (median), the published rows excepted
    growth_elements: int
    growth_seeds: int
    pybullet_fill: float
    startup_repeats: int
    throughput_elements: int
    throughput_points: int
    throughput_repeats: int
    overlap_points: int
    montecarlo_points: int
    radial_stderr: float


SCALES = {
    "smoke": Scale("smoke", case_fill=0.6, case_reference_elements=3, equivalence_case="c1", equivalence_fill=None,
                   equivalence_elements=15, seeds=3, radial_window=(0.1, 0.5), global_window=(0.1, 0.5), trade_case="c1", trade_fill=None,
                   trade_elements=15, porosity_h=0.7, trade_sweep=(), trade_repeats=2,
                   growth_elements=120, growth_seeds=1, pybullet_fill=0.6, startup_repeats=1,
                   throughput_elements=100, throughput_points=100_000, throughput_repeats=1,
                   overlap_points=5_000, montecarlo_points=20_000, radial_stderr=0.05),
    "quick": Scale("quick", case_fill=2.0, case_reference_elements=30, equivalence_case="c4", equivalence_fill=None,
                   equivalence_elements=100, seeds=3, radial_window=(0.25, 1.0), global_window=(0.25, 1.0), trade_case="c4", trade_fill=None,
                   trade_elements=100, porosity_h=1.0, trade_sweep=(FAST,), trade_repeats=3,
                   growth_elements=5000, growth_seeds=1, pybullet_fill=2.0, startup_repeats=3,
                   throughput_elements=4800, throughput_points=3_000_000, throughput_repeats=3,
                   overlap_points=200_000, montecarlo_points=1_000_000, radial_stderr=0.01),
    "full": Scale("full", case_fill=None, case_reference_elements=None, equivalence_case="c6", equivalence_fill=None,
                  equivalence_elements=None, seeds=3, radial_window=None, global_window=(2.0, 18.0), trade_case="c4", trade_fill=10.0,
                  trade_elements=None, porosity_h=None, trade_sweep=(FAST, REFERENCE),
                  trade_repeats=3,
                  growth_elements=5000, growth_seeds=3, pybullet_fill=20.0, startup_repeats=5,
                  throughput_elements=4800, throughput_points=10_000_000, throughput_repeats=5,
                  overlap_points=750_000, montecarlo_points=2_000_000, radial_stderr=0.005),
}

#: Two-sided 97.5 % quantiles of Student's t (no scipy needed), by degrees of freedom.
T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228,
        12: 2.179, 14: 2.145, 16: 2.120, 18: 2.101, 20: 2.086, 30: 2.042}


def t975(dof: int) -> float:
    keys = sorted(T975)
    return T975[max(k for k in keys if k <= dof)] if dof >= 1 else float("inf")


# --------------------------------------------------------------------------------------------
# Fills
# --------------------------------------------------------------------------------------------


class Unavailable(Exception):
    """A preset or plugin this packbed does not provide."""


def load_case(case: str) -> dict[str, Any]:
    from packbed.yamlio import load_yaml

    data, _ = load_yaml(ROOT / "configs" / "paper" / f"{case}.yaml")
    return data


def packbed_presets() -> dict[str, dict[str, Any]]:
    try:
        from packbed.presets import PRESETS as known
    except ImportError:  # the layout before packbed/presets.py
        from packbed.pipeline import PRESETS as known
    return known


def case_data(case: str, preset: str, *, fill_height: float | None = None, max_elements: int | None = None,
              seed: int | None = None, markers: int | None = None) -> dict[str, Any]:
    """A case file with one benchmark preset applied and its stop replaced (``fill_height=None`` keeps the file's)."""
    PACKBED_PRESETS = packbed_presets()
    data = copy.deepcopy(load_case(case))
    spec = PRESETS[preset]
    decided = {key for values in PACKBED_PRESETS.values() for key in values}
    settle = {k: v for k, v in (data.get("settle") or {}).items() if k not in decided}
    settle.update(spec.get("settle", {}))
    data["settle"] = settle
    for particle in data["particles"]:
        for key in decided:
            particle.pop(key, None)
        particle.update(spec.get("particles", {}))
        if markers is not None:
            particle["markers"] = markers
    stop = dict(data.get("stop") or {})
    if max_elements is not None:
        stop = {"fill_height": fill_height, "max_elements": max_elements}
    elif fill_height is not None:
        stop["fill_height"] = fill_height
    data["stop"] = stop
    if seed is not None:
        data["seed"] = seed
    data["name"] = f"{data.get('name', case)}-{preset}"
    return data


def build(data: dict[str, Any], plugins: Any):
    from packbed.errors import PipelineError
    from packbed.pipeline import build_pipeline

    preset = (data.get("settle") or {}).get("preset")
    try:
        return build_pipeline(data, f"{data['name']}.yaml", lambda key: None, plugins)
    except PipelineError as exc:
        raise Unavailable(f"preset '{preset}': {exc}") from None


@dataclass
class Fill:
    """One fill with a clock reading after every element, so any prefix of it can be reported."""

    data: dict[str, Any]
    run: Any
    init: float  # seconds to set the run up (markers, grid) before the first element
    wall: np.ndarray  # seconds since the run was created, after element i froze
    cpu: np.ndarray  # process CPU seconds, same clock points
    split: np.ndarray  # (n, 4) running totals of run.timings: spawn, free fall, contact, freeze
    steps: np.ndarray  # stepped (not jumped) steps of element i, all stages
    jumped: np.ndarray  # free-fall steps replaced by jumps
    status: np.ndarray
    z: np.ndarray

    @property
    def n(self) -> int:
        return len(self.wall)

    def stop_at(self, fill_height: float | None) -> int:
        """Elements a run with ``stop.fill_height`` would have frozen (it stops after the first centre at or above it)."""
        if fill_height is None:
            return self.n
        above = np.flatnonzero(self.z >= fill_height)
        return int(above[0]) + 1 if len(above) else self.n

    def summary(self, n: int | None = None) -> dict[str, Any]:
        n = self.n if n is None else n
        split = self.split[n - 1] if n else np.zeros(4)
        return {
            "elements": n,
            "wall": float(self.wall[n - 1]) if n else 0.0,
            "cpu": float(self.cpu[n - 1]) if n else 0.0,
            "init": self.init,
            "per_element": float(self.wall[n - 1] / n) if n else float("nan"),
            "cpu_per_element": float(self.cpu[n - 1] / n) if n else float("nan"),
            "spawn": float(split[0]), "free_fall": float(split[1]), "contact": float(split[2]), "freeze": float(split[3]),
            "steps_per_element": float(self.steps[:n].mean()) if n else float("nan"),
            "jumped_per_element": float(self.jumped[:n].mean()) if n else float("nan"),
            "step_capped": int(np.count_nonzero(self.status[:n] == 1)),
            "height": float(self.z[:n].max()) if n else 0.0,
        }

    def bed(self, n: int | None = None):
        from packbed.bed import Bed

        n = self.n if n is None else n
        full = self.run.bed()
        return Bed(column_diameter=full.column_diameter, kind_table=full.kind_table, kinds=full.kinds[:n].copy(),
                   centres=full.centres[:n].copy(), quats=full.quats[:n].copy(), status=full.status[:n].copy(),
                   meta=full.meta)

    def geometry(self, n: int | None = None):
        from packbed.geometry import BedGeometry

        n = self.n if n is None else n
        return self.run.geometry if n == self.n else BedGeometry.from_bed(self.bed(n), self.run.shapes)


class Filler:
    """Runs fills and keeps them for the rest of the benchmark, so sections that need the same bed share it."""

    def __init__(self, plugins: Any, log: Callable[[str], None]):
        self.plugins, self.log = plugins, log
        self.cache: dict[str, Fill] = {}

    @staticmethod
    def key(data: dict[str, Any]) -> str:
        return json.dumps({k: v for k, v in data.items() if k not in ("analysers", "name")}, sort_keys=True, default=str)

    def fill(self, data: dict[str, Any], *, reuse: bool = True) -> Fill:
        from packbed.engine import Run

        key = self.key(data)
        if reuse and key in self.cache:
            return self.cache[key]
        pipeline = build(data, self.plugins)
        wall, cpu, split, = [], [], []
        t0, c0 = time.perf_counter(), time.process_time()
        run = Run(pipeline, self.plugins)
        init = time.perf_counter() - t0

        def progress(r):
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            split.append(tuple(r.timings[k] for k in ("spawn", "free_fall", "contact", "freeze")))

        run.fill(progress=progress)
        records = run.state.records
        result = Fill(
            data=data, run=run, init=init, wall=np.array(wall), cpu=np.array(cpu), split=np.array(split).reshape(-1, 4),
            steps=np.array([sum(s["steps"] for s in r["stages"]) for r in records], dtype=float),
            jumped=np.array([sum(s["free_fall_steps"] for s in r["stages"]) for r in records], dtype=float),
            status=np.array([r["status"] for r in records]), z=np.array([r["z"] for r in records]),
        )
        s = result.summary()
        self.log(f"    fill {data['name']} seed {data.get('seed')}: {s['elements']} elements, {s['wall']:.1f} s wall, "
                 f"{1e3 * s['per_element']:.2f} ms/element")
        self.cache[key] = result
        return result


def analyse(filler: Filler, fill: Fill, analysers: list[Any], n: int | None = None) -> tuple[dict, dict]:
    """Run ``analysers`` (pipeline entries) on the first ``n`` elements; returns (results by analyser, seconds)."""
    from packbed.analyser import AnalysisContext
    from packbed.analysis import run_analysers

    pipeline = build({**fill.data, "analysers": analysers}, filler.plugins)
    n = fill.n if n is None else n
    context = AnalysisContext(bed=fill.bed(n), geometry=fill.geometry(n),
                              fill_height=pipeline.stop["fill_height"] or 0.0, seed=pipeline.seed)
    results, seconds = run_analysers(pipeline.analysers, context)
    by_name = {}
    for key, result in results.items():
        by_name.setdefault(result["analyser"], result)
    return by_name, seconds


def overlap_entry(scale: Scale) -> dict[str, Any]:
    return {"analyser": "overlap", "points": scale.overlap_points}


def radial_entry(scale: Scale) -> dict[str, Any]:
    entry: dict[str, Any] = {"analyser": "radial", "stderr": scale.radial_stderr}
    if scale.radial_window:
        entry.update(z_min=scale.radial_window[0], z_max=scale.radial_window[1], height=None)
    return entry


def geometric_entry(elements: int | None, scale: Scale) -> Any:
    """The global porosity at the fill height, or at ``porosity_h`` for a fill stopped by its element count."""
    return {"analyser": "geometric", "h_report": scale.porosity_h} if elements is not None and scale.porosity_h else "geometric"


def global_entry(scale: Scale) -> dict[str, Any]:
    """SPEC section 5's global value: Monte Carlo over the full cross-section, a fixed height range inside the bed.

    Fixed, not the analyser's default (bed height minus 2 Dp), so that every bed of the
    comparison is sampled over the same volume.
    """
    z_min, z_max = scale.global_window
    return {"analyser": "montecarlo", "points": scale.montecarlo_points, "z_min": z_min, "z_max": z_max}


def stop_label(fill_height: float | None, elements: int | None) -> str:
    return f"{elements:,} elements" if elements is not None else f"{fill_height or 20.0:g} Dp"


def case_analysers(data: dict[str, Any], scale: Scale) -> list[Any]:
    """The case file's own analysers, with the overlap grid (750,000 points per element by default) reduced."""
    out = []
    for entry in data.get("analysers") or []:
        name = entry if isinstance(entry, str) else entry.get("analyser")
        given = {} if isinstance(entry, str) else dict(entry)
        if name == "overlap":
            given.update(analyser="overlap", points=scale.overlap_points)
        elif name == "montecarlo":
            given.update(analyser="montecarlo", points=min(given.get("points", 10**9), scale.montecarlo_points))
        elif name == "radial":
            given.update(radial_entry(scale))
        out.append(given or name)
    return out


# --------------------------------------------------------------------------------------------
# Sections. Each returns a JSON-ready dict.
# --------------------------------------------------------------------------------------------


def available_presets(plugins: Any) -> dict[str, str | None]:
    """Preset name -> None when this packbed builds it, else the reason it cannot."""
    out: dict[str, str | None] = {}
    known = packbed_presets()
    for name in PRESETS:
        wanted = PRESETS[name].get("settle", {}).get("preset")
        if wanted is not None and wanted not in known:
            out[name] = f"this packbed has no settle.preset '{wanted}' (it has: {', '.join(known)})"
            continue
        try:
            build(case_data("c1", name, max_elements=1), plugins)
            out[name] = None
        except Unavailable as exc:
            out[name] = str(exc)
    return out


def section_cases(ctx: "Context") -> dict[str, Any]:
    s, rows = ctx.scale, []
    for case in CASES:
        for preset in (FAST, REFERENCE):
            if ctx.unavailable.get(preset):
                continue
            if preset == REFERENCE and s.case_reference_elements is not None:
                data = case_data(case, preset, max_elements=s.case_reference_elements)
            else:
                data = case_data(case, preset, fill_height=s.case_fill)
            fill = ctx.filler.fill(data)
            results, seconds = analyse(ctx.filler, fill, case_analysers(data, s))
            row = fill.summary()
            stages = [stage.get("name", "?") for stage in data.get("stages", [])]
            row.update(case=case, preset=preset, diameter=float(data["column"]["diameter"]), stages=len(stages),
                       analysis=float(sum(seconds.values())), analysis_split=seconds,
                       porosity=results.get("geometric", {}).get("porosity"),
                       stop=data["stop"], seed=data["seed"])
            rows.append(row)
            ctx.log(f"  {case} {preset}: {row['elements']} el, {1e3 * row['per_element']:.2f} ms/el, "
                    f"{row['steps_per_element']:.0f} steps/el")
    return {"rows": rows}


def profile_agreement(a: list[dict], b: list[dict]) -> dict[str, Any]:
    """Do two sets of radial profiles (one per seed) agree within their error bars?

    The error bar of each ring is the standard error of the mean over seeds (it holds the
    bed-to-bed scatter and the Monte Carlo noise). A ring agrees when the two means differ by
    less than the 95 % t-interval of the difference, with the variances pooled over both sets.
    """
    pa = np.array([r["porosity"] for r in a], dtype=float)
    pb = np.array([r["porosity"] for r in b], dtype=float)
    n_a, n_b = len(pa), len(pb)
    dof = n_a + n_b - 2
    pooled = ((n_a - 1) * pa.var(axis=0, ddof=1) + (n_b - 1) * pb.var(axis=0, ddof=1)) / dof
    # a ring that is void in every bed has no scatter; the Monte Carlo error floors the bar
    mc = np.array([r["stderr"] for r in a + b], dtype=float)
    floor = (mc**2).mean(axis=0)
    sigma = np.sqrt(np.maximum(pooled, floor) * (1.0 / n_a + 1.0 / n_b))
    diff = pa.mean(axis=0) - pb.mean(axis=0)
    bound = t975(dof) * sigma
    inside = np.abs(diff) <= bound
    return {
        "xi": a[0]["xi"], "mean_a": pa.mean(axis=0).tolist(), "mean_b": pb.mean(axis=0).tolist(),
        "se_a": (pa.std(axis=0, ddof=1) / math.sqrt(n_a)).tolist(), "se_b": (pb.std(axis=0, ddof=1) / math.sqrt(n_b)).tolist(),
        "diff": diff.tolist(), "bound": bound.tolist(), "rings": int(len(diff)),
        "rings_inside": int(inside.sum()), "share_inside": float(inside.mean()),
        "max_abs_diff": float(np.abs(diff).max()), "dof": dof,
    }


def section_equivalence(ctx: "Context") -> dict[str, Any]:
    s = ctx.scale
    base_seed = int(load_case(s.equivalence_case)["seed"])
    seeds = [base_seed + k for k in range(s.seeds)]
    per: dict[str, list[dict]] = {}
    for preset in (FAST, REFERENCE):
        if ctx.unavailable.get(preset):
            return {"skipped": ctx.unavailable[preset]}
        per[preset] = []
        for seed in seeds:
            data = case_data(s.equivalence_case, preset, fill_height=s.equivalence_fill,
                             max_elements=s.equivalence_elements, seed=seed)
            fill = ctx.filler.fill(data)
            results, seconds = analyse(ctx.filler, fill, [geometric_entry(s.equivalence_elements, s), radial_entry(s),
                                                          overlap_entry(s), global_entry(s)])
            per[preset].append({
                "seed": seed, **fill.summary(), "porosity": results["geometric"]["porosity"],
                "h": results["geometric"]["h"], "mc_porosity": results["montecarlo"]["porosity"],
                "mc_stderr": results["montecarlo"]["stderr"], "mc_window": s.global_window,
                "overlap_mean": results["overlap"]["mean"],
                "overlap_max": results["overlap"]["max"], "radial": results["radial"],
            })
            ctx.log(f"  {preset} seed {seed}: eps {results['geometric']['porosity']:.4f}, "
                    f"MC eps {results['montecarlo']['porosity']:.4f}, "
                    f"overlap mean {results['overlap']['mean']:.5f}")
    fast, ref = per[FAST], per[REFERENCE]
    eps_f = np.array([r["porosity"] for r in fast])
    eps_r = np.array([r["porosity"] for r in ref])
    mc_f = np.array([r["mc_porosity"] for r in fast])
    mc_r = np.array([r["mc_porosity"] for r in ref])
    ov_f = np.array([r["overlap_mean"] for r in fast])
    ov_r = np.array([r["overlap_mean"] for r in ref])
    radial_ok = all(r["radial"].get("porosity") is not None for r in fast + ref)
    profile = profile_agreement([r["radial"] for r in fast], [r["radial"] for r in ref]) if radial_ok else None
    speed = np.median([r["per_element"] for r in ref]) / np.median([r["per_element"] for r in fast])
    return {
        "case": s.equivalence_case, "stop": stop_label(s.equivalence_fill, s.equivalence_elements), "seeds": seeds,
        "runs": {k: [{x: y for x, y in r.items() if x != "radial"} for r in v] for k, v in per.items()},
        "porosity": {"fast": eps_f.mean(), "published": eps_r.mean(), "diff": float(abs(eps_f.mean() - eps_r.mean())),
                     "sd_fast": float(eps_f.std(ddof=1)), "sd_published": float(eps_r.std(ddof=1))},
        "global": {"fast": mc_f.mean(), "published": mc_r.mean(), "diff": float(abs(mc_f.mean() - mc_r.mean())),
                   "sd_fast": float(mc_f.std(ddof=1)), "sd_published": float(mc_r.std(ddof=1)),
                   "window": list(s.global_window)},
        "overlap": {"fast": ov_f.mean(), "published": ov_r.mean(),
                    "relative_diff": float(abs(ov_f.mean() - ov_r.mean()) / ov_r.mean()) if ov_r.mean() > 0 else None},
        "profile": profile, "speedup": float(speed),
    }


def timed_repeats(ctx: "Context", datas: list[dict[str, Any]], repeats: list[int], fresh: bool = False) -> list[list[Fill]]:
    """Fill each of ``datas`` ``repeats[i]`` times, interleaved (round r runs every row once), so that a
    change in the machine's load hits all rows alike. A fill is deterministic: a repeat that gives a
    different bed is an error, not noise. ``fresh``: time every repeat here, reuse no earlier fill."""
    fills: list[list[Fill]] = [[] for _ in datas]
    for r in range(max(repeats)):
        for i, data in enumerate(datas):
            if r < repeats[i]:
                fill = ctx.filler.fill(data, reuse=r == 0 and not fresh)
                if fills[i] and not np.array_equal(fill.z, fills[i][0].z):
                    raise RuntimeError(f"{data['name']}: a repeat of the same fill gave a different bed")
                fills[i].append(fill)
    return fills


def median_summary(fills: list[Fill]) -> dict[str, Any]:
    """The first fill's summary with the per-element times replaced by their medians over the repeats."""
    out = fills[0].summary()
    summaries = [f.summary() for f in fills]
    for key in ("wall", "cpu", "per_element", "cpu_per_element", "spawn", "free_fall", "contact", "freeze"):
        out[key] = float(np.median([x[key] for x in summaries]))
    out["repeats"] = len(fills)
    return out


def section_trade(ctx: "Context") -> dict[str, Any]:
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


def window_cost(fill: Fill, lo: int, hi: int) -> tuple[float, float, float]:
    """Seconds per element over elements lo+1..hi (wall, CPU, and the median of per-element seconds)."""
    hi = min(hi, fill.n)
    wall = (fill.wall[hi - 1] - fill.wall[lo - 1]) / (hi - lo)
    cpu = (fill.cpu[hi - 1] - fill.cpu[lo - 1]) / (hi - lo)
    median = float(np.median(np.diff(fill.wall)[lo - 1: hi - 1]))
    return float(wall), float(cpu), median


def section_growth(ctx: "Context") -> dict[str, Any]:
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


def section_pybullet(ctx: "Context") -> dict[str, Any]:
    s = ctx.scale
    try:
        import pybullet  # noqa: F401
    except ImportError:
        return {"skipped": "pybullet is not installed (pip install 'packbed[bench]')"}
    import pybullet_fill as pb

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


def _bullet_bed(bullet, diameter: float, ctx: "Context"):
    from packbed.bed import Bed

    shape = {"shape": "cylinder", "diameter": 1.0, "height": 1.0}
    return Bed(column_diameter=diameter, kind_table=[shape], kinds=np.zeros(bullet.elements, np.int64),
               centres=bullet.centres, quats=bullet.quats, status=np.zeros(bullet.elements, np.int8),
               meta={"pipeline": "pybullet"})


def _overlap_of_bed(ctx: "Context", bed) -> dict[str, Any]:
    from packbed.analyser import AnalysisContext
    from packbed.geometry import BedGeometry

    shapes = bed.shapes(ctx.plugins)
    analyser = ctx.plugins.analysers.get("overlap")(points=ctx.scale.overlap_points)
    context = AnalysisContext(bed=bed, geometry=BedGeometry.from_bed(bed, shapes), fill_height=0.0, seed=1)
    result = analyser.analyse(context)
    return {"overlap_mean": result["mean"], "overlap_max": result["max"]}


def _packbed_command() -> list[str]:
    exe = Path(sys.executable).with_name("packbed")
    return [str(exe)] if exe.exists() else [shutil.which("packbed") or "packbed"]


def section_startup(ctx: "Context") -> dict[str, Any]:
    s = ctx.scale
    config = ROOT / "configs" / "quickstart.yaml"

    def once(cache_dir: Path, out: Path) -> tuple[float, float]:
        env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_dir)}
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        done = subprocess.run([*_packbed_command(), "run", str(config), "--out", str(out), "--quiet", "--force"],
                              env=env, capture_output=True, text=True)
        seconds = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if done.returncode != 0:
            raise RuntimeError(f"packbed run failed ({done.returncode}): {done.stderr.strip()[-400:]}")
        return seconds, (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)

    cold, warm, cold_cpu, warm_cpu = [], [], [], []
    with tempfile.TemporaryDirectory(prefix="packbed-bench-") as tmp:
        tmp = Path(tmp)
        for k in range(s.startup_repeats):
            wall, cpu = once(tmp / f"cold{k}", tmp / "out")  # a fresh, empty cache: every kernel compiles
            cold.append(wall)
            cold_cpu.append(cpu)
            ctx.log(f"  cold {k + 1}: {wall:.2f} s ({cpu:.2f} s CPU)")
        warm_cache = tmp / "cold0"  # filled by the first cold run
        for k in range(s.startup_repeats):
            wall, cpu = once(warm_cache, tmp / "out")
            warm.append(wall)
            warm_cpu.append(cpu)
            ctx.log(f"  warm {k + 1}: {wall:.2f} s ({cpu:.2f} s CPU)")
    return {"cold": cold, "warm": warm, "cold_median": float(np.median(cold)), "warm_median": float(np.median(warm)),
            "cold_cpu": cold_cpu, "warm_cpu": warm_cpu, "cold_cpu_median": float(np.median(cold_cpu)),
            "warm_cpu_median": float(np.median(warm_cpu)),
            "command": f"packbed run {config.relative_to(ROOT)} --out <tmp> --quiet --force"}


def section_throughput(ctx: "Context") -> dict[str, Any]:
    from packbed.bed import Bed
    from packbed.geometry import BedGeometry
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


# --------------------------------------------------------------------------------------------
# Targets: one row per promise of the issue
# --------------------------------------------------------------------------------------------


def _fmt(x: Any, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    if isinstance(x, (int, np.integer)):
        return f"{x:,}"
    if x != 0 and (abs(x) < 10 ** -(digits - 1) or abs(x) >= 1e5):
        return f"{x:.{digits - 1}e}"
    return f"{x:.{digits}g}" if abs(x) < 1 else f"{x:,.{max(digits - int(math.log10(abs(x))) - 1, 0)}f}"


def _status(ok: bool | None, scaled: str = "") -> str:
    if ok is None:
        return "not measured"
    text = "met" if ok else "**not met**"
    return f"{text} ({scaled} scale)" if scaled else text


def targets(res: dict[str, Any], scale: Scale) -> list[tuple[str, str, str, str]]:
    """Rows (target, measured, verdict on wall time, verdict on CPU time).

    The issue's targets are wall times; the CPU-time verdict applies the same limits to the
    process's own CPU seconds, which is what the wall time would be on cores it had alone
    (for the 2-thread point kernel: CPU seconds divided by the threads). Rows that time
    nothing carry the same verdict in both columns.
    """
    rows: list[tuple[str, str, str, str]] = []
    reduced = "" if scale.name == "full" else scale.name
    g = res.get("growth")
    small = scale.name if scale.growth_elements < 5000 else ""

    def both(ok: bool | None, scaled: str = "") -> tuple[str, str]:
        return _status(ok, scaled), _status(ok, scaled)

    if g:
        rows.append(("C6 (fast preset) fill to 20 Dp ≤ 60 s wall, warm start",
                     f"{_fmt(g['c6_wall'])} s wall ({_fmt(g['c6_cpu'])} s CPU), {g['runs'][0]['c6_elements']:,} elements, "
                     f"median of {len(g['runs'])} seed(s)" + ("" if g["c6_reached"] else "; 20 Dp not reached"),
                     _status(g["c6_reached"] and g["c6_wall"] <= 60.0, small),
                     _status(g["c6_reached"] and g["c6_cpu"] <= 60.0, small)))
    e = res.get("equivalence")
    if e and "skipped" not in e:
        label = f"{e['case'].upper()}, {e['stop']}, seeds {', '.join(map(str, e['seeds']))}"
        gl, ge = e["global"], e["porosity"]
        rows.append((f"fast = published beds: global porosity within 0.005 ({label})",
                     f"Monte Carlo (SPEC §5: full cross-section, z {gl['window'][0]:g}–{gl['window'][1]:g} Dp): "
                     f"∣Δε∣ = {_fmt(gl['diff'])} (ε {_fmt(gl['fast'], 4)} vs {_fmt(gl['published'], 4)}; seed sd "
                     f"{_fmt(gl['sd_fast'], 2)} / {_fmt(gl['sd_published'], 2)}). Geometric ε at {e['runs'][FAST][0]['h']:g} Dp, "
                     f"the rough top included: ∣Δε∣ = {_fmt(ge['diff'])} ({_fmt(ge['fast'], 4)} vs "
                     f"{_fmt(ge['published'], 4)}; seed sd {_fmt(ge['sd_fast'], 2)} / {_fmt(ge['sd_published'], 2)})",
                     *both(gl["diff"] <= 0.005, reduced)))
        rel = e["overlap"]["relative_diff"]
        rows.append(("fast = published beds: mean overlap within 10 %",
                     f"{_fmt(100 * rel if rel is not None else None)} % apart ({_fmt(100 * e['overlap']['fast'])} vs "
                     f"{_fmt(100 * e['overlap']['published'])} % Dp)", *both(rel is not None and rel <= 0.10, reduced)))
        p = e["profile"]
        rows.append(("fast = published beds: radial profile within its error bars",
                     f"{p['rings_inside']}/{p['rings']} rings inside the 95 % bars (needed ≥ 90 %), "
                     f"max ∣Δε∣ {_fmt(p['max_abs_diff'])}" if p else "no radial profile",
                     *both(p is not None and p["share_inside"] >= 0.90, reduced)))
    c = res.get("cases")
    if c:
        ref = [r for r in c["rows"] if r["preset"] == REFERENCE and r["case"] == "c6"]
        fast = [r for r in c["rows"] if r["preset"] == FAST and r["case"] == "c6"]
        if ref and fast:
            part = f"first {ref[0]['elements']} elements" if scale.case_reference_elements else f"{ref[0]['elements']:,} elements"
            rows.append(("published fixed-step preset available, its speed reported",
                         f"C6 published {_fmt(1e3 * ref[0]['per_element'])} ms/element ({part}), fast "
                         f"{_fmt(1e3 * fast[0]['per_element'])} ms/element", "met", "met"))
    pb = res.get("pybullet")
    if pb and "skipped" not in pb:
        by = {r["engine"]: r for r in pb["rows"]}
        fast = by.get(f"packbed {FAST}", {})
        ref = by.get(f"packbed {REFERENCE}", {})
        rows.append((f"≥ 5× faster than PyBullet per element (Dc = {pb['diameter']:g}, {pb['elements']:,} elements)",
                     f"fast {_fmt(fast.get('speedup'))}× (CPU {_fmt(fast.get('cpu_speedup'))}×); published "
                     f"{_fmt(ref.get('speedup'))}× (CPU {_fmt(ref.get('cpu_speedup'))}×)",
                     _status(fast.get("speedup", 0) >= 5.0, reduced), _status(fast.get("cpu_speedup", 0) >= 5.0, reduced)))
    elif pb:
        rows.append(("≥ 5× faster than PyBullet per element", pb["skipped"], "not measured", "not measured"))
    if g:
        r0 = g["runs"][0]
        rows.append((f"cost per element flat: elements {r0['late'][0]:,}–{r0['late'][1]:,} ≤ 1.2× elements "
                     f"{r0['early'][0]}–{r0['early'][1]}",
                     f"{_fmt(g['ratio_wall'])}× wall, {_fmt(g['ratio_cpu'])}× CPU (C6 fast, {r0['elements']:,} elements, "
                     f"median of {len(g['runs'])} seed(s))",
                     _status(g["ratio_wall"] <= 1.2, small), _status(g["ratio_cpu"] <= 1.2, small)))
    st = res.get("startup")
    if st:
        rows.append(("start-up, warm cache ≤ 3 s", f"{_fmt(st['warm_median'])} s wall, {_fmt(st['warm_cpu_median'])} s "
                     f"CPU (median of {len(st['warm'])})",
                     _status(st["warm_median"] <= 3.0), _status(st["warm_cpu_median"] <= 3.0)))
        rows.append(("start-up, cold (kernels compiled) ≤ 30 s", f"{_fmt(st['cold_median'])} s wall, "
                     f"{_fmt(st['cold_cpu_median'])} s CPU (median of {len(st['cold'])})",
                     _status(st["cold_median"] <= 30.0), _status(st["cold_cpu_median"] <= 30.0)))
    t = res.get("throughput")
    if t:
        cores_alone = t["cpu_rate"] * t["threads"]
        rows.append((f"Monte Carlo point tests ≥ 5 M/s ({t['elements']:,}-element bed)",
                     f"{_fmt(t['rate'] / 1e6)} M/s wall ({t['threads']} threads, median of {len(t['times'])}); "
                     f"{_fmt(t['cpu_rate'] / 1e6)} M per CPU second, so ≤ {_fmt(cores_alone / 1e6)} M/s on "
                     f"{t['threads']} free cores", _status(t["rate"] >= 5e6), _status(cores_alone >= 5e6)))
    tr = res.get("trade")
    if tr:
        tier1 = next((r for r in tr["rows"] if r["preset"] == TIER1), None)
        if tier1 and "per_element" in tier1:
            accurate = tier1["overlap_mean"] <= 0.01 and tier1["overlap_max"] <= 0.03
            rows.append((f"tier 1 ('{TIER1}'): mean overlap ≤ 1 % Dp, max ≤ 3 %, ≤ 1.5× the 750-marker time",
                         f"mean {_fmt(100 * tier1['overlap_mean'])} %, max {_fmt(100 * tier1['overlap_max'])} %, "
                         f"{_fmt(tier1['time_ratio'])}× time ({_fmt(tier1['cpu_ratio'])}× CPU)",
                         _status(accurate and tier1["time_ratio"] <= 1.5, reduced),
                         _status(accurate and tier1["cpu_ratio"] <= 1.5, reduced)))
        elif tier1:
            rows.append((f"tier 1 ('{TIER1}')", tier1["unavailable"], "**not met** (not available)", "–"))
        pb_rows = {r["engine"]: r for r in pb["rows"]} if pb and "skipped" not in pb else {}
        for name in TIER2:
            tier2 = next((r for r in tr["rows"] if r["preset"] == name), None)
            if tier2 is None:
                continue
            kind = "the issue's exact contact model" if name == "exact" else "a marker preset, not an exact contact model"
            if "per_element" not in tier2:
                rows.append((f"tier 2 ('{name}', {kind}): mean overlap ≤ 0.1 %, max ≤ 1 %, ≥ 5× faster than PyBullet",
                             tier2["unavailable"], "**not met** (not available)", "–"))
                continue
            versus = pb_rows.get(f"packbed {name}", {})
            accurate = tier2["overlap_mean"] <= 0.001 and tier2["overlap_max"] <= 0.01
            rows.append((f"tier 2 ('{name}', {kind}): mean overlap ≤ 0.1 %, max ≤ 1 %, ≥ 5× faster than PyBullet",
                         f"mean {_fmt(100 * tier2['overlap_mean'])} %, max {_fmt(100 * tier2['overlap_max'])} %, "
                         f"{_fmt(versus.get('speedup'))}× PyBullet (CPU {_fmt(versus.get('cpu_speedup'))}×)",
                         _status(accurate and versus.get("speedup", 0) >= 5.0, reduced),
                         _status(accurate and versus.get("cpu_speedup", 0) >= 5.0, reduced)))
    return rows


# --------------------------------------------------------------------------------------------
# Plots and the page
# --------------------------------------------------------------------------------------------


def _figure(width: float, height: float, panels: int = 1):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    return fig, [fig.add_subplot(1, panels, k + 1) for k in range(panels)]


def plot_front(res: dict[str, Any], path: Path) -> bool:
    tr = res.get("trade")
    if not tr:
        return False
    fig, (ax_mean, ax_max) = _figure(11, 4.2, 2)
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
    pb = res.get("pybullet")
    if pb and "skipped" not in pb:
        bullet = pb["rows"][0]
        for ax, key in ((ax_mean, "overlap_mean"), (ax_max, "overlap_max")):
            ax.plot([1e3 * bullet["cpu_per_element"]], [max(100 * bullet[key], 1e-4)], "k*", markersize=11,
                    label=f"PyBullet (C1 column, {pb['elements']} elements)")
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
    fig.savefig(path, dpi=120)
    return True


def plot_growth(res: dict[str, Any], path: Path) -> bool:
    g, c = res.get("growth"), res.get("cases")
    if not g and not c:
        return False
    fig, (ax_n, ax_d) = _figure(11, 4.2, 2)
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
    fig.savefig(path, dpi=120)
    return True


def _table(header: list[str], rows: list[list[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    lines += ["| " + " | ".join(x if isinstance(x, str) else _fmt(x) for x in row) + " |" for row in rows]
    return "\n".join(lines)


def write_page(res: dict[str, Any], scale: Scale, out: Path, command: str) -> None:
    meta = res["meta"]
    sources = meta.get("sources", {})
    multi = len({v["command"] for v in sources.values()}) > 1
    if multi:
        # several runs (they take hours at full scale): say which run measured which section
        rows = [[name, f"`{v['command']}`", v["date"], v["commit"], v["seconds"], f"{v['load_before']} → {v['load_after']}"]
                for name, v in sources.items()]
        parts = ["# Performance\n\nThis page joins the results of several benchmark runs (`benchmarks/run.py "
                 "--merge`); each section comes from the run below. Regenerate a section with its command, or all "
                 "of them in one run (hours at full scale) with:\n\n"
                 f"    python benchmarks/run.py --{scale.name}\n\n"
                 + _table(["section", "command", "date", "git", "seconds", "load average (1 min / 5 / 15)"], rows) + "\n"]
    else:
        parts = [f"# Performance\n\nGenerated by `{command}` on {meta['date']} (packbed {meta['version']}, git "
                 f"{meta['commit']}). Regenerate with the same command; `--full` gives the real figures:\n\n"
                 f"    /work/venv/bin/python benchmarks/run.py --full\n"]
    if scale.name != "full":
        full_size = ("the C6, cost-growth, start-up and throughput rows are measured at full size even here"
                     if scale.growth_elements >= 5000 else "no row is measured at full size")
        parts.append(f"**This page is from a `--{scale.name}` run**: small fills (see each section) so that it "
                     f"finishes in minutes. Rows marked *{scale.name} scale* are measured on smaller beds than the "
                     f"issue names and are no proof for the full size; {full_size}.\n")
    if not multi:
        parts.append(f"Machine: {meta['machine']}, {meta['cores']} cores shared with other jobs (load average "
                     f"{meta['load_before']} before, {meta['load_after']} after); Python {meta['python']}, numba "
                     f"{meta['numba']}. Benchmark wall time: {meta['seconds']:.0f} s "
                     f"({', '.join(f'{k} {v:.0f} s' for k, v in meta['section_seconds'].items())}).\n")
    else:
        parts.append(f"Machine: {meta['machine']}, {meta['cores']} cores shared with other jobs (the runs above "
                     f"overlapped: load averages in the table); Python {meta['python']}, numba {meta['numba']}.\n")
    loads = [meta["load_before"], meta["load_after"]] + [v[k] for v in sources.values() for k in ("load_before", "load_after")]
    busy = any(float(x.split(" / ")[0]) > 0.5 * (meta["cores"] or 1) for x in loads)
    if busy:
        parts.append("**The machine was busy during this run** (load averages above): other jobs took cores, so "
                     "wall times here are longer than on an idle machine and noisier from row to row. CPU times "
                     "(the process's own) are the steadier measure of packbed's cost.\n")
    parts.append("Every fill runs after a warm-up (kernels compiled and loaded), in the benchmark's own process. "
                 "CPU seconds are the process's own (all threads), reported beside wall seconds because the cores are "
                 f"shared. Overlaps use the `overlap` analyser with **{scale.overlap_points:,} surface points per element** "
                 "(the study: 750,000), so maxima may read slightly low.\n")
    parts.append("## Targets (issue 4)\n\nThe status is the issue's verdict, on wall time. The last column applies "
                 "the same limits to CPU time (what the wall time would be had the process its cores alone); where "
                 "they differ, the machine's load decided.\n\n"
                 + _table(["target", "measured", "status (wall)", "on CPU time"], [list(r) for r in targets(res, scale)]))
    parts.append("## Presets\n\n" + _table(["preset", "what", "available here"],
                                         [[k, v["about"], "yes" if not meta["unavailable"].get(k) else f"no: {meta['unavailable'][k]}"]
                                          for k, v in PRESETS.items()]))
    c = res.get("cases")
    if c:
        head = ["case", "Dc", "preset", "elements", "wall s", "ms/el", "CPU ms/el", "spawn", "free fall", "contact",
                "freeze", "analysis", "steps/el", "jumped/el", "capped", "ε geom."]
        rows = [[r["case"].upper(), r["diameter"], r["preset"], r["elements"], r["wall"], 1e3 * r["per_element"],
                 1e3 * r["cpu_per_element"], r["spawn"], r["free_fall"], r["contact"], r["freeze"], r["analysis"],
                 r["steps_per_element"], r["jumped_per_element"], r["step_capped"], r["porosity"]] for r in c["rows"]]
        stop = (f"fast preset filled to {scale.case_fill:g} Dp" if scale.case_fill else "filled to the case files' 20 Dp")
        ref = (f"; published preset stopped after {scale.case_reference_elements} elements (its first elements, on the base)"
               if scale.case_reference_elements else "")
        parts.append(f"## C1–C6: where the time goes\n\nCase files `configs/paper/c1..c6.yaml`, {stop}{ref}. "
                     "Split columns are seconds (spawn, free fall, contact stepping, freeze; analysis: the case "
                     "file's analysers with the reduced overlap grid). steps/el: stepped steps per element over all "
                     "stages; jumped/el: free-fall steps replaced by one jump.\n\n" + _table(head, rows))
    e = res.get("equivalence")
    if e and "skipped" not in e:
        head = ["preset", "seed", "elements", "ms/el", "CPU ms/el", "ε geom.", "ε MC", "± MC", "mean overlap % Dp",
                "max overlap % Dp", "steps/el", "capped"]
        rows = [[k, r["seed"], r["elements"], 1e3 * r["per_element"], 1e3 * r["cpu_per_element"], r["porosity"],
                 r["mc_porosity"], r["mc_stderr"], 100 * r["overlap_mean"], 100 * r["overlap_max"],
                 r["steps_per_element"], r["step_capped"]] for k, v in e["runs"].items() for r in v]
        text = (f"## Fast against published: the same beds?\n\n{e['case'].upper()} filled to {e['stop']} "
                f"with seeds {', '.join(map(str, e['seeds']))}, both presets. The published preset is "
                f"{e['speedup']:.1f}× slower per element here. ε geom.: the geometric analyser at h = "
                f"{e['runs'][FAST][0]['h']:g} Dp. ε MC: the global value of SPEC section 5, Monte Carlo over the full "
                f"cross-section for z {e['global']['window'][0]:g}–{e['global']['window'][1]:g} Dp, with its standard "
                "error; it leaves out the base layer and the rough top, which make ε at the fill height swing from "
                "seed to seed (the first centre to reach the fill height ends the run).\n\n" + _table(head, rows))
        p = e["profile"]
        if p:
            text += (f"\n\nRadial profile: {p['rings_inside']} of {p['rings']} rings agree within the 95 % interval of "
                     f"the difference (t with {p['dof']} degrees of freedom on the pooled seed-to-seed variance); "
                     f"largest ∣Δε∣ {p['max_abs_diff']:.4f}.")
        parts.append(text)
    tr = res.get("trade")
    if tr:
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
        parts.append(f"## The trade: markers and presets against time and accuracy\n\n{tr['case'].upper()} (seed "
                     f"{tr['seed']}) filled to {tr['stop']} for every row; × time and × CPU are against "
                     f"the fast preset at 750 markers. Times are medians over the repeats, run interleaved (round r fills every "
                     f"row once); a repeat must give the same bed, bit for bit.\n\n" + _table(head, rows)
                     + "\n\n![speed-accuracy front](performance_front.png)")
    g = res.get("growth")
    if g:
        head = ["seed", "elements", "early ms/el", "late ms/el", "late/early wall", "late/early CPU", "late/early median",
                "C6 elements to 20 Dp", "C6 wall s", "C6 CPU s"]
        rows = [[r["seed"], r["elements"], 1e3 * r["early_wall"], 1e3 * r["late_wall"], r["ratio_wall"], r["ratio_cpu"],
                 r["ratio_median"], r["c6_elements"], r["c6_wall"], r["c6_cpu"]] for r in g["runs"]]
        r0 = g["runs"][0]
        parts.append(f"## Cost against bed size\n\nC6 (fast preset) filled to {r0['elements']:,} elements; early = "
                     f"elements {r0['early'][0]}–{r0['early'][1]}, late = {r0['late'][0]}–{r0['late'][1]}. The same "
                     f"fill gives the C6 bed at {g['c6_height']:g} Dp: the wall time is read at the element whose "
                     "centre first reaches the fill height, where `stop.fill_height` ends a C6 run (set-up included, "
                     "analysis not).\n\n" + _table(head, rows) + "\n\n![cost against bed size](performance_growth.png)")
    pb = res.get("pybullet")
    if pb and "skipped" not in pb:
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
        parts.append(f"## Against a general physics engine\n\nDc = {pb['diameter']:g}, filled to {pb['fill_height']:g} Dp. "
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
                     f"max {100 * b['bullet_penetration_max']:.3f} % Dp).\n\n" + _table(head, rows))
    st = res.get("startup")
    if st:
        parts.append(f"## Start-up\n\n`{st['command']}` in a fresh process. Cold: `NUMBA_CACHE_DIR` set to a new "
                     f"empty directory, so every kernel compiles; warm: the cache the first cold run filled. Seconds: "
                     f"cold {', '.join(f'{x:.2f}' for x in st['cold'])} (median {st['cold_median']:.2f}; CPU "
                     f"{', '.join(f'{x:.2f}' for x in st['cold_cpu'])}); warm {', '.join(f'{x:.2f}' for x in st['warm'])} "
                     f"(median {st['warm_median']:.2f}; CPU {', '.join(f'{x:.2f}' for x in st['warm_cpu'])}).")
    t = res.get("throughput")
    if t:
        parts.append(f"## Analyser throughput\n\n`packbed.kernels.points.depths` on {t['points']:,} random points "
                     f"uniform in the column up to the highest centre ({t['height']:.1f} Dp), against {t['source']} "
                     f"({t['elements']:,} elements), {t['threads']} numba threads, after a warm-up call. Seconds: "
                     f"{', '.join(f'{x:.3f}' for x in t['times'])}; median rate **{t['rate'] / 1e6:.2f} M points/s** "
                     f"(CPU seconds {', '.join(f'{x:.3f}' for x in t['cpu'])}: {t['cpu_rate'] / 1e6:.2f} M points per "
                     f"CPU second, all threads together). Diagnostic: the same points sorted by grid cell run at "
                     f"{t['sorted_rate'] / 1e6:.2f} M points/s (median of {len(t['sorted_times'])}). Void fraction of the "
                     f"sampled volume: {t['void_fraction']:.4f}.")
    out.parent.mkdir(parents=True, exist_ok=True)
    from packbed.bed import atomic_write_text

    atomic_write_text(out, "\n\n".join(parts) + "\n")


# --------------------------------------------------------------------------------------------
# Driver
# --------------------------------------------------------------------------------------------


@dataclass
class Context:
    scale: Scale
    plugins: Any
    filler: Filler
    unavailable: dict[str, str | None]
    log: Callable[[str], None]
    growth_fill: Fill | None = None


def warm_up(ctx: Context) -> None:
    """Load (or compile) every kernel the timed fills use, so that no clock counts compilation."""
    for preset, why in ctx.unavailable.items():
        if why:
            continue
        for case in ("c1", "c4"):
            data = case_data(case, preset, max_elements=3)
            data["column"] = {"diameter": 3.0}
            fill = ctx.filler.fill(data, reuse=False)
            analyse(ctx.filler, fill, ["geometric", {"analyser": "montecarlo", "points": 1000, "z_min": 0.1, "z_max": 0.5},
                                       {"analyser": "overlap", "points": 1000},
                                       {"analyser": "radial", "z_min": 0.1, "z_max": 0.5, "height": None, "stderr": 0.2,
                                        "min_points_per_ring": 100, "max_points_per_ring": 200}])
    ctx.filler.cache.clear()


def _git_commit() -> str:
    try:
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True).stdout.strip()
        return head + ("+local changes" if dirty else "")
    except OSError:
        return "?"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="packbed benchmark (issue 4): speed and the speed-accuracy trade")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--quick", dest="scale", action="store_const", const="quick", help="small fills, minutes (default)")
    mode.add_argument("--full", dest="scale", action="store_const", const="full", help="the real figures, hours")
    mode.add_argument("--smoke", dest="scale", action="store_const", const="smoke", help="tiny: checks the script runs")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "performance.md", help="page to write")
    parser.add_argument("--sections", default=",".join(SECTIONS),
                        help=f"comma-separated subset of: {', '.join(SECTIONS)} (default: all)")
    parser.add_argument("--json", type=Path, default=None,
                        help="where to keep this run's results (default: benchmarks/.cache/last_<scale>.json)")
    parser.add_argument("--merge", type=Path, nargs="+", default=[], metavar="JSON",
                        help="results of earlier runs at the same scale: the page shows their sections too "
                             "(a section this run measures is this run's)")
    parser.add_argument("--merge-only", action="store_true", help="measure nothing: write the page from --merge")
    args = parser.parse_args(argv)
    scale = SCALES[args.scale or "quick"]
    if args.merge_only and not args.merge:
        parser.error("--merge-only needs --merge JSON ...")
    sections = [x.strip() for x in args.sections.split(",") if x.strip()]
    unknown = [x for x in sections if x not in SECTIONS]
    if unknown:
        parser.error(f"--sections: unknown {', '.join(unknown)}; allowed: {', '.join(SECTIONS)}")
    # growth runs before throughput, so its bed can serve the point tests
    sections = [x for x in SECTIONS if x in sections]

    def log(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    earlier = [load_results(path, scale, parser) for path in args.merge]
    if args.merge_only:
        return write_outputs(merge_results({}, earlier, args.merge), scale, args.out, log, time.perf_counter())

    import numba

    import packbed
    from packbed.manager import load_plugins

    start = time.perf_counter()
    load_before = " / ".join(f"{x:.2f}" for x in os.getloadavg())
    plugins = load_plugins()
    filler = Filler(plugins, log)
    ctx = Context(scale, plugins, filler, available_presets(plugins), log)
    for name, why in ctx.unavailable.items():
        if why:
            log(f"preset {name}: not available ({why})")
    log("warm-up ...")
    warm_up(ctx)
    results: dict[str, Any] = {}
    section_seconds: dict[str, float] = {}
    for name in sections:
        log(f"[{name}]")
        t0 = time.perf_counter()
        results[name] = globals()[f"section_{name}"](ctx)
        section_seconds[name] = time.perf_counter() - t0
        log(f"[{name}] {section_seconds[name]:.0f} s")
    command = "python benchmarks/run.py " + " ".join(
        [f"--{scale.name}"] + ([f"--sections {args.sections}"] if args.sections != ",".join(SECTIONS) else []))
    results["meta"] = {
        "command": command,
        "scale": scale.name, "date": _dt.datetime.now().strftime("%Y-%m-%d %H:%M"), "version": packbed.__version__,
        "commit": _git_commit(), "machine": f"{platform.machine()} {platform.processor() or platform.system()}",
        "cores": os.cpu_count(), "python": platform.python_version(), "numba": numba.__version__,
        "load_before": load_before, "load_after": " / ".join(f"{x:.2f}" for x in os.getloadavg()),
        "seconds": time.perf_counter() - start, "section_seconds": section_seconds, "unavailable": ctx.unavailable,
        "scale_settings": vars(scale) if hasattr(scale, "__dict__") else {},
    }
    CACHE.mkdir(exist_ok=True)
    from packbed.bed import atomic_write_text

    json_path = args.json or CACHE / f"last_{scale.name}.json"
    json_path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(json_path, json.dumps(results, indent=1, default=_json_default))
    log(f"results in {json_path}")
    return write_outputs(merge_results(results, earlier, args.merge), scale, args.out, log, start)


def write_outputs(results: dict[str, Any], scale: Scale, out: Path, log: Callable[[str], None], start: float) -> int:
    out.parent.mkdir(parents=True, exist_ok=True)
    plot_front(results, out.with_name("performance_front.png"))
    plot_growth(results, out.with_name("performance_growth.png"))
    write_page(results, scale, out, results["meta"]["command"])
    for target, figure, status, _ in targets(results, scale):
        log(f"{status:>22}  {target}: {figure}")
    log(f"wrote {out} in {time.perf_counter() - start:.0f} s")
    return 0


def load_results(path: Path, scale: Scale, parser: argparse.ArgumentParser) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        parser.error(f"--merge {path}: {exc}")
    found = data.get("meta", {}).get("scale")
    if found != scale.name:
        parser.error(f"--merge {path}: a --{found} run; this page is --{scale.name}")
    return data


def section_source(meta: dict[str, Any], name: str) -> dict[str, Any]:
    """Where one section's figures come from: the run's command, date, commit and machine load."""
    command = meta.get("command") or (f"python benchmarks/run.py --{meta['scale']} --sections "
                                      + ",".join(meta.get("section_seconds", {})))
    return {"command": command, "date": meta["date"], "commit": meta["commit"], "load_before": meta["load_before"],
            "load_after": meta["load_after"], "seconds": meta.get("section_seconds", {}).get(name)}


def _shown_path(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def merge_results(current: dict[str, Any], earlier: list[dict[str, Any]], paths: list[Path] = ()) -> dict[str, Any]:
    """One page's results from several runs: each section from the latest run that measured it."""
    merged: dict[str, Any] = {}
    sources: dict[str, Any] = {}
    for data in [*earlier, current] if current else earlier:
        meta = data["meta"]
        for name in SECTIONS:
            if name in data:
                merged[name] = data[name]
                sources[name] = meta.get("sources", {}).get(name) or section_source(meta, name)
        merged["meta"] = dict(meta)
    if paths:
        given = "--merge " + " ".join(_shown_path(p) for p in paths)
        merged["meta"]["command"] = (f"{current['meta']['command']} {given}" if current else
                                     f"python benchmarks/run.py --{merged['meta']['scale']} --merge-only {given}")
    merged["meta"]["sources"] = sources
    return merged


def _json_default(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, tuple):
        return list(x)
    return str(x)


if __name__ == "__main__":
    sys.exit(main())
