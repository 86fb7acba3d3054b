"""Sweeps: the sweep file, its checks, a real Dask LocalCluster run, resume, failures and the ensemble report.

The members are tiny (a Dc = 4 column, 14 elements, adaptive step), so a
member costs about an interpreter start; one LocalCluster run of four members
is shared by the tests that read its results.
"""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO, run_cli, write_yaml
from packbed.sweep.spec import load_sweep, parse_path, set_path

TIMEOUT = 300.0
BASE = {
    "name": "tiny",
    "seed": 1,
    "column": {"diameter": 4.0},
    "particles": [{"shape": "cylinder", "diameter": 1.0, "height": 1.0, "markers": 200}],
    "settle": {"step": "adaptive"},
    "stop": {"fill_height": None, "max_elements": 14},
    "analysers": ["geometric", {"analyser": "montecarlo", "points": 5000, "z_min": 0.5, "z_max": 1.5}],
    "run": {"checkpoint_every": 3},
}
SWEEP = {"name": "tinysweep", "pipeline": "base.yaml", "seeds": [3, 4], "matrix": {"particles[0].markers": [200, 300]}}


def make_sweep(folder: Path, sweep: dict | None = None, base: dict | None = None) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    write_yaml(folder / "base.yaml", base or BASE)
    return write_yaml(folder / "sweep.yaml", sweep or SWEEP)


def run_here(*args: str) -> subprocess.CompletedProcess:
    """The CLI in this process, for checks that refuse before anything runs (no cluster, no children)."""
    from click.testing import CliRunner

    from packbed.cli import main

    result = CliRunner().invoke(main, list(args))
    return subprocess.CompletedProcess(args, result.exit_code, result.stdout, result.stderr)


def bed_arrays(run_dir: Path) -> dict[str, np.ndarray]:
    with np.load(run_dir / "bed.npz", allow_pickle=False) as data:
        return {key: data[key] for key in data.files}


def same_bed(a: Path, b: Path) -> bool:
    left, right = bed_arrays(a), bed_arrays(b)
    return left.keys() == right.keys() and all(np.array_equal(left[k], right[k]) for k in left)


# ---- the sweep file ------------------------------------------------------------------


def test_dotted_paths_parse_and_set():
    assert parse_path("particles[0].markers") == ["particles", 0, "markers"]
    assert parse_path("stages[1].forces[0].magnitude") == ["stages", 1, "forces", 0, "magnitude"]
    for bad in ("a..b", "[0]", "a.", "a[x]", ".a", "a b", ""):
        with pytest.raises(ValueError):
            parse_path(bad)
    data = {"particles": [{"shape": "cylinder"}], "analysers": ["geometric", "montecarlo"]}
    set_path(data, "particles[0].markers", 300)
    set_path(data, "analysers[1].points", 1000)  # a bare name becomes {analyser: name}
    set_path(data, "settle.preset", "fast")  # missing sections are created
    assert data == {"particles": [{"shape": "cylinder", "markers": 300}],
                    "analysers": ["geometric", {"analyser": "montecarlo", "points": 1000}], "settle": {"preset": "fast"}}
    with pytest.raises(ValueError, match=r"particles\[1\] does not exist"):
        set_path(data, "particles[1].markers", 1)


def test_members_are_the_product_of_the_matrix_times_the_seeds(tmp_path, plugins):
    sweep = {"pipeline": "base.yaml", "seeds": {"start": 10, "count": 3}, "set": {"stop.max_elements": 5},
             "unset": ["settle.step"],
             "matrix": {"column.diameter": [4, 5], "settle.preset": ["fast", "published"]}}
    loaded = load_sweep(make_sweep(tmp_path, sweep), plugins)
    assert len(loaded.groups) == 4 and len(loaded.members) == 12
    assert [m.seed for m in loaded.members[:3]] == [10, 11, 12]
    assert {(g.values["column.diameter"], g.values["settle.preset"]) for g in loaded.groups} == \
        {(4, "fast"), (4, "published"), (5, "fast"), (5, "published")}
    member = loaded.members[-1]
    assert member.data["column"]["diameter"] == 5 and member.data["settle"] == {"preset": "published"}
    assert member.data["stop"]["max_elements"] == 5 and member.data["seed"] == 12
    assert len({g.dir for g in loaded.groups}) == 4


