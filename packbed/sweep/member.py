"""One sweep member as an ordinary Dask task: claim its run directory, then run it in the worker process.

:func:`run_member` is a plain function of one picklable dict, so any Dask
cluster runs it: the sweep's LocalCluster (worker processes, one thread
each), a ``dask scheduler`` with its ``dask worker`` processes, or a
dask-jobqueue cluster (docs/ensembles.md). The member is
:func:`packbed.runs.runner.execute` (or :func:`~packbed.runs.runner.resume`) of the
member pipeline file the sweep wrote, the very function ``packbed run``
calls, so its bed is bit for bit a plain run's and its checkpoints are the
runner's own. What a worker needs for it (packbed imported, the plugins
loaded, the kernels loaded from numba's cache, its signals) is done once per
worker by :class:`MemberSetup`, a ``distributed.WorkerPlugin``.

No two workers ever write one run directory: the task holds an exclusive
``flock`` on ``.<seed-dir>.lock`` beside the run directory while the member
runs; the lock goes with the worker process however it ends. A task that
finds the lock taken (the scheduler gave the member to a second worker while
the first still runs it) waits for it, then finds the member finished or
resumes it from its checkpoint.

Stopping is cooperative: :func:`stop_members` (sent to every worker by the
sweep on Ctrl-C or SIGTERM, through ``Client.run``) makes each running member
stop at its next element, after its last checkpoint, exactly as a signal
stops ``packbed run``; a member not yet started returns at once.
"""

from __future__ import annotations

import asyncio
import fcntl
import json
import os
import signal
import socket
import threading
import time
from pathlib import Path
from typing import Any

from packbed.runs.report import REPORT_NAME
from packbed.runs.rundir import CHECKPOINT_NAME, is_run_dir

#: Set while this process's members are to stop at their next element; cleared when a sweep's set-up reaches
#: the worker (:meth:`MemberSetup.setup`), so a worker that outlives one stopped sweep serves the next.
_stop = threading.Event()
#: The signal the stop stands for, and whether the sweep asked for it (its members then return "stopped"; a
#: stop from the worker's own SIGTERM raises instead, so that the scheduler retries the member elsewhere).
_stop_signal = signal.SIGTERM
_stop_by_sweep = False
#: The sweep's process, where this worker is one of its LocalCluster's processes (set by MemberSetup).
_local_sweep_pid: int | None = None
#: Members this process is running now (the stop waits for them to checkpoint).
_running = 0
_running_lock = threading.Lock()


class MemberInterrupted(RuntimeError):
    """The member's run was stopped by its worker's signal; Dask retries it, and the retry resumes the checkpoint."""


def lock_path(run_dir: Path) -> Path:
    return run_dir.parent / f".{run_dir.name}.lock"


def finished(run_dir: Path) -> bool:
    try:
        return bool(json.loads((run_dir / REPORT_NAME).read_text()).get("complete"))
    except (OSError, ValueError, AttributeError):
        return False


def state(run_dir: Path) -> str:
    """``done``, ``resume`` (a checkpoint), ``new`` (no directory, or an empty one), ``restart`` (a run
    stopped before its first checkpoint) or ``foreign`` (something that is not a run directory)."""
    if finished(run_dir):
        return "done"
    if (run_dir / CHECKPOINT_NAME).is_file():
        return "resume"
    if not run_dir.exists() or (run_dir.is_dir() and not any(run_dir.iterdir())):
        return "new"
    return "restart" if run_dir.is_dir() and is_run_dir(run_dir) else "foreign"


def host_cores() -> int:
    """The cores this process may run on (its affinity where the OS tells it)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def threads_per_worker(workers_on_host: int) -> int:
    """This host's cores shared among ``workers_on_host`` workers, at least one each."""
    return max(1, host_cores() // workers_on_host)


def member_threads(workers_by_host: dict[str, int]) -> int | None:
    """Threads for a member's compiled kernels: this host's cores shared among the sweep's workers on it.

    A member's multi-threaded analysers (Monte Carlo, overlap) would otherwise
    start one thread per core in every worker, so two workers on two cores run
    four threads and both slow down; one worker alone still gets every core.
    None where this is not a worker or its host is not known (then numba's own default).
    """
    try:
        from distributed import get_worker

        host = get_worker().address.rsplit(":", 1)[0].split("://")[-1]
    except (ImportError, ValueError, AttributeError):
        return None
    count = workers_by_host.get(host)
    return threads_per_worker(count) if count else None


def _use_threads(threads: int | None) -> None:
    """This task thread's numba threads (numba's count is per thread); a user's NUMBA_NUM_THREADS wins, as does
    the one the local cluster set through Dask's ``distributed.nanny.pre-spawn-environ``."""
    if not threads or "NUMBA_NUM_THREADS" in os.environ:
        return
    import numba

    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))


