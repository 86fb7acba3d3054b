"""Deliberately broken shapes, each wrong in one way that ``packbed.plugin.testing.check_shape`` must name.

All are a solid unit cylinder but for their one fault.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types

from packbed.plugin import PENETRATION_SIGNATURE, hookimpl
from packbed_shapes.cylinder import Cylinder, cylinder_penetration


@njit(PENETRATION_SIGNATURE, cache=False)
def flipped_penetration(x, y, z, params):
    depth, nx, ny, nz = cylinder_penetration(x, y, z, params)
    return -depth, nx, ny, nz


class FlippedSign(Cylinder):
    """Depth positive outside, negative inside."""

    name = "bad_sign"
    kernel = flipped_penetration
    surface_kernel = None


class SmallBound(Cylinder):
    """Claims a bounding sphere that misses the rims."""

    name = "bad_bound"

    def bounding_radius(self) -> float:
        return 0.9 * super().bounding_radius()


class SunkMarkers(Cylinder):
    """Its markers lie inside the solid, not on its surface."""

    name = "bad_markers"

    def markers(self, count, rim_density=1.0):
        return 0.9 * super().markers(count, rim_density)

    def edge_markers(self, count, rim_density=1.0):
        return 0.9 * super().edge_markers(count, rim_density)


# params typed int64: the engine hands every kernel a float64 array
@njit(types.UniTuple(types.float64, 4)(types.float64, types.float64, types.float64, types.int64[::1]), cache=False)
def int_penetration(x, y, z, params):
    return 0.5 - abs(z), 0.0, 0.0, 1.0


class WrongTypes(Cylinder):
    """A kernel compiled for integer parameters."""

    name = "bad_types"
    kernel = int_penetration
    surface_kernel = None


@njit(cache=False)
def untyped_penetration(x, y, z, params):
    return x + y + z + params[0]  # one float, not (depth, nx, ny, nz)


class WrongReturn(Cylinder):
    """A kernel that returns one number."""

    name = "bad_return"
    kernel = untyped_penetration
    surface_kernel = None


BROKEN = (FlippedSign, SmallBound, SunkMarkers, WrongTypes, WrongReturn)


@hookimpl
def packbed_register_shapes(registry):
    for shape in BROKEN:
        registry.add(shape)
