"""The placeholder surface kernel of shapes that have none (the exact contact model refuses them)."""

from __future__ import annotations

from numba import njit

from packbed.kernels.api import SURFACE_SIGNATURE


@njit(SURFACE_SIGNATURE, cache=True, nogil=True)
def no_surface(x, y, z, params):
    return x, y, z
