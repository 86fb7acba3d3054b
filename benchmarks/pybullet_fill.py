"""The same column filled by a general physics engine (PyBullet), the way a practitioner would fill it.

The yardstick of issue 12: the strongest fill one gets from PyBullet without
changing the engine. Equilateral cylinders (D = H = 1) drop into a column of
diameter Dc (a flat ground plane and a closed ring of static boxes for the
wall) in batches (:mod:`batches` holds the plan both engines share):

* a batch is about one layer: ``layer_density`` (0.8) elements per unit of
  cross-section area, placed without overlap (bounding spheres on stacked
  hexagonal slots) a little above the bed, each with a random orientation;
* it settles in blocks of ``block_time`` (0.1 s) until every active body moves
  slower than ``rest_speed`` (0.05 Dp/s; the speed of its fastest surface
  point, spin about its own axis left out, since that spin moves no part of
  the cylinder's volume), or ``batch_time_cap`` (3 s) has passed;
* after each batch, every body whose centre lies more than ``static_depth``
  (5 Dp) below the bed top is made static (mass 0): nothing above it can move
  it any more, so the solver only ever sees the top layers and the cost per
  element stays flat;
* friction 0.5 per contact: Bullet multiplies the two bodies' coefficients, so
  every body, the ground and the wall get √0.5; a little rolling friction
  (Bullet has no other loss for a rolling cylinder) and no restitution.

Filling stops, as packbed's does, once a settled element's centre reaches the
fill height (or after ``max_elements``). Units: Dp = 1 m, g = 9.81 m/s^2;
``time_step`` 1/120 s or 1/240 s (Bullet's default). The result is the
elements' centres and orientations, the wall and CPU time of the fill and the
contact penetration depths Bullet itself reports.

Run alone: ``python benchmarks/pybullet_fill.py --diameter 10 --fill-height 5 --time-step 0.008333``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

try:
    from .batches import (BOUNDING_RADIUS, CYLINDER_HEIGHT, CYLINDER_RADIUS, CYLINDER_VOLUME, GRAVITY, BatchSettings,
                          FillResult, axis_of, batch_positions, bed_top_and_static, command_line, on_the_ground,
                          random_quaternion_wxyz, surface_speed, wall_boxes)
except ImportError:  # run as a script: this folder is on the path, the package is not
    from batches import (BOUNDING_RADIUS, CYLINDER_HEIGHT, CYLINDER_RADIUS, CYLINDER_VOLUME, GRAVITY, BatchSettings,
                         FillResult, axis_of, batch_positions, bed_top_and_static, command_line, on_the_ground,
                         random_quaternion_wxyz, surface_speed, wall_boxes)

ENGINE = "PyBullet"


@dataclass
class BulletSettings(BatchSettings):
    #: per body; Bullet multiplies the two bodies' values, so contacts get 0.5
    friction: float = math.sqrt(0.5)
    restitution: float = 0.0
    #: Without some rolling resistance a cylinder lying on its side rolls for many seconds on a flat
    #: floor (Bullet has no other loss for a rolling body), and the batch never comes to rest.
    rolling_friction: float = 0.01
    spinning_friction: float = 0.01


def build_column(p, s: BulletSettings, wall_height: float) -> None:
    plane = p.createCollisionShape(p.GEOM_PLANE)
    ground = p.createMultiBody(0, plane)
    p.changeDynamics(ground, -1, lateralFriction=s.friction, restitution=s.restitution)
    for centre, angle, half in wall_boxes(s, wall_height):
        box = p.createCollisionShape(p.GEOM_BOX, halfExtents=list(half))
        body = p.createMultiBody(0, box, basePosition=list(centre), baseOrientation=p.getQuaternionFromEuler([0, 0, angle]))
        p.changeDynamics(body, -1, lateralFriction=s.friction, restitution=s.restitution)


def fill(s: BulletSettings) -> FillResult:
    """Fill the column; ``seconds`` and ``cpu`` are the wall and CPU time of the whole fill, set-up included."""
    import pybullet as p

    rng = np.random.default_rng(s.seed)
    start, cpu0 = time.perf_counter(), time.process_time()
    client = p.connect(p.DIRECT)
    try:
        p.setGravity(0, 0, -GRAVITY, physicsClientId=client)
        p.setTimeStep(s.time_step, physicsClientId=client)
        top_goal = s.fill_height if s.fill_height is not None else math.inf
        build_column(p, s, wall_height=(s.fill_height or 40.0) + 10.0)
        shape = p.createCollisionShape(p.GEOM_CYLINDER, radius=CYLINDER_RADIUS, height=CYLINDER_HEIGHT)
        block, blocks_cap = s.steps_per_block(), s.blocks_cap()
        bodies: list[int] = []
        active: list[int] = []
        highest, steps, batches, capped, made_static = 0.0, 0, 0, 0, 0
        while True:
            room = s.per_batch() if s.max_elements is None else min(s.per_batch(), s.max_elements - len(bodies))
            if room <= 0:
                break
            batch = []
            for x, y, z in batch_positions(rng, 0.5 * s.diameter, room, highest + s.spawn_clearance):
                w, qx, qy, qz = random_quaternion_wxyz(rng)
                # density 1: only ratios of forces matter
                body = p.createMultiBody(CYLINDER_VOLUME, shape, basePosition=[x, y, z], baseOrientation=[qx, qy, qz, w])
                p.changeDynamics(body, -1, lateralFriction=s.friction, restitution=s.restitution,
                                 rollingFriction=s.rolling_friction, spinningFriction=s.spinning_friction)
                batch.append(body)
            bodies.extend(batch)
            active.extend(batch)
            batches += 1
            for _ in range(blocks_cap):
                for _ in range(block):
                    p.stepSimulation()
                steps += block
                if all(surface_speed(*p.getBaseVelocity(b), axis_of(p.getBasePositionAndOrientation(b)[1]))
                       < s.rest_speed for b in active):
                    break
            else:
                capped += 1
            heights = {b: p.getBasePositionAndOrientation(b)[0][2] for b in active}
            highest, buried = bed_top_and_static(heights, batch, s)
            for b in buried:
                p.changeDynamics(b, -1, mass=0.0)
                p.resetBaseVelocity(b, [0, 0, 0], [0, 0, 0])
            made_static += len(buried)
            active = [b for b in active if b not in set(buried)]
            if max(heights.values()) >= top_goal or (s.max_elements is not None and len(bodies) >= s.max_elements):
                break
        poses = [p.getBasePositionAndOrientation(b) for b in bodies]
        centres = np.array([pos for pos, _ in poses])
        quats = np.array([[q[3], q[0], q[1], q[2]] for _, q in poses])
        seconds, cpu = time.perf_counter() - start, time.process_time() - cpu0
        depth = np.zeros(len(bodies))
        index = {b: i for i, b in enumerate(bodies)}
        for contact in p.getContactPoints():
            # contact[8] is the signed distance: negative when the shapes interpenetrate
            penetration = max(-contact[8], 0.0)
            for body in (contact[1], contact[2]):
                if body in index:
                    depth[index[body]] = max(depth[index[body]], penetration)
    finally:
        p.disconnect(client)
    on_the_ground(centres, ENGINE)
    return FillResult(centres, quats, seconds, cpu, steps, batches, capped, made_static, depth, settings=vars(s).copy())


def main() -> None:
    command_line(fill, BulletSettings, __doc__.split("\n\n")[0], extra={"bounding_radius": BOUNDING_RADIUS})


if __name__ == "__main__":
    main()
