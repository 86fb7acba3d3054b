"""The spawner: every random draw of a new element (kind, drawn values, orientation, place), then its spawn height."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from packbed.config import distributions as dist
from packbed.engine.scene import ElementShape
from packbed.errors import RunFailed
from packbed.kernels.rotation import quat_to_matrix, random_quaternion
from packbed.config.settings import MAX_SPAWN_TRIES


@dataclass
class Drawn:
    """What the random draws fix of an element before it is placed: all but its spawn height."""

    kind: int
    element: ElementShape
    quat: np.ndarray
    x: float
    y: float
    bottom: float  # its lowest marker's height above its centre (negative), in the drawn orientation


class Spawner:
    """Draws elements for ``scene`` from the generators of ``state`` (a packbed.engine.snapshot.RunState)."""

    def __init__(self, scene: Any, state: Any):
        self.scene, self.state = scene, state
        pipeline = scene.pipeline
        fractions = np.array([p.fraction for p in pipeline.particles], dtype=float)
        self.fractions = fractions / fractions.sum()
        self.laws = [p.distributions for p in pipeline.particles]
        self.column_radius = pipeline.column_radius
        self.clearance = pipeline.settle.spawn_clearance
        self._rot = np.empty((3, 3))

    def draw(self) -> Drawn:
        """Everything random about the next element (kind, drawn values, orientation, where across the column);
        its height waits for :meth:`centre`, since it depends on the bed top."""
        rng = self.state.rng
        kind = int(rng.choice(len(self.fractions), p=self.fractions))
        values = dist.draw(self.laws[kind], self.state.draw_rng) if self.laws[kind] else {}
        element = self.scene.element_shape(kind, values)
        radius = self.column_radius
        for _ in range(MAX_SPAWN_TRIES):
            quat = random_quaternion(rng)
            quat_to_matrix(quat, self._rot)
            points = element.markers @ self._rot.T
            extent = float(np.hypot(points[:, 0], points[:, 1]).max())
            if extent < radius:
                break
        else:
            raise RunFailed(
                f"no orientation of {element.shape.name} fits the column of diameter {2 * radius:g} "
                f"in {MAX_SPAWN_TRIES} tries; widen column.diameter"
            )
        r = (radius - extent) * math.sqrt(rng.random())
        theta = 2.0 * math.pi * rng.random()
        return Drawn(kind, element, quat, r * math.cos(theta), r * math.sin(theta), float(points[:, 2].min()))

    def centre(self, drawn: Drawn, bed_top: float | None = None) -> np.ndarray:
        """Where ``drawn`` starts: its lowest point ``spawn_clearance`` above ``bed_top`` (default: the bed's now)."""
        top = self.state.bed_top if bed_top is None else bed_top
        z = top + self.clearance - drawn.bottom
        return np.array([drawn.x, drawn.y, z])
