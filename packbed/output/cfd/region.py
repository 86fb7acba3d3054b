"""The solid and fluid regions of a treated bed, as closed manifold surfaces with named patches.

Booleans are manifold3d's (exact on the input triangles, guaranteed manifold
output), not hand-written: the particles (each its shape's ``Shape.mesh()``,
placed and treated) and any bridges are united into one solid; the fluid is
the column interior minus that solid. The column runs from ``inlet_length``
below the base to ``outlet_length`` above the highest particle point, so the
inlet and outlet planes meet no particle; the base itself is not a wall of
the fluid (a flow solver wants an open inlet), which is why element–base
contacts are not treated.

Patches of the fluid: ``inlet`` (the bottom plane), ``outlet`` (the top),
``wall`` (the column's side) and ``particles`` (every face of the solid).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from packbed.output.cfd.treatment import Treatment
from packbed.output.progress import stage
from packbed.errors import PackbedError
from packbed.output.export import COLUMN_SECTIONS, element_groups, local_meshes
from packbed.kernels.rotation import matrices

PATCHES = ("inlet", "outlet", "wall", "particles")

#: Contacts closer than this (Dp) are bridged by ``bridges`` and counted by ``shrink``.
CONTACT_TOLERANCE = 0.01
#: Default lengths of empty column below the base and above the bed (Dp).
INLET_LENGTH = 1.0
OUTLET_LENGTH = 1.0
#: Monte Carlo points for the bed's porosity in the region the exported porosity is measured in.
POROSITY_POINTS = 400_000
#: A cap may take at most this share of a particle's volume; a cut that would take more is refused.
MAX_CAP_SHARE = 0.1
#: Sections of a bridge's circle.
BRIDGE_SECTIONS = 24


@dataclass
class PatchedSurface:
    """A closed triangle surface; ``patch[f]`` indexes ``names``."""

    vertices: np.ndarray  # (V, 3) float64
    faces: np.ndarray  # (F, 3) int64
    patch: np.ndarray  # (F,) int64
    names: tuple[str, ...]
    info: dict[str, Any] = field(default_factory=dict)
    # the manifold3d region it was cut from, kept to measure it in other zones (the flow solver's section)
    region: Any = field(default=None, repr=False)

    def faces_of(self, name: str) -> np.ndarray:
        return self.faces[self.patch == self.names.index(name)]


def _manifold3d():
    try:
        import manifold3d
    except ImportError:  # pragma: no cover - a declared dependency
        raise PackbedError("the fluid and solid regions need manifold3d: pip install 'packbed[cfd]'") from None
    return manifold3d


def _to_manifold(vertices: np.ndarray, faces: np.ndarray):
    m3d = _manifold3d()
    # fresh, writable copies: the binding refuses read-only views (as to_mesh64() hands out)
    mesh = m3d.Mesh64(vert_properties=np.array(vertices, dtype=np.float64, order="C"),
                      tri_verts=np.array(faces, dtype=np.uint64, order="C"))
    solid = m3d.Manifold(mesh)
    if solid.status() != m3d.Error.NoError:
        raise PackbedError(f"a particle mesh is not a manifold solid ({solid.status()}); cannot build the region")
    return solid


def _transform(rot: np.ndarray, centre: np.ndarray) -> np.ndarray:
    return np.column_stack([rot, centre])


def bed_contacts(bed: Any, shapes: Sequence[Any], tolerance: float):
    """Element–element and element–wall contacts closer than ``tolerance`` (the base is no wall of the fluid)."""
    from packbed.solids.geometry import BedGeometry
    from packbed.solids.proximity import find_contacts

    return find_contacts(BedGeometry.from_bed(bed, shapes), tolerance, base=False)


def treated_particles(bed: Any, shapes: Sequence[Any], treatment: Treatment,
                      tolerance: float = CONTACT_TOLERANCE) -> tuple[list[Any], dict[str, Any]]:
    """Every element as a manifold, treated; bridges appended as more manifolds; what was done."""
    from packbed.solids.proximity import WALL

    groups, group = element_groups(bed, shapes)  # drawn variants have their own meshes
    meshes = local_meshes(groups)
    locals_ = []
    for mesh in meshes:
        vertices = np.asarray(mesh.vertices, dtype=float)
        if treatment.kind == "shrink":
            vertices = vertices * treatment.value  # the local frame's origin is the centroid
        locals_.append(_to_manifold(vertices, np.asarray(mesh.faces)))
    rots = matrices(np.asarray(bed.quats, dtype=float))
    centres = np.asarray(bed.centres, dtype=float)
    rc = 0.5 * bed.column_diameter
    info: dict[str, Any] = {"treatment": str(treatment)}
    reach = treatment.value if treatment.kind == "caps" else tolerance
    contacts = bed_contacts(bed, shapes, reach)
    info["contacts_found"] = len(contacts)
    info["contact_tolerance"] = reach
    solids = [locals_[int(k)].transform(_transform(rots[e], centres[e])) for e, k in enumerate(group)]
    if treatment.kind == "shrink":
        # a contact stays closed if its overlap is deeper than what shrinking pulls each surface back
        f = treatment.value
        pull = np.zeros(len(contacts))
        for c in range(len(contacts)):
            e, o = contacts.element[c], contacts.other[c]
            pull[c] = (1 - f) * abs((contacts.point[c] - centres[e]) @ contacts.normal[c])
            if o >= 0:
                pull[c] += (1 - f) * abs((centres[o] - contacts.point[c]) @ contacts.normal[c])
        info["contacts_treated"] = int(np.count_nonzero(contacts.gap + pull > 0))
        info["contacts_left_closed"] = int(np.count_nonzero(contacts.gap + pull <= 0))
    elif treatment.kind == "caps":
        gap = treatment.value
        whole = [solid.volume() for solid in solids]
        refused = 0

        def cut(e: int, normal, offset: float) -> bool:
            # a cap takes a sliver; where contacts crowd one spot from opposite sides their planes can
            # cross inside the particle and take most of it: such a cut is refused, and counted
            trimmed = solids[e].trim_by_plane(tuple(float(x) for x in normal), float(offset))
            if trimmed.is_empty() or trimmed.volume() < (1.0 - MAX_CAP_SHARE) * whole[e]:
                return False
            solids[e] = trimmed
            return True

        for c in range(len(contacts)):
            e, o = int(contacts.element[c]), int(contacts.other[c])
            n, p = contacts.normal[c], contacts.point[c]
            if o == WALL:
                # keep x·n <= Rc - gap: the cap is GAP from the wall
                done = cut(e, -n, -(rc - gap))
            else:
                mid = float(p @ n)
                done = cut(e, -n, -(mid - 0.5 * gap))
                done = cut(o, n, mid + 0.5 * gap) and done
            refused += not done
        info["contacts_treated"] = len(contacts) - refused
        info["contacts_left_untreated"] = refused
    elif treatment.kind == "bridges":
        m3d = _manifold3d()
        radius = 0.5 * treatment.value
        for c in range(len(contacts)):
            n, p = contacts.normal[c], contacts.point[c]
            half = 0.5 * max(float(contacts.gap[c]), 0.0) + treatment.value  # ends buried a diameter deep
            solids.append(_bridge(m3d, p, n, radius, half))
        info["contacts_treated"] = len(contacts)
        info["bridges"] = len(contacts)
    else:
        info["contacts_treated"] = 0
    return solids, info


def _bridge(m3d, point: np.ndarray, normal: np.ndarray, radius: float, half: float):
    """A cylinder of ``radius`` along ``normal`` through ``point``, ``half`` long each way."""
    bar = m3d.Manifold.cylinder(2.0 * half, radius, radius, BRIDGE_SECTIONS, True)
    z = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return bar.transform(np.column_stack([x, y, z, point]))


def _union(solids: list[Any]):
    m3d = _manifold3d()
    return m3d.Manifold.batch_boolean(solids, m3d.OpType.Add)


def column_span(bed: Any, shapes: Sequence[Any], inlet_length: float, outlet_length: float) -> tuple[float, float]:
    """z of the inlet and outlet planes: ``inlet_length`` below the base, ``outlet_length`` above the bed's top point."""
    from packbed.output.export import bed_mesh, bed_top

    return -float(inlet_length), bed_top(bed_mesh(bed, shapes)) + float(outlet_length)


