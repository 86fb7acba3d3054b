"""report.json: what a run did and measured; and the porosity table printed from it."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from packbed.errors import PackbedError

REPORT_NAME = "report.json"


def load_report(run_dir: str | Path) -> dict[str, Any]:
    path = Path(run_dir) / REPORT_NAME
    try:
        report = json.loads(path.read_text())
    except FileNotFoundError:
        raise PackbedError(f"{run_dir}: no {REPORT_NAME}; not a finished packbed run directory") from None
    except (OSError, ValueError) as exc:
        raise PackbedError(f"{path}: unreadable report ({exc})") from None
    if not report.get("complete"):
        raise PackbedError(f"{path}: the run did not finish; resume it with 'packbed run --resume {run_dir}'")
    return report


def table_rows(report: dict[str, Any], plugins: Any) -> list[tuple[str, float, float | None]]:
    rows = []
    for key, result in report.get("analysers", {}).items():
        name = result.get("analyser", key)
        if name in plugins.analysers:
            cls = plugins.analysers.get(name)
            rows += cls(**result.get("params", {})).summary(result)
    return rows


def format_table(report: dict[str, Any], plugins: Any) -> str:
    counts = report.get("counts", {})
    timing = report.get("timings", {})
    lines = [
        f"packbed run '{report.get('pipeline', {}).get('name', '?')}'  seed {report.get('seed')}",
        f"  column Dc = {report.get('pipeline', {}).get('column', {}).get('diameter')}   "
        f"elements {counts.get('elements')}   step-capped {counts.get('step_capped')}   "
        f"bed height {report.get('bed_height', float('nan')):.3f}",
        f"  fill {timing.get('fill', float('nan')):.1f} s   analysis {timing.get('analysis_total', float('nan')):.1f} s",
    ]
    rows = table_rows(report, plugins)
    if rows:
        width = max(len(label) for label, _, _ in rows)
        lines.append(f"  {'quantity':<{width}}      value   std. error")
        for label, value, stderr in rows:
            value_text = "     n/a" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:8.4f}"
            err_text = f"{stderr:10.5f}" if stderr is not None else "         -"
            lines.append(f"  {label:<{width}}   {value_text}   {err_text}")
    return "\n".join(lines)
