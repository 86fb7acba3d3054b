"""Distances for the exact contact model, shared by the cylinder and the ring (a cylinder is a ring with no hole).

Outside the solid the penetration kernels return minus the distance to it and
the distance's gradient, so that the exact contact model can climb from a
marker that misses a neighbour to the overlap between two markers.
"""

from __future__ import annotations

import math

from packbed.kernels._jit import kernel


@kernel(inline=True)
def outside_distance(x, y, z, d, beyond_outer, beyond_inner, beyond_axial):
    """``(-distance, gradient)`` for a point outside an annular cylinder.

    ``beyond_*`` are how far the point lies past each face (negative: on the
    solid's side of it). ``d`` is the point's distance from the axis.
    """
    radial = max(beyond_outer, beyond_inner, 0.0)
    axial = max(beyond_axial, 0.0)
    distance = math.sqrt(radial * radial + axial * axial)
    if distance <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    gr = radial / distance
    if beyond_inner > beyond_outer:
        gr = -gr  # in the hole: the distance grows towards the axis
    gz = math.copysign(axial / distance, z)
    if d > 0.0:
        return -distance, gr * x / d, gr * y / d, gz
    return -distance, gr, 0.0, gz


@kernel(inline=True)
def annulus_surface(x, y, z, radius, half_height, inner):
    """Nearest surface point of the annular cylinder ``inner <= r <= radius``, ``|z| <= half_height``."""
    d = math.sqrt(x * x + y * y)
    if d > 0.0:
        ux, uy = x / d, y / d
    else:
        ux, uy = 1.0, 0.0
    outer_gap = radius - d
    inner_gap = d - inner if inner > 0.0 else math.inf
    axial_gap = half_height - abs(z)
    if outer_gap >= 0.0 and inner_gap >= 0.0 and axial_gap >= 0.0:
        # inside: onto the nearest face
        if axial_gap <= outer_gap and axial_gap <= inner_gap:
            return x, y, math.copysign(half_height, z)
        if outer_gap <= inner_gap:
            return radius * ux, radius * uy, z
        return inner * ux, inner * uy, z
    # outside: clamp into the solid's (r, z) rectangle
    r = min(max(d, inner), radius)
    zc = min(max(z, -half_height), half_height)
    return r * ux, r * uy, zc
