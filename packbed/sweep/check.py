"""The check of every member's pipeline, in a child process that runs beside the sweep's own start.

Checking the members' pipelines is what ``packbed run`` does before its
fill: the engine and the plugins imported, the shapes' kernels loaded, each
compared with its mesh. It takes most of a sweep's start, and Dask's import
and the cluster's start take most of the rest (docs/ensembles.md), each on
one core. So a sweep runs the check as ``packbed sweep --check SWEEP_FILE``
in a child process and starts its cluster meanwhile; it writes nothing and
submits nothing before the check has passed. A bad value still stops the
sweep before anything runs, with the check's own one-line error and exit
status. This is that process for a ``--scheduler``; a local sweep's is its
fork server (:mod:`packbed.sweep.forkserver`), which runs the same check and
then stays to fork the members.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

from packbed.sweep import interpreter


class CheckFailed(Exception):
    """The check found a fault (or could not run): ``text`` is what it printed, ``code`` its exit status."""

    def __init__(self, code: int, text: str):
        super().__init__(text)
        self.code, self.text = code, text


def check_failure(code: int, stderr: str) -> tuple[int, str]:
    """The sweep's exit status and one-line error for a check process that ended with ``code`` (not 0)."""
    how = f"was stopped by signal {-code}" if code < 0 else f"ended with exit status {code}"
    text = stderr.strip() or f"packbed: error: the check of the sweep's pipelines {how}, before its verdict"
    return (code if code > 0 else 128 - code), text


class PipelineCheck:
    """``packbed sweep --check`` of one sweep file, started at once; :meth:`wait` for its verdict."""

    def __init__(self, sweep_file: Path):
        self.process = subprocess.Popen(interpreter.command("packbed.cli", "sweep", "--check", str(sweep_file)),
                                        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                        text=True, env=interpreter.environment())

    def wait(self) -> str:
        """What the check printed to stderr (warnings, if any) once it has passed; raises :class:`CheckFailed`."""
        _, stderr = self.process.communicate()
        if self.process.returncode != 0:
            raise CheckFailed(*check_failure(self.process.returncode, stderr))
        return stderr

    def stop(self) -> None:
        """End the check if it is still going (the sweep is ending without its verdict)."""
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait()
        if self.process.stderr is not None:
            self.process.stderr.close()
