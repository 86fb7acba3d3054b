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

Four more follow from float64 and the spawn rather than from measurement
(docs/stability.md, rules 4 to 7; the last is checked by the pipeline loader):
the rest band must not be below the float64 resolution of a force of the
load's size; k times the float64 spacing of positions in the bed must fit in
the rest band; the step matrix entries must have a float64 square; a random
orientation must fit the column often enough for the spawn's tries.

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
#: float64 resolution relative to 1 (2^-52): what sums and positions cannot resolve below.
EPS = float(np.finfo(np.float64).eps)
#: Largest step-matrix entry whose square is still a float64 (the solve squares them).
SOLVE_LIMIT = math.sqrt(float(np.finfo(np.float64).max))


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
        loads.append(math.hypot(*uniform) + fields)  # hypot: a tiny force does not underflow to 0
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
    k = float(pipeline.settle.stiffness)
    return GAP * s + SINK * (load * s * s / k) ** SINK_POWER


def _div(a: float, b: float) -> float:
    """``a / b`` for positive values, ``inf`` where the quotient overflows or ``b`` underflowed to 0."""
    try:
        return a / b if b > 0.0 else math.inf
    except OverflowError:
        return math.inf


def _pow(a: float, p: float) -> float:
    try:
        return a**p
    except OverflowError:
        return math.inf


def _need(value: float) -> str:
    return f"{value:.3g}" if math.isfinite(value) and value > 0.0 else "none"


