"""Solid circular cylinder; the reference shape is the equilateral one (D = H = 1)."""

from __future__ import annotations

import math

import numpy as np
from packbed.plugin import PENETRATION_SIGNATURE, SURFACE_SIGNATURE, hookimpl, kernel
from packbed.config.schema import Param
from packbed.plugin.shape import Shape
from packbed.toolkit.distance import annulus_surface, outside_distance
from packbed.toolkit.markers import cylinder_markers


@kernel(PENETRATION_SIGNATURE)
def cylinder_penetration(x, y, z, params):
    radius = params[0]
    half_height = params[1]
    d = math.sqrt(x * x + y * y)
    radial = radius - d
    axial = half_height - abs(z)
    if radial <= 0.0 or axial <= 0.0:
        return outside_distance(x, y, z, d, -radial, 0.0, -axial)
    if radial < axial:
        if d > 0.0:
            return radial, x / d, y / d, 0.0
        return radial, 1.0, 0.0, 0.0
    return axial, 0.0, 0.0, 1.0 if z >= 0.0 else -1.0


@kernel(SURFACE_SIGNATURE)
def cylinder_surface(x, y, z, params):
    return annulus_surface(x, y, z, params[0], params[1], 0.0)


class Cylinder(Shape):
    name = "cylinder"
    params = {
        "diameter": Param(float, 1.0, gt=0, help="outer diameter"),
        "height": Param(float, 1.0, gt=0, help="height along the axis"),
    }
    kernel = cylinder_penetration
    surface_kernel = cylinder_surface
    distance_outside = True

    @property
    def radius(self) -> float:
        return 0.5 * self.values["diameter"]

    @property
    def height(self) -> float:
        return self.values["height"]

    def kernel_params(self) -> np.ndarray:
        return np.array([self.radius, 0.5 * self.height])

    def volume(self) -> float:
        return math.pi * self.radius**2 * self.height

    def area(self) -> float:
        return 2.0 * math.pi * self.radius * (self.radius + self.height)

    def bounding_radius(self) -> float:
        return math.hypot(self.radius, 0.5 * self.height)

    def markers(self, count: int, rim_density: float = 1.0) -> np.ndarray:
        return cylinder_markers(self.radius, self.height, 0.0, count, rim_density)[0]

    def edge_markers(self, count: int, rim_density: float = 1.0) -> np.ndarray:
        points, n_rims = cylinder_markers(self.radius, self.height, 0.0, count, rim_density)
        return np.ascontiguousarray(points[:n_rims])

    def min_feature(self) -> float:
        return min(self.values["diameter"], self.height)

    def mesh(self):
        import trimesh

        return trimesh.creation.cylinder(radius=self.radius, height=self.height, sections=128)


@hookimpl
def packbed_register_shapes(registry):
    registry.add(Cylinder)
