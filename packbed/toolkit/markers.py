"""Deterministic, area-uniform marker layouts on cylinder-like surfaces.

What the solid cylinder and the Raschig ring use: a lateral grid
(:func:`lateral`), sunflower caps (:func:`annulus`) and evenly spaced rim
circles (:func:`rim`), so that the edges, where overlaps hide, always carry
markers; :func:`cylinder_markers` puts them together with an edge band. For
any other surface see :mod:`packbed.toolkit.surface` (markers on a triangle
mesh, projected onto the exact surface).
"""

from __future__ import annotations

import math

import numpy as np

GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))


def split_counts(total: int, weights: list[float]) -> list[int]:
    """Integer counts proportional to ``weights`` summing to ``total`` (largest remainder)."""
    weights_arr = np.asarray(weights, dtype=float)
    raw = total * weights_arr / weights_arr.sum()
    counts = np.floor(raw).astype(int)
    for index in np.argsort(-(raw - counts))[: total - counts.sum()]:
        counts[index] += 1
    return counts.tolist()


def rim(radius: float, z: float, count: int, phase: float = 0.0) -> np.ndarray:
    """``count`` points evenly spaced on the circle of ``radius`` at height ``z``, the first at angle ``phase``."""
    theta = phase + 2.0 * math.pi * np.arange(count) / max(count, 1)
    return np.column_stack([radius * np.cos(theta), radius * np.sin(theta), np.full(count, z)])


def lateral(radius: float, z_lo: float, z_hi: float, count: int) -> np.ndarray:
    """A staggered (theta, z) grid on the side wall between ``z_lo`` and ``z_hi``, rows filled evenly."""
    if count <= 0:
        return np.empty((0, 3))
    height = z_hi - z_lo
    circumference = 2.0 * math.pi * radius
    n_z = max(1, round(math.sqrt(count * height / circumference)))
    points = []
    for row, n_row in enumerate(split_counts(count, [1.0] * n_z)):
        theta = 2.0 * math.pi * (np.arange(n_row) + 0.5 * (row % 2)) / max(n_row, 1)
        z = z_lo + height * (row + 0.5) / n_z
        points.append(np.column_stack([radius * np.cos(theta), radius * np.sin(theta), np.full(n_row, z)]))
    return np.vstack(points)


def annulus(inner: float, outer: float, z: float, count: int) -> np.ndarray:
    """Sunflower points uniform by area on a disk or annulus, inside its rims."""
    if count <= 0:
        return np.empty((0, 3))
    k = np.arange(count)
    r = np.sqrt(inner**2 + (outer**2 - inner**2) * (k + 0.5) / count)
    theta = k * GOLDEN_ANGLE
    return np.column_stack([r * np.cos(theta), r * np.sin(theta), np.full(count, z)])


def cylinder_markers(
    radius: float, height: float, inner: float, count: int, rim_density: float = 1.0
) -> tuple[np.ndarray, int]:
    """Markers on a solid cylinder (``inner = 0``) or a ring (``inner > 0``), and how many sit on rims.

    The rim markers come first. ``rim_density`` > 1 puts that many times more
    markers on each rim (the faces keep their layout and share what is left).

    Each rim circle gets markers at the surface marker spacing s and stands
    for a band of width s/2 on both faces it joins; the rest is split by the
    area left on the outer wall, the inner wall and the two caps, and laid
    out on those faces away from the bands, so the density is one per s^2.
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
    # band each rim takes on each side, as a width: its markers' area / 2, over its length
    band = [min(0.5 * n * spacing**2 / (2.0 * math.pi * r), 0.25 * height) for r, n in zip(rim_radii, per_rim)]
    if rim_density > 1.0:  # denser rims, where overlaps hide; the bands stay those of the uniform layout
        extra = [max(1, round(n * rim_density)) for n in per_rim]
        if 2 * sum(extra) <= (3 * count) // 4:
            per_rim = extra
            n_rims = 2 * sum(per_rim)
    outer_band = band[0]
    inner_band = band[1] if inner > 0 else 0.0
    cap_lo, cap_hi = inner + inner_band, radius - outer_band
    if not cap_hi > cap_lo:  # a wall thinner than two bands: the caps keep their full width
        cap_lo, cap_hi = inner, radius
    face_areas = [
        2.0 * math.pi * radius * (height - 2.0 * outer_band),
        2.0 * math.pi * inner * (height - 2.0 * inner_band),
        math.pi * (cap_hi**2 - cap_lo**2),
        math.pi * (cap_hi**2 - cap_lo**2),
    ]
    outer_n, inner_n, top_n, bottom_n = split_counts(count - n_rims, face_areas)
    parts = []
    for r, n in zip(rim_radii, per_rim):
        parts += [rim(r, 0.5 * height, n), rim(r, -0.5 * height, n, phase=math.pi / n)]
    parts += [
        lateral(radius, -0.5 * height + outer_band, 0.5 * height - outer_band, outer_n),
        lateral(inner, -0.5 * height + inner_band, 0.5 * height - inner_band, inner_n) if inner > 0 else np.empty((0, 3)),
        annulus(cap_lo, cap_hi, 0.5 * height, top_n),
        annulus(cap_lo, cap_hi, -0.5 * height, bottom_n),
    ]
    points = np.vstack(parts)
    assert points.shape[0] == count
    return np.ascontiguousarray(points), n_rims