def check_limits(load: Any, particles: Any, stages: Any, settle: Any, settle_raw: Any, *,
                 column_radius: float = 5.0, height: float = 20.0, max_markers: int = 200_000) -> None:
    """Refuse a pipeline the settle step cannot honour.

    ``load.error(key, message)`` (the pipeline loader's) makes the one-line
    error; ``settle_raw`` is the file's ``settle`` section, to name the key the
    user set; ``column_radius`` and ``height`` (the fill height, or the
    engine's 20 Dp guess) bound the coordinates of the bed, ``max_markers`` is
    the most markers a particle kind may have.
    """
    given = settle_raw if isinstance(settle_raw, dict) else {}
    dt, cf, cm = float(settle.time_step), float(settle.mobility_translation), float(settle.mobility_rotation)
    k = float(settle.stiffness)
    bands = {"eps_translation": _div(settle.eps_translation, cf * dt) if math.isfinite(cf * dt) else 0.0,
             "eps_rotation": _div(settle.eps_rotation, cm * dt) if math.isfinite(cm * dt) else 0.0}
    mobility = {"eps_translation": "mobility_translation", "eps_rotation": "mobility_rotation"}

    def named(*keys: str) -> str:
        return "settle." + next((key for key in keys if key in given), keys[0])

    weights = []  # (|uniform total|, stage name) of each stage that has a uniform force
    for stage in stages:
        total = sum((np.asarray(f.total(), dtype=float) for f in stage.forces if f.uniform), np.zeros(3))
        if math.hypot(*total) > 0.0:
            weights.append((math.hypot(*total), stage.name))
    if weights:
        weight, stage_name = min(weights)
        limit = REST_BAND_FRACTION * weight
        for eps_key, passes in (("eps_translation", "an element still falling passes the rest test"),
                                ("eps_rotation", "an element still tipping passes the rest test")):
            mobility_key = mobility[eps_key]
            band = bands[eps_key]
            if not limit > 0.0:
                raise load.error(
                    f"stages[{[stage.name for stage in stages].index(stage_name)}]",
                    f"the uniform force {weight:.3g} of stage '{stage_name}' is too small for any rest band "
                    f"({REST_BAND_FRACTION:g} of it underflows to 0); forces are in units of the element weight",
                )
            if band > limit:
                c = float(getattr(settle, mobility_key))
                raise load.error(
                    named(eps_key, "time_step", mobility_key),
                    f"the rest band {eps_key}/({mobility_key}*time_step) = {band:.3g} must be <= {limit:.3g} "
                    f"({REST_BAND_FRACTION:g} of the uniform force {weight:g} of stage '{stage_name}'), else "
                    f"{passes}: need {eps_key} <= {_need(limit * c * dt)} or "
                    f"time_step >= {_need(_div(getattr(settle, eps_key), limit * c))} (docs/stability.md)",
                )
    loads = stage_loads(stages)
    heaviest = max(range(len(loads)), key=loads.__getitem__)
    load_max = loads[heaviest]
    lever = max(float(p.shape.bounding_radius()) for p in particles)
    # A net force is a sum of terms of the size of the load; float64 cannot resolve it below
    # EPS times that, so a rest band under that floor asks for a balance no step can reach.
    for eps_key, floor in (("eps_translation", EPS * load_max), ("eps_rotation", EPS * load_max * lever)):
        mobility_key = mobility[eps_key]
        if not bands[eps_key] >= floor:
            raise load.error(
                named(mobility_key, "time_step", eps_key),
                f"the rest band {eps_key}/({mobility_key}*time_step) = {bands[eps_key]:.3g} must be >= {floor:.3g}, "
                f"the float64 resolution (2^-52) of a force of the largest stage load {load_max:g}: no element can come "
                f"to rest below it: need {mobility_key}*time_step <= {_need(_div(getattr(settle, eps_key), floor))} "
                f"(docs/stability.md)",
            )
    # A marker's position is set no finer than the float64 spacing at the bed's coordinates,
    # so a contact force no finer than k times that: it must fit inside the rest band.
    extent = max(column_radius, height) + lever
    k_max = bands["eps_translation"] / (extent * EPS)
    if k > k_max:
        raise load.error(
            "settle.stiffness",
            f"must be <= {k_max:.3g}: a contact force is set no finer than stiffness times the float64 spacing of "
            f"positions in this bed ({extent:g} Dp x 2^-52), and that must stay within the rest band "
            f"{bands['eps_translation']:.3g}, else no element can come to rest (docs/stability.md)",
        )
    # The step solves (C^-1 + h K) dq = h F by Cholesky, which squares the matrix entries.
    h_max = dt * (float(settle.max_step_factor) if settle.step == "adaptive" else 1.0)
    widest = max(p.markers for p in particles)
    entry = max(h_max * k * widest * max(1.0, lever * lever), 1.0 / cf, 1.0 / cm)
    if not entry < SOLVE_LIMIT:
        raise load.error(
            named("time_step", "stiffness", "mobility_translation", "mobility_rotation"),
            f"the step matrix entries (time_step x stiffness x markers, or 1/mobility) reach {entry:.3g}; they must stay "
            f"below {SOLVE_LIMIT:.3g} (the square root of the largest float64), else the step's solve overflows "
            f"(docs/stability.md)",
        )
    for index, particle in enumerate(particles):
        shape = particle.shape
        key = f"particles[{index}]"
        wall = load.number(shape, "min_feature", key)
        spacing = marker_spacing(shape, particle.markers)
        # the sink rule as a spacing: SINK * (W s^2 / k)^p <= wall / 2
        sink_spacing = math.sqrt(_div(k * _pow(0.5 * wall / SINK, 1.0 / SINK_POWER), load_max))
        target = min(SPACING_PER_WALL * wall, sink_spacing)
        need_float = _div(surface_area(shape), target * target)
        need = int(math.ceil(need_float)) if math.isfinite(need_float) else None
        too_thin = need is None or need > max_markers
        if spacing > SPACING_PER_WALL * wall:
            if too_thin:
                raise load.error(
                    key,
                    f"too thin to settle: its thinnest wall is {wall:.3g} Dp, and even {max_markers} markers (the most "
                    f"allowed) are {marker_spacing(shape, max_markers):.3g} Dp apart, so walls pass between them; "
                    f"make its wall at least {marker_spacing(shape, max_markers):.3g} Dp thick (docs/stability.md)",
                )
            raise load.error(
                f"{key}.markers",
                f"must be >= {need} for this {shape.name}: {particle.markers} markers are {spacing:.3g} Dp apart, more "
                f"than its thinnest wall {wall:.3g} Dp, and walls pass between them (docs/stability.md)",
            )
        sink = SINK * _pow(_div(load_max * spacing**2, k), SINK_POWER)
        if sink > 0.5 * wall:
            pressing = [f for f, force in enumerate(stages[heaviest].forces)
                        if not force.uniform and float(force.values.get("magnitude", 0.0)) > 0.0]
            if "stiffness" in given:
                where = "settle.stiffness"
            elif pressing:  # a press (the centrifugal force) makes the load: name it
                where = f"stages[{heaviest}].forces[{pressing[0]}].magnitude"
            else:
                where = f"{key}.markers"
            stiffness_need = _div(load_max * spacing**2, _pow(0.5 * wall / SINK, 1.0 / SINK_POWER))
            markers_way = f"{key}.markers >= {need}" if not too_thin else f"a wall thicker than {wall:.3g} Dp"
            raise load.error(
                where,
                f"markers sink up to {sink:.3g} Dp under the load {load_max:g} of stage '{stages[heaviest].name}' "
                f"with stiffness {k:g} and {particle.markers} markers, past half the thinnest wall ({0.5 * wall:.3g} Dp) "
                f"of {key} ({shape.name}), and are pushed out through the far side: need stiffness >= "
                f"{_need(stiffness_need)}, {markers_way} or a smaller load (docs/stability.md)",
            )
