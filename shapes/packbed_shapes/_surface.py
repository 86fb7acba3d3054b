"""Deterministic, area-uniform marker layouts on cylinder-like surfaces.

Shared by the solid cylinder and the Raschig ring: a lateral grid, sunflower
caps and evenly spaced rim circles, so that the edges, where overlaps hide,
always carry markers.
"""

from __future__ import annotations

import math

import numpy as np

GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))


def _split(total: int, weights: list[float]) -> list[int]:
    """Integer counts proportional to ``weights`` summing to ``total`` (largest remainder)."""
    weights_arr = np.asarray(weights, dtype=float)
    raw = total * weights_arr / weights_arr.sum()
    counts = np.floor(raw).astype(int)
    for index in np.argsort(-(raw - counts))[: total - counts.sum()]:
        counts[index] += 1
    return counts.tolist()


def rim(radius: float, z: float, count: int, phase: float = 0.0) -> np.ndarray:
    theta = phase + 2.0 * math.pi * np.arange(count) / max(count, 1)
    return np.column_stack([radius * np.cos(theta), radius * np.sin(theta), np.full(count, z)])


def lateral(radius: float, height: float, count: int) -> np.ndarray:
    """A staggered (theta, z) grid on the side wall, strictly between the rims."""
    if count <= 0:
        return np.empty((0, 3))
    circumference = 2.0 * math.pi * radius
    n_theta = max(3, round(math.sqrt(count * circumference / height)))
    n_z = max(1, math.ceil(count / n_theta))
    points = []
    for k in range(count):
        row, col = divmod(k, n_theta)
        theta = 2.0 * math.pi * (col + 0.5 * (row % 2)) / n_theta
        z = -0.5 * height + height * (row + 0.5) / n_z
        points.append((radius * math.cos(theta), radius * math.sin(theta), z))
    return np.asarray(points)


def annulus(inner: float, outer: float, z: float, count: int) -> np.ndarray:
    """Sunflower points uniform by area on a disk or annulus, inside its rims."""
    if count <= 0:
        return np.empty((0, 3))
    k = np.arange(count)
    r = np.sqrt(inner**2 + (outer**2 - inner**2) * (k + 0.5) / count)
    theta = k * GOLDEN_ANGLE
    return np.column_stack([r * np.cos(theta), r * np.sin(theta), np.full(count, z)])


def cylinder_markers(radius: float, height: float, inner: float, count: int) -> np.ndarray:
    """Markers on a solid cylinder (``inner = 0``) or a ring (``inner > 0``).

    Rims get a share that matches the surface marker spacing, the rest is split
    by area between the outer wall, the inner wall and the two caps.
    """
    if count < 8:
        raise ValueError(f"at least 8 markers are needed, got {count}")
    areas = [
        2.0 * math.pi * radius * height,  # outer wall
        2.0 * math.pi * inner * height,  # inner wall
        math.pi * (radius**2 - inner**2),  # top cap
        math.pi * (radius**2 - inner**2),  # bottom cap
    ]
    spacing = math.sqrt(sum(areas) / count)
    rim_radii = [radius] + ([inner] if inner > 0 else [])
    per_rim = [max(4, round(2.0 * math.pi * r / spacing)) for r in rim_radii]
    n_rims = 2 * sum(per_rim)
    if n_rims > count // 2:  # few markers: keep at least half on the faces
        scale = (count // 2) / n_rims
        per_rim = [max(2, int(n * scale)) for n in per_rim]
        n_rims = 2 * sum(per_rim)
    outer_n, inner_n, top_n, bottom_n = _split(count - n_rims, areas)
    parts = []
    for r, n in zip(rim_radii, per_rim):
        parts += [rim(r, 0.5 * height, n), rim(r, -0.5 * height, n, phase=math.pi / n)]
    parts += [
        lateral(radius, height, outer_n),
        lateral(inner, height, inner_n) if inner > 0 else np.empty((0, 3)),
        annulus(inner, radius, 0.5 * height, top_n),
        annulus(inner, radius, -0.5 * height, bottom_n),
    ]
    points = np.vstack(parts)
    assert points.shape[0] == count
    return np.ascontiguousarray(points)
