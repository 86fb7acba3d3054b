"""Distribution of element centres: a top view of the bed, and how far the centres sit from the wall (SPEC section 5).

Dense beds order into layers along the wall; the top view shows them as
rings, and the radial histogram of centres as peaks near the wall.
"""

from __future__ import annotations

import math

import numpy as np

from packbed.plugin.analyser import Analyser, AnalysisContext
from packbed.plugin import hookimpl
from packbed.config.schema import Param
from packbed_plugins.radial import DECIMALS


class Centres(Analyser):
    name = "centres"
    params = {
        "z_min": Param(float, None, optional=True, help="lowest centre height kept, in Dp (default: all)"),
        "z_max": Param(float, None, optional=True, help="highest centre height kept, in Dp (default: all)"),
        "bin_width": Param(float, 0.05, gt=0, help="bin width of the radial histogram, in Dp"),
    }

    def analyse(self, context: AnalysisContext) -> dict:
        v = self.values
        centres = np.asarray(context.bed.centres, dtype=float)
        kinds = np.asarray(context.bed.kinds, dtype=int)
        rc = context.geometry.column_radius
        z_lo = 0.0 if v["z_min"] is None else v["z_min"]
        z_hi = context.bed_height if v["z_max"] is None else v["z_max"]
        keep = (centres[:, 2] >= z_lo) & (centres[:, 2] <= z_hi)
        xyz = centres[keep]
        xi = rc - np.hypot(xyz[:, 0], xyz[:, 1])
        n_bins = max(1, math.ceil(rc / v["bin_width"] - 1e-9))
        edges = np.minimum(v["bin_width"] * np.arange(n_bins + 1), rc)
        counts, _ = np.histogram(np.clip(xi, 0.0, rc), bins=edges)
        # a uniform scatter of centres gives a flat number density; ring areas shrink toward the axis
        r_out, r_in = rc - edges[:-1], rc - edges[1:]
        volume = math.pi * (r_out**2 - r_in**2) * max(z_hi - z_lo, 0.0)
        density = np.divide(counts, volume, out=np.full(n_bins, np.nan), where=volume > 0)
        return {
            "x": xyz[:, 0].tolist(),
            "y": xyz[:, 1].tolist(),
            "z": xyz[:, 2].tolist(),
            "kind": kinds[keep].tolist(),
            "column_radius": rc,
            "z_min": z_lo,
            "z_max": z_hi,
            "elements": int(keep.sum()),
            "radial": {
                "xi_lo": np.round(edges[:-1], DECIMALS).tolist(),
                "xi_hi": np.round(edges[1:], DECIMALS).tolist(),
                "counts": counts.tolist(),
                "density": [None if math.isnan(d) else float(d) for d in density],
            },
        }


@hookimpl
def packbed_register_analysers(registry):
    registry.add(Centres)
