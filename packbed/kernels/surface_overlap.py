"""The deepest point of an element's dense surface grid inside its neighbours, without testing every point.

The overlap analyser's answer is the largest depth, over every point of an
element's surface grid (750,000 points in the study) and every neighbour, of
that point inside the neighbour. Almost all of those points lie far from any
neighbour. This kernel finds the same maximum, point for point the same
depths, by branch and bound:

* the grid is cut into patches (the points of one small cube of the local
  frame), each with a centre and the radius ``rho`` that holds its points,
  and each coarse patch (about 512 points) into fine ones (about 32);
* a patch can reach no deeper into neighbour j than ``depth_j(centre) + rho``:
  a point at depth d inside j has the ball of radius d around it inside j
  (depth is the distance to the nearest face, PENETRATION_SIGNATURE), so
  moving ``rho`` changes the depth by at most ``rho``, and outside j a kernel
  that returns minus the distance (with its unit gradient) keeps the bound;
  a kernel that returns -1 with a zero normal there gives only ``rho``, and a
  patch whose ball misses j's bounding sphere is skipped outright;
* coarse patches are opened in decreasing order of that bound until the next
  bound cannot beat the deepest point found; in an opened one, each fine
  patch whose own bound still beats it has every point tested with the
  arithmetic of :func:`packbed.kernels.points.element_depth`, which the
  dense loop uses (the tests hold the two to the same maxima).

A shape whose depth inside is not the distance to its nearest face (a
scaled or approximate depth) breaks the bound; the analyser's ``search:
dense`` does not rely on it.

The maximum is that of the dense grid, not an estimate of it: every point that
could hold it is tested with the same arithmetic.
"""

from __future__ import annotations

import math

import numpy as np

from packbed.kernels._jit import jit
from packbed.kernels.layout import element_params

#: Points per patch the layout aims at, coarse and fine: a coarse patch's bound rules out most of the
#: surface at the cost of one depth per neighbour; inside a coarse patch that it cannot rule out, the
#: fine patches' tighter bounds (a smaller radius) rule out most of the rest before any point is tested.
COARSE_POINTS = 512
FINE_POINTS = 32


def _cells(points: np.ndarray, low: np.ndarray, side: float) -> np.ndarray:
    cell = np.floor((points - low) / side).astype(np.int64)
    dims = cell.max(axis=0) + 1
    return (cell[:, 0] * dims[1] + cell[:, 1]) * dims[2] + cell[:, 2]


