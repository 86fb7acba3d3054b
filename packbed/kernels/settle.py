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
from packbed.kernels.grid import gather_box, gather_near
from packbed.kernels.rotation import quat_to_matrix, rotate_by_vector

# settings vector layout
S_STIFFNESS = 0
S_DT = 1
S_EPS_S = 2
S_EPS_PHI = 3
S_CF = 4
S_CM = 5
S_MAX_STEPS = 6
S_ADAPTIVE = 7
S_MAX_DISP = 8
S_COLUMN_RADIUS = 9
S_SKIN = 10
S_FREEFALL = 11
S_MAX_STEP_FACTOR = 12
S_BOUNDING_RADIUS = 13
S_FIELD_SCALE = 14
S_N_FIELDS = 15
S_LOOKAHEAD = 16
S_FREE_FALL_ONLY = 17  # return once free fall ends (lets the caller time the fall apart)
S_EDGE_CHECK = 18  # also test frozen neighbours' edge markers against the mover
S_MAX_TRAVEL = 19  # hard cap on a marker's travel in one step (no tunnelling through thin walls)
S_LOAD_TRAVEL = 20  # stage load / k: the depth at which a new contact carries the whole load
S_EXACT = 21  # exact contact model: add each neighbour pair's deepest surface points to the markers
S_EXACT_BAND = 22  # exact model: climb from the best marker if it lies no further than this outside
S_EXACT_TOL = 23  # exact model: stop a climb once its step is below this length
N_SETTINGS = 24

# stats vector layout
T_STATUS = 0  # 0 at rest, 1 step cap, 2 non-finite state
T_STEPS = 1  # steps taken
T_SKIPPED = 2  # nominal steps replaced by free-fall jumps
T_CONTACTS = 3  # marker contacts in the last step
T_MAX_DEPTH = 4  # deepest marker penetration in the last step
T_REBUILDS = 5  # neighbour-list rebuilds
T_FORCE = 6  # |F| at the end
T_MOMENT = 7  # |M| at the end
T_SIM_TIME = 8  # model time elapsed (sum of step sizes)
T_TRAVEL_CAPPED = 9  # steps shortened to the travel cap
T_EXACT_CONTACTS = 10  # exact-model contacts in the last step
N_STATS = 11

#: Most points the exact contact model adds to an element's markers (and to its neighbours') per stage.
MAX_EXTRA = 64

#: Half-width of the central differences that give an exact contact's normal (Dp).
NORMAL_PROBE = 1e-4

STATUS_REST = 0
STATUS_CAPPED = 1
STATUS_NONFINITE = 2
STATUS_FALL_ENDED = 3  # only with S_FREE_FALL_ONLY


@jit
def _add_contact(k, depth, nx, ny, nz, ax, ay, az, K):
    """Accumulate k * J J^T, J = [n, a x n], into the upper triangle of K; return the reaction."""
    mx = ay * nz - az * ny
    my = az * nx - ax * nz
    mz = ax * ny - ay * nx
    j0, j1, j2, j3, j4, j5 = nx, ny, nz, mx, my, mz
    K[0, 0] += k * j0 * j0
    K[0, 1] += k * j0 * j1
    K[0, 2] += k * j0 * j2
    K[0, 3] += k * j0 * j3
    K[0, 4] += k * j0 * j4
    K[0, 5] += k * j0 * j5
    K[1, 1] += k * j1 * j1
    K[1, 2] += k * j1 * j2
    K[1, 3] += k * j1 * j3
    K[1, 4] += k * j1 * j4
    K[1, 5] += k * j1 * j5
    K[2, 2] += k * j2 * j2
    K[2, 3] += k * j2 * j3
    K[2, 4] += k * j2 * j4
    K[2, 5] += k * j2 * j5
    K[3, 3] += k * j3 * j3
    K[3, 4] += k * j3 * j4
    K[3, 5] += k * j3 * j5
    K[4, 4] += k * j4 * j4
    K[4, 5] += k * j4 * j5
    K[5, 5] += k * j5 * j5
    return k * depth * nx, k * depth * ny, k * depth * nz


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
def _free_path(c, R, markers, ux, uy, uz, column_radius, lookahead, reach, centres, brad, head, nxt, origin, size, scratch):
    """How far the element can translate along unit u before any marker may touch an obstacle.

    Exact for the container; for frozen elements it uses their bounding spheres,
    so the answer never passes a contact. Capped at ``lookahead``.
    """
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
def _depth_in(kernels, kind, params, centre, rot, px, py, pz):
    """Signed depth of world point p in a solid placed at (centre, rot), and its outward normal, world frame."""
    wx, wy, wz = px - centre[0], py - centre[1], pz - centre[2]
    lx = rot[0, 0] * wx + rot[1, 0] * wy + rot[2, 0] * wz
    ly = rot[0, 1] * wx + rot[1, 1] * wy + rot[2, 1] * wz
    lz = rot[0, 2] * wx + rot[1, 2] * wy + rot[2, 2] * wz
    depth, nx, ny, nz = kernels[kind](lx, ly, lz, params)
    return (
        depth,
        rot[0, 0] * nx + rot[0, 1] * ny + rot[0, 2] * nz,
        rot[1, 0] * nx + rot[1, 1] * ny + rot[1, 2] * nz,
        rot[2, 0] * nx + rot[2, 1] * ny + rot[2, 2] * nz,
    )


