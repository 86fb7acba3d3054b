"""The same column filled by a general physics engine (PyBullet), as a yardstick for packbed's speed.

Equilateral cylinders (D = H = 1) are dropped in batches into a column of
diameter Dc: a flat ground plane and a ring of static boxes for the wall.
Every body stays dynamic (that is what a general engine simulates), with
Coulomb friction, a little rolling friction and no restitution; Bullet's sleeping lets settled bodies
drop out of the solver, which is the engine's own best case. A batch is
stepped until all its bodies have (nearly) stopped or a time cap is hit;
filling stops, as packbed's does, once a settled element's centre reaches the
fill height.

Units: Dp = 1 m, g = 9.81 m/s^2, Bullet's default 1/240 s step. The result is
the elements' centres and orientations (packbed's Bed layout: quaternions
w, x, y, z turning local z into the axis), the wall time and the contact
penetration depths Bullet itself reports.

Run alone: ``python benchmarks/pybullet_fill.py --diameter 10 --fill-height 5``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import dataclass, field

import numpy as np

CYLINDER_RADIUS = 0.5
CYLINDER_HEIGHT = 1.0
#: Bounding-sphere radius of the equilateral cylinder: spawn slots this far apart cannot overlap.
BOUNDING_RADIUS = math.hypot(CYLINDER_RADIUS, 0.5 * CYLINDER_HEIGHT)


@dataclass
class BulletSettings:
    diameter: float = 10.0
    fill_height: float | None = 20.0
    max_elements: int | None = None
    seed: int = 1
    friction: float = 0.5
    restitution: float = 0.0
    #: Without some rolling resistance a cylinder lying on its side rolls for many seconds on a flat
    #: floor (Bullet has no other loss for a rolling body), and the batch never comes to rest.
    rolling_friction: float = 0.01
    spinning_friction: float = 0.01
    time_step: float = 1.0 / 240.0
    #: A batch is at rest when every body in it moves slower than these (m/s, rad/s).
    rest_speed: float = 0.02
    rest_spin: float = 0.05
    #: Simulated seconds a batch may take before the next one is dropped anyway.
    batch_time_cap: float = 15.0
    #: Check the rest test every this many steps (the check itself costs Python calls).
    check_every: int = 10
    wall_boxes: int = 64
    wall_thickness: float = 0.5
    spawn_clearance: float = 0.5


@dataclass
class BulletResult:
    centres: np.ndarray
    quats: np.ndarray
    seconds: float
    steps: int
    batches: int
    capped_batches: int
    penetration: np.ndarray = field(default_factory=lambda: np.zeros(0))
    settings: dict = field(default_factory=dict)

    @property
    def elements(self) -> int:
        return len(self.centres)


def spawn_slots(radius: float, spacing: float) -> np.ndarray:
    """Hexagonal grid of horizontal positions at least ``spacing`` apart that keep a bounding sphere inside the wall."""
    reach = radius - BOUNDING_RADIUS
    slots = []
    rows = int(math.ceil(reach / (spacing * math.sqrt(0.75)))) + 1
    for j in range(-rows, rows + 1):
        y = j * spacing * math.sqrt(0.75)
        shift = 0.5 * spacing if j % 2 else 0.0
        cols = int(math.ceil(reach / spacing)) + 1
        for i in range(-cols, cols + 1):
            x = i * spacing + shift
            if math.hypot(x, y) <= reach:
                slots.append((x, y))
    return np.array(slots)


def random_quaternion_wxyz(rng: np.random.Generator) -> np.ndarray:
    """Uniform random rotation (Shoemake), as w, x, y, z."""
    u1, u2, u3 = rng.random(3)
    a, b = math.sqrt(1.0 - u1), math.sqrt(u1)
    return np.array([a * math.sin(2 * math.pi * u2), a * math.cos(2 * math.pi * u2),
                     b * math.sin(2 * math.pi * u3), b * math.cos(2 * math.pi * u3)])


def build_column(p, s: BulletSettings, wall_height: float) -> None:
    """Ground plane and a closed ring of static boxes whose inner faces touch the circle of radius Rc."""
    plane = p.createCollisionShape(p.GEOM_PLANE)
    ground = p.createMultiBody(0, plane)
    p.changeDynamics(ground, -1, lateralFriction=s.friction, restitution=s.restitution)
    rc = 0.5 * s.diameter
    # boxes a little longer than the chord so that neighbours overlap and leave no gap
    half_length = 1.05 * (rc + s.wall_thickness) * math.tan(math.pi / s.wall_boxes)
    box = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.5 * s.wall_thickness, half_length, 0.5 * wall_height])
    for k in range(s.wall_boxes):
        angle = 2 * math.pi * k / s.wall_boxes
        r = rc + 0.5 * s.wall_thickness
        body = p.createMultiBody(0, box, basePosition=[r * math.cos(angle), r * math.sin(angle), 0.5 * wall_height],
                                 baseOrientation=p.getQuaternionFromEuler([0, 0, angle]))
        p.changeDynamics(body, -1, lateralFriction=s.friction, restitution=s.restitution)


def fill(s: BulletSettings) -> BulletResult:
    """Fill the column; the returned ``seconds`` is the wall time of the whole fill, column set-up included."""
    import pybullet as p

    rng = np.random.default_rng(s.seed)
    start = time.perf_counter()
    client = p.connect(p.DIRECT)
    try:
        p.setGravity(0, 0, -9.81, physicsClientId=client)
        p.setTimeStep(s.time_step, physicsClientId=client)
        top_goal = s.fill_height if s.fill_height is not None else 1e9
        build_column(p, s, wall_height=(s.fill_height or 40.0) + 6.0)
        shape = p.createCollisionShape(p.GEOM_CYLINDER, radius=CYLINDER_RADIUS, height=CYLINDER_HEIGHT)
        mass = math.pi * CYLINDER_RADIUS**2 * CYLINDER_HEIGHT  # density 1; only ratios of forces matter
        slots = spawn_slots(0.5 * s.diameter, 2.0 * BOUNDING_RADIUS * 1.02)
        bodies: list[int] = []
        bed_top, steps, batches, capped = 0.0, 0, 0, 0
        done = False
        while not done:
            room = len(slots) if s.max_elements is None else min(len(slots), s.max_elements - len(bodies))
            if room <= 0:
                break
            chosen = rng.permutation(len(slots))[:room]
            batch = []
            z = bed_top + s.spawn_clearance + BOUNDING_RADIUS
            for x, y in slots[chosen]:
                w, qx, qy, qz = random_quaternion_wxyz(rng)
                body = p.createMultiBody(mass, shape, basePosition=[x, y, z], baseOrientation=[qx, qy, qz, w])
                p.changeDynamics(body, -1, lateralFriction=s.friction, restitution=s.restitution,
                                 rollingFriction=s.rolling_friction, spinningFriction=s.spinning_friction,
                                 activationState=p.ACTIVATION_STATE_ENABLE_SLEEPING)
                batch.append(body)
            bodies.extend(batch)
            batches += 1
            cap = int(s.batch_time_cap / s.time_step)
            for step in range(1, cap + 1):
                p.stepSimulation()
                steps += 1
                if step % s.check_every == 0:
                    moving = False
                    for body in batch:
                        v, w = p.getBaseVelocity(body)
                        if math.hypot(*v) > s.rest_speed or math.hypot(*w) > s.rest_spin:
                            moving = True
                            break
                    if not moving:
                        break
            else:
                capped += 1
            heights = [p.getBasePositionAndOrientation(b)[0][2] for b in bodies]
            # the bed top: highest centre plus the largest half-extent, whatever the orientation
            bed_top = max(heights) + BOUNDING_RADIUS
            done = max(heights) >= top_goal or (s.max_elements is not None and len(bodies) >= s.max_elements)
        centres = np.array([p.getBasePositionAndOrientation(b)[0] for b in bodies])
        quats = np.array([[q[3], q[0], q[1], q[2]] for q in (p.getBasePositionAndOrientation(b)[1] for b in bodies)])
        seconds = time.perf_counter() - start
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
    keep = centres[:, 2] > -1.0  # a body that fell through the ground would be a set-up bug; keep the count honest
    if not keep.all():
        raise RuntimeError(f"{np.count_nonzero(~keep)} PyBullet bodies fell through the ground")
    return BulletResult(centres, quats, seconds, steps, batches, capped, depth, settings=vars(s).copy())


def geometric_porosity(centres: np.ndarray, diameter: float, element_volume: float, h: float) -> float:
    """eps(h) = 1 - N(h) V_p / (pi Rc^2 h), N(h) the centres below h (packbed's geometric analyser)."""
    n_below = int(np.count_nonzero(centres[:, 2] <= h))
    return 1.0 - n_below * element_volume / (math.pi * (0.5 * diameter) ** 2 * h)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--diameter", type=float, default=10.0)
    parser.add_argument("--fill-height", type=float, default=20.0)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    result = fill(BulletSettings(diameter=args.diameter, fill_height=args.fill_height, seed=args.seed))
    h = min(args.fill_height, float(result.centres[:, 2].max()))
    volume = math.pi * CYLINDER_RADIUS**2 * CYLINDER_HEIGHT
    print(json.dumps({
        "elements": result.elements, "seconds": result.seconds, "seconds_per_element": result.seconds / result.elements,
        "steps": result.steps, "batches": result.batches, "capped_batches": result.capped_batches,
        "porosity": geometric_porosity(result.centres, args.diameter, volume, h), "h": h,
        "penetration_mean": float(result.penetration.mean()), "penetration_max": float(result.penetration.max()),
    }, indent=1))


if __name__ == "__main__":
    main()