def _claim(path: Path) -> tuple[int, float]:
    """An exclusive lock on ``path`` (created); returns its descriptor and the seconds spent waiting."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    start = time.monotonic()
    fcntl.flock(fd, fcntl.LOCK_EX)  # blocks while another worker's task holds it
    owner = {"host": socket.gethostname(), "pid": os.getpid(), "since": time.time()}
    os.ftruncate(fd, 0)
    os.pwrite(fd, json.dumps(owner).encode(), 0)
    return fd, time.monotonic() - start


# ---- the stop ------------------------------------------------------------------------------------------------


def accept() -> None:
    """Members may run in this process again (a new sweep's set-up)."""
    global _stop_by_sweep
    _stop_by_sweep = False
    _stop.clear()


def request_stop(signum: int, by_sweep: bool = True) -> None:
    """Every member of this process stops at its next element (after its checkpoint); none starts."""
    global _stop_signal, _stop_by_sweep
    _stop_signal = signal.Signals(signum)
    _stop_by_sweep = _stop_by_sweep or by_sweep
    _stop.set()
    quiet_dask()


def quiet_dask() -> None:
    """Dask's own log, silenced once a stop is asked for: the sweep closes its cluster next, and a worker's
    heartbeat that meets the closed scheduler then logs a traceback (seen after ``kill -TERM -PGID`` on a
    loaded machine) on the terminal the sweep shares, where it reads as a failure. The sweep itself says how
    each member ended."""
    import logging

    logging.getLogger("distributed").setLevel(logging.CRITICAL)


def running() -> int:
    with _running_lock:
        return _running


async def stop_members(signum: int, timeout: float) -> int:
    """For ``Client.run``: stop this worker's members and wait (up to ``timeout`` s) for them to checkpoint.

    A coroutine, so it waits on the worker's event loop without blocking it. Returns the members still running.
    """
    request_stop(signum)
    deadline = time.monotonic() + timeout
    while running() and time.monotonic() < deadline:
        await asyncio.sleep(0.05)
    return running()


def _progress(run: Any) -> None:
    """Called by the run after each element: a requested stop is raised as a signal would be (runner.py)."""
    if _stop.is_set():
        from packbed.runs import interrupt

        raise interrupt.Stop(_stop_signal)


def _worker_sigterm(signum: int, frame: object) -> None:
    """SIGTERM to a worker process: its members checkpoint at their next element.

    A worker of the sweep's own LocalCluster (its parent is the sweep; a ``kill -TERM -PGID`` reaches both)
    leaves its members stopped for the sweep, which closes it (and whose end closes the worker's parent-alive
    pipe, on which Dask's worker process exits). Any other worker (its batch system's stop) raises its members
    for the scheduler to retry elsewhere, and then ends as SIGTERM ends it.
    """
    local = _local_sweep_pid is not None and os.getppid() == _local_sweep_pid
    if not local and _stop.is_set() and not running():  # the second call, from end() below
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGTERM)
        return
    request_stop(signum, by_sweep=local)
    if local:
        return

    def end() -> None:
        deadline = time.monotonic() + 120.0
        while running() and time.monotonic() < deadline:
            time.sleep(0.05)
        import _thread

        _thread.interrupt_main(signal.SIGTERM)  # this handler again, in the main thread: only it may reset it

    threading.Thread(target=end, name="packbed-stop", daemon=True).start()


class _Counted:
    def __enter__(self) -> None:
        global _running
        with _running_lock:
            _running += 1

    def __exit__(self, *exc: object) -> None:
        global _running
        with _running_lock:
            _running -= 1


def _stopped(base: dict[str, Any], reason: str) -> dict[str, Any]:
    """A member left at its checkpoint because the sweep is stopping: returned, not raised (a raised error
    would be a failed task, logged with its traceback and retried)."""
    return {**base, "status": "stopped", "seconds": 0.0, "reason": reason}


