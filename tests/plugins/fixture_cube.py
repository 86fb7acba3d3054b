"""A third-party shape plugin as a user would write one: a cube of half-edge ``half``."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from packbed.plugin import PENETRATION_SIGNATURE, hookimpl
from packbed.config.schema import Param
from packbed.plugin.shape import Shape

GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


@njit(PENETRATION_SIGNATURE, cache=True, nogil=True)
def cube_penetration(x, y, z, params):
    half = params[0]
    ax, ay, az = abs(x), abs(y), abs(z)
    if ax >= half or ay >= half or az >= half:
        return -1.0, 0.0, 0.0, 0.0
    if ax >= ay and ax >= az:
        return half - ax, 1.0 if x >= 0.0 else -1.0, 0.0, 0.0
    if ay >= az:
        return half - ay, 0.0, 1.0 if y >= 0.0 else -1.0, 0.0
    return half - az, 0.0, 0.0, 1.0 if z >= 0.0 else -1.0


class Cube(Shape):
    name = "fixture_cube"
    params = {"half": Param(float, 0.4, gt=0, help="half the edge length")}
    kernel = cube_penetration

    def kernel_params(self) -> np.ndarray:
        return np.array([self.values["half"]])

    def volume(self) -> float:
        return (2.0 * self.values["half"]) ** 3

    def bounding_radius(self) -> float:
        return math.sqrt(3.0) * self.values["half"]

    def markers(self, count: int, rim_density: float = 1.0) -> np.ndarray:
        if count < 8:
            raise ValueError(f"at least 8 markers are needed, got {count}")
        h = self.values["half"]
        points = []
        for face in range(6):
            n = count // 6 + (1 if face < count % 6 else 0)
            k = np.arange(n)
            u = h * (2.0 * ((k * GOLDEN) % 1.0) - 1.0)
            v = h * (2.0 * (k + 0.5) / n - 1.0)
            w = np.full(n, h if face % 2 == 0 else -h)
            axis = face // 2
            points.append(np.roll(np.column_stack([w, u, v]), axis, axis=1))
        return np.ascontiguousarray(np.vstack(points))

    def min_feature(self) -> float:
        return 2.0 * self.values["half"]

    def mesh(self):
        import trimesh

        return trimesh.creation.box(extents=[2.0 * self.values["half"]] * 3)


@hookimpl
def packbed_register_shapes(registry):
    registry.add(Cube)
