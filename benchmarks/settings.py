"""What is compared and how big: the presets, the marker counts and the scales (smoke, quick, full).

Extend these tables; no section needs to change for a new preset or marker count.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
CACHE = HERE / ".cache"

#: The settle presets benchmarked. ``settle`` replaces the case file's settle keys that a
#: packbed preset decides; ``particles`` is merged into every particle kind. A row whose
#: preset this packbed does not know is reported as "not available" (never dropped).
PRESETS: dict[str, dict[str, Any]] = {
    "published": {"settle": {"preset": "published"}, "about": "fixed dt = 1e-3, the published method step for step"},
    "fast": {"settle": {"preset": "fast"}, "about": "adaptive step, same rest test (docs/engine.md)"},
    "accurate": {"settle": {"preset": "accurate"}, "about": "adaptive + edge check + rim markers x2 (accuracy tier 1)"},
    "precise": {"settle": {"preset": "precise"}, "about": "adaptive, k = 1000, 3,000 markers, rims x4, edge check"},
    "exact": {"settle": {"preset": "exact"}, "about": "exact contact model plugin (accuracy tier 2)"},
}
REFERENCE, FAST, TIER1 = "published", "fast", "accurate"
#: Candidates for accuracy tier 2, each judged on its own row; the issue asks for an exact contact model.
TIER2 = ("exact", "precise")

#: Marker counts of the trade table (the issue's list).
MARKERS = (100, 250, 750, 1500, 3000, 6000)

CASES = ("c1", "c2", "c3", "c4", "c5", "c6")


@dataclass(frozen=True)
class Scale:
    """How big each section's fills are. ``None`` as a fill height means the case file's (20 Dp)."""

    name: str
    case_fill: float | None  # fill height of the C1-C6 table, fast presets
    case_reference_elements: int | None  # published preset in the C1-C6 table: stop after this many (None: fill)
    equivalence_case: str
    equivalence_fill: float | None
    equivalence_elements: int | None  # stop after this many elements instead (then eps at porosity_h)
    seeds: int
    radial_window: tuple[float, float] | None  # (z_min, z_max) of the radial profile; None: analyser default
    global_window: tuple[float, float]  # (z_min, z_max) of the Monte Carlo global porosity (SPEC section 5)
    trade_case: str
    trade_fill: float | None
    trade_elements: int | None
    porosity_h: float | None  # plane of the geometric porosity for element-count stops (inside the bed)
    trade_sweep: tuple[str, ...]  # presets whose marker count is swept; the others run at 750 only
    trade_repeats: int  # timed repeats of each trade row (median), the published rows excepted
    growth_elements: int
    growth_seeds: int
    pybullet_fill: float
    startup_repeats: int
    throughput_elements: int
    throughput_points: int
    throughput_repeats: int
    overlap_points: int
    montecarlo_points: int
    radial_stderr: float


SCALES = {
    "smoke": Scale("smoke", case_fill=0.6, case_reference_elements=3, equivalence_case="c1", equivalence_fill=None,
                   equivalence_elements=15, seeds=3, radial_window=(0.1, 0.5), global_window=(0.1, 0.5), trade_case="c1", trade_fill=None,
                   trade_elements=15, porosity_h=0.7, trade_sweep=(), trade_repeats=2,
                   growth_elements=120, growth_seeds=1, pybullet_fill=0.6, startup_repeats=1,
                   throughput_elements=100, throughput_points=100_000, throughput_repeats=1,
                   overlap_points=5_000, montecarlo_points=20_000, radial_stderr=0.05),
    "quick": Scale("quick", case_fill=2.0, case_reference_elements=30, equivalence_case="c4", equivalence_fill=None,
                   equivalence_elements=100, seeds=3, radial_window=(0.25, 1.0), global_window=(0.25, 1.0), trade_case="c4", trade_fill=None,
                   trade_elements=100, porosity_h=1.0, trade_sweep=(FAST,), trade_repeats=3,
                   growth_elements=5000, growth_seeds=1, pybullet_fill=2.0, startup_repeats=3,
                   throughput_elements=4800, throughput_points=3_000_000, throughput_repeats=3,
                   overlap_points=200_000, montecarlo_points=1_000_000, radial_stderr=0.01),
    "full": Scale("full", case_fill=None, case_reference_elements=None, equivalence_case="c6", equivalence_fill=None,
                  equivalence_elements=None, seeds=3, radial_window=None, global_window=(2.0, 18.0), trade_case="c4", trade_fill=10.0,
                  trade_elements=None, porosity_h=None, trade_sweep=(FAST, REFERENCE),
                  trade_repeats=3,
                  growth_elements=5000, growth_seeds=3, pybullet_fill=20.0, startup_repeats=5,
                  throughput_elements=4800, throughput_points=10_000_000, throughput_repeats=5,
                  overlap_points=750_000, montecarlo_points=2_000_000, radial_stderr=0.005),
}
