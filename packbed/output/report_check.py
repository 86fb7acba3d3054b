"""A report read the way ``packbed report``'s table and plots will read it, before anything is written.

It draws each plot into a figure that is never saved, so it sits beside the plots, above the run's report
(packbed.runs.report), which knows nothing of plotting.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from packbed.errors import PackbedError
from packbed.runs.report import REPORT_NAME, is_number, format_table, load_report


def check_readable(report: dict[str, Any], path: Path | str, plugins: Any) -> None:
    """Read a report the way the table and the plots will, so that a damaged result is one line, not a crash."""
    from matplotlib.figure import Figure

    from packbed.output.plots import quantities

    try:
        from packbed.plugin.analyser import output_problem, results

        for result in results(report, plugins):
            for output in result.outputs:
                problem = output_problem(result.data, output)
                if problem:
                    raise ValueError(f"analysers.{result.key}: {problem}")
        format_table(report, plugins)
        for quantity in quantities([("run", report)], plugins, usable_only=False):
            for one in quantity.series:
                for row in quantity.rows(one.result):
                    for value in row:
                        if value is not None and not is_number(value) and not isinstance(value, str):  # 'wall', say
                            raise ValueError(f"the {quantity.analyser} result holds {value!r:.40} where a value belongs")
            series = [s for s in quantity.series if quantity.usable(s.result)]
            if series:  # drawn, not saved: what the plot reads, it reads here first
                quantity.draw(Figure(figsize=quantity.size), series)
    except PackbedError:
        raise
    except Exception as exc:  # whatever the damage, name the file
        text = " ".join(str(exc).split())[:160] or type(exc).__name__
        raise PackbedError(f"{path}: malformed report ({text})") from None


def load_checked_report(run_dir: str | Path, plugins: Any) -> dict[str, Any]:
    """:func:`load_report`, then :func:`check_readable`."""
    report = load_report(run_dir)
    check_readable(report, Path(run_dir) / REPORT_NAME, plugins)
    return report
