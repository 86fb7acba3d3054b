"""The pores analyser's cost and its resolution's effect (docs/pores.md, docs/performance.md "Pores analyser").

    python benchmarks/pores_study.py [--work DIR] [--resolutions 8,10,15,20,30] [--c1 20]

Needs the extra (``pip install 'packbed[pores]'``). Fills, into ``--work`` (default ``runs/pores_study``,
reused when already there), a C1 bed (configs/paper/c1.yaml, fast preset) and a small dense sphere bed
(configs/examples/spheres.yaml filled to 10 Dp: Dc = 5, window z 2–8 Dp), then runs the analyser once per
resolution, each in a fresh interpreter so that its peak resident memory is its own: the C1 bed at ``--c1``
voxels per Dp (the issue's target: 2 minutes and 4 GiB), the sphere bed at each of ``--resolutions`` (the diffusion solve at the same resolution, up to 20), and on the
sphere bed the network permeability under three conduit models (how much k owes to that choice). Prints the
Markdown tables the pages hold.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def fill(work: Path, name: str, source: Path, overrides: dict) -> Path:
    """The run directory of ``source`` with ``overrides`` (fast preset), filled unless it is there."""
    import yaml

    out = work / name
    if (out / "report.json").is_file():
        return out
    data = yaml.safe_load(source.read_text())
    data.update(overrides)
    data["analysers"] = ["montecarlo"]
    work.mkdir(parents=True, exist_ok=True)
    pipeline = work / f"{name}.yaml"
    pipeline.write_text(yaml.safe_dump(data, sort_keys=False))
    subprocess.run([sys.executable, "-m", "packbed.cli", "run", str(pipeline), "--out", str(out), "--preset", "fast",
                    "--quiet", "--force"], check=True, stdout=subprocess.DEVNULL)
    return out


def one(run_dir: str, voxels_per_dp: float, conduits: bool, diffusion: float) -> dict:
    """In the child: the analyser on the run's bed, timed, with the peak resident memory it added."""

    import packbed
    from packbed.plugin.analyser import AnalysisContext
    from packbed.plugin.manager import get_plugins
    from packbed.solids.geometry import BedGeometry
    from packbed_plugins.pores import Pores

    plugins = get_plugins()
    run = packbed.load_run(run_dir, plugins=plugins)
    bed = run.bed
    context = AnalysisContext(bed, BedGeometry.from_bed(bed, bed.shapes(plugins)),
                              float(bed.meta.get("fill_height") or 0.0), int(run.seed))
    import porespy  # noqa: F401  (imported before the baseline: its import is not the analysis's memory)
    import openpnm  # noqa: F401

    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    start, cpu = time.perf_counter(), time.process_time()
    result = Pores(voxels_per_dp=voxels_per_dp, diffusion_voxels_per_dp=diffusion).analyse(context)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    keep = ("voxels", "memory_estimate", "porosity", "montecarlo_porosity", "a_v", "permeability", "kozeny_carman",
            "permeability_ratio", "tortuosity_geometric", "tortuosity_diffusive", "z_min", "z_max", "seconds", "error",
            "diffusion_voxels_per_dp")
    out = {k: result.get(k) for k in keep}
    out.update({"wall": wall, "cpu": cpu, "baseline": before, "peak": peak, "elements": len(bed),
                "psd_mean": result["psd"]["mean"], "pores": result["network"]["pores_kept"],
                "throats": result["network"]["throats_kept"], "narrowed": result["network"]["throats_narrowed"]})
    if conduits:
        out["conduits"] = conduit_models(context, result, voxels_per_dp)
    return out


def conduit_models(context, result, voxels_per_dp: float) -> list[dict]:
    """The network permeability of the same SNOW2 network under three conduit models."""
    import numpy as np
    import openpnm as op
    import porespy as ps

    from packbed_plugins.pores import grid, voxelise

    radius = context.geometry.column_radius
    xs, layers, h = grid(radius, result["z_min"], result["z_max"], voxels_per_dp)
    image, in_column = voxelise(context.geometry, radius, result["z_min"], layers, xs, h)
    area = float(in_column.sum()) * h * h
    snow = ps.networks.snow2(image.astype(np.int8), boundary_width=[0, 0, 3], voxel_size=h, parallel_kw=None)
    rows = []
    for pore, throat, model in (("inscribed", "inscribed", "spheres_and_cylinders"),
                                ("inscribed", "equivalent", "spheres_and_cylinders"),
                                ("equivalent", "inscribed", "cones_and_cylinders")):
        network = op.io.network_from_porespy(snow.network)
        health = op.utils.check_network_health(network)
        op.topotools.trim(network=network, pores=health["disconnected_pores"])
        network["pore.diameter"] = network[f"pore.{pore}_diameter"]
        ends = network["pore.diameter"][network["throat.conns"]].min(axis=1)
        network["throat.diameter"] = np.minimum(network[f"throat.{throat}_diameter"], 0.99 * ends)
        network.add_model(propname="throat.hydraulic_size_factors",
                          model=getattr(op.models.geometry.hydraulic_size_factors, model))
        network.regenerate_models()
        fluid = op.phase.Phase(network=network)
        fluid["pore.viscosity"] = 1.0
        fluid.add_model(propname="throat.hydraulic_conductance",
                        model=op.models.physics.hydraulic_conductance.generic_hydraulic)
        flow = op.algorithms.StokesFlow(network=network, phase=fluid)
        flow.set_value_BC(pores=network.pores("zmin"), values=1.0)
        flow.set_value_BC(pores=network.pores("zmax"), values=0.0)
        flow.run()
        coords = network["pore.coords"][:, 2]  # between the boundary pores, as the analyser's
        length = float(coords[network.pores("zmax")].mean() - coords[network.pores("zmin")].mean())
        k = float(flow.rate(pores=network.pores("zmin"))[0]) * length / area
        rows.append({"pore": pore, "throat": throat, "model": model, "permeability": k,
                     "ratio": k / result["kozeny_carman"]})
    return rows


