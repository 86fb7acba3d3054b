"""Free fall: while no contact is possible the force is constant, so the element jumps instead of stepping.

:func:`markers_clear` tells whether every marker is clear of the container;
:func:`free_path` how far the element can translate before any marker may
touch an obstacle; :func:`free_fall_travel` the jump a settle loop takes
(a whole number of nominal steps for the fixed step, the exact path for the
adaptive one).
"""

from __future__ import annotations

import math

import numpy as np

from packbed.kernels._jit import jit, jit_inline
from packbed.kernels.grid import gather_box


@jit
def ray_sphere(px, py, pz, ux, uy, uz, cx, cy, cz, radius):
    """Distance along unit u from p to the sphere's surface (0 if inside, inf if missed)."""
    wx, wy, wz = px - cx, py - cy, pz - cz
    c = wx * wx + wy * wy + wz * wz - radius * radius
    if c <= 0.0:
        return 0.0
    b = wx * ux + wy * uy + wz * uz
    if b >= 0.0:
        return np.inf
    disc = b * b - c
    if disc < 0.0:
        return np.inf
    return -b - math.sqrt(disc)


@jit
def free_path(c, R, markers, ux, uy, uz, cfg, bed, scratch):
    """How far the element can translate along unit u before any marker may touch an obstacle.

    Exact for the container; for frozen elements it uses their bounding spheres,
    so the answer never passes a contact. Capped at ``cfg.lookahead``.
    """
    column_radius, lookahead, reach = cfg.column_radius, cfg.lookahead, cfg.bounding_radius
    centres, brad, head, nxt, origin, size = bed.centres, bed.brad, bed.head, bed.nxt, bed.origin, bed.cell
    ex, ey, ez = c[0] + lookahead * ux, c[1] + lookahead * uy, c[2] + lookahead * uz
    pad = reach + bed.reach
    found = gather_box(
        min(c[0], ex) - pad, min(c[1], ey) - pad, min(c[2], ez) - pad,
        max(c[0], ex) + pad, max(c[1], ey) + pad, max(c[2], ez) + pad,
        head, nxt, origin, size, scratch,
    )
    if found > scratch.shape[0]:
        return 0.0
    best = lookahead
    horizontal = ux * ux + uy * uy
    # coarse first: the element's bounding sphere against theirs, the base and the wall
    if uz < 0.0:
        best = min(best, (c[2] - reach) / (-uz))
    if horizontal > 0.0:
        b = c[0] * ux + c[1] * uy
        cc = c[0] * c[0] + c[1] * c[1] - (column_radius - reach) ** 2
        best = min(best, (-b + math.sqrt(max(b * b - horizontal * cc, 0.0))) / horizontal)
    for k in range(found):
        j = scratch[k]
        best = min(best, ray_sphere(c[0], c[1], c[2], ux, uy, uz, centres[j, 0], centres[j, 1], centres[j, 2], reach + brad[j]))
    if best > 0.0:
        return best
    # the spheres touch: per marker, which gets the last stretch before a marker can touch
    best = lookahead
    for i in range(markers.shape[0]):
        mx, my, mz = markers[i, 0], markers[i, 1], markers[i, 2]
        px = c[0] + R[0, 0] * mx + R[0, 1] * my + R[0, 2] * mz
        py = c[1] + R[1, 0] * mx + R[1, 1] * my + R[1, 2] * mz
        pz = c[2] + R[2, 0] * mx + R[2, 1] * my + R[2, 2] * mz
        if uz < 0.0:
            t = pz / (-uz)
            if t < best:
                best = t
        if horizontal > 0.0:
            b = px * ux + py * uy
            cc = px * px + py * py - column_radius * column_radius
            t = (-b + math.sqrt(max(b * b - horizontal * cc, 0.0))) / horizontal
            if t < best:
                best = t
        for k in range(found):
            j = scratch[k]
            t = ray_sphere(px, py, pz, ux, uy, uz, centres[j, 0], centres[j, 1], centres[j, 2], brad[j])
            if t < best:
                best = t
        if best <= 0.0:
            return 0.0
    return best


@jit_inline
def markers_clear(c, R, markers, column_radius):
    """True if no marker lies on or below the base or on or beyond the wall."""
    for i in range(markers.shape[0]):
        lx, ly, lz = markers[i, 0], markers[i, 1], markers[i, 2]
        px = c[0] + R[0, 0] * lx + R[0, 1] * ly + R[0, 2] * lz
        py = c[1] + R[1, 0] * lx + R[1, 1] * ly + R[1, 2] * lz
        pz = c[2] + R[2, 0] * lx + R[2, 1] * ly + R[2, 2] * lz
        if pz <= 0.0 or px * px + py * py >= column_radius * column_radius:
            return False
    return True


@jit_inline
def free_fall_travel(c, R, markers, dirx, diry, dirz, nominal, cfg, bed, scratch):
    """How far to jump along the unit force direction: the free path (adaptive step) or its whole
    number of nominal steps of length ``nominal`` (fixed step); 0 when not even one step is free."""
    path = free_path(c, R, markers, dirx, diry, dirz, cfg, bed, scratch)
    if cfg.adaptive:
        travel = path
    else:
        travel = math.floor(path / nominal) * nominal
    if travel >= nominal:
        return travel
    return 0.0
