"""Keep a sweep's finished results in the repository, and put them back into a sweep directory to resume it.

    python scripts/sweep_results.py keep runs/sensitivity docs/sensitivity_runs
    python scripts/sweep_results.py restore docs/sensitivity_runs runs/sensitivity
    packbed sweep configs/sweeps/sensitivity.yaml --out runs/sensitivity      # runs only what is missing

A long sweep outlives the machine it started on: `runs/` is not in the repository, and a sweep that
needs more hours than a session has would start from nothing on a new machine. What the pages are
made from is each finished member's report.json; what the sweep checks before it counts a member
finished is that report (complete) and the member's pipeline.yaml (the same pipeline the sweep gives
now). `keep` copies those two files of every finished member, and sweep.json, nothing else (no bed,
no checkpoint: unfinished members are left out, and rerun from the start after `restore`). The one
path a report holds, its pipeline file, is written relative to the sweep directory, so no path of
the machine that ran it enters the repository. `restore` writes no member directory that exists
already, so it never mixes a kept report into a run in progress.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from packbed.solids.bed import atomic_write_text
from packbed.errors import PackbedError
from packbed.runs.report import REPORT_NAME
from packbed.runs.rundir import PIPELINE_NAME
from packbed.sweep.member import finished
from packbed.sweep.spec import SWEEP_NAME, load_description


def members(sweep_dir: Path) -> list[dict]:
    try:
        return load_description(sweep_dir)["members"]
    except (PackbedError, KeyError) as exc:
        raise SystemExit(f"{sweep_dir / SWEEP_NAME}: not a packbed sweep description ({exc})") from None


def same_sweep(kept: Path, other: Path) -> None:
    """Refuse to mix two sweeps' members: ``other`` may be new, or the same sweep (its members, by id)."""
    if (other / SWEEP_NAME).exists() and \
            [m["id"] for m in members(other)] != [m["id"] for m in members(kept)]:
        raise SystemExit(f"{other / SWEEP_NAME}: describes another sweep than {kept / SWEEP_NAME}; "
                         "use an empty directory")


def portable(report: dict, sweep_dir: Path) -> dict:
    """The report with its pipeline file relative to the sweep directory (where it lies inside it)."""
    file = report.get("pipeline", {}).get("file")
    if isinstance(file, str) and os.path.isabs(file):
        try:
            report["pipeline"]["file"] = Path(file).resolve().relative_to(sweep_dir.resolve()).as_posix()
        except ValueError:
            report["pipeline"]["file"] = Path(file).name
    return report


def keep(sweep_dir: Path, dest: Path) -> tuple[int, int]:
    """Copy the finished members' reports and pipelines to ``dest``; (kept, left out)."""
    listed = members(sweep_dir)
    same_sweep(sweep_dir, dest)
    kept = 0
    for member in listed:
        run_dir = sweep_dir / member["dir"]
        if not finished(run_dir):
            continue
        report = portable(json.loads((run_dir / REPORT_NAME).read_text()), sweep_dir)
        target = dest / member["dir"]
        target.mkdir(parents=True, exist_ok=True)
        atomic_write_text(target / PIPELINE_NAME, (run_dir / PIPELINE_NAME).read_text())
        atomic_write_text(target / REPORT_NAME, json.dumps(report, indent=1))
        kept += 1
    atomic_write_text(dest / SWEEP_NAME, (sweep_dir / SWEEP_NAME).read_text())
    return kept, len(listed) - kept


def restore(kept_dir: Path, sweep_dir: Path) -> tuple[int, int]:
    """Put the kept members into ``sweep_dir`` where it has no directory for them; (restored, present already)."""
    same_sweep(kept_dir, sweep_dir)
    restored = present = 0
    for member in members(kept_dir):
        source, target = kept_dir / member["dir"], sweep_dir / member["dir"]
        if not finished(source):
            continue
        if target.exists():
            present += 1
            continue
        target.mkdir(parents=True)
        for name in (PIPELINE_NAME, REPORT_NAME):
            atomic_write_text(target / name, (source / name).read_text())
        restored += 1
    if not (sweep_dir / SWEEP_NAME).exists():
        atomic_write_text(sweep_dir / SWEEP_NAME, (kept_dir / SWEEP_NAME).read_text())
    return restored, present


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    keep_parser = commands.add_parser("keep", help="copy a sweep's finished results to a directory")
    keep_parser.add_argument("sweep_dir", type=Path)
    keep_parser.add_argument("dest", type=Path)
    restore_parser = commands.add_parser("restore", help="put kept results back into a sweep directory")
    restore_parser.add_argument("kept_dir", type=Path)
    restore_parser.add_argument("sweep_dir", type=Path)
    args = parser.parse_args(argv)
    if args.command == "keep":
        kept, left = keep(args.sweep_dir, args.dest)
        print(f"kept {kept} finished members in {args.dest} ({left} unfinished, left out)")
    else:
        restored, present = restore(args.kept_dir, args.sweep_dir)
        print(f"restored {restored} finished members into {args.sweep_dir} ({present} there already, untouched)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
