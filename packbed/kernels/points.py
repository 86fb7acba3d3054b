"""Point queries against the frozen bed: how deep a point lies inside any element.

Serves the Monte Carlo porosity analysers (a point is void when its depth is
0) and the overlap analyser (depth of an element's surface points in the
others). The 27 cells around a point hold every element that can contain it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from packbed.kernels._jit import JIT_OPTIONS


@njit(parallel=True, **JIT_OPTIONS)
def point_depths(points, exclude, kernels, kinds, params, centres, rots, brad, head, nxt, origin, size, out):
    """``out[i]`` = deepest penetration of ``points[i]`` into any element but ``exclude`` (0 if in none)."""
    nx, ny, nz = head.shape[0], head.shape[1], head.shape[2]
    for i in prange(points.shape[0]):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        cx = int(math.floor((px - origin[0]) / size))
        cy = int(math.floor((py - origin[1]) / size))
        cz = int(math.floor((pz - origin[2]) / size))
        best = 0.0
        for ix in range(max(cx - 1, 0), min(cx + 2, nx)):
            for iy in range(max(cy - 1, 0), min(cy + 2, ny)):
                for iz in range(max(cz - 1, 0), min(cz + 2, nz)):
                    j = head[ix, iy, iz]
                    while j >= 0:
                        if j != exclude:
                            wx, wy, wz = px - centres[j, 0], py - centres[j, 1], pz - centres[j, 2]
                            if wx * wx + wy * wy + wz * wz < brad[j] * brad[j]:
                                lx = rots[j, 0, 0] * wx + rots[j, 1, 0] * wy + rots[j, 2, 0] * wz
                                ly = rots[j, 0, 1] * wx + rots[j, 1, 1] * wy + rots[j, 2, 1] * wz
                                lz = rots[j, 0, 2] * wx + rots[j, 1, 2] * wy + rots[j, 2, 2] * wz
                                depth, a, b, c = kernels[kinds[j]](lx, ly, lz, params[j])
                                if depth > best:
                                    best = depth
                        j = nxt[j]
        out[i] = best


def depths(geometry, points: np.ndarray, exclude: int = -1) -> np.ndarray:
    """Depth of each point inside the bed of ``geometry`` (a :class:`packbed.geometry.BedGeometry`)."""
    g = geometry
    points = np.ascontiguousarray(points, dtype=np.float64)
    out = np.empty(len(points))
    point_depths(
        points, exclude, g.kernels, g.kinds, g.params, g.centres, g.rots, g.brad, g.head, g.next, g.origin, g.cell, out
    )
    return out