# ---- the worker's set-up and the task --------------------------------------------------------------------------


try:
    from distributed.diagnostics.plugin import WorkerPlugin
except ImportError:  # pragma: no cover  (Dask is a dependency; this keeps the module importable without it)
    WorkerPlugin = object  # type: ignore[misc,assignment]


class MemberSetup(WorkerPlugin):
    """What a worker does once, before its first member: packbed and its plugins loaded, kernels warmed.

    ``warm`` is a member pipeline file: a ``Run`` of it is built (not filled), which loads its stages' kernels
    from numba's cache, so the first member does not pay that. ``sweep_pid`` is the sweep's process: a worker
    that is a process of its own (not a thread of the sweep's) takes over its signals here: it ignores SIGINT
    (Ctrl-C reaches the whole foreground group; the sweep stops the members itself) and turns SIGTERM into a
    checkpointed stop.
    """

    name = "packbed-members"

    def __init__(self, warm: str | None = None, sweep_pid: int | None = None):
        self.warm = warm
        self.sweep_pid = sweep_pid
        self.sweep_host = socket.gethostname()  # a pid names a process on one host only

    def setup(self, worker: Any) -> None:
        global _local_sweep_pid
        accept()
        here = socket.gethostname() == self.sweep_host
        in_the_sweep = here and os.getpid() == self.sweep_pid  # a threaded LocalCluster: its signals are the sweep's
        if not in_the_sweep and threading.current_thread() is threading.main_thread():
            _local_sweep_pid = self.sweep_pid if here and os.getppid() == self.sweep_pid else None
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, _worker_sigterm)
        from packbed.plugin.manager import get_plugins

        plugins = get_plugins()
        if self.warm:
            try:
                from packbed.engine import Run
                from packbed.pipeline import load_pipeline

                Run(load_pipeline(self.warm, plugins), plugins)
            except Exception:  # noqa: BLE001  (only a head start: the member itself reports any fault)
                pass


def run_member(job: dict[str, Any]) -> dict[str, Any]:
    """Run (or resume, or skip) one member; a dict says how it went. Raises only :class:`MemberInterrupted`."""
    from packbed.errors import PackbedError
    from packbed.plugin.manager import get_plugins
    from packbed.runs.runner import Interrupted, execute, resume

    base = {"id": job["id"], "host": socket.gethostname(), "worker_pid": os.getpid()}
    if _stop.is_set() and _stop_by_sweep:
        return _stopped(base, "the sweep is stopping")
    run_dir = Path(job["dir"])
    start = time.perf_counter()
    fd, waited = _claim(lock_path(run_dir))
    base["waited"] = waited
    try:
        found = state(run_dir)
        if found == "done":
            return {**base, "status": "done", "action": "skipped", "seconds": time.perf_counter() - start}
        if found == "foreign":
            return {**base, "status": "failed", "seconds": 0.0,
                    "reason": f"{run_dir}: exists and is not a packbed run directory; remove it"}
        _use_threads(member_threads(job.get("workers_by_host", {})))
        plugins = get_plugins()
        result = {**base, "status": "done", "action": "ran"}
        with _Counted():
            if _stop.is_set():  # the stop came while this task waited for the lock
                return _stopped(base, "the sweep is stopping")
            try:
                if found == "resume":
                    _, restored = resume(run_dir, plugins, progress=_progress)
                    result.update(action="resumed", resumed_from=restored)
                else:
                    from packbed.pipeline import load_pipeline

                    pipeline = load_pipeline(job["pipeline"], plugins)
                    # "restart": only pipeline.yaml there (stopped before its first checkpoint): nothing to lose
                    execute(pipeline, plugins, run_dir, force=found == "restart", progress=_progress)
            except Interrupted as stop:
                if _stop_by_sweep:
                    return _stopped(base, str(stop))
                raise MemberInterrupted(f"{job['id']}: {stop}") from None
            except PackbedError as exc:
                return {**base, "status": "failed", "seconds": time.perf_counter() - start, "reason": str(exc)}
            except Exception as exc:  # noqa: BLE001  (a member's fault is its result, never the worker's)
                reason = f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}"
                return {**base, "status": "failed", "seconds": time.perf_counter() - start, "reason": reason}
        result["seconds"] = time.perf_counter() - start
        return result
    finally:
        os.close(fd)
