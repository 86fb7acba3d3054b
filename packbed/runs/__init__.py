"""One run of a pipeline, around the engine: its directory, the runner, checkpoints and what it reports.

``runner`` (execute / resume a pipeline into a run directory), ``rundir`` (names, manifest, failure
records), ``checkpoint`` (resumable state between elements), ``interrupt`` (Ctrl-C / SIGTERM stop
cooperatively), ``provenance`` (which code ran), ``analysis`` (runs the analysers) and ``report``
(report.json and its porosity table).
"""

__all__ = ["runner", "rundir", "checkpoint", "interrupt", "provenance", "analysis", "report"]
