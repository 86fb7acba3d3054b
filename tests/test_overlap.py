"""The overlap analyser on element pairs placed with a known interpenetration."""

from __future__ import annotations

import numpy as np
import pytest

from packbed.kernels.points import depths
from packbed.kernels.rotation import matrices, random_quaternion
from packbed_plugins.overlap import Overlap, SurfaceGrid, element_overlap
from beds import hand_context

POINTS = 50_000  # grid spacing about 0.01 Dp on an equilateral cylinder


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ])


def context_for(plugins, kind_table, centres, quats=None, kinds=None, diameter: float = 6.0, seed: int = 5):
    return hand_context(plugins, diameter, kind_table, centres, quats, kinds, seed)


def overlap(**values) -> Overlap:
    return Overlap(**{**{k: p.default for k, p in Overlap.params.items()}, "points": POINTS, **values})


CYLINDER = [{"shape": "cylinder", "diameter": 1.0, "height": 1.0}]


@pytest.mark.parametrize("delta", [0.02, 0.08])
def test_side_by_side_cylinders_overlap_by_delta(plugins, delta):
    ctx = context_for(plugins, CYLINDER, [[-0.5, 0.0, 1.0], [0.5 - delta, 0.0, 1.0]])
    result = overlap().analyse(ctx)
    spacing = result["grid_spacing"]["0"]
    assert 0.005 < spacing < 0.015
    assert result["elements"] == [0, 1]
    for value in result["max_overlap"]:
        assert delta - spacing <= value <= delta + 1e-12
    assert result["max"] == max(result["max_overlap"])
    assert result["mean"] == pytest.approx(np.mean(result["max_overlap"]))
    assert result["overlapping"] == 2 and sum(result["histogram"]["counts"]) == 2


def test_stacked_cylinders_overlap_through_their_caps_in_any_orientation(plugins):
    delta = 0.05
    # one cylinder on another, then the pair turned as a whole: the overlap must not change
    rng = np.random.default_rng(11)
    q = random_quaternion(rng)
    rot = matrices(q[None, :])[0]
    local = np.array([[0.0, 0.0, -0.5 + 0.5 * delta], [0.0, 0.0, 0.5 - 0.5 * delta]])
    centres = local @ rot.T + [0.3, -0.2, 2.0]
    ctx = context_for(plugins, CYLINDER, centres, quats=[q, q])
    result = overlap().analyse(ctx)
    spacing = result["grid_spacing"]["0"]
    for value in result["max_overlap"]:
        assert delta - spacing <= value <= delta + 1e-12


def test_separate_elements_have_no_overlap(plugins):
    # 1.2 apart: bounding spheres meet, so the grid is tested; 1.5 apart: culled, no point tested
    near = overlap().analyse(context_for(plugins, CYLINDER, [[-0.6, 0.0, 1.0], [0.6, 0.0, 1.0]]))
    assert near["max_overlap"] == [0.0, 0.0] and near["points_tested"] > 0 and near["overlapping"] == 0
    far = overlap().analyse(context_for(plugins, CYLINDER, [[-0.75, 0.0, 1.0], [0.75, 0.0, 1.0]]))
    assert far["max_overlap"] == [0.0, 0.0] and far["points_tested"] == 0 and far["mean"] == 0.0


def test_sphere_and_cylinder_kinds_each_get_their_own_grid(plugins):
    delta = 0.04
    kinds = [{"shape": "cylinder", "diameter": 1.0, "height": 1.0}, {"shape": "sphere", "diameter": 1.0}]
    ctx = context_for(plugins, kinds, [[0.0, 0.0, 1.0], [1.0 - delta, 0.0, 1.0]], kinds=[0, 1])
    result = overlap().analyse(ctx)
    assert set(result["grid_spacing"]) == {"0", "1"}
    spacing = max(result["grid_spacing"].values())
    for value in result["max_overlap"]:
        assert delta - spacing <= value <= delta + 1e-12


def test_the_neighbour_kernel_agrees_with_the_bed_depth_query_point_by_point(plugins):
    """Random orientations in a tight cluster: every grid point's depth equals points.depths' over the whole bed."""
    rng = np.random.default_rng(4)
    centres = np.array([[0.0, 0.0, 1.0], [0.9, 0.1, 1.1], [0.1, 0.85, 0.9], [-0.8, 0.3, 1.4], [0.2, -0.3, 1.9]])
    quats = [random_quaternion(rng) for _ in centres]
    ctx = context_for(plugins, CYLINDER, centres, quats=quats)
    grid = SurfaceGrid(ctx.geometry.shapes[0], 20_000)
    found = []
    for index in range(len(centres)):
        value, tested = element_overlap(ctx.geometry, grid, index)
        world = grid.points @ ctx.geometry.rots[index].T + ctx.geometry.centres[index]
        reference = depths(ctx.geometry, world, exclude=index)
        np.testing.assert_allclose(grid.depths, reference, rtol=0, atol=1e-12)
        assert value == grid.depths.max() and tested == len(grid.points)
        found.append(value)
    assert min(found) > 0.05  # the cluster is tight: every element overlaps, so the comparison is not of zeros


def test_a_subset_is_random_sorted_and_fixed_by_the_seed(plugins):
    centres = [[x, 0.0, 1.0] for x in (-2.0, -1.0, 0.0, 1.0, 2.0)]
    ctx = context_for(plugins, CYLINDER, centres)
    first = overlap(points=500, elements=3).analyse(ctx)
    assert len(first["elements"]) == 3 and first["elements"] == sorted(set(first["elements"]))
    assert first["elements_total"] == 5
    assert overlap(points=500, elements=3).analyse(ctx)["elements"] == first["elements"]
    other = [overlap(points=500, elements=3).analyse(context_for(plugins, CYLINDER, centres, seed=s))["elements"]
             for s in range(6, 12)]
    assert any(chosen != first["elements"] for chosen in other)
    assert overlap(points=500, elements=50).analyse(ctx)["elements"] == [0, 1, 2, 3, 4]


def test_summary_rows_name_the_unit_and_the_sample(plugins):
    ctx = context_for(plugins, CYLINDER, [[-0.5, 0.0, 1.0], [0.45, 0.0, 1.0]])
    result = overlap(points=2000).analyse(ctx)
    rows = overlap().summary(result)
    assert [label for label, _, _ in rows] == ["overlap mean/Dp (2 el.)", "overlap max/Dp (2 el.)"]
    assert rows[1][1] == result["max"]
