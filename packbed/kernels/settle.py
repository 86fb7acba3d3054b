"""One element, one stage: overdamped motion to rest, all steps compiled.

Forces per marker (SPEC section 2): a uniform part (gravity, applied at the
centroid), optional field forces (centrifugal) and contact reactions
``k * x * n`` from the container and from frozen neighbours.

The step is semi-implicit: the contact reactions are linearised in the six
rigid-body coordinates q = (s, phi), giving the stiffness

    K = sum_contacts k * J J^T,   J = [n ; a x n]

and the update solves (C^-1 + h K) dq = h [F ; M], with C = diag(C_F, C_M).
That matrix is symmetric positive definite for any number of contacts, so
the step is stable whatever k, h or the contact count (the explicit step
diverges once h * C_F * k * n_contacts > 2, SPEC section 4).

Rest is tested in force terms, independent of the step actually taken:
C_F * dt * |F| < eps_s and C_M * dt * |M| < eps_phi, with dt the nominal
time step. For the published explicit method that is exactly its test
|ds| < eps_s, |dphi| < eps_phi, so the rest states are the published ones.
"""

from __future__ import annotations

import math

import numpy as np

from packbed.kernels._jit import jit
from packbed.kernels.contact import add_contact as _add_contact
from packbed.kernels.contact import push
from packbed.kernels.exact import discover, kept_contacts, new_kept, new_pair_seeds
from packbed.kernels.grid import gather_box, gather_near
from packbed.kernels.rotation import quat_to_matrix, rotate_by_vector

# the records' layouts and the statuses, where tests and the engine have always found them
from packbed.kernels.layout import (  # noqa: E402,F401
    STATUS_CAPPED,
    STATUS_FALL_ENDED,
    STATUS_NONFINITE,
    STATUS_REST,
    Frozen,
    Mover,
    Stage,
    new_settings,
    new_stats,
)


@jit
def _solve_spd6(A, b, x):
    """Solve A x = b for a symmetric positive definite 6x6 A given by its upper triangle (Cholesky)."""
    L = np.zeros((6, 6))
    for i in range(6):
        for j in range(i + 1):
            s = A[j, i]
            for p in range(j):
                s -= L[i, p] * L[j, p]
            if i == j:
                L[i, i] = math.sqrt(s) if s > 0.0 else 1e-300
            else:
                L[i, j] = s / L[j, j]
    y = np.zeros(6)
    for i in range(6):
        s = b[i]
        for p in range(i):
            s -= L[i, p] * y[p]
        y[i] = s / L[i, i]
    for i in range(5, -1, -1):
        s = y[i]
        for p in range(i + 1, 6):
            s -= L[p, i] * x[p]
        x[i] = s / L[i, i]


@jit
def _ray_sphere(px, py, pz, ux, uy, uz, cx, cy, cz, radius):
    """Distance along unit u from p to the sphere's surface (0 if inside, inf if missed)."""
    wx, wy, wz = px - cx, py - cy, pz - cz
    c = wx * wx + wy * wy + wz * wz - radius * radius
    if c <= 0.0:
        return 0.0
    b = wx * ux + wy * uy + wz * uz
    if b >= 0.0:
        return np.inf
    disc = b * b - c
    if disc < 0.0:
        return np.inf
    return -b - math.sqrt(disc)


