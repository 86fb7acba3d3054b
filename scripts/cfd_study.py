"""A mesh-convergence study of particle-resolved CFD in packbed beds, and its page, from one run of this script.

For each shape (spheres, equilateral cylinders, Raschig rings) a bed is filled in a small column (--column,
Dc/Dp 4–5) to --height Dp, exported as an OpenFOAM case with the contact treatment --treat at three mesh
or more resolutions (--resolutions, background cells per Dp, one refinement level and --layers prism layers at
the particles; --extend adds finer ones for one shape; --wider sets the first shape's bed in a wider column
beside it), meshed and
solved by ``packbed cfd solve`` (steady laminar simpleFoam at Re_p = --reynolds; the run ends when Δp/L has
settled, packbed.output.cfd.openfoam's runTimeControl). Δp/L over the bed section is extrapolated to zero
cell size (Richardson) with the grid convergence index of Celik et al. (2008) (packbed.output.cfd.gci) and
compared with Eisfeld–Schnitzlein (2001) on the bed's own porosity (packbed.solids.correlations). The
treatments of --treatments are each solved on the first shape's bed at the second resolution, to show
their effect on Δp/L, and so is the same case with and without the prism layers. Beside the correlation go
those of fluids.packed_bed that are inside their stated ranges at the bed.

    python scripts/cfd_study.py --resolutions 6,9,13.5,20.25 --extend cylinders:30.375,rings:30.375 \
        --wider 8:6,9,13.5 --column 4 --height 6 --layers 3 --jobs 3 --out docs/cfd.md --runs runs/cfd_layers  # docs/cfd.md: hours
    python scripts/cfd_study.py --out runs/cfd_study/cfd.md            # the defaults' study: hours
    python scripts/cfd_study.py --shapes cylinders --resolutions 4,5.5,7.5 --column 4 --height 3 --small \
        --out runs/cfd_small/cfd.md                                   # a small run through every path: minutes

The page goes where --out says (default runs/cfd_study/cfd.md, never over docs/cfd.md unless asked), its
figure beside it. Needs OpenFOAM v1912 (Debian: apt-get install openfoam); --jobs cases at a time (1 by
default), each solve on --cores cores (1 by default).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import math
import os
import platform
import shutil
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from packbed.solids.correlations import EISFELD_SCHNITZLEIN
from packbed.solids.correlations import eisfeld_schnitzlein_kinematic as eisfeld_schnitzlein

#: Eisfeld and Schnitzlein (2001), Table 4: the cylinders' constants (packbed.solids.correlations), as keywords.
ES_CYLINDERS = dataclasses.asdict(EISFELD_SCHNITZLEIN["cylinders"])

SHAPES = {
    "spheres": ({"shape": "sphere", "diameter": 1.0, "markers": 750}, "spheres"),
    "cylinders": ({"shape": "cylinder", "diameter": 1.0, "height": 1.0, "markers": 750}, "cylinders"),
    "rings": ({"shape": "raschig_ring", "diameter": 1.0, "height": 1.0, "inner_diameter": 0.5, "markers": 750}, "all"),
}
TITLES = {"spheres": "spheres", "cylinders": "equilateral cylinders", "rings": "Raschig rings (d_i = 0.5 Dp)"}
#: Targets of issue 28: GCI of the finest mesh, and the extrapolated Δp/L against Eisfeld–Schnitzlein.
GCI_TARGET = 0.05
ES_TARGET = 0.15
#: A mesh whose fluid porosity is within this of the exported geometry's holds its fluid (no Monte Carlo noise:
#: both are volumes, the mesh's cells and the exported surface's).
GEOMETRY_HELD = 0.002
#: Celik's GCI takes the finest step to be all mesh: a case of the finest three whose Δp/L moved by more than
#: this share of that step over its convergence window is solved again on its mesh, to a settling ten times
#: tighter, before the GCI is taken.
ITERATIVE_SHARE = 0.1
#: Below this apparent order the meshes are taken as outside the asymptotic range (the scheme's formal order is 1-2).
LOWEST_ORDER = 0.5
#: The scheme's highest formal order (second-order discretisation): an apparent order above it is not trusted.
FORMAL_ORDER = 2.0


def pipeline(shape: str, column: float, height: float, seed: int) -> dict:
    return {"name": f"cfd_{shape}", "seed": seed, "column": {"diameter": column},
            "particles": [SHAPES[shape][0]], "stages": [{"name": "gravity", "forces": ["gravity"]}],
            "settle": {"preset": "fast"}, "stop": {"fill_height": height}, "analysers": ["geometric"]}


def fill(shape: str, args, plugins, column: float | None = None) -> Path:
    """The shape's bed in the study's column (or in ``column``, beside it: :func:`wider_dir`)."""
    from packbed.pipeline import build_pipeline
    from packbed.runs.runner import execute

    run_dir = (args.runs / shape if column is None else wider_dir(args.runs, shape, column)) / "bed"
    if not (args.reuse and (run_dir / "report.json").is_file()):
        data = pipeline(shape, column or args.column, args.height, args.seed)
        execute(build_pipeline(data, f"{shape}.yaml", lambda key: None, plugins), plugins, run_dir, force=True)
    return run_dir


def wider_dir(runs: Path, shape: str, column: float) -> Path:
    return runs / f"{shape}_column_{column:g}"


def mesh_numbers(case: Path) -> tuple[int, float]:
    """(cells, total volume) from checkMesh's log."""
    from packbed.output.cfd.openfoam import checkmesh_cells

    log = (case / "log.checkMesh").read_text()
    cells = checkmesh_cells(log)
    volume = float(log.split("Total volume =", 1)[1].split()[0].rstrip("."))
    return cells, volume


def kept(case: Path, treat: str, cells_per_dp: float, layers: int, args) -> dict | None:
    """The row of a case solved before at these settings, when --reuse keeps it; None when it is to be solved."""
    if not (args.reuse and (case / "packbed-result" / "result.json").is_file()):
        return None
    row = json.loads((case / "study.json").read_text())
    # a case kept from a run at other settings is solved again, never read as this one
    same = row.get("treat") == treat and row.get("cells_per_dp") == cells_per_dp and row.get("layers", 0) == layers
    return row if same else None


def solve_one(run_dir: Path, case: Path, treat: str, cells_per_dp: float, layers: int, args) -> dict:
    from packbed.output.cfd.foamrun import solve, write_profile
    from packbed.output.cfd.openfoam import recorded_cells
    from packbed.output.export import export_run

    row = kept(case, treat, cells_per_dp, layers, args)
    if row is not None:
        written = json.loads((case / "packbed.json").read_text())
        # the bed's porosity in the exported surface's zone (0 to the top point), which the exported one is against
        row.setdefault("porosity_bed_zone", written["porosity_bed"])
        # what this packbed estimates before meshing such a case, not what the one that wrote it did
        row["cells_estimated"] = recorded_cells(written)
        if "porosity_exported_section" not in row:  # a case of a packbed that did not record it
            row["porosity_exported_section"] = exported_section(run_dir, case, treat)
            (case / "study.json").write_text(json.dumps(row, indent=1))  # measured once, kept with the case
        return row
    if case.exists():
        shutil.rmtree(case)
    start = time.perf_counter()
    _, info = export_run(run_dir, "openfoam", case, treat=treat, cells_per_dp=cells_per_dp, reynolds=args.reynolds,
                         iterations=args.iterations, layers=layers)
    # the study records the meshed porosity of every mesh; the coarse ones are solved even where it is off
    result = solve(case, porosity_tolerance=args.porosity_tol, cores=args.cores, stream=sys.stderr)
    write_profile(result, case / "packbed-result")
    cells, volume = mesh_numbers(case)
    mesh = json.loads((case / "packbed-mesh.json").read_text())
    row = {"treat": treat, "cells_per_dp": cells_per_dp, "layers": layers,
           "layers_added": mesh.get("layers_added", {}), "cells": cells, "cells_estimated": info["cells_estimated"],
           "volume": volume, "dp": result["dp_per_length_dimensionless"], "iterations": result["iterations"],
           "ended_by": result["ended_by"], "dp_change": result["dp_change"], "porosity_mesh": mesh["porosity_mesh"],
           "porosity_bed": mesh["porosity_bed"], "porosity_exported": info["porosity_exported"],
           "porosity_exported_section": mesh["porosity_exported"],
           "porosity_bed_zone": info["porosity_bed"],
           "interstitial": result["interstitial_velocity"], "seconds": time.perf_counter() - start,
           "contacts": info["contacts_found"], "treated": info["contacts_treated"],
           # how it ran, for its time: the cases solved at once and the cores of its simpleFoam
           "jobs": args.at_once, "cores": args.cores}
    (case / "study.json").write_text(json.dumps(row, indent=1))
    return row


