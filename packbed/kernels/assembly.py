"""Contact assembly: the element's total force F, moment M and contact stiffness K at one pose.

F and M (about the centre) sum the uniform force, the field forces on the
markers and the reactions ``k * depth * n`` of every marker inside the base,
the wall or a frozen neighbour; with ``edge_check`` the neighbours' edge
markers inside the mover push back too, and the contact model adds its own
contacts (the exact model: the points it keeps). K = sum over contacts of k J J^T, J = [n ; a x n] (upper
triangle), the linearisation the semi-implicit step takes.
"""

from __future__ import annotations

import math

import numpy as np

from packbed.kernels._jit import jit_inline
from packbed.kernels.reaction import add_contact as _add_contact
from packbed.kernels.reaction import push


@jit_inline
def assemble_contacts(c, R, mover, bed, stage, settings, neighbours, n_active, near_base, near_wall, seeds, contact,
                      memory, K, gen, motion=None):
    """``gen`` = [F ; M] and ``K`` (upper triangle) of the mover at centre ``c``, rotation ``R``;
    returns (contacts, the contact model's contacts, deepest contact).

    ``motion`` = (vx, vy, vz, qw, qx, qy, qz, t), the element's state the stage's state-aware field
    forces are given (kernels/settle.py fills it); without it (None) they are not evaluated.

    ``neighbours.active[:n_active]`` are the frozen elements whose bounding sphere
    meets the mover's, ``near_base``/``near_wall`` whether it reaches the container.
    With ``settings[0].track_seeds``, ``seeds`` gets each pair's deepest marker and
    edge marker; then the contact model (``contact``, a layout.ContactSeam, with
    its ``memory``) adds its own contacts (packbed/plugin/contact_model.py).
    """
    cfg = settings[0]
    k = cfg.stiffness
    column_radius = cfg.column_radius
    radius = cfg.bounding_radius
    field_scale = cfg.field_scale
    n_fields = cfg.n_fields
    edge_check = cfg.edge_check
    exact = cfg.track_seeds
    markers, patch_start, patch_centre, patch_radius = mover.markers, mover.patch_start, mover.patch_centre, mover.patch_radius
    self_kind, self_params = mover.kind, mover.params
    kernels, kinds = bed.kernels, bed.kinds
    param_store, param_start, param_len = bed.param_store, bed.param_start, bed.param_len
    centres, rots, brad = bed.centres, bed.rots, bed.brad
    edges, edge_start, edge_len, distance = bed.edges, bed.edge_start, bed.edge_len, bed.distance
    # a patch that reaches no deeper into a neighbour than this is not tested against it (the margin:
    # round-off of the two depths, so a marker the cut misses is outside by more than that)
    reach_cut = (-cfg.seed_band if exact else 0.0) - 1e-9
    fields, field_params = stage.fields, stage.field_params
    state_fields, state_params = stage.state_fields, stage.state_params
    n_state = 0
    if motion is not None:  # numba prunes this where the caller passes none (typed as omitted)
        n_state = state_params.shape[0]
    self_kernel = kernels[self_kind]
    active, reached, reached_slot = neighbours.active, neighbours.reached, neighbours.reached_slot
    seed_depth, seed_point, edge_depth, edge_point = seeds.seed_depth, seeds.seed_point, seeds.edge_depth, seeds.edge_point
    ux, uy, uz = stage.uniform[0], stage.uniform[1], stage.uniform[2]
    fx, fy, fz = ux, uy, uz
    mx, my, mz = 0.0, 0.0, 0.0
    for a in range(6):
        for b in range(6):
            K[a, b] = 0.0
    n_contacts = 0
    n_exact = 0
    max_depth = 0.0
    if exact:
        for m in range(n_active):
            seed_depth[m] = -np.inf
            edge_depth[m] = -np.inf
    if n_active > 0 or near_base or near_wall or n_fields > 0 or n_state > 0:
        for patch in range(patch_start.shape[0] - 1):
            # which neighbours, and which container faces, this patch of markers can reach
            pl_x, pl_y, pl_z = patch_centre[patch, 0], patch_centre[patch, 1], patch_centre[patch, 2]
            pcx = c[0] + R[0, 0] * pl_x + R[0, 1] * pl_y + R[0, 2] * pl_z
            pcy = c[1] + R[1, 0] * pl_x + R[1, 1] * pl_y + R[1, 2] * pl_z
            pcz = c[2] + R[2, 0] * pl_x + R[2, 1] * pl_y + R[2, 2] * pl_z
            pr = patch_radius[patch]
            n_reached = 0
            for m in range(n_active):
                j = active[m]
                dx, dy, dz = pcx - centres[j, 0], pcy - centres[j, 1], pcz - centres[j, 2]
                limit = brad[j] + pr
                if dx * dx + dy * dy + dz * dz >= limit * limit:
                    continue
                if distance[kinds[j]]:
                    # j's depth at the patch centre is minus its distance there: no marker within pr of
                    # it can lie deeper than depth + pr (deeper than -seed_band, where a seed counts)
                    cx = rots[j, 0, 0] * dx + rots[j, 1, 0] * dy + rots[j, 2, 0] * dz
                    cy = rots[j, 0, 1] * dx + rots[j, 1, 1] * dy + rots[j, 2, 1] * dz
                    cz = rots[j, 0, 2] * dx + rots[j, 1, 2] * dy + rots[j, 2, 2] * dz
                    depth, nlx, nly, nlz = kernels[kinds[j]](cx, cy, cz, param_store[param_start[j]:param_start[j] + param_len[j]])
                    if depth + pr < reach_cut and nlx * nlx + nly * nly + nlz * nlz > 0.5:
                        continue
                reached[n_reached] = j
                reached_slot[n_reached] = m
                n_reached += 1
            patch_base = near_base and pcz - pr < 0.0
            patch_wall = near_wall and math.sqrt(pcx * pcx + pcy * pcy) + pr > column_radius
            if n_reached == 0 and not patch_base and not patch_wall and n_fields == 0 and n_state == 0:
                continue
            for i in range(patch_start[patch], patch_start[patch + 1]):
                lx, ly, lz = markers[i, 0], markers[i, 1], markers[i, 2]
                ax = R[0, 0] * lx + R[0, 1] * ly + R[0, 2] * lz
                ay = R[1, 0] * lx + R[1, 1] * ly + R[1, 2] * lz
                az = R[2, 0] * lx + R[2, 1] * ly + R[2, 2] * lz
                px, py, pz = c[0] + ax, c[1] + ay, c[2] + az
                gx, gy, gz = 0.0, 0.0, 0.0
                for f in range(n_fields):
                    hx, hy, hz = fields[f](px, py, pz, field_params[f])
                    gx += hx * field_scale
                    gy += hy * field_scale
                    gz += hz * field_scale
                if motion is not None:
                    for f in range(n_state):
                        hx, hy, hz = state_fields[f](px, py, pz, motion[0], motion[1], motion[2], motion[3],
                                                     motion[4], motion[5], motion[6], motion[7], state_params[f])
                        gx += hx * field_scale
                        gy += hy * field_scale
                        gz += hz * field_scale
                if patch_base and pz < 0.0:
                    rx, ry, rz = _add_contact(k, -pz, 0.0, 0.0, 1.0, ax, ay, az, K)
                    gx += rx
                    gy += ry
                    gz += rz
                    n_contacts += 1
                    max_depth = max(max_depth, -pz)
                if patch_wall:
                    r = math.sqrt(px * px + py * py)
                    if r > column_radius:
                        rx, ry, rz = _add_contact(k, r - column_radius, -px / r, -py / r, 0.0, ax, ay, az, K)
                        gx += rx
                        gy += ry
                        gz += rz
                        n_contacts += 1
                        max_depth = max(max_depth, r - column_radius)
                for m in range(n_reached):
                    j = reached[m]
                    wx, wy, wz = px - centres[j, 0], py - centres[j, 1], pz - centres[j, 2]
                    if wx * wx + wy * wy + wz * wz >= brad[j] * brad[j]:
                        continue
                    # into element j's frame: R_j^T w
                    qx = rots[j, 0, 0] * wx + rots[j, 1, 0] * wy + rots[j, 2, 0] * wz
                    qy = rots[j, 0, 1] * wx + rots[j, 1, 1] * wy + rots[j, 2, 1] * wz
                    qz = rots[j, 0, 2] * wx + rots[j, 1, 2] * wy + rots[j, 2, 2] * wz
                    depth, nlx, nly, nlz = kernels[kinds[j]](qx, qy, qz, param_store[param_start[j]:param_start[j] + param_len[j]])
                    if exact and depth > seed_depth[reached_slot[m]]:
                        seed_depth[reached_slot[m]] = depth
                        seed_point[reached_slot[m], 0] = lx
                        seed_point[reached_slot[m], 1] = ly
                        seed_point[reached_slot[m], 2] = lz
                    if depth > 0.0:
                        nwx = rots[j, 0, 0] * nlx + rots[j, 0, 1] * nly + rots[j, 0, 2] * nlz
                        nwy = rots[j, 1, 0] * nlx + rots[j, 1, 1] * nly + rots[j, 1, 2] * nlz
                        nwz = rots[j, 2, 0] * nlx + rots[j, 2, 1] * nly + rots[j, 2, 2] * nlz
                        rx, ry, rz = _add_contact(k, depth, nwx, nwy, nwz, ax, ay, az, K)
                        gx += rx
                        gy += ry
                        gz += rz
                        n_contacts += 1
                        max_depth = max(max_depth, depth)
                fx += gx
                fy += gy
                fz += gz
                mx += ay * gz - az * gy
                my += az * gx - ax * gz
                mz += ax * gy - ay * gx
        gen[0], gen[1], gen[2], gen[3], gen[4], gen[5] = fx, fy, fz, mx, my, mz
        if edge_check:
            # a frozen edge inside the mover pushes the mover away along its own face normal
            for m in range(n_active):
                j = active[m]
                for e in range(edge_start[j], edge_start[j] + edge_len[j]):
                    ex, ey, ez = edges[e, 0], edges[e, 1], edges[e, 2]
                    ax = centres[j, 0] + rots[j, 0, 0] * ex + rots[j, 0, 1] * ey + rots[j, 0, 2] * ez - c[0]
                    ay = centres[j, 1] + rots[j, 1, 0] * ex + rots[j, 1, 1] * ey + rots[j, 1, 2] * ez - c[1]
                    az = centres[j, 2] + rots[j, 2, 0] * ex + rots[j, 2, 1] * ey + rots[j, 2, 2] * ez - c[2]
                    if ax * ax + ay * ay + az * az >= radius * radius:
                        continue
                    lx = R[0, 0] * ax + R[1, 0] * ay + R[2, 0] * az
                    ly = R[0, 1] * ax + R[1, 1] * ay + R[2, 1] * az
                    lz = R[0, 2] * ax + R[1, 2] * ay + R[2, 2] * az
                    depth, nlx, nly, nlz = self_kernel(lx, ly, lz, self_params)
                    if exact and depth > edge_depth[m]:
                        edge_depth[m] = depth
                        edge_point[m, 0] = ex
                        edge_point[m, 1] = ey
                        edge_point[m, 2] = ez
                    if depth > 0.0:
                        nwx = -(R[0, 0] * nlx + R[0, 1] * nly + R[0, 2] * nlz)
                        nwy = -(R[1, 0] * nlx + R[1, 1] * nly + R[1, 2] * nlz)
                        nwz = -(R[2, 0] * nlx + R[2, 1] * nly + R[2, 2] * nlz)
                        push(k, depth, nwx, nwy, nwz, ax, ay, az, K, gen)
                        n_contacts += 1
                        max_depth = max(max_depth, depth)
        if cfg.contact_function:  # the markers alone need no call
            found_contacts, deepest = contact.model[0](c, R, mover, bed, active, n_active, seeds, memory,
                                                       contact.params, settings, K, gen)
            n_exact += found_contacts
            max_depth = max(max_depth, deepest)
    else:  # nothing to touch and no field: the uniform force alone
        gen[0], gen[1], gen[2], gen[3], gen[4], gen[5] = fx, fy, fz, mx, my, mz
    return n_contacts, n_exact, max_depth
