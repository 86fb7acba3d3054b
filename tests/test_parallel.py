"""settle.threads > 1 gives the sequential bed bit for bit (issue 12), whatever the threads and the scene.

Each case fills one pipeline with 1, 2 and 4 threads in this process and
compares the beds by hash, the settle records, and what a checkpoint would
take after every element (the generators' states, the bed top). The scenes
are small, so elements often see each other: the repeats the comparison
covers are counted and must occur.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from bed_hash import bed_hash, scene_data  # noqa: E402

from conftest import SMALL, merged  # noqa: E402
from packbed.engine import Run  # noqa: E402
from packbed.pipeline import build_pipeline  # noqa: E402

#: name -> pipeline data; each reaches a path of the engine the others do not
CASES = {
    "c1_fast": lambda: _scene("c1_fast_quick", stop={"fill_height": None, "max_elements": 30}),
    # a centrifugal stage between two gravity stages (field forces, three settle calls per element)
    "c4_accurate": lambda: _scene("c4_accurate_quick", stop={"fill_height": None, "max_elements": 16}),
    "mixed_fast": lambda: _scene("mixed_fast", stop={"fill_height": None, "max_elements": 30}),
    # drawn diameters: a second generator and shapes of their own
    "drawn": lambda: (merged(SMALL, column={"diameter": 6.0}, particles=[
        {"shape": "cylinder", "diameter": {"distribution": "uniform", "min": 0.8, "max": 1.2}, "height": 1.0, "markers": 400}],
        stop={"fill_height": None, "max_elements": 30}), "drawn.yaml"),
    # a fill-height stop: speculative elements past it are dropped
    "fill_height": lambda: (merged(SMALL, column={"diameter": 8.0}, stop={"fill_height": 0.8, "max_elements": None}),
                            "height.yaml"),
}


def _scene(name, **sections):
    data, file = scene_data(name)
    for key, value in sections.items():
        data[key] = {**(data.get(key) or {}), **value}
    return data, file


def _fill(plugins, case, threads):
    data, file = CASES[case]()
    data = merged(data, settle={**data.get("settle", {}), "threads": threads})
    run = Run(build_pipeline(data, file, lambda key: None, plugins), plugins)
    seen = []

    def checkpoint(current):
        snap = current.snapshot()
        seen.append((snap["elements"], snap["rng"], snap.get("draw_rng"), snap["bed_top"]))

    bed = run.fill(checkpoint=checkpoint)
    records = [{k: v for k, v in r.items() if k != "seconds"} for r in run.state.records]
    final = run.snapshot()
    return bed, records, seen, (final["rng"], final.get("draw_rng"), final["stop_reason"]), run


@pytest.fixture(scope="module")
def sequential(plugins):
    return {case: _fill(plugins, case, 1) for case in CASES}


@pytest.mark.parametrize("threads", [2, 4])
@pytest.mark.parametrize("case", CASES)
def test_parallel_bed_is_the_sequential_bed(plugins, sequential, case, threads):
    bed, records, seen, final, _ = sequential[case]
    p_bed, p_records, p_seen, p_final, run = _fill(plugins, case, threads)
    assert bed_hash(p_bed) == bed_hash(bed)
    assert len(p_bed) == len(bed) > 5
    assert p_records == records
    assert p_seen == seen  # every checkpoint: same elements, generator states and bed top
    assert p_final == final
    tally = run.parallel_tally
    assert tally["threads"] == threads
    assert tally["settles"] == len(bed) + tally["repeats"] + tally["discarded"]


def test_repeats_occur_and_are_counted(plugins):
    """A narrow column makes elements read where earlier ones froze: the comparison above covered repeats."""
    *_, run = _fill(plugins, "c1_fast", 2)
    tally = run.parallel_tally
    assert tally["repeats"] > 0
    assert tally["top"] + tally["reach"] == tally["repeats"]
    assert tally["most_running"] == 2  # the two threads settled at once


def test_interrupt_at_an_element_leaves_the_sequential_state(plugins, sequential):
    """A checkpoint hook that stops the run (as an interrupt does) finds the state a sequential run had there,
    and a resume from it on two threads ends in the sequential bed."""

    class Stop(Exception):
        pass

    states = {}
    for threads in (1, 2):
        data, file = CASES["c1_fast"]()
        data = merged(data, settle={**data["settle"], "threads": threads})
        run = Run(build_pipeline(data, file, lambda key: None, plugins), plugins)

        def checkpoint(current):
            if current.geometry.n == 9:
                raise Stop

        with pytest.raises(Stop):
            run.fill(checkpoint=checkpoint)
        snap = run.snapshot()
        states[threads] = ({k: v for k, v in snap.items() if k != "timings"}, bed_hash(run.bed()))
    assert states[2] == states[1]
    g, n = run.geometry, run.geometry.n
    resumed = Run(build_pipeline(data, file, lambda key: None, plugins), plugins)
    resumed.restore(snap, g.kinds[:n].copy(), g.centres[:n].copy(), g.quats[:n].copy(), list(run.state.records))
    assert bed_hash(resumed.fill()) == bed_hash(sequential["c1_fast"][0])
