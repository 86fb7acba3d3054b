"""scripts/sweep_results.py: a sweep's finished reports kept in the repository and put back to resume it (issue 11)."""

from __future__ import annotations

import json

import pytest

from packbed.sweep.run import prepare
from packbed.sweep.spec import load_sweep
from test_sensitivity_page import load_script
from test_sweep import make_sweep

results = load_script("sweep_results")


def finish(run_dir, pipeline_file, elements=14):
    """What a finished member leaves that the sweep and the pages read (report.json as the runner writes it)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "pipeline.yaml").write_text(pipeline_file.read_text())
    (run_dir / "bed.npz").write_bytes(b"not kept")
    report = {"complete": True, "pipeline": {"name": "tiny", "file": str(pipeline_file.resolve())},
              "counts": {"elements": elements}}
    (run_dir / "report.json").write_text(json.dumps(report, indent=1))


@pytest.fixture
def swept(tmp_path, plugins):
    """A prepared sweep of four members: one finished, one stopped at a checkpoint, two not started."""
    sweep = load_sweep(make_sweep(tmp_path / "src"), plugins)
    out = tmp_path / "runs"
    prepare(sweep, out)
    done, stopped = sweep.members[0], sweep.members[1]
    finish(out / done.id, out / done.pipeline_file)
    (out / stopped.id).mkdir()
    (out / stopped.id / "checkpoint.pbk").write_bytes(b"partial")
    return sweep, out, done, stopped


def test_keep_takes_finished_members_only_and_no_machine_path(swept, tmp_path):
    sweep, out, done, stopped = swept
    kept = tmp_path / "kept"
    assert results.keep(out, kept) == (1, 3)
    assert sorted(p.name for p in (kept / done.id).iterdir()) == ["pipeline.yaml", "report.json"]
    assert not (kept / stopped.id).exists()
    report = json.loads((kept / done.id / "report.json").read_text())
    assert report["pipeline"]["file"] == done.pipeline_file
    assert str(tmp_path) not in (kept / done.id / "report.json").read_text()
    assert report["counts"] == {"elements": 14}


def test_restored_members_count_as_finished_and_the_rest_run(swept, tmp_path, plugins):
    sweep, out, done, _ = swept
    kept = tmp_path / "kept"
    results.keep(out, kept)
    fresh = tmp_path / "fresh"
    assert results.restore(kept, fresh) == (1, 0)
    jobs = prepare(sweep, fresh)
    assert sorted(job["id"] for job in jobs) == sorted(m.id for m in sweep.members if m.id != done.id)


def test_restore_never_touches_a_member_directory_that_exists(swept, tmp_path):
    sweep, out, done, _ = swept
    kept = tmp_path / "kept"
    results.keep(out, kept)
    assert results.restore(kept, out) == (0, 1)
    assert (out / done.id / "bed.npz").read_bytes() == b"not kept"


def test_another_sweeps_directory_is_refused(swept, tmp_path, plugins):
    sweep, out, _, _ = swept
    kept = tmp_path / "kept"
    results.keep(out, kept)
    other = load_sweep(make_sweep(tmp_path / "other", {"name": "other", "pipeline": "base.yaml", "seeds": [9]}),
                       plugins)
    elsewhere = tmp_path / "elsewhere"
    prepare(other, elsewhere)
    with pytest.raises(SystemExit, match="another sweep"):
        results.restore(kept, elsewhere)
    with pytest.raises(SystemExit, match="another sweep"):
        results.keep(elsewhere, kept)
    with pytest.raises(SystemExit, match="not a packbed sweep description"):
        results.keep(tmp_path / "nowhere", kept)
