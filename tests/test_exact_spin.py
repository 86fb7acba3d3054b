"""A cylinder must not spin about its own axis to the step cap under the exact contact model (issue 12).

The recorded case (tests/data/spin_cap_cylinder.json) is element 243 of the C4 bed with the exact preset
(seed 104): in its first stage it spun about its symmetry axis for all 200,000 steps, its centre still,
|F| and |M| about 20 (the rest band is 0.01), with about 20 kept points in its neighbours. Spinning changes
no overlap of an axisymmetric body, so the pair's deepest point stayed where it was while each kept point
slid away from it; every step kept a new point there, and the ones beside it, pushed along the neighbour's
normal, drove the spin on. Kept: its pose after the free fall and the frozen elements within 4 Dp.
"""

from __future__ import annotations

from pathlib import Path

CASE = Path(__file__).resolve().parent / "data" / "spin_cap_cylinder.json"

C4_EXACT_GRAVITY = {
    "name": "spin", "seed": 104, "column": {"diameter": 10.0},
    "particles": [{"shape": "cylinder", "diameter": 1.0, "height": 1.0, "markers": 750}],
    "stages": [{"name": "gravity", "forces": ["gravity"]}],
    "settle": {"preset": "exact", "max_steps": 20000},
    "stop": {"fill_height": 20.0}, "analysers": [],
}


def test_recorded_spinning_cylinder_comes_to_rest(recorded):
    run, centre, quat = recorded(C4_EXACT_GRAVITY, CASE)
    record = run.settle(0, centre, quat)
    stage = record["stages"][0]
    # kept points beside the spot they were found for drove a spin to the cap (20,000 steps here)
    assert record["status"] == 0, stage
    assert stage["steps"] < 5000, stage
    s = run.pipeline.settle
    assert s.mobility_rotation * s.time_step * stage["moment"] < s.eps_rotation
