"""Sphere: the simplest shape, and a check on the engine (its rest states are easy to reason about)."""

from __future__ import annotations

import math

import numpy as np
from packbed.plugin import PENETRATION_SIGNATURE, SURFACE_SIGNATURE, hookimpl, kernel
from packbed.config.schema import Param
from packbed.plugin.shape import Shape
from packbed.toolkit.markers import GOLDEN_ANGLE


@kernel(PENETRATION_SIGNATURE)
def sphere_penetration(x, y, z, params):
    radius = params[0]
    d = math.sqrt(x * x + y * y + z * z)
    depth = radius - d
    if d > 0.0:
        return depth, x / d, y / d, z / d  # outside too: minus the distance, and its gradient
    return depth, 0.0, 0.0, 1.0


@kernel(SURFACE_SIGNATURE)
def sphere_surface(x, y, z, params):
    radius = params[0]
    d = math.sqrt(x * x + y * y + z * z)
    if d > 0.0:
        return radius * x / d, radius * y / d, radius * z / d
    return 0.0, 0.0, radius


class Sphere(Shape):
    name = "sphere"
    params = {"diameter": Param(float, 1.0, gt=0, help="diameter")}
    kernel = sphere_penetration
    surface_kernel = sphere_surface
    distance_outside = True

    @property
    def radius(self) -> float:
        return 0.5 * self.values["diameter"]

    def kernel_params(self) -> np.ndarray:
        return np.array([self.radius])

    def volume(self) -> float:
        return math.pi / 6.0 * self.values["diameter"] ** 3

    def area(self) -> float:
        return math.pi * self.values["diameter"] ** 2

    def bounding_radius(self) -> float:
        return self.radius

    def markers(self, count: int, rim_density: float = 1.0) -> np.ndarray:
        """A Fibonacci lattice: equal-area bands, so area-uniform on the sphere."""
        if count < 8:
            raise ValueError(f"at least 8 markers are needed, got {count}")
        k = np.arange(count)
        z = 1.0 - 2.0 * (k + 0.5) / count
        r = np.sqrt(1.0 - z * z)
        theta = k * GOLDEN_ANGLE
        return np.ascontiguousarray(self.radius * np.column_stack([r * np.cos(theta), r * np.sin(theta), z]))

    def min_feature(self) -> float:
        return self.values["diameter"]

    def mesh(self):
        import trimesh

        return trimesh.creation.icosphere(subdivisions=4, radius=self.radius)


@hookimpl
def packbed_register_shapes(registry):
    registry.add(Sphere)
