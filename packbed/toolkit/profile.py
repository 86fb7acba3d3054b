"""2D profiles for extruded shapes: closed loops of straight segments and circular arcs.

A :class:`Profile` is one outline and any number of holes, each a closed
loop. Loops keep their arcs exact: the kernel array (:meth:`Profile.kernel_rows`)
holds lines and arcs, and :func:`profile_distance` gives the exact signed
distance to the profile's boundary with its gradient, so the depth and the
normal of an extruded solid are continuous everywhere but on its medial axis
(the creases of a trilobe do not trap a neighbour). Arcs are cut into chords
only for the mesh and the validity checks.

Orientation: the outline runs counter-clockwise and holes clockwise, so the
solid is always on the left of a loop's direction of travel; the constructors
reorient loops that come the other way round.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from packbed.kernels._jit import kernel

#: Row width of one boundary segment in :meth:`Profile.kernel_rows`.
SEGMENT_WIDTH = 14
LINE, ARC = 0.0, 1.0
#: Largest angle an arc's chord spans in the mesh and the checks (0.72 degrees: a chord
#: of a unit-diameter circle lies within 2e-5 of the arc).
CHORD_ANGLE = 2.0 * math.pi / 500


#: Farthest point of a profile from the axis, in Dp, and its smallest area: outside these the extrusion's mesh
#: and distances lose float64's precision (issue 30: 1e-9 Dp profiles failed with ZeroDivisionError).
MAX_EXTENT = 1e3
MIN_AREA = 1e-12


@dataclass(frozen=True)
class Line:
    start: tuple[float, float]
    end: tuple[float, float]

    def reversed(self) -> "Line":
        return Line(self.end, self.start)

    def points(self) -> np.ndarray:
        """The segment as chords: its start point only (the next segment starts at its end)."""
        return np.array([self.start], dtype=float)

    def tangents(self) -> tuple[np.ndarray, np.ndarray]:
        d = np.subtract(self.end, self.start)
        d = d / np.linalg.norm(d)
        return d, d

    def length(self) -> float:
        return float(math.dist(self.start, self.end))

    def signed_area(self) -> float:  # the shoelace term of this edge
        return 0.5 * (self.start[0] * self.end[1] - self.end[0] * self.start[1])

    def moments(self) -> tuple[float, float]:
        """This edge's terms of the region's first moments (the integrals of x and y over it), by Green's theorem."""
        # the integrals of x^2 dy / 2 and -y^2 dx / 2 along the edge: the same 1-forms as Arc.moments, so lines
        # and arcs add up (the shoelace form differs from them per edge by terms that cancel only among lines)
        (x0, y0), (x1, y1) = self.start, self.end
        return ((y1 - y0) * (x0 * x0 + x0 * x1 + x1 * x1) / 6.0,
                -(x1 - x0) * (y0 * y0 + y0 * y1 + y1 * y1) / 6.0)

    def translated(self, dx: float, dy: float) -> "Line":
        return Line((self.start[0] + dx, self.start[1] + dy), (self.end[0] + dx, self.end[1] + dy))


