"""Where elements touch: every pair (and element–wall, element–base) closer than a tolerance.

Works for any shape through the Shape contract only: each kind's surface
points (``Shape.markers``, a dense area-uniform layout), its penetration
kernel and, where the shape has one, its nearest-surface kernel. For a pair,
the surface points of each body are tested in the other; the signed depth of
a point in a body is the kernel's depth inside, and outside either the
kernel's minus-distance (built-in shapes) or, for a kernel that gives no
distance outside, the distance to the body's nearest surface point (surface
kernel). The deepest point is then climbed over its own surface (surface
kernel again) to the pair's closest approach, so the gap or overlap is found
between the points to well below their spacing.

A contact is reported by its signed gap (negative: overlap), its point (the
middle of the closest approach) and its unit normal, pointing from the first
body to the second (for the wall: radially outward; for the base: down).
For the wall and the base, an element's outermost (lowest) surface point is
climbed the same way from the best of its surface points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import prange

from packbed.kernels._jit import jit
from packbed.kernels.layout import element_params

#: ``other`` of a contact with the column wall and with the column base.
WALL = -1
BASE = -2

#: Surface points per element kind used to seed the search.
DEFAULT_POINTS = 4000

#: A climb stops when its step is below this (Dp).
CLIMB_TOL = 1e-6


@jit(inline=True)
def _signed(kernels, surfaces, has_surface, kind, params, centre, rot, px, py, pz):
    """Signed depth of world point p in the body (positive inside) and the body's outward normal there (world)."""
    wx, wy, wz = px - centre[0], py - centre[1], pz - centre[2]
    lx = rot[0, 0] * wx + rot[1, 0] * wy + rot[2, 0] * wz
    ly = rot[0, 1] * wx + rot[1, 1] * wy + rot[2, 1] * wz
    lz = rot[0, 2] * wx + rot[1, 2] * wy + rot[2, 2] * wz
    depth, nx, ny, nz = kernels[kind](lx, ly, lz, params)
    if depth <= 0.0 and nx == 0.0 and ny == 0.0 and nz == 0.0 and has_surface[kind]:
        # a kernel without an outside distance: measure it to the nearest surface point
        sx, sy, sz = surfaces[kind](lx, ly, lz, params)
        dx, dy, dz = lx - sx, ly - sy, lz - sz
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        if d > 0.0:
            depth, nx, ny, nz = -d, dx / d, dy / d, dz / d
    return (
        depth,
        rot[0, 0] * nx + rot[0, 1] * ny + rot[0, 2] * nz,
        rot[1, 0] * nx + rot[1, 1] * ny + rot[1, 2] * nz,
        rot[2, 0] * nx + rot[2, 1] * ny + rot[2, 2] * nz,
    )


