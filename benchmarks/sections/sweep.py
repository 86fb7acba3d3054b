"""Ensembles on Dask: 8 C1 fast members as a sweep on 1 and on 2 local workers, and each against a plain run.

The members are ``configs/paper/c1.yaml`` with ``settle.preset: fast`` (the
case file's fixed step dropped so the preset decides it), seeds 101-108,
analysed by ``geometric`` only (the fill is what a sweep schedules). Timed,
in this order: every member pipeline as a plain ``packbed run`` in a fresh
process, one after the other (the baseline, interpreter start included), then
the same runs two at a time (no Dask: what the two cores allowed while they ran), then
``packbed sweep --workers 1`` and ``--workers 2`` into fresh directories (a
local cluster, its start included), in the order 1, 2, 2, 1, repeated (three
times at the full scale). Throughput
ratio: the 1-worker sweeps' wall time over the 2-worker sweeps'. Scheduling
overhead per member: the mean 1-worker sweep's wall time minus the plain
runs' total, over the members (negative where a sweep's members, run in
worker processes that loaded packbed once, skip the start each plain run
pays). benchmarks/sweep_throughput.py measures the same ratio on C1 fast and
C1 published members.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..fills import Context
from ..report import fmt, reduced, table, verdict
from ..settings import ROOT, Scale

NAME = "sweep"
MEMBERS = 8
#: Fill height of the members per scale (None: the case file's 20 Dp)
FILL = {"smoke": 1.0, "quick": 8.0, "full": None}
PACKBED = [sys.executable, "-m", "packbed.cli"]
TARGET_RATIO = 1.8
#: The sweeps' order: this machine's speed drifts by ±10 % over minutes, and 1, 2, 2, 1 cancels a steady drift
#: in the ratio of the sums, where one of each would take the drift for the ratio. Repeated, because two runs
#: of one commit with it once read 1.80x and 1.78x, and two with it twice 1.87x and 1.74x: single runs of one
#: bed varied by up to 40 % that day, so the full scale takes a third round against the noise.
ROUND = (1, 2, 2, 1)
ROUNDS = {"smoke": 1, "quick": 2, "full": 3}


def _sweep_file(folder: Path, fill: float | None) -> Path:
    data = {
        "name": "bench-c1-fast",
        "pipeline": str(ROOT / "configs" / "paper" / "c1.yaml"),
        "seeds": {"start": 101, "count": MEMBERS},
        "unset": ["settle.step"],
        "set": {"settle.preset": "fast", "analysers": ["geometric"],
                **({"stop.fill_height": fill} if fill is not None else {})},
    }
    path = folder / "bench.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _timed_two_at_a_time(commands: list[list[str]]) -> float:
    """Wall seconds of ``commands`` run two at a time, each as its own process: what the cores give without Dask."""
    start = time.perf_counter()
    with ThreadPoolExecutor(max_workers=2) as pool:
        list(pool.map(_timed, commands))  # a thread only waits on its process; a failed run raises here
    return time.perf_counter() - start


def _timed(args: list[str], env: dict[str, str] | None = None) -> float:
    start = time.perf_counter()
    done = subprocess.run(args, capture_output=True, text=True, stdin=subprocess.DEVNULL, env=env)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(args[2:4])} failed ({done.returncode}): {done.stderr.strip()[-400:]}")
    return seconds


def _timed_sweep(args: list[str], env: dict[str, str] | None = None, cwd: Path | None = None) -> dict[str, float]:
    """Wall seconds of one ``packbed sweep``, split by its progress lines (read as they come) into its start
    (launch to the cluster's line: the sweep's imports, the members' check, its cluster's start and the
    workers' set-up), its members (to the last member's line) and its end (to the process's exit)."""
    start = time.perf_counter()
    cluster = last = None
    child = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                             stdin=subprocess.DEVNULL, env=env, cwd=cwd)
    tail = []
    for line in child.stderr:
        now = time.perf_counter() - start
        text = line.strip()
        if text.startswith("Dask: "):
            cluster = now
        elif text.startswith("[") and "] " in text:  # a member's line ("[k done / ...] id ran in ...")
            last = now
        tail = (tail + [line])[-20:]
    child.wait()
    wall = time.perf_counter() - start
    if child.returncode != 0 or cluster is None or last is None:
        raise RuntimeError(f"{' '.join(args[2:4])} failed ({child.returncode}): {''.join(tail).strip()[-400:]}")
    return {"wall": wall, "start": cluster, "members": last - cluster, "end": wall - last}


