"""Where a local sweep's start goes, step by step, in a fresh interpreter (docs/ensembles.md).

Times, with ``time.perf_counter()``, what ``packbed sweep`` does before its
first member on the sweep section's own file (8 C1 fast members): the
imports, the plugins, the check of every group's pipeline, writing the
members, Dask's import and the local cluster. Then the cluster's own costs:
its start with Dask's dashboard started eagerly (bokeh imported), the first
and the next request for the lazily started one, the hand-off of a task to a
worker, and the CPU an idle two-worker cluster uses. Last, the real start
of ``packbed sweep`` (launch to its cluster's line), where the check runs in
a child process beside the sweep's own imports and cluster, against that
check alone (``packbed sweep --check``): the first is the second plus what
does not overlap; with ``--against CHECKOUT``, alternating with that
checkout's start too (another revision, made by ``git worktree add``; its
packages are put first on ``PYTHONPATH``). Run it two or three times: the
first imports also read files the operating system may not have cached.

    python benchmarks/sweep_start.py [--against CHECKOUT] [--repeats N]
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
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--against", type=Path, default=None, metavar="CHECKOUT",
                        help="also time the start of another revision's checkout (git worktree add DIR REV)")
    parser.add_argument("--repeats", type=int, default=5, help="real starts of each kind (default 5)")
    args = parser.parse_args()
    if args.against is not None and not (args.against / "packbed" / "sweep").is_dir():
        parser.error(f"--against {args.against}: not a packbed checkout (no packbed/sweep there)")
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
    from packbed.plugin.manager import get_plugins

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
    real_starts(_sweep_file, args.against, args.repeats)
    return 0


def real_starts(sweep_file, against: Path | None, repeats: int) -> None:
    """The real start of ``packbed sweep`` against the check alone, and against another checkout's start."""
    from statistics import median_high

    from benchmarks.sections.sweep import PACKBED, _timed

    runs: dict[str, list[float]] = {"this checkout": [], "--check alone": []}
    if against is not None:
        runs[f"{against.name}"] = []
    with tempfile.TemporaryDirectory(prefix="packbed-sweep-start-") as tmp:
        file = sweep_file(Path(tmp), 1.0)  # members of 1 Dp: the start is what is timed
        if against is not None:
            sweep_start(file, Path(tmp) / "warm", against)  # its kernels compiled into its own cache first
        for turn in range(repeats):
            order = list(runs) if turn % 2 == 0 else list(reversed(runs))  # alternating: the machine drifts
            for name in order:
                if name == "--check alone":
                    runs[name].append(_timed([*PACKBED, "sweep", "--check", str(file)]))
                else:
                    runs[name].append(sweep_start(file, Path(tmp) / f"out{turn}", None if name == "this checkout"
                                                  else against))
    for name, values in runs.items():
        what = ("'packbed sweep --check', to its exit" if name == "--check alone" else
                f"'packbed sweep' (2 workers) of {name}, launch to the cluster's line")
        print(f"{what}: median {median_high(values):.2f} s, mean {sum(values) / len(values):.2f} s")
    print(f"({repeats} of each, alternating)")


def sweep_start(file: Path, out: Path, checkout: Path | None) -> float:
    """Seconds to the cluster's line; ``checkout``: another revision's packbed, its packages put first on the path."""
    import shutil

    from benchmarks.sections.sweep import PACKBED, _timed_sweep

    env = dict(os.environ)
    if checkout is not None:
        env["PYTHONPATH"] = os.pathsep.join(str(checkout / part) for part in ("", "shapes", "plugins"))
    shutil.rmtree(out, ignore_errors=True)
    # cwd outside any checkout: 'python -m' puts it first on the path, before PYTHONPATH
    return _timed_sweep([*PACKBED, "sweep", str(file), "--out", str(out), "--workers", "2"], env=env,
                        cwd=out.parent)["start"]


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
