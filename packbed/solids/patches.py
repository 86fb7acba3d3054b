"""Group a marker cloud into small patches, so a settle step skips patches that touch nothing."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Patch edge in Dp: small enough that most patches of a resting element are
#: clear of every neighbour's bounding sphere, large enough that the per-patch
#: test costs less than the marker tests it saves.
PATCH_SIZE = 0.25


@dataclass
class MarkerPatches:
    markers: np.ndarray  # (M, 3), reordered so each patch is contiguous
    start: np.ndarray  # (P + 1,) int64
    centre: np.ndarray  # (P, 3)
    radius: np.ndarray  # (P,)


def patch_markers(points: np.ndarray, size: float = PATCH_SIZE) -> MarkerPatches:
    points = np.asarray(points, dtype=np.float64)
    cells = np.floor(points / size).astype(np.int64)
    # one integer per cell, ordered as the cells are lexicographically (x, then y, then z): the patch
    # order np.unique(cells, axis=0) gives, found many times faster
    cells -= cells.min(axis=0)
    span = cells.max(axis=0) + 1
    key = (cells[:, 0] * span[1] + cells[:, 1]) * span[2] + cells[:, 2]
    _, patch, counts = np.unique(key, return_inverse=True, return_counts=True)
    patch = patch.ravel()
    order = np.argsort(patch, kind="stable")  # stable: the layout's own order within a patch
    ordered = np.ascontiguousarray(points[order])
    start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    # whole-array reductions: drawn shapes make patches per element, so this runs once per element
    centre = np.add.reduceat(ordered, start[:-1], axis=0) / counts[:, None]
    spread = np.linalg.norm(ordered - np.repeat(centre, counts, axis=0), axis=1)
    radius = np.maximum.reduceat(spread, start[:-1]) * (1.0 + 1e-12)
    return MarkerPatches(ordered, start, centre, radius)
