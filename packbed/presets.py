"""Named settle presets; a module of its own so the CLI can list them without loading numba."""

from __future__ import annotations

from typing import Any

#: Named settle presets: defaults that a pipeline's explicit keys override.
#: ``rim_density`` is the default of every particle kind under the preset.
PRESETS: dict[str, dict[str, Any]] = {
    "published": {"step": "fixed"},  # the published method, step for step
    "fast": {"step": "adaptive"},  # same rest test, far fewer steps (docs/engine.md)
    "accurate": {"step": "adaptive", "edge_check": True, "rim_density": 2.0},  # overlaps below 1 % Dp
    # overlaps near 0.1 % Dp: stiffer contacts, four times the markers, rims four times as dense
    "precise": {"step": "adaptive", "edge_check": True, "rim_density": 4.0, "stiffness": 1000.0, "markers": 3000},
    # accuracy tier 2: the 750 markers keep the contact patch (stable rest on flat faces), the exact
    # model adds each pair's deepest surface points, so no overlap hides between markers; against its stiff
    # contacts a step sized by its explicit travel travels two thirds of it, so the solved step is sized instead
    "exact": {"step": "adaptive", "step_sizing": "solved", "edge_check": True, "contact": "exact", "stiffness": 1000.0},
}
