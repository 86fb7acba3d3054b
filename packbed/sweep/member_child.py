"""``python -P -m packbed.sweep.member_child PARENT_PID ARGS...``: the packbed CLI, bound to die with its worker.

On Linux the child asks the kernel for SIGTERM when the thread that started
it dies (the Dask worker's task thread, which waits on it), so a killed
worker never leaves a member running unseen; the runner's SIGTERM handler
writes the last checkpoint. If the worker died before the request took
effect, the parent is already gone and the child stops at once.
"""

from __future__ import annotations

import os
import signal
import sys

PR_SET_PDEATHSIG = 1


def bind_to_parent(parent_pid: int) -> None:
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        except (OSError, AttributeError):
            pass  # no prctl: the lock still keeps a second worker out
    if os.getppid() != parent_pid:
        sys.exit(143)


if __name__ == "__main__":
    bind_to_parent(int(sys.argv[1]))
    import atexit
    import gc

    atexit.register(gc.freeze)  # as the packbed program does (packbed/cli.py): a quick exit
    from packbed.cli import main

    main(sys.argv[2:], prog_name="packbed")
