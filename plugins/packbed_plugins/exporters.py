"""Bed exporters: surface meshes (STL, OBJ, PLY via trimesh) and an unstructured grid with per-element data (VTU via meshio).

Each exporter is called as ``exporter(bed, shapes, path, report=..., **options)``
and writes ``path`` atomically (a half-written file never carries the final
name). Its options are declared in its ``params`` (:class:`packbed.config.schema.Param`),
which ``packbed export --option KEY=VALUE`` and ``packbed plugins`` read:
``with_column``, ``column_height``, ``wall_thickness`` (the column as one closed,
open-topped thin-walled cup, :mod:`packbed.output.export`); ``treat``, ``region``,
``inlet_length``, ``outlet_length``, ``contact_tolerance`` (a contact-treated
region instead of separate bodies, :mod:`packbed.output.cfd.region`: the treated
particles united, ``solid``, or the column interior minus them, ``fluid``, one
closed manifold with named patches; STL: one named solid per patch; OBJ:
groups; PLY, VTU: a per-face ``patch`` index). ``report`` is the run's
``report.json``: VTU writes the per-element fields its analysers declare.

Return a dict describing what was written (bodies, faces, fields).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from packbed.errors import PackbedError
from packbed.output.progress import stage
from packbed.output.export import (REGION_BYTES_PER_FACE, WALL_THICKNESS, add_column, atomic_path, bed_mesh,
                                   bed_mesh_memory, bed_mesh_size, element_fields, face_fields)
from packbed.plugin import hookimpl
from packbed.config.schema import Param

# Bounds that the region and case code check with their own messages are left to it: the schema checks types.
COLUMN_PARAMS = {
    "with_column": Param(bool, False, help="add the column as one closed, open-topped thin-walled cup"),
    "column_height": Param(float, None, gt=0, optional=True,
                           help="height of the column wall, in Dp (default: the bed top rounded up to a whole Dp)"),
    "wall_thickness": Param(float, WALL_THICKNESS, gt=0, help="thickness of the column wall and base, in Dp"),
}
#: Longest inlet or outlet section of a fluid region, in Dp.
MAX_LENGTH = 1000.0
REGION_PARAMS = {
    "treat": Param(str, None, optional=True, help="contact treatment: shrink:F, caps:GAP, bridges:R or none"),
    "region": Param(str, None, optional=True, choices=("solid", "fluid"),
                    help="write one treated region: the particles united (solid) or the column interior minus them (fluid)"),
    # bounded above: a length of 1e300 Dp broke the mesh arithmetic (exit 1); a CFD inlet or
    # outlet is a few Dp to a few hundred, and a contact is closer than half a Dp
    "inlet_length": Param(float, None, optional=True, le=MAX_LENGTH,
                          help="fluid: empty column below the base, in Dp (default 1)"),
    "outlet_length": Param(float, None, optional=True, le=MAX_LENGTH,
                           help="fluid: empty column above the highest particle point, in Dp (default 1)"),
    "contact_tolerance": Param(float, None, optional=True, le=0.5,
                               help="surfaces closer than this (Dp) are a contact (default 0.01)"),
}
# packbed export --units sets it to one Dp in mm, cm or m (packbed.output.export.unit_options); the bed stays in Dp
SCALE_PARAMS = {
    "scale": Param(float, 1.0, gt=0, help="multiply every written coordinate by this (--units sets it from "
                                           "units.particle_size); 1: Dp"),
}
OPTIONS = (*COLUMN_PARAMS, *SCALE_PARAMS, "report")
REGION_OPTIONS = tuple(REGION_PARAMS)


def wants_region(options: dict[str, Any]) -> bool:
    return options.get("region") is not None or options.get("treat") not in (None, "", "none")


def build_region(bed: Any, shapes: Any, options: dict[str, Any]):
    """The treated solid or fluid region the options ask for (a :class:`packbed.output.cfd.region.PatchedSurface`)."""
    from packbed.output.cfd.region import CONTACT_TOLERANCE, INLET_LENGTH, OUTLET_LENGTH, fluid_region, solid_region
    from packbed.output.cfd.treatment import parse_treatment

    if options.get("with_column"):
        raise PackbedError("--with-column: not with --region/--treat (the fluid region has the column wall as its patch 'wall')")
    treatment = parse_treatment(options.get("treat"))
    region = options.get("region") or "solid"
    if region not in ("solid", "fluid"):
        raise PackbedError(f"--region: {region!r} is not a region; allowed: solid, fluid")
    tolerance = options.get("contact_tolerance")
    tolerance = CONTACT_TOLERANCE if tolerance is None else float(tolerance)
    if not tolerance > 0:
        raise PackbedError(f"--contact-tol: must be > 0 Dp, got {tolerance:g}")
    if region == "solid":
        return solid_region(bed, shapes, treatment, tolerance=tolerance)
    inlet = options.get("inlet_length")
    outlet = options.get("outlet_length")
    return fluid_region(bed, shapes, treatment, tolerance=tolerance,
                        inlet_length=INLET_LENGTH if inlet is None else float(inlet),
                        outlet_length=OUTLET_LENGTH if outlet is None else float(outlet))


def region_info(bed: Any, surface: Any, region: str) -> dict[str, Any]:
    return {"elements": len(bed), "faces": len(surface.faces), "region": region, "patches": list(surface.names),
            **surface.info}


class _Exporter:
    name: str
    suffix: str
    description: str
    params = {**COLUMN_PARAMS, **REGION_PARAMS, **SCALE_PARAMS}

    def export_region(self, bed: Any, shapes: Any, path: str | Path, options: dict[str, Any]) -> dict[str, Any]:
        from packbed.output.cfd.writers import WRITERS

        self.check(options)
        surface = build_region(bed, shapes, options)
        scale = float(options.get("scale") or 1.0)
        if scale != 1.0:  # the region is built and measured in Dp; only what is written is scaled
            surface = dataclasses.replace(surface, vertices=surface.vertices * scale)
        with stage(f"writing {self.name} ({len(surface.faces)} triangles)"):
            WRITERS[self.name](surface, Path(path))
        return region_info(bed, surface, options.get("region") or "solid")

    def memory(self, bed: Any, shapes: Any, options: dict[str, Any]) -> int | None:
        """The placed bodies' arrays and the writer's copy (packbed.output.export.BYTES_PER_FACE); a treated
        region, the boolean of them all, REGION_BYTES_PER_FACE a body face."""
        if wants_region(options):
            return bed_mesh_size(bed, shapes)[1] * REGION_BYTES_PER_FACE
        return bed_mesh_memory(bed, shapes)

    def check(self, options: dict[str, Any]) -> None:
        known = (*self.params, "report")
        unknown = sorted(set(options) - set(known))
        if unknown:
            raise PackbedError(f"export {self.name}: unknown option(s) {', '.join(unknown)}; known: {', '.join(known)}")

    def mesh(self, bed: Any, shapes: Any, options: dict[str, Any]):
        self.check(options)
        mesh = bed_mesh(bed, shapes)
        if options.get("with_column"):
            mesh = add_column(
                mesh, bed.column_diameter, options.get("column_height"), options.get("wall_thickness") or WALL_THICKNESS
            )
        scale = float(options.get("scale") or 1.0)
        if scale != 1.0:
            mesh = dataclasses.replace(mesh, vertices=mesh.vertices * scale)
        return mesh

    def __repr__(self) -> str:
        return f"<exporter {self.name} ({self.suffix})>"


class TrimeshExporter(_Exporter):
    """One surface of all bodies, in a format trimesh writes."""

    def __init__(self, name: str, suffix: str, description: str, **export_kwargs: Any):
        self.name, self.suffix, self.description = name, suffix, description
        self.export_kwargs = export_kwargs

    def __call__(self, bed: Any, shapes: Any, path: str | Path, **options: Any) -> dict[str, Any]:
        if wants_region(options):
            return self.export_region(bed, shapes, path, options)
        mesh = self.mesh(bed, shapes, options)
        surface = mesh.trimesh()
        fields: list[str] = []
        if self.name == "ply":
            # PLY carries per-face properties: let a viewer colour by element
            for key, values in face_fields(mesh, element_fields(bed)).items():
                if key in ("element_id", "kind"):
                    surface.face_attributes[key] = values.astype(np.int32)
                    fields.append(key)
        data = surface.export(file_type=self.name, **self.export_kwargs)
        with atomic_path(Path(path)) as tmp:
            tmp.write_bytes(data if isinstance(data, bytes) else data.encode())
        return {"elements": len(bed), "column": bool(options.get("with_column")), "faces": len(mesh.faces), "fields": fields}


class VtuExporter(_Exporter):
    """A VTK unstructured grid of triangles with per-element cell data, for ParaView."""

    name = "vtu"
    suffix = ".vtu"
    description = ("VTK unstructured grid; cell data: element_id, kind, height, status and the per-element fields "
                   "the run's analysers declare (overlap, coordination)")

    def __call__(self, bed: Any, shapes: Any, path: str | Path, **options: Any) -> dict[str, Any]:
        import meshio

        if wants_region(options):
            return self.export_region(bed, shapes, path, options)
        mesh = self.mesh(bed, shapes, options)
        fields = element_fields(bed, options.get("report"))
        if "height" in fields:  # a length: in the unit the coordinates are written in (--units)
            fields["height"] = fields["height"] * float(options.get("scale") or 1.0)
        cells = face_fields(mesh, fields)
        grid = meshio.Mesh(
            mesh.vertices, [("triangle", mesh.faces)], cell_data={key: [values] for key, values in cells.items()}
        )
        with atomic_path(Path(path)) as tmp:
            meshio.write(tmp, grid, file_format="vtu")
        return {"elements": len(bed), "column": bool(options.get("with_column")), "faces": len(mesh.faces),
                "fields": list(cells)}


class OpenFoamExporter:
    """A case directory for blockMesh + snappyHexMesh + simpleFoam (:mod:`packbed.output.cfd.openfoam`)."""

    name = "openfoam"
    suffix = ""  # a directory: never chosen from --out's suffix
    default_name = "openfoam"
    description = "OpenFOAM v1912 case directory: fluid region STL, blockMesh/snappyHexMesh/simpleFoam dictionaries"
    params = {
        **REGION_PARAMS,
        "cells_per_dp": Param(float, None, optional=True, help="background cells per Dp (default 8)"),
        "refinement": Param(int, None, optional=True, help="snappyHexMesh refinement levels at the particles (default 1)"),
        "layers": Param(int, None, optional=True,
                        help="prism layers snappyHexMesh adds at the particles and the wall (default 3; 0: none, "
                             "docs/cfd.md measures what they do to Δp/L)"),
        "reynolds": Param(float, None, optional=True,
                          help="particle Reynolds number Re_p = u·Dp/nu (default 5; with units, sets the velocity)"),
        "velocity": Param(float, None, optional=True,
                          help="superficial velocity in m/s instead of reynolds: needs the run's units.particle_size "
                               "and density, viscosity"),
        "density": Param(float, None, optional=True,
                         help="fluid density, kg/m³: with the run's units.particle_size and viscosity a case in SI "
                              "units (default: the run's pressure_drop analyser's)"),
        "viscosity": Param(float, None, optional=True,
                           help="fluid dynamic viscosity, Pa·s (default: the run's pressure_drop analyser's)"),
        "iterations": Param(int, None, optional=True, help="simpleFoam iterations at most (default 2000)"),
        "convergence_tolerance": Param(float, None, optional=True,
                                       help="stop when Δp/L's mean over the window is within this of its value, "
                                            "relative (default 1e-3)"),
        "convergence_window": Param(int, None, optional=True, help="iterations that mean spans (default 50)"),
        "with_column": Param(bool, False, help="not for a case: its fluid region has the column as its wall"),
    }
    OPTIONS = (*params, "report")

    def memory(self, bed: Any, shapes: Any, options: dict[str, Any]) -> int:
        """The case's fluid region, REGION_BYTES_PER_FACE a body face (meshing it later is bounded by
        ``packbed cfd``'s own estimate of the cells)."""
        return bed_mesh_size(bed, shapes)[1] * REGION_BYTES_PER_FACE

    def __call__(self, bed: Any, shapes: Any, path: str | Path, **options: Any) -> dict[str, Any]:
        from packbed.output.cfd.openfoam import write_case
        from packbed.output.cfd.region import CONTACT_TOLERANCE, INLET_LENGTH, OUTLET_LENGTH
        from packbed.output.cfd.treatment import parse_treatment

        unknown = sorted(set(options) - set(self.OPTIONS))
        if unknown:
            raise PackbedError(f"export openfoam: unknown option(s) {', '.join(unknown)}; known: {', '.join(self.OPTIONS)}")
        if options.get("with_column"):
            raise PackbedError("--with-column: not with --format openfoam (the case meshes the fluid region, whose wall is the column)")
        if options.get("region") not in (None, "fluid"):
            raise PackbedError(f"--region: openfoam meshes the fluid region; got {options['region']!r}")
        settings = case_settings(options)
        pick = lambda key, default: default if options.get(key) is None else float(options[key])  # noqa: E731
        info = write_case(bed, shapes, Path(path), parse_treatment(options.get("treat")), settings,
                          inlet_length=pick("inlet_length", INLET_LENGTH),
                          outlet_length=pick("outlet_length", OUTLET_LENGTH),
                          tolerance=pick("contact_tolerance", CONTACT_TOLERANCE))
        steps = [f"cells estimated before meshing: about {info['cells_estimated']:,}",
                 *(f"warning: {w}" for w in info.get("warnings", ())),
                 f"mesh and solve: packbed cfd solve {Path(path)} (or {Path(path)}/Allrun after sourcing OpenFOAM's "
                 "bashrc; OpenFOAM v1912: apt-get install openfoam)"]
        return {"elements": len(bed), "region": "fluid", **info, "next_steps": steps}

    def __repr__(self) -> str:
        return "<exporter openfoam (case directory)>"


