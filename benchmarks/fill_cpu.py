"""CPU seconds of one reference scene's fill (benchmarks/bed_hash.py), compiled kernels loaded first.

For before/after ratios of a kernel change on a shared machine: run it for
each tree in turn, several times, and compare CPU seconds (less sensitive to
other processes than wall time). The first element is settled before the
clock starts, so compilation or cache loading is not counted.

    python benchmarks/fill_cpu.py c6_fast 1.5     # scene, fill height in Dp
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bed_hash  # noqa: E402


def main(argv: list[str]) -> int:
    from packbed.engine import Run
    from packbed.plugin.manager import load_plugins
    from packbed.pipeline import build_pipeline

    # argparse, so --help prints this and a misspelt scene is one line naming the scenes (not a KeyError)
    parser = argparse.ArgumentParser(prog="fill_cpu.py", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scene", nargs="?", default="c6_fast", choices=sorted(bed_hash.SCENES), metavar="SCENE",
                        help=f"a reference scene of benchmarks/bed_hash.py (default c6_fast): {', '.join(sorted(bed_hash.SCENES))}")
    parser.add_argument("fill_height", nargs="?", type=float, default=None,
                        help="fill height in Dp instead of the scene's")
    args = parser.parse_args(argv)
    name = args.scene
    plugins = load_plugins()
    data, file = bed_hash.scene_data(name)
    if args.fill_height is not None:
        data["stop"]["fill_height"] = args.fill_height
    run = Run(build_pipeline(data, file, lambda key: None, plugins), plugins)
    run.step_element()  # compile or load the kernels outside the timing
    wall, cpu = time.perf_counter(), time.process_time()
    bed = run.fill()
    print(f"{name}: {len(bed)} elements, wall {time.perf_counter() - wall:.2f} s, "
          f"cpu {time.process_time() - cpu:.2f} s, hash {bed_hash.bed_hash(bed)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