def _column(rc: float, z0: float, z1: float):
    m3d = _manifold3d()
    return m3d.Manifold.cylinder(z1 - z0, rc, rc, COLUMN_SECTIONS, False).translate((0.0, 0.0, z0))


def _slab(solid, z0: float, z1: float):
    return solid.trim_by_plane((0.0, 0.0, 1.0), z0).trim_by_plane((0.0, 0.0, -1.0), -z1)


def mesh_quality(vertices: np.ndarray, faces: np.ndarray) -> dict[str, Any]:
    """Smallest triangle angle (degrees), shortest edge (Dp), and how many triangles have an angle under 1 degree."""
    tri = vertices[faces]
    edges = [tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 1], tri[:, 0] - tri[:, 2]]
    lengths = np.stack([np.linalg.norm(e, axis=1) for e in edges], axis=1)
    angles = []
    for k in range(3):
        a, b = -edges[k - 1], edges[k]  # the two edges leaving vertex k
        cos = np.einsum("ij,ij->i", a, b) / np.maximum(lengths[:, k - 1] * lengths[:, k], 1e-300)
        angles.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    smallest = np.min(np.stack(angles, axis=1), axis=1)
    return {"triangles": int(len(faces)), "min_angle_deg": float(smallest.min()),
            "shortest_edge": float(lengths.min()), "triangles_under_1deg": int(np.count_nonzero(smallest < 1.0))}


