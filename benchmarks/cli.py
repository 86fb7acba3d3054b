"""The command line: run the chosen sections, keep their results as JSON, write the page and its figures."""

from __future__ import annotations

import argparse
import dataclasses
import datetime as _dt
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable

from .fills import Context, Filler, available_presets, warm_up
from .page import targets, write_figures, write_page
from .results import json_default, load_results, merge_results
from .sections import SECTIONS
from .settings import CACHE, ROOT, SCALES, Scale

NAMES = tuple(section.NAME for section in SECTIONS)


def git_commit() -> str:
    try:
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True).stdout.strip()
        return head + ("+local changes" if dirty else "")
    except OSError:
        return "?"


def parse(argv: list[str] | None) -> tuple[argparse.ArgumentParser, argparse.Namespace]:
    parser = argparse.ArgumentParser(prog="benchmarks/run.py",
                                     description="packbed benchmark (issues 4 and 12): speed and the speed-accuracy trade")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--quick", dest="scale", action="store_const", const="quick", help="small fills, minutes (default)")
    mode.add_argument("--full", dest="scale", action="store_const", const="full", help="the real figures, hours")
    mode.add_argument("--smoke", dest="scale", action="store_const", const="smoke", help="tiny: checks the script runs")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "performance.md", help="page to write")
    parser.add_argument("--sections", default=",".join(NAMES),
                        help=f"comma-separated subset of: {', '.join(NAMES)} (default: all)")
    parser.add_argument("--json", type=Path, default=None,
                        help="where to keep this run's results (default: benchmarks/.cache/last_<scale>.json)")
    parser.add_argument("--merge", type=Path, nargs="+", default=[], metavar="JSON",
                        help="results of earlier runs at the same scale: the page shows their sections too "
                             "(a section this run measures is this run's)")
    parser.add_argument("--merge-only", action="store_true", help="measure nothing: write the page from --merge")
    parser.add_argument("--scale-budget", type=float, default=None, metavar="SECONDS",
                        help="end the scale section's fill after this many wall seconds (the page says how far it got)")
    parser.add_argument("--engines-fill", type=float, default=None, metavar="DP",
                        help="fill height of the engines section's column (default: the scale's; the page states it)")
    return parser, parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    parser, args = parse(argv)
    scale = SCALES[args.scale or "quick"]
    if args.engines_fill is not None:
        if not args.engines_fill > 0:
            parser.error(f"--engines-fill: a fill height in Dp above 0, got {args.engines_fill:g}")
        scale = dataclasses.replace(scale, pybullet_fill=args.engines_fill)
    if args.scale_budget is not None and not args.scale_budget > 0:
        parser.error(f"--scale-budget: seconds above 0, got {args.scale_budget:g}")
    if args.merge_only and not args.merge:
        parser.error("--merge-only needs --merge JSON ...")
    wanted = [x.strip() for x in args.sections.split(",") if x.strip()]
    unknown = [x for x in wanted if x not in NAMES]
    if unknown:
        parser.error(f"--sections: unknown {', '.join(unknown)}; allowed: {', '.join(NAMES)}")
    # in SECTIONS' order whatever the order asked: a section may reuse an earlier one's fill
    sections = [section for section in SECTIONS if section.NAME in wanted]

    def log(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    earlier = [load_results(path, scale, parser) for path in args.merge]
    if args.merge_only:
        return write_outputs(merge_results({}, earlier, args.merge), scale, args.out, log, time.perf_counter())

    import numba

    import packbed
    from packbed.plugin.manager import load_plugins

    start = time.perf_counter()
    commit = git_commit()  # the code this process imports now, not what the checkout holds when it ends
    load_before = " / ".join(f"{x:.2f}" for x in os.getloadavg())
    plugins = load_plugins()
    ctx = Context(scale, plugins, Filler(plugins, log), available_presets(plugins), log)
    ctx.shared["scale_budget"] = args.scale_budget
    for name, why in ctx.unavailable.items():
        if why:
            log(f"preset {name}: not available ({why})")
    log("warm-up ...")
    warm_up(ctx)
    results: dict[str, Any] = {}
    section_seconds: dict[str, float] = {}
    for section in sections:
        log(f"[{section.NAME}]")
        t0 = time.perf_counter()
        results[section.NAME] = section.measure(ctx)
        section_seconds[section.NAME] = time.perf_counter() - t0
        log(f"[{section.NAME}] {section_seconds[section.NAME]:.0f} s")
    command = "python benchmarks/run.py " + " ".join(
        [f"--{scale.name}"] + ([f"--sections {args.sections}"] if args.sections != ",".join(NAMES) else [])
        + ([f"--engines-fill {args.engines_fill:g}"] if args.engines_fill is not None else [])
        + ([f"--scale-budget {args.scale_budget:g}"] if args.scale_budget is not None else []))
    results["meta"] = {
        "command": command,
        "scale": scale.name, "date": _dt.datetime.now().strftime("%Y-%m-%d %H:%M"), "version": packbed.__version__,
        "commit": commit, "machine": f"{platform.machine()} {platform.processor() or platform.system()}",
        "cores": os.cpu_count(), "python": platform.python_version(), "numba": numba.__version__,
        "load_before": load_before, "load_after": " / ".join(f"{x:.2f}" for x in os.getloadavg()),
        "seconds": time.perf_counter() - start, "section_seconds": section_seconds, "unavailable": ctx.unavailable,
        "scale_settings": vars(scale) if hasattr(scale, "__dict__") else {},
    }
    CACHE.mkdir(exist_ok=True)
    from packbed.solids.bed import atomic_write_text

    json_path = args.json or CACHE / f"last_{scale.name}.json"
    json_path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(json_path, json.dumps(results, indent=1, default=json_default))
    log(f"results in {json_path}")
    return write_outputs(merge_results(results, earlier, args.merge), scale, args.out, log, start)


def write_outputs(results: dict[str, Any], scale: Scale, out: Path, log: Callable[[str], None], start: float) -> int:
    write_figures(results, out.parent)
    write_page(results, scale, out, results["meta"]["command"])
    for target, figure, status, _ in targets(results, scale):
        log(f"{status:>22}  {target}: {figure}")
    log(f"wrote {out} in {time.perf_counter() - start:.0f} s")
    return 0