@jit
def _climb(surfaces, s_kind, s_params, s_centre, s_rot, kernels, t_kind, t_params, t_centre, t_rot,
           lx, ly, lz, step, tol, out):
    """The deepest point of solid S's surface inside solid T, climbing from S's surface point l (S's frame).

    Each trial moves the point a step into T (against T's outward normal) and back
    onto S's surface (S's nearest-surface kernel); a trial that gets deeper is kept,
    one that does not halves the step, until the step is below ``tol``. This is a
    local search: it finds the overlap's deepest point near the seed, to within
    ``tol``, wherever that lies between markers (on a rim, a face or a crossing
    of two rims). Returns the depth; ``out`` gets the point and T's outward
    normal there, both world frame.
    """
    px = s_centre[0] + s_rot[0, 0] * lx + s_rot[0, 1] * ly + s_rot[0, 2] * lz
    py = s_centre[1] + s_rot[1, 0] * lx + s_rot[1, 1] * ly + s_rot[1, 2] * lz
    pz = s_centre[2] + s_rot[2, 0] * lx + s_rot[2, 1] * ly + s_rot[2, 2] * lz
    depth, nx, ny, nz = _depth_in(kernels, t_kind, t_params, t_centre, t_rot, px, py, pz)
    for _ in range(200):
        if step < tol:
            break
        # T's inward direction in S's frame
        ux = -(s_rot[0, 0] * nx + s_rot[1, 0] * ny + s_rot[2, 0] * nz)
        uy = -(s_rot[0, 1] * nx + s_rot[1, 1] * ny + s_rot[2, 1] * nz)
        uz = -(s_rot[0, 2] * nx + s_rot[1, 2] * ny + s_rot[2, 2] * nz)
        if ux == 0.0 and uy == 0.0 and uz == 0.0:
            break  # a kernel that gives no direction outside: nothing to climb
        sx, sy, sz = surfaces[s_kind](lx + step * ux, ly + step * uy, lz + step * uz, s_params)
        qx = s_centre[0] + s_rot[0, 0] * sx + s_rot[0, 1] * sy + s_rot[0, 2] * sz
        qy = s_centre[1] + s_rot[1, 0] * sx + s_rot[1, 1] * sy + s_rot[1, 2] * sz
        qz = s_centre[2] + s_rot[2, 0] * sx + s_rot[2, 1] * sy + s_rot[2, 2] * sz
        d2, mx, my, mz = _depth_in(kernels, t_kind, t_params, t_centre, t_rot, qx, qy, qz)
        if d2 > depth:
            lx, ly, lz, px, py, pz = sx, sy, sz, qx, qy, qz
            depth, nx, ny, nz = d2, mx, my, mz
        else:
            step *= 0.5
    # The normal by central differences of T's depth: where the deepest point sits on an edge of T
    # (two faces meet, and the kernel's face normal flips with the last digits of the search) this
    # gives their blend, which turns smoothly with the pose; on a face it is the face normal.
    gx = _depth_in(kernels, t_kind, t_params, t_centre, t_rot, px + NORMAL_PROBE, py, pz)[0] - _depth_in(
        kernels, t_kind, t_params, t_centre, t_rot, px - NORMAL_PROBE, py, pz)[0]
    gy = _depth_in(kernels, t_kind, t_params, t_centre, t_rot, px, py + NORMAL_PROBE, pz)[0] - _depth_in(
        kernels, t_kind, t_params, t_centre, t_rot, px, py - NORMAL_PROBE, pz)[0]
    gz = _depth_in(kernels, t_kind, t_params, t_centre, t_rot, px, py, pz + NORMAL_PROBE)[0] - _depth_in(
        kernels, t_kind, t_params, t_centre, t_rot, px, py, pz - NORMAL_PROBE)[0]
    g = math.sqrt(gx * gx + gy * gy + gz * gz)
    if g > 0.0:
        nx, ny, nz = -gx / g, -gy / g, -gz / g
    out[0], out[1], out[2] = px, py, pz
    out[3], out[4], out[5] = nx, ny, nz
    return depth


