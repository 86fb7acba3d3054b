"""The placeholder surface kernel of shapes that have none (the exact contact model refuses them)."""

from __future__ import annotations

from packbed.kernels._jit import kernel
from packbed.kernels.api import SURFACE_SIGNATURE


@kernel(SURFACE_SIGNATURE)
def no_surface(x, y, z, params):
    return x, y, z
