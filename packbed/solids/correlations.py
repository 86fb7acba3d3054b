"""Packed-bed pressure-drop correlations that the ``fluids`` library lacks, written once for packbed.

Eisfeld, B. and Schnitzlein, K. (2001), "The influence of confining walls on the pressure drop in
packed beds", Chem. Eng. Sci. 56, 4321–4329: Carman–Ergun's equation with Mehta and Hawley's wall
term, fitted to about 2300 published measurements::

    ψ = Δp/L · d_p ε³ / (ρ u² (1 − ε)) = K1 A_w² / Re + A_w / B_w,      Re = ρ u d_p / (μ (1 − ε))
    A_w = 1 + 2 / (3 (D/d_p) (1 − ε)),        B_w = (k1 (d_p/D)² + k2)²

with D the column diameter and, for particles that are not spheres, d_p the diameter of the sphere of
the particle's volume (d_v). Its constants (Table 4 of the paper) are :data:`EISFELD_SCHNITZLEIN`;
the data it was fitted to span :data:`ES_RANGE`. The ``fluids`` library (``fluids.packed_bed``) has
Ergun, KTA, Carman and a dozen more; they are called through it (plugins/packbed_plugins/pressure_drop.py),
not written again here.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ESConstants:
    K1: float
    k1: float
    k2: float


#: Eisfeld and Schnitzlein (2001), Table 4: the constants per particle shape ("all" fits every shape at once).
EISFELD_SCHNITZLEIN = {
    "spheres": ESConstants(154.0, 1.15, 0.87),
    "cylinders": ESConstants(190.0, 2.00, 0.77),
    "all": ESConstants(155.0, 1.42, 0.83),
}

#: The ranges of the data the correlation was fitted to (the paper's abstract): the particle Reynolds number
#: Re_p = ρ u d_p / μ, D/d_p and ε.
ES_RANGE = {"Re_p": (0.01, 17635.0), "D/dp": (1.624, 250.0), "porosity": (0.330, 0.882)}


def es_constants_for(shapes: set[str]) -> tuple[str, ESConstants]:
    """The paper's set for a bed of these shape names: spheres or cylinders alone, else the fit of all shapes."""
    if shapes == {"sphere"}:
        return "spheres", EISFELD_SCHNITZLEIN["spheres"]
    if shapes == {"cylinder"}:
        return "cylinders", EISFELD_SCHNITZLEIN["cylinders"]
    return "all", EISFELD_SCHNITZLEIN["all"]


def eisfeld_schnitzlein(eps: float, d: float, column: float, rho: float, mu: float, u: float,
                        constants: ESConstants) -> float:
    """Δp/L (in the units of ``rho u² / d``: Pa/m for SI inputs) of a bed of porosity ``eps`` and particle
    diameter ``d`` in a column of diameter ``column``, at superficial velocity ``u``."""
    a_w = 1.0 + 2.0 / (3.0 * (column / d) * (1.0 - eps))
    b_w = (constants.k1 * (d / column) ** 2 + constants.k2) ** 2
    re = rho * u * d / (mu * (1.0 - eps))
    psi = constants.K1 * a_w**2 / re + a_w / b_w
    return psi * rho * u**2 * (1.0 - eps) / (eps**3 * d)


def eisfeld_schnitzlein_kinematic(eps: float, d: float, column: float, nu: float, u: float, K1: float, k1: float,
                                  k2: float) -> float:
    """The same, as Δp/(ρ L) from the kinematic viscosity ``nu`` (the form an incompressible solver reports)."""
    return eisfeld_schnitzlein(eps, d, column, 1.0, nu, u, ESConstants(K1, k1, k2))


def ergun_kinematic(eps: float, d: float, nu: float, u: float) -> float:
    """Ergun (1952), Δp/(ρ L) = 150 ν u (1−ε)²/(ε³ d²) + 1.75 u² (1−ε)/(ε³ d): the CFD study's reference."""
    return 150.0 * nu * u * (1 - eps) ** 2 / (eps**3 * d**2) + 1.75 * u**2 * (1 - eps) / (eps**3 * d)