@dataclass(frozen=True)
class Arc:
    """A circular arc about ``centre`` from angle ``start_angle`` through ``sweep`` radians (> 0: counter-clockwise)."""

    centre: tuple[float, float]
    radius: float
    start_angle: float
    sweep: float

    def angle_at(self, t: float) -> float:
        return self.start_angle + t * self.sweep

    def point_at(self, angle: float) -> tuple[float, float]:
        return (self.centre[0] + self.radius * math.cos(angle), self.centre[1] + self.radius * math.sin(angle))

    @property
    def start(self) -> tuple[float, float]:
        return self.point_at(self.start_angle)

    @property
    def end(self) -> tuple[float, float]:
        return self.point_at(self.start_angle + self.sweep)

    @property
    def full(self) -> bool:
        return abs(abs(self.sweep) - 2.0 * math.pi) < 1e-12

    def reversed(self) -> "Arc":
        return Arc(self.centre, self.radius, self.start_angle + self.sweep, -self.sweep)

    def points(self) -> np.ndarray:
        n = max(1, int(math.ceil(abs(self.sweep) / CHORD_ANGLE)))
        angles = self.start_angle + self.sweep * np.arange(n) / n
        return np.column_stack([self.centre[0] + self.radius * np.cos(angles), self.centre[1] + self.radius * np.sin(angles)])

    def tangents(self) -> tuple[np.ndarray, np.ndarray]:
        sign = 1.0 if self.sweep > 0 else -1.0
        a0, a1 = self.start_angle, self.start_angle + self.sweep
        return (sign * np.array([-math.sin(a0), math.cos(a0)]), sign * np.array([-math.sin(a1), math.cos(a1)]))

    def length(self) -> float:
        return abs(self.sweep) * self.radius

    def signed_area(self) -> float:
        # the chord's shoelace term plus the circular segment between chord and arc
        (x0, y0), (x1, y1) = self.start, self.end
        segment = 0.5 * self.radius**2 * (abs(self.sweep) - math.sin(abs(self.sweep)))
        return 0.5 * (x0 * y1 - x1 * y0) + math.copysign(segment, self.sweep)

    def moments(self) -> tuple[float, float]:
        """As :meth:`Line.moments`: the integrals of x^2 dy / 2 and -y^2 dx / 2 along the arc, in closed form."""
        cx, cy, r = self.centre[0], self.centre[1], self.radius
        a, b = self.start_angle, self.start_angle + self.sweep

        def mx(t):  # an antiderivative of (cx + r cos t)^2 r cos t / 2
            s, c = math.sin(t), math.cos(t)
            return 0.5 * r * (cx * cx * s + 2.0 * cx * r * (0.5 * t + 0.5 * s * c) + r * r * (s - s**3 / 3.0))

        def my(t):  # an antiderivative of (cy + r sin t)^2 r sin t / 2
            s, c = math.sin(t), math.cos(t)
            return 0.5 * r * (-cy * cy * c + 2.0 * cy * r * (0.5 * t - 0.5 * s * c) + r * r * (-c + c**3 / 3.0))

        return mx(b) - mx(a), my(b) - my(a)

    def translated(self, dx: float, dy: float) -> "Arc":
        return Arc((self.centre[0] + dx, self.centre[1] + dy), self.radius, self.start_angle, self.sweep)


Segment = Line | Arc


def _outward(tangent: np.ndarray) -> np.ndarray:
    """Outward normal of a loop whose solid lies on its left: the tangent turned clockwise."""
    return np.array([tangent[1], -tangent[0]])