@jit
def _free_path(c, R, markers, ux, uy, uz, cfg, bed, scratch):
    """How far the element can translate along unit u before any marker may touch an obstacle.

    Exact for the container; for frozen elements it uses their bounding spheres,
    so the answer never passes a contact. Capped at ``cfg.lookahead``.
    """
    column_radius, lookahead, reach = cfg.column_radius, cfg.lookahead, cfg.bounding_radius
    centres, brad, head, nxt, origin, size = bed.centres, bed.brad, bed.head, bed.nxt, bed.origin, bed.cell
    ex, ey, ez = c[0] + lookahead * ux, c[1] + lookahead * uy, c[2] + lookahead * uz
    pad = reach + 0.5 * size
    found = gather_box(
        min(c[0], ex) - pad, min(c[1], ey) - pad, min(c[2], ez) - pad,
        max(c[0], ex) + pad, max(c[1], ey) + pad, max(c[2], ez) + pad,
        head, nxt, origin, size, scratch,
    )
    if found > scratch.shape[0]:
        return 0.0
    best = lookahead
    horizontal = ux * ux + uy * uy
    # coarse first: the element's bounding sphere against theirs, the base and the wall
    if uz < 0.0:
        best = min(best, (c[2] - reach) / (-uz))
    if horizontal > 0.0:
        b = c[0] * ux + c[1] * uy
        cc = c[0] * c[0] + c[1] * c[1] - (column_radius - reach) ** 2
        best = min(best, (-b + math.sqrt(max(b * b - horizontal * cc, 0.0))) / horizontal)
    for k in range(found):
        j = scratch[k]
        best = min(best, _ray_sphere(c[0], c[1], c[2], ux, uy, uz, centres[j, 0], centres[j, 1], centres[j, 2], reach + brad[j]))
    if best > 0.0:
        return best
    # the spheres touch: per marker, which gets the last stretch before a marker can touch
    best = lookahead
    for i in range(markers.shape[0]):
        mx, my, mz = markers[i, 0], markers[i, 1], markers[i, 2]
        px = c[0] + R[0, 0] * mx + R[0, 1] * my + R[0, 2] * mz
        py = c[1] + R[1, 0] * mx + R[1, 1] * my + R[1, 2] * mz
        pz = c[2] + R[2, 0] * mx + R[2, 1] * my + R[2, 2] * mz
        if uz < 0.0:
            t = pz / (-uz)
            if t < best:
                best = t
        if horizontal > 0.0:
            b = px * ux + py * uy
            cc = px * px + py * py - column_radius * column_radius
            t = (-b + math.sqrt(max(b * b - horizontal * cc, 0.0))) / horizontal
            if t < best:
                best = t
        for k in range(found):
            j = scratch[k]
            t = _ray_sphere(px, py, pz, ux, uy, uz, centres[j, 0], centres[j, 1], centres[j, 2], brad[j])
            if t < best:
                best = t
        if best <= 0.0:
            return 0.0
    return best


