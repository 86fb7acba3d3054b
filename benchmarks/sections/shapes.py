"""The new shape families (issue 9): the mesh cylinder against the built-in one, concave extrudates at the
step cap, and overlap and cost of every shipped shape with the fast and the exact preset."""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..fills import Context, analyse, case_data
from ..report import fmt, reduced, table, verdict
from ..settings import ROOT, Scale

NAME = "shapes"

MESHES = ROOT / "configs" / "examples" / "meshes"


@dataclass(frozen=True)
class Sizes:
    mesh_cases: tuple[str, ...]
    mesh_fill: float  # Dp: C1 and C4 filled this high (the case files' column and stages, the fast preset)
    seeds: int
    concave_diameter: float
    concave_fill: float
    zoo_diameter: float
    zoo_fill: float
    overlap_points: int
    montecarlo_points: int


SIZES = {
    "smoke": Sizes(("c1",), 1.5, 1, 4.0, 1.5, 3.0, 1.0, 2_000, 20_000),
    "quick": Sizes(("c1", "c4"), 4.0, 1, 10.0, 4.0, 4.0, 2.0, 20_000, 200_000),
    # C1 and C4 at 10 Dp, not 20: what this 2-core machine affords alongside the other sections
    "full": Sizes(("c1", "c4"), 10.0, 3, 10.0, 10.0, 6.0, 4.0, 50_000, 1_000_000),
}

MESH_CYLINDER = {"shape": "mesh", "file": str(MESHES / "cylinder.stl"), "diameter": 1.0, "grid_spacing": 0.01}
LOBED = {"trilobe": {"shape": "trilobe", "diameter": 1.0, "lobe_diameter": 0.55, "height": 2.0},
         "quadrilobe": {"shape": "quadrilobe", "diameter": 1.0, "lobe_diameter": 0.6, "height": 2.0}}
#: every shipped shape, as configs/examples has it (markers: enough for the thinnest wall, docs/stability.md)
ZOO = {
    "cylinder": {"shape": "cylinder", "markers": 750},
    "raschig_ring": {"shape": "raschig_ring", "markers": 750},
    "sphere": {"shape": "sphere", "markers": 750},
    "trilobe": {**LOBED["trilobe"], "markers": 1000},
    "quadrilobe": {**LOBED["quadrilobe"], "markers": 1000},
    "multihole_cylinder": {"shape": "multihole_cylinder", "markers": 1000},
    "star": {"shape": "star", "markers": 1000},
    "ribbed_ring": {"shape": "ribbed_ring", "markers": 2000},
    "composite": {"shape": "composite", "markers": 750, "parts": [
        {"type": "sphere", "centre": [0.0, 0.0, -0.45], "diameter": 0.6},
        {"type": "cylinder", "centre": [0.0, 0.0, 0.0], "diameter": 0.3, "height": 0.9},
        {"type": "sphere", "centre": [0.0, 0.0, 0.45], "diameter": 0.6}]},
    "mesh (bean.stl)": {"shape": "mesh", "file": str(MESHES / "bean.stl"), "diameter": 0.8, "markers": 750},
    "mesh (cylinder.stl)": {**MESH_CYLINDER, "markers": 750},
}


def interior(fill: float) -> tuple[float, float]:
    """The Monte Carlo window: clear of the base's wall layer and of the loose top."""
    return min(1.0, 0.2 * fill), fill - min(2.0, 0.4 * fill)


def _pipeline(particle: dict[str, Any], diameter: float, fill: float, preset: str, seed: int, name: str) -> dict:
    return {"name": name, "seed": seed, "column": {"diameter": diameter}, "particles": [copy.deepcopy(particle)],
            "stages": [{"name": "gravity", "forces": ["gravity"]}], "settle": {"preset": preset},
            "stop": {"fill_height": fill}, "analysers": []}


def _warm(ctx: Context, data: dict) -> None:
    """Compile the shape's kernels outside every clock: three elements in a narrow column."""
    small = {**copy.deepcopy(data), "stop": {"max_elements": 3, "fill_height": None}}
    ctx.filler.fill(small, reuse=False)


