"""What the PyBullet and MuJoCo fills share: the particle, the column's wall, the batches and the rest test.

Both fill the column the way a practitioner would (issue 12): batches of
about one layer placed without overlap a little above the bed, settled in
blocks until every active body is at rest, bodies buried deep below the bed
top made static. The engine modules only say how their engine does each step.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

CYLINDER_RADIUS = 0.5
CYLINDER_HEIGHT = 1.0
#: Bounding-sphere radius of the equilateral cylinder: spawn slots this far apart cannot overlap.
BOUNDING_RADIUS = math.hypot(CYLINDER_RADIUS, 0.5 * CYLINDER_HEIGHT)
CYLINDER_VOLUME = math.pi * CYLINDER_RADIUS**2 * CYLINDER_HEIGHT
GRAVITY = 9.81


@dataclass
class BatchSettings:
    """The fill's plan, the same for every engine; lengths in Dp (= 1 m), times in seconds."""

    diameter: float = 10.0
    fill_height: float | None = 20.0
    max_elements: int | None = None
    seed: int = 1
    time_step: float = 1.0 / 120.0
    #: elements per batch, per unit of cross-section area (one loose layer)
    layer_density: float = 0.8
    #: a batch's lowest spawn slot leaves this gap above the bed's highest point
    spawn_clearance: float = 0.2
    #: simulated seconds between two rest checks
    block_time: float = 0.1
    #: a batch is at rest when no active body's surface moves faster than this (Dp/s)
    rest_speed: float = 0.05
    #: simulated seconds a batch may take before the next one is dropped anyway
    batch_time_cap: float = 3.0
    #: bodies whose centre is this far below the bed top become static
    static_depth: float = 5.0
    wall_boxes: int = 64
    wall_thickness: float = 0.5

    def per_batch(self) -> int:
        return max(1, round(self.layer_density * math.pi * (0.5 * self.diameter) ** 2))

    def steps_per_block(self) -> int:
        return max(1, round(self.block_time / self.time_step))

    def blocks_cap(self) -> int:
        return max(1, round(self.batch_time_cap / self.block_time))


@dataclass
class FillResult:
    centres: np.ndarray
    quats: np.ndarray  # w, x, y, z, turning local z into the axis (packbed's Bed layout)
    seconds: float
    cpu: float
    steps: int
    batches: int
    capped_batches: int
    made_static: int
    #: each body's deepest contact penetration as the engine itself reports it
    penetration: np.ndarray = field(default_factory=lambda: np.zeros(0))
    settings: dict = field(default_factory=dict)

    @property
    def elements(self) -> int:
        return len(self.centres)


def hex_layer(radius: float, spacing: float, shifted: bool) -> np.ndarray:
    """Hexagonal slots ``spacing`` apart whose bounding spheres stay inside the wall; ``shifted``: the
    slots over the hollows of the unshifted layer (close stacking)."""
    reach = radius - BOUNDING_RADIUS
    row = spacing * math.sqrt(0.75)
    dx, dy = (0.5 * spacing, row / 3.0) if shifted else (0.0, 0.0)
    slots = []
    rows = int(math.ceil(reach / row)) + 2
    cols = int(math.ceil(reach / spacing)) + 2
    for j in range(-rows, rows + 1):
        y = j * row + dy
        shift = 0.5 * spacing if j % 2 else 0.0
        for i in range(-cols, cols + 1):
            x = i * spacing + shift + dx
            if math.hypot(x, y) <= reach:
                slots.append((x, y))
    return np.array(slots)


def batch_positions(rng: np.random.Generator, radius: float, count: int, floor: float) -> np.ndarray:
    """``count`` centres whose bounding spheres neither overlap each other nor reach below ``floor``:
    close-stacked hexagonal layers, filled from the bottom, each layer's slots in random order."""
    spacing = 2.0 * BOUNDING_RADIUS * 1.01
    layer_gap = spacing * math.sqrt(2.0 / 3.0)  # close stacking: a sphere sits in the hollow of three
    out = []
    k = 0
    while len(out) < count:
        slots = hex_layer(radius, spacing, shifted=k % 2 == 1)
        take = rng.permutation(len(slots))[: count - len(out)]
        z = floor + BOUNDING_RADIUS + k * layer_gap
        out.extend((x, y, z) for x, y in slots[take])
        k += 1
    return np.array(out)