def bed_porosity(bed: Any, shapes: Sequence[Any], z0: float, z1: float, points: int = POROSITY_POINTS,
                 seed: int = 0) -> tuple[float, float]:
    """Monte Carlo porosity of the untreated bed in r < Rc, z0 < z < z1 (the kernels' solids), ± standard error."""
    from packbed.solids.geometry import BedGeometry
    from packbed.solids.sampling import cylinder_sampler, void_fraction

    geometry = BedGeometry.from_bed(bed, shapes)
    value, stderr, _ = void_fraction(geometry, cylinder_sampler(0.5 * bed.column_diameter, z0, z1), points,
                                     np.random.default_rng(seed))
    return value, stderr


def _patched(solid, names: tuple[str, ...], classify) -> PatchedSurface:
    mesh = solid.to_mesh64()
    vertices = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    faces = np.asarray(mesh.tri_verts, dtype=np.int64).reshape(-1, 3)
    run_index = np.asarray(mesh.run_index, dtype=np.int64) // 3
    run_original = np.asarray(mesh.run_original_id, dtype=np.int64)
    origin = np.repeat(run_original, np.diff(run_index)) if len(run_original) else np.zeros(len(faces), np.int64)
    patch = classify(vertices, faces, origin)
    return PatchedSurface(vertices, faces, patch, names)


def _volume_share(solid, column, z0: float, z1: float) -> float:
    """The share of the column between the planes z0 and z1 that ``solid`` fills (exact, manifold3d)."""
    return _slab(solid, z0, z1).volume() / _slab(column, z0, z1).volume()


def _porosity_info(bed, shapes, region_solid, column, z_top: float, info: dict[str, Any], fluid: bool) -> None:
    """Porosity of the exported geometry in the bed zone (0 < z < top point) beside the bed's Monte Carlo value."""
    share = _volume_share(region_solid, column, 0.0, z_top)
    porosity = share if fluid else 1.0 - share
    mc, err = bed_porosity(bed, shapes, 0.0, z_top)
    info["porosity_zone"] = [0.0, z_top]
    info["porosity_exported"] = porosity
    info["porosity_bed"] = mc
    info["porosity_bed_stderr"] = err
    info["porosity_change"] = porosity - mc


