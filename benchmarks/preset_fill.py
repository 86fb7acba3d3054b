"""One case filled with one preset to N elements: CPU per element, steps, capped elements, overlaps, and the
elements that took the most steps. For before/after checks of a contact-model change, where a single element
at the step cap can be half the cost of a fill.

    python benchmarks/preset_fill.py c4 300                  # configs/paper/c4.yaml, exact preset, seed of the file
    python benchmarks/preset_fill.py raschig_rings 150 --preset exact --seed 3   # configs/examples/raschig_rings.yaml
    python benchmarks/preset_fill.py c4 300 --tolerance 1e-3  # the exact contact model's tolerance (default 1e-4 Dp)
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("case", help="a pipeline of configs/paper (c1 ... c6) or configs/examples, by its stem")
    parser.add_argument("elements", type=int)
    parser.add_argument("--preset", default="exact")
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--tolerance", type=float, default=None,
                        help="the exact contact model's tolerance, in Dp (settle.contact: {model: exact, tolerance: ...})")
    args = parser.parse_args(argv)

    from packbed.plugin.analyser import AnalysisContext
    from packbed.runs.analysis import run_analysers
    from packbed.engine import Run
    from packbed.plugin.manager import load_plugins
    from packbed.pipeline import build_pipeline
    from packbed.config.presets import with_preset
    from packbed.config.yamlio import load_yaml

    sys.path.insert(0, str(REPO / "benchmarks"))
    from bed_hash import bed_hash

    file = next(p for p in (REPO / "configs" / "paper" / f"{args.case}.yaml",
                            REPO / "configs" / "examples" / f"{args.case}.yaml") if p.is_file())
    data, _ = load_yaml(file)
    data = with_preset(data, args.preset)
    if args.tolerance is not None:
        data["settle"]["contact"] = {"model": "exact", "tolerance": args.tolerance}
    data["stop"] = {"fill_height": None, "max_elements": args.elements}
    data["analysers"] = [{"analyser": "overlap", "points": 750_000}]
    if args.seed is not None:
        data["seed"] = args.seed
    plugins = load_plugins()
    pipeline = build_pipeline(data, str(file), lambda key: None, plugins)
    run = Run(pipeline, plugins)
    run.step_element()  # compile or load the kernels outside the timing
    cpu = time.process_time()
    bed = run.fill()
    cpu = time.process_time() - cpu
    context = AnalysisContext(bed=run.bed(), geometry=run.geometry, fill_height=0.0, seed=pipeline.seed)
    overlap = run_analysers(pipeline.analysers, context)[0]["overlap"]
    steps = np.array([sum(stage["steps"] for stage in r["stages"]) for r in run.state.records])
    counts = run.counts()
    print(f"{args.case} {args.preset} seed {pipeline.seed}: {len(bed)} elements, {1e3 * cpu / (len(bed) - 1):.1f} CPU ms "
          f"per element (elements 2-{len(bed)}), {steps.mean():.0f} steps per element (median {np.median(steps):.0f}), "
          f"{counts['step_capped']} at the step cap, {counts['step_reversals']} step reversals; overlap mean "
          f"{100 * overlap['mean']:.4f} % Dp, max {100 * overlap['max']:.4f} % Dp; bed {bed_hash(bed)}")
    dearest = np.argsort(steps)[::-1][:5]
    print(f"  the 1 % dearest elements took {steps[dearest[:max(1, len(steps) // 100)]].sum() / steps.sum():.0%} "
          "of the steps; dearest (element: steps per stage):",
          ", ".join(f"{i}: {'/'.join(str(s['steps']) for s in run.state.records[i]['stages'])}" for i in dearest))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
