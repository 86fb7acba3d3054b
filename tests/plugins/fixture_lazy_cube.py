"""A shape plugin whose kernel was compiled without the exact signature (plain ``@njit``).

Handed to the engine as it is, a kernel like this once left a reference to
this module in packbed's own numba cache, so every run failed after the
plugin was uninstalled (issue 9). The engine now recompiles it for the
declared signature; tests/test_kernel_cache.py uninstalls it and runs on.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from packbed.plugin import hookimpl
from packbed.config.schema import Param
from packbed.plugin.shape import Shape


@njit(cache=True)  # no signature: typed lazily, as a careless author would
def lazy_cube_penetration(x, y, z, params):
    half = params[0]
    ax, ay, az = abs(x), abs(y), abs(z)
    depth = half - max(ax, ay, az)
    if ax >= ay and ax >= az:
        return depth, math.copysign(1.0, x), 0.0, 0.0
    if ay >= az:
        return depth, 0.0, math.copysign(1.0, y), 0.0
    return depth, 0.0, 0.0, math.copysign(1.0, z)


class LazyCube(Shape):
    name = "fixture_lazy_cube"
    params = {"half": Param(float, 0.4, gt=0, help="half the edge length")}
    kernel = lazy_cube_penetration

    def kernel_params(self) -> np.ndarray:
        return np.array([self.values["half"]])

    def volume(self) -> float:
        return (2.0 * self.values["half"]) ** 3

    def bounding_radius(self) -> float:
        return math.sqrt(3.0) * self.values["half"]

    def min_feature(self) -> float:
        return 2.0 * self.values["half"]

    def markers(self, count: int, rim_density: float = 1.0) -> np.ndarray:
        per_face = max(1, int(round(math.sqrt(count / 6.0))))
        u = (np.arange(per_face) + 0.5) / per_face * 2.0 - 1.0
        a, b = np.meshgrid(u, u)
        a, b = a.ravel(), b.ravel()
        one = np.ones_like(a)
        faces = [np.column_stack(f) for f in ((one, a, b), (-one, a, b), (a, one, b), (a, -one, b), (a, b, one), (a, b, -one))]
        points = np.vstack(faces) * self.values["half"]
        return np.ascontiguousarray(points[np.linspace(0, len(points) - 1, count).astype(int)])

    def mesh(self):
        import trimesh

        return trimesh.creation.box(extents=[2.0 * self.values["half"]] * 3)


@hookimpl
def packbed_register_shapes(registry):
    registry.add(LazyCube)