class Loop:
    """A closed chain of segments, each starting where the previous one ends."""

    def __init__(self, segments: Sequence[Segment]):
        if not segments:
            raise ValueError("a loop needs at least one segment")
        self.segments = list(segments)
        for a, b in zip(self.segments, self.segments[1:] + self.segments[:1]):
            if math.dist(a.end, b.start) > 1e-9 * max(1.0, math.hypot(*a.end)):
                raise ValueError(f"loop is not closed: a segment ends at {a.end} and the next starts at {b.start}")

    @classmethod
    def circle(cls, centre: Sequence[float], radius: float) -> "Loop":
        if not radius > 0:
            raise ValueError(f"a circle needs a radius > 0, got {radius}")
        return cls([Arc((float(centre[0]), float(centre[1])), float(radius), 0.0, 2.0 * math.pi)])

    @classmethod
    def polyline(cls, vertices: Sequence[Sequence[float]]) -> "Loop":
        """A closed polyline ``[[x, y], [x, y, bulge], ...]``; a vertex's bulge bends the edge to the next vertex.

        The bulge is ``tan(angle / 4)`` of the arc the edge becomes (as in DXF
        polylines): 0 a straight edge, 1 a half circle bulging to the right
        of travel... positive to the left, negative to the right.
        """
        pts = [tuple(float(c) for c in v) for v in vertices]
        if len(pts) < 2 or (len(pts) < 3 and all(len(p) < 3 or p[2] == 0 for p in pts)):
            raise ValueError("a polygon needs at least 3 vertices")
        segments: list[Segment] = []
        for i, p in enumerate(pts):
            q = pts[(i + 1) % len(pts)]
            start, end = (p[0], p[1]), (q[0], q[1])
            if math.dist(start, end) == 0.0:
                raise ValueError(f"vertex {i} repeats the next one ({start})")
            bulge = p[2] if len(p) > 2 else 0.0
            if bulge == 0.0:
                segments.append(Line(start, end))
                continue
            sweep = 4.0 * math.atan(bulge)  # > 0: counter-clockwise
            chord = math.dist(start, end)
            radius = chord / (2.0 * abs(math.sin(0.5 * sweep)))
            mx, my = 0.5 * (start[0] + end[0]), 0.5 * (start[1] + end[1])
            ux, uy = (end[0] - start[0]) / chord, (end[1] - start[1]) / chord
            offset = radius * math.cos(0.5 * sweep)  # centre from the chord's middle, to the left for sweep > 0
            sign = 1.0 if sweep > 0 else -1.0
            cx, cy = mx - sign * uy * offset, my + sign * ux * offset
            a0 = math.atan2(start[1] - cy, start[0] - cx)
            segments.append(Arc((cx, cy), radius, a0, sweep))
        return cls(segments)

    def signed_area(self) -> float:
        return sum(segment.signed_area() for segment in self.segments)

    def moments(self) -> tuple[float, float]:
        """The first moments of the region the loop encloses (signed as :meth:`signed_area`)."""
        terms = [segment.moments() for segment in self.segments]
        return math.fsum(t[0] for t in terms), math.fsum(t[1] for t in terms)

    def translated(self, dx: float, dy: float) -> "Loop":
        return Loop([segment.translated(dx, dy) for segment in self.segments])

    def reversed(self) -> "Loop":
        return Loop([segment.reversed() for segment in reversed(self.segments)])

    def oriented(self, counter_clockwise: bool) -> "Loop":
        return self if (self.signed_area() > 0) == counter_clockwise else self.reversed()

    def points(self) -> np.ndarray:
        """The loop as a closed polygon (arcs as chords), without repeating its first point."""
        return np.vstack([segment.points() for segment in self.segments])

    def length(self) -> float:
        return sum(segment.length() for segment in self.segments)

    def vertex_normals(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per segment, the pseudo-normals (mean outward normal) at its start and at its end."""
        n = len(self.segments)
        tangents = [segment.tangents() for segment in self.segments]
        at_vertex = []  # vertex i: where segment i-1 ends and segment i starts
        for i in range(n):
            before = _outward(tangents[i - 1][1])
            after = _outward(tangents[i][0])
            mean = before + after
            norm = np.linalg.norm(mean)
            at_vertex.append(mean / norm if norm > 1e-12 else after)
        return [(at_vertex[i], at_vertex[(i + 1) % n]) for i in range(n)]

    def sharp_vertices(self, angle: float = math.radians(30.0)) -> list[tuple[float, float]]:
        """Vertices where the boundary turns by more than ``angle`` (the profile's creases and corners)."""
        out = []
        tangents = [segment.tangents() for segment in self.segments]
        for i, segment in enumerate(self.segments):
            t_in, t_out = tangents[i - 1][1], tangents[i][0]
            if math.acos(max(-1.0, min(1.0, float(np.dot(t_in, t_out))))) > angle:
                out.append(segment.start)
        return out


def _segments_cross(a0, a1, b0, b1) -> bool:
    def orient(p, q, r):
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    d1, d2 = orient(b0, b1, a0), orient(b0, b1, a1)
    d3, d4 = orient(a0, a1, b0), orient(a0, a1, b1)
    return (d1 > 0) != (d2 > 0) and (d3 > 0) != (d4 > 0) and d1 * d2 < 0 and d3 * d4 < 0


def _polygon_edges(points: np.ndarray) -> np.ndarray:
    return np.stack([points, np.roll(points, -1, axis=0)], axis=1)


def _self_crossing(edges_a: np.ndarray, edges_b: np.ndarray | None = None) -> bool:
    """Whether any two non-adjacent chords cross (bounding boxes first, so it stays fast)."""
    same = edges_b is None
    edges_b = edges_a if same else edges_b
    lo_a, hi_a = edges_a.min(axis=1), edges_a.max(axis=1)
    lo_b, hi_b = edges_b.min(axis=1), edges_b.max(axis=1)
    n_a = len(edges_a)
    for i in range(n_a):
        overlap = np.nonzero((lo_b[:, 0] <= hi_a[i, 0]) & (hi_b[:, 0] >= lo_a[i, 0])
                             & (lo_b[:, 1] <= hi_a[i, 1]) & (hi_b[:, 1] >= lo_a[i, 1]))[0]
        for j in overlap:
            if same and (j <= i or j == i + 1 or (i == 0 and j == n_a - 1)):
                continue
            if _segments_cross(edges_a[i, 0], edges_a[i, 1], edges_b[j, 0], edges_b[j, 1]):
                return True
    return False


def _point_in_polygon(point, polygon: np.ndarray) -> bool:
    x, y = point
    inside = False
    for (x0, y0), (x1, y1) in _polygon_edges(polygon):
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    return inside


class Profile:
    """An outline with holes; checked to be a valid region on construction (``ValueError`` says what is wrong)."""

    def __init__(self, outline: Loop, holes: Sequence[Loop] = ()):
        self.outline = outline.oriented(counter_clockwise=True)
        self.holes = [hole.oriented(counter_clockwise=False) for hole in holes]
        self._check()

    @property
    def loops(self) -> list[Loop]:
        return [self.outline, *self.holes]

    def _check(self) -> None:
        polygons = [loop.points() for loop in self.loops]
        edges = [_polygon_edges(p) for p in polygons]
        names = ["the outline"] + [f"hole {i}" for i in range(len(self.holes))]
        for name, e in zip(names, edges):
            if _self_crossing(e):
                raise ValueError(f"{name} crosses itself")
        for i in range(len(edges)):
            for j in range(i + 1, len(edges)):
                if _self_crossing(edges[i], edges[j]):
                    raise ValueError(f"{names[i]} and {names[j]} cross")
        for name, polygon in zip(names[1:], polygons[1:]):
            if not _point_in_polygon(polygon[0], polygons[0]):
                raise ValueError(f"{name} lies outside the outline")
            for other_name, other in zip(names[1:], polygons[1:]):
                if other is not polygon and _point_in_polygon(polygon[0], other):
                    raise ValueError(f"{name} lies inside {other_name}")
        reach = max(float(np.abs(np.asarray(p, dtype=float)).max()) for p in polygons)
        if not reach <= MAX_EXTENT:  # inf and nan too
            raise ValueError(f"the profile reaches {reach:.3g} Dp from the axis; its points must lie within "
                             f"{MAX_EXTENT:g} Dp (float64 cannot resolve a particle of size 1 farther out)")
        if not self.area() > 0:
            raise ValueError("the profile has no area")
        if not self.area() >= MIN_AREA:
            raise ValueError(f"the profile's area {self.area():.3g} Dp^2 is below {MIN_AREA:g} Dp^2: too small "
                             "for any marker spacing to resolve")

    def area(self) -> float:
        return sum(loop.signed_area() for loop in self.loops)  # holes run clockwise: they subtract

    def centroid(self) -> tuple[float, float]:
        """The region's centroid, exact on arcs (holes subtract, as in :meth:`area`)."""
        terms = [loop.moments() for loop in self.loops]
        area = self.area()
        return math.fsum(t[0] for t in terms) / area, math.fsum(t[1] for t in terms) / area

    def translated(self, dx: float, dy: float) -> "Profile":
        return Profile(self.outline.translated(dx, dy), [hole.translated(dx, dy) for hole in self.holes])

    def perimeter(self) -> float:
        return sum(loop.length() for loop in self.loops)

    def radius(self) -> float:
        """Largest distance of the profile from the origin (exact on arcs)."""
        best = 0.0
        for segment in self.outline.segments:
            best = max(best, math.hypot(*segment.start), math.hypot(*segment.end))
            if isinstance(segment, Arc):
                direction = math.atan2(segment.centre[1], segment.centre[0])
                if segment.full or _angle_in(direction, segment):
                    best = max(best, math.hypot(*segment.centre) + segment.radius)
        return best

    def sharp_vertices(self, angle: float = math.radians(30.0)) -> list[tuple[float, float]]:
        return [v for loop in self.loops for v in loop.sharp_vertices(angle)]

    def kernel_rows(self) -> np.ndarray:
        """``(segments, SEGMENT_WIDTH)`` float64 rows for :func:`profile_distance`.

        Line: ``[0, x0, y0, x1, y1, 0, 0, 0, 0, 0, m0x, m0y, m1x, m1y]``.
        Arc: ``[1, cx, cy, r, u0x, u0y, u1x, u1y, big, solid_inside, m0x, m0y, m1x, m1y]``
        with ``u0``/``u1`` the unit directions of the arc's counter-clockwise start
        and end, ``big`` 1 for a sweep over pi (2 for a full circle) and
        ``solid_inside`` 1 when the solid lies towards the centre. ``m0``/``m1``
        are the pseudo-normals at the segment's start and end as stored (the
        counter-clockwise start for arcs): a point nearest a vertex is inside
        exactly when it lies behind that vertex's pseudo-normal.
        """
        rows = []
        for loop in self.loops:
            for segment, (m_start, m_end) in zip(loop.segments, loop.vertex_normals()):
                row = np.zeros(SEGMENT_WIDTH)
                if isinstance(segment, Line):
                    row[0] = LINE
                    row[1:5] = [*segment.start, *segment.end]
                    row[10:14] = [*m_start, *m_end]
                else:
                    a0, a1 = segment.start_angle, segment.start_angle + segment.sweep
                    ccw = segment.sweep > 0
                    if not ccw:
                        a0, a1 = a1, a0
                        m_start, m_end = m_end, m_start
                    row[0] = ARC
                    row[1:4] = [*segment.centre, segment.radius]
                    row[4:8] = [math.cos(a0), math.sin(a0), math.cos(a1), math.sin(a1)]
                    row[8] = 2.0 if segment.full else (1.0 if abs(segment.sweep) > math.pi else 0.0)
                    row[9] = 1.0 if ccw else 0.0  # the solid is on the left of travel
                    row[10:14] = [*m_start, *m_end]
                rows.append(row)
        return np.ascontiguousarray(np.vstack(rows))

    def extrude(self, height: float):
        """A watertight ``trimesh.Trimesh`` of the profile extruded to ``height``, centred on z = 0 (manifold3d)."""
        import manifold3d
        import trimesh

        polygons = [np.ascontiguousarray(loop.points(), dtype=np.float64) for loop in self.loops]
        section = manifold3d.CrossSection(polygons, manifold3d.FillRule.EvenOdd)
        solid = section.extrude(height).translate((0.0, 0.0, -0.5 * height))
        mesh = solid.to_mesh64() if hasattr(solid, "to_mesh64") else solid.to_mesh()
        return trimesh.Trimesh(np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3],
                               np.asarray(mesh.tri_verts, dtype=np.int64), process=True)


def _angle_in(angle: float, arc: Arc) -> bool:
    offset = (angle - arc.start_angle) % (2.0 * math.pi) if arc.sweep > 0 else (arc.start_angle - angle) % (2.0 * math.pi)
    return offset <= abs(arc.sweep)


# ---- profiles of the catalyst industry ------------------------------------------


def lobed(lobes: int, diameter: float, lobe_diameter: float, crease_radius: float = 0.0) -> Profile:
    """``lobes`` circles of ``lobe_diameter`` whose outer edges touch the circle of ``diameter``, merged.

    Neighbouring lobes must overlap and the lobes must cover the centre, so the
    outline is ``lobes`` arcs meeting at concave creases. ``crease_radius`` > 0
    rounds each crease with an arc of that radius tangent to both lobes (as
    extrusion dies leave it), so the boundary turns smoothly everywhere and the
    normal inside the solid near a crease turns at most 1 / crease_radius per
    unit of travel instead of spinning about the crease line.
    """
    r = 0.5 * lobe_diameter
    c = 0.5 * diameter - r  # lobe centres from the axis
    if not c > 0:
        raise ValueError(f"must be < diameter ({diameter:g}), got {lobe_diameter:g}")
    if not c < r:
        raise ValueError(f"must be > diameter / 2 = {0.5 * diameter:g} so the lobes cover the centre, "
                         f"got {lobe_diameter:g}")
    half_gap = c * math.sin(math.pi / lobes)  # half the distance between neighbouring lobe centres
    if not half_gap < r:
        raise ValueError(f"{lobe_diameter:g} is too small for {lobes} lobes to overlap")
    if crease_radius < 0:
        raise ValueError(f"crease_radius must be >= 0, got {crease_radius:g}")
    step = 2.0 * math.pi / lobes
    centres = [np.array([c * math.cos(math.pi / 2.0 + k * step), c * math.sin(math.pi / 2.0 + k * step)])
               for k in range(lobes)]
    # per crease (between lobe k and k+1): the tangent points on both lobes and the fillet's centre
    creases = []
    for k in range(lobes):
        a, b = centres[k], centres[(k + 1) % lobes]
        middle = 0.5 * (a + b)
        outward = middle / np.linalg.norm(middle)
        reach = math.sqrt((r + crease_radius) ** 2 - half_gap**2)
        fillet = middle + reach * outward
        on_a = a + r * (fillet - a) / np.linalg.norm(fillet - a)
        on_b = b + r * (fillet - b) / np.linalg.norm(fillet - b)
        creases.append((on_a, on_b, fillet))
    if crease_radius > 0:
        # a fillet wider than the notch would reach past the lobe tips: its tangent points must stay on the lobes' outer arcs
        tip_side = float(np.dot(creases[0][0] - centres[0], centres[0]))
        if tip_side < -r * math.cos(math.pi / lobes):
            raise ValueError(f"crease_radius {crease_radius:g} is too large for these lobes")
    segments: list[Segment] = []
    for k in range(lobes):
        start = creases[k - 1][1]  # where the previous crease leaves lobe k
        end = creases[k][0]
        a0 = math.atan2(start[1] - centres[k][1], start[0] - centres[k][0])
        a1 = math.atan2(end[1] - centres[k][1], end[0] - centres[k][0])
        segments.append(Arc(tuple(centres[k]), r, a0, (a1 - a0) % (2.0 * math.pi)))
        if crease_radius > 0:
            on_a, on_b, fillet = creases[k]
            f0 = math.atan2(on_a[1] - fillet[1], on_a[0] - fillet[0])
            f1 = math.atan2(on_b[1] - fillet[1], on_b[0] - fillet[0])
            segments.append(Arc(tuple(fillet), crease_radius, f0, -((f0 - f1) % (2.0 * math.pi))))
    return Profile(_snap(segments))


def _snap(segments: list[Segment]) -> Loop:
    """A loop from arcs whose shared ends agree to rounding: rounding is not a gap."""
    return Loop(segments)


def multihole(diameter: float, holes: int, hole_diameter: float, pitch_diameter: float,
              centre_hole_diameter: float = 0.0) -> Profile:
    """A disc with ``holes`` round holes on the circle of ``pitch_diameter`` (and optionally one on the axis)."""
    outline = Loop.circle((0.0, 0.0), 0.5 * diameter)
    loops = []
    for k in range(holes):
        phi = math.pi / 2.0 + 2.0 * math.pi * k / holes
        loops.append(Loop.circle((0.5 * pitch_diameter * math.cos(phi), 0.5 * pitch_diameter * math.sin(phi)),
                                 0.5 * hole_diameter))
    if centre_hole_diameter > 0:
        loops.append(Loop.circle((0.0, 0.0), 0.5 * centre_hole_diameter))
    return Profile(outline, loops)


def star(points: int, diameter: float, inner_diameter: float) -> Profile:
    """A star polygon: ``points`` tips on the circle of ``diameter``, notches on the circle of ``inner_diameter``."""
    vertices = []
    for k in range(2 * points):
        radius = 0.5 * (diameter if k % 2 == 0 else inner_diameter)
        phi = math.pi / 2.0 + math.pi * k / points
        vertices.append((radius * math.cos(phi), radius * math.sin(phi)))
    return Profile(Loop.polyline(vertices))


def ribbed_ring(diameter: float, inner_diameter: float, ribs: int, rib_width: float) -> Profile:
    """A ring whose bore is split by ``ribs`` straight ribs of ``rib_width`` meeting on the axis (a cross-partition ring for 4).

    Each opening between two ribs is a hole bounded by the two rib faces and
    an arc of the bore.
    """
    R, ri, w = 0.5 * diameter, 0.5 * inner_diameter, 0.5 * rib_width
    if ribs < 2:
        raise ValueError(f"ribs must be >= 2, got {ribs}")
    step = 2.0 * math.pi / ribs
    corner = w / math.sin(0.5 * step)  # where the faces of neighbouring ribs meet, on the bisector
    holes = []
    for k in range(ribs):
        a, b = k * step, (k + 1) * step  # rib directions bounding opening k
        mid = 0.5 * (a + b)
        tip = (corner * math.cos(mid), corner * math.sin(mid))
        # rib a's face on the opening side: the line at distance w from the rib's axis, towards mid
        face_a = math.asin(w / ri)  # angle on the bore where the face meets it, measured from the rib
        start_angle, end_angle = a + face_a, b - face_a
        if not end_angle > start_angle or corner >= ri:
            raise ValueError(f"{rib_width:g} leaves no opening in a bore of {inner_diameter:g}")
        p_start = (ri * math.cos(start_angle), ri * math.sin(start_angle))
        p_end = (ri * math.cos(end_angle), ri * math.sin(end_angle))
        holes.append(Loop([Line(tip, p_start), Arc((0.0, 0.0), ri, start_angle, end_angle - start_angle), Line(p_end, tip)]))
    return Profile(Loop.circle((0.0, 0.0), R), holes)


# ---- the compiled distance ---------------------------------------------------------


@kernel(inline=True)
def profile_distance(x, y, rows, first, count):
    """Signed distance of (x, y) to a profile's boundary (> 0 inside), its outward gradient and nearest point.

    ``rows`` is a flat float64 array holding :meth:`Profile.kernel_rows`
    (``count`` rows of SEGMENT_WIDTH from index ``first``). Returns
    ``(signed, gx, gy, qx, qy)``: the gradient is the unit outward normal
    direction of the distance field (away from the solid outside, towards
    the boundary inside).
    """
    best = math.inf
    inside = False
    qx, qy = x, y
    for s in range(count):
        o = first + s * 14
        if rows[o] == 0.0:  # line
            x0, y0, x1, y1 = rows[o + 1], rows[o + 2], rows[o + 3], rows[o + 4]
            dx, dy = x1 - x0, y1 - y0
            t = ((x - x0) * dx + (y - y0) * dy) / (dx * dx + dy * dy)
            if t <= 0.0:
                px, py = x0, y0
                side = (x - x0) * rows[o + 10] + (y - y0) * rows[o + 11] < 0.0
            elif t >= 1.0:
                px, py = x1, y1
                side = (x - x1) * rows[o + 12] + (y - y1) * rows[o + 13] < 0.0
            else:
                px, py = x0 + t * dx, y0 + t * dy
                side = dx * (y - y0) - dy * (x - x0) > 0.0
        else:  # arc
            cx, cy, r = rows[o + 1], rows[o + 2], rows[o + 3]
            vx, vy = x - cx, y - cy
            dv = math.sqrt(vx * vx + vy * vy)
            big = rows[o + 8]
            if big == 2.0 or dv == 0.0:
                within = True
            else:
                u0x, u0y, u1x, u1y = rows[o + 4], rows[o + 5], rows[o + 6], rows[o + 7]
                after_start = u0x * vy - u0y * vx >= 0.0
                before_end = vx * u1y - vy * u1x >= 0.0
                if big == 1.0:
                    within = after_start or before_end
                else:
                    within = after_start and before_end
            if within:
                if dv > 0.0:
                    px, py = cx + r * vx / dv, cy + r * vy / dv
                else:
                    px, py = cx + r, cy
                side = (dv < r) if rows[o + 9] == 1.0 else (dv > r)
            else:
                e0x, e0y = cx + r * rows[o + 4], cy + r * rows[o + 5]
                e1x, e1y = cx + r * rows[o + 6], cy + r * rows[o + 7]
                if (x - e0x) ** 2 + (y - e0y) ** 2 <= (x - e1x) ** 2 + (y - e1y) ** 2:
                    px, py = e0x, e0y
                    side = (x - e0x) * rows[o + 10] + (y - e0y) * rows[o + 11] < 0.0
                else:
                    px, py = e1x, e1y
                    side = (x - e1x) * rows[o + 12] + (y - e1y) * rows[o + 13] < 0.0
        d2 = (x - px) * (x - px) + (y - py) * (y - py)
        if d2 < best:
            best = d2
            inside = side
            qx, qy = px, py
    distance = math.sqrt(best)
    if distance > 0.0:
        gx, gy = (x - qx) / distance, (y - qy) / distance
        if inside:
            return distance, -gx, -gy, qx, qy
        return -distance, gx, gy, qx, qy
    return 0.0, 0.0, 0.0, qx, qy