def test_a_list_of_matrices_is_their_union_one_knob_at_a_time(tmp_path, plugins):
    sweep = {"pipeline": "base.yaml", "seeds": [1],
             "matrix": [{"settle.stiffness": [50, 200]}, {"particles[0].markers": [100, 300, 400]}]}
    loaded = load_sweep(make_sweep(tmp_path, sweep), plugins)
    assert [g.values for g in loaded.groups] == [{"settle.stiffness": 50}, {"settle.stiffness": 200},
                                                 {"particles[0].markers": 100}, {"particles[0].markers": 300},
                                                 {"particles[0].markers": 400}]


@pytest.mark.parametrize("matrix, line_key, words", [
    ({"column.diameter": [4, 0.5]}, "matrix.column.diameter", ["must be > 1", "0.5"]),
    ({"particles[0].markers": [3]}, "matrix.particles[0].markers", ["must be an integer >= 8"]),
    ({"particles[2].markers": [300]}, "matrix.particles[2].markers", ["particles[2] does not exist"]),
    ({"settle.stifness": [1.0]}, "matrix.settle.stifness", ["unknown key", "did you mean 'stiffness'"]),
    ({"seed": [1, 2]}, "matrix.seed", ["use 'seeds'"]),
    ({"column.diameter": 4}, "matrix.column.diameter", ["non-empty list"]),
])
def test_every_member_is_checked_before_anything_runs(tmp_path, matrix, line_key, words):
    file = make_sweep(tmp_path, {"pipeline": "base.yaml", "seeds": [1, 2], "matrix": matrix})
    result = run_here("sweep", str(file), "--out", str(tmp_path / "out"))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr
    key = line_key.removeprefix("matrix.")
    line = next(i + 1 for i, text in enumerate(file.read_text().splitlines()) if text.strip().startswith(f"{key}:"))
    assert lines[0].startswith(f"packbed: error: {file}:{line}: {line_key}: ")
    for word in words:
        assert word in lines[0]
    assert not (tmp_path / "out").exists()  # nothing written, nothing submitted


@pytest.mark.parametrize("path", sorted((REPO / "configs" / "sweeps").glob("*.yaml")), ids=lambda p: p.name)
def test_shipped_sweep_files_check(plugins, path):
    """Every member of every shipped sweep passes the pipeline checks ('packbed sweep --check')."""
    loaded = load_sweep(path, plugins)
    assert loaded.members and len({m.id for m in loaded.members}) == len(loaded.members)


def test_the_sweeps_own_process_lays_out_its_members_without_the_engine(tmp_path, plugins):
    """A sweep's process reads its file and runs its members without numba, the plugins or trimesh: those are
    the check's, in a child process beside the cluster's start (packbed/sweep/check.py)."""
    file = make_sweep(tmp_path)
    code = ("import sys; from packbed.sweep.spec import load_sweep; import packbed.sweep.run, packbed.sweep.check; "
            "sweep = load_sweep(sys.argv[1], None); "
            "print(*[m.id for m in sweep.members]); print(*[m for m in ('numba', 'trimesh', 'packbed_shapes') "
            "if m in sys.modules] or ['none'])")
    done = subprocess.run([sys.executable, "-c", code, str(file)], capture_output=True, text=True, timeout=TIMEOUT)
    assert done.returncode == 0, done.stderr
    ids, imported = done.stdout.splitlines()
    assert ids.split() == [m.id for m in load_sweep(file, plugins).members]
    assert imported == "none"


@pytest.mark.parametrize("kind", ["PipelineCheck", "ForkServer"])
def test_a_check_that_dies_stops_the_sweep_with_its_status(tmp_path, kind):
    """A check process killed before its verdict is a failed check, not a passed one."""
    from packbed.sweep.check import CheckFailed, PipelineCheck
    from packbed.sweep.forkserver import ForkServer

    file = make_sweep(tmp_path)
    check = PipelineCheck(file) if kind == "PipelineCheck" else ForkServer(file, numba_threads=1)
    check.process.kill()
    with pytest.raises(CheckFailed) as failed:
        check.wait()
    assert failed.value.code == 128 + signal.SIGKILL
    assert failed.value.text == ("packbed: error: the check of the sweep's pipelines was stopped by signal "
                                 f"{signal.SIGKILL.value}, before its verdict")
    check.stop()  # after the verdict: nothing left to end, and no error


