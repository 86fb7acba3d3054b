"""One sweep member on a Dask worker: claim its run directory, then ``packbed run`` it in a child process.

The member runs the very command line a user would type, ``packbed run
PIPELINE --out DIR`` (or ``run --resume DIR``), in a process of its own, so a
member's bed is bit for bit the bed of a plain ``packbed run``, its
checkpoints and signal handling are the runner's own, and a crash in a member
cannot take the worker down. A local sweep's workers fork it from the sweep's
fork server, which has checked the pipelines and so has packbed loaded
(packbed/sweep/forkserver.py); other workers start it as ``python -P -m
packbed.sweep.member_child ...``. The child dies with the worker (Linux: the
parent-death signal is SIGTERM, on which the runner writes a last
checkpoint).

No two workers ever write one run directory: the task holds an exclusive
``flock`` on ``.<seed-dir>.lock`` beside the run directory, and hands the
locked file to the child, so the lock lasts while either lives and goes
with the last of them, even when both are killed outright. A task that finds
the lock taken (the scheduler gave the member to a second worker while the
first is still running it) waits for it, then finds the member finished or
resumes it from its checkpoint.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
import signal
import socket
import subprocess
import threading
import time
from pathlib import Path
from typing import Any, Iterator

from packbed.runs import interrupt
from packbed.runs.report import REPORT_NAME
from packbed.runs.rundir import CHECKPOINT_NAME, is_run_dir
from packbed.sweep import interpreter

#: Exit statuses of a run stopped by a signal (after its last checkpoint) or killed outright.
INTERRUPTED = {130, 143, -signal.SIGKILL, -signal.SIGTERM, -signal.SIGINT, 128 + signal.SIGKILL}


#: The member runs this process has started and not yet seen end, so that a sweep whose workers are its own
#: threads can stop them (they checkpoint on SIGTERM) when it is interrupted.
_children: set[subprocess.Popen] = set()
_children_lock = threading.Lock()
#: Set by :func:`stop_children` until the next sweep starts: a worker thread that was about to start a member
#: when the stop came does not start it, or stops it at once.
_stopping = threading.Event()
#: How long a worker whose member was stopped by a signal waits to learn whether the sweep's process got it
#: too (Ctrl-C reaches the whole process group at once, and the member may end before the sweep has looked).
STOP_GRACE = 1.0
#: The local sweep's fork server (packbed/sweep/forkserver.py) while its members run: workers that are this
#: process's threads fork their members from it. None elsewhere (a scheduler's workers start processes).
_forkserver = None


class MemberInterrupted(RuntimeError):
    """The member's run was stopped by a signal; Dask retries it, and the retry resumes the checkpoint."""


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


def member_threads(workers_by_host: dict[str, int]) -> int | None:
    """Threads for a member's compiled kernels: this host's cores shared among the sweep's workers on it.

    A member's multi-threaded analysers (Monte Carlo, overlap) would otherwise
    start one thread per core in every worker, so two workers on two cores run
    four threads and both slow down; one worker alone still gets every core.
    None where this worker's host is not known (then numba's own default).
    """
    try:
        from distributed import get_worker

        host = get_worker().address.rsplit(":", 1)[0].split("://")[-1]
    except (ImportError, ValueError, AttributeError):
        return None
    count = workers_by_host.get(host)
    return threads_per_worker(count) if count else None