def settle_again(case: Path, row: dict, args) -> dict:
    """A case solved again on the mesh it has, to a settling of Δp/L ten times tighter than its last; its row
    keeps what the solve before gave. A solve that fails keeps the row as it was, saying why."""
    from packbed.errors import PackbedError
    from packbed.output.cfd.foamrun import mesh_is_current, solve, write_profile

    tolerance = json.loads((case / "packbed.json").read_text())["convergence"]["tolerance"] / 10
    meshed = not mesh_is_current(case)  # the solve makes the mesh again first: its time is in this one's
    start = time.perf_counter()
    try:
        result = solve(case, porosity_tolerance=args.porosity_tol, cores=args.cores, settle_tolerance=tolerance,
                       stream=sys.stderr)
    except PackbedError as exc:
        print(f"cfd_study: {case}: settling again: {exc}", file=sys.stderr)
        return row
    write_profile(result, case / "packbed-result")
    seconds = time.perf_counter() - start
    before = {key: row[key] for key in ("dp", "iterations", "ended_by", "dp_change", "interstitial", "cells")}
    # the mesh as it is now: the same one, unless the solve had to make it again (the row says if it differs)
    cells, volume = mesh_numbers(case)
    mesh = json.loads((case / "packbed-mesh.json").read_text())
    row = dict(row, dp=result["dp_per_length_dimensionless"], iterations=result["iterations"],
               ended_by=result["ended_by"], dp_change=result["dp_change"], interstitial=result["interstitial_velocity"],
               cells=cells, volume=volume, porosity_mesh=mesh["porosity_mesh"],
               layers_added=mesh.get("layers_added", {}), seconds=row["seconds"] + seconds,
               settled_again={"tolerance": tolerance, "seconds": seconds, "cores": args.cores, "jobs": 1,
                              "meshed": meshed, "before": before})
    (case / "study.json").write_text(json.dumps(row, indent=1))
    return row


@functools.cache
def _exported_between(run_dir: Path, treat: str, z0: float, z1: float) -> float:
    from packbed.output.cfd.region import fluid_region, section_porosity
    from packbed.output.cfd.treatment import parse_treatment
    from packbed.plugin.manager import get_plugins
    from packbed.solids.bed import Bed

    bed = Bed.load(run_dir / "bed.npz")
    return section_porosity(fluid_region(bed, bed.shapes(get_plugins()), parse_treatment(treat)), z0, z1)


def exported_section(run_dir: Path, case: Path, treat: str) -> float:
    """The exported geometry's porosity between the case's pressure planes, for a kept case whose packbed did not
    record it: the same for every resolution of one bed and treatment, so measured once for them."""
    z0, z1 = json.loads((case / "packbed.json").read_text())["probe_planes"]
    return _exported_between(run_dir, treat, z0, z1)


def attempt(run_dir: Path, case: Path, treat: str, cells_per_dp: float, layers: int, args) -> dict:
    """:func:`solve_one`, a case that fails (a mesh checkMesh refuses, a solver that stops) kept as its error:
    one bad mesh of an hours-long study costs its row, not the study."""
    from packbed.errors import PackbedError

    try:
        return solve_one(run_dir, case, treat, cells_per_dp, layers, args)
    except PackbedError as exc:
        print(f"cfd_study: {case}: {exc}", file=sys.stderr)
        return {"treat": treat, "cells_per_dp": cells_per_dp, "error": str(exc)}


def bed_numbers(run_dir: Path, plugins, shape_key: str, rows: list[dict], reynolds: float) -> dict:
    """ε of the bed section, d_v, and Eisfeld–Schnitzlein's Δp/L (ρU²/Dp) on them."""
    from packbed.solids.bed import Bed

    bed = Bed.load(run_dir / "bed.npz")
    shape = bed.shapes(plugins)[0]
    d_v = (6.0 * shape.volume() / math.pi) ** (1.0 / 3.0)
    eps = rows[0]["porosity_bed"]  # the untreated bed's, Monte Carlo, between the pressure planes
    constants = EISFELD_SCHNITZLEIN[SHAPES[shape_key][1]]
    def es_in(column: float, porosity: float = eps) -> float:
        # the case's units: U = Dp = 1, nu = 1 / Re_p, so Δp/(ρL) comes out in ρU²/Dp
        return eisfeld_schnitzlein(porosity, d_v, column, 1.0 / reynolds, 1.0, **dataclasses.asdict(constants))

    report = json.loads((run_dir / "report.json").read_text())
    # beside the bed's column: no wall terms (Dc/d -> infinity: A_w = 1, B_w = k2²), what the wall adds; and a
    # column twice as wide, where a study would tell the wall's effect from the rest
    return {"elements": len(bed), "height": report.get("bed_height"), "d_v": d_v, "eps": eps,
            "es": es_in(bed.column_diameter), "es_unbounded": es_in(math.inf),
            "es_wider": es_in(2.0 * bed.column_diameter), "es_set": SHAPES[shape_key][1],
            "column": bed.column_diameter,
            # on each mesh's own fluid porosity between the planes, which it solved, not the bed's
            "es_meshed": {row["cells_per_dp"]: es_in(bed.column_diameter, row["porosity_mesh"]) for row in rows},
            "fluids": fluids_correlations(eps, 6.0 * shape.volume() / shape.area(), bed.column_diameter, reynolds)}