def _row(fill, results: dict, **extra: Any) -> dict[str, Any]:
    row = fill.summary()
    overlap = results.get("overlap", {})
    row.update(porosity=results.get("montecarlo", {}).get("porosity"),
               porosity_se=results.get("montecarlo", {}).get("stderr"),
               overlap_mean=overlap.get("mean"), overlap_max=overlap.get("max"), **extra)
    return row


def measure(ctx: Context) -> dict[str, Any]:
    z = SIZES[ctx.scale.name]
    out: dict[str, Any] = {"sizes": z.__dict__, "mesh": [], "concave": [], "zoo": []}
    overlap = {"analyser": "overlap", "points": z.overlap_points}

    # 1. the equilateral cylinder as a mesh file against the built-in cylinder, seed by seed, interleaved
    z_lo, z_hi = interior(z.mesh_fill)
    window = {"analyser": "montecarlo", "points": z.montecarlo_points, "z_min": z_lo, "z_max": z_hi}
    for case in z.mesh_cases:
        base = case_data(case, "fast", fill_height=z.mesh_fill)
        for label, particle in (("built-in", None), ("mesh", MESH_CYLINDER)):
            data = copy.deepcopy(base)
            if particle:
                data["particles"] = [{**particle, "markers": data["particles"][0].get("markers", 750)}]
            _warm(ctx, data)
        for seed in range(101, 101 + z.seeds):
            for label, particle in (("built-in", None), ("mesh", MESH_CYLINDER)):
                data = copy.deepcopy(base)
                data.update(seed=seed, name=f"{case}-{label}-{seed}")
                if particle:
                    data["particles"] = [{**particle, "markers": data["particles"][0].get("markers", 750)}]
                fill = ctx.filler.fill(data, reuse=False)
                results, _ = analyse(ctx.filler, fill, [window, overlap])
                out["mesh"].append(_row(fill, results, case=case, shape=label, seed=seed))
                ctx.log(f"  {case} {label} seed {seed}: eps {out['mesh'][-1]['porosity']}, "
                        f"{1e3 * fill.summary()['per_element']:.2f} ms/el")

    # 2. concave extrudates with the fast preset: elements at the step cap, creases rounded and sharp
    for name, particle in LOBED.items():
        for crease in (0.05, 0.0):
            shaped = {**particle, "crease_radius": crease, "markers": 1000}
            _warm(ctx, _pipeline(shaped, z.concave_diameter, z.concave_fill, "fast", 1, f"{name}-warm"))
            for seed in range(101, 101 + z.seeds):
                data = _pipeline(shaped, z.concave_diameter, z.concave_fill, "fast", seed, f"{name}-{crease:g}-{seed}")
                fill = ctx.filler.fill(data, reuse=False)
                out["concave"].append(_row(fill, {}, shape=name, crease_radius=crease, seed=seed))
                ctx.log(f"  {name} crease {crease:g} seed {seed}: {fill.summary()['step_capped']} capped of {fill.n}")

    # 3. every shipped shape, fast and exact: overlap and time per element
    for name, particle in ZOO.items():
        for preset in ("fast", "exact"):
            data = _pipeline(particle, z.zoo_diameter, z.zoo_fill, preset, 101, f"zoo-{preset}")
            _warm(ctx, data)
            fill = ctx.filler.fill(data, reuse=False)
            results, seconds = analyse(ctx.filler, fill, [overlap])
            out["zoo"].append(_row(fill, results, shape=name, preset=preset, analysis=float(sum(seconds.values()))))
            ctx.log(f"  {name} {preset}: overlap mean {out['zoo'][-1]['overlap_mean']}, "
                    f"{1e3 * fill.summary()['per_element']:.2f} ms/el")
    return out


def _mesh_pairs(res: dict[str, Any]) -> dict[str, dict[str, float]]:
    """Per case: built-in and mesh means over seeds, and the per-seed cost ratio's median."""
    out = {}
    for case in sorted({r["case"] for r in res["mesh"]}):
        rows = [r for r in res["mesh"] if r["case"] == case]
        get = lambda shape, key: np.array([r[key] for r in rows if r["shape"] == shape], dtype=float)  # noqa: E731
        ratio = get("mesh", "per_element") / get("built-in", "per_element")
        cpu = get("mesh", "cpu_per_element") / get("built-in", "cpu_per_element")
        out[case] = {
            "porosity_builtin": float(get("built-in", "porosity").mean()), "porosity_mesh": float(get("mesh", "porosity").mean()),
            "overlap_builtin": float(get("built-in", "overlap_mean").mean()), "overlap_mesh": float(get("mesh", "overlap_mean").mean()),
            "cost_ratio": float(np.median(ratio)), "cpu_ratio": float(np.median(cpu)), "seeds": len(ratio),
        }
    return out


