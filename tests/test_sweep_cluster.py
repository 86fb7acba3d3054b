"""A sweep against a real Dask cluster started by Dask's own commands, with a worker killed mid-member.

``dask scheduler`` and two ``dask worker`` processes listen on 127.0.0.1 only,
on free ports. While a member is running, its worker (the process holding
the member's lock, with its nanny and the member's ``packbed run`` child: the
whole process group, as a machine that dies) is killed with SIGKILL. The
scheduler gives the member to the other worker, whose task resumes it from
its checkpoint; the finished bed must equal, array for array, the bed of an
uninterrupted ``packbed run`` of the same member pipeline.
"""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import run_cli, write_yaml
from packbed.runs.checkpoint import CHECKPOINT_NAME, read
from packbed.errors import PackbedError
from test_sweep import same_bed

TIMEOUT = 300.0
# the fixed step makes a member last seconds, so the kill lands inside one
BASE = {
    "name": "killme",
    "seed": 1,
    "column": {"diameter": 4.0},
    "particles": [{"shape": "cylinder", "diameter": 1.0, "height": 1.0, "markers": 200}],
    "settle": {"step": "fixed"},
    "stop": {"fill_height": None, "max_elements": 60},
    "analysers": ["geometric"],
    "run": {"checkpoint_every": 5, "checkpoint_seconds": 600.0},
}
SWEEP = {"name": "killsweep", "pipeline": "base.yaml", "seeds": [21, 22, 23]}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def dask(*args: str, log: Path) -> subprocess.Popen:
    """``dask ARGS`` (the command Dask installs; ``python -m dask`` is the same entry point) in its own session."""
    handle = open(log, "w")
    return subprocess.Popen([sys.executable, "-m", "dask", *args], stdout=handle, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, start_new_session=True)


def kill_group(process: subprocess.Popen) -> None:
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    try:
        process.wait(timeout=30)
    except subprocess.TimeoutExpired:
        pass


def elements_saved(run_dir: Path) -> int:
    try:
        return read(run_dir / CHECKPOINT_NAME).elements
    except PackbedError:
        return -1


def wait_for(condition, what: str, timeout: float = TIMEOUT, step: float = 0.1):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = condition()
        if value:
            return value
        time.sleep(step)
    raise AssertionError(f"timed out waiting for {what}")


def test_a_worker_killed_mid_member_costs_only_its_last_checkpoint_interval(tmp_path):
    write_yaml(tmp_path / "base.yaml", BASE)
    sweep_file = write_yaml(tmp_path / "sweep.yaml", SWEEP)
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    started: list[subprocess.Popen] = []
    try:
        started.append(dask("scheduler", "--host", "127.0.0.1", "--port", str(port),
                            "--dashboard-address", f"127.0.0.1:{free_port()}", log=tmp_path / "scheduler.log"))
        workers = []
        for name in ("w1", "w2"):
            worker = dask("worker", address, "--name", name, "--nworkers", "1", "--nthreads", "1", "--host", "127.0.0.1",
                          "--no-dashboard", "--death-timeout", "120", "--local-directory", str(tmp_path / name),
                          log=tmp_path / f"{name}.log")
            started.append(worker)
            workers.append(worker)
        wait_for(lambda: all((tmp_path / f"{n}.log").read_text().count("Registered to") for n in ("w1", "w2")),
                 "both workers to register")
        out = tmp_path / "out"
        with open(tmp_path / "sweep.log", "w") as log:
            sweep = subprocess.Popen([sys.executable, "-m", "packbed.cli", "sweep", str(sweep_file), "--out", str(out),
                                      "--scheduler", address], stdout=log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True)
        started.append(sweep)
        members = [out / "base" / f"seed-{seed}" for seed in SWEEP["seeds"]]

        def running_member():
            for member in members:
                if elements_saved(member) >= 10 and not (member / "report.json").exists():
                    return member
            return None

        victim = wait_for(running_member, "a member with two checkpoints and no report", step=0.05)
        owner = json.loads((victim.parent / f".{victim.name}.lock").read_text())["pid"]
        group = os.getpgid(owner)
        killed = next(w for w in workers if w.pid == group)  # the member's worker, not the scheduler or the sweep
        saved = elements_saved(victim)
        kill_group(killed)

        assert sweep.wait(timeout=TIMEOUT) == 0, (tmp_path / "sweep.log").read_text()
        text = (tmp_path / "sweep.log").read_text()
        assert f"scheduler {address} with 2 workers; dashboard: http://127.0.0.1:" in text
        assert "3 of 3 members done" in text and "0 failed" in text
        resumed = re.search(rf"base/{victim.name} resumed from its checkpoint at (\d+) elements", text)
        assert resumed, text
        assert int(resumed.group(1)) >= saved >= 10  # no more lost than what came after the last checkpoint
        status = json.loads((out / "sweep_status.json").read_text())
        assert {m["started"] for m in status.values()} == {"process"}  # a scheduler's workers fork from no server
    finally:
        for process in reversed(started):
            kill_group(process)
    for member in members:
        assert json.loads((member / "report.json").read_text())["counts"]["elements"] == 60
    reference = tmp_path / "reference"
    result = run_cli("run", str(out / "base" / f"{victim.name}.yaml"), "--out", str(reference), timeout=TIMEOUT)
    assert result.returncode == 0, result.stderr
    assert same_bed(victim, reference)


def _ignoring_sigint():
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@pytest.mark.parametrize("started", ["foreground", "background"])
def test_ctrl_c_stops_the_sweep_with_every_running_member_checkpointed(tmp_path, started):
    """SIGINT to the whole foreground group, as Ctrl-C in a terminal: exit 130, no worker traceback, and the
    running member leaves a checkpoint for the rerun (no member process outlives the sweep).

    ``background``: started as a shell without job control starts ``cmd &``, with SIGINT ignored; a signal
    sent to it on purpose still stops it, as it stops ``packbed run``. (The sweep used to put the ignored
    handler back and run on; this test failed so whenever the test run itself had been started that way.)"""
    write_yaml(tmp_path / "base.yaml", dict(BASE, stop={"fill_height": None, "max_elements": 400}))
    sweep_file = write_yaml(tmp_path / "sweep.yaml", dict(SWEEP, seeds=[31]))
    member = tmp_path / "out" / "base" / "seed-31"
    sweep = subprocess.Popen([sys.executable, "-m", "packbed.cli", "sweep", str(sweep_file), "--out",
                              str(tmp_path / "out"), "--workers", "1"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             stdin=subprocess.DEVNULL, text=True, start_new_session=True,
                             preexec_fn=_ignoring_sigint if started == "background" else None)
    try:
        wait_for(lambda: elements_saved(member) >= 5, "the member's first checkpoints")
        os.killpg(sweep.pid, signal.SIGINT)
        _, err = sweep.communicate(timeout=120)
    finally:
        kill_group(sweep)
    assert sweep.returncode == 130, err
    assert "Traceback" not in err and "rerun the same command to resume" in err
    assert elements_saved(member) >= 5 and not (member / "report.json").exists()
    import fcntl

    def lock_free() -> bool:  # no member process left holding it (one may take a moment to write its checkpoint)
        with open(member.parent / f".{member.name}.lock") as handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
                return True
            except BlockingIOError:
                return False

    wait_for(lock_free, "the member's lock to be released", timeout=60)
