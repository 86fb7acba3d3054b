"""From a pipeline file to a finished run directory: fill, save, analyse, report."""

from __future__ import annotations

import json
import platform
import shutil
import sys
import time
from pathlib import Path
from typing import Any, Callable

from packbed import __version__
from packbed.analyser import AnalysisContext
from packbed.analysis import run_analysers
from packbed.bed import atomic_write_text
from packbed.engine import Run
from packbed.errors import PackbedError
from packbed.pipeline import Pipeline
from packbed.report import REPORT_NAME

BED_NAME = "bed.npz"
CSV_NAME = "bed.csv"
PIPELINE_NAME = "pipeline.yaml"


def prepare_run_dir(out: Path, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise PackbedError(f"{out}: exists and is not a directory")
    if out.exists() and any(out.iterdir()):
        if not force:
            raise PackbedError(f"{out}: run directory exists; pass --force to overwrite it or --resume to continue it")
        shutil.rmtree(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PackbedError(f"{out}: cannot create the run directory ({exc.strerror})") from None


def finish(run: Run, out: Path, fill_seconds: float) -> dict[str, Any]:
    """Save the bed, run the analysers and write ``report.json`` last (its presence marks a whole run)."""
    pipeline = run.pipeline
    bed = run.bed()
    bed.save(out / BED_NAME)
    bed.write_csv(out / CSV_NAME)
    context = AnalysisContext(bed=bed, geometry=run.geometry, fill_height=pipeline.stop["fill_height"] or 0.0, seed=pipeline.seed)
    start = time.perf_counter()
    results, analyser_seconds = run_analysers(pipeline.analysers, context)
    analysis_total = time.perf_counter() - start
    report: dict[str, Any] = {
        "complete": True,
        "packbed_version": __version__,
        "python": sys.version.split()[0],
        "machine": platform.machine(),
        "pipeline": pipeline.describe(),
        "seed": pipeline.seed,
        "stop_reason": run.state.stop_reason,
        "counts": run.counts(),
        "bed_height": context.bed_height,
        "bed_top": run.state.bed_top,
        "steps": run.step_statistics(),
        "timings": {"fill": fill_seconds, **run.timings, "analysis": analyser_seconds, "analysis_total": analysis_total},
        "analysers": results,
    }
    run.plugins.hook.packbed_run_finished(run=run, report=report)
    atomic_write_text(out / REPORT_NAME, json.dumps(report, indent=1))
    return report


def execute(
    pipeline: Pipeline,
    plugins: Any,
    out: Path,
    *,
    force: bool = False,
    progress: Callable[[Run], None] | None = None,
) -> dict[str, Any]:
    prepare_run_dir(out, force)
    shutil.copyfile(pipeline.file, out / PIPELINE_NAME) if Path(pipeline.file).is_file() else None
    run = Run(pipeline, plugins)
    start = time.perf_counter()
    run.fill(progress=progress)
    return finish(run, out, time.perf_counter() - start)