def fluid_region(bed: Any, shapes: Sequence[Any], treatment: Treatment, *, inlet_length: float = INLET_LENGTH,
                 outlet_length: float = OUTLET_LENGTH, tolerance: float = CONTACT_TOLERANCE) -> PatchedSurface:
    """The column interior minus the treated particles: one closed manifold, patches inlet, outlet, wall, particles."""
    if inlet_length < 0 or outlet_length < 0:
        raise PackbedError(f"inlet and outlet lengths must be >= 0 Dp, got {inlet_length:g} and {outlet_length:g}")
    with stage(f"treatment ({treatment}, {len(bed)} elements)"):
        solids, info = treated_particles(bed, shapes, treatment, tolerance)
    z0, z1 = column_span(bed, shapes, inlet_length, outlet_length)
    rc = 0.5 * bed.column_diameter
    column = _column(rc, z0, z1).as_original()
    column_id = column.original_id()
    with stage("union and boolean (column minus particles)"):  # manifold3d is lazy: is_empty() evaluates
        solid = _union(solids)
        fluid = column - solid
        if fluid.is_empty():
            raise PackbedError("the fluid region is empty: the particles fill the column")
        # decompose() gives every closed shell: the fluid's outer ones (volume > 0) and the surfaces of
        # particle clusters that touch nothing (volume < 0, holes in the fluid)
        shells = [part.volume() for part in fluid.decompose()]
    info["fluid_bodies"] = sum(1 for v in shells if v > 0)
    info["free_particle_clusters"] = sum(1 for v in shells if v < 0)
    info["column"] = {"radius": rc, "z_inlet": z0, "z_outlet": z1, "sections": COLUMN_SECTIONS}

    def classify(vertices, faces, origin):
        patch = np.full(len(faces), PATCHES.index("particles"), dtype=np.int64)
        on_column = origin == column_id
        tri = vertices[faces[on_column]]
        normal_z = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        normal_z = normal_z[:, 2] / np.maximum(np.linalg.norm(normal_z, axis=1), 1e-300)
        sub = np.full(len(tri), PATCHES.index("wall"))
        sub[normal_z < -0.999] = PATCHES.index("inlet")
        sub[normal_z > 0.999] = PATCHES.index("outlet")
        patch[on_column] = sub
        return patch

    surface = _patched(fluid, PATCHES, classify)
    z_top = z1 - outlet_length
    with stage("porosity check (exported geometry against Monte Carlo)"):
        _porosity_info(bed, shapes, fluid, _column(rc, z0, z1), z_top, info, fluid=True)
    info["quality"] = mesh_quality(surface.vertices, surface.faces)
    info["patches"] = {name: int(np.count_nonzero(surface.patch == k)) for k, name in enumerate(PATCHES)}
    info["volume"] = fluid.volume()
    surface.info = info
    surface.region = fluid
    return surface


def section_porosity(surface: PatchedSurface, z0: float, z1: float) -> float:
    """Porosity of the exported fluid geometry between the planes z0 and z1 (exact, manifold3d): with the
    bed's own there, what the treatment changed, and with the meshed fluid's, what the mesher lost."""
    if surface.region is None:
        raise PackbedError("section_porosity needs a fluid region from fluid_region()")
    return _volume_share(surface.region, _column(surface.info["column"]["radius"], z0 - 1.0, z1 + 1.0), z0, z1)


def solid_region(bed: Any, shapes: Sequence[Any], treatment: Treatment, *,
                 tolerance: float = CONTACT_TOLERANCE) -> PatchedSurface:
    """The treated particles (and bridges) united into one manifold; one patch, ``particles``."""
    with stage(f"treatment ({treatment}, {len(bed)} elements)"):
        solids, info = treated_particles(bed, shapes, treatment, tolerance)
    with stage("union (the particles into one solid)"):  # manifold3d is lazy: the mesh read evaluates
        solid = _union(solids)
        surface = _patched(solid, ("particles",), lambda v, f, o: np.zeros(len(f), dtype=np.int64))
    rc = 0.5 * bed.column_diameter
    z_top = float(surface.vertices[:, 2].max())
    # the zone is the column's: what of the solid pokes through the wall is not counted
    column = _column(rc, -1.0, z_top + 1.0)
    with stage("porosity check (exported geometry against Monte Carlo)"):
        _porosity_info(bed, shapes, solid ^ column, column, z_top, info, fluid=False)
    info["solid_bodies"] = sum(1 for part in solid.decompose() if part.volume() > 0)
    info["quality"] = mesh_quality(surface.vertices, surface.faces)
    info["volume"] = solid.volume()
    surface.info = info
    return surface
