"""The exact contact model (settle.contact: exact): surface kernels, the deepest-point climb, whole fills.

The marker model feels an overlap only where a marker lies; an edge of one
element can sink between the markers of another. The exact model climbs from
each pair's deepest marker over the surface to the deepest point itself and
makes it a marker, so the overlap at rest no longer depends on the spacing.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import SMALL, merged
from packbed.errors import PipelineError
from packbed_plugins.contact_exact import TRACK_TRIALS, climb, exact_contact
from packbed.kernels.rotation import quat_to_matrix
from packbed_shapes.cylinder import Cylinder
from packbed_shapes.raschig_ring import RaschigRing
from packbed_shapes.sphere import Sphere

SHAPES = {
    "cylinder": lambda: Cylinder(diameter=1.0, height=1.0),
    "flat cylinder": lambda: Cylinder(diameter=2.0, height=0.5),
    "ring": lambda: RaschigRing(diameter=1.0, height=1.0, inner_diameter=0.5),
    "sphere": lambda: Sphere(diameter=1.0),
}


def _surface_and_depth(shape, points):
    surf, kern, params = type(shape).surface_kernel, type(shape).kernel, shape.kernel_params()
    nearest = np.array([surf(x, y, z, params) for x, y, z in points])
    depth = np.array([kern(x, y, z, params)[0] for x, y, z in points])
    return nearest, depth


@pytest.mark.parametrize("name", SHAPES)
def test_surface_kernel_gives_the_nearest_surface_point(name):
    """The surface point is on the surface and no dense surface sample lies nearer to the query point."""
    shape = SHAPES[name]()
    rng = np.random.default_rng(3)
    r = shape.bounding_radius()
    points = rng.uniform(-1.3 * r, 1.3 * r, size=(400, 3))
    nearest, depth = _surface_and_depth(shape, points)
    _, on_surface = _surface_and_depth(shape, nearest)
    assert np.abs(on_surface).max() < 1e-9  # on the surface: depth 0 from inside and outside alike
    dense = shape.markers(40_000)
    to_dense = np.sqrt(((points[:, None, :] - dense[None, :, :]) ** 2).sum(-1)).min(axis=1)
    to_nearest = np.linalg.norm(points - nearest, axis=1)
    spacing = math.sqrt(float(shape.mesh().area) / 40_000)
    assert np.all(to_nearest <= to_dense + 1e-12)
    assert np.all(to_dense - to_nearest < spacing)  # and it is not just any point: the grid comes close
    # the kernel's |depth| is that distance, inside and outside (signed distance)
    assert np.allclose(np.abs(depth), to_nearest, atol=1e-9)


@pytest.mark.parametrize("name", SHAPES)
def test_outside_normal_is_the_distance_gradient(name):
    shape = SHAPES[name]()
    kern, params = type(shape).kernel, shape.kernel_params()
    rng = np.random.default_rng(4)
    r = shape.bounding_radius()
    checked = 0
    for x, y, z in rng.uniform(-1.3 * r, 1.3 * r, size=(300, 3)):
        depth, nx, ny, nz = kern(x, y, z, params)
        if depth > -1e-3:
            continue
        h = 1e-6
        grad = [(kern(x + h * e[0], y + h * e[1], z + h * e[2], params)[0]
                 - kern(x - h * e[0], y - h * e[1], z - h * e[2], params)[0]) / (2 * h) for e in np.eye(3)]
        assert np.allclose(-np.array(grad), [nx, ny, nz], atol=1e-5)
        checked += 1
    assert checked > 50


def _placed(shape, centre, quat):
    rot = np.empty((3, 3))
    quat_to_matrix(np.asarray(quat, float), rot)
    return np.asarray(centre, float), rot


def _grid_max_depth(shape_s, centre_s, rot_s, shape_t, centre_t, rot_t, count=400_000):
    """Deepest point of S's surface in T by brute force over a dense grid (what the overlap analyser does)."""
    pts = shape_s.markers(count) @ rot_s.T + centre_s
    local = (pts - centre_t) @ rot_t
    kern, params = type(shape_t).kernel, shape_t.kernel_params()
    return max(kern(x, y, z, params)[0] for x, y, z in local)