def targets(res: dict[str, Any], scale: Scale) -> list[tuple[str, str, str, str]]:
    r = res[NAME]
    rows = []
    pairs = _mesh_pairs(r)
    label = reduced(scale)
    fill = r["sizes"]["mesh_fill"]
    if pairs:
        dp = {c: abs(p["porosity_mesh"] - p["porosity_builtin"]) for c, p in pairs.items()}
        do = {c: abs(p["overlap_mesh"] / p["overlap_builtin"] - 1.0) for c, p in pairs.items()}
        ok = all(v <= 0.005 for v in dp.values())
        rows.append(("mesh cylinder (STL) = built-in: interior Monte Carlo porosity within 0.005",
                     ", ".join(f"{c.upper()} {fmt(v)}" for c, v in dp.items()) + f" (fast, {fill:g} Dp, "
                     f"{next(iter(pairs.values()))['seeds']} seeds)", verdict(ok, label), verdict(ok, label)))
        ok = all(v <= 0.10 for v in do.values())
        rows.append(("mesh cylinder: mean overlap within 10 % of the built-in's",
                     ", ".join(f"{c.upper()} {fmt(100 * v)} %" for c, v in do.items()), verdict(ok, label), verdict(ok, label)))
        ok_wall = all(p["cost_ratio"] <= 2.0 for p in pairs.values())
        ok_cpu = all(p["cpu_ratio"] <= 2.0 for p in pairs.values())
        rows.append(("mesh cylinder costs at most 2x the built-in per element",
                     ", ".join(f"{c.upper()} {fmt(p['cost_ratio'])}x wall, {fmt(p['cpu_ratio'])}x CPU" for c, p in pairs.items()),
                     verdict(ok_wall, label), verdict(ok_cpu, label)))
    rounded = [x for x in r["concave"] if x["crease_radius"] > 0]
    if rounded:
        capped = {name: sum(x["step_capped"] for x in rounded if x["shape"] == name) for name in LOBED}
        ok = all(v == 0 for v in capped.values())
        sizes = r["sizes"]
        rows.append(("trilobe and quadrilobe beds (Dc = 10, 10 Dp, 3 seeds, fast): no element at the step cap",
                     ", ".join(f"{n} {v} capped of {sum(x['elements'] for x in rounded if x['shape'] == n)}"
                               for n, v in capped.items())
                     + f" (Dc {sizes['concave_diameter']:g}, {sizes['concave_fill']:g} Dp, {sizes['seeds']} seeds)",
                     verdict(ok, label), verdict(ok, label)))
    return rows


