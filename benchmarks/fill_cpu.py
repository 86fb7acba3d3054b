"""CPU seconds of one reference scene's fill (benchmarks/bed_hash.py), compiled kernels loaded first.

For before/after ratios of a kernel change on a shared machine: run it for
each tree in turn, several times, and compare CPU seconds (less sensitive to
other processes than wall time). The first element is settled before the
clock starts, so compilation or cache loading is not counted.

    python benchmarks/fill_cpu.py c6_fast 1.5     # scene, fill height in Dp
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bed_hash  # noqa: E402


def main(argv: list[str]) -> int:
    from packbed.engine import Run
    from packbed.plugin.manager import load_plugins
    from packbed.pipeline import build_pipeline

    name = argv[0] if argv else "c6_fast"
    plugins = load_plugins()
    data, file = bed_hash.scene_data(name)
    if len(argv) > 1:
        data["stop"]["fill_height"] = float(argv[1])
    run = Run(build_pipeline(data, file, lambda key: None, plugins), plugins)
    run.step_element()  # compile or load the kernels outside the timing
    wall, cpu = time.perf_counter(), time.process_time()
    bed = run.fill()
    print(f"{name}: {len(bed)} elements, wall {time.perf_counter() - wall:.2f} s, "
          f"cpu {time.process_time() - cpu:.2f} s, hash {bed_hash.bed_hash(bed)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
