"""Fills and analyses the sections share: a case file with a preset applied, a fill timed element by
element, the analysers run on any prefix of it, and the run-wide context every section receives."""

from __future__ import annotations

import copy
import json
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from .settings import PRESETS, ROOT, Scale

class Unavailable(Exception):
    """A preset or plugin this packbed does not provide."""


def load_case(case: str) -> dict[str, Any]:
    from packbed.config.yamlio import load_yaml

    data, _ = load_yaml(ROOT / "configs" / "paper" / f"{case}.yaml")
    return data


def packbed_presets() -> dict[str, dict[str, Any]]:
    try:
        from packbed.config.presets import PRESETS as known
    except ImportError:  # the layout before packbed/config/presets.py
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
    split: np.ndarray  # (n, 3) running totals of run.timings: spawn, settle (free fall and contact), freeze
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
        split = self.split[n - 1] if n else np.zeros(3)
        return {
            "elements": n,
            "wall": float(self.wall[n - 1]) if n else 0.0,
            "cpu": float(self.cpu[n - 1]) if n else 0.0,
            "init": self.init,
            "per_element": float(self.wall[n - 1] / n) if n else float("nan"),
            "cpu_per_element": float(self.cpu[n - 1] / n) if n else float("nan"),
            "spawn": float(split[0]), "settle": float(split[1]), "freeze": float(split[2]),
            "steps_per_element": float(self.steps[:n].mean()) if n else float("nan"),
            "jumped_per_element": float(self.jumped[:n].mean()) if n else float("nan"),
            "step_capped": int(np.count_nonzero(self.status[:n] == 1)),
            "height": float(self.z[:n].max()) if n else 0.0,
        }

    def bed(self, n: int | None = None):
        from packbed.solids.bed import Bed

        n = self.n if n is None else n
        full = self.run.bed()
        return Bed(column_diameter=full.column_diameter, kind_table=full.kind_table, kinds=full.kinds[:n].copy(),
                   centres=full.centres[:n].copy(), quats=full.quats[:n].copy(), status=full.status[:n].copy(),
                   meta=full.meta, drawn_names=full.drawn_names, drawn=full.drawn[:n].copy())

    def geometry(self, n: int | None = None):
        from packbed.solids.geometry import BedGeometry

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
            split.append(tuple(r.timings[k] for k in ("spawn", "settle", "freeze")))

        run.fill(progress=progress)
        records = run.state.records
        result = Fill(
            data=data, run=run, init=init, wall=np.array(wall), cpu=np.array(cpu), split=np.array(split).reshape(-1, 3),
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
    from packbed.plugin.analyser import AnalysisContext
    from packbed.runs.analysis import run_analysers

    pipeline = build({**fill.data, "analysers": analysers}, filler.plugins)
    n = fill.n if n is None else n
    context = AnalysisContext(bed=fill.bed(n), geometry=fill.geometry(n),
                              fill_height=pipeline.stop.fill_height or 0.0, seed=pipeline.seed)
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
    for key in ("wall", "cpu", "per_element", "cpu_per_element", "spawn", "settle", "freeze"):
        out[key] = float(np.median([x[key] for x in summaries]))
    out["repeats"] = len(fills)
    return out


@dataclass
class Context:
    """What every section's ``measure`` receives: the scale, the plugins, the shared filler and a log."""

    scale: Scale
    plugins: Any
    filler: Filler
    unavailable: dict[str, str | None]
    log: Callable[[str], None]
    #: the C6 fast fill of the growth section, which the throughput section reuses as its bed
    growth_fill: Fill | None = None
    #: anything else one section leaves for a later one (keyed by the section's NAME)
    shared: dict[str, Any] = field(default_factory=dict)


def warm_up(ctx: "Context") -> None:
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