def run_fluid(report: Any) -> dict[str, float]:
    """The fluid the run's ``pressure_drop`` analyser was given (density, viscosity), or nothing."""
    results = (report or {}).get("results") if isinstance(report, dict) else None
    params = ((results or {}).get("pressure_drop") or {}).get("params") if isinstance(results, dict) else None
    if not isinstance(params, dict):
        return {}
    return {key: float(params[key]) for key in ("density", "viscosity")
            if isinstance(params.get(key), (int, float)) and not isinstance(params.get(key), bool)}


def case_settings(options: dict[str, Any]):
    """The case's settings from the exporter's options: units from the run's ``units.particle_size`` and the fluid
    (the options', else the run's pressure_drop analyser's), so a case is in SI units only when all three are known."""
    from packbed.output.cfd.openfoam import CaseSettings
    from packbed.output.export import run_particle_size

    report = options.get("report")
    size = run_particle_size(report)
    given_fluid = {k: float(options[k]) for k in ("density", "viscosity") if options.get(k) is not None}
    if size is None:
        fluid = given_fluid  # without units a fluid or a velocity is refused by check_settings, saying why
    else:
        fluid = given_fluid or run_fluid(report)
        if not fluid and options.get("velocity") is None:
            size = None  # units.particle_size but no fluid: the dimensionless case, at Re_p
    defaults = CaseSettings()
    given = {key: options[key] if options.get(key) is not None else getattr(defaults, key)
             for key in ("cells_per_dp", "refinement", "layers", "iterations", "convergence_tolerance",
                         "convergence_window")}
    return CaseSettings(**given, reynolds=options.get("reynolds"), velocity=options.get("velocity"),
                        particle_size=size, density=fluid.get("density"), dynamic_viscosity=fluid.get("viscosity"))


EXPORTERS = (
    TrimeshExporter("stl", ".stl", "binary STL surface, one closed body per element"),
    # no vertex normals: a cylinder's rim vertices are shared by cap and side, smoothing would round its edges
    TrimeshExporter("obj", ".obj", "Wavefront OBJ surface, one closed body per element", include_normals=False),
    TrimeshExporter("ply", ".ply", "binary PLY surface; face properties element_id, kind"),
    VtuExporter(),
    OpenFoamExporter(),
)


@hookimpl
def packbed_register_exporters(registry):
    for exporter in EXPORTERS:
        registry.add(exporter)
