"""Dense packing: the centrifugal stage presses elements outward, the last gravity stage leaves no trace of it,
and a scene without it never runs its code.

The stages come from configs/paper/c4.yaml, so these tests also fail if that
pipeline loses its final gravity stage.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest

import naive
from packbed.engine import Run
from packbed.kernels import settle as K
from packbed.kernels.fields import no_field
from packbed.kernels.rotation import matrices
from packbed.plugin.manager import load_plugins
from packbed.pipeline import build_pipeline, load_pipeline
from packbed.config.yamlio import load_yaml
from packbed_plugins.centrifugal import centrifugal_field

REPO = Path(__file__).resolve().parents[1]
C4 = REPO / "configs" / "paper" / "c4.yaml"
UPRIGHT = np.array([1.0, 0.0, 0.0, 0.0])


def c4_data() -> dict:
    data, _ = load_yaml(C4)
    return data


def scene(plugins, stages, *, diameter=4.0, n=1, settle=None, seed=11, particles=None):
    """A c4-like pipeline in a small column: the given stages of c4, a few elements, no analysers."""
    data = copy.deepcopy(c4_data())
    data.update(column={"diameter": diameter}, stages=stages, stop={"max_elements": n, "fill_height": None},
                analysers=[], seed=seed)
    if settle is not None:
        data["settle"] = settle
    if particles is not None:
        data["particles"] = particles
    return Run(build_pipeline(data, "c4-small.yaml", lambda key: None, plugins), plugins)


def rest_threshold(run: Run) -> tuple[float, float]:
    """|F| and |M| below which the rest test (C dt |F| < eps) holds."""
    s = run.pipeline.settle
    return s.eps_translation / (s.mobility_translation * s.time_step), s.eps_rotation / (
        s.mobility_rotation * s.time_step
    )


def gravity_residual(run: Run, kind: int, centre, quat, frozen=()) -> tuple[float, float]:
    """|F|, |M| on an element at (centre, quat) under gravity alone and the contacts (the NumPy twin)."""
    result = naive.marker_forces(
        np.asarray(centre, float), np.asarray(quat, float), run.markers[kind], np.array([0.0, 0.0, -1.0]),
        run.pipeline.settle.stiffness, run.pipeline.column_radius, list(frozen),
    )
    return float(np.linalg.norm(result["force"])), float(np.linalg.norm(result["moment"]))


def outermost(run: Run, kind: int, centre, quat) -> float:
    """Largest distance of any marker from the column axis."""
    points = centre + run.markers[kind] @ matrices(np.asarray(quat)[None])[0].T
    return float(np.hypot(points[:, 0], points[:, 1]).max())


@pytest.fixture(scope="module")
def c4_stages():
    stages = c4_data()["stages"]
    assert len(stages) == 3, "c4 must settle in three stages: gravity, gravity + centrifugal, gravity"
    return stages


def test_c4_is_gravity_then_centrifugal_then_gravity(plugins):
    run = Run(load_pipeline(C4, plugins), plugins)
    assert [s.n_fields for s in run.stages] == [0, 1, 0]
    assert run.stages[1].fields[0].dispatcher is centrifugal_field
    assert run.pipeline.stages[1].forces[1].values["magnitude"] == 1.0
    for stage in run.stages:
        assert np.allclose(stage.uniform, [0.0, 0.0, -1.0])  # gravity in every stage


def settle_from(run: Run, centre, quat=UPRIGHT):
    c, q = np.array(centre, dtype=float), np.array(quat, dtype=float)
    record = run.settle(0, c, q)
    assert record["status"] == K.STATUS_REST, record
    return c, q, record


def test_centrifugal_stage_presses_an_element_on_the_base_against_the_wall(plugins, c4_stages):
    """An upright cylinder set down 1 Dp from the wall (published settle values, fixed step)."""
    start = [0.5, 0.0, 0.55]  # centre at r = 0.5: its side is 1 Dp from the wall of a Dc = 4 column
    gravity = scene(plugins, c4_stages[:1])
    pressed = scene(plugins, c4_stages[:2])
    rc = gravity.pipeline.column_radius

    c1, q1, _ = settle_from(gravity, start)
    c2, q2, _ = settle_from(pressed, start)
    r1, r2 = math.hypot(*c1[:2]), math.hypot(*c2[:2])
    assert abs(r1 - 0.5) < 1e-3  # gravity alone has no horizontal part: it lands where it was set
    assert r2 > r1 + 0.9  # pressed outward the whole way...
    assert outermost(pressed, 0, c2, q2) > rc  # ...until its markers reach into the wall: it touches it
    assert outermost(gravity, 0, c1, q1) < rc - 0.9
    assert c2[2] == pytest.approx(c1[2], abs=0.01)  # still on the base


def test_final_gravity_stage_leaves_gravity_only_equilibrium(plugins, c4_stages):
    """After (gravity, gravity+centrifugal) the wall pushes back with ~F_CF; the third stage relieves it."""
    start = [0.5, 0.0, 0.55]
    two = scene(plugins, c4_stages[:2])
    three = scene(plugins, c4_stages)
    f_rest, m_rest = rest_threshold(three)

    c2, q2, _ = settle_from(two, start)
    c3, q3, record = settle_from(three, start)
    f2, m2 = gravity_residual(two, 0, c2, q2)
    f3, m3 = gravity_residual(three, 0, c3, q3)
    assert f2 > 50 * f_rest  # unbalanced wall reaction of the order of F_CF = 1
    assert f3 < f_rest and m3 < m_rest
    # the twin agrees with what the kernel reported at rest
    assert f3 == pytest.approx(record["stages"][-1]["force"], rel=1e-6, abs=1e-9)
    # relaxing only lets go of the wall: the element stays where the press put it
    assert math.hypot(*c3[:2]) == pytest.approx(math.hypot(*c2[:2]), abs=0.02)
    assert outermost(three, 0, c3, q3) == pytest.approx(three.pipeline.column_radius, abs=0.01)


@pytest.fixture(scope="module")
def dense_beds(plugins, c4_stages):
    """The same 14-element dense bed with and without the final stage (adaptive step: the same rest test)."""
    settle = {**c4_data()["settle"], "step": "adaptive"}
    beds = {}
    for count in (2, 3):
        run = scene(plugins, c4_stages[:count], diameter=3.5, n=14, settle=settle)
        run.fill()
        beds[count] = run
    return beds


def frozen_before(run: Run, index: int) -> list:
    bed = run.bed()
    return [naive.Element(naive.solid_of(bed.kind_table[int(bed.kinds[j])]), bed.centres[j], bed.quats[j])
            for j in range(index)]


def test_every_element_of_a_dense_bed_rests_under_gravity_alone(dense_beds):
    run = dense_beds[3]
    bed = run.bed()
    f_rest, m_rest = rest_threshold(run)
    assert np.all(bed.status == K.STATUS_REST)
    for i in range(len(bed)):
        f, m = gravity_residual(run, int(bed.kinds[i]), bed.centres[i], bed.quats[i], frozen_before(run, i))
        assert f < f_rest and m < m_rest, f"element {i}: |F| = {f:.3g}, |M| = {m:.3g} under gravity alone"


def test_without_the_final_stage_the_bed_is_held_by_the_centrifugal_force(dense_beds):
    run = dense_beds[2]
    bed = run.bed()
    f_rest, _ = rest_threshold(run)
    residual = [gravity_residual(run, int(bed.kinds[i]), bed.centres[i], bed.quats[i], frozen_before(run, i))[0]
                for i in range(len(bed))]
    # an element near the axis feels little net press (the per-marker pushes fan out); the rest are held
    assert np.mean(np.array(residual) > 10 * f_rest) > 0.8, residual


def test_dense_bed_sits_further_out_than_a_loose_one(plugins, c4_stages):
    """The press moves centres toward the wall: mean centre radius of the first layer grows."""
    settle = {**c4_data()["settle"], "step": "adaptive"}
    loose = scene(plugins, c4_stages[:1], diameter=5.0, n=12, settle=settle, seed=3)
    dense = scene(plugins, c4_stages, diameter=5.0, n=12, settle=settle, seed=3)
    r_loose = np.hypot(*loose.fill().centres[:, :2].T).mean()
    r_dense = np.hypot(*dense.fill().centres[:, :2].T).mean()
    assert r_dense > r_loose + 0.2


# ---- a scene without a centrifugal stage never runs centrifugal code -----------


@pytest.mark.parametrize("config", ["configs/paper/c1.yaml", "configs/quickstart.yaml"])
def test_gravity_only_scenes_compile_no_field_force(plugins, config):
    run = Run(load_pipeline(REPO / config, plugins), plugins)
    assert all(stage.n_fields == 0 for stage in run.stages)
    assert all(f.dispatcher is no_field for stage in run.stages for f in stage.fields)


def test_gravity_only_run_does_not_need_the_centrifugal_plugin(plugins, c4_stages, monkeypatch):
    """Bit-identical beds with the centrifugal plugin loaded and blocked."""
    settle = {**c4_data()["settle"], "step": "adaptive"}
    with_plugin = scene(plugins, c4_stages[:1], n=10, settle=settle).fill()
    monkeypatch.setenv("PACKBED_DISABLE_PLUGINS", "packbed_plugins.centrifugal")
    bare = load_plugins()
    assert "centrifugal" not in bare.forces
    run = scene(bare, c4_stages[:1], n=10, settle=settle)
    assert all(stage.n_fields == 0 for stage in run.stages)
    without = run.fill()
    assert np.array_equal(with_plugin.centres, without.centres)
    assert np.array_equal(with_plugin.quats, without.quats)
    # the kernel was told of no field force in any element's settle
    assert all(settings[0]["n_fields"] == 0 for element in run.kind_elements for settings in element.stage_settings)
