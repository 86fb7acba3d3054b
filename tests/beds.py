"""Beds built by hand (elements placed, not settled), for analysers with results known in closed form."""

from __future__ import annotations

import numpy as np

from packbed.plugin.analyser import AnalysisContext
from packbed.solids.bed import Bed
from packbed.solids.geometry import BedGeometry


def hand_context(plugins, diameter, kind_table, centres, quats=None, kinds=None, seed: int = 5) -> AnalysisContext:
    """An analysis context for elements at ``centres`` (upright unless ``quats`` says otherwise)."""
    centres = np.asarray(centres, dtype=float)
    n = len(centres)
    bed = Bed(
        column_diameter=diameter,
        kind_table=kind_table,
        kinds=np.zeros(n, np.int64) if kinds is None else np.asarray(kinds, np.int64),
        centres=centres,
        quats=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)) if quats is None else np.asarray(quats, dtype=float),
        status=np.zeros(n, np.int8),
    )
    return AnalysisContext(bed, BedGeometry.from_bed(bed, bed.shapes(plugins)), 0.0, seed)
