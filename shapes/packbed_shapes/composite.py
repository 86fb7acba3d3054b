"""A union of primitives (spheres, cylinders, boxes) placed in the shape's frame: sphere clusters, dumbbells, lobes.

::

    - shape: composite
      parts:
        - {type: sphere, centre: [0, 0, -0.35], diameter: 0.7}
        - {type: cylinder, centre: [0, 0, 0], diameter: 0.3, height: 0.7}
        - {type: box, centre: [0, 0, 0.35], size: [0.5, 0.5, 0.2], axis: [0, 0, 1]}

``axis`` turns a cylinder's axis or a box's local z onto that direction
(default z). packbed moves the union so that its centroid is the origin, as
every shape's frame has it.

Depth: the deepest of the parts' depths (each exact: the distance to that
part's surface). Outside the union that is exactly minus the distance to it;
inside, where parts overlap, it can fall short of the distance to the
union's surface (a point deep in the joint of two parts reports its depth in
the one it is deeper in), never above it, and it stays continuous. The
surface kernel returns the nearest of the parts' surface points that lies on
the union's surface. Volume and mesh: manifold3d's union, spheres and
cylinders with 192 segments per circle.

Kernel parameters: ``[parts, then 16 per part: type, centre (3), rotation (9, row-major,
part frame to shape frame), sizes (3)]`` with type 0 sphere (radius),
1 cylinder (radius, half height), 2 box (half sizes).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from packbed.plugin import PENETRATION_SIGNATURE, SURFACE_SIGNATURE, hookimpl, kernel
from packbed.config.schema import Param, ParamError
from packbed.plugin.shape import Shape
from packbed.toolkit.distance import outside_distance
from packbed.toolkit.surface import mesh_markers, surface_projector

PART_WIDTH = 16
SPHERE, CYLINDER, BOX = 0.0, 1.0, 2.0
SEGMENTS = 192


@kernel(inline=True)
def _part_depth(x, y, z, params, o):
    """Signed depth in part ``o`` (> 0 inside) and its outward normal in the shape frame."""
    cx, cy, cz = params[o + 1], params[o + 2], params[o + 3]
    wx, wy, wz = x - cx, y - cy, z - cz
    # into the part's frame: R^T w
    ux = params[o + 4] * wx + params[o + 7] * wy + params[o + 10] * wz
    uy = params[o + 5] * wx + params[o + 8] * wy + params[o + 11] * wz
    uz = params[o + 6] * wx + params[o + 9] * wy + params[o + 12] * wz
    a, b, c = params[o + 13], params[o + 14], params[o + 15]
    kind = params[o]
    if kind == 0.0:
        d = math.sqrt(ux * ux + uy * uy + uz * uz)
        if d > 0.0:
            depth, nx, ny, nz = a - d, ux / d, uy / d, uz / d
        else:
            depth, nx, ny, nz = a, 0.0, 0.0, 1.0
    elif kind == 1.0:
        d = math.sqrt(ux * ux + uy * uy)
        radial = a - d
        axial = b - abs(uz)
        if radial <= 0.0 or axial <= 0.0:
            depth, nx, ny, nz = outside_distance(ux, uy, uz, d, -radial, 0.0, -axial)
        elif radial < axial:
            if d > 0.0:
                depth, nx, ny, nz = radial, ux / d, uy / d, 0.0
            else:
                depth, nx, ny, nz = radial, 1.0, 0.0, 0.0
        else:
            depth, nx, ny, nz = axial, 0.0, 0.0, 1.0 if uz >= 0.0 else -1.0
    else:
        gx, gy, gz = abs(ux) - a, abs(uy) - b, abs(uz) - c
        if gx < 0.0 and gy < 0.0 and gz < 0.0:
            if gx >= gy and gx >= gz:
                depth, nx, ny, nz = -gx, 1.0 if ux >= 0.0 else -1.0, 0.0, 0.0
            elif gy >= gz:
                depth, nx, ny, nz = -gy, 0.0, 1.0 if uy >= 0.0 else -1.0, 0.0
            else:
                depth, nx, ny, nz = -gz, 0.0, 0.0, 1.0 if uz >= 0.0 else -1.0
        else:
            qx, qy, qz = max(gx, 0.0), max(gy, 0.0), max(gz, 0.0)
            d = math.sqrt(qx * qx + qy * qy + qz * qz)
            if d > 0.0:
                depth = -d
                nx, ny, nz = math.copysign(qx / d, ux), math.copysign(qy / d, uy), math.copysign(qz / d, uz)
            else:  # on a face: the normal of the face it is on
                depth, nx, ny, nz = 0.0, 0.0, 0.0, 0.0
                if gx >= gy and gx >= gz:
                    nx = 1.0 if ux >= 0.0 else -1.0
                elif gy >= gz:
                    ny = 1.0 if uy >= 0.0 else -1.0
                else:
                    nz = 1.0 if uz >= 0.0 else -1.0
    # the normal back into the shape frame: R n
    return (depth,
            params[o + 4] * nx + params[o + 5] * ny + params[o + 6] * nz,
            params[o + 7] * nx + params[o + 8] * ny + params[o + 9] * nz,
            params[o + 10] * nx + params[o + 11] * ny + params[o + 12] * nz)


@kernel(PENETRATION_SIGNATURE)
def composite_penetration(x, y, z, params):
    best, bx, by, bz = -math.inf, 0.0, 0.0, 0.0
    for p in range(int(params[0])):
        depth, nx, ny, nz = _part_depth(x, y, z, params, 1 + PART_WIDTH * p)
        if depth > best:
            best, bx, by, bz = depth, nx, ny, nz
    return best, bx, by, bz


@kernel(SURFACE_SIGNATURE)
def composite_surface(x, y, z, params):
    n = int(params[0])
    for _ in range(32):
        best = math.inf
        sx, sy, sz = x, y, z
        least, lx, ly, lz = math.inf, x, y, z  # the least buried candidate, if every one is buried
        for p in range(n):
            depth, nx, ny, nz = _part_depth(x, y, z, params, 1 + PART_WIDTH * p)
            # one step along the part's distance gradient lands on its surface (each part's distance is exact)
            qx, qy, qz = x + depth * nx, y + depth * ny, z + depth * nz
            buried = -math.inf
            for other in range(n):
                if other != p:
                    buried = max(buried, _part_depth(qx, qy, qz, params, 1 + PART_WIDTH * other)[0])
            if buried > 1e-12:
                if buried < least:
                    least, lx, ly, lz = buried, qx, qy, qz
                continue
            d2 = (qx - x) ** 2 + (qy - y) ** 2 + (qz - z) ** 2
            if d2 < best:
                best, sx, sy, sz = d2, qx, qy, qz
        if best < math.inf:
            return sx, sy, sz
        # near a crease every part's nearest point lies inside another part: alternating projections reach the crease
        x, y, z = lx, ly, lz
    return x, y, z


def _rotation_to(axis: np.ndarray) -> np.ndarray:
    """The rotation taking z onto ``axis`` by the shortest turn (identity for z itself)."""
    with np.errstate(over="ignore", under="ignore"):  # handled below, never a warning line for the user
        norm = np.linalg.norm(axis)
    if not (math.isfinite(norm) and norm > 1e-150):
        # the norm of [1e200, 1e200, 0] overflows to inf (and a tiny one's squares underflow): dividing by it made
        # the axis zeros, silently read as -z. Scaled by its largest component first, any finite non-zero vector
        # keeps its direction; ordinary axes skip this, so their rotation keeps its bits
        axis = axis / np.abs(axis).max()
        norm = np.linalg.norm(axis)
    axis = axis / norm
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, axis)
    s, c = np.linalg.norm(v), float(np.dot(z, axis))
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx * ((1 - c) / s**2)


def _vector(value: Any, where: str, length: int = 3) -> np.ndarray:
    if not isinstance(value, list) or len(value) != length or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value):
        raise ParamError("parts", f"{where} must be a list of {length} finite numbers, got {value!r}")
    return np.array(value, dtype=float)


def _positive(part: dict, key: str, where: str) -> float:
    value = part.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
        raise ParamError("parts", f"{where}.{key} must be a finite number > 0, got {value!r}")
    if not MIN_SIZE <= value <= MAX_EXTENT:
        raise ParamError("parts", f"{where}.{key} must be between {MIN_SIZE:g} and {MAX_EXTENT:g} Dp, got {value!r}")
    return float(value)


#: Largest coordinate or size of a part, in Dp: parts placed at 1e16 crashed the mesh boolean (SIGSEGV) and at
#: 1e12 left it a float spacing of 1e-4 for a part of size 1; no column holds a particle this large anyway.
MAX_EXTENT = 1e3
#: Smallest size of a part, in Dp, against MAX_EXTENT: the union's mesh needs both within float64's reach.
MIN_SIZE = 1e-6
KEYS = {"sphere": {"diameter"}, "cylinder": {"diameter", "height"}, "box": {"size"}}
DEFAULT_PARTS = [{"type": "sphere", "centre": [0.0, 0.0, -0.25], "diameter": 0.6},
                 {"type": "sphere", "centre": [0.0, 0.0, 0.25], "diameter": 0.6}]


class Composite(Shape):
    name = "composite"
    params = {"parts": Param(list, DEFAULT_PARTS, help="the primitives: {type: sphere|cylinder|box, centre, axis, ...}")}
    kernel = composite_penetration
    surface_kernel = composite_surface
    distance_outside = True
    axisymmetric = False

    def validate(self) -> None:
        parts = self.values["parts"]
        if not parts:
            raise ParamError("parts", "needs at least one part")
        rows = []
        for index, part in enumerate(parts):
            where = f"parts[{index}]"
            if not isinstance(part, dict) or part.get("type") not in KEYS:
                raise ParamError("parts", f"{where} must be a mapping with type: sphere, cylinder or box")
            allowed = KEYS[part["type"]] | {"type", "centre", "axis"}
            extra = sorted(set(part) - allowed)
            if extra:
                raise ParamError("parts", f"{where}: unknown key {extra[0]!r} for a {part['type']}; allowed: "
                                          f"{', '.join(sorted(allowed))}")
            centre = _vector(part.get("centre", [0.0, 0.0, 0.0]), f"{where}.centre")
            if np.abs(centre).max() > MAX_EXTENT:
                raise ParamError("parts", f"{where}.centre must lie within {MAX_EXTENT:g} Dp of the origin in each "
                                          f"coordinate, got {part.get('centre')!r}")
            axis = _vector(part.get("axis", [0.0, 0.0, 1.0]), f"{where}.axis")
            if not np.abs(axis).max() > 0:
                raise ParamError("parts", f"{where}.axis must not be zero")
            if part["type"] == "sphere":
                sizes = [0.5 * _positive(part, "diameter", where), 0.0, 0.0]
                kind = SPHERE
            elif part["type"] == "cylinder":
                sizes = [0.5 * _positive(part, "diameter", where), 0.5 * _positive(part, "height", where), 0.0]
                kind = CYLINDER
            else:
                size = _vector(part.get("size"), f"{where}.size")
                if not ((size >= MIN_SIZE) & (size <= MAX_EXTENT)).all():
                    raise ParamError("parts", f"{where}.size must be three numbers between {MIN_SIZE:g} and "
                                              f"{MAX_EXTENT:g} Dp, got {part.get('size')!r}")
                sizes = list(0.5 * size)
                kind = BOX
            rows.append(np.concatenate([[kind], centre, _rotation_to(axis).ravel(), sizes]))
        self._rows = np.array(rows)
        solid = self._manifold(self._rows)
        if solid.num_tri() == 0:
            raise ParamError("parts", "the union is empty")
        if len(solid.decompose()) > 1:
            raise ParamError("parts", "the parts must touch: their union falls apart into "
                                      f"{len(solid.decompose())} pieces")
        mesh = self._trimesh(solid)
        self._rows[:, 1:4] -= mesh.center_mass  # the frame's origin is the centroid
        self._solid = self._trimesh(self._manifold(self._rows))

    @staticmethod
    def _manifold(rows: np.ndarray):
        import manifold3d as m3

        pieces = []
        for row in rows:
            kind, centre, rot, sizes = row[0], row[1:4], row[4:13].reshape(3, 3), row[13:16]
            if kind == SPHERE:
                piece = m3.Manifold.sphere(sizes[0], SEGMENTS)
            elif kind == CYLINDER:
                piece = m3.Manifold.cylinder(2.0 * sizes[1], sizes[0], sizes[0], SEGMENTS, True)
            else:
                piece = m3.Manifold.cube(tuple(2.0 * sizes), True)
            pieces.append(piece.transform(np.hstack([rot, centre[:, None]])))
        return m3.Manifold.batch_boolean(pieces, m3.OpType.Add) if len(pieces) > 1 else pieces[0]

    @staticmethod
    def _trimesh(solid):
        import trimesh

        mesh = solid.to_mesh64() if hasattr(solid, "to_mesh64") else solid.to_mesh()
        return trimesh.Trimesh(np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3],
                               np.asarray(mesh.tri_verts, dtype=np.int64), process=True)

    def kernel_params(self) -> np.ndarray:
        return np.concatenate([[len(self._rows)], self._rows.ravel()])

    def volume(self) -> float:
        return float(self._solid.volume)

    def bounding_radius(self) -> float:
        reach = 0.0
        for row in self._rows:
            kind, centre, rot, (a, b, c) = row[0], row[1:4], row[4:13].reshape(3, 3), row[13:16]
            if kind == SPHERE:
                reach = max(reach, float(np.linalg.norm(centre)) + a)
            elif kind == CYLINDER:
                axis = rot[:, 2]
                for end in (centre + b * axis, centre - b * axis):  # the farthest point of a rim circle
                    across = np.linalg.norm(end - np.dot(end, axis) * axis)
                    reach = max(reach, math.sqrt(float(end @ end) + a * a + 2.0 * a * across))
            else:
                corners = np.array([[sx, sy, sz] for sx in (-a, a) for sy in (-b, b) for sz in (-c, c)])
                reach = max(reach, float(np.linalg.norm(centre + corners @ rot.T, axis=1).max()))
        return reach

    def mesh(self):
        return self._solid.copy()

    def _markers(self, count: int, rim_density: float):
        cache = self.__dict__.setdefault("_marker_cache", {})
        key = (count, float(rim_density))
        if key not in cache:
            project = surface_projector(type(self).surface_kernel, self.kernel_params())
            cache[key] = mesh_markers(self._solid, count, rim_density, project=project)
        return cache[key]

    def markers(self, count: int, rim_density: float = 1.0) -> np.ndarray:
        return self._markers(count, rim_density)[0].copy()

    def edge_markers(self, count: int, rim_density: float = 1.0) -> np.ndarray:
        points, n_edges = self._markers(count, rim_density)
        return np.ascontiguousarray(points[:n_edges])

    def min_feature(self) -> float:
        return float(min(2.0 * min(v for v in row[13:16] if v > 0) for row in self._rows))


@hookimpl
def packbed_register_shapes(registry):
    registry.add(Composite)
