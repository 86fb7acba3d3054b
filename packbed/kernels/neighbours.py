"""The moving element's neighbour list (Verlet): frozen elements within its reach plus a skin.

:func:`rebuild_neighbours` rebuilds the list from the cell grid once
:func:`neighbours_stale` says the centre has moved a skin since the last
build (or the list was invalidated, after a free-fall jump); :func:`active_neighbours` keeps those whose bounding
sphere meets the mover's now. Buffers grow when a list outgrows them.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from packbed.kernels._jit import jit, jit_inline
from packbed.kernels.grid import gather_near

INITIAL_SIZE = 256


class NeighbourList(NamedTuple):
    """``near[:count[0]]``: the Verlet list (``count[0] < 0``: build it next time), built at ``centre``;
    ``active``: the listed elements touching the mover's bounding sphere now; ``scratch``, ``reached``,
    ``reached_slot``: work space of the same size (grid candidates; per patch, the active neighbours
    it reaches and their slots in ``active``)."""

    near: np.ndarray
    active: np.ndarray
    scratch: np.ndarray
    reached: np.ndarray
    reached_slot: np.ndarray
    centre: np.ndarray
    count: np.ndarray


@jit
def new_neighbour_list(size):
    count = np.full(1, -1, dtype=np.int64)
    return NeighbourList(np.empty(size, dtype=np.int64), np.empty(size, dtype=np.int64),
                         np.empty(size, dtype=np.int64), np.empty(size, dtype=np.int64),
                         np.empty(size, dtype=np.int64), np.empty(3), count)


@jit_inline
def invalidate(neighbours):
    neighbours.count[0] = -1


@jit_inline
def neighbours_stale(c, skin, neighbours):
    """True if the list is invalid or the centre has moved ``skin`` since it was built."""
    centre = neighbours.centre
    return neighbours.count[0] < 0 or (
        (c[0] - centre[0]) ** 2 + (c[1] - centre[1]) ** 2 + (c[2] - centre[2]) ** 2 >= skin * skin
    )


@jit
def rebuild_neighbours(c, radius, skin, bed, neighbours):
    """The list for a mover of bounding radius ``radius`` at ``c`` (``neighbours``, or a larger one if
    it overflowed): every element whose bounding sphere comes within ``2 * skin`` of the mover's, so it
    stays complete until the centre has moved ``skin``."""
    while True:
        n_near = gather_near(c[0], c[1], c[2], radius, 2.0 * skin, bed.reach, bed.centres, bed.brad, bed.head, bed.nxt,
                             bed.origin, bed.cell, neighbours.scratch, neighbours.near)
        if n_near >= 0:
            break
        neighbours = new_neighbour_list(-2 * n_near)
    neighbours.count[0] = n_near
    neighbours.centre[0], neighbours.centre[1], neighbours.centre[2] = c[0], c[1], c[2]
    return neighbours


@jit
def refresh_neighbours(c, radius, skin, bed, neighbours):
    """:func:`rebuild_neighbours` if :func:`neighbours_stale`; returns (list, rebuilt)."""
    if neighbours_stale(c, skin, neighbours):
        return rebuild_neighbours(c, radius, skin, bed, neighbours), True
    return neighbours, False


@jit_inline
def active_neighbours(c, radius, bed, neighbours):
    """Fill ``neighbours.active`` with the listed elements whose bounding sphere meets the mover's; the count."""
    centres, brad, near, active = bed.centres, bed.brad, neighbours.near, neighbours.active
    n_active = 0
    for m in range(neighbours.count[0]):
        j = near[m]
        dx, dy, dz = c[0] - centres[j, 0], c[1] - centres[j, 1], c[2] - centres[j, 2]
        limit = radius + brad[j]
        if dx * dx + dy * dy + dz * dz < limit * limit:
            active[n_active] = j
            n_active += 1
    return n_active
