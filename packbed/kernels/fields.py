"""The placeholder field force that pads kernel tuples; never evaluated (its count is zero)."""

from __future__ import annotations

from packbed.plugin import FIELD_FORCE_SIGNATURE, kernel


@kernel(FIELD_FORCE_SIGNATURE)
def no_field(x, y, z, params):
    return 0.0, 0.0, 0.0
