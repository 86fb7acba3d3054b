"""Run a sweep's members on Dask: a LocalCluster by default, or a scheduler by address.

Before anything is submitted, every member's pipeline file is written (or
checked unchanged) and every member's run directory is checked against it;
finished members are skipped without a task. Each remaining member is one
Dask task (:func:`packbed.sweep.member.run_member`), submitted with retries, so a
member whose run was stopped by a signal is run again and resumes its
checkpoint; a worker that dies mid-member makes the scheduler give the task
to another worker (up to ``distributed.scheduler.allowed-failures`` times),
whose task resumes the member from its last checkpoint.
"""

from __future__ import annotations

import contextlib
import json
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from packbed.runs import interrupt
from packbed.solids.bed import atomic_write_text
from packbed.errors import PackbedError
from packbed.sweep.member import (MemberInterrupted, accept_children, forked_from, host_cores, lock_path, run_member,
                                  state, stop_children)
from packbed.runs.rundir import PIPELINE_NAME
from packbed.sweep.spec import SWEEP_NAME, Sweep, describe, member_text

STATUS_NAME = "sweep_status.json"
#: Retries of a member whose run a signal stopped (each resumes the checkpoint).
SIGNAL_RETRIES = 3
#: Seconds between progress lines while no member finishes.
PROGRESS_EVERY = 30.0
#: Dask settings for the local cluster, whose scheduler and workers share this process and so its cores with
#: the members' runs. The workers' statistical profiler (every 10 ms), the event loop's 20 ms tick and work
#: stealing cost an idle cluster of two workers about 10 % of a core (docs/ensembles.md); they serve tasks that
#: compute in the worker, and a member computes in a child process. One task per worker at a time: none waits
#: queued behind another while a worker idles.
LOCAL_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.scheduler.work-stealing": False,
    "distributed.scheduler.worker-saturation": 1.0,
}


@dataclass
class Outcome:
    done: int = 0
    skipped: int = 0
    failed: list[tuple[str, str]] = field(default_factory=list)
    results: dict[str, dict[str, Any]] = field(default_factory=dict)


def prepare(sweep: Sweep, out: Path) -> list[dict[str, Any]]:
    """Write ``sweep.json`` and the members' pipeline files; the jobs of the members not yet finished.

    A member whose run directory holds another pipeline than the sweep now
    gives is refused (one line, before anything runs): its checkpoint or bed
    belongs to other parameters.
    """
    out = out.resolve()
    texts = {member.id: member_text(member, sweep) for member in sweep.members}
    for member in sweep.members:
        run_dir = out / member.id
        copy = run_dir / PIPELINE_NAME
        if copy.is_file() and copy.read_text() != texts[member.id]:
            raise PackbedError(f"{run_dir}: ran with another pipeline than {sweep.file} now gives for this member; "
                               "use another --out, or remove that run directory")
        if state(run_dir) == "foreign":
            raise PackbedError(f"{run_dir}: exists and is not a packbed run directory; remove it or use another --out")
    try:
        out.mkdir(parents=True, exist_ok=True)
        if (out / SWEEP_NAME).is_file() is False and any(p for p in out.iterdir() if p.name != STATUS_NAME):
            raise PackbedError(f"{out}: not empty and not a sweep directory; use another --out")
        atomic_write_text(out / SWEEP_NAME, json.dumps(describe(sweep), indent=1))
        jobs = []
        for member in sweep.members:
            file = out / member.pipeline_file
            file.parent.mkdir(parents=True, exist_ok=True)
            if not file.is_file() or file.read_text() != texts[member.id]:
                atomic_write_text(file, texts[member.id])
            if state(out / member.id) != "done":
                jobs.append({"id": member.id, "pipeline": str(file), "dir": str(out / member.id), "cwd": str(out)})
    except OSError as exc:
        raise PackbedError(f"{exc.filename or out}: cannot write ({exc.strerror or exc})") from None
    return jobs