def threads_per_worker(workers_on_host: int) -> int:
    """This host's cores shared among ``workers_on_host`` workers, at least one each."""
    return max(1, host_cores() // workers_on_host)


def with_numba_threads(env: dict[str, str], threads: int | None) -> dict[str, str]:
    """``env`` with ``NUMBA_NUM_THREADS`` set to ``threads``, unless it is set already: a user's own setting wins."""
    if threads and "NUMBA_NUM_THREADS" not in env:
        env["NUMBA_NUM_THREADS"] = str(threads)
    return env


def _claim(path: Path) -> tuple[int, float]:
    """An exclusive lock on ``path`` (created); returns its descriptor and the seconds spent waiting."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    start = time.monotonic()
    fcntl.flock(fd, fcntl.LOCK_EX)  # blocks while another worker's task or its child holds it
    owner = {"host": socket.gethostname(), "pid": os.getpid(), "since": time.time()}
    os.ftruncate(fd, 0)
    os.pwrite(fd, json.dumps(owner).encode(), 0)
    return fd, time.monotonic() - start


def _reason(stderr: str, code: int) -> str:
    lines = [line.strip() for line in stderr.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith("packbed: ")]
    text = (errors or lines or [f"exit status {code}"])[-1]
    return text.removeprefix("packbed: error: ").removeprefix("packbed: ")


@contextlib.contextmanager
def forked_from(server) -> Iterator[None]:
    """Members started by this process's workers are forked from ``server`` (None: as processes) meanwhile."""
    global _forkserver
    _forkserver = server
    try:
        yield
    finally:
        _forkserver = None


def accept_children() -> None:
    """A sweep starts in this process: its workers may start member runs again."""
    with _children_lock:
        _stopping.clear()


def stop_children(timeout: float = 60.0) -> None:
    """SIGTERM every member run this process started that is still going, and wait for each to checkpoint."""
    with _children_lock:
        _stopping.set()
        running = list(_children)
    for child in running:
        if child.poll() is None:
            child.terminate()
    deadline = time.monotonic() + timeout
    for child in running:
        try:
            child.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            child.kill()


def _stopped_result(base: dict[str, Any], reason: str) -> dict[str, Any]:
    """A member left at its checkpoint because the sweep is stopping: returned, not raised.

    The sweep has cancelled its tasks by then, and nobody reads this. Raised, it would be a failed task, which
    Dask logs with its traceback and retries if the error comes before the cancel has reached the worker.
    """
    return {**base, "status": "stopped", "seconds": 0.0, "reason": reason}


def _the_sweep_is_stopping() -> bool:
    """Whether the signal that stopped a member also stopped this sweep (Ctrl-C to the process group).

    Only a sweep's own process notes signals (packbed.runs.interrupt) and has workers as threads; a scheduler's
    worker is neither, and a member stopped there is retried. Here the member may end before the sweep's
    main thread has noted the signal and stopped: wait a moment for each.
    """
    if _stopping.is_set():
        return True
    if not interrupt.installed():
        return False
    deadline = time.monotonic() + STOP_GRACE
    while interrupt.received() is None:
        if _stopping.wait(0.02):
            return True
        if time.monotonic() > deadline:
            return False  # the member alone was stopped: a retry resumes it
    return _stopping.wait(60.0)


def run_member(job: dict[str, Any]) -> dict[str, Any]:
    """Run (or resume, or skip) one member; a dict says how it went. Raises only :class:`MemberInterrupted`."""
    run_dir = Path(job["dir"])
    start = time.perf_counter()
    fd, waited = _claim(lock_path(run_dir))
    try:
        found = state(run_dir)
        base = {"id": job["id"], "host": socket.gethostname(), "worker_pid": os.getpid(), "waited": waited}
        if found == "done":
            return {**base, "status": "done", "action": "skipped", "seconds": time.perf_counter() - start}
        if found == "foreign":
            return {**base, "status": "failed", "seconds": 0.0,
                    "reason": f"{run_dir}: exists and is not a packbed run directory; remove it"}
        args = ["run", "--quiet"]
        args += ["--resume", str(run_dir)] if found == "resume" else [job["pipeline"], "--out", str(run_dir)]
        args += ["--force"] if found == "restart" else []  # only pipeline.yaml there: nothing to lose
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        env.pop("PACKBED_PROGRESS", None)
        with_numba_threads(env, member_threads(job.get("workers_by_host", {})))
        if _stopping.is_set():
            return _stopped_result(base, "the sweep is stopping")
        server = _forkserver
        child = server.start(args, env, job.get("cwd"), fd) if server is not None else None
        started = "forked" if child is not None else "process"
        if child is None:
            child = subprocess.Popen(
                interpreter.command("packbed.sweep.member_child", str(os.getpid()), *args),
                stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                pass_fds=(fd,), env=interpreter.environment(env), cwd=job.get("cwd") or None,
            )
        with _children_lock:
            _children.add(child)
            if _stopping.is_set():  # the stop came while this run was starting
                child.terminate()
        try:
            stdout, stderr = child.communicate()
        except BaseException:  # the task itself is being torn down: the child checkpoints on SIGTERM
            child.terminate()
            child.wait()
            raise
        finally:
            with _children_lock:
                _children.discard(child)
        seconds = time.perf_counter() - start
        base["started"] = started
        if child.returncode in INTERRUPTED:
            if _the_sweep_is_stopping():
                return _stopped_result(base, _reason(stderr, child.returncode))
            raise MemberInterrupted(f"{job['id']}: {_reason(stderr, child.returncode)}")
        if child.returncode != 0:
            return {**base, "status": "failed", "seconds": seconds, "exit_code": child.returncode,
                    "reason": _reason(stderr, child.returncode)}
        result = {**base, "status": "done", "action": "ran", "seconds": seconds, "stdout": stdout[-4000:]}
        restored = re.search(r"^packbed: resumed .* from (\d+) elements$", stderr, re.MULTILINE)
        if found == "resume":
            result.update(action="resumed", resumed_from=int(restored.group(1)) if restored else None)
        return result
    finally:
        os.close(fd)