@jit
def _one_way(s, t, points, counts, groups, kernels, surfaces, has_surface, bed, out):
    """Deepest point of body s's surface in body t: signed depth; ``out`` = point (world) and t's normal there.

    ``bed`` is a layout.Solids; ``points[groups[e]]`` are element e's surface points (local frame).
    """
    kinds, centres, rots = bed.kinds, bed.centres, bed.rots
    ks, kt = kinds[s], kinds[t]
    gs = groups[s]
    ps, pt = element_params(bed, s), element_params(bed, t)
    best = -1e300
    bl0, bl1, bl2 = 0.0, 0.0, 0.0
    for m in range(counts[gs]):
        lx, ly, lz = points[gs, m, 0], points[gs, m, 1], points[gs, m, 2]
        px = centres[s, 0] + rots[s, 0, 0] * lx + rots[s, 0, 1] * ly + rots[s, 0, 2] * lz
        py = centres[s, 1] + rots[s, 1, 0] * lx + rots[s, 1, 1] * ly + rots[s, 1, 2] * lz
        pz = centres[s, 2] + rots[s, 2, 0] * lx + rots[s, 2, 1] * ly + rots[s, 2, 2] * lz
        d = _signed(kernels, surfaces, has_surface, kt, pt, centres[t], rots[t], px, py, pz)[0]
        if d > best:
            best = d
            bl0, bl1, bl2 = lx, ly, lz
    lx, ly, lz = bl0, bl1, bl2
    px = centres[s, 0] + rots[s, 0, 0] * lx + rots[s, 0, 1] * ly + rots[s, 0, 2] * lz
    py = centres[s, 1] + rots[s, 1, 0] * lx + rots[s, 1, 1] * ly + rots[s, 1, 2] * lz
    pz = centres[s, 2] + rots[s, 2, 0] * lx + rots[s, 2, 1] * ly + rots[s, 2, 2] * lz
    depth, nx, ny, nz = _signed(kernels, surfaces, has_surface, kt, pt, centres[t], rots[t], px, py, pz)
    if has_surface[ks]:
        # climb over s's own surface towards t: step against t's normal, back onto s, keep what is deeper
        step = 0.05
        for _ in range(400):
            if step < CLIMB_TOL or (nx == 0.0 and ny == 0.0 and nz == 0.0):
                break
            ux = -(rots[s, 0, 0] * nx + rots[s, 1, 0] * ny + rots[s, 2, 0] * nz)
            uy = -(rots[s, 0, 1] * nx + rots[s, 1, 1] * ny + rots[s, 2, 1] * nz)
            uz = -(rots[s, 0, 2] * nx + rots[s, 1, 2] * ny + rots[s, 2, 2] * nz)
            sx, sy, sz = surfaces[ks](lx + step * ux, ly + step * uy, lz + step * uz, ps)
            qx = centres[s, 0] + rots[s, 0, 0] * sx + rots[s, 0, 1] * sy + rots[s, 0, 2] * sz
            qy = centres[s, 1] + rots[s, 1, 0] * sx + rots[s, 1, 1] * sy + rots[s, 1, 2] * sz
            qz = centres[s, 2] + rots[s, 2, 0] * sx + rots[s, 2, 1] * sy + rots[s, 2, 2] * sz
            d2, mx, my, mz = _signed(kernels, surfaces, has_surface, kt, pt, centres[t], rots[t], qx, qy, qz)
            if d2 > depth:
                lx, ly, lz, px, py, pz = sx, sy, sz, qx, qy, qz
                depth, nx, ny, nz = d2, mx, my, mz
            else:
                step *= 0.5
    out[0], out[1], out[2] = px, py, pz
    out[3], out[4], out[5] = nx, ny, nz
    return depth


@jit(parallel=True)
def _pair_contacts(pairs, points, counts, groups, kernels, surfaces, has_surface, bed, out):
    """``out[p]`` = (gap, point xyz, normal xyz from the first body to the second) for each pair."""
    for p in prange(pairs.shape[0]):
        i, j = pairs[p, 0], pairs[p, 1]
        a = np.empty(6)
        b = np.empty(6)
        d_ij = _one_way(i, j, points, counts, groups, kernels, surfaces, has_surface, bed, a)
        d_ji = _one_way(j, i, points, counts, groups, kernels, surfaces, has_surface, bed, b)
        # p lies on one body's surface, depth d (signed) in the other, whose outward normal there is m;
        # the other's surface point nearest p is p + d m, so the approach's middle is p + d m / 2
        if d_ij >= d_ji:
            depth = d_ij
            cx, cy, cz = a[0] + 0.5 * depth * a[3], a[1] + 0.5 * depth * a[4], a[2] + 0.5 * depth * a[5]
            nx, ny, nz = -a[3], -a[4], -a[5]  # j's outward normal points from j to i
        else:
            depth = d_ji
            cx, cy, cz = b[0] + 0.5 * depth * b[3], b[1] + 0.5 * depth * b[4], b[2] + 0.5 * depth * b[5]
            nx, ny, nz = b[3], b[4], b[5]  # i's outward normal points from i to j
        out[p, 0] = -depth
        out[p, 1], out[p, 2], out[p, 3] = cx, cy, cz
        out[p, 4], out[p, 5], out[p, 6] = nx, ny, nz


@jit
def _candidate_pairs(centres, brad, reach, n):
    """Pairs (i, j), i < j, whose bounding spheres come closer than ``reach``."""
    order = np.argsort(centres[:n, 2])
    top = 0.0
    for i in range(n):
        top = max(top, brad[i])
    cap = 16 * n + 16
    out = np.empty((cap, 2), dtype=np.int64)
    count = 0
    for a in range(n):
        i = order[a]
        for b in range(a + 1, n):
            j = order[b]
            dz = centres[j, 2] - centres[i, 2]
            if dz > 2.0 * top + reach:
                break
            dx, dy = centres[j, 0] - centres[i, 0], centres[j, 1] - centres[i, 1]
            r = brad[i] + brad[j] + reach
            if dx * dx + dy * dy + dz * dz < r * r:
                if count == cap:
                    grown = np.empty((2 * cap, 2), dtype=np.int64)
                    grown[:cap] = out
                    out = grown
                    cap *= 2
                out[count, 0], out[count, 1] = min(i, j), max(i, j)
                count += 1
    return out[:count]


