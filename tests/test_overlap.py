"""The overlap analyser on element pairs placed with a known interpenetration."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from packbed.plugin.analyser import AnalysisContext
from packbed.solids.bed import Bed
from packbed.solids.geometry import BedGeometry
from packbed.kernels.points import depths
from packbed.plugin import PENETRATION_SIGNATURE
from packbed.kernels.rotation import matrices, random_quaternion
from packbed_plugins.overlap import Overlap, SurfaceGrid, element_overlap
from packbed_shapes.cylinder import Cylinder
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


@pytest.mark.parametrize("search", ["dense", "bound"])
def test_separate_elements_have_no_overlap(plugins, search):
    # 1.2 apart: bounding spheres meet, so the dense grid is tested (the bound search rules out most
    # patches: few come within their radius of the other cylinder); 1.5 apart: culled, no point tested
    near = overlap(search=search).analyse(context_for(plugins, CYLINDER, [[-0.6, 0.0, 1.0], [0.6, 0.0, 1.0]]))
    assert near["max_overlap"] == [0.0, 0.0] and near["overlapping"] == 0
    if search == "dense":
        assert near["points_tested"] > 0
    else:
        assert near["points_tested"] < 0.1 * 2 * POINTS
    far = overlap(search=search).analyse(context_for(plugins, CYLINDER, [[-0.75, 0.0, 1.0], [0.75, 0.0, 1.0]]))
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
        value, tested = element_overlap(ctx.geometry, grid, index, dense=True)
        world = grid.points @ ctx.geometry.rots[index].T + ctx.geometry.centres[index]
        reference = depths(ctx.geometry, world, exclude=index)
        np.testing.assert_allclose(grid.depths, reference, rtol=0, atol=1e-12)
        assert value == grid.depths.max() and tested == len(grid.points)
        # the bound search finds the very same deepest point, testing fewer points
        bound, opened = element_overlap(ctx.geometry, grid, index)
        assert bound == value and 0 < opened < len(centres) * len(grid.points)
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


# ---- the bound search against the dense grid: the same maxima, element by element -------------------


def both_searches(ctx, points: int):
    dense = overlap(points=points, search="dense").analyse(ctx)
    bound = overlap(points=points, search="bound").analyse(ctx)
    return dense, bound


def assert_same_maxima(dense, bound):
    # within the grid's spacing is what a different exact method would owe; the bound search tests the
    # dense grid's own points with the same arithmetic wherever the maximum can be, so it owes equality
    spacing = max(dense["grid_spacing"].values())
    gap = np.abs(np.array(bound["max_overlap"]) - np.array(dense["max_overlap"]))
    assert gap.max() <= spacing
    assert bound["max_overlap"] == dense["max_overlap"]
    assert bound["points_tested"] < dense["points_tested"]


def test_bound_search_finds_the_dense_maxima_on_a_settled_bed(plugins, small_run):
    # few markers leave deep overlaps; a dense column gives each element several contacts, caps and sides
    run = small_run(particles=[{"shape": "cylinder", "diameter": 1.0, "height": 1.0, "markers": 100}],
                    stop={"fill_height": None, "max_elements": 40})
    run.fill()
    ctx = AnalysisContext(bed=run.bed(), geometry=run.geometry, fill_height=0.0, seed=3)
    dense, bound = both_searches(ctx, 100_000)
    assert dense["overlapping"] >= 30  # the comparison is of real overlaps, not of zeros
    assert_same_maxima(dense, bound)


def test_bound_search_finds_the_dense_maxima_among_mixed_shapes_in_any_orientation(plugins):
    rng = np.random.default_rng(21)
    kinds = [{"shape": "cylinder", "diameter": 1.0, "height": 1.0},
             {"shape": "raschig_ring", "diameter": 1.0, "height": 1.0, "inner_diameter": 0.6},
             {"shape": "sphere", "diameter": 1.0}]
    centres = rng.uniform([-1.2, -1.2, 1.0], [1.2, 1.2, 2.6], size=(14, 3))
    quats = [random_quaternion(rng) for _ in centres]
    ctx = context_for(plugins, kinds, centres, quats=quats, kinds=np.arange(14) % 3)
    dense, bound = both_searches(ctx, 30_000)
    assert dense["overlapping"] >= 10
    assert_same_maxima(dense, bound)


@njit(PENETRATION_SIGNATURE)
def _cylinder_without_outside_distance(x, y, z, params):
    """The cylinder's depth inside; outside only -1 and a zero normal, as PENETRATION_SIGNATURE allows."""
    radial = params[0] - math.sqrt(x * x + y * y)
    axial = params[1] - abs(z)
    if radial <= 0.0 or axial <= 0.0:
        return -1.0, 0.0, 0.0, 0.0
    return min(radial, axial), 0.0, 0.0, 1.0


class CylinderWithoutOutsideDistance(Cylinder):
    kernel = _cylinder_without_outside_distance


def test_bound_search_stays_exact_for_a_kernel_that_gives_no_outside_distance(plugins):
    # a tilted cylinder's rim poking a little into an upright one's cap, each pair turned at random: the
    # patches around the rim are centred inside the tilted cylinder, off the cap, where this kernel says
    # only -1, so reading -1 as a distance would rule out the patch that holds the deepest point
    rng = np.random.default_rng(8)
    phi = np.linspace(0.0, 2.0 * math.pi, 3601)
    rim = np.column_stack([0.5 * np.cos(phi), 0.5 * np.sin(phi), np.full_like(phi, -0.5)])
    centres, quats = [], []
    for k, (tilt, delta) in enumerate([(30, 0.002), (45, 0.005), (60, 0.01), (45, 0.02), (20, 0.003)]):
        half = math.radians(tilt) / 2
        tilted = np.array([math.cos(half), math.sin(half), 0.0, 0.0])
        turned_rim = rim @ matrices(tilted[None, :])[0].T
        lowest = turned_rim[np.argmin(turned_rim[:, 2])]
        local = [np.zeros(3), np.array([0.0, 0.0, 0.5 - delta]) - lowest]  # the rim tip delta under the cap
        turn = random_quaternion(rng)
        rot = matrices(turn[None, :])[0]
        base = np.array([4.0 * k - 8.0, 0.0, 1.0])
        centres += [base + rot @ local[0], base + rot @ local[1]]
        quats += [turn, quat_multiply(turn, tilted)]
    n = len(centres)
    bed = Bed(column_diameter=30.0, kind_table=CYLINDER, kinds=np.zeros(n, np.int64), centres=np.array(centres),
              quats=np.array(quats), status=np.zeros(n, np.int8))
    ctx = AnalysisContext(bed, BedGeometry.from_bed(bed, [CylinderWithoutOutsideDistance()]), 0.0, 5)
    dense, bound = both_searches(ctx, 300_000)
    assert dense["overlapping"] == n
    assert_same_maxima(dense, bound)
