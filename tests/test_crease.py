"""A concave element in a crease: the adaptive step must not lock into a period-2 cycle (issue 9).

The recorded case (tests/data/crease_cycle_trilobe.json) is a trilobe from a fast-preset bed (Dc 10,
10 Dp, seed 103) that reached the 200,000-step cap alternating every step between two poses 0.0025 Dp
apart, with the same eight contacts: a marker deepening as it slides in a crease, the stiffness the
step's K = k J J^T leaves out. Kept: its pose at the cap and the frozen elements within 3 Dp.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from packbed.kernels.step import reversal

CASE = Path(__file__).resolve().parent / "data" / "crease_cycle_trilobe.json"

TRILOBE_BED = {
    "name": "crease", "seed": 103, "column": {"diameter": 10.0},
    "particles": [{"shape": "trilobe", "diameter": 1.0, "lobe_diameter": 0.55, "crease_radius": 0.05,
                   "height": 2.0, "markers": 1000}],
    "stages": [{"name": "gravity", "forces": ["gravity"]}],
    "settle": {"preset": "fast", "max_steps": 5000},
    "stop": {"fill_height": 10.0}, "analysers": [],
}


def test_recorded_crease_element_comes_to_rest(recorded):
    run, centre, quat = recorded(TRILOBE_BED, CASE)
    start = centre.copy()
    record = run.settle(0, centre, quat)
    stage = record["stages"][0]
    # without the reversal test this element cycles to the cap (5,000 steps here, 200,000 in the bed)
    assert record["status"] == 0, stage
    assert stage["step_reversals"] >= 1
    assert stage["steps"] < 2000
    s = run.pipeline.settle
    assert s.mobility_translation * s.time_step * stage["force"] < s.eps_translation
    # it rests between the cycle's two poses, not somewhere else
    assert np.linalg.norm(centre - start) < 0.01


def test_reversal_needs_a_step_back_no_shorter():
    radius = 1.0
    step = np.array([1e-3, 2e-3, 0.0, 0.0, 0.0, 1e-3])
    assert reversal(-step, step, radius)  # a period-2 cycle: straight back, as long
    assert reversal(-1.01 * step, step, radius)  # growing
    assert not reversal(-0.9 * step, step, radius)  # a damped oscillation converges on its own
    assert not reversal(step, step, radius)  # sliding on
    turned = np.array([0.0, 0.0, 3e-3, 0.0, 0.0, 0.0])  # across, not back
    assert not reversal(turned, step, radius)
    # the rotation counts as marker travel: a spin back at a long lever is a step back
    spin = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1e-3])
    assert reversal(-spin + np.array([1e-4, 0, 0, 0, 0, 0]), spin, 2.0)
