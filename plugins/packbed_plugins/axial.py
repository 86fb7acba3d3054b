"""Axial porosity profile: Monte Carlo void fraction of horizontal slices against height.

Shows what the global values average away: the ordered layer on the flat
base, the bulk, and the loose top where the porosity climbs to 1. Each
slice is the full column cross-section; its standard error is the binomial
``sqrt(p (1 - p) / n)`` of its ``points_per_slice`` random points.
"""

from __future__ import annotations

import math

import numpy as np

from packbed.plugin.analyser import Analyser, AnalysisContext
from packbed.plugin import hookimpl
from packbed.config.schema import Param
from packbed.solids.sampling import cylinder_sampler
from packbed_plugins.radial import DECIMALS, salt, void_counts


class Axial(Analyser):
    name = "axial"
    params = {
        "thickness": Param(float, 0.1, gt=0, help="slice thickness, in Dp"),
        "points_per_slice": Param(int, 20_000, ge=100, help="random points per slice"),
        "z_min": Param(float, 0.0, ge=0, help="bottom of the lowest slice, in Dp"),
        "z_max": Param(float, None, gt=0, optional=True,
                       help="top of the highest slice (default: the highest point any element can reach)"),
    }

    def analyse(self, context: AnalysisContext) -> dict:
        v = self.values
        g = context.geometry
        if v["z_max"] is not None:
            z_top = v["z_max"]
        elif g.n:
            # centre + bounding radius bounds every element's top; the last slices then read 1
            z_top = float(np.max(g.centres[: g.n, 2] + g.brad[: g.n]))
        else:
            z_top = 0.0
        if not z_top > v["z_min"]:
            return {"porosity": None, "error": f"empty range: z from {v['z_min']:g} to {z_top:g}"}
        n_slices = math.ceil((z_top - v["z_min"]) / v["thickness"] - 1e-9)
        z_lo = v["z_min"] + v["thickness"] * np.arange(n_slices)
        z_hi = z_lo + v["thickness"]
        samplers = [cylinder_sampler(g.column_radius, lo, hi) for lo, hi in zip(z_lo, z_hi)]
        n = np.full(n_slices, v["points_per_slice"], dtype=np.int64)
        p = void_counts(g, samplers, n, context.rng(salt(self.name))) / n
        return {
            "z": np.round(0.5 * (z_lo + z_hi), DECIMALS).tolist(),
            "z_lo": np.round(z_lo, DECIMALS).tolist(),
            "z_hi": np.round(z_hi, DECIMALS).tolist(),
            "porosity": p.tolist(),
            "stderr": np.sqrt(p * (1.0 - p) / n).tolist(),
            "points": n.tolist(),
        }


@hookimpl
def packbed_register_analysers(registry):
    registry.add(Axial)