def fluids_correlations(eps: float, d_sauter: float, column: float, reynolds: float) -> dict[str, float]:
    """Δp/L (ρU²/Dp) of the correlations ``fluids.packed_bed`` has that are inside the ranges their sources state
    at this bed, as the pressure_drop analyser evaluates them (d = Sauter, the wall-corrected ones given Dc)."""
    from packbed_plugins.pressure_drop import VALIDITY, out_of_range, range_values
    from packbed_plugins.pressure_drop import fluids_correlations as evaluate

    re_p = reynolds * d_sauter  # U = Dp = 1, ν = 1/Re_p: the Reynolds number on the Sauter diameter
    inside = {}
    for name, value in evaluate(eps, d_sauter, column, 1.0, 1.0 / reynolds, 1.0):
        leaves = out_of_range(VALIDITY.get(name, {}), range_values(re_p, eps, column, d_sauter))
        if not leaves and math.isfinite(value) and value > 0:
            inside[name] = float(value)
    return inside


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("runs/cfd_study/cfd.md"), help="the page to write")
    parser.add_argument("--runs", type=Path, default=None, help="beds and cases (default: beside --out)")
    parser.add_argument("--shapes", default="spheres,cylinders,rings")
    parser.add_argument("--resolutions", default="8,11,16",
                        help="three or more background cells-per-Dp, coarse to fine: the GCI is the finest three's, "
                             "and a fourth shows how the apparent order moves")
    parser.add_argument("--extend", default="",
                        help="further meshes of one shape, finer than --resolutions' last, as SHAPE:N[,SHAPE:N...]: "
                             "where that shape's finest three are not yet asymptotic")
    parser.add_argument("--column", type=float, default=4.5, help="column diameter, Dp")
    parser.add_argument("--wider", default="",
                        help="the first shape's bed also in a wider column, meshed at some of --resolutions, as "
                             "COLUMN:N[,N...] (e.g. 8:6,9): at equal meshes, whether Δp/L over Eisfeld-Schnitzlein "
                             "moves as the wall's share of the bed falls")
    parser.add_argument("--height", type=float, default=7.0, help="fill height, Dp")
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--reynolds", type=float, default=5.0)
    parser.add_argument("--treat", default="bridges:0.2", help="the treatment of the convergence study")
    parser.add_argument("--treatments", default="shrink:0.99,caps:0.02,bridges:0.1,bridges:0.2",
                        help="treatments compared on the first shape at the middle resolution")
    parser.add_argument("--iterations", type=int, default=2000)
    parser.add_argument("--layers", type=int, default=3,
                        help="prism layers at the particles and the wall (snappyHexMesh; 0: none)")
    parser.add_argument("--jobs", type=int, default=1, help="cases meshed and solved at once")
    parser.add_argument("--cores", type=int, default=1, help="cores each case's simpleFoam runs on (meshing is serial)")
    parser.add_argument("--porosity-tol", type=float, default=0.2,
                        help="meshed porosity tolerance the study solves at (it reports the difference of each mesh)")
    parser.add_argument("--reuse", action="store_true", help="keep beds and solved cases under --runs")
    parser.add_argument("--small", action="store_true",
                        help="say on the page that its figures come from a small run that exercises every path, "
                             "not from the converged study")
    args = parser.parse_args(argv)
    args.runs = args.runs or args.out.parent
    shapes = [s.strip() for s in args.shapes.split(",") if s.strip()]
    unknown = [s for s in shapes if s not in SHAPES]
    resolutions = [float(x) for x in args.resolutions.split(",")]
    ascending = all(a < b for a, b in zip(resolutions, resolutions[1:]))
    if unknown or len(resolutions) < 3 or not ascending:
        print(f"cfd_study: --shapes from {', '.join(SHAPES)}; --resolutions three or more, coarse to fine",
              file=sys.stderr)
        return 2
    per_shape = extended_resolutions(args.extend, shapes, resolutions)
    if isinstance(per_shape, str):
        print(f"cfd_study: --extend {per_shape}", file=sys.stderr)
        return 2
    wider = wider_column(args.wider, args.column, resolutions)
    if isinstance(wider, str):
        print(f"cfd_study: --wider {wider}", file=sys.stderr)
        return 2
    if not 1 <= args.cores <= (os.cpu_count() or 1):
        print(f"cfd_study: --cores must be 1 to {os.cpu_count() or 1}, got {args.cores}", file=sys.stderr)
        return 2

    from packbed.output.cfd.gci import cell_size, gci
    from packbed.output.cfd.openfoam import openfoam_env
    from packbed.plugin.manager import get_plugins

    if openfoam_env() is None:
        print("cfd_study: OpenFOAM is not installed (Debian: apt-get install openfoam)", file=sys.stderr)
        return 2
    plugins = get_plugins()
    runs = {shape: fill(shape, args, plugins) for shape in shapes}
    first = shapes[0]
    treats = [t.strip() for t in args.treatments.split(",") if t.strip()]
    jobs = [(runs[shape], args.runs / shape / f"case_{n:g}", args.treat, n, args.layers)
            for shape in shapes for n in per_shape[shape]]
    jobs += [(runs[first], args.runs / first / f"treat_{t.replace(':', '_')}_{resolutions[1]:g}", t, resolutions[1],
              args.layers) for t in treats if t != args.treat]
    # what the prism layers do: the first shape at the middle resolution without them (or with them, when the
    # study has none)
    unlayered = args.runs / first / f"layers_{0 if args.layers else 3}_{resolutions[1]:g}"
    jobs.append((runs[first], unlayered, args.treat, resolutions[1], 0 if args.layers else 3))
    if wider:
        wide_column, wide_resolutions = wider
        wide_run = fill(first, args, plugins, wide_column)
        wide_cases = [wider_dir(args.runs, first, wide_column) / f"case_{n:g}" for n in wide_resolutions]
        jobs += [(wide_run, case, args.treat, n, args.layers) for case, n in zip(wide_cases, wide_resolutions)]
    # the cases are independent directories, each solve a chain of OpenFOAM processes: --jobs of them at once,
    # or fewer where fewer are left to solve (what each new case's row records of how it ran)
    args.at_once = max(1, min(args.jobs, sum(kept(case, treat, n, layers, args) is None
                                             for _, case, treat, n, layers in jobs)))
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        solved_rows = dict(zip((job[1] for job in jobs), pool.map(lambda job: attempt(*job, args), jobs)))
    studies = {}
    for shape in shapes:
        run_dir = runs[shape]
        rows = [solved_rows[args.runs / shape / f"case_{n:g}"] for n in per_shape[shape]]
        solved = [r for r in rows if "error" not in r]
        numbers = bed_numbers(run_dir, plugins, shape, solved, args.reynolds) if solved else None
        h, study, coarser = None, None, None
        if len(solved) == len(rows):  # a failed mesh leaves the shape without a GCI, and the page says why
            h, study = _gci_of(rows[-3:], cell_size, gci)
            cases = [args.runs / shape / f"case_{n:g}" for n in per_shape[shape]]
            again = [i for i, share in zip(range(len(rows) - 3, len(rows)), _iterative_shares(rows[-3:], study))
                     if share > ITERATIVE_SHARE]
            for i in again:
                rows[i] = settle_again(cases[i], rows[i], args)
            if again:
                h, study = _gci_of(rows[-3:], cell_size, gci)
            if len(rows) > 3:  # the next three coarser: whether the apparent order holds as the meshes refine
                coarser = _gci_of(rows[-4:-1], cell_size, gci)[1]
        studies[shape] = {"rows": rows, "bed": numbers, "h": h, "gci": study, "gci_coarser": coarser,
                          "resolutions": per_shape[shape]}
    treatments = [studies[first]["rows"][1] if t == args.treat else
                  solved_rows[args.runs / first / f"treat_{t.replace(':', '_')}_{resolutions[1]:g}"] for t in treats]
    wide = None
    if wider:
        wide_rows = [solved_rows[case] for case in wide_cases]
        solved = [r for r in wide_rows if "error" not in r]
        wide = {"column": wide_column, "rows": wide_rows,
                "bed": bed_numbers(wide_run, plugins, first, solved, args.reynolds) if solved else None,
                # three meshes or more: the wider column's own convergence, not only its ratio to the study's
                "gci": _gci_of(wide_rows[-3:], cell_size, gci)[1] if len(solved) == len(wide_rows) >= 3 else None}
    figure = args.out.parent / "cfd_profile.png"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    finest = args.runs / first / f"case_{per_shape[first][-1]:g}" / "packbed-result" / "profile.png"
    if finest.is_file():
        shutil.copyfile(finest, figure)
    given = [a for a in (argv if argv is not None else sys.argv[1:]) if a != "--reuse"]
    command = "python scripts/cfd_study.py " + " ".join(given)
    # the export, meshing and solving time of every case (kept in the cases, so a --reuse page keeps it too)
    seconds = sum(r.get("seconds", 0) for s in studies.values() for r in s["rows"]) + \
        sum(r.get("seconds", 0) for r in treatments if r not in studies[first]["rows"])
    seconds += solved_rows[unlayered].get("seconds", 0)
    seconds += sum(r.get("seconds", 0) for r in (wide["rows"] if wide else []))
    write_page(args.out, command.strip(), args, resolutions, studies, treatments, figure.name, seconds,
               solved_rows[unlayered], wide)
    (args.runs / "results.json").write_text(json.dumps(
        {s: {"rows": v["rows"], "resolutions": v["resolutions"], "bed": v["bed"], "h": v["h"],
             "gci": v["gci"] and v["gci"].__dict__,
             "gci_coarser": v["gci_coarser"] and v["gci_coarser"].__dict__}
         for s, v in studies.items()}
        | {"treatments": treatments, "layers_compared": solved_rows[unlayered],
           "wider": wide and wide | {"gci": wide["gci"] and wide["gci"].__dict__}}, indent=1,
        default=float))
    print(f"wrote {args.out}")
    return 0


