"""The exact contact model (settle.contact: exact): markers, plus each pair's deepest surface points.

The markers feel an overlap only where one lies. For every neighbour of the
moving element, :func:`discover` climbs from the deepest marker over the
surface to the deepest point of either body's surface in the other; a point
the markers miss by more than the tolerance is kept as a marker of its body
for the rest of the stage, and :func:`kept_contacts` gives the contacts of
the kept points at every step. Kept as markers, their reactions are linear in
the pose, as the semi-implicit step assumes (docs/engine.md).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from packbed.plugin.contact_model import ContactModel
from packbed.kernels._jit import jit_inline
from packbed.kernels.api import element_params, push
from packbed.config.schema import Param

#: Most points kept per stage, on the mover and on its neighbours each (ring buffers: the oldest,
#: left behind by a sliding contact, make room).
MAX_KEPT = 64

#: A climb ends when its step is below this share of the tolerance.
CLIMB_RESOLUTION = 1e-3

#: Trials a pair's climb makes per step. Each goes on from the point and step where the pair's climb stopped
#: the step before (its step at least as long as the mover's travel since), so over a few steps it converges
#: as far as a climb from scratch at every step, at a fraction of the trials: the mover moves little per step.
#: Fewer than 4 find the points late (mean overlap a fifth higher); more cost time and gain nothing measurable
#: (docs/engine.md, "Where a settle step's time goes").
TRACK_TRIALS = 4

# memory.scratch: [0:4] a climb's point and final step; [7] 1 once the mover's pose is noted, [8:11]
# and [11:20] its centre and rotation at the last call
_POSED, _CENTRE, _ROTATION = 7, 8, 11
# memory.pairs, a row per neighbour: [0] its index, [1:4] and [4] the mover's climb point (its frame) and
# step (0: none yet), [5:8] and [8] the same for the neighbour's climb (the neighbour's frame)
_PAIR, _MOVER_POINT, _FROZEN_POINT = 0, 1, 5

# Every kernel below runs at every step and allocates nothing: compiled without reference counting
# (jit_inline), a call no longer pays an atomic increment and decrement per array it is handed or slices
# (centres[j], rots[j], a neighbour's parameters), which took about a sixth of an exact fill.


@jit_inline
def depth_in(kernels, kind, params, centre, rot, px, py, pz):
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


@jit_inline
def climb(surfaces, s_kind, s_params, s_centre, s_rot, kernels, t_kind, t_params, t_centre, t_rot,
           lx, ly, lz, step, tol, iterations, out):
    """The deepest point of solid S's surface inside solid T, climbing from S's surface point l (S's frame).

    Each trial moves the point a step into T (against T's outward normal) and back
    onto S's surface (S's nearest-surface kernel); a trial that gets deeper is kept,
    one that does not halves the step, until the step is below ``tol``. This is a
    local search: it finds the overlap's deepest point near the seed, to within
    ``tol``, wherever that lies between markers (on a rim, a face or a crossing
    of two rims). Returns the depth; ``out`` gets the point (world frame) and ``out[3]`` the step it
    stopped at (below ``tol`` once it has converged; a climb out of ``iterations`` goes on from there at
    the next step). No normal: a point kept is pushed along T's kernel normal wherever it then lies
    (:func:`kept_contacts`).
    """
    px = s_centre[0] + s_rot[0, 0] * lx + s_rot[0, 1] * ly + s_rot[0, 2] * lz
    py = s_centre[1] + s_rot[1, 0] * lx + s_rot[1, 1] * ly + s_rot[1, 2] * lz
    pz = s_centre[2] + s_rot[2, 0] * lx + s_rot[2, 1] * ly + s_rot[2, 2] * lz
    depth, nx, ny, nz = depth_in(kernels, t_kind, t_params, t_centre, t_rot, px, py, pz)
    for _ in range(iterations):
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
        d2, mx, my, mz = depth_in(kernels, t_kind, t_params, t_centre, t_rot, qx, qy, qz)
        if d2 > depth:
            lx, ly, lz, px, py, pz = sx, sy, sz, qx, qy, qz
            depth, nx, ny, nz = d2, mx, my, mz
        else:
            step *= 0.5
    out[0], out[1], out[2] = px, py, pz
    out[3] = step
    return depth


@jit_inline
def kept_contacts(k, c, R, radius, mover, bed, active, n_active, seeds, band, kept, K, gen):
    """Contacts at the points kept so far; returns (contacts, deepest). A kept point deeper than a
    pair's seed becomes the seed.

    The mover's kept points are tested in every neighbour, the neighbours' in the
    mover (as the edge check tests edge markers).
    """
    kernels, kinds, centres, rots, brad = bed.kernels, bed.kinds, bed.centres, bed.rots, bed.brad
    self_kind, self_params = mover.kind, mover.params
    seed_depth, seed_point, edge_depth, edge_point = seeds.seed_depth, seeds.seed_point, seeds.edge_depth, seeds.edge_point
    kept_frozen, kept_owner = kept.frozen, kept.owner
    n_kept = min(kept.count[0], kept.mover.shape[0])
    n_kept_frozen = min(kept.count[1], kept.frozen.shape[0])
    kept_mover = kept.mover
    # a point further than ``band`` outside a body's bounding sphere is no contact and no seed that counts
    # (discover climbs from seeds within band), so it is not tested at all
    mover_reach = radius + band
    contacts = 0
    deepest = 0.0
    for x in range(n_kept):
        lx, ly, lz = kept_mover[x, 0], kept_mover[x, 1], kept_mover[x, 2]
        ax = R[0, 0] * lx + R[0, 1] * ly + R[0, 2] * lz
        ay = R[1, 0] * lx + R[1, 1] * ly + R[1, 2] * lz
        az = R[2, 0] * lx + R[2, 1] * ly + R[2, 2] * lz
        px, py, pz = c[0] + ax, c[1] + ay, c[2] + az
        for m in range(n_active):
            j = active[m]
            dx, dy, dz = px - centres[j, 0], py - centres[j, 1], pz - centres[j, 2]
            reach = brad[j] + band
            if dx * dx + dy * dy + dz * dz >= reach * reach:
                continue
            depth, nwx, nwy, nwz = depth_in(kernels, kinds[j], element_params(bed, j), centres[j], rots[j], px, py, pz)
            if depth > seed_depth[m]:
                seed_depth[m] = depth
                seed_point[m, 0], seed_point[m, 1], seed_point[m, 2] = lx, ly, lz
            if depth > 0.0:
                push(k, depth, nwx, nwy, nwz, ax, ay, az, K, gen)
                contacts += 1
                deepest = max(deepest, depth)
    for m in range(n_active):
        j = active[m]
        for x in range(n_kept_frozen):
            if kept_owner[x] != j:
                continue
            ex, ey, ez = kept_frozen[x, 0], kept_frozen[x, 1], kept_frozen[x, 2]
            px = centres[j, 0] + rots[j, 0, 0] * ex + rots[j, 0, 1] * ey + rots[j, 0, 2] * ez
            py = centres[j, 1] + rots[j, 1, 0] * ex + rots[j, 1, 1] * ey + rots[j, 1, 2] * ez
            pz = centres[j, 2] + rots[j, 2, 0] * ex + rots[j, 2, 1] * ey + rots[j, 2, 2] * ez
            dx, dy, dz = px - c[0], py - c[1], pz - c[2]
            if dx * dx + dy * dy + dz * dz >= mover_reach * mover_reach:
                continue
            depth, nwx, nwy, nwz = depth_in(kernels, self_kind, self_params, c, R, px, py, pz)
            if depth > edge_depth[m]:
                edge_depth[m] = depth
                edge_point[m, 0], edge_point[m, 1], edge_point[m, 2] = ex, ey, ez
            if depth > 0.0:
                # the mover is pushed out of it along its own outward normal, reversed
                push(k, depth, -nwx, -nwy, -nwz, px - c[0], py - c[1], pz - c[2], K, gen)
                contacts += 1
                deepest = max(deepest, depth)
    return contacts, deepest


@jit_inline
def _to_local(centre, rot, px, py, pz):
    wx, wy, wz = px - centre[0], py - centre[1], pz - centre[2]
    return (rot[0, 0] * wx + rot[1, 0] * wy + rot[2, 0] * wz,
            rot[0, 1] * wx + rot[1, 1] * wy + rot[2, 1] * wz,
            rot[0, 2] * wx + rot[1, 2] * wy + rot[2, 2] * wz)


@jit_inline
def refound_slot(kept, count, j, wx, wy, wz, spot):
    """The row of a mover point kept in pair j where the pair's deepest point now lies again (world position
    within ``spot`` of where that point was kept), or -1.

    Such a point has slid away from the spot it stood for while the spot stayed where it was: the mover turned
    under it (an axisymmetric body spinning about its axis changes no overlap). Kept beside the point found
    again, it would go on pushing from beside the spot; enough of them drive the spin on for good.
    """
    n = min(count, kept.mover.shape[0])
    best, slot = spot * spot, -1
    for i in range(n):
        if kept.mover_owner[i] == j:
            dx, dy, dz = kept.mover_anchor[i, 0] - wx, kept.mover_anchor[i, 1] - wy, kept.mover_anchor[i, 2] - wz
            d2 = dx * dx + dy * dy + dz * dz
            if d2 <= best:
                best, slot = d2, i
    return slot


@jit_inline
def travel_since_last_call(c, R, radius, scratch):
    """How far any point of the mover (within ``radius`` of its centre) may have moved since the last call:
    |dc| + |dR|_F radius (the Frobenius norm bounds the rotation's own); notes the pose for the next."""
    travel = np.inf
    if scratch[_POSED] != 0.0:
        dx, dy, dz = c[0] - scratch[_CENTRE], c[1] - scratch[_CENTRE + 1], c[2] - scratch[_CENTRE + 2]
        turned = 0.0
        for a in range(3):
            for b in range(3):
                d = R[a, b] - scratch[_ROTATION + 3 * a + b]
                turned += d * d
        travel = math.sqrt(dx * dx + dy * dy + dz * dz) + math.sqrt(turned) * radius
    scratch[_POSED] = 1.0
    scratch[_CENTRE], scratch[_CENTRE + 1], scratch[_CENTRE + 2] = c[0], c[1], c[2]
    for a in range(3):
        for b in range(3):
            scratch[_ROTATION + 3 * a + b] = R[a, b]
    return travel


@jit_inline
def pair_row(pairs, count, j):
    """The row of ``pairs`` that holds neighbour j's climbs, a fresh one (the oldest, once all are used) if none."""
    n = min(count[2], pairs.shape[0])
    for r in range(n):
        if pairs[r, _PAIR] == j:
            return r
    r = count[2] % pairs.shape[0]
    count[2] += 1
    for a in range(pairs.shape[1]):
        pairs[r, a] = 0.0
    pairs[r, _PAIR] = j
    return r


@jit_inline
def _to_world(centre, rot, lx, ly, lz):
    return (centre[0] + rot[0, 0] * lx + rot[0, 1] * ly + rot[0, 2] * lz,
            centre[1] + rot[1, 0] * lx + rot[1, 1] * ly + rot[1, 2] * lz,
            centre[2] + rot[2, 0] * lx + rot[2, 1] * ly + rot[2, 2] * lz)


@jit_inline
def tracked_climb(surfaces, kernels, s_kind, s_params, s_centre, s_rot, t_kind, t_params, t_centre, t_rot,
                  sx, sy, sz, seed_depth, pairs, row, column, band, travel, climb_tol, found):
    """One side of a pair: the climb over solid S's surface into T, from S's point s (S's frame, ``seed_depth``
    deep in T) with the first step ``band``, or on from where this side's climb stopped the step before if that
    point is at least as deep (its step then at least ``travel``). The point and step reached go back to
    ``pairs[row, column:column + 4]`` (S's frame); ``found`` gets them in the world. Returns the depth."""
    step = band
    if pairs[row, column + 3] > 0.0:
        tx, ty, tz = pairs[row, column], pairs[row, column + 1], pairs[row, column + 2]
        wx, wy, wz = _to_world(s_centre, s_rot, tx, ty, tz)
        if depth_in(kernels, t_kind, t_params, t_centre, t_rot, wx, wy, wz)[0] >= seed_depth:
            sx, sy, sz, step = tx, ty, tz, min(band, max(pairs[row, column + 3], travel))
    depth = climb(surfaces, s_kind, s_params, s_centre, s_rot, kernels, t_kind, t_params, t_centre, t_rot,
                  sx, sy, sz, step, climb_tol, TRACK_TRIALS, found)
    pairs[row, column], pairs[row, column + 1], pairs[row, column + 2] = _to_local(s_centre, s_rot, found[0], found[1],
                                                                                  found[2])
    pairs[row, column + 3] = max(found[3], climb_tol)
    return depth


@jit_inline
def discover(c, R, mover, bed, active, n_active, seeds, band, tolerance, travel, kept):
    """Climb every pair towards its deepest points; keep those the markers miss by more than ``tolerance``.

    ``seeds`` (layout.PairSeeds) start the climbs from no further than ``band`` outside, unless the pair's
    climb of the step before stopped at a point as deep (then it goes on from there, its step at least
    ``travel``, the mover's since then); found points go to ``kept`` (layout.ContactMemory). Returns the
    deepest depth found.
    """
    kernels, surfaces, kinds, centres, rots = bed.kernels, bed.surfaces, bed.kinds, bed.centres, bed.rots
    self_kind, self_params = mover.kind, mover.params
    seed_depth, seed_point, edge_depth, edge_point = seeds.seed_depth, seeds.seed_point, seeds.edge_depth, seeds.edge_point
    kept_mover, kept_frozen, kept_owner, kept_count, found = kept.mover, kept.frozen, kept.owner, kept.count, kept.scratch
    pairs = kept.pairs
    climb_tol = CLIMB_RESOLUTION * tolerance
    # a deepest point within the mover's travel since the step before of where a point of the pair was kept is
    # that spot found again (refound_slot): the mover's own jitter, not a new place of the overlap
    spot = max(tolerance, travel) if travel < np.inf else tolerance
    deepest = 0.0
    for m in range(n_active):
        j = active[m]
        kj = kinds[j]
        pj = element_params(bed, j)
        felt = max(seed_depth[m], edge_depth[m], 0.0)
        seeded = False
        ex, ey, ez, e_depth = 0.0, 0.0, 0.0, 0.0
        row = -1  # the pair's row of ``pairs``, looked up once for both climbs
        if seed_depth[m] > -band:
            row = pair_row(pairs, kept_count, j)
            depth = tracked_climb(surfaces, kernels, self_kind, self_params, c, R, kj, pj, centres[j], rots[j],
                                  seed_point[m, 0], seed_point[m, 1], seed_point[m, 2], seed_depth[m], pairs, row,
                                  _MOVER_POINT, band, travel, climb_tol, found)
            if depth > felt + tolerance:
                slot = refound_slot(kept, kept_count[0], j, found[0], found[1], found[2], spot)
                if slot < 0:
                    slot = kept_count[0] % kept_mover.shape[0]
                    kept_count[0] += 1
                kept_mover[slot, 0], kept_mover[slot, 1], kept_mover[slot, 2] = _to_local(c, R, found[0], found[1], found[2])
                kept.mover_owner[slot] = j
                kept.mover_anchor[slot, 0], kept.mover_anchor[slot, 1], kept.mover_anchor[slot, 2] = found[0], found[1], found[2]
                deepest = max(deepest, depth)
            # j's surface nearest the point found: where j's surface runs through the mover
            lx, ly, lz = _to_local(centres[j], rots[j], found[0], found[1], found[2])
            ex, ey, ez = surfaces[kj](lx, ly, lz, pj)
            px, py, pz = _to_world(centres[j], rots[j], ex, ey, ez)
            e_depth = depth_in(kernels, self_kind, self_params, c, R, px, py, pz)[0]
            seeded = True
        if edge_depth[m] > -band and (not seeded or e_depth < edge_depth[m]):
            # of the two seeds, climb from the deeper
            ex, ey, ez, e_depth = edge_point[m, 0], edge_point[m, 1], edge_point[m, 2], edge_depth[m]
            seeded = True
        if seeded:
            if row < 0:
                row = pair_row(pairs, kept_count, j)
            depth = tracked_climb(surfaces, kernels, kj, pj, centres[j], rots[j], self_kind, self_params, c, R,
                                  ex, ey, ez, e_depth, pairs, row, _FROZEN_POINT, band, travel, climb_tol, found)
            if depth > felt + tolerance:
                slot = kept_count[1] % kept_frozen.shape[0]
                kept_frozen[slot, 0], kept_frozen[slot, 1], kept_frozen[slot, 2] = _to_local(
                    centres[j], rots[j], found[0], found[1], found[2])
                kept_owner[slot] = j
                kept_count[1] += 1
                deepest = max(deepest, depth)
    return deepest


def exact_contact(c, R, mover, bed, active, n_active, seeds, memory, params, settings, K, gen):
    """The exact model's contact function (packbed.plugin.contact_model's seam): the kept points' contacts, then
    a climb per pair for new ones. ``params[0]``: the tolerance."""
    cfg = settings[0]
    found, deepest = kept_contacts(cfg.stiffness, c, R, cfg.bounding_radius, mover, bed, active, n_active, seeds,
                                   cfg.seed_band, memory, K, gen)
    travel = travel_since_last_call(c, R, cfg.bounding_radius, memory.scratch)
    climbed = discover(c, R, mover, bed, active, n_active, seeds, cfg.seed_band, params[0], travel, memory)
    return found, max(deepest, climbed)


class ExactContact(ContactModel):
    """Markers, plus the overlap between them.

    For every neighbour the kernel climbs from the mover's deepest marker over
    the mover's surface to the deepest point of that surface in the neighbour,
    and from there over the neighbour's surface to the deepest point of it in
    the mover (the shapes' closed-form depth and nearest-surface kernels, so a
    ring's bore is void). A point the markers miss by more than ``tolerance``
    becomes a marker of its body for the rest of the stage, so an edge can no
    longer sink between markers. docs/engine.md has the details.
    """

    name = "exact"
    requires_surface_kernel = True
    contact_function = exact_contact
    track_seeds = True
    memory = MAX_KEPT
    params = {
        "tolerance": Param(float, 1e-4, gt=0, le=0.01,
                           help="depth the markers may miss before the deepest point becomes a marker, in Dp"),
    }

    def kernel_params(self) -> Any:
        return np.array([float(self.values["tolerance"])])