def page(res: dict[str, Any], scale: Scale) -> str:
    r = res[NAME]
    z = r["sizes"]
    parts = ["## New shapes: mesh, extrusion, composite (issue 9)"]
    pairs = _mesh_pairs(r)
    if pairs:
        head = ["case", "shape", "seed", "elements", "ms/el", "CPU ms/el", "steps/el", "capped", "ε MC interior", "± s.e.",
                "overlap mean/Dp", "overlap max/Dp"]
        rows = [[x["case"].upper(), x["shape"], x["seed"], x["elements"], 1e3 * x["per_element"], 1e3 * x["cpu_per_element"],
                 x["steps_per_element"], x["step_capped"], x["porosity"], x["porosity_se"], x["overlap_mean"],
                 x["overlap_max"]] for x in r["mesh"]]
        summary = [[c.upper(), p["porosity_builtin"], p["porosity_mesh"], p["porosity_mesh"] - p["porosity_builtin"],
                    p["overlap_builtin"], p["overlap_mesh"], p["overlap_mesh"] / p["overlap_builtin"] - 1.0,
                    p["cost_ratio"], p["cpu_ratio"]] for c, p in pairs.items()]
        parts.append(
            "### The equilateral cylinder as a mesh file\n\n"
            f"`configs/examples/meshes/cylinder.stl` (256 sides, written by `configs/examples/make_meshes.py`) as a "
            f"`mesh` shape (signed-distance grid, 0.01 Dp) against the built-in `cylinder`: the case files C1 and "
            f"C4 with the fast preset, filled to {z['mesh_fill']:g} Dp (not 20: what this loaded 2-core machine "
            f"affords), seeds 101 to {100 + z['seeds']}, the two shapes run alternately seed by seed. Monte Carlo "
            f"porosity over the full cross-section, {interior(z['mesh_fill'])[0]:g} Dp to {interior(z['mesh_fill'])[1]:g} Dp ({z['montecarlo_points']:,} "
            f"points); overlap on {z['overlap_points']:,} surface points per element.\n\n"
            + table(head, rows) + "\n\nMeans over the seeds; cost ratios are the median of the per-seed ratios.\n\n"
            + table(["case", "ε built-in", "ε mesh", "difference", "overlap built-in", "overlap mesh", "overlap change",
                     "cost ratio (wall)", "cost ratio (CPU)"], summary))
    if r["concave"]:
        head = ["shape", "crease radius", "seed", "elements", "capped", "ms/el", "steps/el"]
        rows = [[x["shape"], x["crease_radius"], x["seed"], x["elements"], x["step_capped"], 1e3 * x["per_element"],
                 x["steps_per_element"]] for x in r["concave"]]
        parts.append(
            "### Concave extrudates at the step cap\n\n"
            f"Trilobes (lobes 0.55 Dp) and quadrilobes (0.6 Dp) 1 Dp across and 2 Dp long, 1,000 markers, the "
            f"fast preset, Dc = {z['concave_diameter']:g}, filled to {z['concave_fill']:g} Dp, seeds 101 to "
            f"{100 + z['seeds']}; creases rounded to 0.05 Dp (the shipped default) and sharp (crease_radius 0). "
            "capped: elements that reached the step cap (200,000 steps) without coming to rest.\n\n" + table(head, rows)
            + "\n\nWhat capped them before the step's reversal rule: a capped trilobe (Dc = 10, seed 103) sat "
            "still with a net force of 4 % of its weight, alternating every step between two poses 0.0025 Dp "
            "apart with the same eight contacts, a period-2 cycle of the semi-implicit step. A marker inside a "
            "concave surface (a crease, its fillet, a star's notch) goes deeper as it slides, a stiffness the "
            "step's k J J^T leaves out, so a long adaptive step overshoots sideways and comes back as far. The "
            "adaptive step now halves itself for the rest of the stage when two steps in a row go back "
            "undiminished (docs/engine.md, \"Step reversals\"); the beds above were filled with that rule: "
            f"{sum(x['step_capped'] for x in r['concave'] if x['crease_radius'] > 0)} elements at the cap with "
            f"creases rounded to 0.05 Dp, {sum(x['step_capped'] for x in r['concave'] if x['crease_radius'] == 0)} "
            "with sharp creases (crease_radius 0, not shipped and not in the target).")
    if r["zoo"]:
        head = ["shape", "preset", "elements", "ms/el", "steps/el", "capped", "overlap mean/Dp", "overlap max/Dp",
                "analysis s"]
        rows = [[x["shape"], x["preset"], x["elements"], 1e3 * x["per_element"], x["steps_per_element"],
                 x["step_capped"], x["overlap_mean"], x["overlap_max"], x["analysis"]] for x in r["zoo"]]
        parts.append(
            "### Every shipped shape, fast and exact\n\n"
            f"One kind per bed, Dc = {z['zoo_diameter']:g}, filled to {z['zoo_fill']:g} Dp, seed 101, gravity; "
            "markers as the examples give them (1,000 for the extrusions, 2,000 for the ribbed ring's 0.1 Dp "
            f"ribs); overlap on {z['overlap_points']:,} surface points per element. ms/el: wall time of the fill "
            "per element (kernels compiled beforehand).\n\n" + table(head, rows))
    return "\n\n".join(parts)


def figures(res: dict[str, Any], directory) -> None:
    """The tables say it all."""