def _balls(points: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centroid and enclosing radius of each run ``start[i]:start[i + 1]`` of ``points``."""
    counts = np.diff(start)
    centre = np.add.reduceat(points, start[:-1], axis=0) / counts[:, None]
    owner = np.repeat(np.arange(len(counts)), counts)
    radius = np.zeros(len(counts))
    np.maximum.at(radius, owner, np.linalg.norm(points - centre[owner], axis=1))
    # round-off in the centre must not shrink the ball below its farthest point
    return np.ascontiguousarray(centre), np.ascontiguousarray(radius * (1.0 + 1e-12) + 1e-15)


class PatchedGrid:
    """A surface grid in its local frame, its points ordered fine patch by fine patch, coarse patch by coarse."""

    def __init__(self, points: np.ndarray, area: float | None = None):
        points = np.ascontiguousarray(points, dtype=np.float64)
        low = points.min(axis=0)
        extent = float((points.max(axis=0) - low).max()) or 1.0
        if area is None or not area > 0:
            area = extent**2  # only the patch sizes follow from it, never the result

        def side(count: int) -> float:  # a flat patch of side L holds about L^2 / spacing^2 points
            return min(math.sqrt(count * area / len(points)), extent) * 1.0000001

        coarse = _cells(points, low, side(COARSE_POINTS))
        fine = _cells(points, low, side(FINE_POINTS))
        order = np.lexsort((fine, coarse))
        coarse, fine = coarse[order], fine[order]
        self.points = np.ascontiguousarray(points[order])
        new_fine = np.r_[True, (fine[1:] != fine[:-1]) | (coarse[1:] != coarse[:-1])]
        fine_start = np.flatnonzero(new_fine)
        #: points of fine patch f: ``start[f]:start[f + 1]``
        self.start = np.ascontiguousarray(np.r_[fine_start, len(points)], dtype=np.int64)
        self.centre, self.radius = _balls(self.points, self.start)
        coarse_of_fine = coarse[fine_start]
        first = np.flatnonzero(np.r_[True, coarse_of_fine[1:] != coarse_of_fine[:-1]])
        #: fine patches of coarse patch q: ``fine_start[q]:fine_start[q + 1]``
        self.fine_start = np.ascontiguousarray(np.r_[first, len(fine_start)], dtype=np.int64)
        self.coarse_centre, self.coarse_radius = _balls(self.points, np.r_[self.start[self.fine_start[:-1]], len(points)])

    @property
    def patches(self) -> int:
        return len(self.coarse_centre)


@jit(inline=True)
def _bound(cx, cy, cz, rho, jx, jy, jz, reach, r, kernel, params):
    """How deep any point within ``rho`` of world point (cx, cy, cz) can lie inside the element at (jx, jy, jz),
    turned by ``r``, bounding radius ``reach``, depth ``kernel(..., params)`` (<= 0: not at all)."""
    wx, wy, wz = cx - jx, cy - jy, cz - jz
    gap = math.sqrt(wx * wx + wy * wy + wz * wz) - reach
    if gap >= 0.0:
        return rho - gap  # the centre is at least ``gap`` from the element: outside its bounding sphere
    lx = r[0, 0] * wx + r[1, 0] * wy + r[2, 0] * wz
    ly = r[0, 1] * wx + r[1, 1] * wy + r[2, 1] * wz
    lz = r[0, 2] * wx + r[1, 2] * wy + r[2, 2] * wz
    depth, nx, ny, nz = kernel(lx, ly, lz, params)
    if depth > 0.0 or nx * nx + ny * ny + nz * nz > 0.5:
        return depth + rho  # inside, or outside by minus the distance
    return rho  # outside, distance unknown (the -1 a kernel may return)


@jit(inline=True)
def _placed(local, i, rot, centre):
    ax, ay, az = local[i, 0], local[i, 1], local[i, 2]
    return (rot[0, 0] * ax + rot[0, 1] * ay + rot[0, 2] * az + centre[0],
            rot[1, 0] * ax + rot[1, 1] * ay + rot[1, 2] * az + centre[1],
            rot[2, 0] * ax + rot[2, 1] * ay + rot[2, 2] * az + centre[2])


@jit
def deepest_surface_point(points, start, centre_f, radius_f, fine_start, centre_c, radius_c, rot, centre,
                          neighbours, kernels, bed):
    """Largest depth (>= 0) of the grid ``points`` (placed by ``rot``, ``centre``) in any of ``neighbours``
    (elements of ``bed``, a layout.Solids), and the number of points tested."""
    n_patch = centre_c.shape[0]
    n_near = neighbours.shape[0]
    world = np.empty((n_patch, 3))
    for q in range(n_patch):
        world[q, 0], world[q, 1], world[q, 2] = _placed(centre_c, q, rot, centre)
    bound = np.empty(n_patch * n_near)
    which = np.empty(n_patch * n_near, dtype=np.int64)
    m = 0
    for k in range(n_near):
        j = neighbours[k]
        kernel, params, r = kernels[bed.kinds[j]], element_params(bed, j), bed.rots[j]
        jx, jy, jz, reach = bed.centres[j, 0], bed.centres[j, 1], bed.centres[j, 2], bed.brad[j]
        for q in range(n_patch):
            b = _bound(world[q, 0], world[q, 1], world[q, 2], radius_c[q], jx, jy, jz, reach, r, kernel, params)
            if b > 0.0:
                bound[m] = b
                which[m] = q * n_near + k
                m += 1
    order = np.argsort(-bound[:m])
    best = 0.0
    tested = 0
    for t in range(m):
        slot = order[t]
        if bound[slot] <= best:
            break
        q = which[slot] // n_near
        j = neighbours[which[slot] % n_near]
        # what element_depth reads of j, read once for the patch's points (the same arithmetic follows)
        kernel, params, r = kernels[bed.kinds[j]], element_params(bed, j), bed.rots[j]
        jx, jy, jz, reach = bed.centres[j, 0], bed.centres[j, 1], bed.centres[j, 2], bed.brad[j]
        for f in range(fine_start[q], fine_start[q + 1]):
            cx, cy, cz = _placed(centre_f, f, rot, centre)
            if _bound(cx, cy, cz, radius_f[f], jx, jy, jz, reach, r, kernel, params) <= best:
                continue
            for i in range(start[f], start[f + 1]):
                px, py, pz = _placed(points, i, rot, centre)
                wx, wy, wz = px - jx, py - jy, pz - jz
                if wx * wx + wy * wy + wz * wz >= reach * reach:
                    continue  # element_depth's -1: outside j's bounding sphere
                lx = r[0, 0] * wx + r[1, 0] * wy + r[2, 0] * wz
                ly = r[0, 1] * wx + r[1, 1] * wy + r[2, 1] * wz
                lz = r[0, 2] * wx + r[1, 2] * wy + r[2, 2] * wz
                depth, nx, ny, nz = kernel(lx, ly, lz, params)
                best = max(best, depth)
            tested += start[f + 1] - start[f]
    return best, tested