@jit
def settle(c, q, mover, bed, stage, settings, stats):
    """Move one element (centre ``c``, quaternion ``q``, both updated in place) until rest or the step cap.

    ``mover`` (layout.Mover) is the moving element, ``bed`` (layout.Frozen) the
    frozen elements, ``stage`` (layout.Stage) the forces; ``settings`` and
    ``stats`` are one-element records (layout.SETTINGS, layout.STATS).
    Frozen element j is tested with its kind's penetration kernel and its own
    parameters; with ``settings.edge_check`` its edge markers are tested
    against the mover too. ``bed.surfaces[kind]`` is a kind's nearest-surface
    kernel, used by the exact contact model (``settings.exact``): for every
    neighbour it climbs from the mover's deepest marker to the deepest point
    of the mover's surface in the neighbour, and from there (or from the
    neighbour's deepest edge marker) to the deepest point of the neighbour's
    surface in the mover; a point the markers miss by more than
    ``settings.exact_tol`` is kept as a marker of its body for the rest of
    the call (packbed/kernels/exact.py).
    """
    cfg = settings[0]
    out = stats[0]
    k = cfg.stiffness
    dt = cfg.dt
    eps_s = cfg.eps_s
    eps_phi = cfg.eps_phi
    cf = cfg.cf
    cm = cfg.cm
    max_steps = cfg.max_steps
    adaptive = cfg.adaptive
    max_disp = cfg.max_disp
    column_radius = cfg.column_radius
    skin = cfg.skin
    freefall = cfg.freefall
    max_factor = cfg.max_step_factor
    radius = cfg.bounding_radius
    field_scale = cfg.field_scale
    n_fields = cfg.n_fields
    free_fall_only = cfg.free_fall_only
    edge_check = cfg.edge_check
    max_travel = cfg.max_travel
    # an adaptive step may carry a marker this far into a new contact: no deeper than the depth at
    # which that contact alone carries the stage load, or stiff contacts chatter (k = 1e5 and up)
    adaptive_travel = min(max_disp, cfg.load_travel)
    exact = cfg.exact
    exact_band = cfg.exact_band
    exact_tol = cfg.exact_tol
    markers, patch_start, patch_centre, patch_radius = mover.markers, mover.patch_start, mover.patch_centre, mover.patch_radius
    self_kind, self_params = mover.kind, mover.params
    kernels, surfaces, kinds = bed.kernels, bed.surfaces, bed.kinds
    param_store, param_start, param_len = bed.param_store, bed.param_start, bed.param_len
    centres, rots, brad, head, nxt, origin, size = bed.centres, bed.rots, bed.brad, bed.head, bed.nxt, bed.origin, bed.cell
    edges, edge_start, edge_len = bed.edges, bed.edge_start, bed.edge_len
    uniform, fields, field_params = stage.uniform, stage.fields, stage.field_params
    self_kernel = kernels[self_kind]
    n_markers = markers.shape[0]
    seeds = new_pair_seeds(256)
    seed_depth, seed_point, edge_depth, edge_point = seeds.seed_depth, seeds.seed_point, seeds.edge_depth, seeds.edge_point
    reached_slot = np.empty(256, dtype=np.int64)
    n_exact = 0
    # the exact model's found points, kept as markers of the mover and of its neighbours
    kept = new_kept()
    gen = np.zeros(6)

    R = np.empty((3, 3))
    K = np.zeros((6, 6))
    rhs = np.zeros(6)
    dq = np.zeros(6)
    scratch = np.empty(256, dtype=np.int64)
    near = np.empty(256, dtype=np.int64)
    active = np.empty(256, dtype=np.int64)
    reached = np.empty(256, dtype=np.int64)
    list_centre = np.empty(3)
    n_near = -1  # force a build

    ux, uy, uz = uniform[0], uniform[1], uniform[2]
    uniform_norm = math.sqrt(ux * ux + uy * uy + uz * uz)
    steps = 0
    skipped = 0.0
    rebuilds = 0
    sim_time = 0.0
    status = STATUS_CAPPED
    n_contacts = 0
    max_depth = 0.0
    f_norm = 0.0
    m_norm = 0.0

    while True:
        quat_to_matrix(q, R)
        # ---- neighbour list (Verlet): rebuilt once the centre moved a skin ----
        if n_near < 0 or (
            (c[0] - list_centre[0]) ** 2 + (c[1] - list_centre[1]) ** 2 + (c[2] - list_centre[2]) ** 2 >= skin * skin
        ):
            while True:
                n_near = gather_near(c[0], c[1], c[2], radius, 2.0 * skin, centres, brad, head, nxt, origin, size, scratch, near)
                if n_near >= 0:
                    break
                scratch = np.empty(-2 * n_near, dtype=np.int64)
                near = np.empty(-2 * n_near, dtype=np.int64)
                active = np.empty(-2 * n_near, dtype=np.int64)
                reached = np.empty(-2 * n_near, dtype=np.int64)
                reached_slot = np.empty(-2 * n_near, dtype=np.int64)
                seeds = new_pair_seeds(-2 * n_near)
                seed_depth, seed_point = seeds.seed_depth, seeds.seed_point
                edge_depth, edge_point = seeds.edge_depth, seeds.edge_point
            list_centre[0], list_centre[1], list_centre[2] = c[0], c[1], c[2]
            rebuilds += 1
        n_active = 0
        for m in range(n_near):
            j = near[m]
            dx, dy, dz = c[0] - centres[j, 0], c[1] - centres[j, 1], c[2] - centres[j, 2]
            limit = radius + brad[j]
            if dx * dx + dy * dy + dz * dz < limit * limit:
                active[n_active] = j
                n_active += 1
        near_base = c[2] - radius < 0.0
        near_wall = math.sqrt(c[0] * c[0] + c[1] * c[1]) + radius > column_radius

        # ---- free fall: no contact possible, constant force: jump, do not step ----
        container_clear = True
        if near_base or near_wall:  # the bounding sphere reaches the container: are the markers clear of it?
            for i in range(n_markers):
                lx, ly, lz = markers[i, 0], markers[i, 1], markers[i, 2]
                px = c[0] + R[0, 0] * lx + R[0, 1] * ly + R[0, 2] * lz
                py = c[1] + R[1, 0] * lx + R[1, 1] * ly + R[1, 2] * lz
                pz = c[2] + R[2, 0] * lx + R[2, 1] * ly + R[2, 2] * lz
                if pz <= 0.0 or px * px + py * py >= column_radius * column_radius:
                    container_clear = False
                    break
        if freefall and n_active == 0 and container_clear and n_fields == 0 and uniform_norm > 0.0:
            dirx, diry, dirz = ux / uniform_norm, uy / uniform_norm, uz / uniform_norm
            path = _free_path(c, R, markers, dirx, diry, dirz, cfg, bed, scratch)
            nominal = cf * dt * uniform_norm  # one nominal step's travel
            if adaptive:
                travel = path
            else:
                travel = math.floor(path / nominal) * nominal
            if travel >= nominal:
                c[0] += travel * dirx
                c[1] += travel * diry
                c[2] += travel * dirz
                skipped += travel / nominal
                sim_time += travel / (cf * uniform_norm)
                n_near = -1
                continue
        if free_fall_only:
            status = STATUS_FALL_ENDED
            break

        # ---- forces, moments and contact stiffness ----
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
        if n_active > 0 or near_base or near_wall or n_fields > 0:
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
                    if dx * dx + dy * dy + dz * dz < limit * limit:
                        reached[n_reached] = j
                        reached_slot[n_reached] = m
                        n_reached += 1
                patch_base = near_base and pcz - pr < 0.0
                patch_wall = near_wall and math.sqrt(pcx * pcx + pcy * pcy) + pr > column_radius
                if n_reached == 0 and not patch_base and not patch_wall and n_fields == 0:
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
            if exact:
                found_contacts, deepest = kept_contacts(k, c, R, mover, bed, active, n_active, seeds, kept, K, gen)
                n_exact += found_contacts
                max_depth = max(max_depth, deepest)
                deepest = discover(c, R, mover, bed, active, n_active, seeds, exact_band, exact_tol, kept)
                max_depth = max(max_depth, deepest)
            fx, fy, fz, mx, my, mz = gen[0], gen[1], gen[2], gen[3], gen[4], gen[5]

        f_norm = math.sqrt(fx * fx + fy * fy + fz * fz)
        m_norm = math.sqrt(mx * mx + my * my + mz * mz)
        if not (math.isfinite(f_norm) and math.isfinite(m_norm)):
            status = STATUS_NONFINITE
            break
        if cf * dt * f_norm < eps_s and cm * dt * m_norm < eps_phi:
            status = STATUS_REST
            break
        if steps >= max_steps:
            status = STATUS_CAPPED
            break

        # ---- semi-implicit step ----
        h = dt
        if adaptive:
            explicit = cf * f_norm + cm * m_norm * radius
            if explicit > 0.0:
                h = min(max(dt, adaptive_travel / explicit), max_factor * dt)
        for a in range(6):
            for b in range(a, 6):
                K[a, b] *= h
        for a in range(3):
            K[a, a] += 1.0 / cf
            K[a + 3, a + 3] += 1.0 / cm
        rhs[0], rhs[1], rhs[2] = h * fx, h * fy, h * fz
        rhs[3], rhs[4], rhs[5] = h * mx, h * my, h * mz
        _solve_spd6(K, rhs, dq)
        travel = math.sqrt(dq[0] * dq[0] + dq[1] * dq[1] + dq[2] * dq[2]) + radius * math.sqrt(
            dq[3] * dq[3] + dq[4] * dq[4] + dq[5] * dq[5]
        )
        if travel > max_travel:
            # a step longer than a thin wall or the marker spacing could carry markers through a
            # neighbour unseen; shorten it (the published parameters never come near this)
            scale = max_travel / travel
            for a in range(6):
                dq[a] *= scale
            out.travel_capped += 1
        c[0] += dq[0]
        c[1] += dq[1]
        c[2] += dq[2]
        rotate_by_vector(q, dq[3], dq[4], dq[5])
        steps += 1
        sim_time += h
        if not (math.isfinite(c[0]) and math.isfinite(c[1]) and math.isfinite(c[2]) and math.isfinite(q[0])):
            status = STATUS_NONFINITE
            break

    out.status = status
    out.steps = steps
    out.skipped = skipped
    out.contacts = n_contacts
    out.max_depth = max_depth
    out.rebuilds = rebuilds
    out.force = f_norm
    out.moment = m_norm
    out.sim_time = sim_time
    out.exact_contacts = n_exact