def random_quaternion_wxyz(rng: np.random.Generator) -> np.ndarray:
    """Uniform random rotation (Shoemake), as w, x, y, z."""
    u1, u2, u3 = rng.random(3)
    a, b = math.sqrt(1.0 - u1), math.sqrt(u1)
    return np.array([a * math.sin(2 * math.pi * u2), a * math.cos(2 * math.pi * u2),
                     b * math.sin(2 * math.pi * u3), b * math.cos(2 * math.pi * u3)])


def axis_of(quat_xyzw) -> np.ndarray:
    """The cylinder's axis (local z) in world coordinates, from a Bullet quaternion x, y, z, w."""
    x, y, z, w = quat_xyzw
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


def surface_speed(v, w, axis) -> float:
    """Bound on the speed of the body's surface points, spin about its own axis left out."""
    w = np.asarray(w)
    tumble = w - np.dot(w, axis) * axis
    return math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2) + BOUNDING_RADIUS * float(np.linalg.norm(tumble))


def wall_boxes(s: BatchSettings, wall_height: float):
    """(centre, yaw, half extents) of a closed ring of boxes whose inner faces touch the circle of radius Rc."""
    rc = 0.5 * s.diameter
    # boxes a little longer than the chord so that neighbours overlap and leave no gap
    half_length = 1.05 * (rc + s.wall_thickness) * math.tan(math.pi / s.wall_boxes)
    half = (0.5 * s.wall_thickness, half_length, 0.5 * wall_height)
    r = rc + 0.5 * s.wall_thickness
    for k in range(s.wall_boxes):
        angle = 2 * math.pi * k / s.wall_boxes
        yield (r * math.cos(angle), r * math.sin(angle), 0.5 * wall_height), angle, half


def bed_top_and_static(heights: dict, last_batch: list, s: BatchSettings) -> tuple[float, list]:
    """The bed's highest point (for the next spawn) and the bodies now buried deep enough to be made static.

    The bed top is where the last batch came to rest (its mean centre height); a body more than
    ``static_depth`` below it can no longer be moved by anything above it.
    """
    highest = max(heights.values()) + BOUNDING_RADIUS
    top = float(np.mean([heights[b] for b in last_batch]))
    return highest, [b for b, z in heights.items() if z < top - s.static_depth]


def geometric_porosity(centres: np.ndarray, diameter: float, element_volume: float, h: float) -> float:
    """eps(h) = 1 - N(h) V_p / (pi Rc^2 h), N(h) the centres below h (packbed's geometric analyser)."""
    n_below = int(np.count_nonzero(centres[:, 2] <= h))
    return 1.0 - n_below * element_volume / (math.pi * (0.5 * diameter) ** 2 * h)


def on_the_ground(centres: np.ndarray, engine: str) -> None:
    """A body that fell through the ground would be a set-up bug, not a result."""
    if not (centres[:, 2] > -1.0).all():
        raise RuntimeError(f"{np.count_nonzero(centres[:, 2] <= -1.0)} {engine} bodies fell through the ground")


def command_line(fill: Callable[[Any], FillResult], settings_type: type, description: str,
                 extra: dict[str, Any] | None = None) -> None:
    """An engine module's ``main``: one fill of the column from the command line, its figures as JSON."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--diameter", type=float, default=10.0)
    parser.add_argument("--fill-height", type=float, default=20.0)
    parser.add_argument("--time-step", type=float, default=1.0 / 120.0)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    result = fill(settings_type(diameter=args.diameter, fill_height=args.fill_height, seed=args.seed,
                                time_step=args.time_step))
    h = min(args.fill_height, float(result.centres[:, 2].max()))
    print(json.dumps({
        "elements": result.elements, "seconds": result.seconds, "cpu": result.cpu,
        "cpu_per_element": result.cpu / result.elements, "steps": result.steps, "batches": result.batches,
        "capped_batches": result.capped_batches, "made_static": result.made_static,
        "porosity": geometric_porosity(result.centres, args.diameter, CYLINDER_VOLUME, h), "h": h,
        "penetration_mean": float(result.penetration.mean()), "penetration_max": float(result.penetration.max()),
        **(extra or {}),
    }, indent=1))
