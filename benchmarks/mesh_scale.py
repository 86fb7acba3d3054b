"""Cost of a mesh kind with a drawn scale against the same mesh at one fixed scale (CPU and wall per element).

    python benchmarks/mesh_scale.py [elements]      # default 30; the bean of configs/examples, Dc 4, fast

Each fill is timed whole (pipeline build, grids, markers, settling), a fixed fill before and after the
drawn one so the machine's load shows; the parameter store's size is the memory the bed's kernels hold.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

BEAN = REPO / "configs" / "examples" / "meshes" / "bean.stl"


def pipeline(scale, n: int) -> dict:
    return {"name": "mesh-scale", "seed": 5, "column": {"diameter": 4.0},
            "particles": [{"shape": "mesh", "file": str(BEAN), "scale": scale, "markers": 750}],
            "stages": [{"name": "gravity", "forces": ["gravity"]}], "settle": {"preset": "fast"},
            "stop": {"fill_height": None, "max_elements": n}, "analysers": []}


def main(argv: list[str]) -> int:
    from packbed.engine import Run
    from packbed.plugin.manager import load_plugins
    from packbed.pipeline import build_pipeline

    # argparse, so --help prints this and a bad count is one line (not a ValueError's traceback)
    parser = argparse.ArgumentParser(prog="mesh_scale.py", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("elements", nargs="?", type=int, default=30, help="elements per fill (default 30)")
    args = parser.parse_args(argv)
    if args.elements < 1:
        parser.error(f"elements must be at least 1, got {args.elements}")
    n = args.elements
    plugins = load_plugins()
    drawn = {"distribution": "uniform", "min": 0.8, "max": 1.2}
    for label, scale in (("warm-up", 1.0), ("fixed", 1.0), ("drawn", drawn), ("fixed", 1.0)):
        t0, c0 = time.perf_counter(), time.process_time()
        run = Run(build_pipeline(pipeline(scale, n), "mesh-scale.yaml", lambda key: None, plugins), plugins)
        bed = run.fill()
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        print(f"{label:8s} {len(bed)} elements: {1e3 * cpu / len(bed):7.1f} ms CPU, {1e3 * wall / len(bed):7.1f} ms wall "
              f"per element; parameter store {run.geometry._param_used * 8 / 1e6:.0f} MB", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