def wider_column(wider: str, column: float, resolutions: list[float]) -> tuple[float, list[float]] | None | str:
    """--wider's column and resolutions (None when not asked), or what is wrong with it."""
    if not wider.strip():
        return None
    number, _, listed = wider.partition(":")
    try:
        wide = float(number)
        meshes = [float(x) for x in listed.split(",") if x.strip()]
    except ValueError:
        return f"takes COLUMN:N[,N...], got {wider!r}"
    if not (math.isfinite(wide) and wide > column):
        return f"{wider}: a column wider than --column's {column:g} Dp"
    if not meshes or any(n not in resolutions for n in meshes):
        return (f"{wider}: resolutions of --resolutions ({', '.join(f'{n:g}' for n in resolutions)}), "
                "so that each is set beside the study's mesh of the same size")
    return wide, sorted(meshes)


def extended_resolutions(extend: str, shapes: list[str], resolutions: list[float]) -> dict[str, list[float]] | str:
    """Each shape's resolutions: the study's, and the finer ones --extend gives it (or what is wrong with it)."""
    per_shape = {shape: list(resolutions) for shape in shapes}
    for item in (x.strip() for x in extend.split(",") if x.strip()):
        shape, _, number = item.partition(":")
        try:
            n = float(number)
        except ValueError:
            return f"takes SHAPE:N, got {item!r}"
        if shape not in per_shape:
            return f"names a shape of --shapes ({', '.join(shapes)}), got {shape!r}"
        if not math.isfinite(n) or n <= per_shape[shape][-1]:
            return f"{item}: a resolution finer than {per_shape[shape][-1]:g}, the shape's finest so far"
        per_shape[shape].append(n)
    return per_shape


def _gci_of(rows: list[dict], cell_size, gci) -> tuple:
    """(h, Celik's GCI) of three rows, coarse to fine."""
    fine, mid, coarse = rows[2], rows[1], rows[0]
    h = tuple(cell_size(r["volume"], r["cells"]) for r in (fine, mid, coarse))
    return h, gci(h, (fine["dp"], mid["dp"], coarse["dp"]))


def _spread_of(rows: list[dict]) -> float:
    """The meshes' Δp/L range over the finest one's."""
    dp = [row["dp"] for row in rows]
    return (max(dp) - min(dp)) / dp[-1]


def _fluids_place(value: float, values: dict[str, float] | None) -> str:
    """Where a Δp/L falls among the in-range correlations of fluids."""
    if not values:
        return ""
    low, high = min(values.values()), max(values.values())
    where = "inside" if low <= value <= high else "above" if value > high else "below"
    return f", {where} the range of `fluids`' correlations ({low:.4g} to {high:.4g})"


def _spread(values: dict[str, float] | None) -> str:
    """The lowest and highest of the in-range correlations, named."""
    if not values:
        return "none in range"
    (low_name, low), (high_name, high) = min(values.items(), key=lambda kv: kv[1]), max(values.items(), key=lambda kv: kv[1])
    return f"{len(values)}: {low:.4g} ({low_name}) to {high:.4g} ({high_name})"


def _layers(row: dict) -> str:
    """The mean prism layers snappyHexMesh added at the particles and the wall, of those asked."""
    added = row.get("layers_added") or {}
    if not row.get("layers"):
        return "none asked"
    return f"{added.get('fluid_particles', 0):.2g}, {added.get('fluid_wall', 0):.2g} of {row['layers']}"


def _treated(row: dict) -> float:
    """What the contact treatment changed of the porosity between the pressure planes, before any mesh."""
    return row["porosity_exported_section"] - row["porosity_bed"]


def _lost(row: dict) -> float:
    """What the mesh changed of the exported geometry's porosity between the pressure planes."""
    return row["porosity_mesh"] - row["porosity_exported_section"]


def _wall_effect(bed: dict) -> float:
    """What the correlation's wall terms add to its Δp/L on the bed."""
    return bed["es"] / bed["es_unbounded"] - 1


def _wall_share(dp: float, bed: dict, wider: float | None = None) -> str:
    """Where a converged Δp/L that misses the correlation sits against the correlation's own wall effect: its
    value without the wall terms beside its value with them, and what those terms add in a column twice as wide
    (or where the page sets the bed beside one ``wider``, --wider)."""
    unbounded = bed["es_unbounded"]
    wall, cfd = _wall_effect(bed), dp / unbounded - 1
    text = (f"Without its wall terms (Dc/d → ∞) the correlation gives {unbounded:.4g} on the same bed, and at "
            f"Dc/d_v = {bed['column'] / bed['d_v']:.3g} its wall terms add {_pct(wall)} to that; the CFD lies "
            f"{_pct(abs(cfd))} {'above' if cfd >= 0 else 'below'} it")
    if 0 <= cfd <= wall:
        text += (f", {cfd / wall:.2f} of the correlation's wall effect. Whether the correlation's wall term or this "
                 "CFD is off at so small a column" +
                 (f": the section on the wall's share, with the bed in a column {wider:g} Dp wide. " if wider else
                  " would be told by the same study in one twice as wide, where the correlation's wall terms add "
                  f"{_pct(bed['es_wider'] / unbounded - 1)} (on this porosity). "))
    else:
        text += ", so more than the correlation's wall term separates the two. "
    return text


def _next_meshes(rows: list[dict], res: list[float], count: int) -> list[tuple[float, float]]:
    """The next ``count`` meshes of a family refined by one ratio, (cells per Dp, cells) at the family's last
    growth in cells."""
    ratio, growth = res[-1] / res[-2], rows[-1]["cells"] / rows[-2]["cells"]
    return [(res[-1] * ratio ** k, rows[-1]["cells"] * growth ** k) for k in range(1, count + 1)]


def _next_mesh(rows: list[dict], res: list[float]) -> str:
    (n, cells), = _next_meshes(rows, res, 1)
    return f"the next of this family: {n:.3g} cells per Dp, about {cells / 1e6:.2g} M cells"


def _extended(studies: dict, resolutions: list[float]) -> str:
    """The shapes meshed beyond the study's resolutions, and at what."""
    more = [f"{TITLES[shape]} also at {', '.join(f'{n:g}' for n in s['resolutions'][len(resolutions):])}"
            for shape, s in studies.items() if len(s["resolutions"]) > len(resolutions)]
    return f" ({'; '.join(more)}: --extend)" if more else ""


def _mesh_count(studies: dict) -> str:
    counts = sorted({len(s["resolutions"]) for s in studies.values()})
    return f"{counts[0]}" if len(counts) == 1 else f"{counts[0]} to {counts[-1]}"


def _time(row: dict) -> str:
    """A case's wall time, with the cases that shared the machine and its solve's cores where recorded; a case
    solved again has that second solve's time after it."""
    again = row.get("settled_again")
    first = row["seconds"] - (again["seconds"] if again else 0.0)
    text = f"{first / 60:.1f} min{_how_ran(row)}"
    if again:
        text += f" + {again['seconds'] / 60:.1f} min {'meshed and ' if again.get('meshed') else ''}solved again"
        text += _how_ran(again)
    return text


def _how_ran(record: dict) -> str:
    """The cases solved at once and the solve's cores, where recorded."""
    ran = ([f"{record['jobs']} at once"] if "jobs" in record else []) + \
        ([f"{record['cores']} cores"] if record.get("cores", 1) > 1 else [])
    return f" ({', '.join(ran)})" if ran else ""