def fork_servers_of(sweep_file: Path) -> list[int]:
    """Pids of fork servers still alive for ``sweep_file`` (Linux: read from /proc)."""
    found = []
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            words = cmdline.read_bytes().split(b"\0")
        except OSError:
            continue
        if b"packbed.sweep.forkserver" in words and str(sweep_file).encode() in words:
            found.append(int(cmdline.parent.name))
    return found


def test_a_member_runs_as_a_process_when_its_fork_server_is_gone(tmp_path, plugins):
    """The fork server only saves each member its start: a member the server cannot fork still runs."""
    from packbed.sweep import member
    from packbed.sweep.forkserver import ForkServer

    file = make_sweep(tmp_path, dict(SWEEP, seeds=[8], matrix={"particles[0].markers": [200]}))
    out = tmp_path / "out"
    write_members(file, out, plugins)
    server = ForkServer(file, numba_threads=1)
    try:
        assert server.wait() == ""
        server.process.kill()
        server.process.wait()
        job = {"id": "markers-200/seed-8", "pipeline": str(out / "markers-200" / "seed-8.yaml"),
               "dir": str(out / "markers-200" / "seed-8"), "cwd": str(out)}
        with member.forked_from(server):
            result = member.run_member(job)
    finally:
        server.stop()
    assert result["status"] == "done" and result["started"] == "process", result
    assert json.loads((out / "markers-200" / "seed-8" / "report.json").read_text())["complete"]


def test_a_fork_server_stopped_before_its_verdict_ends_at_once(tmp_path):
    """A sweep ending without the check's verdict (Ctrl-C during the check) does not wait for the check."""
    from packbed.sweep.forkserver import ForkServer

    server = ForkServer(make_sweep(tmp_path), numba_threads=1)
    began = time.monotonic()
    server.stop()
    assert server.process.returncode == -signal.SIGKILL  # killed, not left to finish its check
    assert time.monotonic() - began < 1.0


def test_a_forked_member_is_signalled_through_its_pidfd(tmp_path, plugins):
    """terminate() reaches the member it forked (which checkpoints), and the pidfd goes with the member's end."""
    from packbed.runs.rundir import CHECKPOINT_NAME
    from packbed.sweep.forkserver import ForkServer

    long_base = dict(BASE, stop={"fill_height": None, "max_elements": 100000})  # runs until it is stopped
    file = make_sweep(tmp_path, dict(SWEEP, seeds=[8], matrix={"particles[0].markers": [200]}), long_base)
    out = tmp_path / "out"
    write_members(file, out, plugins)
    run_dir = out / "markers-200" / "seed-8"
    server = ForkServer(file, numba_threads=1)
    try:
        assert server.wait() == ""
        with open(tmp_path / "lock", "w") as lock:
            child = server.start(["run", "--quiet", str(out / "markers-200" / "seed-8.yaml"), "--out", str(run_dir)],
                                 {**os.environ, "NUMBA_NUM_THREADS": "1"}, str(out), lock.fileno())
        assert child is not None
        if hasattr(os, "pidfd_open"):
            assert child._pidfd is not None
        deadline = time.monotonic() + TIMEOUT
        while not (run_dir / CHECKPOINT_NAME).exists() and time.monotonic() < deadline:
            time.sleep(0.05)  # filling, with its SIGTERM handler in place
        child.terminate()
        child.communicate()
    finally:
        server.stop()
    assert child.returncode == 128 + signal.SIGTERM, child.returncode  # the member's own checkpointed exit
    assert child._pidfd is None
    assert not (run_dir / "report.json").exists()


@pytest.mark.skipif(not hasattr(os, "pidfd_open"), reason="no pidfd_open on this platform (Linux >= 5.3 has it)")
def test_an_ended_forked_members_pid_number_is_left_alone():
    """The kernel reaps a forked member at once and may hand its pid number on: a late terminate() must not
    reach whoever has it now."""
    from packbed.sweep.forkserver import ForkedMember

    ended = subprocess.Popen([sys.executable, "-c", "pass"])
    pidfd = os.pidfd_open(ended.pid)
    ended.wait()
    bystander = subprocess.Popen(["sleep", "30"])
    status, writer = os.pipe()
    try:
        member = ForkedMember(bystander.pid, {"status": status}, pidfd)  # its pid number, now the bystander's
        member.terminate()
        member.kill()
        time.sleep(0.2)
        assert bystander.poll() is None
    finally:
        bystander.kill()
        bystander.wait()
        for fd in (status, writer, pidfd):
            os.close(fd)