def measure(ctx: Context) -> dict[str, Any]:
    fill = FILL[ctx.scale.name]
    load = {"before": os.getloadavg()}
    with tempfile.TemporaryDirectory(prefix="packbed-bench-sweep-") as tmp:
        tmp = Path(tmp)
        file = _sweep_file(tmp, fill)
        # the member files, exactly as the sweeps run them (no cluster: --check writes nothing, so prepare here)
        from packbed.sweep.spec import load_sweep
        from packbed.sweep.run import prepare

        prepare(load_sweep(file, ctx.plugins), tmp / "members")
        pipelines = sorted((tmp / "members" / "base").glob("seed-*.yaml"))
        _timed([*PACKBED, "run", str(pipelines[0]), "--out", str(tmp / "warm"), "--quiet"])  # kernels loaded once
        plain = []
        for index, pipeline in enumerate(pipelines):
            plain.append(_timed([*PACKBED, "run", str(pipeline), "--out", str(tmp / "plain" / str(index)), "--quiet"]))
            ctx.log(f"  plain run {index + 1}/{len(pipelines)}: {plain[-1]:.2f} s")
        # the same runs two at a time, no Dask: the throughput ratio the two cores allow
        paired = _timed_two_at_a_time([[*PACKBED, "run", str(p), "--out", str(tmp / "paired" / str(i)), "--quiet"]
                                       for i, p in enumerate(pipelines)])
        ctx.log(f"  plain runs two at a time: {paired:.2f} s")
        elements = [json.loads((tmp / "plain" / str(i) / "report.json").read_text())["counts"]["elements"]
                    for i in range(len(pipelines))]
        fills = [json.loads((tmp / "plain" / str(i) / "report.json").read_text())["timings"]["fill"]
                 for i in range(len(pipelines))]
        phases: dict[int, list[dict[str, float]]] = {1: [], 2: []}
        order = ROUND * ROUNDS[ctx.scale.name]
        for turn, workers in enumerate(order):
            out = tmp / f"sweep{workers}-{turn}"
            timed = _timed_sweep([*PACKBED, "sweep", str(file), "--out", str(out), "--workers", str(workers)])
            phases[workers].append(timed)
            ctx.log(f"  sweep on {workers} worker(s): {timed['wall']:.2f} s (start {timed['start']:.2f}, members "
                    f"{timed['members']:.2f}, end {timed['end']:.2f})")
            status = json.loads((out / "sweep_status.json").read_text())
            if any(s["status"] != "done" for s in status.values()):
                raise RuntimeError(f"sweep on {workers} workers: not every member finished")
            for i, pipeline in enumerate(pipelines):  # a member is the bed of the plain run
                a = np.load(out / "base" / pipeline.stem / "bed.npz")
                b = np.load(tmp / "plain" / str(i) / "bed.npz")
                if not all(np.array_equal(a[k], b[k]) for k in a.files):
                    raise RuntimeError(f"{pipeline.stem}: the sweep's bed differs from the plain run's")
            shutil.rmtree(out, ignore_errors=True)
        shutil.rmtree(tmp / "plain", ignore_errors=True)
        shutil.rmtree(tmp / "paired", ignore_errors=True)
    load["after"] = os.getloadavg()
    walls = {workers: [timed["wall"] for timed in runs] for workers, runs in phases.items()}
    total_plain = float(sum(plain))
    return {
        "members": len(plain), "fill_height": fill if fill is not None else 20.0, "elements": elements,
        "plain_seconds": plain, "plain_total": total_plain, "plain_median": float(np.median(plain)),
        "plain_two_at_a_time": paired, "plain_ratio": total_plain / paired,
        "fill_seconds_median": float(np.median(fills)),
        "sweep_seconds": {str(k): float(np.mean(v)) for k, v in walls.items()},
        "sweep_runs": {str(k): v for k, v in walls.items()}, "order": list(order),
        "ratio": float(sum(walls[1]) / sum(walls[2])),
        "sweep_phases": {str(k): {part: float(np.mean([p[part] for p in v])) for part in ("start", "members", "end")}
                         for k, v in phases.items()},
        "members_ratio": float(sum(p["members"] for p in phases[1]) / sum(p["members"] for p in phases[2])),
        "overhead_per_member": (float(np.mean(walls[1])) - total_plain) / len(plain),
        "cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
        "load": {k: [round(x, 2) for x in v] for k, v in load.items()},
        "command": "packbed sweep BENCH.yaml --out <tmp> --workers 1|2 (BENCH.yaml: configs/paper/c1.yaml, "
                   f"preset fast, seeds 101-{100 + MEMBERS}, geometric only"
                   + (f", stop.fill_height {fill:g}" if fill is not None else "") + ")",
    }


