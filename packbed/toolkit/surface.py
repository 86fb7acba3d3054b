"""Markers for any shape that has a triangle mesh: sharp edges by dihedral angle, faces area-uniform.

:func:`mesh_markers` is what the ``extrusion``, ``composite`` and ``mesh``
shapes use. It puts markers along every sharp edge of the mesh at the
surface spacing (``rim_density`` times denser when asked), then fills the
faces by farthest-point sampling from an area-uniform candidate set, starting
from the edge markers, so the faces keep a band of about half a spacing
clear beside each edge (the band :func:`packbed.toolkit.markers.cylinder_markers`
reserves by hand). Everything is deterministic: the same mesh and count give
the same markers. A ``project`` callable (e.g. :func:`surface_projector` of a
shape's surface kernel) moves the markers from the mesh's chords onto the
exact surface.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from packbed.kernels._jit import kernel

#: Edges whose faces meet at more than this angle (degrees between the normals) are sharp.
SHARP_ANGLE = 30.0
#: Candidates per face marker for the farthest-point sampling.
OVERSAMPLE = 12
#: Above this many points the farthest-point sampling (count^2 work) gives way to the stratified
#: candidates themselves: dense point sets (an analyser's surface samples) need no blue noise.
MAX_SPREAD = 4000
_PLASTIC = 1.324717957244746  # the R2 low-discrepancy sequence's constant


def sharp_edges(mesh, angle: float = SHARP_ANGLE) -> np.ndarray:
    """``(n, 2)`` vertex index pairs of the edges whose two faces meet at more than ``angle`` degrees."""
    angles = np.asarray(mesh.face_adjacency_angles)
    return np.asarray(mesh.face_adjacency_edges)[angles > math.radians(angle)]


def edge_chains(vertices: np.ndarray, edges: np.ndarray) -> list[tuple[np.ndarray, bool]]:
    """Sharp edges joined into polylines ``(points, closed)``; chains break where more than two edges meet."""
    neighbours: dict[int, list[int]] = {}
    for a, b in edges.tolist():
        neighbours.setdefault(a, []).append(b)
        neighbours.setdefault(b, []).append(a)
    used: set[tuple[int, int]] = set()
    chains = []

    def walk(start: int, nxt: int) -> list[int]:
        path = [start, nxt]
        used.add((min(start, nxt), max(start, nxt)))
        while len(neighbours[path[-1]]) == 2 and path[-1] != start:
            a, b = neighbours[path[-1]]
            step = b if a == path[-2] else a
            key = (min(path[-1], step), max(path[-1], step))
            if key in used:
                break
            used.add(key)
            path.append(step)
        return path

    # open chains start at corners (vertex degree != 2), closed loops anywhere
    for vertex in sorted(neighbours, key=lambda v: (len(neighbours[v]) == 2, v)):
        for other in sorted(neighbours[vertex]):
            if (min(vertex, other), max(vertex, other)) in used:
                continue
            path = walk(vertex, other)
            closed = path[-1] == path[0]
            chain = path[:-1] if closed else path
            chains.append((vertices[chain], closed))
    return chains


def polyline_points(points: np.ndarray, spacing: float, closed: bool) -> np.ndarray:
    """Points at even arc length along a polyline, about ``spacing`` apart; an open one keeps both ends."""
    pts = np.vstack([points, points[:1]]) if closed else points
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    length = float(seg.sum())
    if length == 0.0:
        return points[:1].copy()
    n = max(1, int(round(length / spacing)))
    at = np.arange(n) * (length / n) if closed else np.linspace(0.0, length, n + 1)
    cumulative = np.concatenate([[0.0], np.cumsum(seg)])
    out = np.empty((len(at), pts.shape[1]))
    for axis in range(pts.shape[1]):
        out[:, axis] = np.interp(at, cumulative, pts[:, axis])
    return out


def area_candidates(mesh, count: int) -> tuple[np.ndarray, np.ndarray]:
    """``count`` points area-uniform on the mesh, stratified by cumulative area, and their face normals."""
    areas = np.asarray(mesh.area_faces)
    cumulative = np.cumsum(areas)
    k = np.arange(count)
    face = np.minimum(np.searchsorted(cumulative, (k + 0.5) / count * cumulative[-1]), len(areas) - 1)
    u = (0.5 + k / _PLASTIC) % 1.0
    v = (0.5 + k / _PLASTIC**2) % 1.0
    root = np.sqrt(u)
    triangles = np.asarray(mesh.triangles)[face]
    points = ((1.0 - root)[:, None] * triangles[:, 0] + (root * (1.0 - v))[:, None] * triangles[:, 1]
              + (root * v)[:, None] * triangles[:, 2])
    return points, np.asarray(mesh.face_normals)[face]


@kernel
def _farthest_points(candidates, fixed, count):
    """Indices of ``count`` candidates chosen one by one as far as possible from all chosen so far and ``fixed``."""
    n = candidates.shape[0]
    dim = candidates.shape[1]
    nearest = np.full(n, np.inf)
    for f in range(fixed.shape[0]):
        for i in range(n):
            d = 0.0
            for a in range(dim):
                t = candidates[i, a] - fixed[f, a]
                d += t * t
            if d < nearest[i]:
                nearest[i] = d
    chosen = np.empty(count, dtype=np.int64)
    pick = 0 if fixed.shape[0] == 0 else int(np.argmax(nearest))
    for c in range(count):
        chosen[c] = pick
        nearest[pick] = -1.0
        best, best_i = -1.0, 0
        for i in range(n):
            if nearest[i] < 0.0:
                continue
            d = 0.0
            for a in range(dim):
                t = candidates[i, a] - candidates[pick, a]
                d += t * t
            if d < nearest[i]:
                nearest[i] = d
            if nearest[i] > best:
                best, best_i = nearest[i], i
        pick = best_i
    return chosen


def blue_noise(mesh, count: int, fixed: np.ndarray | None = None, spacing: float | None = None) -> np.ndarray:
    """``count`` area-uniform points on the mesh, evenly spread (farthest-point sampling), kept away from ``fixed``.

    Distances count the face normal too (scaled by half a spacing), so the two
    faces of a thin wall do not thin each other's markers out.
    """
    if count <= 0:
        return np.empty((0, 3))
    if count > MAX_SPREAD:
        return area_candidates(mesh, count)[0]
    spacing = spacing or math.sqrt(float(mesh.area) / count)
    points, normals = area_candidates(mesh, OVERSAMPLE * count)
    weight = 0.5 * spacing
    candidates = np.ascontiguousarray(np.hstack([points, weight * normals]))
    if fixed is None or len(fixed) == 0:
        anchors = np.empty((0, 6))
    else:
        # an edge marker's normal is unknown: give it each candidate's own, so only position counts against it
        anchors = np.ascontiguousarray(np.hstack([fixed, np.zeros_like(fixed)]))
        candidates_pos = np.ascontiguousarray(np.hstack([points, np.zeros_like(points)]))
        chosen = _farthest_points_mixed(candidates, candidates_pos, anchors, count)
        return points[chosen]
    return points[_farthest_points(candidates, anchors, count)]


@kernel
def _farthest_points_mixed(candidates, candidates_pos, fixed, count):
    """As :func:`_farthest_points`, but distances to ``fixed`` use positions only."""
    n = candidates.shape[0]
    nearest = np.full(n, np.inf)
    for f in range(fixed.shape[0]):
        for i in range(n):
            d = 0.0
            for a in range(3):
                t = candidates_pos[i, a] - fixed[f, a]
                d += t * t
            if d < nearest[i]:
                nearest[i] = d
    chosen = np.empty(count, dtype=np.int64)
    pick = int(np.argmax(nearest))
    for c in range(count):
        chosen[c] = pick
        nearest[pick] = -1.0
        best, best_i = -1.0, 0
        for i in range(n):
            if nearest[i] < 0.0:
                continue
            d = 0.0
            for a in range(6):
                t = candidates[i, a] - candidates[pick, a]
                d += t * t
            if d < nearest[i]:
                nearest[i] = d
            if nearest[i] > best:
                best, best_i = nearest[i], i
        pick = best_i
    return chosen


def mesh_markers(mesh, count: int, rim_density: float = 1.0, angle: float = SHARP_ANGLE,
                 project: Callable[[np.ndarray], np.ndarray] | None = None) -> tuple[np.ndarray, int]:
    """``(count, 3)`` markers on a closed mesh and how many (the first ones) sit on sharp edges.

    Edges get markers at the face spacing ``s = sqrt(area / count)`` divided by
    ``rim_density``, at most half of ``count`` (fewer markers: the edges' share
    is thinned); the rest fill the faces away from them. ``project`` maps an
    ``(n, 3)`` array onto the exact surface.
    """
    if count < 8:
        raise ValueError(f"at least 8 markers are needed, got {count}")
    spacing = math.sqrt(float(mesh.area) / count)
    chains = edge_chains(np.asarray(mesh.vertices), sharp_edges(mesh, angle))
    total = sum(float(np.linalg.norm(np.diff(np.vstack([p, p[:1]]) if closed else p, axis=0), axis=1).sum())
                for p, closed in chains)
    edge_spacing = spacing / rim_density
    if total / edge_spacing > count // 2:
        edge_spacing = total / max(count // 2, 1)
    if chains:
        on_edges = np.vstack([polyline_points(p, edge_spacing, closed) for p, closed in chains])
        on_edges = np.unique(np.round(on_edges, 12), axis=0)  # corners are the ends of several chains
        if len(on_edges) > count // 2:  # rounding the per-chain counts up: thin evenly
            on_edges = on_edges[np.linspace(0, len(on_edges) - 1, count // 2).round().astype(int)]
    else:
        on_edges = np.empty((0, 3))
    faces = blue_noise(mesh, count - len(on_edges), fixed=on_edges, spacing=spacing)
    points = np.vstack([on_edges, faces])
    if project is not None:
        points = project(points)
    return np.ascontiguousarray(points, dtype=np.float64), len(on_edges)


def surface_projector(surface_kernel, params: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """A function mapping ``(n, 3)`` points to their nearest surface points through a shape's surface kernel."""
    params = np.ascontiguousarray(params, dtype=np.float64)

    def project(points: np.ndarray) -> np.ndarray:
        return _apply_surface(surface_kernel, np.ascontiguousarray(points, dtype=np.float64), params)

    return project


def _apply_surface(kernel, points, params):
    out = np.empty_like(points)
    for i in range(points.shape[0]):
        out[i] = kernel(points[i, 0], points[i, 1], points[i, 2], params)
    return out


def evaluate(kernel, points: np.ndarray, params: np.ndarray) -> np.ndarray:
    """A penetration kernel over many points: ``(n, 4)`` rows of depth and normal (Python loop; for checks and set-up)."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    params = np.ascontiguousarray(params, dtype=np.float64)
    out = np.empty((points.shape[0], 4))
    for i in range(points.shape[0]):
        out[i] = kernel(points[i, 0], points[i, 1], points[i, 2], params)
    return out


def ray_crossings(triangles: np.ndarray, origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Parameters t (unsorted, either sign) at which the line origin + t direction crosses the
    ``(n, 3, 3)`` triangles (Moller-Trumbore); near-parallel triangles are skipped."""
    e1, e2 = triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]
    p = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-14
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origin - triangles[:, 0]
    u = np.einsum("ij,ij->i", s, p) * inv
    q = np.cross(s, e1)
    v = (q @ direction) * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    return t[ok & (u >= 0) & (v >= 0) & (u + v <= 1)]