def test_a_sweeps_child_processes_import_its_packbed_not_the_working_directorys(tmp_path, plugins, monkeypatch):
    """``python -m`` puts the working directory first on the path: a sweep run from a checkout of packbed, with
    packbed installed from it, had its check, fork server and members import the checkout's packbed, not the
    installed one the sweep runs (other code; and numba's cache, keyed on the kernel files, compiled again)."""
    from packbed.sweep import member
    from packbed.sweep.check import PipelineCheck
    from packbed.sweep.forkserver import ForkServer

    elsewhere = tmp_path / "elsewhere"
    (elsewhere / "packbed").mkdir(parents=True)
    (elsewhere / "packbed" / "__init__.py").write_text("raise ImportError('not the packbed the sweep runs')\n")
    file = make_sweep(tmp_path / "sweep", dict(SWEEP, seeds=[8], matrix={"particles[0].markers": [200]}))
    out = tmp_path / "out"
    write_members(file, out, plugins)
    monkeypatch.chdir(elsewhere)
    check = PipelineCheck(file)
    assert "Error" not in check.wait()
    server = ForkServer(file, numba_threads=1)
    try:
        assert server.wait() == ""
    finally:
        server.stop()
    job = {"id": "markers-200/seed-8", "pipeline": str(out / "markers-200" / "seed-8.yaml"),
           "dir": str(out / "markers-200" / "seed-8"), "cwd": str(elsewhere)}
    result = member.run_member(job)  # no fork server here: started as a process, in that directory
    assert result["status"] == "done" and result["started"] == "process", result


def test_sweep_file_faults_name_the_key(tmp_path):
    cases = [({"pipeline": "missing.yaml"}, "pipeline: no pipeline file 'missing.yaml'"),
             ({"pipeline": "base.yaml", "seeds": [1, 1]}, "seeds: lists a seed twice"),
             ({"pipeline": "base.yaml", "seeds": [1, -2]}, "seeds[1]:"),
             ({"pipeline": "base.yaml", "matrx": {}}, "matrx: unknown key"),
             ({"seeds": [1]}, "pipeline: missing")]
    for index, (sweep, expected) in enumerate(cases):
        file = make_sweep(tmp_path / str(index), sweep)
        result = run_here("sweep", str(file), "--check")
        assert result.returncode == 2 and expected in result.stderr, (sweep, result.stderr)


# ---- running it on a LocalCluster ------------------------------------------------------


STOP_AFTER = """
import os, signal, sys
from pathlib import Path
from packbed.plugin.manager import get_plugins
from packbed.pipeline import load_pipeline
from packbed.runs.runner import Interrupted, execute
plugins = get_plugins()
pipeline = load_pipeline(sys.argv[1], plugins)
def progress(run):
    if run.geometry.n == 7:
        os.kill(os.getpid(), signal.SIGTERM)
try:
    execute(pipeline, plugins, Path(sys.argv[2]), progress=progress)
except Interrupted as stop:
    sys.exit(stop.exit_code)
"""


def write_members(file: Path, out: Path, plugins) -> None:
    """The member pipeline files, as the sweep writes them before it submits anything."""
    from packbed.sweep.run import prepare

    prepare(load_sweep(file, plugins), out)


def run_members_here(file: Path, out: Path, plugins) -> None:
    """Every member of the sweep file run in this process, for tests of what reads a sweep (not of Dask)."""
    from packbed.pipeline import load_pipeline
    from packbed.runs.runner import execute

    write_members(file, out, plugins)
    for member in load_sweep(file, plugins).members:
        execute(load_pipeline(out / member.pipeline_file, plugins), plugins, out / member.id)


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """One sweep of 2 groups x 2 seeds on a real LocalCluster with 2 workers. Member
    markers-300/seed-3 was interrupted first (SIGTERM at element 7, after two checkpoints), as a
    Ctrl-C of an earlier sweep would leave it, so the sweep has to resume it."""
    from packbed.plugin.manager import load_plugins

    folder = tmp_path_factory.mktemp("sweep")
    file = make_sweep(folder)
    out = folder / "out"
    write_members(file, out, load_plugins())
    interrupted = out / "markers-300" / "seed-3"
    child = subprocess.run([sys.executable, "-c", STOP_AFTER, str(out / "markers-300" / "seed-3.yaml"),
                            str(interrupted)], capture_output=True, text=True, timeout=TIMEOUT)
    assert child.returncode == 143, child.stderr
    assert not (interrupted / "report.json").exists()
    from packbed.runs.checkpoint import read

    saved = read(interrupted / "checkpoint.pbk").elements
    assert 0 < saved < 14
    result = run_cli("sweep", str(file), "--out", str(out), "--workers", "2", timeout=TIMEOUT)
    return folder, file, out, (result, saved)