def _climb(shape_s, centre_s, rot_s, shape_t, centre_t, rot_t, seed_local, step=0.1, trials=200):
    out = np.empty(4)
    surfaces = (type(shape_s).surface_kernel, type(shape_t).surface_kernel)
    kernels = (type(shape_s).kernel, type(shape_t).kernel)
    depth = climb(surfaces, 0, shape_s.kernel_params(), centre_s, rot_s, kernels, 1, shape_t.kernel_params(),
                  centre_t, rot_t, *seed_local, step, 1e-8, trials, out)
    return depth, out


def _crossing_rims():
    """Two cylinders whose rims cross, b tilted 45 degrees about x and 30 about z, its lower rim in a's top rim."""
    a, b = Cylinder(), Cylinder()
    ca, ra = _placed(a, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0])
    qb = np.array([math.cos(math.pi / 8), math.sin(math.pi / 8), 0.0, 0.0])
    qz = np.array([math.cos(math.pi / 12), 0.0, 0.0, math.sin(math.pi / 12)])
    w1, x1, y1, z1 = qz
    w2, x2, y2, z2 = qb
    q = np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                  w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])
    cb, rb = _placed(b, [0.78, 0.05, 1.05], q)
    return a, ca, ra, b, cb, rb


def test_climb_finds_a_rim_crossing_that_markers_miss():
    """Two cylinders whose rims cross: the 750 markers of either miss most of the overlap; the climb finds all of it."""
    a, ca, ra, b, cb, rb = _crossing_rims()
    truth = _grid_max_depth(b, cb, rb, a, ca, ra)
    assert truth > 0.005  # the configuration overlaps
    markers = b.markers(750) @ rb.T + cb
    local = (markers - ca) @ ra
    marker_depths = np.array([type(a).kernel(x, y, z, a.kernel_params())[0] for x, y, z in local])
    seed = b.markers(750)[int(np.argmax(marker_depths))]
    assert marker_depths.max() < 0.8 * truth  # the markers feel less than the overlap
    depth, out = _climb(b, cb, rb, a, ca, ra, seed)
    assert depth >= truth - 1e-6  # the grid's own spacing makes it read a little low, never high
    assert depth - truth < 1e-3
    # the point found is on b's surface, inside a by that depth
    loc_b = rb.T @ (out[:3] - cb)
    assert abs(type(b).kernel(*loc_b, b.kernel_params())[0]) < 1e-9
    assert abs(type(a).kernel(*(ra.T @ (out[:3] - ca)), a.kernel_params())[0] - depth) < 1e-12


def test_climb_in_per_step_pieces_reaches_the_climb_from_scratch():
    """The settle kernel gives each pair's climb TRACK_TRIALS trials per step, each step going on from the
    point and step where the last stopped: on a still pair, a few steps of that end where one climb with
    every trial it needs does, and no single piece goes shallower than the point it started from."""
    a, ca, ra, b, cb, rb = _crossing_rims()
    markers = b.markers(750) @ rb.T + cb
    local = (markers - ca) @ ra
    seed = b.markers(750)[int(np.argmax([type(a).kernel(x, y, z, a.kernel_params())[0] for x, y, z in local]))]
    whole, whole_out = _climb(b, cb, rb, a, ca, ra, seed)
    point, step, depths = seed, 0.1, []
    for _ in range(40):
        depth, out = _climb(b, cb, rb, a, ca, ra, point, step=step, trials=TRACK_TRIALS)
        depths.append(depth)
        point, step = rb.T @ (out[:3] - cb), max(out[3], 1e-8)
    assert np.all(np.diff(depths) >= 0.0)
    assert depths[0] < whole - 1e-4  # one piece alone does not get there
    assert depths[-1] == pytest.approx(whole, abs=1e-7)
    assert np.linalg.norm(out[:3] - whole_out[:3]) < 1e-4


