"""The placeholder field forces that pad kernel tuples; never evaluated (beyond the stage's count)."""

from __future__ import annotations

from packbed.kernels._jit import kernel
from packbed.kernels.api import FIELD_FORCE_SIGNATURE, STATE_FIELD_FORCE_SIGNATURE


@kernel(FIELD_FORCE_SIGNATURE)
def no_field(x, y, z, params):
    return 0.0, 0.0, 0.0


@kernel(STATE_FIELD_FORCE_SIGNATURE)
def no_state_field(x, y, z, vx, vy, vz, qw, qx, qy, qz, t, params):
    return 0.0, 0.0, 0.0
