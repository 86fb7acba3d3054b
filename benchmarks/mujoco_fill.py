"""The same column filled by MuJoCo, with the same practitioner's plan as the PyBullet fill.

The second general engine of issue 12, configured as strongly as PyBullet
(:mod:`batches` holds the shared plan): batches of about one layer placed
without overlap above the bed, settled in blocks of 0.1 s until every active
body's surface moves slower than 0.05 Dp/s (spin about its own axis left
out) or 3 s have passed, bodies more than 5 Dp below the bed top made static.
MuJoCo cannot turn a body static in a compiled model, so after each batch
the model is rebuilt: the static bodies become geoms of the world body (they
neither move nor collide with each other), the active ones keep their free
joints, positions and velocities. Friction 0.5 on every geom (MuJoCo takes
the larger of the two geoms' values), MuJoCo's default soft contacts, the
implicit-fast integrator and the CG solver with condim 3 (sliding friction):
on a 126-element column that was the cheapest of Newton, CG and PGS with
condim 3 or 6 (rolling friction), 14 against 26-41 CPU ms per element.

Run alone: ``python benchmarks/mujoco_fill.py --diameter 10 --fill-height 5``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

try:
    from .batches import (BOUNDING_RADIUS, CYLINDER_HEIGHT, CYLINDER_RADIUS, GRAVITY, BatchSettings, FillResult,
                          batch_positions, bed_top_and_static, command_line, on_the_ground, random_quaternion_wxyz,
                          wall_boxes)
except ImportError:  # run as a script: this folder is on the path, the package is not
    from batches import (BOUNDING_RADIUS, CYLINDER_HEIGHT, CYLINDER_RADIUS, GRAVITY, BatchSettings, FillResult,
                         batch_positions, bed_top_and_static, command_line, on_the_ground, random_quaternion_wxyz,
                         wall_boxes)

ENGINE = "MuJoCo"


@dataclass
class MujocoSettings(BatchSettings):
    friction: float = 0.5
    #: rolling friction, felt only with condim 6
    rolling_friction: float = 0.01
    condim: int = 3


class Scene:
    """The column, the static bodies and the active ones, compiled into a MuJoCo model."""

    def __init__(self, s: MujocoSettings, wall_height: float):
        self.s = s
        self.wall_height = wall_height
        self.static: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # element -> (centre, quat w x y z)
        self.active: list[int] = []  # elements with a free joint, in model body order
        self.model = self.data = None

    def _geom(self, body, **placement):
        import mujoco

        s = self.s
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[CYLINDER_RADIUS, 0.5 * CYLINDER_HEIGHT, 0],
                      density=1.0, friction=[s.friction, 0.005, s.rolling_friction], condim=s.condim, **placement)

    def compile(self, poses: dict[int, tuple[np.ndarray, np.ndarray]], velocities: dict[int, np.ndarray]) -> None:
        """A model with ``self.static`` in the world body and ``self.active`` free, at ``poses`` and ``velocities``."""
        import mujoco

        s = self.s
        spec = mujoco.MjSpec()
        spec.option.timestep = s.time_step
        spec.option.gravity = [0.0, 0.0, -GRAVITY]
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        spec.option.solver = mujoco.mjtSolver.mjSOL_CG
        world = spec.worldbody
        world.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[s.diameter, s.diameter, 0.1],
                       friction=[s.friction, 0.005, s.rolling_friction], condim=s.condim)
        for centre, angle, half in wall_boxes(s, self.wall_height):
            world.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half), pos=list(centre),
                           quat=[math.cos(0.5 * angle), 0.0, 0.0, math.sin(0.5 * angle)], friction=[s.friction, 0.005, s.rolling_friction],
                           condim=s.condim)
        self.first_element_geom = len(spec.geoms)
        self.geom_element = []
        for element, (centre, quat) in self.static.items():
            self._geom(world, pos=list(centre), quat=list(quat))
            self.geom_element.append(element)
        for element in self.active:
            centre, quat = poses[element]
            body = world.add_body(pos=list(centre), quat=list(quat))
            body.add_freejoint()
            self._geom(body)
            self.geom_element.append(element)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        qpos = self.data.qpos.reshape(-1, 7)
        qvel = self.data.qvel.reshape(-1, 6)
        for k, element in enumerate(self.active):
            centre, quat = poses[element]
            qpos[k, :3], qpos[k, 3:] = centre, quat
            qvel[k] = velocities.get(element, np.zeros(6))
        mujoco.mj_forward(self.model, self.data)

    def state(self) -> tuple[dict, dict]:
        qpos = self.data.qpos.reshape(-1, 7)
        qvel = self.data.qvel.reshape(-1, 6)
        poses = {e: (qpos[k, :3].copy(), qpos[k, 3:].copy()) for k, e in enumerate(self.active)}
        return poses, {e: qvel[k].copy() for k, e in enumerate(self.active)}

    def all_at_rest(self) -> bool:
        qvel = self.data.qvel.reshape(-1, 6)
        # a free joint's angular velocity is in the body frame, whose z is the cylinder's axis
        speed = np.linalg.norm(qvel[:, :3], axis=1) + BOUNDING_RADIUS * np.hypot(qvel[:, 3], qvel[:, 4])
        return bool((speed < self.s.rest_speed).all())

    def penetration(self, elements: int) -> np.ndarray:
        depth = np.zeros(elements)
        for i in range(self.data.ncon):
            contact = self.data.contact[i]
            for geom in (contact.geom1, contact.geom2):
                k = geom - self.first_element_geom
                if k >= 0:
                    e = self.geom_element[k]
                    depth[e] = max(depth[e], -contact.dist)
        return depth


def fill(s: MujocoSettings) -> FillResult:
    """Fill the column; ``seconds`` and ``cpu`` are the wall and CPU time of the whole fill, set-up included."""
    import mujoco

    rng = np.random.default_rng(s.seed)
    start, cpu0 = time.perf_counter(), time.process_time()
    top_goal = s.fill_height if s.fill_height is not None else math.inf
    scene = Scene(s, wall_height=(s.fill_height or 40.0) + 10.0)
    block, blocks_cap = s.steps_per_block(), s.blocks_cap()
    poses: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    velocities: dict[int, np.ndarray] = {}
    n, highest, steps, batches, capped, made_static = 0, 0.0, 0, 0, 0, 0
    while True:
        room = s.per_batch() if s.max_elements is None else min(s.per_batch(), s.max_elements - n)
        if room <= 0:
            break
        batch = list(range(n, n + room))
        for element, centre in zip(batch, batch_positions(rng, 0.5 * s.diameter, room, highest + s.spawn_clearance)):
            poses[element] = (centre, random_quaternion_wxyz(rng))
        n += room
        scene.active += batch
        scene.compile(poses, velocities)
        batches += 1
        for _ in range(blocks_cap):
            mujoco.mj_step(scene.model, scene.data, nstep=block)
            steps += block
            if scene.all_at_rest():
                break
        else:
            capped += 1
        poses, velocities = scene.state()
        heights = {e: float(poses[e][0][2]) for e in scene.active}
        highest, buried = bed_top_and_static(heights, batch, s)
        for e in buried:
            scene.static[e] = poses.pop(e)
            velocities.pop(e)
        made_static += len(buried)
        scene.active = [e for e in scene.active if e not in set(buried)]
        if max(heights.values()) >= top_goal or (s.max_elements is not None and n >= s.max_elements):
            break
    final = {**scene.static, **poses}
    centres = np.array([final[e][0] for e in range(n)])
    quats = np.array([final[e][1] for e in range(n)])
    seconds, cpu = time.perf_counter() - start, time.process_time() - cpu0
    depth = scene.penetration(n)
    on_the_ground(centres, ENGINE)
    return FillResult(centres, quats, seconds, cpu, steps, batches, capped, made_static, depth, settings=vars(s).copy())


def main() -> None:
    command_line(fill, MujocoSettings, __doc__.split("\n\n")[0])


if __name__ == "__main__":
    main()
