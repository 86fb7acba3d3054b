"""Start-up: ``packbed run configs/quickstart.yaml`` in a fresh process of this interpreter, with an empty
numba cache (cold: every kernel compiles) and with the cache the first cold run filled (warm)."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..fills import Context
from ..report import fmt, verdict
from ..settings import ROOT, Scale

NAME = "startup"

#: ``packbed`` as its console script runs it, but under the interpreter running the benchmark
PACKBED = [sys.executable, "-c", "import sys; from packbed.cli import main; sys.exit(main())"]


def measure(ctx: Context) -> dict[str, Any]:
    s = ctx.scale
    config = ROOT / "configs" / "quickstart.yaml"

    def once(cache_dir: Path, out: Path) -> tuple[float, float]:
        env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_dir)}
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        done = subprocess.run([*PACKBED, "run", str(config), "--out", str(out), "--quiet", "--force"],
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


def targets(res: dict[str, Any], scale: Scale) -> list[tuple[str, str, str, str]]:
    st = res[NAME]
    return [("start-up, warm cache ≤ 3 s", f"{fmt(st['warm_median'])} s wall, {fmt(st['warm_cpu_median'])} s "
             f"CPU (median of {len(st['warm'])})",
             verdict(st["warm_median"] <= 3.0), verdict(st["warm_cpu_median"] <= 3.0)),
            ("start-up, cold (kernels compiled) ≤ 30 s", f"{fmt(st['cold_median'])} s wall, "
             f"{fmt(st['cold_cpu_median'])} s CPU (median of {len(st['cold'])})",
             verdict(st["cold_median"] <= 30.0), verdict(st["cold_cpu_median"] <= 30.0))]


def page(res: dict[str, Any], scale: Scale) -> str:
    st = res[NAME]
    return (f"## Start-up\n\n`{st['command']}` in a fresh process. Cold: `NUMBA_CACHE_DIR` set to a new "
            f"empty directory, so every kernel compiles; warm: the cache the first cold run filled. Seconds: "
            f"cold {', '.join(f'{x:.2f}' for x in st['cold'])} (median {st['cold_median']:.2f}; CPU "
            f"{', '.join(f'{x:.2f}' for x in st['cold_cpu'])}); warm {', '.join(f'{x:.2f}' for x in st['warm'])} "
            f"(median {st['warm_median']:.2f}; CPU {', '.join(f'{x:.2f}' for x in st['warm_cpu'])}).")


def figures(res: dict[str, Any], directory) -> None:
    """No figure: a handful of seconds read best as numbers."""
