"""Point queries against the frozen bed: how deep a point lies inside any element.

Serves the Monte Carlo porosity analysers (a point is void when its depth is
0) and the overlap analyser (depth of an element's surface points in the
others). Queries use their own grid, finer than the settle grid and stored
cell by cell (CSR), so a point visits few elements and reads them from
contiguous memory: cells one largest bounding radius wide, so the 3x3x3
cells nearest a point hold every element that can contain it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from packbed.kernels._jit import jit
from packbed.kernels.layout import Solids, element_params


@jit(inline=True)
def element_depth(px, py, pz, j, kernels, bed):
    """Depth of world point (px, py, pz) inside element j of ``bed`` (a layout.Solids; <= 0 outside),
    its bounding sphere first; ``kernels[kind]`` are the shape kernels."""
    centres, rots, brad = bed.centres, bed.rots, bed.brad
    wx, wy, wz = px - centres[j, 0], py - centres[j, 1], pz - centres[j, 2]
    if wx * wx + wy * wy + wz * wz >= brad[j] * brad[j]:
        return -1.0
    lx = rots[j, 0, 0] * wx + rots[j, 1, 0] * wy + rots[j, 2, 0] * wz
    ly = rots[j, 0, 1] * wx + rots[j, 1, 1] * wy + rots[j, 2, 1] * wz
    lz = rots[j, 0, 2] * wx + rots[j, 1, 2] * wy + rots[j, 2, 2] * wz
    depth, a, b, c = kernels[bed.kinds[j]](lx, ly, lz, element_params(bed, j))
    return depth


@jit(parallel=True)
def point_depths(points, exclude, kernels, bed, index, cell_start, shape, origin, size, out):
    """``out[i]`` = deepest penetration of ``points[i]`` into any element of ``bed`` but ``exclude`` (0 if in none).

    ``bed``'s elements are sorted by cell: those of cell ``c`` are
    ``cell_start[c]:cell_start[c + 1]``, ``index`` maps them back to bed indices (for ``exclude``).
    """
    nx, ny, nz = shape[0], shape[1], shape[2]
    reach = size  # no bounding radius exceeds a cell
    for i in prange(points.shape[0]):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        x0 = int(math.floor((px - reach - origin[0]) / size))
        y0 = int(math.floor((py - reach - origin[1]) / size))
        z0 = int(math.floor((pz - reach - origin[2]) / size))
        best = 0.0
        # a point more than a cell above or below the grid (a sample window past the bed) meets no cell:
        # without this, base + z0 read past the row of cells, past the array for the last one
        z_lo, z_hi = max(z0, 0), min(z0 + 3, nz)
        if z_lo >= z_hi:
            out[i] = best
            continue
        for ix in range(max(x0, 0), min(x0 + 3, nx)):
            for iy in range(max(y0, 0), min(y0 + 3, ny)):
                base = (ix * ny + iy) * nz
                lo = cell_start[base + z_lo]
                hi = cell_start[base + z_hi]
                for j in range(lo, hi):  # the z-run of cells is contiguous
                    if index[j] != exclude:
                        best = max(best, element_depth(px, py, pz, j, kernels, bed))
        out[i] = best


class PointIndex:
    """The frozen elements sorted into a fine CSR cell grid, for point queries."""

    def __init__(self, geometry):
        g = geometry
        n = g.n
        self.n = n
        self.size = float(g.max_bounding_radius) * 1.0000001  # elements with drawn shapes may outgrow their kind
        centres = g.centres[:n]
        low = centres.min(axis=0) - self.size if n else np.zeros(3)
        high = centres.max(axis=0) + self.size if n else np.ones(3)
        self.origin = low
        self.shape = np.maximum(np.ceil((high - low) / self.size).astype(np.int64), 1)
        cell = np.floor((centres - low) / self.size).astype(np.int64)
        flat = (cell[:, 0] * self.shape[1] + cell[:, 1]) * self.shape[2] + cell[:, 2]
        order = np.argsort(flat, kind="stable")
        counts = np.bincount(flat, minlength=int(np.prod(self.shape)))
        self.cell_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self.index = order.astype(np.int64)
        sort = lambda array: np.ascontiguousarray(array[:n][order])  # noqa: E731
        self.kernels = g.kernels
        self.bed = Solids(sort(g.kinds), g.param_store.copy(), sort(g.param_start), sort(g.param_len),
                          sort(centres), sort(g.rots), sort(g.brad))


def point_index(geometry) -> PointIndex:
    """The geometry's point index, rebuilt only when elements were added since."""
    cached = getattr(geometry, "_point_index", None)
    if cached is None or cached.n != geometry.n:
        cached = PointIndex(geometry)
        geometry._point_index = cached
    return cached


def depths(geometry, points: np.ndarray, exclude: int = -1) -> np.ndarray:
    """Depth of each point inside the bed of ``geometry`` (a :class:`packbed.solids.geometry.BedGeometry`)."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    out = np.zeros(len(points))
    if geometry.n == 0 or len(points) == 0:
        return out
    p = point_index(geometry)
    point_depths(points, exclude, p.kernels, p.bed, p.index, p.cell_start, p.shape, p.origin, p.size, out)
    return out
