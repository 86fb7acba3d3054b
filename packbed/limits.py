"""Where the settle step is safe: limits checked before a run, and the overlap bound a run keeps to.

docs/stability.md gives the measurements behind every number here
(``benchmarks/stability_sweep.py``). Three settings are refused because the
engine cannot honour them whatever it does step by step:

* **Rest band.** An element is at rest once ``C_F dt |F| < eps_s`` and
  ``C_M dt |M| < eps_phi`` (docs/engine.md), i.e. once the net force is below
  ``eps_s / (C_F dt)``. If that band reaches the weight, an element still in
  free fall passes the test and is frozen in mid-air (``eps_s = 1e-2`` with the
  published dt: every element froze where it spawned, 0 steps taken). Both
  bands must stay within :data:`REST_BAND_FRACTION` of the smallest uniform
  force of any stage, so that a frozen element carries at least 90 % of it on
  contacts.
* **Marker spacing against the thinnest wall.** Contacts are felt only at
  markers, so a wall thinner than the gap between a mover's markers passes
  between them: rings with a 2 % wall and 750 markers (0.09 Dp apart) came to
  rest with walls through each other. Measured: no crossing with the spacing
  up to 1.0 x the wall, crossings from 1.2 x (:data:`SPACING_PER_WALL`).
* **Sink against the thinnest wall.** A marker deeper than half a wall is
  nearer the far face, and its reaction pushes it out through that face. The
  markers that carry a load W sink up to ``SINK * (W s^2 / k) ** SINK_POWER``
  (measured, see :func:`overlap_bound`); that must stay within half the
  thinnest wall (soft contacts, a strong press or few markers on rings and
  discs: walls through walls).

The overlap bound (:func:`overlap_bound`) is what the sweep measured, with a
margin: a gap term (a frozen edge resting between the mover's markers) plus
the sink term.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: Largest rest band, as a fraction of the smallest uniform force of any stage.
REST_BAND_FRACTION = 0.1
#: Largest marker spacing, as a multiple of the shape's thinnest wall (``min_feature``).
SPACING_PER_WALL = 1.0
#: Overlap bound coefficients: ``GAP * s + SINK * (W s^2 / k) ** SINK_POWER`` (see :func:`overlap_bound`).
GAP = 0.75
SINK = 1.5
SINK_POWER = 0.4


def surface_area(shape: Any) -> float:
    """Surface area of a shape, in Dp^2 (its mesh's; a shape without one: its bounding sphere's)."""
    try:
        area = float(shape.mesh().area)
    except Exception:  # the same fallback the engine's travel cap uses
        area = math.nan
    if not (math.isfinite(area) and area > 0.0):
        area = 4.0 * math.pi * float(shape.bounding_radius()) ** 2
    return area


def marker_spacing(shape: Any, markers: int) -> float:
    """Mean distance between neighbouring markers, ``sqrt(area / markers)``, in Dp."""
    return math.sqrt(surface_area(shape) / markers)


def markers_for_spacing(shape: Any, spacing: float) -> int:
    """Fewest markers whose spacing is at most ``spacing``."""
    return int(math.ceil(surface_area(shape) / spacing**2))


def stage_loads(stages: Any) -> list[float]:
    """Per stage, the magnitude of its uniform forces' total plus its field forces' ``magnitude`` values.

    This is the largest load a resting element can have to carry in that stage
    (units of the element weight); a field force without a ``magnitude``
    parameter counts as 0.
    """
    loads = []
    for stage in stages:
        uniform = np.zeros(3)
        fields = 0.0
        for force in stage.forces:
            if force.uniform:
                uniform += np.asarray(force.total(), dtype=float)
            else:
                fields += abs(float(force.values.get("magnitude", 0.0)))
        loads.append(float(np.linalg.norm(uniform)) + fields)
    return loads


def overlap_bound(pipeline: Any, kind: int = 0) -> float:
    """Deepest a surface point of a frozen element of ``kind`` may lie inside another element or the container, in Dp.

    ``B = GAP * s + SINK * (W * s**2 / k) ** SINK_POWER`` with s the marker
    spacing, k the stiffness and W the largest stage load
    (:func:`stage_loads`). The first term is a frozen edge resting between
    two markers (measured up to 0.67 s), the second the sink of the markers
    that carry the load: the penetrated patch of an edge grows as depth^1.5,
    so the load k * depth * patch / s^2 gives depth ~ (W s^2 / k)^0.4
    (measured up to 1.2 x that). docs/stability.md has the measurements.
    """
    particle = pipeline.particles[kind]
    s = marker_spacing(particle.shape, particle.markers)
    load = max(stage_loads(pipeline.stages))
    k = float(pipeline.settle["stiffness"])
    return GAP * s + SINK * (load * s * s / k) ** SINK_POWER


def check_limits(load: Any, particles: Any, stages: Any, settle: dict[str, Any], settle_raw: Any) -> None:
    """Refuse a pipeline the settle step cannot honour.

    ``load.error(key, message)`` (the pipeline loader's) makes the one-line
    error; ``settle_raw`` is the file's ``settle`` section, to name the key the
    user set.
    """
    given = settle_raw if isinstance(settle_raw, dict) else {}
    weights = []  # (|uniform total|, stage name) of each stage that has a uniform force
    for stage in stages:
        total = sum((np.asarray(f.total(), dtype=float) for f in stage.forces if f.uniform), np.zeros(3))
        if np.linalg.norm(total) > 0.0:
            weights.append((float(np.linalg.norm(total)), stage.name))
    if weights:
        weight, stage_name = min(weights)
        limit = REST_BAND_FRACTION * weight
        for eps_key, mobility_key, passes in (
            ("eps_translation", "mobility_translation", "an element still falling passes the rest test"),
            ("eps_rotation", "mobility_rotation", "an element still tipping passes the rest test"),
        ):
            band = settle[eps_key] / (settle[mobility_key] * settle["time_step"])
            if band > limit:
                key = next((k for k in (eps_key, "time_step", mobility_key) if k in given), eps_key)
                raise load.error(
                    f"settle.{key}",
                    f"the rest band {eps_key}/({mobility_key}*time_step) = {band:.3g} must be <= {limit:.3g} "
                    f"({REST_BAND_FRACTION:g} of the uniform force {weight:g} of stage '{stage_name}'), else "
                    f"{passes}: need {eps_key} <= {limit * settle[mobility_key] * settle['time_step']:.3g} or "
                    f"time_step >= {settle[eps_key] / (limit * settle[mobility_key]):.3g} (docs/stability.md)",
                )
    k = float(settle["stiffness"])
    loads = stage_loads(stages)
    heaviest = max(range(len(loads)), key=loads.__getitem__)
    load_max = loads[heaviest]
    for index, particle in enumerate(particles):
        shape = particle.shape
        key = f"particles[{index}]"
        wall = load.number(shape, "min_feature", key)
        spacing = marker_spacing(shape, particle.markers)
        # the sink rule as a spacing: SINK * (W s^2 / k)^p <= wall / 2
        sink_spacing = math.sqrt(k * (0.5 * wall / SINK) ** (1.0 / SINK_POWER) / load_max)
        need = markers_for_spacing(shape, min(SPACING_PER_WALL * wall, sink_spacing))
        if spacing > SPACING_PER_WALL * wall:
            raise load.error(
                f"{key}.markers",
                f"must be >= {need} for this {shape.name}: {particle.markers} markers are {spacing:.3g} Dp apart, more "
                f"than its thinnest wall {wall:.3g} Dp, and walls pass between them (docs/stability.md)",
            )
        sink = SINK * (load_max * spacing**2 / k) ** SINK_POWER
        if sink > 0.5 * wall:
            pressing = [f for f, force in enumerate(stages[heaviest].forces)
                        if not force.uniform and float(force.values.get("magnitude", 0.0)) > 0.0]
            if "stiffness" in given:
                where = "settle.stiffness"
            elif pressing:  # a press (the centrifugal force) makes the load: name it
                where = f"stages[{heaviest}].forces[{pressing[0]}].magnitude"
            else:
                where = f"{key}.markers"
            stiffness_need = load_max * spacing**2 / (0.5 * wall / SINK) ** (1.0 / SINK_POWER)
            raise load.error(
                where,
                f"markers sink up to {sink:.3g} Dp under the load {load_max:g} of stage '{stages[heaviest].name}' "
                f"with stiffness {k:g} and {particle.markers} markers, past half the thinnest wall ({0.5 * wall:.3g} Dp) "
                f"of {key} ({shape.name}), and are pushed out through the far side: need stiffness >= "
                f"{stiffness_need:.3g}, {key}.markers >= {need} or a smaller load (docs/stability.md)",
            )