def child(run_dir: Path, voxels_per_dp: float, conduits: bool = False, diffusion: float = 10.0) -> dict:
    command = [sys.executable, str(Path(__file__).resolve()), "--one", str(run_dir), str(voxels_per_dp),
               "--diffusion", str(diffusion)]
    if conduits:
        command.append("--conduits")
    done = subprocess.run(command, capture_output=True, text=True, check=True,
                          env={**os.environ, "PYTHONPATH": str(REPO)})
    return json.loads(done.stdout.strip().splitlines()[-1])


def load_average() -> str:
    return " / ".join(f"{x:.2f}" for x in os.getloadavg())


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--work", type=Path, default=REPO / "runs" / "pores_study")
    parser.add_argument("--resolutions", default="8,10,15,20,30")
    parser.add_argument("--c1", type=float, default=20.0, help="voxels per Dp of the C1 row (0: none)")
    parser.add_argument("--one", nargs=2, metavar=("RUN_DIR", "VOXELS_PER_DP"), help=argparse.SUPPRESS)
    parser.add_argument("--conduits", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--diffusion", type=float, default=10.0, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        print(json.dumps(one(args.one[0], float(args.one[1]), args.conduits, args.diffusion)))
        return 0
    from packbed_plugins.pores import missing_extra

    if missing_extra():
        print(f"needs the pores extra ({missing_extra()} is missing): pip install 'packbed[pores]'", file=sys.stderr)
        return 2
    loads = [load_average()]
    gib = 2**30
    if args.c1:
        c1 = fill(args.work, "c1", REPO / "configs" / "paper" / "c1.yaml", {})
        r = child(c1, args.c1)
        loads.append(load_average())
        stages = ", ".join(f"{k} {v:.1f}" for k, v in r["seconds"].items())
        print(f"C1 (fast preset, {r['elements']:,} elements), window z {r['z_min']:g}–{r['z_max']:g} Dp, "
              f"{args.c1:g} voxels per Dp ({r['voxels']:,} voxels; diffusion at {r['diffusion_voxels_per_dp']:g}):\n")
        print("| wall s | CPU s | peak memory over the baseline GiB | estimate GiB | stages (wall s) |")
        print("| --- | --- | --- | --- | --- |")
        print(f"| {r['wall']:.1f} | {r['cpu']:.1f} | {(r['peak'] - r['baseline']) / gib:.2f} | "
              f"{r['memory_estimate'] / gib:.2f} | {stages} |\n")
        print(f"ε image {r['porosity']:.4f} (Monte Carlo {r['montecarlo_porosity']:.4f}), k {r['permeability']:.3e} Dp², "
              f"Kozeny–Carman {r['kozeny_carman']:.3e} Dp² (ratio {r['permeability_ratio']:.3f}), τ geometric "
              f"{r['tortuosity_geometric']:.3f}, τ diffusive {r['tortuosity_diffusive']:.3f}\n")
    spheres = fill(args.work, "spheres", REPO / "configs" / "examples" / "spheres.yaml", {"stop": {"fill_height": 10.0}})
    rows = []
    for vpd in [float(x) for x in args.resolutions.split(",")]:
        # the small bed's diffusion solve at the image's own resolution, up to 20 (0.6 GiB here): its effect too
        r = child(spheres, vpd, conduits=vpd in (10.0, 20.0), diffusion=min(vpd, 20.0))
        rows.append((vpd, r))
    loads.append(load_average())
    r0 = rows[0][1]
    print(f"Spheres (configs/examples/spheres.yaml to 10 Dp, fast preset: Dc = 5, {r0['elements']} elements), window "
          f"z {r0['z_min']:g}–{r0['z_max']:g} Dp; Monte Carlo ε {r0['montecarlo_porosity']:.4f}, a_v {r0['a_v']:.3f} 1/Dp, "
          f"Kozeny–Carman k {r0['kozeny_carman']:.3e} Dp²:\n")
    print("| voxels/Dp | voxels | ε image | pores | throats narrowed | k Dp² | k / Kozeny–Carman | τ geometric | "
          "τ diffusive (voxels/Dp) | mean pore diameter Dp | wall s | CPU s | peak GiB |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for vpd, r in rows:
        print(f"| {vpd:g} | {r['voxels']:,} | {r['porosity']:.4f} | {r['pores']} | {r['narrowed']} of {r['throats']} | "
              f"{r['permeability']:.3e} | {r['permeability_ratio']:.3f} | {r['tortuosity_geometric']:.3f} | "
              f"{r['tortuosity_diffusive']:.3f} ({r['diffusion_voxels_per_dp']:g}) | {r['psd_mean']:.3f} | "
              f"{r['wall']:.1f} | {r['cpu']:.1f} | {(r['peak'] - r['baseline']) / gib:.2f} |")
    print("\nConduit models on the same SNOW2 network (pore and throat diameters, OpenPNM size-factor model):\n")
    print("| voxels/Dp | pores | throats | model | k Dp² | k / Kozeny–Carman |")
    print("| --- | --- | --- | --- | --- | --- |")
    for vpd, r in rows:
        for c in r.get("conduits") or ():
            print(f"| {vpd:g} | {c['pore']} | {c['throat']} | {c['model']} | {c['permeability']:.3e} | {c['ratio']:.3f} |")
    print(f"\nLoad average (1 / 5 / 15 min) at the start and after each part: {' → '.join(loads)}; "
          f"{os.cpu_count()} cores.")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(REPO))
    sys.exit(main(sys.argv[1:]))