@jit
def _push_out(surfaces, kind, params, centre, rot, lx, ly, lz, radial, best):
    """Climb surface point l (local) over the surface to larger radius (``radial``) or lower z; returns (value, l)."""
    step = 0.05
    for _ in range(400):
        if step < CLIMB_TOL:
            break
        px = centre[0] + rot[0, 0] * lx + rot[0, 1] * ly + rot[0, 2] * lz
        py = centre[1] + rot[1, 0] * lx + rot[1, 1] * ly + rot[1, 2] * lz
        if radial:
            r = math.sqrt(px * px + py * py)
            dx, dy, dz = (px / r, py / r, 0.0) if r > 0.0 else (1.0, 0.0, 0.0)
        else:
            dx, dy, dz = 0.0, 0.0, -1.0
        ux = rot[0, 0] * dx + rot[1, 0] * dy + rot[2, 0] * dz
        uy = rot[0, 1] * dx + rot[1, 1] * dy + rot[2, 1] * dz
        uz = rot[0, 2] * dx + rot[1, 2] * dy + rot[2, 2] * dz
        sx, sy, sz = surfaces[kind](lx + step * ux, ly + step * uy, lz + step * uz, params)
        qx = centre[0] + rot[0, 0] * sx + rot[0, 1] * sy + rot[0, 2] * sz
        qy = centre[1] + rot[1, 0] * sx + rot[1, 1] * sy + rot[1, 2] * sz
        qz = centre[2] + rot[2, 0] * sx + rot[2, 1] * sy + rot[2, 2] * sz
        value = math.sqrt(qx * qx + qy * qy) if radial else -qz
        if value > best:
            best, lx, ly, lz = value, sx, sy, sz
        else:
            step *= 0.5
    return best, lx, ly, lz


@jit(parallel=True)
def _extremes(points, counts, groups, surfaces, has_surface, bed, n, out):
    """Per element: (largest radius, its point xyz, lowest z, its point xyz) of its surface."""
    kinds, centres, rots = bed.kinds, bed.centres, bed.rots
    for e in prange(n):
        k = kinds[e]
        ge = groups[e]
        r_best, z_best = -1.0, 1e300
        r_m, z_m = 0, 0
        for m in range(counts[ge]):
            lx, ly, lz = points[ge, m, 0], points[ge, m, 1], points[ge, m, 2]
            px = centres[e, 0] + rots[e, 0, 0] * lx + rots[e, 0, 1] * ly + rots[e, 0, 2] * lz
            py = centres[e, 1] + rots[e, 1, 0] * lx + rots[e, 1, 1] * ly + rots[e, 1, 2] * lz
            pz = centres[e, 2] + rots[e, 2, 0] * lx + rots[e, 2, 1] * ly + rots[e, 2, 2] * lz
            r2 = px * px + py * py
            if r2 > r_best:
                r_best, r_m = r2, m
            if pz < z_best:
                z_best, z_m = pz, m
        for slot in range(2):
            m = r_m if slot == 0 else z_m
            lx, ly, lz = points[ge, m, 0], points[ge, m, 1], points[ge, m, 2]
            value = math.sqrt(r_best) if slot == 0 else -z_best
            if has_surface[k]:
                value, lx, ly, lz = _push_out(surfaces, k, element_params(bed, e), centres[e], rots[e], lx, ly, lz, slot == 0, value)
            out[e, 4 * slot] = value if slot == 0 else -value
            out[e, 4 * slot + 1] = centres[e, 0] + rots[e, 0, 0] * lx + rots[e, 0, 1] * ly + rots[e, 0, 2] * lz
            out[e, 4 * slot + 2] = centres[e, 1] + rots[e, 1, 0] * lx + rots[e, 1, 1] * ly + rots[e, 1, 2] * lz
            out[e, 4 * slot + 3] = centres[e, 2] + rots[e, 2, 0] * lx + rots[e, 2, 1] * ly + rots[e, 2, 2] * lz


