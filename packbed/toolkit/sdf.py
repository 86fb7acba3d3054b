"""Signed distance to a closed triangle mesh, sampled on a grid, and its compiled look-up.

:func:`signed_distance_grid` samples the exact signed distance (> 0 inside)
to a watertight mesh at the nodes of a regular grid: exact distances within
a narrow band of the surface (every triangle visits the nodes of its box
grown by the band), signs from the angle-weighted pseudo-normal of the
nearest feature (face, edge or vertex; Baerentzen and Aanaes), nodes beyond
the band clamped to plus or minus the band. It stores per node the distance
and its gradient (central differences), so :func:`grid_depth` interpolates
both trilinearly: depth and normal are continuous, and the normal is the
gradient of the sampled distance wherever that is smooth.

Layout of the float64 vector (``grid_params``)::

    [nx, ny, nz, ox, oy, oz, spacing, band, (d, gx, gy, gz) for every node, x fastest]
"""

from __future__ import annotations

import math

import numpy as np

from packbed.kernels._jit import kernel

GRID_HEADER = 8


@kernel(inline=True)
def closest_on_triangle(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Nearest point of triangle abc to p and its feature: 0 face, 1-3 vertex a/b/c, 4-6 edge ab/bc/ca."""
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az, 1
    bpx, bpy, bpz = px - bx, py - by, pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bx, by, bz, 2
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return ax + v * abx, ay + v * aby, az + v * abz, 4
    cpx, cpy, cpz = px - cx, py - cy, pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cx, cy, cz, 3
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return ax + w * acx, ay + w * acy, az + w * acz, 6
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return bx + w * (cx - bx), by + w * (cy - by), bz + w * (cz - bz), 5
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    return ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w, 0


def pseudo_normals(mesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Face normals, angle-weighted vertex normals and per-face edge normals ``(faces, 3 edges, 3)``."""
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    face_normals = np.asarray(mesh.face_normals, dtype=np.float64)
    angles = np.asarray(mesh.face_angles, dtype=np.float64)
    vertex = np.zeros_like(vertices)
    for corner in range(3):
        np.add.at(vertex, faces[:, corner], angles[:, corner, None] * face_normals)
    vertex /= np.maximum(np.linalg.norm(vertex, axis=1, keepdims=True), 1e-300)
    # edge (i, j) of a face: the sum of its two faces' normals
    edge_sum: dict[tuple[int, int], np.ndarray] = {}
    for f, (a, b, c) in enumerate(faces.tolist()):
        for u, v in ((a, b), (b, c), (c, a)):
            key = (min(u, v), max(u, v))
            edge_sum[key] = edge_sum.get(key, 0.0) + face_normals[f]
    edges = np.empty((len(faces), 3, 3))
    for f, (a, b, c) in enumerate(faces.tolist()):
        for e, (u, v) in enumerate(((a, b), (b, c), (c, a))):
            n = edge_sum[(min(u, v), max(u, v))]
            edges[f, e] = n / max(np.linalg.norm(n), 1e-300)
    return face_normals, vertex, edges


@kernel
def _splat(tri, faces, face_n, vert_n, edge_n, origin, h, dims, band, best, sign):
    """Every triangle updates the exact unsigned distance and the sign at the grid nodes within ``band`` of it."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    for f in range(tri.shape[0]):
        lo = np.empty(3, dtype=np.int64)
        hi = np.empty(3, dtype=np.int64)
        for a in range(3):
            mn = min(tri[f, 0, a], tri[f, 1, a], tri[f, 2, a]) - band
            mx = max(tri[f, 0, a], tri[f, 1, a], tri[f, 2, a]) + band
            lo[a] = max(0, int(math.floor((mn - origin[a]) / h)))
            hi[a] = min(dims[a] - 1, int(math.ceil((mx - origin[a]) / h)))
        for k in range(lo[2], hi[2] + 1):
            pz = origin[2] + k * h
            for j in range(lo[1], hi[1] + 1):
                py = origin[1] + j * h
                for i in range(lo[0], hi[0] + 1):
                    px = origin[0] + i * h
                    qx, qy, qz, feature = closest_on_triangle(
                        px, py, pz, tri[f, 0, 0], tri[f, 0, 1], tri[f, 0, 2], tri[f, 1, 0], tri[f, 1, 1], tri[f, 1, 2],
                        tri[f, 2, 0], tri[f, 2, 1], tri[f, 2, 2])
                    d2 = (px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2
                    node = i + nx * (j + ny * k)
                    if d2 < best[node]:
                        best[node] = d2
                        if feature == 0:
                            nxv, nyv, nzv = face_n[f, 0], face_n[f, 1], face_n[f, 2]
                        elif feature <= 3:
                            v = faces[f, feature - 1]
                            nxv, nyv, nzv = vert_n[v, 0], vert_n[v, 1], vert_n[v, 2]
                        else:
                            e = feature - 4
                            nxv, nyv, nzv = edge_n[f, e, 0], edge_n[f, e, 1], edge_n[f, e, 2]
                        sign[node] = 1.0 if (px - qx) * nxv + (py - qy) * nyv + (pz - qz) * nzv < 0.0 else -1.0
    return best, sign


@kernel
def _fill_sign(sign, dims):
    """Nodes no triangle reached (beyond the band) take the sign of the nearest reached node along x, then y, then z."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    for k in range(nz):
        for j in range(ny):
            last = -1.0  # the grid's faces lie outside the solid
            for i in range(nx):
                node = i + nx * (j + ny * k)
                if sign[node] == 0.0:
                    sign[node] = 2.0 * last  # provisional: 2 marks filled
                else:
                    last = sign[node] if abs(sign[node]) == 1.0 else last
    return sign


def signed_distance_grid(mesh, spacing: float, band: float) -> np.ndarray:
    """The kernel vector of ``mesh``'s signed distance (> 0 inside) sampled every ``spacing`` (see the module doc)."""
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    lo = vertices.min(axis=0) - band - 2.0 * spacing
    hi = vertices.max(axis=0) + band + 2.0 * spacing
    dims = np.ceil((hi - lo) / spacing).astype(np.int64) + 1
    # nodes off the mesh's symmetry planes, so no node sits exactly on a rim or on the axis
    origin = lo - 0.318309886 * spacing
    dims += 1
    n = int(np.prod(dims))
    best = np.full(n, np.inf)
    sign = np.zeros(n)
    face_n, vert_n, edge_n = pseudo_normals(mesh)
    tri = np.ascontiguousarray(np.asarray(mesh.triangles, dtype=np.float64))
    faces = np.ascontiguousarray(np.asarray(mesh.faces, dtype=np.int64))
    _splat(tri, faces, face_n, vert_n, edge_n, origin, float(spacing), dims, float(band), best, sign)
    reached = np.isfinite(best)
    distance = np.where(reached, np.sqrt(np.where(reached, best, 0.0)), band)
    distance = np.minimum(distance, band)
    sign = _fill_sign(sign, dims)
    # beyond the band along x: inside when the band's last node before it was inside
    signed = (np.sign(sign) * distance).reshape(dims[2], dims[1], dims[0])
    gz, gy, gx = np.gradient(signed, spacing)
    out = np.empty((n, 4))
    out[:, 0] = signed.ravel()
    # the kernel's normal points out of the solid: minus the gradient of the depth
    out[:, 1], out[:, 2], out[:, 3] = -gx.ravel(), -gy.ravel(), -gz.ravel()
    header = np.array([dims[0], dims[1], dims[2], origin[0], origin[1], origin[2], spacing, band], dtype=np.float64)
    return np.concatenate([header, out.ravel()])


@kernel(inline=True)
def grid_depth(x, y, z, params, first):
    """Trilinear depth and normal from the grid vector stored at ``params[first:]``.

    Outside the grid's box the point is farther than the band from the
    solid: the depth is minus the band minus the distance to the box, the
    normal the unit direction away from the box.
    """
    nx, ny, nz = int(params[first]), int(params[first + 1]), int(params[first + 2])
    ox, oy, oz, h, band = params[first + 3], params[first + 4], params[first + 5], params[first + 6], params[first + 7]
    fx, fy, fz = (x - ox) / h, (y - oy) / h, (z - oz) / h
    cx = min(max(fx, 0.0), nx - 1.000001)
    cy = min(max(fy, 0.0), ny - 1.000001)
    cz = min(max(fz, 0.0), nz - 1.000001)
    if cx != fx or cy != fy or cz != fz:
        dx, dy, dz = (fx - cx) * h, (fy - cy) * h, (fz - cz) * h
        far = math.sqrt(dx * dx + dy * dy + dz * dz)
        return -band - far, dx / far, dy / far, dz / far
    i, j, k = int(cx), int(cy), int(cz)
    tx, ty, tz = cx - i, cy - j, cz - k
    base = first + 8
    d = 0.0
    gx = 0.0
    gy = 0.0
    gz = 0.0
    for c in range(8):
        di, dj, dk = c & 1, (c >> 1) & 1, (c >> 2) & 1
        w = (tx if di else 1.0 - tx) * (ty if dj else 1.0 - ty) * (tz if dk else 1.0 - tz)
        o = base + 4 * ((i + di) + nx * ((j + dj) + ny * (k + dk)))
        d += w * params[o]
        gx += w * params[o + 1]
        gy += w * params[o + 2]
        gz += w * params[o + 3]
    norm = math.sqrt(gx * gx + gy * gy + gz * gz)
    if norm > 0.0:
        return d, gx / norm, gy / norm, gz / norm
    return d, 0.0, 0.0, 0.0


@kernel
def mesh_distance(points, tri):
    """Unsigned distance of each point to the triangles ``(faces, 3, 3)``, by brute force (for checks)."""
    out = np.empty(points.shape[0])
    for p in range(points.shape[0]):
        best = np.inf
        for f in range(tri.shape[0]):
            qx, qy, qz, feature = closest_on_triangle(
                points[p, 0], points[p, 1], points[p, 2], tri[f, 0, 0], tri[f, 0, 1], tri[f, 0, 2],
                tri[f, 1, 0], tri[f, 1, 1], tri[f, 1, 2], tri[f, 2, 0], tri[f, 2, 1], tri[f, 2, 2])
            d2 = (points[p, 0] - qx) ** 2 + (points[p, 1] - qy) ** 2 + (points[p, 2] - qz) ** 2
            if d2 < best:
                best = d2
        out[p] = math.sqrt(best)
    return out