class Cluster:
    """A ``distributed.Client`` on a fresh LocalCluster or on the scheduler at ``address``; closes both."""

    def __init__(self, address: str | None, workers: int | None):
        import logging

        import dask
        from distributed import Client, LocalCluster
        from distributed.utils import silence_logging_cmgr

        from packbed.sweep import dashboard

        self.cluster = None
        self.scope = None
        try:
            if address:
                self.client = Client(address, timeout="20s")
            else:
                # One single-threaded worker per core, as threads of this process: a member runs in a child
                # process of its own (member.py), so a worker only waits on it, and worker processes would add
                # seconds of start-up (each imports Dask) to every sweep for nothing.
                # For the cluster's life, put back on close: its settings, and its logs held at errors until it
                # has closed (LocalCluster's own silence_logs ends before the last comms close, whose INFO
                # lines came with a traceback at the end of a sweep that had finished well).
                self.scope = contextlib.ExitStack()
                self.scope.enter_context(dask.config.set(LOCAL_CLUSTER_CONFIG))
                self.scope.enter_context(silence_logging_cmgr(logging.ERROR))
                self.cluster = LocalCluster(n_workers=workers or host_cores(), threads_per_worker=1,
                                            processes=False, protocol="tcp://", host="127.0.0.1",
                                            dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR,
                                            memory_limit=0,  # a member's memory is its child's, not this process's
                                            scheduler_kwargs={"dashboard": False})
                dashboard.install(self.cluster.scheduler)  # bokeh's dashboard, on its first request
                self.client = Client(self.cluster)
        except (OSError, TimeoutError, ValueError) as exc:
            self.close()
            raise PackbedError(f"--scheduler {address}: cannot connect ({exc})" if address else
                               f"cannot start a local Dask cluster ({exc})") from None

    @property
    def dashboard(self) -> str:
        try:
            return self.client.dashboard_link or "none"
        except Exception:  # no bokeh, or the scheduler has no dashboard
            return "none"

    def workers(self) -> int:
        return len(self.client.scheduler_info().get("workers", {}))

    def workers_by_host(self) -> dict[str, int]:
        """How many of the cluster's workers share each host (by the address they serve on)."""
        counts: dict[str, int] = {}
        for address in self.client.scheduler_info().get("workers", {}):
            host = address.rsplit(":", 1)[0].split("://")[-1]
            counts[host] = counts.get(host, 0) + 1
        return counts

    def running(self, keys: set[str]) -> int:
        """Members being run now: those the scheduler has handed to workers, at most one per worker thread
        (a worker may hold a queued task besides the one it runs)."""
        try:
            info = self.client.scheduler_info().get("workers", {})
            threads = {address: worker.get("nthreads", 1) for address, worker in info.items()}
            return sum(min(threads.get(address, 1), sum(1 for key in tasks if key in keys))
                       for address, tasks in self.client.processing().items())
        except Exception:  # a dying scheduler connection; the next line will say more
            return 0

    def close(self) -> None:
        for thing in (getattr(self, "client", None), self.cluster):
            if thing is not None:
                try:
                    thing.close()
                except Exception:
                    pass
        if self.scope is not None:
            self.scope.close()
            self.scope = None


def run_sweep(sweep: Sweep, out: Path, *, scheduler: str | None = None, workers: int | None = None,
              echo: Callable[[str], None] = print, progress_every: float = PROGRESS_EVERY,
              checked: Callable[[], object] | None = None, forks: Any = None) -> Outcome:
    """Run every unfinished member of ``sweep`` into ``out``; returns what happened to each.

    ``checked``, where given, waits for the check of the members' pipelines that runs elsewhere (a child
    process: :mod:`packbed.sweep.check`) and raises if it failed. The cluster starts while that check runs;
    nothing is written or submitted before it has returned, and a fault it finds is raised before one of the
    cluster's own, as when the check ran first. ``forks``, where given, is the fork server
    (:class:`packbed.sweep.forkserver.ForkServer`) that the local cluster's workers fork their members from.
    """
    cluster = None
    try:
        if any(state(out / member.id) != "done" for member in sweep.members):
            try:
                cluster = Cluster(scheduler, workers)
            except PackbedError:
                if checked is not None:
                    checked()
                raise
        if checked is not None:
            checked()
        jobs = prepare(sweep, out)
        outcome = Outcome(skipped=len(sweep.members) - len(jobs))
        total = len(sweep.members)
        echo(f"sweep '{sweep.name}': {len(sweep.groups)} group{'s' * (len(sweep.groups) != 1)}, {total} members; "
             f"{outcome.skipped} finished already, {len(jobs)} to run, in {out}")
        if jobs:
            cluster = cluster or Cluster(scheduler, workers)  # a member's report went missing since the look above
            with forked_from(forks if scheduler is None else None):
                _submit_and_wait(jobs, cluster, outcome, total, echo, progress_every, scheduler)
    finally:
        if cluster is not None:
            cluster.close()
    statuses = {m.id: outcome.results.get(m.id, {"status": "done", "action": "skipped"}) for m in sweep.members}
    atomic_write_text(out / STATUS_NAME, json.dumps(statuses, indent=1))
    echo(f"sweep '{sweep.name}': {outcome.done + outcome.skipped} of {total} members done "
         f"({outcome.skipped} were finished already), {len(outcome.failed)} failed")
    for member, reason in outcome.failed:
        echo(f"  failed: {member}: {reason}")
    return outcome


