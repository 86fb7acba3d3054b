"""The radial porosity analyser against beds whose ring porosity is known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from packbed.errors import PipelineError
from packbed.solids.sampling import cylinder_sampler
from packbed_plugins.radial import Radial, adaptive_void_fractions, sample_window, void_counts
from beds import hand_context

#: A ring's Monte Carlo estimate must lie this many standard errors from the exact value at most.
SIGMAS = 4.5


def context_for(plugins, diameter: float, kind_table: list[dict], centres, kinds=None, seed: int = 3):
    return hand_context(plugins, diameter, kind_table, centres, kinds=kinds, seed=seed)


def radial(**values) -> Radial:
    return Radial(**{**{k: p.default for k, p in Radial.params.items()}, **values})


def covered_angle(r: np.ndarray, distance: float, radius: float) -> np.ndarray:
    """Angle of the circle of radius ``r`` about the axis that lies in a disc (``radius``, centre at ``distance``)."""
    cos = (r**2 + distance**2 - radius**2) / (2.0 * r * distance)
    return np.where(np.abs(cos) < 1.0, 2.0 * np.arccos(np.clip(cos, -1.0, 1.0)), np.where(cos <= -1.0, 2 * np.pi, 0.0))


def test_one_axial_cylinder_is_solid_inside_and_void_outside(plugins):
    d = 1.3  # edge at r = 0.65, inside a ring (0.6-0.7) so that one ring is part solid
    ctx = context_for(plugins, 5.0, [{"shape": "cylinder", "diameter": d, "height": 12.0}], [[0.0, 0.0, 6.0]])
    result = radial(min_points_per_ring=1000).analyse(ctx)
    assert (result["z_min"], result["z_max"]) == (2.0, 4.0)  # [2, bed height - 2], inside the element (0..12)
    r_in, r_out = np.array(result["r_inner"]), np.array(result["r_outer"])
    p, err, n = (np.array(result[k]) for k in ("porosity", "stderr", "points"))
    assert len(p) == 25 and r_out[0] == 2.5 and r_in[-1] == 0.0
    np.testing.assert_allclose(result["xi"], 2.5 - 0.5 * (r_in + r_out))
    solid, void = r_out <= d / 2, r_in >= d / 2
    assert solid.sum() == 6 and void.sum() == 18
    assert np.all(p[solid] == 0.0) and np.all(p[void] == 1.0)
    # a sample of only-solid or only-void points has no binomial error, so the first batch ends it
    assert np.all(err[solid | void] == 0.0) and np.all(n[solid | void] == 1000)
    edge = ~(solid | void)
    exact = (r_out[edge] ** 2 - (d / 2) ** 2) / (r_out[edge] ** 2 - r_in[edge] ** 2)
    assert abs(p[edge][0] - exact[0]) < SIGMAS * err[edge][0]
    assert err[edge][0] <= 0.005 and n[edge][0] > 1000  # the mixed ring needed more points than the first batch


def test_ring_of_cylinders_at_the_wall_matches_the_chord_fraction(plugins):
    rc, n_el, a = 2.5, 8, 0.5
    c = rc - a  # each cylinder touches the wall
    angles = 2.0 * np.pi * np.arange(n_el) / n_el
    centres = np.column_stack([c * np.cos(angles), c * np.sin(angles), np.full(n_el, 6.0)])
    ctx = context_for(plugins, 2 * rc, [{"shape": "cylinder", "diameter": 2 * a, "height": 12.0}], centres)
    target = 0.004
    result = radial(stderr=target, z_min=1.0, z_max=11.0, height=None).analyse(ctx)
    assert (result["z_min"], result["z_max"]) == (1.0, 11.0)
    p, err, n = (np.array(result[k]) for k in ("porosity", "stderr", "points"))
    r_in, r_out = np.array(result["r_inner"]), np.array(result["r_outer"])
    for k in range(len(p)):
        r = np.linspace(r_in[k], r_out[k], 20_001)[1:-1] if r_in[k] > 0 else np.linspace(0, r_out[k], 20_001)[1:-1]
        solid_area = np.trapezoid(n_el * covered_angle(r, c, a) * r, r)
        exact = 1.0 - solid_area / (np.pi * (r_out[k] ** 2 - r_in[k] ** 2))
        assert abs(p[k] - exact) <= SIGMAS * err[k] + 1e-6, (k, p[k], exact, err[k])
    assert np.all(err <= target)
    np.testing.assert_allclose(err, np.sqrt(p * (1 - p) / n))
    # the ring through the centres is nearer half solid than the wall ring, so it needs more points
    assert p[0] > 0.7 and 0.3 < p[5] < 0.5 and n[5] > n[0]
    assert p[-1] == 1.0 and n[-1] == radial().values["min_points_per_ring"]  # inside r < c - a nothing is solid
    assert result["capped_rings"] == 0
    weight = (r_out**2 - r_in**2) / rc**2
    assert result["mean"] == pytest.approx(float(weight @ p))
    exact_mean = 1.0 - n_el * a**2 / rc**2  # the window lies inside the tall cylinders: a plain area fraction
    assert abs(result["mean"] - exact_mean) < SIGMAS * result["mean_stderr"]


def test_the_point_cap_stops_a_ring_short_of_its_target(plugins):
    ctx = context_for(plugins, 3.0, [{"shape": "cylinder", "diameter": 1.1, "height": 12.0}], [[0.0, 0.0, 6.0]])
    result = radial(width=0.25, stderr=0.001, min_points_per_ring=200, max_points_per_ring=1000).analyse(ctx)
    n, err = np.array(result["points"]), np.array(result["stderr"])
    assert n.max() == 1000 and result["capped_rings"] == int(np.count_nonzero(err > 0.001)) >= 1


def test_adaptive_sampling_meets_the_target_on_a_mixed_volume(plugins):
    ctx = context_for(plugins, 4.0, [{"shape": "cylinder", "diameter": 2.0, "height": 12.0}], [[0.0, 0.0, 6.0]])
    sampler = cylinder_sampler(2.0, 3.0, 9.0)  # exact void fraction 0.75
    p, err, n = adaptive_void_fractions(ctx.geometry, [sampler], 0.003, 500, 10**6, np.random.default_rng(0))
    assert err[0] <= 0.003 and abs(p[0] - 0.75) < SIGMAS * err[0]
    assert n[0] >= 0.75 * 0.25 / 0.003**2


def test_void_counts_splits_batches_across_chunks(plugins, monkeypatch):
    import packbed_plugins.radial as radial_module

    ctx = context_for(plugins, 4.0, [{"shape": "cylinder", "diameter": 2.0, "height": 12.0}], [[0.0, 0.0, 6.0]])
    inside, outside = cylinder_sampler(0.9, 1.0, 11.0), cylinder_sampler(2.0, 1.0, 11.0, 1.1)
    monkeypatch.setattr(radial_module, "CHUNK", 300)  # force several kernel calls, one ring split across two
    counts = void_counts(ctx.geometry, [inside, outside, inside], [500, 700, 50], np.random.default_rng(1))
    assert counts.tolist() == [0, 700, 0]


def test_the_window_defaults_to_the_bed_interior(plugins):
    ctx = context_for(plugins, 5.0, [{"shape": "cylinder"}], [[0.0, 0.0, 0.5], [0.0, 0.0, 20.5]])
    assert sample_window(ctx, None, None, 10.0) == (5.25, 15.25)  # central 10 Dp of [2, 18.5]
    assert sample_window(ctx, None, None, None) == (2.0, 18.5)
    assert sample_window(ctx, 3.0, 7.0, 10.0) == (3.0, 7.0)


def test_a_bed_too_low_reports_an_empty_window(plugins):
    ctx = context_for(plugins, 5.0, [{"shape": "cylinder"}], [[0.0, 0.0, 0.5], [1.5, 0.0, 0.5]])
    result = radial().analyse(ctx)
    assert result["porosity"] is None and "empty sample window" in result["error"]
    assert radial().summary(result)[0][1] != radial().summary(result)[0][1]  # NaN in the table, not a crash


def test_pipeline_rejects_a_cap_below_the_first_batch(build):
    from conftest import SMALL, merged

    data = merged(SMALL, analysers=[{"analyser": "radial", "min_points_per_ring": 5000, "max_points_per_ring": 1000}])
    with pytest.raises(PipelineError) as info:
        build(data)
    assert "analysers[0]" in str(info.value)
    assert "max_points_per_ring (1000) must be >= min_points_per_ring (5000)" in str(info.value)
    with pytest.raises(PipelineError, match=r"analysers\[0\]\.stderr"):
        build(merged(SMALL, analysers=[{"analyser": "radial", "stderr": 0}]))


def test_covered_angle_helper_is_right():
    # against a brute-force count of points of the circle inside the disc
    r, c, a = 1.8, 2.0, 0.5
    theta = np.linspace(0, 2 * np.pi, 2_000_001)[:-1]
    inside = np.hypot(r * np.cos(theta) - c, r * np.sin(theta)) < a
    assert covered_angle(np.array([r]), c, a)[0] == pytest.approx(2 * np.pi * inside.mean(), abs=1e-5)
    assert math.isclose(covered_angle(np.array([1.0]), c, a)[0], 0.0)
