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
    _, patch, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
    patch = patch.ravel()
    order = np.argsort(patch, kind="stable")  # stable: the layout's own order within a patch
    ordered = np.ascontiguousarray(points[order])
    start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    centre = np.empty((len(counts), 3))
    radius = np.empty(len(counts))
    for index in range(len(counts)):
        block = ordered[start[index] : start[index + 1]]
        centre[index] = block.mean(axis=0)
        radius[index] = np.linalg.norm(block - centre[index], axis=1).max() * (1.0 + 1e-12)
    return MarkerPatches(ordered, start, centre, radius)