def _steps(dp: list[float], res: list[float]) -> str:
    """How Δp/L moves from the first of three meshes to the second and from the second to the third."""
    return (f"by {dp[1] - dp[0]:+.3g} from {res[0]:g} to {res[1]:g} cells per Dp and by {dp[2] - dp[1]:+.3g} from "
            f"{res[1]:g} to {res[2]:g}")


def _pct(x: float) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{100 * x:.1f} %"


def _iterative(rows: list[dict], res: list[float], g) -> str:
    """Whether the finest three's iterative error is below their discretisation error, as the GCI takes it to be:
    Δp/L's change over each case's convergence window beside the finest step."""
    from packbed.output.cfd.openfoam import CONVERGENCE_WINDOW

    shares = _iterative_shares(rows, g)
    if not shares:
        return ""
    most = max(range(len(rows)), key=lambda i: shares[i])
    share = shares[most]
    return (f"Over the last {CONVERGENCE_WINDOW} iterations of each of the three, Δp/L moved at most "
            f"{100 * abs(rows[most]['dp_change']):.2g} % (at {res[most]:g} cells per Dp), {share:.2g} of the finest step "
            f"({_pct(g.e_a21)}): " +
            ("the iterative error is an order below the meshes', as the GCI takes it to be. "
             if share <= ITERATIVE_SHARE else "not an order below it, so part of that step may be iteration rather "
             "than mesh. ") + _settled_again(rows, res, g))


def _settled_cell(row: dict) -> str:
    again = row.get("settled_again")
    return f"; solved again to a settling of {again['tolerance']:g}" if again else ""


def _iterative_shares(rows: list[dict], g) -> list[float]:
    """Each row's change of Δp/L over its convergence window, over the finest step (none where not recorded)."""
    if not all("dp_change" in row for row in rows) or not g.e_a21:
        return []
    return [abs(row["dp_change"]) / g.e_a21 for row in rows]


def _settled_again(rows: list[dict], res: list[float], g) -> str:
    """What solving a case again to a tighter settling changed of its Δp/L, beside the finest step."""
    text = ""
    for n, row in zip(res, rows):
        again = row.get("settled_again")
        if not again:
            continue
        before = again["before"]
        change = row["dp"] / before["dp"] - 1
        text += (f"The mesh at {n:g} cells per Dp, whose Δp/L had moved by {100 * abs(before['dp_change']):.2g} %, "
                 f"was solved again to a settling of {again['tolerance']:g}: {before['iterations']} to "
                 f"{row['iterations']} iterations, Δp/L {before['dp']:.5g} to {row['dp']:.5g} "
                 f"({100 * change:+.2g} %)")
        if before.get("cells", row["cells"]) != row["cells"]:
            text += f", on a mesh made again ({before['cells']:,} cells before, {row['cells']:,} now)"
        # what was left of the iteration, against the step the GCI takes to be the mesh's
        text += (": the step was the mesh's, not the iteration's. " if abs(change) <= ITERATIVE_SHARE * g.e_a21
                 else ". ")
    return text


