"""The semi-implicit step in the six rigid-body coordinates, its size, its travel cap, and the rest test.

The update solves (C^-1 + h K) dq = h [F ; M] with C = diag(C_F, C_M) and K
the contacts' stiffness (docs/engine.md, "The step"); the matrix is
symmetric positive definite, so the step is stable whatever k, h or the
contact count.
"""

from __future__ import annotations

import math

from packbed.kernels._jit import jit_inline


@jit_inline
def solve_spd6(A, b, x, work):
    """Solve A x = b for a symmetric positive definite 6x6 A given by its upper triangle (Cholesky).

    ``work`` (7, 6): the factor and the forward solution (no allocation at every step)."""
    L = work
    for i in range(6):
        for j in range(i + 1):
            s = A[j, i]
            for p in range(j):
                s -= L[i, p] * L[j, p]
            if i == j:
                L[i, i] = math.sqrt(s) if s > 0.0 else 1e-300
            else:
                L[i, j] = s / L[j, j]
    y = work[6]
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


@jit_inline
def step_size(cfg, f_norm, m_norm):
    """The nominal step, or for the adaptive step the one that moves a marker about ``max_disp`` (at
    most ``max_step_factor`` nominal steps, never below one)."""
    h = cfg.dt
    if cfg.adaptive:
        # an adaptive step may carry a marker this far into a new contact: no deeper than the depth at
        # which that contact alone carries the stage load, or stiff contacts chatter (k = 1e5 and up)
        adaptive_travel = min(cfg.max_disp, cfg.load_travel)
        explicit = cfg.cf * f_norm + cfg.cm * m_norm * cfg.bounding_radius
        if explicit > 0.0:
            h = min(max(cfg.dt, adaptive_travel / explicit), cfg.max_step_factor * cfg.dt)
    return h


@jit_inline
def semi_implicit_step(K, gen, h, cf, cm, dq, work):
    """``dq`` = the step of length ``h`` for generalised force ``gen`` = [F ; M] and stiffness ``K``
    (upper triangle). ``K`` is overwritten with the step's matrix, ``gen`` with the right-hand side
    h [F ; M]; ``work`` is (7, 6) scratch."""
    for a in range(6):
        for b in range(a, 6):
            K[a, b] *= h
    for a in range(3):
        K[a, a] += 1.0 / cf
        K[a + 3, a + 3] += 1.0 / cm
    for a in range(6):
        gen[a] = h * gen[a]
    solve_spd6(K, gen, dq, work)


@jit_inline
def stretched_step(K, gen, h, h_max, target, cf, cm, radius, dq, work, saved):
    """The semi-implicit step of length ``h``, lengthened (up to ``h_max``) so that it travels ``target`` when it
    falls short; returns the step length taken. ``saved`` (7, 6) is scratch.

    The adaptive step is sized by the explicit travel h (C_F |F| + C_M |M| R_b), but the solved step damps
    every direction its contacts hold stiff: against stiff contacts (k = 1000, kept points) a step travels
    about two thirds of that estimate (C4, exact preset), and the element takes as many more steps to get as
    far. Along each of the step's eigen-directions the travel, h c / (1 + h c k), grows at most in
    proportion to h, so the step lengthened by target / travel goes about ``target`` (shortened to it where
    it goes beyond): the bound that keeps a step from driving a marker deep into a new contact.
    """
    if h >= h_max:
        semi_implicit_step(K, gen, h, cf, cm, dq, work)
        return h
    for a in range(6):
        for b in range(a, 6):
            saved[a, b] = K[a, b]
        saved[6, a] = gen[a]
    semi_implicit_step(K, gen, h, cf, cm, dq, work)
    travel = travel_of(dq, radius)
    if travel <= 0.0 or travel >= STRETCH_BELOW * target:
        return h
    longer = min(h_max, h * target / travel)
    for a in range(6):
        for b in range(a, 6):
            K[a, b] = saved[a, b]
        gen[a] = saved[6, a]
    semi_implicit_step(K, gen, longer, cf, cm, dq, work)
    travel = travel_of(dq, radius)
    if travel > target:
        # the bound holds in the step's own metric (C-weighted); marker travel differs from it by a bounded factor
        for a in range(6):
            dq[a] *= target / travel
    return longer


@jit_inline
def cap_travel(dq, radius, max_travel):
    """Shorten ``dq`` so no marker (within ``radius`` of the centre) travels more than ``max_travel``;
    True if it was shortened."""
    travel = math.sqrt(dq[0] * dq[0] + dq[1] * dq[1] + dq[2] * dq[2]) + radius * math.sqrt(
        dq[3] * dq[3] + dq[4] * dq[4] + dq[5] * dq[5]
    )
    if travel > max_travel:
        # a step longer than a thin wall or the marker spacing could carry markers through a
        # neighbour unseen; shorten it (the published parameters never come near this)
        scale = max_travel / travel
        for a in range(6):
            dq[a] *= scale
        return True
    return False


