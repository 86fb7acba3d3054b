"""Cell-list queries on the frozen bed: a contact or point test sees only neighbours.

The grid is a dense ``(nx, ny, nz)`` array of list heads with a ``next`` link per
element (classic linked cells). Cells are twice a typical bounding radius wide
(the kinds' own shapes); every query pads its box by ``reach``, the largest
bounding radius any element has, so an element reaching into the box has its
centre in a cell the box touches. Without drawn shapes the two are the same
(cells twice the largest radius, the point's cell and the 26 around it); with
a size spread (drawn diameters of 1:5) a small element's query reads the cells
near it, not 27 cells each twice as wide as the largest element.
"""

from __future__ import annotations

import math

from packbed.kernels._jit import jit


@jit
def _cell_range(lo, hi, origin, size, n):
    a = int(math.floor((lo - origin) / size))
    b = int(math.floor((hi - origin) / size))
    if a < 0:
        a = 0
    if b > n - 1:
        b = n - 1
    return a, b


@jit
def gather_box(lo_x, lo_y, lo_z, hi_x, hi_y, hi_z, head, nxt, origin, size, out):
    """Indices of elements whose centre lies in a cell touching the box; returns the count."""
    ax, bx = _cell_range(lo_x, hi_x, origin[0], size, head.shape[0])
    ay, by = _cell_range(lo_y, hi_y, origin[1], size, head.shape[1])
    az, bz = _cell_range(lo_z, hi_z, origin[2], size, head.shape[2])
    count = 0
    for ix in range(ax, bx + 1):
        for iy in range(ay, by + 1):
            for iz in range(az, bz + 1):
                j = head[ix, iy, iz]
                while j >= 0:
                    if count < out.shape[0]:
                        out[count] = j
                    count += 1
                    j = nxt[j]
    return count


@jit
def gather_near(x, y, z, reach, skin, pad, centres, brad, head, nxt, origin, size, scratch, out):
    """Elements whose bounding sphere comes within ``reach + skin`` of (x, y, z)'s sphere of radius ``reach``.

    ``pad`` bounds every element's bounding radius (the grid's ``reach``). ``scratch`` holds box
    candidates; ``out`` the kept ones. Returns the count kept.
    """
    box = reach + skin + pad
    found = gather_box(x - box, y - box, z - box, x + box, y + box, z + box, head, nxt, origin, size, scratch)
    if found > scratch.shape[0]:
        return -found
    kept = 0
    for k in range(found):
        j = scratch[k]
        dx = x - centres[j, 0]
        dy = y - centres[j, 1]
        dz = z - centres[j, 2]
        limit = reach + brad[j] + skin
        if dx * dx + dy * dy + dz * dz < limit * limit:
            out[kept] = j
            kept += 1
    return kept
