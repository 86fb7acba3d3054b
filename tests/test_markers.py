"""Marker clouds (SPEC section 2): the requested count, on the surface, uniform by area, rims covered, repeatable.

Uniformity is judged against the layout's own marker spacing s = sqrt(A / M)
(A the surface area): a layout of M markers each standing for an area s^2.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import naive
from packbed_shapes.cylinder import Cylinder
from packbed_shapes.raschig_ring import RaschigRing
from packbed_shapes.sphere import Sphere

SHAPES = {
    "cylinder 1x1": lambda: Cylinder(diameter=1.0, height=1.0),
    "cylinder flat 2x0.5": lambda: Cylinder(diameter=2.0, height=0.5),
    "cylinder slender 0.5x2": lambda: Cylinder(diameter=0.5, height=2.0),
    "cylinder disc 1x0.3": lambda: Cylinder(diameter=1.0, height=0.3),
    "ring 1x1 Di 0.5": lambda: RaschigRing(diameter=1.0, height=1.0, inner_diameter=0.5),
    "ring thin wall Di 0.8": lambda: RaschigRing(diameter=1.0, height=1.0, inner_diameter=0.8),
    "ring short 1x0.5 Di 0.3": lambda: RaschigRing(diameter=1.0, height=0.5, inner_diameter=0.3),
    "sphere 1": lambda: Sphere(diameter=1.0),
    "sphere 0.6": lambda: Sphere(diameter=0.6),
}
COUNTS = (100, 750, 3000)


def solid(shape) -> naive.Solid:
    return naive.solid_of(shape.describe())


def area(shape) -> float:
    if shape.name == "sphere":
        return 4.0 * math.pi * shape.radius**2
    r, h, ri = shape.radius, shape.height, getattr(shape, "inner_radius", 0.0)
    return 2.0 * math.pi * (r + ri) * h + 2.0 * math.pi * (r * r - ri * ri)


def spacing(shape, count: int) -> float:
    return math.sqrt(area(shape) / count)


def resolved(names, counts):
    """``(name, count)`` pairs whose spacing leaves two markers across the thinnest face.

    Coarser clouds cannot be uniform face by face (a cap narrower than one
    spacing holds only its rims), so uniformity is only asked of resolved ones.
    """
    return [
        (name, count)
        for name in names
        for count in counts
        if spacing(SHAPES[name](), count) <= 0.5 * SHAPES[name]().min_feature()
    ]


SOLIDS = [n for n in SHAPES if not n.startswith("sphere")]
SPHERES = [n for n in SHAPES if n.startswith("sphere")]


@pytest.mark.parametrize("count", (8, 17, 100, 751, 3001))
@pytest.mark.parametrize("name", SHAPES)
def test_exact_count_on_the_surface(name, count):
    shape = SHAPES[name]()
    points = shape.markers(count)
    assert points.shape == (count, 3)
    assert points.dtype == np.float64 and points.flags.c_contiguous
    assert np.all(np.isfinite(points))
    # on the surface: the exact distance to the nearest face is zero...
    assert solid(shape).surface_distance(points).max() < 1e-12
    # ...and the shape's own kernel does not see the marker inside the solid
    kernel, params = type(shape).kernel, shape.kernel_params()
    assert max(kernel(*p, params)[0] for p in points) <= 1e-12
    # no two markers on the same spot
    assert naive.nearest_distances(points).min() > 1e-6 * spacing(shape, count)


@pytest.mark.parametrize("name", SHAPES)
def test_too_few_markers_is_refused(name):
    with pytest.raises(ValueError, match="at least 8 markers"):
        SHAPES[name]().markers(7)


def face_shares(shape, points: np.ndarray) -> dict[str, tuple[float, float]]:
    """``face -> (share of markers, share of area)``; a rim marker counts half to each face it joins."""
    r, h, ri = shape.radius, 0.5 * shape.height, getattr(shape, "inner_radius", 0.0)
    d = np.hypot(points[:, 0], points[:, 1])
    tol = 1e-9
    on_cap = np.abs(np.abs(points[:, 2]) - h) < tol
    on_outer = np.abs(d - r) < tol
    on_inner = (np.abs(d - ri) < tol) if ri > 0 else np.zeros(len(points), bool)
    assert np.all(on_cap | on_outer | on_inner), "a marker on no face"
    weight = 1.0 / (on_cap.astype(float) + on_outer + on_inner)
    total_area = area(shape)
    shares = {
        "outer wall": (weight[on_outer].sum(), 2.0 * math.pi * r * 2.0 * h),
        "top cap": (weight[on_cap & (points[:, 2] > 0)].sum(), math.pi * (r * r - ri * ri)),
        "bottom cap": (weight[on_cap & (points[:, 2] < 0)].sum(), math.pi * (r * r - ri * ri)),
    }
    if ri > 0:
        shares["inner wall"] = (weight[on_inner].sum(), 2.0 * math.pi * ri * 2.0 * h)
    return {face: (n / len(points), a / total_area) for face, (n, a) in shares.items()}


def binomial_sd(p: float, count: int) -> float:
    """Spread of a face's share were the markers independent uniform points: the looser bound a
    deterministic layout must beat."""
    return math.sqrt(p * (1.0 - p) / count)


@pytest.mark.parametrize(("name", "count"), resolved(SOLIDS, COUNTS))
def test_face_shares_follow_area(name, count):
    shape = SHAPES[name]()
    for face, (share, area_share) in face_shares(shape, shape.markers(count)).items():
        assert abs(share - area_share) < 3.0 * binomial_sd(area_share, count), (
            f"{face}: {share:.4f} of the markers for {area_share:.4f} of the area"
        )


@pytest.mark.parametrize("count", COUNTS)
@pytest.mark.parametrize("name", SPHERES)
def test_sphere_bands_follow_area(name, count):
    # Archimedes: equal heights of a sphere have equal areas; octants too by symmetry
    shape = SHAPES[name]()
    points = shape.markers(count)
    bands = np.histogram(points[:, 2], bins=10, range=(-shape.radius, shape.radius))[0] / count
    assert np.abs(bands - 0.1).max() < 3.0 * binomial_sd(0.1, count)
    octant = (points[:, 0] > 0) * 4 + (points[:, 1] > 0) * 2 + (points[:, 2] > 0)
    shares = np.bincount(octant, minlength=8) / count
    assert np.abs(shares - 0.125).max() < 3.0 * binomial_sd(0.125, count)


@pytest.mark.parametrize(("name", "count"), resolved(SHAPES, COUNTS))
def test_spacing_is_even(name, count):
    shape = SHAPES[name]()
    points = shape.markers(count)
    s = spacing(shape, count)
    nn = naive.nearest_distances(points)
    # independent uniform points on a surface give a nearest-neighbour CV of about 0.52;
    # a layout worth the name is far more regular, with no near-duplicates and no gaps
    assert nn.std() / nn.mean() < 0.15
    assert nn.min() > 0.3 * s
    assert nn.max() < 1.5 * s


def random_surface_points(shape, n: int, rng: np.random.Generator) -> np.ndarray:
    """Points uniform by area on the surface, drawn face by face."""
    if shape.name == "sphere":
        v = rng.normal(size=(n, 3))
        return shape.radius * v / np.linalg.norm(v, axis=1, keepdims=True)
    r, h, ri = shape.radius, 0.5 * shape.height, getattr(shape, "inner_radius", 0.0)
    areas = np.array([2 * math.pi * r * 2 * h, 2 * math.pi * ri * 2 * h, math.pi * (r * r - ri * ri), math.pi * (r * r - ri * ri)])
    face = rng.choice(4, size=n, p=areas / areas.sum())
    theta = 2.0 * math.pi * rng.random(n)
    on_cap = np.sqrt(ri * ri + (r * r - ri * ri) * rng.random(n))
    radius = np.select([face == 0, face == 1], [r, ri], on_cap)
    z = np.select([face == 2, face == 3], [h, -h], h * (2.0 * rng.random(n) - 1.0))
    return np.column_stack([radius * np.cos(theta), radius * np.sin(theta), z])


@pytest.mark.parametrize(("name", "count"), resolved(SHAPES, COUNTS))
def test_no_holes(name, count):
    # a hole in the cloud is where another element's edge can sink in unseen
    shape = SHAPES[name]()
    points = shape.markers(count)
    probes = random_surface_points(shape, 5000, np.random.default_rng(count))
    assert naive.nearest_distances(probes, points).max() < 1.25 * spacing(shape, count)


@pytest.mark.parametrize(("name", "count"), resolved(SOLIDS, (30,) + COUNTS))
def test_rims_are_covered(name, count):
    shape = SHAPES[name]()
    points = shape.markers(count)
    mean_spacing = naive.nearest_distances(points).mean()
    theta = np.linspace(0.0, 2.0 * math.pi, 360, endpoint=False)
    radii = [shape.radius] + ([shape.inner_radius] if getattr(shape, "inner_radius", 0.0) > 0 else [])
    for radius in radii:
        for z in (0.5 * shape.height, -0.5 * shape.height):
            rim = np.column_stack([radius * np.cos(theta), radius * np.sin(theta), np.full(360, z)])
            worst = naive.nearest_distances(rim, points).max()
            assert worst < 1.5 * mean_spacing, f"rim r={radius:g} z={z:g}: a gap of {worst:.4f}"


@pytest.mark.parametrize("name", SHAPES)
def test_deterministic(name):
    first = SHAPES[name]().markers(750)
    again = SHAPES[name]().markers(750)
    assert np.array_equal(first, again)
    assert np.array_equal(first, SHAPES[name]().markers(750))
