"""A square prism: side ``side`` across, ``height`` along z, centred on its centroid.

The whole plugin: a shape class (parameters, kernels, geometry) and the hook
that registers it. The entry point in pyproject.toml names this module.
"""

from __future__ import annotations

import math

import numpy as np
from packbed.plugin import PENETRATION_SIGNATURE, SURFACE_SIGNATURE, hookimpl, kernel
from packbed.config.schema import Param
from packbed.plugin.shape import Shape
from packbed.toolkit.surface import mesh_markers


@kernel(PENETRATION_SIGNATURE)
def prism_penetration(x, y, z, params):
    """Depth (> 0 inside: the distance to the nearest face) and the outward normal; outside minus the distance."""
    a, h = params[0], params[1]  # half the side, half the height
    gx, gy, gz = abs(x) - a, abs(y) - a, abs(z) - h  # how far past each pair of faces
    if gx < 0.0 and gy < 0.0 and gz < 0.0:
        if gx >= gy and gx >= gz:
            return -gx, math.copysign(1.0, x), 0.0, 0.0
        if gy >= gz:
            return -gy, 0.0, math.copysign(1.0, y), 0.0
        return -gz, 0.0, 0.0, math.copysign(1.0, z)
    qx, qy, qz = max(gx, 0.0), max(gy, 0.0), max(gz, 0.0)
    distance = math.sqrt(qx * qx + qy * qy + qz * qz)
    if distance == 0.0:  # on the surface
        return 0.0, 0.0, 0.0, 0.0
    return -distance, math.copysign(qx, x) / distance, math.copysign(qy, y) / distance, math.copysign(qz, z) / distance


@kernel(SURFACE_SIGNATURE)
def prism_surface(x, y, z, params):
    """The nearest point of the prism's surface (for the exact contact model)."""
    a, h = params[0], params[1]
    gx, gy, gz = abs(x) - a, abs(y) - a, abs(z) - h
    if gx < 0.0 and gy < 0.0 and gz < 0.0:  # inside: onto the nearest face
        if gx >= gy and gx >= gz:
            return math.copysign(a, x), y, z
        if gy >= gz:
            return x, math.copysign(a, y), z
        return x, y, math.copysign(h, z)
    return min(max(x, -a), a), min(max(y, -a), a), min(max(z, -h), h)  # outside: clamp into the box


class SquarePrism(Shape):
    name = "square_prism"
    params = {
        "side": Param(float, 0.8, gt=0, help="width of each side face"),
        "height": Param(float, 1.0, gt=0, help="length along the axis"),
    }
    kernel = prism_penetration
    surface_kernel = prism_surface
    axisymmetric = False  # a turn about z changes how it packs

    def kernel_params(self) -> np.ndarray:
        return np.array([0.5 * self.values["side"], 0.5 * self.values["height"]])

    def volume(self) -> float:
        return self.values["side"] ** 2 * self.values["height"]

    def bounding_radius(self) -> float:
        return math.sqrt(2.0 * (0.5 * self.values["side"]) ** 2 + (0.5 * self.values["height"]) ** 2)

    def mesh(self):
        import trimesh

        side, height = self.values["side"], self.values["height"]
        return trimesh.creation.box(extents=[side, side, height])

    def markers(self, count: int, rim_density: float = 1.0) -> np.ndarray:
        # faces area-uniform, the twelve edges lined (the toolkit finds them by dihedral angle)
        return mesh_markers(self.mesh(), count, rim_density)[0]

    def edge_markers(self, count: int, rim_density: float = 1.0) -> np.ndarray:
        points, on_edges = mesh_markers(self.mesh(), count, rim_density)
        return points[:on_edges]

    def min_feature(self) -> float:
        return min(self.values["side"], self.values["height"])


@hookimpl
def packbed_register_shapes(registry):
    registry.add(SquarePrism)
