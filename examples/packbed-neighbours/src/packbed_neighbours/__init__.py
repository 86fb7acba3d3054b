"""Neighbours per element from the element centres: a third-party analyser for packbed.

Two elements are neighbours when their centres are closer than ``cutoff``
Dp: for equilateral cylinders (Dp = Hp = 1) a cutoff a little above 1 counts
the elements that touch or nearly touch, the centre-distance coordination
number of the packing literature, and costs a k-d tree query instead of a
contact search. Elements within ``top_margin`` Dp of the highest centre
lack neighbours above and are left out of the statistics.

What it declares (``outputs``) is all packbed needs to show it: the mean in
the run table, report.json and the sweep aggregate; the profile against
height as a plot and CSV in ``packbed report`` and as a mean with its
confidence band over a sweep's seeds; the count per element in a VTU export.
"""

from __future__ import annotations

import math

import numpy as np

from packbed.plugin import Analyser, AnalysisContext, Column, Curve, ElementField, Param, Scalar, hookimpl


class Neighbours(Analyser):
    name = "neighbours"
    params = {
        "cutoff": Param(float, 1.1, gt=0, help="centres closer than this (Dp) are neighbours"),
        "slice": Param(float, 0.5, gt=0, help="thickness of the slices of the height profile, in Dp"),
        "top_margin": Param(float, 1.0, ge=0, help="centres this close below the highest centre are left out"),
    }
    outputs = (
        Scalar("neighbours_mean", "mean", "mean neighbours per element", stderr="mean_stderr",
               where="centres closer than {cutoff:g} Dp", tags=("table",)),
        Curve("neighbours_height", x=Column("z", "profile.z", "height of the slice z", "Dp"),
              y=Column("neighbours", "profile.mean", "mean neighbours per element"), stderr="profile.stderr",
              title="Neighbours per element against height"),
        ElementField("neighbours", "per_element", label="centres closer than the cutoff"),
    )

    def analyse(self, context: AnalysisContext) -> dict:
        from scipy.spatial import cKDTree

        v = self.values
        centres = np.asarray(context.bed.centres, dtype=float)
        n = len(centres)
        pairs = cKDTree(centres).query_pairs(v["cutoff"], output_type="ndarray") if n else np.zeros((0, 2), int)
        per_element = np.bincount(pairs.ravel(), minlength=n)
        counted = centres[:, 2] <= context.bed_height - v["top_margin"]
        values = per_element[counted].astype(float)
        # slices from the base up to the last counted centre
        top = float(centres[counted, 2].max()) if counted.any() else 0.0
        edges = np.arange(0.0, top + v["slice"], v["slice"])
        slice_of = np.clip(np.digitize(centres[:, 2], edges) - 1, 0, max(len(edges) - 2, 0))
        profile = {"z": [], "mean": [], "stderr": [], "elements": []}
        for k in range(len(edges) - 1):
            members = per_element[counted & (slice_of == k)].astype(float)
            profile["z"].append(round(0.5 * (edges[k] + edges[k + 1]), 12))
            profile["elements"].append(int(len(members)))
            profile["mean"].append(float(members.mean()) if len(members) else None)
            profile["stderr"].append(float(members.std(ddof=1) / math.sqrt(len(members))) if len(members) > 1 else None)
        return {
            "cutoff": v["cutoff"],
            "elements_counted": int(counted.sum()),
            "mean": float(values.mean()) if len(values) else None,
            "mean_stderr": float(values.std(ddof=1) / math.sqrt(len(values))) if len(values) > 1 else None,
            "per_element": per_element.tolist(),
            "profile": profile,
        }


@hookimpl
def packbed_register_analysers(registry):
    registry.add(Neighbours)
