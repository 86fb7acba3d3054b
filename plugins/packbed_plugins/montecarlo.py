"""Monte Carlo porosity: the share of random points of a sample volume that lie in no element.

The default sample volume is the interior of the bed: the full cross-section
from 2 Dp above the base to 2 Dp below the fill height (the bed height when
the run has none or stopped below it), so the value does not move with where
the last element landed on the rough top.
"""

from __future__ import annotations

import math

import numpy as np

from packbed.analyser import Analyser, AnalysisContext, Scalar
from packbed.kernels.points import depths
from packbed.plugin import hookimpl
from packbed.schema import Param

CHUNK = 1_000_000


def void_fraction(geometry, sampler, n_points: int, rng: np.random.Generator) -> tuple[float, float, int]:
    """Estimate the void fraction with ``n_points`` from ``sampler(rng, n) -> (n, 3)``; returns (value, standard error, n)."""
    void = 0
    done = 0
    while done < n_points:
        n = min(CHUNK, n_points - done)
        void += int(np.count_nonzero(depths(geometry, sampler(rng, n)) <= 0.0))
        done += n
    p = void / done
    return p, math.sqrt(max(p * (1.0 - p), 0.0) / done), done


def cylinder_sampler(radius: float, z_lo: float, z_hi: float, r_lo: float = 0.0):
    """Points uniform by volume in the annular cylinder r_lo <= r < radius, z_lo <= z < z_hi."""

    def sample(rng: np.random.Generator, n: int) -> np.ndarray:
        u = rng.random((n, 3))
        r = np.sqrt(r_lo**2 + (radius**2 - r_lo**2) * u[:, 0])
        theta = 2.0 * math.pi * u[:, 1]
        return np.column_stack([r * np.cos(theta), r * np.sin(theta), z_lo + (z_hi - z_lo) * u[:, 2]])

    return sample


class MonteCarlo(Analyser):
    name = "montecarlo"
    params = {
        "points": Param(int, 1_000_000, ge=100, help="random points in the sample volume"),
        "z_min": Param(float, 2.0, ge=0, help="bottom of the sample volume, in Dp"),
        "z_max": Param(float, None, gt=0, optional=True, help="top of the sample volume (default: fill height minus 2 Dp)"),
    }
    outputs = (
        Scalar("montecarlo", "porosity", "interior Monte Carlo ε", stderr="stderr",
               where="z {z_min:.3g}–{z_max:.3g} Dp", tags=("table", "porosity", "sensitivity")),
    )

    def analyse(self, context: AnalysisContext) -> dict:
        z_lo = self.values["z_min"]
        top = min(context.bed_height, context.fill_height) if context.fill_height else context.bed_height
        z_hi = self.values["z_max"] or top - 2.0
        if not z_hi > z_lo:
            return {"porosity": None, "error": f"empty sample volume: z from {z_lo:g} to {z_hi:g}"}
        sampler = cylinder_sampler(context.geometry.column_radius, z_lo, z_hi)
        value, stderr, n = void_fraction(context.geometry, sampler, self.values["points"], context.rng(1))
        return {"porosity": value, "stderr": stderr, "points": n, "z_min": z_lo, "z_max": z_hi}

    def summary(self, result: dict) -> list:
        if result.get("porosity") is None:
            return [("Monte Carlo eps", float("nan"), None)]
        return [(f"Monte Carlo eps(z {result['z_min']:.3g}-{result['z_max']:.3g}), interior", result["porosity"], result["stderr"])]


@hookimpl
def packbed_register_analysers(registry):
    registry.add(MonteCarlo)