def _wider_section(study: dict, wide: dict, shape: str, args) -> list[str]:
    """The first shape's Δp/L in the study's column and a wider one at the same meshes, each over its own
    Eisfeld-Schnitzlein (with and without the wall terms): whether the CFD's gap to the correlation follows the
    wall's share of the bed."""
    narrow_bed, wide_bed, column = study["bed"], wide["bed"], wide["column"]
    lines = ["", f"## The wall's share: {TITLES[shape]} in a column {column:g} Dp wide", ""]
    failed = [row for row in wide["rows"] if "error" in row]
    if failed or wide_bed is None or narrow_bed is None:
        why = failed[0]["error"][:200] if failed else "no case solved"
        return lines + [f"The {TITLES[shape]} bed in a column {column:g} Dp wide failed: {why}"]
    by_mesh = {row["cells_per_dp"]: row for row in study["rows"] if "error" not in row}

    lines += [f"The same {TITLES[shape]}, filled to the same height (seed {args.seed}) in a column {column:g} Dp wide "
              f"({wide_bed['elements']} elements, Dc/d_v = {column / wide_bed['d_v']:.3g}, ε between its planes "
              f"{wide_bed['eps']:.4f} against {narrow_bed['eps']:.4f} in the study's column), exported and solved as "
              f"the study's cases. Eisfeld–Schnitzlein's wall terms add {_pct(_wall_effect(narrow_bed))} to its Δp/L in the "
              f"study's column and {_pct(_wall_effect(wide_bed))} in this one, each on its own bed's porosity. At one "
              "background mesh both beds' cases are resolved alike (cells per Dp, layers), so the ratio of their "
              "CFD / ES moves much less with the mesh than either Δp/L.", "",
              f"| N / Dp | cells, Dc = {args.column:g} / {column:g} | Δp/L, Dc = {args.column:g} | "
              f"Δp/L, Dc = {column:g} | CFD / ES, Dc = {args.column:g} | CFD / ES, Dc = {column:g} | "
              f"CFD / ES without wall terms, Dc = {args.column:g} | same, Dc = {column:g} | "
              f"meshed ε − exported ε, Dc = {args.column:g} / {column:g} | time, Dc = {column:g} |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    moves = []
    for row in wide["rows"]:
        narrow = by_mesh.get(row["cells_per_dp"])
        if narrow is None:
            continue
        ratio_narrow, ratio_wide = narrow["dp"] / narrow_bed["es"], row["dp"] / wide_bed["es"]
        moves.append((row["cells_per_dp"], ratio_narrow, ratio_wide, narrow, row))
        lines.append(f"| {row['cells_per_dp']:g} | {narrow['cells']:,} / {row['cells']:,} | {narrow['dp']:.4g} | "
                     f"{row['dp']:.4g} | {ratio_narrow:.3f} | {ratio_wide:.3f} | "
                     f"{narrow['dp'] / narrow_bed['es_unbounded']:.3f} | {row['dp'] / wide_bed['es_unbounded']:.3f} | "
                     f"{_lost(narrow):+.4f} / {_lost(row):+.4f} | {_time(row)} |")
    if not moves:
        return lines
    n, ratio_narrow, ratio_wide, row_narrow, row_wide = moves[-1]
    shift = ratio_wide / ratio_narrow
    # how much the same ratio moves from one mesh to the next: what the finest mesh's shift is set against
    spread = max(m[2] / m[1] for m in moves) - min(m[2] / m[1] for m in moves) if len(moves) > 1 else None
    text = (f"At {n:g} cells per Dp the CFD gives {ratio_narrow:.2f} × Eisfeld–Schnitzlein in the study's column "
            f"and {ratio_wide:.2f} × in the {column:g} Dp one")
    meshed = [bed.get("es_meshed", {}).get(n) for bed in (narrow_bed, wide_bed)]
    if all(meshed):
        # the meshes hold slightly other fluid than the bed at each resolution, and Δp/L is steep in ε
        text += (f" (on each mesh's own fluid porosity, {row_narrow['porosity_mesh']:.4f} and "
                 f"{row_wide['porosity_mesh']:.4f}, {row_narrow['dp'] / meshed[0]:.2f} and "
                 f"{row_wide['dp'] / meshed[1]:.2f} ×)")
    if spread is None:
        text += " (one mesh: how much this moves with the mesh is not measured)."
    elif abs(shift - 1) > spread:
        text += (f": the ratio moves by {_pct(shift - 1)} as the wall's share falls, more than it moves between "
                 f"the meshes ({_pct(spread)}). ")
        if shift > 1:
            # the CFD's own wall effect, read against the correlation without its wall terms, beside the terms'
            above = [row_narrow["dp"] / narrow_bed["es_unbounded"] - 1, row_wide["dp"] / wide_bed["es_unbounded"] - 1]
            walls = [_wall_effect(narrow_bed), _wall_effect(wide_bed)]
            text += ("The gap to the correlation shrinks as its wall terms shrink: at the study's column the "
                     "correlation's wall terms count more of the wall's effect than this CFD finds. Over the "
                     f"correlation without them the CFD lies {_pct(above[0])} and {_pct(above[1])} above in the two "
                     f"columns, where the wall terms add {_pct(walls[0])} and {_pct(walls[1])}: read so, the CFD's "
                     f"wall effect is {above[0] / walls[0]:.2f} and {above[1] / walls[1]:.2f} of the "
                     f"correlation's. (Each value is on its own bed's porosity, {narrow_bed['eps']:.4f} and "
                     f"{wide_bed['eps']:.4f}: the correlation's porosity terms change between the columns too.)")
            g = study.get("gci")
            if g is not None and not (g.diverging or g.oscillatory) and math.isfinite(g.phi_ext):
                carried = g.phi_ext / narrow_bed["es"] * shift
                text += (f" Carried to the study's extrapolated Δp/L ({g.phi_ext / narrow_bed['es']:.2f} × the "
                         f"correlation), the same shift gives {carried:.2f} × in the wider column, "
                         f"{'inside' if abs(carried - 1) <= ES_TARGET else 'outside'} the correlation's 15 %, if it "
                         "holds on finer meshes as it holds between these" +
                         (". " if wide.get("gci") else " (its wider meshes at the study's finer resolutions are what "
                          "would tell)."))
        else:
            text += "The gap to the correlation grows as its wall terms shrink, so it is not in the wall terms."
    else:
        text += (f": the ratio moves by {_pct(shift - 1)} as the wall's share falls, no more than it moves between "
                 f"the meshes ({_pct(spread)}), so the gap to the correlation does not follow its wall terms.")
    return lines + ["", text] + _wider_convergence(wide, column, study["resolutions"][-1])


def _at_formal_orders(g) -> dict[float, float]:
    """The GCI at the scheme's formal order and at first order, for an apparent order above the formal one."""
    from packbed.output.cfd.gci import SAFETY_FACTOR

    return {q: SAFETY_FACTOR * g.e_a21 / (g.r21 ** q - 1) for q in (FORMAL_ORDER, 1.0)}


def _wider_convergence(wide: dict, column: float, study_finest: float) -> list[str]:
    """The wider column's own grid convergence, where it has three meshes: its extrapolated Δp/L against its own
    Eisfeld-Schnitzlein, the comparison the carried shift only estimates."""
    g, bed, rows = wide.get("gci"), wide["bed"], wide["rows"][-3:]
    if g is None:
        return []
    if g.diverging or g.oscillatory:
        from packbed.output.cfd.foamrun import memory_to_mesh

        dp, res = [row["dp"] for row in rows], [row["cells_per_dp"] for row in rows]
        (n, cells), = _next_meshes(rows, res, 1)
        how = ("the finer step is no smaller, so these meshes are not yet in the asymptotic range"
               if g.diverging else "it moves one way and then the other")
        return ["", f"In the {column:g} Dp column Δp/L moves {_steps(dp, res)}: {how}, and there is "
                    f"no extrapolation; the finest gives {dp[2] / bed['es']:.2f} × Eisfeld–Schnitzlein. The next "
                    f"mesh of this family, {n:.4g} cells per Dp, is about {cells / 1e6:.2g} M cells and "
                    f"{memory_to_mesh(cells) / 2**30:.0f} GiB to mesh."]
    ratio = g.phi_ext / bed["es"]
    met_gci = g.converged and g.gci_fine21 <= GCI_TARGET
    meshes = ", ".join(f"{row['cells_per_dp']:g}" for row in rows)
    text = (f"In the {column:g} Dp column its own three meshes ({meshes} cells per Dp) give p = {g.p:.2f}, a GCI of "
            f"the finest of {_pct(g.gci_fine21)} ({'within' if met_gci else 'above'} the 5 % target) and an "
            f"extrapolated Δp/L of {g.phi_ext:.4g}: {ratio:.2f} × Eisfeld–Schnitzlein on that bed, "
            f"{'inside' if abs(ratio - 1) <= ES_TARGET else 'outside'} the correlation's 15 %")
    if g.converged and g.p > FORMAL_ORDER:
        at = _at_formal_orders(g)
        text += (f" (the apparent order is above the scheme's formal 2: at p = 2 the GCI is {_pct(at[FORMAL_ORDER])}, "
                 f"at p = 1 {_pct(at[1.0])})")
    return ["", text + (". " if met_gci else "; the GCI target is not met there, so this extrapolation is not "
                        "trusted to the target. ") +
            (f"Its finest mesh, {rows[-1]['cells_per_dp']:g} cells per Dp, is coarser than the study's finest "
             f"({study_finest:g}) in its own column." if rows[-1]["cells_per_dp"] < study_finest else "")]


def write_page(path: Path, command: str, args, resolutions, studies, treatments, figure: str, seconds: float,
               other_layers: dict, wide: dict | None = None) -> None:
    ended = {"dp_settled": "Δp/L settled", "residuals": "residuals", "iteration_limit": "iteration limit",
             "stopped": "stopped"}
    lines = [
        "# Particle-resolved CFD of packbed beds: a mesh-convergence study",
        "",
        f"Made by `{command}` (OpenFOAM v1912 from Debian's `openfoam` package, {platform.machine()}, "
        f"{seconds / 60:.0f} min of exporting, meshing and solving summed over the cases, on a "
        f"{os.cpu_count()}-core machine, each case's time and how many ran at once in the first table"
        + ("; this page rewritten from the solved cases by the same command with `--reuse`" if args.reuse else "")
        + ").",
        "",
        *([f"**A small run, not the converged study.** These figures come from a run at sizes one core finishes "
           f"in minutes ({len(studies)} shape(s); {', '.join(f'{n:g}' for n in resolutions)} cells per Dp, coarser "
           f"than the full study's; a {args.height:g} Dp bed in a {args.column:g} Dp column), to show the script "
           "works end to end and where the targets stand at these meshes; they are not the converged study, and "
           "each target's verdict below is for these meshes only. The full study "
           "(spheres, cylinders and Raschig rings, Dc = 4.5 Dp, 7 Dp of bed, 8, 11 and 16 cells per Dp) takes "
           "hours on one core: `python scripts/cfd_study.py --out docs/cfd.md`.", ""] if args.small else []),
        "## Method",
        "",
        f"- beds: one per shape, Dc = {args.column:g} Dp, filled to {args.height:g} Dp under gravity (seed {args.seed});",
        f"- cases: `packbed export RUN --format openfoam --treat {args.treat} --cells-per-dp N --reynolds "
        f"{args.reynolds:g} --option layers={args.layers}` at N = {', '.join(f'{n:g}' for n in resolutions)} "
        f"background cells per Dp{_extended(studies, resolutions)}, one refinement level at the particles, {args.layers} prism layers asked at the "
        "particles and the wall (the share snappyHexMesh adds is in the first table); solved by `packbed cfd solve` (steady laminar simpleFoam, SIMPLEC); "
        "the run ends when the residual control is met or when Δp/L has settled (the case's runTimeControl: "
        "the mean of Δp over the last 50 iterations within 0.1 % of its value);",
        "- Δp/L: the difference of the area-averaged pressure on planes 2 Dp inside the bed's bottom and top, "
        "over their distance, in units of ρU²/Dp (a dimensionless case: U = Dp = 1, ν = 1/Re_p);",
        "- cells: checkMesh's, and in brackets those packbed estimates before meshing from the case's packbed.json "
        "(`estimate_cells` in packbed/output/cfd/openfoam.py, its constants fitted to meshes like these by "
        "scripts/fit_cell_estimate.py);",
        "- the grid convergence index of Celik et al. (2008, J. Fluids Eng. 130, 078001) on the finest three meshes "
        "(representative cell size h = (V/N)^(1/3) from checkMesh's cells and volume; packbed/output/cfd/gci.py, "
        "tested on NASA's worked example in tests/test_cfd_case.py); Richardson extrapolation to h = 0;",
        "- Eisfeld and Schnitzlein (2001, Chem. Eng. Sci. 56, 4321) with the bed's own porosity between the "
        "planes (Monte Carlo, untreated bed), d = d_v (the sphere of the particle's volume) and the paper's "
        "constants for the shape (Raschig rings: its fit of all shapes; the paper has no ring set);",
        "- beside it, the correlations of `fluids.packed_bed` that are inside the ranges their sources state at "
        "this bed (Re_p, ε, Dc/d), on the same porosity with the Sauter diameter 6V/S, as the `pressure_drop` "
        "analyser evaluates them: how far the correlations themselves spread at Dc/Dp this small"
        + (f"; and the first shape's bed in a column {wide['column']:g} Dp wide at "
           f"{', '.join(format(row['cells_per_dp'], 'g') for row in wide['rows'])} cells per Dp (--wider)."
           if wide else "."),
        "",
        f"## Δp/L on {_mesh_count(studies)} meshes",
        "",
        "| shape | N / Dp | cells (estimated) | h / Dp | layers added (particles, wall) | exported ε − bed ε | "
        "meshed ε − exported ε | iterations (ended by) | Δp/L | time |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for shape, s in studies.items():
        for row in s["rows"]:
            if "error" in row:
                lines.append(f"| {TITLES[shape]} | {row['cells_per_dp']:g} | failed: {row['error'][:160]} |||||||| ")
                continue
            h = (row["volume"] / row["cells"]) ** (1.0 / 3.0)
            lines.append(f"| {TITLES[shape]} | {row['cells_per_dp']:g} | {row['cells']:,} ({row['cells_estimated']:,}) | "
                         f"{h:.4f} | {_layers(row)} | {_treated(row):+.4f} | {_lost(row):+.4f} | {row['iterations']} "
                         f"({ended[row['ended_by']]}{_settled_cell(row)}) | {row['dp']:.4g} | {_time(row)} |")
    lines += ["", "## Extrapolated Δp/L, GCI and Eisfeld–Schnitzlein", "",
              "| shape | elements | ε (bed, section) | p | Δp/L extrapolated | GCI fine | Eisfeld–Schnitzlein | "
              "extrapolated (or finest) / ES | targets (GCI ≤ 5 %, within 15 % of ES) | `fluids`' correlations "
              "in their ranges |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    verdicts, failed = [], []
    for shape, s in studies.items():
        g, b = s["gci"], s["bed"]
        if g is None:
            lines.append(f"| {TITLES[shape]} | {b['elements'] if b else '?'} | | | | | | | no GCI: a mesh failed |")
            failed.append(shape)
            continue
        finest = s["rows"][-1]["dp"]
        if g.diverging or g.oscillatory:
            # no limit to extrapolate to: the finest mesh's value is set beside the correlation, and an oscillating
            # one's uncertainty is the spread of its meshes (Celik's formula would give a small GCI from it)
            ratio = finest / b["es"]
            met_gci = met_es = within = False
            note = "diverging; " if g.diverging else "oscillatory; "
            p_cell, ext_cell, ratio_cell = "—", f"none (finest {finest:.4g})", f"{ratio:.3f} (finest)"
        else:
            ratio = g.phi_ext / b["es"] if math.isfinite(g.phi_ext) else math.nan
            met_gci = g.converged and g.gci_fine21 <= GCI_TARGET
            # an extrapolation is set against the correlation only where its own error is known to the target:
            # at an order far below the scheme's it can land anywhere, near the correlation too
            within = math.isfinite(ratio) and abs(ratio - 1) <= ES_TARGET
            met_es = within and met_gci
            note = ("p did not settle; " if not g.converged else
                    "within 15 % only by an extrapolation its GCI does not trust; " if within and not met_gci else "")
            p_cell, ext_cell, ratio_cell = f"{g.p:.2f}", f"{g.phi_ext:.4g}", f"{ratio:.3f}"
        verdicts.append((shape, met_gci, met_es, within, g, ratio))
        gci_cell = ("—" if g.diverging else f"— (spread {_pct(_spread_of(s['rows'][-3:]))})" if g.oscillatory
                    else _pct(g.gci_fine21))
        lines.append(f"| {TITLES[shape]} | {b['elements']} | {b['eps']:.4f} | {p_cell} | {ext_cell} | "
                     f"{gci_cell} | {b['es']:.4g} ({b['es_set']}) | {ratio_cell} | {note}"
                     f"GCI {'met' if met_gci else 'not met'}, ES {'met' if met_es else 'not met'} | "
                     f"{_spread(b.get('fluids'))} |")
    lines += ["", "## Each contact treatment's effect", "",
              f"On the {TITLES[next(iter(studies))]} bed at {resolutions[1]:g} cells per Dp:", "",
              "| treatment | contacts treated | exported ε − bed ε | meshed ε − exported ε | "
              "Δp/L | Δp/L / this study's "
              f"`{args.treat}` |", "| --- | --- | --- | --- | --- | --- |"]
    first_shape = next(iter(studies))
    base = studies[first_shape]["rows"][1].get("dp", math.nan)
    for row in treatments:
        if "error" in row:
            lines.append(f"| `{row['treat']}` | failed: {row['error'][:160]} ||||| ")
            continue
        lines.append(f"| `{row['treat']}` | {row['treated']} of {row['contacts']} | "
                     f"{_treated(row):+.4f} | {_lost(row):+.4f} | {row['dp']:.4g} | {row['dp'] / base:.3f} |")
    lines += ["", "## What the prism layers do", ""]
    if "error" in other_layers:
        lines.append(f"The {TITLES[first_shape]} bed at {resolutions[1]:g} cells per Dp with "
                     f"{other_layers.get('layers', '?')} layers failed: {other_layers['error'][:200]}")
    else:
        with_layers, without = (base, other_layers["dp"]) if args.layers else (other_layers["dp"], base)
        lines.append(f"On the {TITLES[first_shape]} bed at {resolutions[1]:g} cells per Dp, Δp/L is {with_layers:.4g} "
                     f"with {max(args.layers, other_layers['layers'])} prism layers asked and {without:.4g} without "
                     f"({without / with_layers:.3f} of it; {other_layers['cells']:,} cells in the "
                     f"{'unlayered' if args.layers else 'layered'} mesh). Without layers the wall shear, most of the "
                     "pressure drop at this Re_p, is resolved only as well as the snapped cells' centres happen to "
                     "sit from the wall.")
    if wide:
        lines += _wider_section(studies[first_shape], wide, first_shape, args)
    lines += ["", "## Reading the result", ""]
    for shape, met_gci, met_es, within, g, ratio in verdicts:
        # the reading is the finest three's, which the GCI is of
        rows, bed, res = studies[shape]["rows"][-3:], studies[shape]["bed"], studies[shape]["resolutions"][-3:]
        dp = [row["dp"] for row in rows]
        lost = [_lost(row) for row in rows]
        # the mesh still gains (or loses) fluid from one mesh to the next: each mesh is of a slightly other bed
        moving_geometry = abs(lost[0]) - abs(lost[2]) > 0.005
        # the first of the three from which on the meshes hold the same fluid (3: none does, 2: only the finest is
        # within reach of the exported geometry's)
        held_from = next((i for i in range(2) if all(abs(b - a) <= GEOMETRY_HELD
                                                    for a, b in zip(lost[i:], lost[i + 1:]))),
                         2 if abs(lost[2]) <= GEOMETRY_HELD else 3)
        listed = (f"meshed ε − exported ε: {', '.join(f'{x:+.4f}' for x in lost)}; the treatment's own change, "
                  f"about {sum(_treated(row) for row in rows) / len(rows):+.3f}, comes before any mesh")
        if not moving_geometry:
            geometry = ""
        elif held_from < 3:
            geometry = (f"The meshed fluid gained on the exported geometry up to {res[held_from]:g} cells per Dp "
                        f"({listed}): the coarser meshes are of a slightly different bed, and from "
                        f"{res[held_from]:g} on the meshes hold the same fluid (within {GEOMETRY_HELD:g} of each "
                        "other or of the exported geometry). ")
        else:
            geometry = (f"The meshed fluid still gains on the exported geometry from one mesh to the next ({listed}), "
                        "so each mesh is of a slightly different bed. ")
        coarser = studies[shape].get("gci_coarser")
        order = ""
        if coarser is not None:  # a fourth mesh: how the apparent order moved from the coarser three to these
            was = ("diverged" if coarser.diverging else "oscillated" if coarser.oscillatory else
                   f"gave p = {coarser.p:.2f} and a GCI of {_pct(coarser.gci_fine21)}")
            coarser_res = studies[shape]["resolutions"][-4:-1]
            order = (f"The coarser three meshes ({', '.join(f'{n:g}' for n in coarser_res)} cells per Dp) "
                     f"{was}" + ("" if g.diverging or g.oscillatory else f"; the finest three give p = {g.p:.2f}")
                     + ". ")
        if g.diverging or g.oscillatory:
            # a moving geometry is never held from the first mesh (the three would be within 0.004 of each other)
            if moving_geometry and held_from < 3:
                more = _next_meshes(rows, res, held_from)
                which = "the finest here and two" if held_from == 2 else "the two finest here and one"
                remedy = (f"three meshes that each hold it, {which} finer "
                          f"({' and '.join(f'{n:.3g}' for n, _ in more)} cells per Dp: about "
                          f"{' and '.join(f'{c / 1e6:.2g} M' for _, c in more)} cells at this family's growth), "
                          "whose steps shrink.")
            elif moving_geometry:
                remedy = ("meshes that hold the exported fluid alike at every resolution (the meshed porosity steady "
                          "from one to the next), until the step from one mesh to the next shrinks; then three of "
                          "them.")
            else:
                remedy = ("meshes whose wall shear is resolved (more refinement levels at the particles, or a finer "
                          "background) until the step from one mesh to the next shrinks; then three of them.")
            steps = _steps(dp, res)
            how = ("still rises as the mesh is refined, " + steps + ": the finer step moves it as much or more, so "
                   "the meshes are not in the asymptotic range, and Celik's formula (which takes |ln|) would call "
                   "that a high order with a small GCI") if g.diverging else (
                   "moves one way and then the other, " + steps + f": the finest three meshes span "
                   f"{_pct(_spread_of(rows))} of the finest value; across a sign change Celik's procedure gives no "
                   "error estimate, and its formula's GCI would be a figure of that change, not of the error")
            lines.append(
                f"- {TITLES[shape]}: no GCI and no extrapolation. Δp/L {how}. The finest mesh gives {ratio:.2f} × "
                f"Eisfeld–Schnitzlein{_fluids_place(dp[2], bed.get('fluids'))}. {order}{geometry}What it would take: "
                + remedy)
            continue
        text = (f"- {TITLES[shape]}: GCI of the finest mesh {_pct(g.gci_fine21)}, extrapolated Δp/L "
                f"{ratio:.2f} × Eisfeld–Schnitzlein{_fluids_place(g.phi_ext, bed.get('fluids'))}. {order}"
                f"{_iterative(rows, res, g)}")
        if g.converged and g.p > FORMAL_ORDER:
            # an order above the scheme's own is a finest step smaller than the history gives, not a faster
            # convergence: the GCI at the formal orders is the figure to trust
            at = _at_formal_orders(g)
            text += (f"The apparent order, p = {g.p:.2f}, is above the scheme's formal 1 to 2: at p = 2 the GCI "
                     f"is {_pct(at[FORMAL_ORDER])} and at p = 1 {_pct(at[1.0])}, the safer figures"
                     f"{'; the target holds at both' if max(at.values()) <= GCI_TARGET else ''}. ")
        if not met_gci:
            text += "The GCI target (≤ 5 %) is not met"
            if not g.converged:
                text += ": the apparent order did not settle; a finer set is what it takes. "
            elif g.p < LOWEST_ORDER:
                text += (f": the apparent order is p = {g.p:.2f}, far below the scheme's formal 1 to 2, so the "
                         "meshes are not yet in the asymptotic range, where Richardson's extrapolation and the GCI "
                         "hold; what it takes is finer meshes, until the order rises towards the formal one "
                         f"({_next_mesh(rows, res)}). ")
            else:
                # at the apparent order the GCI falls as h^p: the cell size that would bring it to the target
                factor = (g.gci_fine21 / GCI_TARGET) ** (1.0 / g.p)
                text += (f": the apparent order is p = {g.p:.2f}, against the scheme's formal 1 to 2, "
                         f"so each step of the mesh removes only a small part of the error. At that order a GCI "
                         f"of 5 % would need cells {factor:.3g} times smaller than the finest here "
                         f"({factor ** 3:.3g} times the cells)"
                         + ("; one or two more steps of this family are what it takes. " if factor <= 2 else
                            ", which is not a matter of refining this family: what it takes is a mesh whose error "
                            "falls at the formal order (body-fitted near the contacts, prism layers that "
                            "snappyHexMesh does not collapse there). "))
        if within and not met_es:
            text += (f"The extrapolated value, {g.phi_ext:.4g}, lies within 15 % of the correlation, but it rests on "
                     f"p = {g.p:.2f} and a GCI of {_pct(g.gci_fine21)}: this page does not count that as met; the "
                     f"finest mesh itself gives {dp[2] / bed['es']:.2f} × Eisfeld–Schnitzlein. ")
        if not within:
            low, high = dp[2] * (1 - g.gci_fine21), dp[2] * (1 + g.gci_fine21)
            es_low, es_high = bed["es"] * (1 - ES_TARGET), bed["es"] * (1 + ES_TARGET)
            overlap = low <= es_high and es_low <= high
            text += (f"The extrapolated value is not within 15 % of the correlation. The finest mesh with its GCI, "
                     f"{low:.4g} to {high:.4g}, {'overlaps' if overlap else 'does not reach'} the correlation's "
                     f"±15 % ({es_low:.4g} to {es_high:.4g})"
                     + (": the CFD's own uncertainty is too wide to say whether they differ. " if overlap else
                        ": the two differ by more than both uncertainties together. "))
            if met_gci and "es_unbounded" in bed:
                text += _wall_share(g.phi_ext, bed, wide["column"] if wide and shape == first_shape else None)
        lines.append((text + geometry).rstrip())
    for shape in failed:
        lines.append(f"- {TITLES[shape]}: no GCI, a mesh or its solve failed (the table's row says why); a "
                     "different resolution or treatment is what it takes.")
    lines += ["", "The porosity columns are between the pressure planes. The exported one is what the contact "
              "treatment itself changes (bridges add solid, shrink and caps take it away), the same on every mesh; "
              "the meshed one is what snappyHexMesh's castellation then drops at each resolution (the cells of "
              "narrow gaps between particles). `packbed cfd solve` prints both and refuses a mesh whose porosity "
              "differs from the bed's by more than 0.01 unless told otherwise (`--porosity-tol`; this study solves "
              f"every mesh at {args.porosity_tol:g} and reports the difference).", "",
              "## Axial velocity beside the porosity, finest mesh", "",
              f"![axial velocity and porosity against the wall distance]({figure})", "",
              "From `packbed cfd result` on the finest case of the first shape: the mean axial velocity in each "
              "ring's fluid over the superficial velocity, beside the ring's porosity (the bed's, Monte Carlo, and "
              "the meshed fluid's).", ""]
    path.write_text("\n".join(lines))


if __name__ == "__main__":
    sys.exit(main())
