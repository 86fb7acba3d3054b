"""Bed exporters: surface meshes (STL, OBJ, PLY via trimesh) and an unstructured grid with per-element data (VTU via meshio).

Each exporter is called as ``exporter(bed, shapes, path, **options)`` and
writes ``path`` atomically (a half-written file never carries the final
name). Options, shared by all formats:

``with_column`` (bool, default False)
    append the column as one closed, open-topped thin-walled cup (see
    :mod:`packbed.export`).
``column_height`` (float, Dp)
    height of the column wall; default: the bed top rounded up to a whole Dp.
``wall_thickness`` (float, Dp, default 0.1)
    thickness of the column wall and base, outward of r = Rc and below z = 0.
``report`` (dict)
    the run's ``report.json``; VTU takes per-element overlap from it.

Return a dict describing what was written (bodies, faces, fields).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from packbed.errors import PackbedError
from packbed.export import WALL_THICKNESS, add_column, atomic_path, bed_mesh, element_fields, face_fields
from packbed.plugin import hookimpl

OPTIONS = ("with_column", "column_height", "wall_thickness", "report")


class _Exporter:
    name: str
    suffix: str
    description: str

    def mesh(self, bed: Any, shapes: Any, options: dict[str, Any]):
        unknown = sorted(set(options) - set(OPTIONS))
        if unknown:
            raise PackbedError(f"export {self.name}: unknown option(s) {', '.join(unknown)}; known: {', '.join(OPTIONS)}")
        mesh = bed_mesh(bed, shapes)
        if options.get("with_column"):
            mesh = add_column(
                mesh, bed.column_diameter, options.get("column_height"), options.get("wall_thickness") or WALL_THICKNESS
            )
        return mesh

    def __repr__(self) -> str:
        return f"<exporter {self.name} ({self.suffix})>"


class TrimeshExporter(_Exporter):
    """One surface of all bodies, in a format trimesh writes."""

    def __init__(self, name: str, suffix: str, description: str, **export_kwargs: Any):
        self.name, self.suffix, self.description = name, suffix, description
        self.export_kwargs = export_kwargs

    def __call__(self, bed: Any, shapes: Any, path: str | Path, **options: Any) -> dict[str, Any]:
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
    description = "VTK unstructured grid; cell data: element_id, kind, height, status, overlap (if analysed)"

    def __call__(self, bed: Any, shapes: Any, path: str | Path, **options: Any) -> dict[str, Any]:
        import meshio

        mesh = self.mesh(bed, shapes, options)
        cells = face_fields(mesh, element_fields(bed, options.get("report")))
        grid = meshio.Mesh(
            mesh.vertices, [("triangle", mesh.faces)], cell_data={key: [values] for key, values in cells.items()}
        )
        with atomic_path(Path(path)) as tmp:
            meshio.write(tmp, grid, file_format="vtu")
        return {"elements": len(bed), "column": bool(options.get("with_column")), "faces": len(mesh.faces),
                "fields": list(cells)}


EXPORTERS = (
    TrimeshExporter("stl", ".stl", "binary STL surface, one closed body per element"),
    # no vertex normals: a cylinder's rim vertices are shared by cap and side, smoothing would round its edges
    TrimeshExporter("obj", ".obj", "Wavefront OBJ surface, one closed body per element", include_normals=False),
    TrimeshExporter("ply", ".ply", "binary PLY surface; face properties element_id, kind"),
    VtuExporter(),
)


@hookimpl
def packbed_register_exporters(registry):
    for exporter in EXPORTERS:
        registry.add(exporter)
