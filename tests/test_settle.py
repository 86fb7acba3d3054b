"""Settling with the published parameters (SPEC sections 2-4): rest states, the explicit-Euler trap, free fall.

Every case uses settle.step = fixed and the defaults, which are the published
values: k = 100, dt = 1e-3, eps_s = eps_phi = 1e-5, C_F = C_M = 1, 750 markers.

Rest band: the element stops once C dt |F| < eps, so a rest state is only
fixed to within |F| < eps / (C dt) = 0.01 of the weight. On n contacts of
stiffness k that is a height band of 0.01 / (k n) around the balance height,
and a tilt band of 0.01 / lambda for the rotational contact stiffness lambda.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import naive
from packbed.kernels import settle as K

PUBLISHED = {"stiffness": 100.0, "time_step": 1e-3, "eps_translation": 1e-5, "eps_rotation": 1e-5,
             "mobility_translation": 1.0, "mobility_rotation": 1.0}
CAP = 200_000
UPRIGHT = np.array([1.0, 0.0, 0.0, 0.0])
ON_SIDE = np.array([math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0])  # axis turned into the horizontal


@pytest.fixture
def published_run(small_run):
    """``published_run(step="fixed", free_fall=True) -> Run`` with the published settle values."""

    def _run(step: str = "fixed", free_fall: bool = True, **settle):
        return small_run(settle={"step": step, "free_fall": free_fall, **settle})

    return _run


def test_defaults_are_the_published_values(build):
    from conftest import SMALL, merged

    data = merged(SMALL, particles=[{"shape": "cylinder"}])
    del data["settle"]
    pipeline = build(data)
    for key, value in PUBLISHED.items():
        assert getattr(pipeline.settle, key) == value, key
    assert pipeline.settle.step == "fixed"
    assert pipeline.settle.max_steps == CAP
    assert pipeline.particles[0].markers == 750


def rest_band(run, centre, quat, frozen=()) -> tuple[float, float, int]:
    """(height band, tilt band, contacts) of a rest state, from its contacts (see module doc)."""
    s = run.pipeline.settle
    force_band = s.eps_translation / (s.mobility_translation * s.time_step)
    moment_band = s.eps_rotation / (s.mobility_rotation * s.time_step)
    arms, _, normals = naive.contacts(centre, quat, run.markers[0], run.pipeline.column_radius, frozen)
    k = s.stiffness
    lam = np.linalg.eigvalsh(naive.rotational_stiffness(arms, normals, k))
    # a flat face has no stiffness against a spin about its normal, and needs none (that
    # moment is zero); the band is set by the least stiff axis that has any stiffness
    tilt = moment_band / lam[lam > 1e-9 * lam.max()].min()
    return force_band / (k * len(arms)), tilt, len(arms)


def settle_one(run, centre, quat):
    centre, quat = np.array(centre, dtype=float), np.array(quat, dtype=float)
    record = run.settle(0, centre, quat)
    return centre, quat, record


def frozen_upright(run) -> list[naive.Element]:
    """A frozen upright cylinder standing on the base at the column axis."""
    run.geometry.add(0, np.array([0.0, 0.0, 0.5]), UPRIGHT)
    return [naive.Element(naive.cylinder(), np.array([0.0, 0.0, 0.5]), UPRIGHT)]


@pytest.mark.parametrize("step", ("fixed", "adaptive"))
def test_flat_landing_on_the_base_rests_in_few_steps(published_run, step):
    run = published_run(step)
    centre, quat, record = settle_one(run, (0.3, -0.2, 0.9), UPRIGHT)
    stage = record["stages"][0]
    assert record["status"] == K.STATUS_REST
    # the hard case of SPEC section 4: far more contacts than explicit Euler survives
    assert stage["contacts"] > 2.0 / (PUBLISHED["time_step"] * PUBLISHED["mobility_translation"] * PUBLISHED["stiffness"])
    # once in contact (the fall itself is a jump) it rests in a handful of steps: no limit cycle
    assert stage["steps"] <= 10
    height_band, tilt_band, n = rest_band(run, centre, quat)
    # balance: n contacts of depth x carry the weight, k n x = 1
    sink = 1.0 / (PUBLISHED["stiffness"] * n)
    assert centre[2] == pytest.approx(0.5 - sink, abs=height_band + 0.01 * sink)
    assert centre[:2] == pytest.approx([0.3, -0.2], abs=1e-12)  # nothing pushes it sideways
    assert math.acos(min(1.0, naive.matrix(quat)[2, 2])) <= tilt_band


def test_explicit_euler_would_not_settle_there(published_run):
    """The published explicit step from the same pose bounces in a limit cycle (SPEC section 4)."""
    run = published_run()
    start = np.array([0.3, -0.2, 0.5005])  # 5e-4 Dp above the base: lands within one step
    came_to_rest, _, heights = naive.explicit_settle(
        start, UPRIGHT, run.markers[0], stiffness=100.0, dt=1e-3, eps=1e-5, mobility=1.0,
        column_radius=run.pipeline.column_radius, max_steps=600,
    )
    assert not came_to_rest
    late = np.array(heights[-300:])
    height_band, _, _ = rest_band(run, np.array([0.3, -0.2, 0.5 - 1.0 / 15200]), UPRIGHT)
    assert late.max() - late.min() > 100 * height_band  # still bouncing, far outside any rest band
    # and packbed's step from the very same pose rests at once
    _, _, record = settle_one(run, start, UPRIGHT)
    assert record["status"] == K.STATUS_REST and record["stages"][0]["steps"] <= 10


@pytest.mark.parametrize("step", ("fixed", "adaptive"))
def test_flat_landing_on_a_frozen_cylinder(published_run, step):
    run = published_run(step)
    frozen = frozen_upright(run)
    centre, quat, record = settle_one(run, (0.05, 0.02, 2.2), UPRIGHT)
    assert record["status"] == K.STATUS_REST
    assert record["stages"][0]["steps"] < CAP // 100
    assert record["stages"][0]["contacts"] > 20
    height_band, tilt_band, n = rest_band(run, centre, quat, frozen)
    sink = 1.0 / (PUBLISHED["stiffness"] * n)
    # face on face: the top at 1.0 plus half a height, less the small sink
    assert centre[2] == pytest.approx(1.5 - sink, rel=0, abs=height_band + 0.05 * sink)
    assert math.acos(min(1.0, naive.matrix(quat)[2, 2])) < 1e-3


@pytest.mark.parametrize("step", ("fixed", "adaptive"))
def test_cylinder_on_its_side(published_run, step):
    run = published_run(step)
    centre, quat, record = settle_one(run, (0.1, 0.0, 0.8), ON_SIDE)
    assert record["status"] == K.STATUS_REST
    assert record["stages"][0]["steps"] < CAP // 100
    axis = naive.matrix(quat)[:, 2]
    assert abs(axis[2]) < 1e-3  # still lying down
    # resting on a line of the lateral wall: the centre one radius up, less the sink
    assert 0.5 - 0.01 < centre[2] < 0.5
    want = naive.marker_forces(centre, quat, run.markers[0], np.array([0, 0, -1.0]), 100.0, run.pipeline.column_radius)
    assert np.linalg.norm(want["force"]) < 0.01 and np.linalg.norm(want["moment"]) < 0.01  # the twin agrees it is at rest


CASES = {
    "flat on the base": ((0.3, -0.2, 0.9), UPRIGHT, False),
    "flat on a frozen cylinder": ((0.05, 0.02, 2.2), UPRIGHT, True),
    "on its side": ((0.1, 0.0, 0.8), ON_SIDE, False),
}


@pytest.mark.parametrize("case", CASES)
def test_free_fall_shortcut_keeps_the_rest_state(published_run, case):
    start, quat0, on_frozen = CASES[case]
    results = {}
    for free_fall in (True, False):
        run = published_run(free_fall=free_fall)
        frozen = frozen_upright(run) if on_frozen else []
        results[free_fall] = (*settle_one(run, start, quat0), run, frozen)
    c_on, q_on, rec_on, run_on, frozen = results[True]
    c_off, q_off, rec_off, _, _ = results[False]
    assert rec_on["status"] == rec_off["status"] == K.STATUS_REST
    jumped = rec_on["stages"][0]["free_fall_steps"]
    assert jumped > 100 and rec_off["stages"][0]["free_fall_steps"] == 0
    # the jump replaces the free-fall steps one for one
    assert abs(rec_off["stages"][0]["steps"] - (rec_on["stages"][0]["steps"] + jumped)) <= 0.05 * rec_off["stages"][0]["steps"]
    # both are rest states of the same pocket: equal within two rest bands
    height_band, tilt_band, _ = rest_band(run_on, c_on, q_on, frozen)
    assert np.abs(c_on - c_off).max() <= 2.0 * height_band + 1e-12
    if q_on @ q_off < 0:
        q_off = -q_off
    assert np.abs(q_on - q_off).max() <= tilt_band  # a quaternion turns by half the angle


def test_step_forces_match_twin_among_frozen_elements(published_run):
    """The kernel's force assembly at one pose, against the twin, with frozen neighbours of all kinds."""
    from test_container import step_forces

    run = published_run()
    rng = np.random.default_rng(11)
    frozen = []
    for _ in range(12):
        centre = np.array([*rng.uniform(-1.2, 1.2, 2), rng.uniform(0.5, 2.0)])
        quat = naive.random_unit_quats(rng, 1)[0]
        run.geometry.add(0, centre, quat)
        frozen.append(naive.Element(naive.cylinder(), centre, quat))
    touching = 0
    for _ in range(40):
        centre = np.array([*rng.uniform(-1.2, 1.2, 2), rng.uniform(0.3, 2.5)])
        quat = naive.random_unit_quats(rng, 1)[0]
        stats = step_forces(run, centre, quat)
        want = naive.marker_forces(centre, quat, run.markers[0], np.array([0, 0, -1.0]), 100.0,
                                   run.pipeline.column_radius, frozen)
        assert stats["contacts"] == want["contacts"]
        assert stats["max_depth"] == pytest.approx(want["max_depth"], abs=1e-12)
        assert stats["force"] == pytest.approx(np.linalg.norm(want["force"]), rel=1e-10, abs=1e-10)
        assert stats["moment"] == pytest.approx(np.linalg.norm(want["moment"]), rel=1e-10, abs=1e-10)
        touching += want["contacts"] > 0
    assert touching > 20


def test_step_cap_is_counted_and_reported(small_run):
    run = small_run(settle={"step": "fixed", "max_steps": 3}, stop={"max_elements": 3, "fill_height": None})
    bed = run.fill()
    assert len(bed) == 3  # a capped element is still frozen where it stopped
    assert np.array_equal(bed.status, np.full(3, K.STATUS_CAPPED))
    assert run.counts()["step_capped"] == 3
    assert all(r["stages"][0]["steps"] == 3 for r in run.state.records)