def _submit_and_wait(jobs, cluster: Cluster, outcome: Outcome, total: int, echo, progress_every: float,
                     scheduler: str | None) -> None:
    accept_children()
    futures = {}
    try:
        where = f"scheduler {scheduler}" if scheduler else "a local cluster"
        echo(f"  Dask: {where} with {cluster.workers()} workers; dashboard: {cluster.dashboard}")
        token = uuid.uuid4().hex[:8]
        by_host = cluster.workers_by_host()
        for job in jobs:
            job = {**job, "workers_by_host": by_host}
            key = f"packbed-member-{token}-{job['id']}"
            futures[key] = (job, cluster.client.submit(run_member, job, key=key, pure=False, retries=SIGNAL_RETRIES))
        with interrupt.catching():
            _wait(futures, cluster, outcome, total, echo, progress_every)
    except KeyboardInterrupt:
        echo("  interrupted: stopping the workers; rerun the same command to resume every unfinished member")
        # No retry may start a member again: then the local workers (this process's threads) stop their
        # members' runs, which checkpoint on SIGTERM; a scheduler's workers live elsewhere and hold none here.
        try:
            cluster.client.cancel([future for _, future in futures.values()])
        except Exception:  # a scheduler connection already gone cancels nothing; the members still stop below
            pass
        stop_children()
        raise


def _wait(futures, cluster, outcome: Outcome, total: int, echo, progress_every: float) -> None:
    """Collect the members as they finish, with a progress line at least every ``progress_every`` seconds.

    Ctrl-C (or SIGTERM) is noted (packbed.runs.interrupt) and turned into KeyboardInterrupt here, between two
    polls, whatever handler the process started with: a sweep started in the background by a shell without
    job control inherits an ignored SIGINT, and kept it, so a signal sent to it on purpose was lost (a run
    always took it); and Python's own handler raises wherever the main thread happens to be, where code that
    swallows every exception (a finaliser) can drop it.
    """
    keys = set(futures)
    pending = dict(futures)
    last_line = time.monotonic()
    while pending:
        if interrupt.received() is not None:
            raise KeyboardInterrupt
        finished = [key for key, (_, future) in pending.items() if future.done()]
        for key in finished:
            job, future = pending.pop(key)
            line = _collect(job, future, outcome)
            echo(f"  [{outcome.done + outcome.skipped} done / {cluster.running(keys)} running / "
                 f"{len(outcome.failed)} failed of {total}] {line}")
            last_line = time.monotonic()
        if pending and time.monotonic() - last_line >= progress_every:
            echo(f"  [{outcome.done + outcome.skipped} done / {cluster.running(keys)} running / "
                 f"{len(outcome.failed)} failed of {total}]")
            last_line = time.monotonic()
        if pending and not finished:
            time.sleep(0.05)


def _collect(job: dict[str, Any], future: Any, outcome: Outcome) -> str:
    member = job["id"]
    if future.status == "finished":
        result = future.result()
        outcome.results[member] = result
        if result["status"] == "done":
            outcome.done += 1
            action = result["action"]
            if result.get("resumed_from") is not None:
                action += f" from its checkpoint at {result['resumed_from']} elements"
            return f"{member} {action} in {result['seconds']:.1f} s on {result['host']}"
        outcome.failed.append((member, result["reason"]))
        return f"{member} FAILED: {result['reason']}"
    if future.status == "cancelled":
        reason = "cancelled"
    else:
        exc = future.exception()
        if isinstance(exc, MemberInterrupted):
            reason = f"{exc} (stopped {SIGNAL_RETRIES + 1} times; rerun the sweep to resume it)"
        elif type(exc).__name__ == "KilledWorker":
            reason = f"every worker that ran it died (KilledWorker); its checkpoint stays; lock {lock_path(Path(job['dir']))}"
        else:
            reason = f"{type(exc).__name__}: {' '.join(str(exc).split())[:200]}"
    outcome.results[member] = {"id": member, "status": "failed", "reason": reason}
    outcome.failed.append((member, reason))
    return f"{member} FAILED: {reason}"
