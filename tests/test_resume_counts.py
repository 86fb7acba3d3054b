"""A resumed run reports what an uninterrupted one does, and plugins hear that it resumed (issue 13)."""

from __future__ import annotations

import pytest

from conftest import SMALL, merged
from packbed.errors import PluginError
from packbed.plugin.manager import load_plugins
from packbed.plugin import hookimpl
from packbed.runs.runner import execute, resume

#: dt = 0.1 asks for steps far longer than the travel cap allows: travel_capped_steps is large.
PIPELINE = merged(SMALL, settle={"time_step": 0.1}, stop={"max_elements": 14, "fill_height": None},
                  run={"checkpoint_every": 3, "checkpoint_seconds": 600.0})
STOP_AT = 8


class Breaker:
    """Stops the run with an error after ``STOP_AT`` elements, as a crash or a full disk would."""

    __name__ = "breaker"

    @hookimpl
    def packbed_element_frozen(self, run, index, record):
        if index + 1 == STOP_AT:
            raise RuntimeError("stopped on purpose")


class Recorder:
    __name__ = "recorder"

    def __init__(self):
        self.calls = []

    @hookimpl
    def packbed_run_started(self, run):
        self.calls.append(("started", run.geometry.n))

    @hookimpl
    def packbed_run_resumed(self, run, elements):
        assert run.geometry.n == elements  # the restored bed is in place when the hook fires
        self.calls.append(("resumed", elements))

    @hookimpl
    def packbed_run_finished(self, run, report):
        self.calls.append(("finished", report["counts"]["elements"]))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    from packbed.pipeline import build_pipeline

    base = tmp_path_factory.mktemp("counts")
    plugins = load_plugins()
    whole = execute(build_pipeline(merged(PIPELINE), "p.yaml", lambda key: None, plugins), plugins, base / "whole")

    broken = load_plugins(extra=(Breaker(),))
    with pytest.raises(PluginError):
        execute(build_pipeline(merged(PIPELINE), "p.yaml", lambda key: None, broken), broken, base / "cut")
    recorder = Recorder()
    resumed, restored = resume(base / "cut", load_plugins(extra=(recorder,)))
    return whole, resumed, restored, recorder


def test_every_count_is_the_same_after_a_resume(runs):
    whole, resumed, restored, _ = runs
    assert 0 < restored < PIPELINE["stop"]["max_elements"]
    assert whole["counts"]["travel_capped_steps"] > 0  # the count under test is not trivially 0 == 0
    assert resumed["counts"] == whole["counts"]
    assert resumed["steps"] == whole["steps"]


def test_resume_hook_fires_instead_of_started(runs):
    _, _, restored, recorder = runs
    assert recorder.calls == [("resumed", restored), ("finished", PIPELINE["stop"]["max_elements"])]


def test_resume_hook_is_specified():
    from packbed.plugin import hookspecs

    spec = hookspecs.packbed_run_resumed
    assert spec.__doc__ and "resume" in spec.__doc__
    assert list(spec.__code__.co_varnames[: spec.__code__.co_argcount]) == ["run", "elements"]


def test_a_checkpoint_that_timed_the_fall_apart_resumes_with_one_settle_time(small_run):
    """Checkpoints written before the engine settled in one kernel call per stage hold the fall's time and the
    contact stepping's apart; a resume adds them into the one settle time, not beside it."""
    run = small_run(stop={"max_elements": 3, "fill_height": None})
    run.fill()
    snapshot = run.snapshot()
    snapshot["timings"] = {"spawn": 0.25, "free_fall": 0.5, "contact": 2.0, "freeze": 0.125}
    again = small_run(stop={"max_elements": 3, "fill_height": None})
    bed = run.bed()
    again.restore(snapshot, bed.kinds, bed.centres, bed.quats, run.state.records)
    assert again.timings == {"spawn": 0.25, "settle": 2.5, "freeze": 0.125}
