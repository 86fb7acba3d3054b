"""A sweep's throughput on 2 local workers against 1, on C1 members of realistic length (issue 27).

Two member kinds, each a sweep of ``--members`` seeds of ``configs/paper/c1.yaml``
(geometric analyser only: the fill is what a sweep schedules):

- *fast*: ``settle.preset: fast`` (the case file's fixed step dropped, so the preset decides it);
- *published*: the case file as shipped (fixed step, dt = 1e-3): about 90 s of filling per bed.

Each kind runs as ``packbed sweep --workers W`` into a fresh directory, in
the order 1, 2, 2, 1 (``--rounds`` times), which cancels a steady drift of
the machine's speed in the ratio of the sums; the sweep's whole wall time
counts (its check, its cluster's start and close). One plain ``packbed
run`` first loads the kernels into numba's cache, so no sweep compiles
them. Printed per kind: every sweep's wall time, and the ratio of the
1-worker sweeps' total wall time to the 2-worker sweeps' (2.0 would be
perfect scaling on two free cores). Every member's bed is checked equal to
the same member's bed in the other sweeps.

    python benchmarks/sweep_throughput.py                         # both kinds, 4 members, 1 round
    python benchmarks/sweep_throughput.py --kinds fast --rounds 2
    python benchmarks/sweep_throughput.py --fill-height 1 --members 2   # a smoke run of the script itself

Run it on a quiet machine: anything else running skews the ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
PACKBED = [sys.executable, "-m", "packbed.cli"]
ROUND = (1, 2, 2, 1)
KINDS = {
    "fast": {"unset": ["settle.step"], "set": {"settle.preset": "fast"}},
    "published": {"unset": [], "set": {}},
}


def sweep_file(folder: Path, kind: str, members: int, fill: float | None) -> Path:
    spec = KINDS[kind]
    data = {"name": f"throughput-c1-{kind}", "pipeline": str(ROOT / "configs" / "paper" / "c1.yaml"),
            "seeds": {"start": 101, "count": members}, "unset": spec["unset"],
            "set": {**spec["set"], "analysers": ["geometric"],
                    **({"stop.fill_height": fill} if fill is not None else {})}}
    path = folder / f"{kind}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def run(args: list[str]) -> float:
    start = time.perf_counter()
    done = subprocess.run(args, capture_output=True, text=True, stdin=subprocess.DEVNULL)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(args[2:])} failed ({done.returncode}): {done.stderr.strip()[-600:]}")
    return seconds


def beds(out: Path) -> dict[str, dict[str, np.ndarray]]:
    found = {}
    for bed in sorted(out.glob("*/seed-*/bed.npz")):
        with np.load(bed) as data:
            found[bed.parent.relative_to(out).as_posix()] = {k: data[k] for k in data.files}
    return found


def measure(kind: str, members: int, fill: float | None, rounds: int, tmp: Path) -> dict:
    file = sweep_file(tmp, kind, members, fill)
    first = tmp / kind / "member"
    from packbed.plugin.manager import get_plugins
    from packbed.sweep.run import prepare
    from packbed.sweep.spec import load_sweep

    prepare(load_sweep(file, get_plugins()), first)
    run([*PACKBED, "run", str(next((first / "base").glob("seed-*.yaml"))), "--out", str(tmp / kind / "warm"),
         "--quiet"])  # the kernels in numba's cache before anything is timed
    walls: dict[int, list[float]] = {1: [], 2: []}
    reference = None
    for turn, workers in enumerate(ROUND * rounds):
        out = tmp / kind / f"sweep{workers}-{turn}"
        seconds = run([*PACKBED, "sweep", str(file), "--out", str(out), "--workers", str(workers)])
        walls[workers].append(seconds)
        print(f"  {kind}: sweep of {members} members on {workers} worker(s): {seconds:.1f} s", flush=True)
        got = beds(out)
        if len(got) != members:
            raise SystemExit(f"{kind}: {len(got)} of {members} beds written")
        if reference is None:
            reference = got
        elif any(got[m].keys() != reference[m].keys() or
                 not all(np.array_equal(got[m][k], reference[m][k]) for k in got[m]) for m in got):
            raise SystemExit(f"{kind}: a member's bed differs between sweeps")
        shutil.rmtree(out, ignore_errors=True)
    ratio = sum(walls[1]) / sum(walls[2])
    return {"kind": kind, "members": members, "fill_height": fill, "walls": walls, "ratio": ratio}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kinds", default="fast,published", help="comma-separated: fast, published")
    parser.add_argument("--members", type=int, default=4, help="members per sweep (even: both workers busy)")
    parser.add_argument("--rounds", type=int, default=1, help="rounds of the order 1, 2, 2, 1")
    parser.add_argument("--fill-height", type=float, default=None, help="stop.fill_height (default: the case's)")
    parser.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = parser.parse_args()
    kinds = [k.strip() for k in args.kinds.split(",") if k.strip()]
    unknown = [k for k in kinds if k not in KINDS]
    if unknown:
        raise SystemExit(f"--kinds: {', '.join(unknown)}: not one of {', '.join(KINDS)}")
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(f"sweep throughput, 2 workers against 1: {cores} cores, load {os.getloadavg()[0]:.2f}", flush=True)
    results = []
    with tempfile.TemporaryDirectory(prefix="packbed-throughput-") as tmp:
        for kind in kinds:
            results.append(measure(kind, args.members, args.fill_height, args.rounds, Path(tmp)))
    for res in results:
        w1, w2 = res["walls"][1], res["walls"][2]
        print(f"C1 {res['kind']}: {res['members']} members; 1 worker {np.mean(w1):.1f} s, 2 workers "
              f"{np.mean(w2):.1f} s (mean of {len(w1)} each); throughput ratio {res['ratio']:.2f}x")
    print(f"load after: {os.getloadavg()[0]:.2f}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
