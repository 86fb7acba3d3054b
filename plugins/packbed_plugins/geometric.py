"""Geometric global porosity from element centres: eps(h) = 1 - N(h) V_p / (pi Rc^2 h) (SPEC section 5)."""

from __future__ import annotations

import math

import numpy as np

from packbed.analyser import Analyser, AnalysisContext
from packbed.plugin import hookimpl
from packbed.schema import Param


class Geometric(Analyser):
    name = "geometric"
    params = {
        "h_min": Param(float, 1.0, gt=0, help="lowest plane height of the curve, in Dp"),
        "h_step": Param(float, 0.1, gt=0, help="spacing of the plane heights"),
        "h_report": Param(float, None, gt=0, optional=True, help="plane of the reported value (default: the fill height)"),
    }

    def analyse(self, context: AnalysisContext) -> dict:
        bed, g = context.bed, context.geometry
        area = math.pi * g.column_radius**2
        order = np.argsort(bed.centres[:, 2])
        z_sorted = bed.centres[order, 2]
        cumulative_volume = np.concatenate([[0.0], np.cumsum(g.volumes[order])])
        top = min(context.bed_height, context.fill_height) if context.fill_height else context.bed_height
        heights = np.arange(self.values["h_min"], max(top, self.values["h_min"]) + 1e-9, self.values["h_step"])
        below = np.searchsorted(z_sorted, heights, side="right")
        curve = 1.0 - cumulative_volume[below] / (area * heights)
        h_report = self.values["h_report"] or top
        n_report = int(np.searchsorted(z_sorted, h_report, side="right"))
        porosity = 1.0 - cumulative_volume[n_report] / (area * h_report)
        return {
            "porosity": float(porosity),
            "h": float(h_report),
            "elements_below": n_report,
            "curve": {"h": heights.tolist(), "porosity": curve.tolist()},
        }

    def summary(self, result: dict) -> list:
        return [(f"geometric eps(h={result['h']:.3g})", result["porosity"], None)]


@hookimpl
def packbed_register_analysers(registry):
    registry.add(Geometric)
