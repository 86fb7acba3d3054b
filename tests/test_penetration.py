"""Penetration kernels and bed point queries against their NumPy twins (tests/naive.py).

The SPEC section 2 rule: a point inside an element has depth = its distance to
the nearest face and normal = that face's outward normal; outside, depth <= 0.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import naive
from packbed.solids.geometry import BedGeometry
from packbed.kernels.points import depths
from packbed.kernels.rotation import matrices, random_quaternion
from packbed_shapes.cylinder import Cylinder
from packbed_shapes.raschig_ring import RaschigRing
from packbed_shapes.sphere import Sphere

SHAPES = {
    "cylinder 1x1": lambda: Cylinder(diameter=1.0, height=1.0),
    "cylinder 2x0.5": lambda: Cylinder(diameter=2.0, height=0.5),
    "cylinder 0.5x2": lambda: Cylinder(diameter=0.5, height=2.0),
    "ring 1x1 Di 0.5": lambda: RaschigRing(diameter=1.0, height=1.0, inner_diameter=0.5),
    "ring 1.2x0.6 Di 0.9": lambda: RaschigRing(diameter=1.2, height=0.6, inner_diameter=0.9),
    "sphere 1": lambda: Sphere(diameter=1.0),
    "sphere 0.7": lambda: Sphere(diameter=0.7),
}


def probe_points(shape, twin: naive.Solid, rng: np.random.Generator) -> np.ndarray:
    """Points in and around the solid: a box around it, and clouds hugging every face and rim."""
    r = shape.bounding_radius()
    box = rng.uniform(-1.2 * r, 1.2 * r, size=(3000, 3))
    # near faces: surface points pushed in or out by up to 0.05 along the face normal, and
    # near rims: rim points pushed by up to 0.03 in both the radial and the axial direction
    surface = shape.markers(1500)
    depth, normal = twin.penetration(surface * (1.0 - 1e-6))  # just inside, to read the face normal
    near_faces = surface + rng.uniform(-0.05, 0.05, size=(len(surface), 1)) * normal
    extra = [box, near_faces]
    if shape.name != "sphere":
        theta = rng.uniform(0.0, 2.0 * math.pi, 1000)
        radii = [shape.radius] + ([shape.inner_radius] if shape.name == "raschig_ring" else [])
        for radius in radii:
            d = radius + rng.uniform(-0.03, 0.03, 1000)
            z = rng.choice([-1.0, 1.0], 1000) * (0.5 * shape.height + rng.uniform(-0.03, 0.03, 1000))
            extra.append(np.column_stack([d * np.cos(theta), d * np.sin(theta), z]))
        # the axis itself, where the radial direction is undefined
        extra.append(np.column_stack([np.zeros(50), np.zeros(50), rng.uniform(-0.6, 0.6, 50) * shape.height]))
    return np.vstack(extra)


def kernel_values(shape, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    kernel, params = type(shape).kernel, shape.kernel_params()
    out = np.array([kernel(x, y, z, params) for x, y, z in points])
    return out[:, 0], out[:, 1:]


@pytest.mark.parametrize("name", SHAPES)
def test_kernel_matches_twin(name):
    shape = SHAPES[name]()
    twin = naive.solid_of(shape.describe())
    points = probe_points(shape, twin, np.random.default_rng(sum(map(ord, name))))
    depth, normal = kernel_values(shape, points)
    want_depth, want_normal = twin.penetration(points)
    inside = twin.inside(points)
    assert 200 < inside.sum() < len(points) - 200  # the probe set really straddles the surface
    # on the surface to rounding (a rim marker pushed along a cap normal stays on the wall)
    # inside or not is a coin toss; such points only need a depth of about zero
    on_surface = twin.surface_distance(points) < 1e-12
    assert np.all(depth[on_surface] < 1e-12)

    assert np.array_equal((depth > 0.0)[~on_surface], inside[~on_surface])
    sure = inside & ~on_surface
    np.testing.assert_allclose(depth[sure], want_depth[sure], rtol=0, atol=1e-12)
    on_axis = np.hypot(points[:, 0], points[:, 1]) == 0.0
    # on the axis every radial direction is nearest; the kernel picks one, the twin none
    check = sure & ~on_axis
    np.testing.assert_allclose(normal[check], want_normal[check], rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", SHAPES)
def test_depth_is_distance_to_surface_and_normal_points_out(name):
    shape = SHAPES[name]()
    twin = naive.solid_of(shape.describe())
    points = probe_points(shape, twin, np.random.default_rng(1 + sum(map(ord, name))))
    depth, normal = kernel_values(shape, points)
    inside = (depth > 0.0) & (twin.surface_distance(points) > 1e-12)  # see test_kernel_matches_twin
    p, x, n = points[inside], depth[inside], normal[inside]
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, rtol=0, atol=1e-12)
    # the depth is the distance to the nearest face, measured face by face
    np.testing.assert_allclose(x, twin.surface_distance(p), rtol=0, atol=1e-12)
    # moving out along n by the depth lands on the surface; a little less stays inside,
    # a little more leaves (n is the way out of that face, not into the solid)
    exit_point = p + x[:, None] * n
    assert twin.surface_distance(exit_point).max() < 1e-9
    assert np.all(twin.inside(p + 0.5 * x[:, None] * n) | (x < 1e-9))
    beyond = p + (x + 1e-6)[:, None] * n
    assert not twin.inside(beyond).any()


@pytest.mark.parametrize("name", SHAPES)
def test_outside_points_have_no_depth(name):
    shape = SHAPES[name]()
    rng = np.random.default_rng(2)
    r = shape.bounding_radius()
    v = rng.normal(size=(2000, 3))
    # beyond the bounding sphere nothing is inside
    far = (r * (1.0 + 1e-9) + rng.random((2000, 1))) * v / np.linalg.norm(v, axis=1, keepdims=True)
    depth, _ = kernel_values(shape, far)
    assert np.all(depth <= 0.0)


def test_ring_hole_is_void():
    shape = RaschigRing(diameter=1.0, height=1.0, inner_diameter=0.5)
    rng = np.random.default_rng(3)
    d = 0.25 * np.sqrt(rng.random(2000)) * (1.0 - 1e-9)
    theta = 2.0 * math.pi * rng.random(2000)
    points = np.column_stack([d * np.cos(theta), d * np.sin(theta), rng.uniform(-0.5, 0.5, 2000)])
    depth, _ = kernel_values(shape, points)
    assert np.all(depth <= 0.0)


# --------------------------------------------------------------------------
# rotations
# --------------------------------------------------------------------------


def test_rotation_matrices_match_hamilton_product():
    rng = np.random.default_rng(4)
    quats = naive.random_unit_quats(rng, 200)
    got = matrices(quats)
    for q, m in zip(quats, got):
        np.testing.assert_allclose(m, naive.matrix(q), rtol=0, atol=1e-14)


def test_random_quaternion_is_unit_and_covers_axes():
    rng = np.random.default_rng(5)
    quats = np.array([random_quaternion(rng) for _ in range(4000)])
    np.testing.assert_allclose(np.linalg.norm(quats, axis=1), 1.0, atol=1e-14)
    # SPEC: the axis is uniform on the sphere, so its z component is uniform on [-1, 1]
    axis_z = matrices(quats)[:, 2, 2]
    counts = np.histogram(axis_z, bins=10, range=(-1.0, 1.0))[0]
    expected = len(quats) / 10
    assert np.abs(counts - expected).max() < 4.0 * math.sqrt(expected)


# --------------------------------------------------------------------------
# point depths against a bed (the Monte Carlo and overlap analysers' query)
# --------------------------------------------------------------------------


def random_bed(n: int, seed: int) -> tuple[BedGeometry, list[naive.Element]]:
    """Elements of three kinds at random places and orientations, overlaps allowed."""
    shapes = [Cylinder(), RaschigRing(diameter=1.0, height=0.8, inner_diameter=0.5), Sphere(diameter=0.9)]
    column_radius = 2.5
    geometry = BedGeometry(shapes, column_radius, capacity=4, height_hint=3.0)  # both grow as filled
    rng = np.random.default_rng(seed)
    elements = []
    for _ in range(n):
        kind = int(rng.integers(len(shapes)))
        r, theta = 2.0 * math.sqrt(rng.random()), 2.0 * math.pi * rng.random()
        centre = np.array([r * math.cos(theta), r * math.sin(theta), rng.uniform(0.5, 4.5)])
        quat = naive.random_unit_quats(rng, 1)[0]
        geometry.add(kind, centre, quat)
        elements.append(naive.Element(naive.solid_of(shapes[kind].describe()), centre, quat))
    return geometry, elements


def bed_probes(elements: list[naive.Element], rng: np.random.Generator) -> np.ndarray:
    box = np.column_stack(
        [rng.uniform(-2.6, 2.6, 20000), rng.uniform(-2.6, 2.6, 20000), rng.uniform(-0.3, 5.6, 20000)]
    )
    near = []
    for element in elements:
        local = rng.normal(size=(100, 3))
        local *= (element.solid.bounding_radius * rng.uniform(0.3, 1.05, (100, 1))) / np.linalg.norm(local, axis=1, keepdims=True)
        near.append(element.centre + naive.rotate(element.quat, local))
    return np.vstack([box, *near])


@pytest.mark.parametrize("seed", (0, 1))
def test_bed_depths_match_brute_force(seed):
    geometry, elements = random_bed(40, seed)
    assert geometry.n == 40
    rng = np.random.default_rng(10 + seed)
    points = bed_probes(elements, rng)
    got = depths(geometry, points)
    want = naive.bed_depths(points, elements)
    assert (want > 0).sum() > 2000 and (want == 0).sum() > 2000
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_bed_depths_exclude_one_element():
    geometry, elements = random_bed(25, 7)
    points = bed_probes(elements, np.random.default_rng(8))
    for j in (0, 11, 24):
        got = depths(geometry, points, exclude=j)
        want = naive.bed_depths(points, elements[:j] + elements[j + 1 :])
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_empty_bed_is_all_void():
    geometry = BedGeometry([Cylinder()], 2.0)
    points = np.random.default_rng(9).uniform(-2.0, 2.0, size=(500, 3))
    assert np.array_equal(depths(geometry, points), np.zeros(500))
