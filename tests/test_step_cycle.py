"""The adaptive step must not lock into a cycle longer than the reversal test sees (issue 12).

The recorded case (tests/data/cycle_cap_cylinder.json) is element 18 of the C4 bed with the exact preset
(seed 3), at its spawn point with the 18 elements before it. In its centrifugal stage it ran to the
200,000-step cap in a cycle of about four steps: at a net force of about 0.15 the adaptive step grows to
20 dt and carries markers into contacts the step's K does not hold, the force jumps to about 28, three
shorter steps bring it back, and the long step comes again. No step reverses the one before undiminished,
so the reversal test never fired; the progress test (kernels/step.py, CYCLE_WINDOW) does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from packbed.kernels.step import CYCLE_WINDOW, going_round, moved_between, travel_of

CASE = Path(__file__).resolve().parent / "data" / "cycle_cap_cylinder.json"

C4_EXACT = {
    "name": "cycle", "seed": 3, "column": {"diameter": 10.0},
    "particles": [{"shape": "cylinder", "diameter": 1.0, "height": 1.0, "markers": 750}],
    "stages": [{"name": "gravity", "forces": ["gravity"]},
               {"name": "gravity+centrifugal", "forces": ["gravity", {"force": "centrifugal", "magnitude": 1.0}]},
               {"name": "gravity-final", "forces": ["gravity"]}],
    # as recorded: steps sized by their explicit travel (the exact preset's solved sizing rests this element
    # with no halving, so it no longer reaches the cycle this test is about)
    "settle": {"preset": "exact", "step_sizing": "explicit", "max_steps": 20000},
    "stop": {"fill_height": 20.0}, "analysers": [],
}


def test_recorded_cycling_cylinder_comes_to_rest(recorded):
    run, centre, quat = recorded(C4_EXACT, CASE)
    record = run.settle(0, centre, quat)
    stage = record["stages"][1]
    # without the progress test the centrifugal stage cycles to the cap (20,000 steps here)
    assert record["status"] == 0, stage
    assert stage["steps"] < 5000, stage
    assert stage["step_reversals"] >= 1
    s = run.pipeline.settle
    assert s.mobility_translation * s.time_step * stage["force"] < s.eps_translation


def test_progress_measures_marker_travel():
    radius = 0.7
    c0, q0 = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
    angle = 0.02
    q = np.array([np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)])
    assert moved_between(np.array([3e-3, 4e-3, 0.0]), q, c0, q0, radius) == pytest.approx(5e-3 + radius * angle)
    assert moved_between(c0, -q0, c0, q0, radius) == 0.0  # q and -q are one rotation
    assert travel_of(np.array([3e-3, 0.0, 4e-3, 0.0, 0.01, 0.0]), radius) == pytest.approx(5e-3 + radius * 0.01)


def test_only_a_way_round_counts_as_no_progress():
    radius = 0.7
    c0, q0 = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
    step = 1e-3
    path = CYCLE_WINDOW * step
    # a slide, straight on or turning as it goes, and an approach that slows: all get where they travel
    assert not going_round(path, np.array([path, 0.0, 0.0]), q0, c0, q0, radius)
    assert not going_round(path, np.array([0.5 * path, 0.5 * path, 0.0]), q0, c0, q0, radius)
    assert not going_round(path, np.array([0.3 * path, 0.0, 0.0]), q0, c0, q0, radius)
    # a cycle comes back to about where the window started
    assert going_round(path, np.array([2 * step, 0.0, 0.0]), q0, c0, q0, radius)
    assert going_round(path, c0, q0, c0, q0, radius)
