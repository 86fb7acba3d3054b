"""The placeholder field force that pads kernel tuples; never evaluated (its count is zero)."""

from __future__ import annotations

from numba import njit

from packbed.kernels.api import FIELD_FORCE_SIGNATURE


@njit(FIELD_FORCE_SIGNATURE, cache=True, nogil=True)
def no_field(x, y, z, params):
    return 0.0, 0.0, 0.0
