"""Shape data of any size (issue 9): kernel parameters of any length per kind and per element, any number of kinds.

A sphere cluster carries its primitives in its parameter vector (a header and
four floats per sphere, far past the old cap of 8); variants of a kind get
their own parameter block, bounding radius and volume; a scene may name more
kinds than the old cap of 8.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from packbed.solids.geometry import BedGeometry, kernel_slots
from packbed.kernels.points import depths
from packbed.plugin import PENETRATION_SIGNATURE
from packbed.plugin.shape import Shape
from packbed_shapes.sphere import Sphere

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


@njit(PENETRATION_SIGNATURE, cache=True, nogil=True)
def cluster_penetration(x, y, z, params):
    """Deepest of the spheres ``params[1 + 4 i : 5 + 4 i] = (cx, cy, cz, r)``, ``params[0]`` of them."""
    best, nx, ny, nz = -1e300, 0.0, 0.0, 1.0
    for i in range(int(params[0])):
        base = 1 + 4 * i
        dx, dy, dz = x - params[base], y - params[base + 1], z - params[base + 2]
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        depth = params[base + 3] - d
        if depth > best:
            best = depth
            if d > 0.0:
                nx, ny, nz = dx / d, dy / d, dz / d
    return best, nx, ny, nz


class Cluster(Shape):
    """Spheres of radius ``radius`` on a ring of radius ``ring`` (a lobed particle), ``count`` of them."""

    name = "test_cluster"
    kernel = cluster_penetration

    def __init__(self, count: int = 40, ring: float = 0.6, radius: float = 0.15):
        self.count, self.ring, self.radius = count, ring, radius
        self.values = {"count": count, "ring": ring, "radius": radius}

    def centres(self) -> np.ndarray:
        angle = 2.0 * math.pi * np.arange(self.count) / self.count
        return np.column_stack([self.ring * np.cos(angle), self.ring * np.sin(angle), np.zeros(self.count)])

    def kernel_params(self) -> np.ndarray:
        body = np.column_stack([self.centres(), np.full(self.count, self.radius)])
        return np.concatenate([[self.count], body.ravel()])

    def bounding_radius(self) -> float:
        return self.ring + self.radius

    def volume(self) -> float:
        return self.count * 4.0 / 3.0 * math.pi * self.radius**3  # overlaps ignored: not used here


def cluster_truth(shape: Cluster, centre: np.ndarray, points: np.ndarray) -> np.ndarray:
    offsets = points[:, None, :] - (shape.centres() + centre)[None, :, :]
    return np.maximum(shape.radius - np.linalg.norm(offsets, axis=2).min(axis=1), 0.0)


def test_long_parameter_vectors_reach_the_kernel():
    shape = Cluster()
    assert shape.kernel_params().size == 161  # twenty times the old cap of 8
    geometry = BedGeometry([shape], column_radius=3.0)
    centre = np.array([0.0, 0.0, 1.0])
    geometry.add(0, centre, IDENTITY)
    rng = np.random.default_rng(3)
    points = centre + rng.uniform(-0.8, 0.8, size=(20_000, 3)) * [1.0, 1.0, 0.25]
    want = cluster_truth(shape, centre, points)
    assert (want > 0).sum() > 500
    np.testing.assert_allclose(depths(geometry, points), want, rtol=0, atol=1e-12)


def test_variants_get_their_own_block_radius_and_volume():
    kind = Cluster(count=12)
    big, small = Cluster(count=30, radius=0.2), Cluster(count=5, ring=0.3, radius=0.1)
    geometry = BedGeometry([kind], column_radius=4.0, max_bounding_radius=big.bounding_radius())
    placed = [(None, [-2.0, 0.0, 1.0]), (big, [0.0, 0.0, 1.0]), (None, [2.0, 0.0, 1.0]), (small, [0.0, 2.0, 1.0])]
    for variant, centre in placed:
        geometry.add(0, np.array(centre), IDENTITY, shape=variant)
    # elements of the kind share its block; each variant has its own
    assert geometry.param_start[0] == geometry.param_start[2] != geometry.param_start[1]
    assert len({int(s) for s in geometry.param_start[:4]}) == 3
    for j, (variant, _) in enumerate(placed):
        own = variant or kind
        np.testing.assert_array_equal(geometry.params_of(j), own.kernel_params())
        assert geometry.brad[j] == own.bounding_radius()
        assert geometry.volumes[j] == own.volume()
        assert geometry.shape_of(j) is own
    rng = np.random.default_rng(4)
    for variant, centre in placed:
        own = variant or kind
        points = np.array(centre) + rng.uniform(-0.9, 0.9, size=(5000, 3)) * [1.0, 1.0, 0.3]
        np.testing.assert_allclose(depths(geometry, points), cluster_truth(own, np.array(centre), points),
                                   rtol=0, atol=1e-12)


def test_a_variant_larger_than_the_grid_is_refused():
    geometry = BedGeometry([Sphere(diameter=1.0)], column_radius=3.0)
    with pytest.raises(ValueError, match="max_bounding_radius"):
        geometry.add(0, np.array([0.0, 0.0, 1.0]), IDENTITY, shape=Sphere(diameter=1.5))
    assert geometry.n == 0


def test_kernel_tuples_grow_past_eight_kinds():
    assert [kernel_slots(n) for n in (1, 8, 9, 16, 17)] == [8, 8, 16, 16, 32]
    shapes = [Sphere(diameter=0.4 + 0.05 * i) for i in range(11)]
    geometry = BedGeometry(shapes, column_radius=5.0)
    assert len(geometry.kernels) == 16
    centres = np.array([[-4.0 + 0.8 * i, 0.0, 1.0] for i in range(11)])
    for kind, centre in enumerate(centres):
        geometry.add(kind, centre, IDENTITY)
    probes = centres + [0.0, 0.0, 0.15]
    np.testing.assert_allclose(depths(geometry, probes), [s.radius - 0.15 for s in shapes], rtol=0, atol=1e-12)


def test_a_scene_of_ten_kinds_fills(small_run):
    particles = [{"shape": "sphere", "diameter": 0.5 + 0.05 * i, "markers": 200} for i in range(10)]
    run = small_run(particles=particles, stop={"max_elements": 30, "fill_height": None})
    bed = run.fill()
    assert len(bed) == 30 and np.all(bed.status == 0)
    assert bed.kinds.max() >= 8  # a kind past the old cap of 8 settled
    radius = 0.5 * (0.5 + 0.05 * bed.kinds)
    assert np.all(bed.centres[:, 2] >= radius - 0.01)  # every kind met the base with its own radius


def test_a_variant_mover_settles_with_its_own_shape(small_run):
    """Run.settle(kind, ..., element=variant): the mover's markers, radius and kernel are the variant's."""
    run = small_run(particles=[{"shape": "sphere", "diameter": 1.0, "markers": 300}])
    element = run.element_shape(0, {"diameter": 0.5})
    variant = element.shape
    np.testing.assert_array_equal(element.mover.params, [0.25])
    centre, quat = np.array([0.0, 0.0, 2.0]), IDENTITY.copy()
    record = run.settle(0, centre, quat, element)
    assert record["status"] == 0
    assert centre[2] == pytest.approx(0.25, abs=0.01)  # at rest on the base on its own radius, not the kind's 0.5
    run.geometry.add(0, centre, quat, shape=variant)
    np.testing.assert_array_equal(run.geometry.params_of(0), [0.25])
    # a unit sphere dropped beside it meets the base at its own radius, the kind's Shape
    beside = np.array([1.5, 0.0, 2.0])
    assert run.settle(0, beside, IDENTITY.copy())["status"] == 0
    assert beside[2] == pytest.approx(0.5, abs=0.01)
