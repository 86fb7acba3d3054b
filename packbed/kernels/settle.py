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

:func:`settle` is the loop; each piece is a compiled function of its own
module: the neighbour list (kernels/neighbours.py), the free-fall jump
(kernels/freefall.py), the contact assembly of F, M and K
(kernels/assembly.py), the step and the rest test (kernels/step.py).
"""

from __future__ import annotations

import math

import numpy as np

from packbed.kernels._jit import jit
from packbed.kernels.assembly import assemble_contacts
from packbed.kernels.freefall import free_fall_travel, markers_clear
from packbed.kernels.neighbours import (
    INITIAL_SIZE,
    active_neighbours,
    invalidate,
    neighbours_stale,
    new_neighbour_list,
    rebuild_neighbours,
)
from packbed.kernels.rotation import quat_to_matrix, rotate_by_vector
from packbed.kernels.step import (
    CYCLE_WINDOW,
    REVERSAL_STREAK,
    at_rest,
    cap_travel,
    explicit_step,
    going_round,
    reversal,
    semi_implicit_step,
    step_size,
    stretched_step,
    travel_of,
)

# the records' layouts and the statuses, where tests and the engine have always found them
from packbed.kernels.layout import (  # noqa: F401
    STATUS_CAPPED,
    STATUS_NONFINITE,
    STATUS_REST,
    ContactSeam,
    Frozen,
    Mover,
    Stage,
    new_memory,
    new_pair_seeds,
    new_settings,
    new_stats,
)


@jit
def settle(c, q, mover, bed, stage, contact, settings, stats):
    """Move one element (centre ``c``, quaternion ``q``, both updated in place) until rest or the step cap.

    ``mover`` (layout.Mover) is the moving element, ``bed`` (layout.Frozen) the
    frozen elements, ``stage`` (layout.Stage) the forces, ``contact``
    (layout.ContactSeam) the contact model's compiled function and parameters;
    ``settings`` and ``stats`` are one-element records (layout.SETTINGS,
    layout.STATS). Frozen element j is tested with its kind's penetration
    kernel and its own parameters; with ``settings.edge_check`` its edge
    markers are tested against the mover too; then the contact model adds its
    own contacts (packbed/plugin/contact_model.py; the exact model's in
    plugins/packbed_plugins/contact_exact.py).
    """
    cfg = settings[0]
    out = stats[0]
    cf = cfg.cf
    radius = cfg.bounding_radius
    column_radius = cfg.column_radius
    markers = mover.markers
    uniform = stage.uniform
    ux, uy, uz = uniform[0], uniform[1], uniform[2]
    uniform_norm = math.sqrt(ux * ux + uy * uy + uz * uz)
    n_state = stage.state_params.shape[0]  # state-aware field forces (plugin.STATE_FIELD_FORCE_SIGNATURE)
    # their state: velocity (the last step's centre displacement / its time), orientation, model time
    motion = np.zeros(8)

    neighbours = new_neighbour_list(INITIAL_SIZE)
    seeds = new_pair_seeds(INITIAL_SIZE)
    memory = new_memory(max(cfg.contact_memory, 1))  # the contact model's, for this call
    R = np.empty((3, 3))
    K = np.zeros((6, 6))
    gen = np.zeros(6)
    dq = np.zeros(6)
    work = np.empty((7, 6))  # the step's factorisation
    saved = np.empty((7, 6))  # the step's K and [F ; M], for a lengthened step
    last = np.zeros(6)  # the step before, for the reversal test
    have_last = False
    h_limit = np.inf  # the longest step the reversal test still allows (kernels/step.py, reversal)
    reversals = 0
    streak = 0  # consecutive steps that reversed the step before without shrinking
    # the progress test's window: where it started, the path since and its longest step
    window_c = np.empty(3)
    window_q = np.empty(4)
    window_steps = 0
    window_path = 0.0
    window_h = 0.0

    steps = 0
    skipped = 0.0
    rebuilds = 0
    sim_time = 0.0
    status = STATUS_CAPPED
    n_contacts = 0
    n_exact = 0
    max_depth = 0.0
    f_norm = 0.0
    m_norm = 0.0

    # the grid queries' box, grown by a hair so that rounding in the query's own box never escapes it
    hair = 1e-9 * (1.0 + bed.cell + column_radius)
    env = np.array([np.inf, np.inf, np.inf, -np.inf, -np.inf, -np.inf])
    near_box = radius + 2.0 * cfg.skin + bed.reach + hair  # rebuild_neighbours' query
    path_pad = radius + bed.reach + hair  # free_path's

    while True:
        quat_to_matrix(q, R)
        if neighbours_stale(c, cfg.skin, neighbours):
            _grow_box(env, c[0] - near_box, c[1] - near_box, c[2] - near_box, c[0] + near_box, c[1] + near_box,
                      c[2] + near_box)
            neighbours = rebuild_neighbours(c, radius, cfg.skin, bed, neighbours)
            rebuilds += 1
            if seeds.seed_depth.shape[0] < neighbours.near.shape[0]:
                seeds = new_pair_seeds(neighbours.near.shape[0])
        n_active = active_neighbours(c, radius, bed, neighbours)
        near_base = c[2] - radius < 0.0
        near_wall = math.sqrt(c[0] * c[0] + c[1] * c[1]) + radius > column_radius

        # free fall: no contact possible, constant force: jump, do not step
        if cfg.freefall and n_active == 0 and cfg.n_fields == 0 and n_state == 0 and uniform_norm > 0.0 and (
            not (near_base or near_wall) or markers_clear(c, R, markers, column_radius)
        ):
            dirx, diry, dirz = ux / uniform_norm, uy / uniform_norm, uz / uniform_norm
            nominal = cf * cfg.dt * uniform_norm  # one nominal step's travel
            ex, ey, ez = c[0] + cfg.lookahead * dirx, c[1] + cfg.lookahead * diry, c[2] + cfg.lookahead * dirz
            _grow_box(env, min(c[0], ex) - path_pad, min(c[1], ey) - path_pad, min(c[2], ez) - path_pad,
                      max(c[0], ex) + path_pad, max(c[1], ey) + path_pad, max(c[2], ez) + path_pad)
            travel = free_fall_travel(c, R, markers, dirx, diry, dirz, nominal, cfg, bed, neighbours.scratch)
            if travel > 0.0:
                c[0] += travel * dirx
                c[1] += travel * diry
                c[2] += travel * dirz
                skipped += travel / nominal
                sim_time += travel / (cf * uniform_norm)
                invalidate(neighbours)
                have_last = False  # a jump is no step: the reversal test starts again
                streak = 0
                window_steps = 0
                continue

        if n_state > 0:
            motion[3], motion[4], motion[5], motion[6] = q[0], q[1], q[2], q[3]
            motion[7] = sim_time
        n_contacts, n_exact, max_depth = assemble_contacts(
            c, R, mover, bed, stage, settings, neighbours, n_active, near_base, near_wall, seeds, contact, memory, K, gen,
            motion
        )
        f_norm = math.sqrt(gen[0] * gen[0] + gen[1] * gen[1] + gen[2] * gen[2])
        m_norm = math.sqrt(gen[3] * gen[3] + gen[4] * gen[4] + gen[5] * gen[5])
        if not (math.isfinite(f_norm) and math.isfinite(m_norm)):
            status = STATUS_NONFINITE
            break
        if at_rest(f_norm, m_norm, cfg):
            status = STATUS_REST
            break
        if steps >= cfg.max_steps:
            status = STATUS_CAPPED
            break

        h = min(step_size(cfg, f_norm, m_norm), h_limit)
        if cfg.explicit:
            h = explicit_step(gen, h, n_contacts + n_exact, cfg, dq)
        elif cfg.adaptive and cfg.solved_sizing:
            h = stretched_step(K, gen, h, min(cfg.max_step_factor * cfg.dt, h_limit),
                               min(cfg.max_disp, cfg.load_travel), cf, cfg.cm, radius, dq, work, saved)
        else:
            semi_implicit_step(K, gen, h, cf, cfg.cm, dq, work)
        if cap_travel(dq, radius, cfg.max_travel):
            out.travel_capped += 1
        if cfg.adaptive:
            streak = streak + 1 if have_last and reversal(dq, last, radius) else 0
            if streak >= REVERSAL_STREAK:
                # steps going back and forth undiminished: the long step has lost its stability
                # (docs/engine.md, "Step reversals"); halve it for the rest of this stage, never below dt
                h_limit = max(cfg.dt, 0.5 * h)
                reversals += 1
                streak = 0
            for a in range(6):
                last[a] = dq[a]
            have_last = True
        if cfg.adaptive:
            if window_steps == 0:
                window_c[0], window_c[1], window_c[2] = c[0], c[1], c[2]
                window_q[0], window_q[1], window_q[2], window_q[3] = q[0], q[1], q[2], q[3]
                window_path = 0.0
                window_h = 0.0
            window_path += travel_of(dq, radius)
            window_h = max(window_h, h)
            window_steps += 1
        c[0] += dq[0]
        c[1] += dq[1]
        c[2] += dq[2]
        rotate_by_vector(q, dq[3], dq[4], dq[5])
        if n_state > 0 and h > 0.0:
            motion[0], motion[1], motion[2] = dq[0] / h, dq[1] / h, dq[2] / h
        steps += 1
        if cfg.adaptive and window_steps == CYCLE_WINDOW:
            window_steps = 0
            if going_round(window_path, c, q, window_c, window_q, radius):
                # a long way round to nearly where it was: a cycle through contacts that appear inside its long
                # steps, too long for the reversal test (docs/engine.md, "Step reversals"); halve its longest step
                h_limit = max(cfg.dt, 0.5 * window_h)
                reversals += 1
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
    out.reversals = reversals
    out.env_lo_x, out.env_lo_y, out.env_lo_z = env[0], env[1], env[2]
    out.env_hi_x, out.env_hi_y, out.env_hi_z = env[3], env[4], env[5]


@jit
def _grow_box(env, lo_x, lo_y, lo_z, hi_x, hi_y, hi_z):
    env[0] = min(env[0], lo_x)
    env[1] = min(env[1], lo_y)
    env[2] = min(env[2], lo_z)
    env[3] = max(env[3], hi_x)
    env[4] = max(env[4], hi_y)
    env[5] = max(env[5], hi_z)