@jit
def settle(
    c, q, markers, uniform, fields, field_params,
    kernels, kinds, params, centres, rots, brad, head, nxt, origin, size,
    edges, edge_start, self_kind, self_params,
    patch_start, patch_centre, patch_radius,
    surfaces, settings, stats,
):
    """Move one element (centre ``c``, quaternion ``q``, both updated in place) until rest or the step cap.

    ``kernels[kinds[j]]`` is the penetration kernel of frozen element j with
    parameters ``params[j]``; ``fields[f]`` with ``field_params[f]`` the f-th
    field force. ``edges[edge_start[kind]:edge_start[kind + 1]]`` are the edge
    markers of a kind (local frame), tested against the mover (kind
    ``self_kind``, parameters ``self_params``) when S_EDGE_CHECK is set.
    The markers are grouped in patches (``markers[patch_start[p]:patch_start[p + 1]]``
    lie within ``patch_radius[p]`` of ``patch_centre[p]``, local frame), so a step
    tests only the markers of patches that reach a neighbour or the container.
    ``surfaces[kind]`` is a kind's nearest-surface kernel, used by the exact
    contact model (S_EXACT): for every neighbour it climbs from the mover's
    deepest marker to the deepest point of the mover's surface in the neighbour,
    and from there (or from the neighbour's deepest edge marker) to the deepest
    point of the neighbour's surface in the mover, and adds both as contacts
    with the depth the markers do not feel (the found depth less the pair's
    deepest marker depth).
    ``settings`` and ``stats`` follow the S_* and T_* layouts.
    """
    k = settings[S_STIFFNESS]
    dt = settings[S_DT]
    eps_s = settings[S_EPS_S]
    eps_phi = settings[S_EPS_PHI]
    cf = settings[S_CF]
    cm = settings[S_CM]
    max_steps = int(settings[S_MAX_STEPS])
    adaptive = settings[S_ADAPTIVE] != 0.0
    max_disp = settings[S_MAX_DISP]
    column_radius = settings[S_COLUMN_RADIUS]
    skin = settings[S_SKIN]
    freefall = settings[S_FREEFALL] != 0.0
    max_factor = settings[S_MAX_STEP_FACTOR]
    radius = settings[S_BOUNDING_RADIUS]
    field_scale = settings[S_FIELD_SCALE]
    n_fields = int(settings[S_N_FIELDS])
    lookahead = settings[S_LOOKAHEAD]
    free_fall_only = settings[S_FREE_FALL_ONLY] != 0.0
    edge_check = settings[S_EDGE_CHECK] != 0.0
    max_travel = settings[S_MAX_TRAVEL]
    # an adaptive step may carry a marker this far into a new contact: no deeper than the depth at
    # which that contact alone carries the stage load, or stiff contacts chatter (k = 1e5 and up)
    adaptive_travel = min(max_disp, settings[S_LOAD_TRAVEL])
    self_kernel = kernels[self_kind]
    n_markers = markers.shape[0]
    exact = settings[S_EXACT] != 0.0
    exact_band = settings[S_EXACT_BAND]
    exact_tol = settings[S_EXACT_TOL]
    seed_depth = np.empty(256)
    seed_marker = np.empty(256, dtype=np.int64)
    edge_depth = np.empty(256)
    edge_marker = np.empty(256, dtype=np.int64)
    reached_slot = np.empty(256, dtype=np.int64)
    found = np.empty(6)
    n_exact = 0
    climb_tol = 1e-3 * exact_tol
    extra = np.empty((MAX_EXTRA, 3))
    extra_frozen = np.empty((MAX_EXTRA, 3))
    extra_owner = np.empty(MAX_EXTRA, dtype=np.int64)
    n_extra = 0
    n_extra_frozen = 0
    added = 0
    added_frozen = 0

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
                seed_depth = np.empty(-2 * n_near)
                seed_marker = np.empty(-2 * n_near, dtype=np.int64)
                edge_depth = np.empty(-2 * n_near)
                edge_marker = np.empty(-2 * n_near, dtype=np.int64)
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
            path = _free_path(
                c, R, markers, dirx, diry, dirz, column_radius, lookahead, radius,
                centres, brad, head, nxt, origin, size, scratch,
            )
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
                edge_marker[m] = -1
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
                        depth, nlx, nly, nlz = kernels[kinds[j]](qx, qy, qz, params[j])
                        if exact and depth > seed_depth[reached_slot[m]]:
                            seed_depth[reached_slot[m]] = depth
                            seed_marker[reached_slot[m]] = i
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
            if edge_check:
                # a frozen edge inside the mover pushes the mover away along its own face normal
                for m in range(n_active):
                    j = active[m]
                    for e in range(edge_start[kinds[j]], edge_start[kinds[j] + 1]):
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
                            edge_marker[m] = e
                        if depth > 0.0:
                            nwx = -(R[0, 0] * nlx + R[0, 1] * nly + R[0, 2] * nlz)
                            nwy = -(R[1, 0] * nlx + R[1, 1] * nly + R[1, 2] * nlz)
                            nwz = -(R[2, 0] * nlx + R[2, 1] * nly + R[2, 2] * nlz)
                            gx, gy, gz = _add_contact(k, depth, nwx, nwy, nwz, ax, ay, az, K)
                            fx += gx
                            fy += gy
                            fz += gz
                            mx += ay * gz - az * gy
                            my += az * gx - ax * gz
                            mz += ax * gy - ay * gx
                            n_contacts += 1
                            max_depth = max(max_depth, depth)
            if exact:
                # points the climbs found earlier are markers from then on: the mover's, tested in every
                # neighbour, and the neighbours', tested in the mover (as the edge check tests edges)
                for x in range(n_extra):
                    lx, ly, lz = extra[x, 0], extra[x, 1], extra[x, 2]
                    ax = R[0, 0] * lx + R[0, 1] * ly + R[0, 2] * lz
                    ay = R[1, 0] * lx + R[1, 1] * ly + R[1, 2] * lz
                    az = R[2, 0] * lx + R[2, 1] * ly + R[2, 2] * lz
                    for m in range(n_active):
                        j = active[m]
                        depth, nwx, nwy, nwz = _depth_in(kernels, kinds[j], params[j], centres[j], rots[j],
                                                         c[0] + ax, c[1] + ay, c[2] + az)
                        if depth > seed_depth[m]:
                            seed_depth[m] = depth
                        if depth > 0.0:
                            gx, gy, gz = _add_contact(k, depth, nwx, nwy, nwz, ax, ay, az, K)
                            fx += gx
                            fy += gy
                            fz += gz
                            mx += ay * gz - az * gy
                            my += az * gx - ax * gz
                            mz += ax * gy - ay * gx
                            n_exact += 1
                            max_depth = max(max_depth, depth)
                for m in range(n_active):
                    j = active[m]
                    for x in range(n_extra_frozen):
                        if extra_owner[x] != j:
                            continue
                        ex, ey, ez = extra_frozen[x, 0], extra_frozen[x, 1], extra_frozen[x, 2]
                        px = centres[j, 0] + rots[j, 0, 0] * ex + rots[j, 0, 1] * ey + rots[j, 0, 2] * ez
                        py = centres[j, 1] + rots[j, 1, 0] * ex + rots[j, 1, 1] * ey + rots[j, 1, 2] * ez
                        pz = centres[j, 2] + rots[j, 2, 0] * ex + rots[j, 2, 1] * ey + rots[j, 2, 2] * ez
                        depth, nwx, nwy, nwz = _depth_in(kernels, self_kind, self_params, c, R, px, py, pz)
                        if depth > edge_depth[m]:
                            edge_depth[m] = depth
                        if depth > 0.0:
                            ax, ay, az = px - c[0], py - c[1], pz - c[2]
                            gx, gy, gz = _add_contact(k, depth, -nwx, -nwy, -nwz, ax, ay, az, K)
                            fx += gx
                            fy += gy
                            fz += gz
                            mx += ay * gz - az * gy
                            my += az * gx - ax * gz
                            mz += ax * gy - ay * gx
                            n_exact += 1
                            max_depth = max(max_depth, depth)
                # discovery: each pair's deepest surface points; one that the markers miss by more than
                # the tolerance becomes a marker. Its force is then a marker's, linear in the pose, which
                # keeps the step's linearisation exact (a contact that slides with the search does not).
                for m in range(n_active):
                    j = active[m]
                    kj = kinds[j]
                    felt = max(seed_depth[m], edge_depth[m], 0.0)
                    seeded = False
                    if seed_depth[m] > -exact_band:
                        i = seed_marker[m]
                        depth = _climb(surfaces, self_kind, self_params, c, R, kernels, kj, params[j], centres[j],
                                       rots[j], markers[i, 0], markers[i, 1], markers[i, 2], exact_band, climb_tol, found)
                        if depth > felt + exact_tol:
                            # a ring buffer: points left behind by a sliding contact make room for new ones
                            slot = added % MAX_EXTRA
                            wx, wy, wz = found[0] - c[0], found[1] - c[1], found[2] - c[2]
                            extra[slot, 0] = R[0, 0] * wx + R[1, 0] * wy + R[2, 0] * wz
                            extra[slot, 1] = R[0, 1] * wx + R[1, 1] * wy + R[2, 1] * wz
                            extra[slot, 2] = R[0, 2] * wx + R[1, 2] * wy + R[2, 2] * wz
                            added += 1
                            n_extra = min(added, MAX_EXTRA)
                            max_depth = max(max_depth, depth)
                        # j's surface nearest the point found: where j's surface runs through the mover
                        wx, wy, wz = found[0] - centres[j, 0], found[1] - centres[j, 1], found[2] - centres[j, 2]
                        ex, ey, ez = surfaces[kj](
                            rots[j, 0, 0] * wx + rots[j, 1, 0] * wy + rots[j, 2, 0] * wz,
                            rots[j, 0, 1] * wx + rots[j, 1, 1] * wy + rots[j, 2, 1] * wz,
                            rots[j, 0, 2] * wx + rots[j, 1, 2] * wy + rots[j, 2, 2] * wz,
                            params[j],
                        )
                        seeded = True
                    if edge_depth[m] > -exact_band and edge_marker[m] >= 0:
                        e = edge_marker[m]
                        if not seeded:
                            ex, ey, ez = edges[e, 0], edges[e, 1], edges[e, 2]
                            seeded = True
                        else:
                            # of the two seeds, climb from the deeper
                            px = centres[j, 0] + rots[j, 0, 0] * ex + rots[j, 0, 1] * ey + rots[j, 0, 2] * ez
                            py = centres[j, 1] + rots[j, 1, 0] * ex + rots[j, 1, 1] * ey + rots[j, 1, 2] * ez
                            pz = centres[j, 2] + rots[j, 2, 0] * ex + rots[j, 2, 1] * ey + rots[j, 2, 2] * ez
                            if _depth_in(kernels, self_kind, self_params, c, R, px, py, pz)[0] < edge_depth[m]:
                                ex, ey, ez = edges[e, 0], edges[e, 1], edges[e, 2]
                    if seeded:
                        depth = _climb(surfaces, kj, params[j], centres[j], rots[j], kernels, self_kind, self_params,
                                       c, R, ex, ey, ez, exact_band, climb_tol, found)
                        if depth > felt + exact_tol:
                            slot = added_frozen % MAX_EXTRA
                            wx, wy, wz = found[0] - centres[j, 0], found[1] - centres[j, 1], found[2] - centres[j, 2]
                            extra_frozen[slot, 0] = rots[j, 0, 0] * wx + rots[j, 1, 0] * wy + rots[j, 2, 0] * wz
                            extra_frozen[slot, 1] = rots[j, 0, 1] * wx + rots[j, 1, 1] * wy + rots[j, 2, 1] * wz
                            extra_frozen[slot, 2] = rots[j, 0, 2] * wx + rots[j, 1, 2] * wy + rots[j, 2, 2] * wz
                            extra_owner[slot] = j
                            added_frozen += 1
                            n_extra_frozen = min(added_frozen, MAX_EXTRA)
                            max_depth = max(max_depth, depth)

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
            stats[T_TRAVEL_CAPPED] += 1.0
        c[0] += dq[0]
        c[1] += dq[1]
        c[2] += dq[2]
        rotate_by_vector(q, dq[3], dq[4], dq[5])
        steps += 1
        sim_time += h
        if not (math.isfinite(c[0]) and math.isfinite(c[1]) and math.isfinite(c[2]) and math.isfinite(q[0])):
            status = STATUS_NONFINITE
            break

    stats[T_STATUS] = status
    stats[T_STEPS] = steps
    stats[T_SKIPPED] = skipped
    stats[T_CONTACTS] = n_contacts
    stats[T_MAX_DEPTH] = max_depth
    stats[T_REBUILDS] = rebuilds
    stats[T_FORCE] = f_norm
    stats[T_MOMENT] = m_norm
    stats[T_SIM_TIME] = sim_time
    stats[T_EXACT_CONTACTS] = n_exact
