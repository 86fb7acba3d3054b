"""Estimate what a sweep costs before running it: a one-seed pilot of chosen groups at a reduced fill.

    python scripts/sweep_cost.py configs/sweeps/sensitivity.yaml --elements 150 \\
        --pilot settle.eps_translation=1e-6 --pilot particles[0].markers=3000 ... [--json OUT.json]

Per base pipeline, the baseline group (no matrix key but ``pipeline``) and, per ``--pilot KEY=VALUE``, the group
that sets KEY to VALUE (the knob's most expensive value; a KEY may be given twice, for both ends) are filled with the sweep's first seed to
``--elements`` elements, no analyser; the process CPU seconds of the fill are timed per element. A full
member's fill is then estimated as that per-element cost times ``--full-elements`` (the bed size at the
sweep's own stop, per base pipeline: ``--full-elements c1=1028``), scaled by how much dearer the baseline's
full bed is per element than its pilot (``--full-ms c1=69.0``, measured elsewhere), plus
``--analysis c1=24`` seconds of analysis per bed. Groups not piloted are counted between the baseline's cost and
their knob's dearest pilot (the piloted values are the knob's extremes); a group piloted on one base
pipeline only is counted on the others at the same ratio to their baseline (``--base``, ``--reuse``: pilot
the dear knobs of a slow base alone and borrow the rest).
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time
from pathlib import Path
from typing import Any

import yaml


def per_base(values: list[str], flag: str) -> dict[str, float]:
    out = {}
    for item in values:
        name, _, number = item.partition("=")
        try:
            out[name] = float(number)
        except ValueError:
            sys.exit(f"{flag}: NAME=NUMBER per base pipeline (its file stem), got {item!r}")
    return out


def fill_cpu(data: dict[str, Any], elements: int, plugins: Any, base: Path) -> dict[str, float]:
    from packbed.engine import Run
    from packbed.pipeline import build_pipeline

    data = copy.deepcopy(data)
    data["stop"] = {"fill_height": None, "max_elements": elements}
    data["analysers"] = []
    pipeline = build_pipeline(data, str(base), lambda key: None, plugins)
    c0, t0 = time.process_time(), time.perf_counter()
    run = Run(pipeline, plugins)
    run.fill()
    cpu, wall = time.process_time() - c0, time.perf_counter() - t0
    steps = sum(s["steps"] for r in run.state.records for s in r["stages"]) / len(run.state.records)
    return {"elements": len(run.state.records), "cpu": cpu, "wall": wall, "cpu_per_element": cpu / elements,
            "steps_per_element": steps, "capped": run.counts()["step_capped"]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("sweep", type=Path)
    parser.add_argument("--elements", type=int, default=150, help="elements per pilot fill (reduced fill)")
    parser.add_argument("--pilot", action="append", default=[], metavar="KEY=VALUE",
                        help="a knob's most expensive value (YAML), one pilot fill per base pipeline")
    parser.add_argument("--full-elements", action="append", default=[], metavar="BASE=N")
    parser.add_argument("--full-ms", action="append", default=[], metavar="BASE=MS",
                        help="the baseline's CPU ms per element over a whole member's fill, measured elsewhere")
    parser.add_argument("--analysis", action="append", default=[], metavar="BASE=SECONDS")
    parser.add_argument("--base", action="append", default=[], metavar="STEM",
                        help="pilot only these base pipelines (file stems; default: all)")
    parser.add_argument("--reuse", action="append", default=[], type=Path, metavar="JSON",
                        help="pilots of an earlier run of this script (its --json), not filled again")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)

    from packbed.errors import PackbedError
    from packbed.plugin.manager import load_plugins
    from packbed.sweep.spec import load_sweep

    plugins = load_plugins()
    try:
        sweep = load_sweep(args.sweep, plugins)
    except PackbedError as exc:
        sys.exit(str(exc))
    pilots = {}
    for item in args.pilot:
        key, sep, value = item.partition("=")
        if not sep or key not in sweep.keys:
            sys.exit(f"--pilot: KEY=VALUE with KEY one of the sweep's keys ({', '.join(sweep.keys)}), got {item!r}")
        pilots.setdefault(key, []).append(yaml.safe_load(value))
    full_elements = per_base(args.full_elements, "--full-elements")
    full_ms = per_base(args.full_ms, "--full-ms")
    analysis = per_base(args.analysis, "--analysis")
    seeds = sorted({m.seed for m in sweep.members})
    first = {m.group.dir: m for m in sweep.members if m.seed == seeds[0]}

    def knob(group) -> str | None:
        keys = [k for k in group.values if k != "pipeline"]
        return keys[0] if keys else None

    bases = sorted({g.base for g in sweep.groups})
    pilot_runs: dict[tuple[str, str | None], dict[str, float]] = {}
    for earlier in args.reuse:
        for run in json.loads(earlier.read_text())["pilots"]:
            pilot_runs[(run["base"], run["group"])] = run
    for base in bases:
        if args.base and base.stem not in args.base:
            continue
        for group in (g for g in sweep.groups if g.base == base):
            key = knob(group)
            if (key is None or group.values[key] in pilots.get(key, [])) and (base.stem, group.dir) not in pilot_runs:
                result = fill_cpu(first[group.dir].data, args.elements, plugins, base)
                pilot_runs[(base.stem, group.dir)] = {**result, "group": group.dir, "key": key, "base": base.stem}
                if args.json:  # after every pilot: a cut-short run keeps what it measured (--reuse it)
                    args.json.write_text(json.dumps({"pilots": list(pilot_runs.values())}, indent=1))
                print(f"  {group.dir}: {result['cpu_per_element'] * 1e3:.1f} ms CPU per element, "
                      f"{result['steps_per_element']:.0f} steps per element, {result['capped']} capped",
                      file=sys.stderr, flush=True)

    rows, totals = [], {"low": 0.0, "high": 0.0}
    for group in sweep.groups:
        stem, key = group.base.stem, knob(group)
        baseline = next((r for (b, _), r in pilot_runs.items() if b == stem and r["key"] is None), None)
        if baseline is None or stem not in full_elements:
            continue
        own = pilot_runs.get((stem, group.dir))
        knob_runs = [r for (b, _), r in pilot_runs.items() if b == stem and r["key"] == key and key is not None]
        borrowed = None
        if own is None and not knob_runs and key is not None:
            # not piloted on this base: the same group's cost ratio to its own baseline on another base
            for (b, g_dir), r in pilot_runs.items():
                other = next((x for (bb, _), x in pilot_runs.items() if bb == b and x["key"] is None), None)
                same = g_dir.split("_", 1)[-1] == group.dir.split("_", 1)[-1]
                if b != stem and other is not None and same:
                    borrowed = {**baseline, "cpu_per_element": baseline["cpu_per_element"] * r["cpu_per_element"]
                                / other["cpu_per_element"]}
        piloted = own or borrowed or max(knob_runs, key=lambda r: r["cpu_per_element"], default=baseline)
        scale = (full_ms[stem] * 1e-3 / baseline["cpu_per_element"]) if stem in full_ms else 1.0
        member = lambda r: r["cpu_per_element"] * scale * full_elements[stem] + analysis.get(stem, 0.0)
        exact = own is not None or borrowed is not None
        low = member(piloted) if exact else min(member(baseline), member(piloted))
        high = member(piloted) if exact else max(member(baseline), member(piloted))
        n = sum(1 for m in sweep.members if m.group is group)
        totals["low"] += n * low
        totals["high"] += n * high
        rows.append({"group": group.dir, "members": n, "piloted": own is not None, "borrowed": borrowed is not None,
                     "member_cpu_low": low, "member_cpu_high": high})
    out = {"sweep": str(args.sweep), "elements": args.elements, "seed": seeds[0], "pilots": list(pilot_runs.values()),
           "full_elements": full_elements, "full_ms": full_ms, "analysis": analysis, "groups": rows,
           "total_cpu_hours": {k: v / 3600 for k, v in totals.items()}}
    for row in rows:
        mark = ("" if row["piloted"] else "  (the same group's ratio to its baseline on another base)" if row["borrowed"]
                else "  (not piloted: between the baseline and its knob's pilot)")
        spread = row["member_cpu_high"] > row["member_cpu_low"]
        print(f"{row['group']:<40} {row['members']} x {row['member_cpu_low'] / 60:6.1f}"
              + (f"-{row['member_cpu_high'] / 60:.1f}" if spread else "") + f" CPU min{mark}")
    print(f"total: {totals['low'] / 3600:.1f}-{totals['high'] / 3600:.1f} CPU hours")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
