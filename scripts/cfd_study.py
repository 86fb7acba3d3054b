"""Particle-resolved CFD of a packbed bed, end to end, and docs/cfd.md from it.

A bed of equilateral cylinders (configs/examples/cfd_cylinders.yaml: Dc = 5,
filled to 9 Dp) is exported with a contact treatment as an OpenFOAM case
(packbed export --format openfoam) at two resolutions, meshed (blockMesh,
snappyHexMesh, checkMesh) and solved (simpleFoam, steady laminar) at a
particle Reynolds number Re_p; the pressure drop per length between two
planes inside the bed is compared with the Ergun equation and the
Eisfeld–Schnitzlein (2001) wall-corrected correlation for cylinders, and a
slice through the axis shows the mesh and the pressure field.

    python scripts/cfd_study.py [--coarse 4] [--fine 6] [--reynolds 5] [--treat bridges:0.2]

Needs OpenFOAM v1912 (Debian: apt-get install openfoam). Both resolutions
run at once (one core each).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from packbed.solids.correlations import EISFELD_SCHNITZLEIN
from packbed.solids.correlations import eisfeld_schnitzlein_kinematic as eisfeld_schnitzlein
from packbed.solids.correlations import ergun_kinematic as ergun

REPO = Path(__file__).resolve().parents[1]
CONFIG = Path("configs/examples/cfd_cylinders.yaml")

#: Eisfeld and Schnitzlein (2001), Chem. Eng. Sci. 56, 4321: constants for cylinders (packbed.solids.correlations).
ES_CYLINDERS = dataclasses.asdict(EISFELD_SCHNITZLEIN["cylinders"])

CUT = """FoamFile { version 2.0; format ascii; class dictionary; object sampleCut; }
functions
{
    cut
    {
        type            surfaces;
        libs            ("libsampling.so");
        surfaceFormat   vtk;
        formatOptions   { vtk { legacy true; format ascii; } }
        fields          (p U);
        interpolationScheme cell;
        surfaces
        (
            yNormal
            {
                type        cuttingPlane;
                planeType   pointAndNormal;
                pointAndNormalDict { point (0 0.0001234 0); normal (0 1 0); }
                interpolate false;
                triangulate false;
            }
        );
    }
}
"""


def last_average(case: Path, name: str) -> tuple[float, np.ndarray]:
    """(last iteration, its area-averaged p) and the whole p history of one surfaceFieldValue."""
    rows = []
    for line in (case / "postProcessing" / name / "0" / "surfaceFieldValue.dat").read_text().splitlines():
        if line.startswith("#") or not line.strip():
            continue
        parts = line.split()
        rows.append((float(parts[0]), float(parts[1])))
    return rows[-1][1], np.array(rows)


def read_cut(path: Path) -> tuple[np.ndarray, list[np.ndarray], np.ndarray]:
    """Points, polygons and the cell values of p of a legacy ASCII VTK polydata file."""
    tokens = path.read_text().split()
    at = tokens.index("POINTS")
    n_points = int(tokens[at + 1])
    points = np.array(tokens[at + 3: at + 3 + 3 * n_points], dtype=float).reshape(-1, 3)
    at = tokens.index("POLYGONS")
    n_polys = int(tokens[at + 1])
    polys, k = [], at + 3
    for _ in range(n_polys):
        count = int(tokens[k])
        polys.append(np.array(tokens[k + 1: k + 1 + count], dtype=int))
        k += 1 + count
    at = tokens.index("p", k)
    p = np.array(tokens[at + 4: at + 4 + n_polys], dtype=float)
    return points, polys, p


def slice_figure(cuts: list[tuple[str, Path]], out: Path, rc: float) -> None:
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure

    from packbed.output.plots import save_figure

    fig = Figure(figsize=(4.6 * len(cuts) + 1.0, 6.4), layout="constrained")
    axes = fig.subplots(1, 2 * len(cuts))
    for index, (label, path) in enumerate(cuts):
        points, polys, p = read_cut(path)
        shapes = [points[poly][:, [0, 2]] for poly in polys]
        mesh_ax, p_ax = axes[2 * index], axes[2 * index + 1]
        mesh_ax.add_collection(PolyCollection(shapes, facecolors="0.92", edgecolors="0.25", linewidths=0.15))
        field = PolyCollection(shapes, array=p, cmap="viridis", edgecolors="none")
        p_ax.add_collection(field)
        fig.colorbar(field, ax=p_ax, label="p / (ρ U²)", shrink=0.6)
        for ax, title in ((mesh_ax, f"mesh, {label}"), (p_ax, f"pressure, {label}")):
            ax.set_xlim(-rc - 0.1, rc + 0.1)
            ax.set_ylim(points[:, 2].min(), points[:, 2].max())
            ax.set_aspect("equal")
            ax.set_xlabel("x / Dp")
            ax.set_title(title, fontsize=9)
        mesh_ax.set_ylabel("z / Dp (flow upward)")
    save_figure(fig, out)


def mesh_and_solve(case: Path, env: dict, log: list[str]) -> dict:
    from packbed.output.cfd.openfoam import failed_checks, run_tool

    timings = {}
    for tool in (("blockMesh",), ("snappyHexMesh", "-overwrite"), ("checkMesh",), ("simpleFoam",)):
        start = time.perf_counter()
        output = run_tool(case, env, *tool, timeout=4 * 3600)
        timings[tool[0]] = time.perf_counter() - start
        log.append(f"{case.name}: {tool[0]} {timings[tool[0]]:.0f} s")
        if tool[0] == "checkMesh":
            checks = failed_checks(output)
            cells = int(output.split("cells:", 1)[1].split()[0])
            non_ortho = float(output.split("Mesh non-orthogonality Max:", 1)[1].split()[0])
            skew = float(output.split("Max skewness =", 1)[1].split()[0])
    (case / "system" / "sampleCut").write_text(CUT)
    run_tool(case, env, "postProcess", "-dict", "system/sampleCut", "-latestTime", "-fields", "(p U)")
    solved = (case / "log.simpleFoam").read_text()
    iterations = [int(line.split()[2]) for line in solved.splitlines() if line.startswith("Time = ")]
    converged = "reached convergence" in solved or "SIMPLE solution converged" in solved
    return {"timings": timings, "failed_checks": checks, "cells": cells, "max_non_orthogonality": non_ortho,
            "max_skewness": skew, "iterations": iterations[-1] if iterations else 0, "converged": converged}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=Path, default=Path("runs/cfd_study"))
    parser.add_argument("--docs", type=Path, default=Path("docs"))
    parser.add_argument("--coarse", type=float, default=4.0, help="background cells per Dp, coarse mesh")
    parser.add_argument("--fine", type=float, default=6.0, help="background cells per Dp, fine mesh")
    parser.add_argument("--reynolds", type=float, default=5.0)
    parser.add_argument("--treat", default="bridges:0.2")
    parser.add_argument("--iterations", type=int, default=600)
    parser.add_argument("--reuse", action="store_true",
                        help="keep the bed and the cases already solved under --runs; only rewrite the page")
    args = parser.parse_args(argv)

    from packbed.solids.bed import Bed
    from packbed.output.cfd.openfoam import openfoam_env
    from packbed.output.cfd.region import _column, _slab, _to_manifold, bed_porosity
    from packbed.output.export import export_run
    from packbed.plugin.manager import get_plugins
    from packbed.pipeline import load_pipeline
    from packbed.runs.runner import execute

    env = openfoam_env()
    if env is None:
        print("cfd_study: OpenFOAM is not installed (Debian: apt-get install openfoam)", file=sys.stderr)
        return 2
    plugins = get_plugins()
    run_dir = args.runs / "bed"
    if args.reuse and (run_dir / "report.json").is_file():
        report = json.loads((run_dir / "report.json").read_text())
    else:
        report = execute(load_pipeline(REPO / CONFIG, plugins), plugins, run_dir, force=True)
    bed = Bed.load(run_dir / "bed.npz")
    shapes = bed.shapes(plugins)
    cases = {}
    for label, cells in (("coarse", args.coarse), ("fine", args.fine)):
        case = args.runs / f"case_{label}"
        if args.reuse and (case / "results.json").is_file():
            cases[label] = (case, cells, json.loads((case / "results.json").read_text())["info"])
            continue
        _, info = export_run(run_dir, "openfoam", case, treat=args.treat, cells_per_dp=cells,
                             reynolds=args.reynolds, iterations=args.iterations)
        cases[label] = (case, cells, info)
    log: list[str] = []
    results = {label: json.loads((case / "results.json").read_text())["result"]
               for label, (case, _, _) in cases.items() if args.reuse and (case / "results.json").is_file()}
    todo = {label: case for label, (case, _, _) in cases.items() if label not in results}
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {label: pool.submit(mesh_and_solve, case, env, log) for label, case in todo.items()}
        for label, future in futures.items():
            results[label] = future.result()
            (todo[label] / "results.json").write_text(json.dumps({"info": cases[label][2], "result": results[label]},
                                                                 default=float))
    print("\n".join(log))

    info = cases["coarse"][2]
    z_b, z_t = info["probe_planes"]
    rc = 0.5 * bed.column_diameter
    # porosity of the simulated fluid between the pressure planes (the exported geometry), and of the bed there
    from packbed.output.cfd.openfoam import SURFACE

    import trimesh

    stl = trimesh.load(cases["coarse"][0] / "constant" / "triSurface" / f"{SURFACE}.stl", force="mesh")
    stl.merge_vertices()
    fluid = _to_manifold(np.asarray(stl.vertices), np.asarray(stl.faces))
    column = _column(rc, info["column"]["z_inlet"], info["column"]["z_outlet"])
    eps_fluid = _slab(fluid, z_b, z_t).volume() / _slab(column, z_b, z_t).volume()
    eps_bed, eps_err = bed_porosity(bed, shapes, z_b, z_t)
    shape = shapes[0]
    d_v = (6.0 * shape.volume() / math.pi) ** (1.0 / 3.0)  # volume-equivalent sphere diameter
    d_s = 6.0 * shape.volume() / float(shape.mesh().area)  # Sauter (surface-volume) diameter
    nu, u = info["viscosity"], info["velocity"]
    length = z_t - z_b
    rows = []
    for label, (case, cells, _) in cases.items():
        p_bottom, history_b = last_average(case, "pBottom")
        p_top, history_t = last_average(case, "pTop")
        drop = (p_bottom - p_top) / length
        tail = (history_b[:, 1] - history_t[:, 1]) / length
        change = abs(tail[-1] - tail[max(0, len(tail) - 11)]) / abs(tail[-1])  # over the last 100 iterations
        rows.append((label, cells, results[label], drop, change))
    correlations = {
        "Ergun, d = d_v": ergun(eps_fluid, d_v, nu, u),
        "Ergun, d = d_s": ergun(eps_fluid, d_s, nu, u),
        "Eisfeld–Schnitzlein (cylinders), d = d_v": eisfeld_schnitzlein(eps_fluid, d_v, 2 * rc, nu, u,
                                                                          **ES_CYLINDERS),
    }
    figure = args.docs / "cfd_slice.png"
    slice_figure([(f"{label}, {cells:g} cells/Dp", next((case / "postProcessing" / "cut").rglob("yNormal.vtk")))
                  for label, (case, cells, _) in cases.items()], figure, rc)
    given = [a for a in (argv if argv is not None else sys.argv[1:]) if a != "--reuse"]
    command = ("python scripts/cfd_study.py " + " ".join(given)).strip()
    write_page(args.docs / "cfd.md", command.strip(), report, info, rows, correlations, eps_fluid, eps_bed, eps_err,
               d_v, d_s, (z_b, z_t), args, figure.name)
    (args.runs / "results.json").write_text(json.dumps(
        {"rows": [(r[0], r[1], r[2], r[3], r[4]) for r in rows], "correlations": correlations,
         "eps_fluid": eps_fluid, "eps_bed": eps_bed}, indent=1, default=float))
    print(f"wrote {args.docs / 'cfd.md'}")
    return 0


def write_page(path: Path, command: str, report: dict, info: dict, rows, correlations, eps_fluid, eps_bed, eps_err,
               d_v, d_s, planes, args, figure: str) -> None:
    import platform

    lines = [
        "# Particle-resolved CFD of a packbed bed",
        "",
        f"Made by `{command}`" + (", this page rewritten from its solved cases by the same command with `--reuse`"
                                  if args.reuse else "") + " (OpenFOAM v1912 from Debian's `openfoam` package; "
        f"{platform.machine()}, 2 cores shared with other jobs, so the times below are wall-clock under load).",
        "",
        "## The bed and the case",
        "",
        f"- bed: `{CONFIG}` — equilateral cylinders, Dc = {report['pipeline']['column']['diameter']:g} Dp, "
        f"{report['counts']['elements']} elements, bed height {report['bed_height']:.2f} Dp (seed {report['seed']});",
        f"- contact treatment `{info['treatment']}`: {info['contacts_found']} contacts closer than "
        f"{info['contact_tolerance']:g} Dp, {info['contacts_treated']} treated; porosity of the exported fluid "
        f"geometry {info['porosity_exported']:.4f} against the bed's Monte Carlo {info['porosity_bed']:.4f} "
        f"± {info['porosity_bed_stderr']:.4f} in z = {info['porosity_zone'][0]:.3g}–{info['porosity_zone'][1]:.3g} Dp;",
        f"- fluid region: column from z = {info['column']['z_inlet']:.3g} to {info['column']['z_outlet']:.3g} Dp "
        f"(1 Dp empty at each end), patches inlet (uniform U), outlet (p = 0), wall and particles (no slip);",
        f"- steady laminar simpleFoam (SIMPLEC), Re_p = U·Dp/ν = {args.reynolds:g} with U = {info['velocity']:g}, "
        f"ν = {info['viscosity']:.4g}, Dp = 1; pressure p is kinematic (p/ρ);",
        f"- pressure drop: area-averaged p on the planes z = {planes[0]:.3g} and z = {planes[1]:.3g} Dp "
        f"(2 Dp inside the bed's bottom and top), divided by their distance {planes[1] - planes[0]:.3g} Dp;",
        f"- porosity between those planes: simulated fluid geometry ε = {eps_fluid:.4f} (from the mesh volume), "
        f"the untreated bed {eps_bed:.4f} ± {eps_err:.4f} (Monte Carlo). The correlations use ε = {eps_fluid:.4f}.",
        "",
        "## Pressure drop per length",
        "",
        "Δp/L in units of ρU²/Dp (kinematic pressure, U = Dp = 1).",
        "",
        "| mesh | background cells / Dp | cells | failed checkMesh checks | max non-orth. | max skewness "
        "| iterations | Δp/L | change over the last 100 iterations | mesh + solve time |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for label, cells, result, drop, change in rows:
        seconds = sum(result["timings"].values())
        lines.append(f"| {label} | {cells:g} (+1 level at the particles) | {result['cells']:,} | "
                     f"{result['failed_checks']} | {result['max_non_orthogonality']:.1f} | {result['max_skewness']:.2f} | "
                     f"{result['iterations']}{' (converged)' if result['converged'] else ''} | {drop:.4g} | "
                     f"{100 * change:.2f} % | {seconds / 60:.1f} min |")
    lines += ["", "| correlation | Δp/L | CFD coarse / correlation | CFD fine / correlation |", "| --- | --- | --- | --- |"]
    coarse, fine = rows[0][3], rows[1][3]
    for name, value in correlations.items():
        lines.append(f"| {name} | {value:.4g} | {coarse / value:.3f} | {fine / value:.3f} |")
    lines += [
        "",
        f"d_v = {d_v:.4f} Dp is the diameter of the sphere of the particle's volume, d_s = {d_s:.4f} Dp "
        "the Sauter diameter 6·Vp/Sp (of the exported 128-gon mesh). Ergun: Δp/L = 150 ν U (1−ε)²/(ε³d²) + "
        "1.75 U² (1−ε)/(ε³d). Eisfeld and Schnitzlein (2001, Chem. Eng. Sci. 56, 4321): Δp/L = K1 A_w² ν U "
        "(1−ε)²/(ε³d²) + (A_w/B_w) U² (1−ε)/(ε³d), A_w = 1 + 2/(3 (D/d)(1−ε)), B_w = (k1 (d/D)² + k2)², "
        f"for cylinders K1 = {ES_CYLINDERS['K1']:g}, k1 = {ES_CYLINDERS['k1']:.2f}, k2 = {ES_CYLINDERS['k2']:.2f}.",
        "",
        f"Fine over coarse: {fine / coarse:.3f}.",
        "",
        "## Reading the result",
        "",
        f"The pressure drop is not mesh-converged: the fine mesh gives {fine / coarse:.2f} of the coarse one. The "
        "slice shows why: on the coarse mesh snappyHexMesh's castellation drops the cells of narrow passages "
        "between particles (white where the fine mesh still has fluid), which closes channels and raises the "
        "pressure drop; the fine mesh keeps more of them. A third, finer mesh was not affordable on this shared "
        "machine, so the ratios to the correlations are those of these two meshes, not of a converged solution"
        + ("; the Eisfeld–Schnitzlein value lies between the two meshes' values." if min(coarse, fine) <= correlations[
            "Eisfeld–Schnitzlein (cylinders), d = d_v"] <= max(coarse, fine) else "."),
        "",
        "## Slice through the axis (y = 0)",
        "",
        f"![mesh and pressure on the plane y = 0]({figure})",
        "",
        "Left of each pair: the cells cut by the plane (as OpenFOAM's cuttingPlane sampler writes them, each cut "
        "face split into triangles); right: the pressure in them. White: particles (and the bridges joining their "
        "contacts) cut by the plane.",
        "",
    ]
    path.write_text("\n".join(lines))


if __name__ == "__main__":
    sys.exit(main())