#: A solved step that travels less than this share of the adaptive step's target is lengthened
#: (:func:`stretched_step`).
STRETCH_BELOW = 0.9


#: Steps in a row that must each reverse the one before without shrinking before the adaptive step is
#: halved: two make the pattern A -> B -> A -> B of a period-2 cycle. One alone is what a contact that
#: appears inside a step causes (an overshoot pushed back once), and the beds of convex shapes show
#: such single reversals (5 in the Raschig-ring exact scene) but never two in a row.
REVERSAL_STREAK = 2


#: The adaptive step's progress test: every CYCLE_WINDOW steps, a path (marker travel, rotation counted at the
#: bounding radius) more than CYCLE_RATIO times as long as the way it got halves the step.
CYCLE_WINDOW = 32
CYCLE_RATIO = 4.0


@jit_inline
def travel_of(dq, radius):
    """How far step ``dq`` carries a marker at most: translation plus rotation at ``radius``."""
    return math.sqrt(dq[0] * dq[0] + dq[1] * dq[1] + dq[2] * dq[2]) + radius * math.sqrt(
        dq[3] * dq[3] + dq[4] * dq[4] + dq[5] * dq[5])


@jit_inline
def moved_between(c, q, c0, q0, radius):
    """How far the pose (c, q) is from (c0, q0) in marker travel: |dc| + radius * the angle between them."""
    dx, dy, dz = c[0] - c0[0], c[1] - c0[1], c[2] - c0[2]
    dot = abs(q[0] * q0[0] + q[1] * q0[1] + q[2] * q0[2] + q[3] * q0[3])
    half = math.sqrt(max(0.0, 1.0 - min(dot, 1.0) ** 2))  # sin of half the angle
    return math.sqrt(dx * dx + dy * dy + dz * dz) + radius * 2.0 * math.asin(min(half, 1.0))


@jit_inline
def going_round(path, c, q, c0, q0, radius):
    """True if a window of steps whose markers travelled ``path`` ended (c, q) much nearer its start (c0, q0) than
    that: a slide or a fall goes the way it travels, a converging approach nearly so, a cycle comes back."""
    return path > CYCLE_RATIO * moved_between(c, q, c0, q0, radius)


@jit_inline
def reversal(dq, last, radius):
    """True if step ``dq`` turns back on step ``last`` (negative dot product) without being shorter.

    Both are measured as marker travel (rotation times ``radius``). On a fixed contact set the
    linearised step shrinks every error it reverses; a step that comes back undiminished is the
    signature of stiffness the step's K leaves out (a marker deepening as it slides in a concave
    crease), which turns a long step into a period-2 cycle (docs/engine.md, "Step reversals")."""
    r2 = radius * radius
    dot = dq[0] * last[0] + dq[1] * last[1] + dq[2] * last[2] + r2 * (dq[3] * last[3] + dq[4] * last[4] + dq[5] * last[5])
    if dot >= 0.0:
        return False
    now = dq[0] * dq[0] + dq[1] * dq[1] + dq[2] * dq[2] + r2 * (dq[3] * dq[3] + dq[4] * dq[4] + dq[5] * dq[5])
    before = last[0] * last[0] + last[1] * last[1] + last[2] * last[2] + r2 * (
        last[3] * last[3] + last[4] * last[4] + last[5] * last[5])
    return now >= before


@jit_inline
def at_rest(f_norm, m_norm, cfg):
    """The rest test, in force terms: C_F dt |F| < eps_s and C_M dt |M| < eps_phi (dt the nominal step)."""
    return cfg.cf * cfg.dt * f_norm < cfg.eps_s and cfg.cm * cfg.dt * m_norm < cfg.eps_phi


@jit_inline
def explicit_step(gen, h, n_contacts, cfg, dq):
    """``dq`` = the published explicit step, ds = C_F h F and dphi = C_M h M, with ``h`` capped at the rule of
    SPEC section 4, h <= 0.5 / (C_F k n) for ``n_contacts`` contacts; returns the step taken.

    Uncapped, the update multiplies a penetration by (1 - h C_F k n) per step, below -1 past
    n = 2 / (h C_F k) contacts, and a flat-landing element bounces to the step cap instead of resting.
    The cap uses max(C_F, C_M r^2) (r the bounding radius), the same as C_F for the published
    C_F = C_M and r^2 < 1, so a rotational mobility far above C_F cannot break it either.
    """
    if n_contacts > 0:
        mobility = max(cfg.cf, cfg.cm * cfg.bounding_radius * cfg.bounding_radius)
        h = min(h, 0.5 / (mobility * cfg.stiffness * n_contacts))
    for a in range(3):
        dq[a] = cfg.cf * h * gen[a]
        dq[a + 3] = cfg.cm * h * gen[a + 3]
    return h
