"""Gravity: the element's weight, shared equally by its markers, so it acts at the centroid."""

from __future__ import annotations

import numpy as np

from packbed.plugin.force import Force
from packbed.plugin import hookimpl
from packbed.config.schema import Param


class Gravity(Force):
    name = "gravity"
    params = {"magnitude": Param(float, 1.0, gt=0, help="|G| in units of the element weight")}
    uniform = True

    def total(self) -> np.ndarray:
        return np.array([0.0, 0.0, -self.values["magnitude"]])


@hookimpl
def packbed_register_forces(registry):
    registry.add(Gravity)
