"""Contacts, coordination number and orientation of the elements (analyser ``contacts``).

Every pair of elements closer than ``tolerance`` (Dp; overlapping pairs
included), and every element closer than that to the wall or the base, is a
contact (:mod:`packbed.solids.proximity`, any shape through the Shape contract). The
result holds the contact list (``packbed report`` writes it as
``contacts.csv``) and:

- the coordination number, element–element contacts per element, its mean
  and distribution for the whole bed, the interior and the wall zone (centres
  within ``wall_zone`` Dp of the wall), and wall contacts per element;
- the orientation: the angle θ of each element's axis (its local z) to the
  column axis, its distribution and the nematic order parameter
  S = <(3 cos²θ − 1)/2> (1: all axes vertical, −1/2: all horizontal, 0: isotropic);
- the radial variation of both, in coaxial rings ``bin_width`` Dp wide by
  the centre's distance ξ = Rc − r from the wall.

Elements with their centre within ``top_margin`` Dp of the highest centre
lack neighbours above and are left out of the statistics (not of the list).
For a sphere the axis is its local z axis, which carries no meaning.
"""

from __future__ import annotations

import math

import numpy as np

from packbed.plugin.analyser import Analyser, AnalysisContext
from packbed.plugin import hookimpl
from packbed.solids.proximity import BASE, DEFAULT_POINTS, WALL, find_contacts
from packbed.config.schema import Param

#: Bins of the axis-angle distribution, in degrees.
ANGLE_BINS = 18


def axis_cosines(quats: np.ndarray) -> np.ndarray:
    """|cos θ| of each element's axis (local z turned by its quaternion) to the column axis."""
    q = np.asarray(quats, dtype=float).reshape(-1, 4)
    w, x, y, z = q.T
    # z component of R e_z for a unit quaternion
    return np.abs(1.0 - 2.0 * (x * x + y * y))


def order_parameter(cosines: np.ndarray) -> float | None:
    return float(np.mean(1.5 * cosines**2 - 0.5)) if len(cosines) else None


def _mean(values: np.ndarray) -> float | None:
    return float(np.mean(values)) if len(values) else None


def _distribution(counts: np.ndarray, top: int) -> list[int]:
    return np.bincount(counts, minlength=top + 1)[: top + 1].tolist() if len(counts) else [0] * (top + 1)


class ContactsAnalyser(Analyser):
    name = "contacts"
    params = {
        "tolerance": Param(float, 0.01, gt=0, help="gap below which two surfaces are in contact, in Dp"),
        "points": Param(int, DEFAULT_POINTS, ge=100, help="surface points per element kind seeding the search"),
        "wall_zone": Param(float, 1.0, gt=0, help="centres this close to the wall (Dp) are the wall zone"),
        "top_margin": Param(float, 1.0, ge=0, help="centres this close below the highest centre are left out of the statistics"),
        "bin_width": Param(float, 0.25, gt=0, help="width of the rings of the radial profiles, in Dp"),
    }

    def analyse(self, context: AnalysisContext) -> dict:
        v = self.values
        g = context.geometry
        n = g.n
        rc = g.column_radius
        contacts = find_contacts(g, v["tolerance"], v["points"])
        pair = contacts.between_elements
        per_element = np.bincount(np.concatenate([contacts.element[pair], contacts.other[pair]]), minlength=n)[:n]
        wall = np.bincount(contacts.element[contacts.other == WALL], minlength=n)[:n]
        centres = g.centres[:n]
        xi = rc - np.hypot(centres[:, 0], centres[:, 1])
        counted = centres[:, 2] <= context.bed_height - v["top_margin"]
        near_wall = counted & (xi < v["wall_zone"])
        interior = counted & ~near_wall
        cosines = axis_cosines(context.bed.quats)
        theta = np.degrees(np.arccos(np.clip(cosines, 0.0, 1.0)))
        top = int(per_element.max()) if n else 0
        angle_counts, angle_edges = np.histogram(theta[counted], bins=ANGLE_BINS, range=(0.0, 90.0))
        # ring profiles by the centre's distance from the wall
        edges = np.arange(0.0, rc + v["bin_width"], v["bin_width"])
        ring = np.clip(np.digitize(xi, edges) - 1, 0, len(edges) - 2)
        profile = {"xi_lo": edges[:-1].tolist(), "xi_hi": edges[1:].tolist(), "elements": [],
                   "coordination": [], "order_parameter": [], "wall_contacts": []}
        for b in range(len(edges) - 1):
            members = counted & (ring == b)
            profile["elements"].append(int(members.sum()))
            profile["coordination"].append(_mean(per_element[members]))
            profile["order_parameter"].append(order_parameter(cosines[members]))
            profile["wall_contacts"].append(_mean(wall[members]))
        gap = contacts.gap
        return {
            "column_radius": rc,
            "elements_total": int(n),
            "elements_counted": int(counted.sum()),
            "contacts": {
                "element": contacts.element.tolist(),
                "other": contacts.other.tolist(),
                "gap": gap.tolist(),
                "x": contacts.point[:, 0].tolist(), "y": contacts.point[:, 1].tolist(),
                "z": contacts.point[:, 2].tolist(),
                "nx": contacts.normal[:, 0].tolist(), "ny": contacts.normal[:, 1].tolist(),
                "nz": contacts.normal[:, 2].tolist(),
            },
            "counts": {
                "element_pairs": int(pair.sum()),
                "wall": int(np.count_nonzero(contacts.other == WALL)),
                "base": int(np.count_nonzero(contacts.other == BASE)),
                "overlapping": int(np.count_nonzero(gap < 0)),
                "max_overlap": float(max(0.0, -gap.min())) if len(gap) else 0.0,
            },
            "coordination": {
                "mean": _mean(per_element[counted]),
                "interior": _mean(per_element[interior]),
                "wall_zone": _mean(per_element[near_wall]),
                "wall_contacts_wall_zone": _mean(wall[near_wall]),
                "distribution": {"all": _distribution(per_element[counted], top),
                                 "interior": _distribution(per_element[interior], top),
                                 "wall_zone": _distribution(per_element[near_wall], top)},
                "per_element": per_element.tolist(),
            },
            "orientation": {
                "order_parameter": order_parameter(cosines[counted]),
                "order_parameter_interior": order_parameter(cosines[interior]),
                "order_parameter_wall_zone": order_parameter(cosines[near_wall]),
                "mean_angle": _mean(theta[counted]),
                "theta": theta.tolist(),
                "histogram": {"edges": angle_edges.tolist(), "counts": angle_counts.tolist()},
            },
            "radial": profile,
        }

    def summary(self, result: dict) -> list:
        c, o = result["coordination"], result["orientation"]
        rows = []
        for label, value in (("coordination number", c["mean"]), ("coordination interior", c["interior"]),
                             ("coordination wall zone", c["wall_zone"]), ("order parameter S", o["order_parameter"])):
            rows.append((label, math.nan if value is None else value, None))
        return rows


@hookimpl
def packbed_register_analysers(registry):
    registry.add(ContactsAnalyser)