@dataclass
class Contacts:
    """Contacts of a bed. ``other`` is an element index, :data:`WALL` or :data:`BASE`; ``gap`` < 0 is an overlap."""

    element: np.ndarray  # (C,) int64
    other: np.ndarray  # (C,) int64
    gap: np.ndarray  # (C,)
    point: np.ndarray  # (C, 3)
    normal: np.ndarray  # (C, 3), from element towards other
    tolerance: float
    points_per_kind: int

    def __len__(self) -> int:
        return len(self.element)

    def select(self, mask: np.ndarray) -> "Contacts":
        return Contacts(self.element[mask], self.other[mask], self.gap[mask], self.point[mask], self.normal[mask],
                        self.tolerance, self.points_per_kind)

    @property
    def between_elements(self) -> np.ndarray:
        return self.other >= 0


def surface_points(shapes, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Every shape's surface points, stacked ``(S, M, 3)`` with their counts (shapes may give fewer than asked)."""
    sets = [np.ascontiguousarray(shape.markers(count), dtype=np.float64) for shape in shapes]
    width = max(len(s) for s in sets)
    stacked = np.zeros((len(sets), width, 3))
    for k, s in enumerate(sets):
        stacked[k, : len(s)] = s
    return stacked, np.array([len(s) for s in sets], dtype=np.int64)


def find_contacts(geometry, tolerance: float, points: int = DEFAULT_POINTS, wall: bool = True,
                  base: bool = True) -> Contacts:
    """Every pair of elements of ``geometry`` (a BedGeometry), and element–wall/–base, with gap < ``tolerance``."""
    g = geometry
    n = g.n
    # one set of surface points per distinct shape: the kinds', then each drawn variant's
    distinct: dict[int, int] = {}
    group_shapes = []
    groups = np.zeros(n, dtype=np.int64)
    for e in range(n):
        shape = g.shape_of(e)
        if id(shape) not in distinct:
            distinct[id(shape)] = len(group_shapes)
            group_shapes.append(shape)
        groups[e] = distinct[id(shape)]
    stacked, counts = surface_points(group_shapes, points) if n else (np.zeros((1, 1, 3)), np.zeros(1, np.int64))
    has_surface = np.array([type(s).surface_kernel is not None for s in g.shapes]
                           + [False] * (len(g.surfaces) - len(g.shapes)), dtype=np.bool_)
    solids = g.solids()
    centres = np.ascontiguousarray(g.centres[:n])
    pairs = _candidate_pairs(centres, np.ascontiguousarray(g.brad[:n]), float(tolerance), n) if n > 1 \
        else np.zeros((0, 2), np.int64)
    found = np.zeros((len(pairs), 7))
    if len(pairs):
        _pair_contacts(pairs, stacked, counts, groups, g.kernels, g.surfaces, has_surface, solids, found)
    keep = found[:, 0] < tolerance
    element = [pairs[keep, 0]]
    other = [pairs[keep, 1]]
    gap = [found[keep, 0]]
    point = [found[keep, 1:4]]
    normal = [found[keep, 4:7]]
    if n and (wall or base):
        ext = np.zeros((n, 8))
        _extremes(stacked, counts, groups, g.surfaces, has_surface, solids, n, ext)
        rc = g.column_radius
        if wall:
            near = np.flatnonzero(rc - ext[:, 0] < tolerance)
            radial = ext[near, 1:3] / np.maximum(ext[near, 0:1], 1e-300)
            element.append(near)
            other.append(np.full(len(near), WALL, np.int64))
            gap.append(rc - ext[near, 0])
            # the middle of the approach: between the outermost point and the wall, on the same ray
            mid = 0.5 * (ext[near, 0] + rc)
            point.append(np.column_stack([radial * mid[:, None], ext[near, 3]]))
            normal.append(np.column_stack([radial, np.zeros(len(near))]))
        if base:
            near = np.flatnonzero(ext[:, 4] < tolerance)
            element.append(near)
            other.append(np.full(len(near), BASE, np.int64))
            gap.append(ext[near, 4].copy())
            point.append(np.column_stack([ext[near, 5:7], 0.5 * ext[near, 4]]))
            normal.append(np.tile([0.0, 0.0, -1.0], (len(near), 1)))
    return Contacts(
        np.concatenate(element).astype(np.int64), np.concatenate(other).astype(np.int64), np.concatenate(gap),
        np.concatenate(point).reshape(-1, 3), np.concatenate(normal).reshape(-1, 3), float(tolerance), int(points),
    )
