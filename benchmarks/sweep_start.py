"""Where a local sweep's start goes, step by step, in a fresh interpreter (docs/ensembles.md).

Times, with ``time.perf_counter()``, what ``packbed sweep`` does before its
first member on the sweep section's own file (8 C1 fast members): the
imports, the plugins, the check of every group's pipeline, writing the
members, Dask's import and the local cluster. Then the cluster's own costs:
its start with Dask's dashboard started eagerly (bokeh imported), the first
and the next request for the lazily started one, the hand-off of a task to a
worker, and the CPU an idle two-worker cluster uses. Run it two or three
times: the first imports also read files the operating system may not have
cached.

    python benchmarks/sweep_start.py
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

START = time.perf_counter()
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def cpu() -> float:
    times = os.times()
    return times.user + times.system


def sleep_task(seconds: float) -> tuple[float, float]:
    began = time.perf_counter()
    time.sleep(seconds)
    return began, time.perf_counter()


def hand_off(cluster, workers: int) -> float:
    """Median milliseconds from a task's end to the start of the next one on the freed worker (twelve 0.5 s tasks)."""
    futures = [cluster.client.submit(sleep_task, 0.5, pure=False) for _ in range(12)]
    spans = sorted(future.result() for future in futures)
    ends = sorted(end for _, end in spans)
    gaps = sorted(began - end for (began, _), end in zip(spans[workers:], ends[:-workers]))
    return 1000 * gaps[len(gaps) // 2]


def main() -> int:
    steps: list[tuple[str, float]] = []
    last = START

    def step(name: str) -> None:
        nonlocal last
        now = time.perf_counter()
        steps.append((name, now - last))
        last = now

    import click  # noqa: F401

    step("click")
    import numba  # noqa: F401

    step("numba")
    import packbed.cli  # noqa: F401

    step("packbed.cli")
    from packbed.manager import get_plugins

    plugins = get_plugins()
    step("plugins")
    import trimesh  # noqa: F401  (what the shape contract check's mesh needs)

    step("trimesh")
    from benchmarks.sections.sweep import _sweep_file
    from packbed.sweep.spec import load_sweep

    with tempfile.TemporaryDirectory(prefix="packbed-sweep-start-") as tmp:
        file = _sweep_file(Path(tmp), None)
        step("(the sweep file)")
        sweep = load_sweep(file, plugins)
        step("check")
        from packbed.sweep.run import Cluster, prepare

        prepare(sweep, Path(tmp) / "members")
        step("members written")
    import distributed  # noqa: F401

    step("distributed")
    cluster = Cluster(None, 2)
    step("cluster")
    print("start, s: " + " | ".join(f"{name} {seconds:.2f}" for name, seconds in steps)
          + f" | total {last - START:.2f}")
    try:  # the idle cost first: an opened dashboard keeps sessions that update themselves
        used = cpu()
        time.sleep(10.0)
        print(f"idle two-worker cluster: {cpu() - used:.2f} CPU s in 10 s")
        print(f"hand-off to the next task, 2 workers: median {hand_off(cluster, 2):.1f} ms")
        import urllib.request

        began = time.perf_counter()
        urllib.request.urlopen(cluster.dashboard, timeout=60).read()
        first = time.perf_counter() - began
        began = time.perf_counter()
        urllib.request.urlopen(cluster.dashboard, timeout=60).read()
        print(f"dashboard on first request: first page {first:.2f} s, next {time.perf_counter() - began:.2f} s")
    finally:
        cluster.close()
    cluster = Cluster(None, 1)
    try:
        print(f"hand-off to the next task, 1 worker: median {hand_off(cluster, 1):.1f} ms")
    finally:
        cluster.close()
    # in a fresh interpreter: here bokeh is imported by now
    import subprocess

    eager = subprocess.run([sys.executable, "-c", EAGER], capture_output=True, text=True, check=True)
    print(f"cluster start with Dask's dashboard started with it (bokeh imported), after Dask's import: "
          f"{float(eager.stdout):.2f} s")
    return 0


EAGER = """
import logging, time
from distributed import Client, LocalCluster
began = time.perf_counter()
cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address="127.0.0.1:0",
                       silence_logs=logging.ERROR, memory_limit=0)
client = Client(cluster)
print(time.perf_counter() - began)
client.close()
cluster.close()
"""


if __name__ == "__main__":
    sys.exit(main())