def test_climb_respects_a_rings_hole():
    """A sphere in the bore of a ring, near its inner wall: the overlap is with the inner wall, not the bore."""
    ring, ball = RaschigRing(diameter=1.0, height=1.0, inner_diameter=0.6), Sphere(diameter=0.5)
    cr, rr = _placed(ring, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0])
    cs, rs = _placed(ball, [0.07, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0])  # reaches r = 0.32, the wall is at 0.3
    depth, out = _climb(ball, cs, rs, ring, cr, rr, np.array([0.25, 0.0, 0.0]))
    assert depth == pytest.approx(0.02, abs=1e-6)
    np.testing.assert_allclose(out[:3], [0.32, 0.0, 0.0], atol=1e-6)  # the ball's side in the inner wall
    cs2, _ = _placed(ball, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0])  # centred: no overlap at all
    depth, _ = _climb(ball, cs2, rs, ring, cr, rr, np.array([0.25, 0.0, 0.0]))
    assert depth == pytest.approx(-0.05, abs=1e-6)


def _overlaps(plugins, bed):
    from packbed.plugin.analyser import AnalysisContext
    from packbed.solids.geometry import BedGeometry
    from packbed_plugins.overlap import Overlap

    context = AnalysisContext(bed, BedGeometry.from_bed(bed, bed.shapes(plugins)), 0.0, 1)
    analyser = Overlap(points=100_000)
    return analyser.analyse(context)


def test_exact_fill_overlaps_far_less_than_markers(small_run, plugins):
    """Same column, same seed: the exact model rests with a fraction of the marker model's overlaps, nothing capped."""
    marker_bed = small_run(settle={"step": "adaptive", "stiffness": 1000.0, "edge_check": True}).fill()
    exact_run = small_run(settle={"preset": "exact"})
    exact_bed = exact_run.fill()
    assert np.all(exact_bed.status == 0)
    markers, exact = _overlaps(plugins, marker_bed), _overlaps(plugins, exact_bed)
    assert exact["max"] < 0.5 * markers["max"]
    assert exact["mean"] < 0.7 * markers["mean"]
    assert exact["max"] < 0.005  # and below 0.5 % of Dp outright
    again = small_run(settle={"preset": "exact"}).fill()
    assert np.array_equal(again.centres, exact_bed.centres) and np.array_equal(again.quats, exact_bed.quats)


def test_exact_rings_fill(small_run, plugins):
    bed = small_run(particles=[{"shape": "raschig_ring", "inner_diameter": 0.5, "markers": 750}],
                    settle={"preset": "exact"}).fill()
    assert np.all(bed.status == 0)
    assert _overlaps(plugins, bed)["max"] < 0.01


def test_exact_refuses_a_shape_without_a_surface_kernel(build, monkeypatch):
    monkeypatch.setattr(Cylinder, "surface_kernel", None)
    with pytest.raises(PipelineError, match=r"settle\.contact.*surface kernel.*particles\[0\] \(cylinder\)"):
        build(merged(SMALL, settle={"contact": "exact", "step": "adaptive"}))


def test_exact_preset_is_the_marker_run_plus_the_climb(build):
    pipeline = build(merged(SMALL, settle={"preset": "exact"}))
    assert pipeline.settle.contact == {"model": "exact", "tolerance": 1e-4} and pipeline.settle.edge_check
    assert type(pipeline.contact).contact_function is exact_contact
    np.testing.assert_array_equal(pipeline.contact.kernel_params(), [1e-4])
    assert build(merged(SMALL, settle={"preset": "fast"})).settle.contact == {"model": "markers"}
    custom = build(merged(SMALL, settle={"step": "adaptive", "contact": {"model": "exact", "tolerance": 1e-3}}))
    np.testing.assert_array_equal(custom.contact.kernel_params(), [1e-3])


@pytest.mark.parametrize("contact, key, says", [
    ("exakt", "settle.contact", "unknown contact model 'exakt'; known: exact, markers (did you mean 'exact'?)"),
    ({"model": "exact", "tolerance": 0.5}, "settle.contact.tolerance", "0.01"),
    ({"tolerance": 1e-3}, "settle.contact", "needs a 'model' key"),
])
def test_bad_contact_is_named(build, contact, key, says):
    with pytest.raises(PipelineError) as info:
        build(merged(SMALL, settle={"contact": contact}))
    assert key in str(info.value) and says in str(info.value)