def targets(res: dict[str, Any], scale: Scale) -> list[tuple[str, str, str, str]]:
    sw = res[NAME]
    ok = sw["ratio"] >= TARGET_RATIO
    note = reduced(scale)
    return [(f"sweep of {sw['members']} C1 fast members: 2 workers ≥ {TARGET_RATIO}× the throughput of 1",
             f"{sw['ratio']:.2f}× ({fmt(sw['sweep_seconds']['1'])} s vs {fmt(sw['sweep_seconds']['2'])} s wall"
             + (f", mean of {len(sw['sweep_runs']['1'])} each" if "sweep_runs" in sw else "") + ", "
             f"{sw['cores']} cores, load {sw['load']['before'][0]:.1f} before"
             + (f"; plain runs two at a time: {sw['plain_ratio']:.2f}×" if "plain_ratio" in sw else "") + ")",
             verdict(ok, note), "not measured")]


def page(res: dict[str, Any], scale: Scale) -> str:
    sw = res[NAME]
    rows = [["plain `packbed run`, one after the other", fmt(sw["plain_total"]), fmt(sw["plain_total"] / sw["members"]), "–"],
            *([["plain `packbed run`, two at a time", fmt(sw["plain_two_at_a_time"]),
                fmt(sw["plain_two_at_a_time"] / sw["members"]), "–"]] if "plain_two_at_a_time" in sw else []),
            ["`packbed sweep --workers 1`", fmt(sw["sweep_seconds"]["1"]), fmt(sw["sweep_seconds"]["1"] / sw["members"]),
             fmt(sw["overhead_per_member"])],
            ["`packbed sweep --workers 2`", fmt(sw["sweep_seconds"]["2"]), fmt(sw["sweep_seconds"]["2"] / sw["members"]), "–"]]
    load = sw["load"]
    return "\n".join([
        "## Ensembles on Dask",
        "",
        f"`{sw['command']}`. {sw['members']} members of C1 with the fast preset, filled to "
        f"{sw['fill_height']:g} Dp ({min(sw['elements'])}–{max(sw['elements'])} elements; median fill "
        f"{fmt(sw['fill_seconds_median'])} s, median plain run {fmt(sw['plain_median'])} s with the interpreter start). "
        "Each sweep starts its own local cluster (counted). Every member's bed was checked equal, array for array, "
        "to its plain run's.",
        "",
        table(["how", "wall / s", "per member / s", "overhead per member / s"], rows),
        "",
        (f"The sweeps ran in the order {', '.join(map(str, sw['order']))} workers (wall s: "
         + ", ".join(f"{w}: {' and '.join(fmt(x) for x in sw['sweep_runs'][str(w)])}" for w in (1, 2))
         + "), so a steady drift of the machine's speed cancels in the ratio of the sums. " if "sweep_runs" in sw else "")
        + f"Throughput ratio, 2 workers over 1: **{sw['ratio']:.2f}×** (target {TARGET_RATIO}×)"
        + (f"; the same plain runs two at a time against one after the other, no Dask: {sw['plain_ratio']:.2f}×, "
           "what the cores allowed while they ran (before the sweeps: the machine's drift since is not cancelled "
           "in it)" if "plain_ratio" in sw else "") + ". Scheduling "
        f"overhead per member against a plain run: {fmt(sw['overhead_per_member'])} s (the mean 1-worker sweep's "
        "wall time minus the plain runs', over the members: the cluster's start, task hand-off and lock, less the "
        "start a member in a set-up worker process does not pay, which a plain run does). "
        + (_phases_text(sw) if "sweep_phases" in sw else "")
        + f"This machine has {sw['cores']} cores; load average (1/5/15 min) {' / '.join(map(str, load['before']))} "
        f"before and {' / '.join(map(str, load['after']))} after. Where other work holds the cores, "
        "2 workers cannot show the ratio an idle 2-core machine would; this is what was measured.",
    ])


def _phases_text(sw: dict[str, Any]) -> str:
    ph = sw["sweep_phases"]
    return (f"Where a sweep's time goes (means; from its progress lines as they came): its start, launch to the "
            f"cluster's line (the sweep's imports, the check of every member's pipeline, the cluster's worker "
            f"processes started and set up), "
            f"{fmt(ph['1']['start'])} s on 1 worker and {fmt(ph['2']['start'])} s on 2; its members, to the last "
            f"member's line, {fmt(ph['1']['members'])} s and {fmt(ph['2']['members'])} s, a ratio of "
            f"{sw['members_ratio']:.2f}× beside the {sw['plain_ratio']:.2f}× of plain runs two at a time; its end, "
            f"to the exit, {fmt(ph['1']['end'])} s and {fmt(ph['2']['end'])} s. The start is paid once per sweep, "
            "alike on 1 worker and on 2, so it lowers the whole sweep's ratio below its members'. ")


def figures(res: dict[str, Any], directory) -> None:
    """No figure: three wall times read best as a table."""
