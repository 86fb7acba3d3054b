"""Container contacts (SPEC section 2): below the base x = -z, n = +z; outside the wall x = r - Rc, n to the axis."""

from __future__ import annotations

import math

import numpy as np
import pytest

import naive
from packbed.kernels import settle as K

PARTICLES = {
    "cylinder": {"shape": "cylinder", "diameter": 1.0, "height": 1.0, "markers": 750},
    "raschig_ring": {"shape": "raschig_ring", "diameter": 1.0, "height": 1.0, "inner_diameter": 0.5, "markers": 750},
    "sphere": {"shape": "sphere", "diameter": 1.0, "markers": 750},
}


def step_forces(run, centre, quat, kind: int = 0) -> np.ndarray:
    """The kernel's stats after assembling the forces once at (centre, quat) and taking no step."""
    settings = run._settings_for(kind).copy()
    settings[0]["max_steps"] = 0
    settings[0]["freefall"] = False  # a jump would move the element before the forces are read
    settings[0]["n_fields"] = run.stages[0].n_fields
    c, q = np.array(centre, dtype=float), np.array(quat, dtype=float)
    run._call_settle(kind, c, q, run.stages[0], settings)
    assert np.array_equal(c, centre) and np.array_equal(q, quat)  # no step was taken
    return run._stats[0].copy()


def placements(rng: np.random.Generator, column_radius: float, n: int):
    """Poses that cut the base, the wall, both, or neither."""
    for _ in range(n):
        quat = naive.random_unit_quats(rng, 1)[0]
        r = column_radius - rng.uniform(-0.3, 0.9)
        theta = rng.uniform(0.0, 2.0 * math.pi)
        yield np.array([r * math.cos(theta), r * math.sin(theta), rng.uniform(0.2, 1.2)]), quat


@pytest.mark.parametrize("particle", PARTICLES)
def test_contact_forces_match_twin(small_run, particle):
    run = small_run(particles=[PARTICLES[particle]])
    k, radius = run.pipeline.settle.stiffness, run.pipeline.column_radius
    touching = 0
    for centre, quat in placements(np.random.default_rng(len(particle)), radius, 40):
        stats = step_forces(run, centre, quat)
        want = naive.marker_forces(centre, quat, run.markers[0], np.array([0.0, 0.0, -1.0]), k, radius)
        assert stats["contacts"] == want["contacts"]
        assert stats["max_depth"] == pytest.approx(want["max_depth"], abs=1e-12)
        assert stats["force"] == pytest.approx(np.linalg.norm(want["force"]), rel=1e-10, abs=1e-10)
        assert stats["moment"] == pytest.approx(np.linalg.norm(want["moment"]), rel=1e-10, abs=1e-10)
        touching += want["contacts"] > 0
    assert 10 < touching < 40  # the poses really mix contact and no contact


def test_container_twin_by_hand():
    # one point below the base, one outside the wall, one in both, one inside the column
    points = np.array([[0.0, 0.0, -0.1], [2.2, 0.0, 0.5], [0.0, -2.5, -0.2], [1.0, 1.0, 1.0]])
    contacts = naive.container_contacts(points, 2.0)
    got = [(i, round(x, 12), tuple(n)) for i, x, n in contacts]
    assert got == [
        (0, 0.1, (0.0, 0.0, 1.0)),
        (1, 0.2, (-1.0, -0.0, 0.0)),
        (2, 0.2, (0.0, 0.0, 1.0)),
        (2, 0.5, (-0.0, 1.0, 0.0)),
    ]


def world_markers(run, centre, quat, kind: int = 0) -> np.ndarray:
    return centre + naive.rotate(quat, run.markers[kind])


PUSHED = {
    # name: (particle, centre, quaternion); each starts well into the base or the wall
    "cylinder 0.2 into the base": ("cylinder", (0.3, 0.1, 0.3), (1.0, 0.0, 0.0, 0.0)),
    "cylinder tilted into base and wall": ("cylinder", (1.45, 0.0, 0.45), (math.cos(0.3), 0.0, math.sin(0.3), 0.0)),
    "cylinder 0.3 through the wall": ("cylinder", (0.0, 1.8, 1.0), (1.0, 0.0, 0.0, 0.0)),
    "ring into the base on its side": ("raschig_ring", (0.0, 0.0, 0.3), (math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0)),
    "sphere through the wall": ("sphere", (-1.75, 0.2, 0.8), (1.0, 0.0, 0.0, 0.0)),
}


@pytest.mark.parametrize("step", ("fixed", "adaptive"))
@pytest.mark.parametrize("case", PUSHED)
def test_element_is_pushed_back_inside(small_run, case, step):
    particle, centre, quat = PUSHED[case]
    run = small_run(particles=[PARTICLES[particle]], settle={"step": step})
    k, radius = run.pipeline.settle.stiffness, run.pipeline.column_radius
    centre, quat = np.array(centre), np.array(quat) / np.linalg.norm(quat)
    start = world_markers(run, centre, quat)
    start_depth = max(x for _, x, _ in naive.container_contacts(start, radius))
    assert start_depth > 0.15  # the case really starts deep in the container

    record = run.settle(0, centre, quat)
    assert record["status"] == K.STATUS_REST
    points = world_markers(run, centre, quat)
    # at rest the reactions carry the weight (|G| = 1) within the rest band, so no
    # marker can sit deeper than |G| / k
    bound = 1.01 / k
    assert points[:, 2].min() >= -bound
    assert np.hypot(points[:, 0], points[:, 1]).max() <= radius + bound
    assert record["stages"][-1]["max_depth"] <= bound
