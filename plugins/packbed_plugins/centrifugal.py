"""The artificial centrifugal force of dense filling (SPEC section 2).

Each marker is pushed horizontally away from the column axis with F_CF/M,
whatever its distance from the axis: not a real centrifugal force, a press
toward the wall and the bed. Being non-uniform it is a field kernel, so a
stage that does not name it runs none of this code.
"""

from __future__ import annotations

import math

import numpy as np
from packbed.plugin.force import Force
from packbed.plugin import FIELD_FORCE_SIGNATURE, hookimpl, kernel
from packbed.config.schema import Param


@kernel(FIELD_FORCE_SIGNATURE)
def centrifugal_field(x, y, z, params):
    r = math.sqrt(x * x + y * y)
    if r == 0.0:
        return 0.0, 0.0, 0.0
    scale = params[0] / r
    return scale * x, scale * y, 0.0


class Centrifugal(Force):
    name = "centrifugal"
    params = {"magnitude": Param(float, 1.0, ge=0, help="F_CF in units of the element weight")}
    uniform = False
    field_kernel = centrifugal_field

    def kernel_params(self) -> np.ndarray:
        return np.array([self.values["magnitude"]])


@hookimpl
def packbed_register_forces(registry):
    registry.add(Centrifugal)
