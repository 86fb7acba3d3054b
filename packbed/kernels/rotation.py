"""Unit quaternions ``(w, x, y, z)`` that rotate a shape's local frame into the world."""

from __future__ import annotations

import math

import numpy as np

from packbed.kernels._jit import jit


@jit
def quat_to_matrix(q, out):
    w, x, y, z = q[0], q[1], q[2], q[3]
    out[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    out[0, 1] = 2.0 * (x * y - w * z)
    out[0, 2] = 2.0 * (x * z + w * y)
    out[1, 0] = 2.0 * (x * y + w * z)
    out[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    out[1, 2] = 2.0 * (y * z - w * x)
    out[2, 0] = 2.0 * (x * z - w * y)
    out[2, 1] = 2.0 * (y * z + w * x)
    out[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@jit
def rotate_by_vector(q, tx, ty, tz):
    """Left-multiply ``q`` in place by the rotation of angle ``|t|`` about ``t/|t|``; renormalise."""
    angle = math.sqrt(tx * tx + ty * ty + tz * tz)
    if angle == 0.0:
        return
    s = math.sin(0.5 * angle) / angle
    aw, ax, ay, az = math.cos(0.5 * angle), tx * s, ty * s, tz * s
    w, x, y, z = q[0], q[1], q[2], q[3]
    nw = aw * w - ax * x - ay * y - az * z
    nx = aw * x + ax * w + ay * z - az * y
    ny = aw * y - ax * z + ay * w + az * x
    nz = aw * z + ax * y - ay * x + az * w
    norm = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    q[0], q[1], q[2], q[3] = nw / norm, nx / norm, ny / norm, nz / norm


def matrices(quats: np.ndarray) -> np.ndarray:
    """``(N, 3, 3)`` rotation matrices of ``(N, 4)`` quaternions (NumPy, for analysis and export)."""
    out = np.empty((len(quats), 3, 3))
    for index, q in enumerate(np.asarray(quats, dtype=float)):
        quat_to_matrix(q, out[index])
    return out


def random_quaternion(rng: np.random.Generator) -> np.ndarray:
    """A rotation uniform on SO(3) (Shoemake): the axis uniform on the sphere, the spin uniform."""
    u1, u2, u3 = rng.random(3)
    a, b = math.sqrt(1.0 - u1), math.sqrt(u1)
    return np.array(
        [a * math.sin(2 * math.pi * u2), a * math.cos(2 * math.pi * u2), b * math.sin(2 * math.pi * u3), b * math.cos(2 * math.pi * u3)]
    )
