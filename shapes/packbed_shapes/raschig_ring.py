"""Raschig ring: a cylinder with a coaxial through-hole; the hole is void everywhere."""

from __future__ import annotations

import math

import numpy as np
from packbed.plugin import PENETRATION_SIGNATURE, SURFACE_SIGNATURE, hookimpl, kernel
from packbed.config.schema import Param, ParamError
from packbed.plugin.shape import Shape
from packbed.toolkit.distance import annulus_surface, outside_distance
from packbed.toolkit.markers import cylinder_markers


@kernel(PENETRATION_SIGNATURE)
def ring_penetration(x, y, z, params):
    radius = params[0]
    half_height = params[1]
    inner = params[2]
    d = math.sqrt(x * x + y * y)
    outer_depth = radius - d
    inner_depth = d - inner
    axial = half_height - abs(z)
    if outer_depth <= 0.0 or inner_depth <= 0.0 or axial <= 0.0:
        return outside_distance(x, y, z, d, -outer_depth, -inner_depth, -axial)
    if axial <= outer_depth and axial <= inner_depth:
        return axial, 0.0, 0.0, 1.0 if z >= 0.0 else -1.0
    if outer_depth <= inner_depth:
        return outer_depth, x / d, y / d, 0.0
    return inner_depth, -x / d, -y / d, 0.0


@kernel(SURFACE_SIGNATURE)
def ring_surface(x, y, z, params):
    return annulus_surface(x, y, z, params[0], params[1], params[2])


class RaschigRing(Shape):
    name = "raschig_ring"
    params = {
        "diameter": Param(float, 1.0, gt=0, help="outer diameter"),
        "height": Param(float, 1.0, gt=0, help="height along the axis"),
        "inner_diameter": Param(float, 0.5, gt=0, help="diameter of the through-hole"),
    }
    kernel = ring_penetration
    surface_kernel = ring_surface
    distance_outside = True

    def validate(self) -> None:
        if not self.values["inner_diameter"] < self.values["diameter"]:
            raise ParamError(
                "inner_diameter",
                f"must be < diameter ({self.values['diameter']:g}), got {self.values['inner_diameter']:g}",
            )

    @property
    def radius(self) -> float:
        return 0.5 * self.values["diameter"]

    @property
    def inner_radius(self) -> float:
        return 0.5 * self.values["inner_diameter"]

    @property
    def height(self) -> float:
        return self.values["height"]

    def kernel_params(self) -> np.ndarray:
        return np.array([self.radius, 0.5 * self.height, self.inner_radius])

    def volume(self) -> float:
        return math.pi * (self.radius**2 - self.inner_radius**2) * self.height

    def area(self) -> float:
        """Outer and inner walls and the two annular faces."""
        r, ri, h = self.radius, self.inner_radius, self.height
        return 2.0 * math.pi * (r + ri) * h + 2.0 * math.pi * (r * r - ri * ri)

    def bounding_radius(self) -> float:
        return math.hypot(self.radius, 0.5 * self.height)

    def markers(self, count: int, rim_density: float = 1.0) -> np.ndarray:
        return cylinder_markers(self.radius, self.height, self.inner_radius, count, rim_density)[0]

    def edge_markers(self, count: int, rim_density: float = 1.0) -> np.ndarray:
        points, n_rims = cylinder_markers(self.radius, self.height, self.inner_radius, count, rim_density)
        return np.ascontiguousarray(points[:n_rims])

    def min_feature(self) -> float:
        return min(self.radius - self.inner_radius, self.height)

    def mesh(self):
        import trimesh

        return trimesh.creation.annulus(r_min=self.inner_radius, r_max=self.radius, height=self.height, sections=128)


@hookimpl
def packbed_register_shapes(registry):
    registry.add(RaschigRing)
