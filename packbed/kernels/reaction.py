"""One contact's share of the step: its reaction, and its stiffness k J J^T in the six rigid-body coordinates."""

from __future__ import annotations

from packbed.kernels._jit import jit


@jit
def add_contact(k, depth, nx, ny, nz, ax, ay, az, K):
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
def push(k, depth, nx, ny, nz, ax, ay, az, K, gen):
    """:func:`add_contact`, and its force and moment (about the centre, lever ``a``) added to ``gen``."""
    gx, gy, gz = add_contact(k, depth, nx, ny, nz, ax, ay, az, K)
    gen[0] += gx
    gen[1] += gy
    gen[2] += gz
    gen[3] += ay * gz - az * gy
    gen[4] += az * gx - ax * gz
    gen[5] += ax * gy - ay * gx