def test_sweep_runs_every_member_on_a_local_cluster(swept):
    folder, file, out, (result, saved) = swept
    assert result.returncode == 0, result.stderr
    assert "Dask: a local cluster with 2 workers; dashboard: http://127.0.0.1:" in result.stderr
    assert "4 of 4 members done" in result.stderr and "0 failed" in result.stderr
    assert f"markers-300/seed-3 resumed from its checkpoint at {saved} elements" in result.stderr
    members = sorted(p for p in out.glob("*/seed-*") if p.is_dir())
    assert [p.relative_to(out).as_posix() for p in members] == [
        "markers-200/seed-3", "markers-200/seed-4", "markers-300/seed-3", "markers-300/seed-4"]
    for member in members:  # ordinary run directories
        assert {"bed.npz", "bed.csv", "report.json", "pipeline.yaml"} <= {p.name for p in member.iterdir()}
        assert not (member / "checkpoint.pbk").exists()
        report = json.loads((member / "report.json").read_text())
        assert report["seed"] == int(member.name.split("-")[1]) and report["counts"]["elements"] == 14
        assert report["pipeline"]["particles"][0]["markers"] == (200 if "markers-200" in str(member) else 300)
        # two workers on one host share its cores: no member oversubscribes them with its own threads
        assert report["threads"] == max(1, len(os.sched_getaffinity(0)) // 2) or "NUMBA_NUM_THREADS" in os.environ
    status = json.loads((out / "sweep_status.json").read_text())
    assert {member["started"] for member in status.values()} == {"forked"}  # from the fork server, resume included
    assert not fork_servers_of(file)  # it ended with its sweep


def test_a_member_is_the_bed_of_a_plain_run_and_a_rerun_skips_it(swept):
    folder, file, out, _ = swept
    for member in ("markers-200/seed-4", "markers-300/seed-3"):  # the second was interrupted and resumed
        reference = folder / "ref" / member
        result = run_cli("run", str(out / f"{member}.yaml"), "--out", str(reference), timeout=TIMEOUT)
        assert result.returncode == 0, result.stderr
        assert same_bed(out / member, reference)
    again = run_cli("sweep", str(file), "--out", str(out), timeout=TIMEOUT)
    assert again.returncode == 0, again.stderr
    assert "4 finished already, 0 to run" in again.stderr and "Dask:" not in again.stderr


def test_member_threads_share_a_hosts_cores_among_its_workers():
    from distributed import Client, LocalCluster

    from packbed.sweep.member import member_threads

    assert member_threads({"127.0.0.1": 2}) is None  # not on a worker: numba's own default
    cores = len(os.sched_getaffinity(0))
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster, Client(cluster) as client:
        assert client.submit(member_threads, {"127.0.0.1": 1}).result() == cores
        assert client.submit(member_threads, {"127.0.0.1": 2 * cores}, pure=False).result() == 1
        assert client.submit(member_threads, {"10.9.9.9": 1}, pure=False).result() is None


def test_changed_parameters_are_refused_not_mixed_into_old_members(swept, tmp_path):
    folder, file, out, _ = swept
    changed = dict(SWEEP, matrix={"particles[0].markers": [200, 400]}, set={"settle.max_displacement": 0.02})
    other = write_yaml(folder / "changed.yaml", changed)
    result = run_here("sweep", str(other), "--out", str(out))
    assert result.returncode == 2
    assert "ran with another pipeline" in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_the_ensemble_report_gives_mean_sd_and_t_interval_per_group(swept):
    folder, file, out, _ = swept
    result = run_cli("report", str(out), timeout=TIMEOUT)
    assert result.returncode == 0, result.stderr
    assert "2 groups, 4 of 4 members finished" in result.stdout
    with open(out / "report" / "summary.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert [row["group"] for row in rows] == ["markers-200", "markers-300"]
    for row in rows:
        values = [json.loads((out / row["group"] / f"seed-{seed}" / "report.json").read_text())
                  ["analysers"]["montecarlo"]["porosity"] for seed in (3, 4)]
        mean, sd = np.mean(values), np.std(values, ddof=1)
        assert float(row["montecarlo_mean"]) == pytest.approx(mean, abs=1e-12)
        assert float(row["montecarlo_sd"]) == pytest.approx(sd, abs=1e-12)
        half = 12.706204736174707 * sd / math.sqrt(2)  # t(0.975, 1 degree of freedom)
        assert float(row["montecarlo_ci95_hi"]) - mean == pytest.approx(half, rel=1e-9)
        assert row["finished"] == "2" and row["particles[0].markers"] in ("200", "300")
        assert f"markers={row['particles[0].markers']}" in result.stdout
    for name in ("porosity.png", "porosity_height.png", "porosity_height.csv"):
        assert (out / "report" / name).stat().st_size > 0
    with open(out / "report" / "porosity_height.csv") as handle:
        curve = list(csv.DictReader(handle))
    assert {row["group"] for row in curve} == {"markers-200", "markers-300"}
    assert all(row["n"] == "2" for row in curve)


def test_a_failing_member_is_reported_and_the_others_finish(tmp_path, plugins):
    file = make_sweep(tmp_path, dict(SWEEP, seeds=[5, 6], matrix={"particles[0].markers": [200]}))
    out = tmp_path / "out"
    write_members(file, out, plugins)
    broken = out / "markers-200" / "seed-5"
    broken.mkdir()
    (broken / "pipeline.yaml").write_text((out / "markers-200" / "seed-5.yaml").read_text())
    (broken / "checkpoint.pbk").write_bytes(b"PBK truncated")  # a checkpoint cut short: refused, never used
    result = run_cli("sweep", str(file), "--out", str(out), "--workers", "1", timeout=TIMEOUT)
    assert result.returncode == 3, result.stderr
    assert "1 of 2 members done" in result.stderr and "1 failed" in result.stderr
    failed = [line for line in result.stderr.splitlines() if line.startswith("failed: ")]
    assert len(failed) == 1 and "markers-200/seed-5: " in failed[0] and "checkpoint" in failed[0]
    assert (out / "markers-200" / "seed-6" / "report.json").is_file()
    status = json.loads((out / "sweep_status.json").read_text())
    assert status["markers-200/seed-5"]["status"] == "failed"


def test_a_signal_to_the_sweep_alone_stops_its_members_at_a_checkpoint(tmp_path):
    """The local workers are threads of the sweep process: SIGINT sent to it alone (not to its process group,
    as a terminal's Ctrl-C is) must still stop the members' runs, each at a last checkpoint, and free their locks."""
    import fcntl

    from packbed.sweep.member import lock_path

    long_member = {**BASE, "stop": {"fill_height": None, "max_elements": 5000}}
    file = make_sweep(tmp_path, dict(SWEEP, seeds=[7], matrix={"particles[0].markers": [200]}), long_member)
    out = tmp_path / "out"
    member = out / "markers-200" / "seed-7"
    sweep = subprocess.Popen([sys.executable, "-m", "packbed.cli", "sweep", str(file), "--out", str(out),
                              "--workers", "1"], stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + TIMEOUT
        while not (member / "checkpoint.pbk").is_file():
            assert sweep.poll() is None and time.monotonic() < deadline, sweep.communicate()
            time.sleep(0.1)
        sweep.send_signal(signal.SIGINT)
        _, stderr = sweep.communicate(timeout=60)
    finally:
        sweep.kill()
    assert sweep.returncode == 130, stderr
    assert "rerun the same command to resume" in stderr
    assert (member / "checkpoint.pbk").is_file() and not (member / "report.json").exists()
    fd = os.open(lock_path(member), os.O_RDWR)
    try:  # no member run outlived the sweep: nothing holds the member's lock
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    finally:
        os.close(fd)
    assert not fork_servers_of(file)


def test_the_local_clusters_dask_settings_last_as_long_as_it():
    """The quiet settings of the in-process cluster (sweep/run.py) hold while it lives and are put back after."""
    import dask
    import distributed  # noqa: F401  (its settings join dask.config on import)

    from packbed.sweep.run import LOCAL_CLUSTER_CONFIG, Cluster

    before = {key: dask.config.get(key) for key in LOCAL_CLUSTER_CONFIG}
    assert before != LOCAL_CLUSTER_CONFIG  # Dask's defaults differ, or this test shows nothing
    cluster = Cluster(None, 2)
    try:
        assert cluster.workers() == 2
        assert {key: dask.config.get(key) for key in LOCAL_CLUSTER_CONFIG} == LOCAL_CLUSTER_CONFIG
        assert set(cluster.client.run(os.getpid).values()) == {os.getpid()}  # the workers are this process's threads
    finally:
        cluster.close()
    assert {key: dask.config.get(key) for key in LOCAL_CLUSTER_CONFIG} == before


DASHBOARD_ON_FIRST_REQUEST = """
import sys, urllib.error, urllib.request
from packbed.sweep.run import Cluster

cluster = Cluster(None, 1)
try:
    link = cluster.dashboard
    assert link.endswith("/status"), link
    assert "bokeh" not in sys.modules  # the cluster started without it
    base = link.rsplit("/", 1)[0]
    assert urllib.request.urlopen(base + "/health").read() == b"ok"  # the scheduler's own pages, from the start
    for url in (base + "/", link):  # the first request starts the dashboard; both reach its status page
        page = urllib.request.urlopen(url, timeout=60)
        assert page.status == 200 and page.url == link, (url, page.status, page.url)
        assert "bokeh" in page.read().decode().lower()
    assert "bokeh" in sys.modules
    try:
        urllib.request.urlopen(base + "/no-such-page")
        raise AssertionError("an unknown page was served")
    except urllib.error.HTTPError as exc:
        assert exc.code == 404, exc.code
finally:
    cluster.close()
print("ok")
"""


def test_the_local_dashboard_starts_on_its_first_request():
    """Bokeh's import (a second of the sweep's start) is paid only by a sweep whose dashboard is opened."""
    done = subprocess.run([sys.executable, "-c", DASHBOARD_ON_FIRST_REQUEST], capture_output=True, text=True,
                          timeout=TIMEOUT)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr[-2000:]


def test_no_member_run_starts_once_the_sweep_is_stopping(tmp_path):
    """A worker thread that takes a member just after the stop must not start its run (nothing would stop it)."""
    from packbed.sweep import member

    member.stop_children()
    try:
        result = member.run_member({"id": "base/seed-1", "pipeline": str(tmp_path / "seed-1.yaml"),
                                    "dir": str(tmp_path / "base" / "seed-1")})
        assert result["status"] == "stopped" and result["reason"] == "the sweep is stopping", result
        assert not (tmp_path / "base" / "seed-1").exists()
    finally:
        member.accept_children()


@pytest.mark.parametrize("signalled", ["the whole group", "the member alone"])
def test_a_member_stopped_with_its_sweep_is_not_a_failed_task(tmp_path, plugins, monkeypatch, signalled):
    """Ctrl-C reaches the members and the sweep at once, and a member may end before the sweep has stopped its
    tasks: that member is returned as stopped, not raised (Dask would log the error with a traceback and retry
    it). A member stopped alone is still raised, for a retry that resumes it."""
    import threading

    from packbed.runs import interrupt
    from packbed.runs.rundir import CHECKPOINT_NAME
    from packbed.sweep import member

    long_base = dict(BASE, stop={"fill_height": None, "max_elements": 100000})
    file = make_sweep(tmp_path, dict(SWEEP, seeds=[8], matrix={"particles[0].markers": [200]}), long_base)
    out = tmp_path / "out"
    write_members(file, out, plugins)
    job = {"id": "markers-200/seed-8", "pipeline": str(out / "markers-200" / "seed-8.yaml"),
           "dir": str(out / "markers-200" / "seed-8"), "cwd": str(out)}
    monkeypatch.setattr(interrupt, "installed", lambda: True)  # as in a sweep's own process
    monkeypatch.setattr(interrupt, "received", lambda: signal.SIGINT if signalled == "the whole group" else None)
    outcome = {}

    def work():
        try:
            outcome["result"] = member.run_member(job)
        except member.MemberInterrupted as exc:
            outcome["raised"] = exc

    member.accept_children()
    worker = threading.Thread(target=work)
    worker.start()
    try:
        deadline = time.monotonic() + TIMEOUT
        while not (Path(job["dir"]) / CHECKPOINT_NAME).exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        with member._children_lock:
            (child,) = member._children
        child.terminate()  # the member's own signal, before the sweep has stopped anything
        time.sleep(0.3)
        if signalled == "the whole group":
            member.stop_children()  # the sweep's main thread, a moment later
        worker.join(TIMEOUT)
    finally:
        member.accept_children()
    if signalled == "the whole group":
        assert outcome["result"]["status"] == "stopped", outcome
    else:
        assert "interrupted after" in str(outcome["raised"]), outcome
    assert (Path(job["dir"]) / CHECKPOINT_NAME).exists() and not (Path(job["dir"]) / "report.json").exists()


def test_a_directory_in_the_way_is_refused_before_anything_runs(tmp_path):
    file = make_sweep(tmp_path)
    blocked = tmp_path / "out" / "markers-200" / "seed-3"
    blocked.mkdir(parents=True)
    (blocked / "notes.txt").write_text("not a run")
    result = run_here("sweep", str(file), "--out", str(tmp_path / "out"))
    assert result.returncode == 2 and "seed-3: exists and is not a packbed run directory" in result.stderr
    assert not (tmp_path / "out" / "sweep.json").exists()


def test_ensemble_statistics_use_student_t_and_the_common_range_of_the_curves():
    from packbed.sweep.ensemble import curve_stats, stats

    one = stats([0.4])
    assert one["n"] == 1 and one["mean"] == 0.4 and math.isnan(one["sd"]) and math.isnan(one["ci_hi"])
    values = [0.40, 0.42, 0.44, 0.43, 0.41]
    s = stats(values + [None, float("nan")])  # unfinished members count as missing, not as zero
    assert s["n"] == 5 and s["mean"] == pytest.approx(0.42)
    half = 2.7764451051977987 * np.std(values, ddof=1) / math.sqrt(5)  # t(0.975, 4)
    assert (s["ci_lo"], s["ci_hi"]) == (pytest.approx(0.42 - half), pytest.approx(0.42 + half))
    # eps(h) of two members that stopped at different heights: averaged where both have points
    short = (np.arange(1.0, 3.01, 0.5), np.array([0.6, 0.5, 0.45, 0.44, 0.43]))
    long = (np.arange(1.0, 4.01, 0.5), np.array([0.7, 0.6, 0.55, 0.54, 0.53, 0.52, 0.51]))
    curve = curve_stats([short, long])
    assert curve["x"].tolist() == [1.0, 1.5, 2.0, 2.5, 3.0]
    assert curve["mean"] == pytest.approx([0.65, 0.55, 0.5, 0.49, 0.48])
    assert (curve["n"] == 2).all() and curve["ci_hi"][0] - curve["mean"][0] == pytest.approx(12.7062047 * 0.0707107 / 1.41421356, rel=1e-5)


def test_ctrl_c_swallowed_where_it_lands_still_stops_the_sweep():
    """Python's handler raises KeyboardInterrupt wherever the main thread is; code that swallows every exception
    there (a finaliser does) used to leave the sweep running. The signal is noted and acted on between polls."""
    from packbed.sweep import run as sweep_run

    class Never:
        status = "pending"

        def done(self):
            return False

    class Client:
        def submit(self, *args, **kwargs):
            return Never()

    class Swallowing:
        """A cluster whose progress query swallows every exception, and sees Ctrl-C arrive inside it."""

        def __init__(self, scheduler, workers):
            self.client, self.dashboard, self.polls = Client(), "none", 0

        def workers(self):
            return 1

        def workers_by_host(self):
            return {"127.0.0.1": 1}

        def running(self, keys):
            self.polls += 1
            if self.polls == 1:
                try:
                    signal.raise_signal(signal.SIGINT)
                except BaseException:
                    pass
            if self.polls > 25:
                raise AssertionError("the sweep went on after Ctrl-C")
            return 1

        def close(self):
            pass

    before = signal.getsignal(signal.SIGINT)  # ignored, where the test run was started in the background
    lines = []
    with pytest.raises(KeyboardInterrupt):
        sweep_run._submit_and_wait([{"id": "base/seed-1"}], Swallowing(None, 1), sweep_run.Outcome(), 1,
                                   lines.append, 0.0, None)
    assert "rerun the same command to resume" in lines[-1]
    assert signal.getsignal(signal.SIGINT) is before  # the handler is put back
