"""A third-party contact model as a user would write one: each pair's deepest marker pushes harder.

For every neighbour that the mover's deepest marker lies inside, the model
adds a second contact at that marker, ``factor`` times as stiff, along the
line from the neighbour's centre (the normal, for spheres). Spheres then
rest with overlaps about ``1 + factor`` times smaller. It needs no edit of
packbed: a plain function, compiled by packbed for the scene.
"""

from __future__ import annotations

import math

import numpy as np

from packbed.plugin.contact_model import ContactModel
from packbed.kernels.reaction import push
from packbed.plugin import hookimpl
from packbed.config.schema import Param


def stiff_contact(c, R, mover, bed, active, n_active, seeds, memory, params, settings, K, gen):
    k = params[0] * settings[0].stiffness
    contacts = 0
    deepest = 0.0
    for m in range(n_active):
        depth = seeds.seed_depth[m]
        if depth <= 0.0:
            continue
        j = active[m]
        lx, ly, lz = seeds.seed_point[m, 0], seeds.seed_point[m, 1], seeds.seed_point[m, 2]
        ax = R[0, 0] * lx + R[0, 1] * ly + R[0, 2] * lz
        ay = R[1, 0] * lx + R[1, 1] * ly + R[1, 2] * lz
        az = R[2, 0] * lx + R[2, 1] * ly + R[2, 2] * lz
        nx, ny, nz = c[0] + ax - bed.centres[j, 0], c[1] + ay - bed.centres[j, 1], c[2] + az - bed.centres[j, 2]
        d = math.sqrt(nx * nx + ny * ny + nz * nz)
        push(k, depth, nx / d, ny / d, nz / d, ax, ay, az, K, gen)
        contacts += 1
        deepest = max(deepest, depth)
    memory.count[0] += contacts  # the memory is the model's own, for the settle call
    return contacts, deepest


class StiffContact(ContactModel):
    name = "fixture_stiff"
    contact_function = stiff_contact
    track_seeds = True
    memory = 4
    params = {"factor": Param(float, 9.0, gt=0, help="extra stiffness of each pair's deepest marker, in k")}

    def kernel_params(self) -> np.ndarray:
        return np.array([self.values["factor"]])


@hookimpl
def packbed_register_contact_models(registry):
    registry.add(StiffContact)
