"""Writers of a patched surface: multi-solid ASCII STL (one named solid per patch, as snappyHexMesh reads
regions), OBJ with one group per patch, PLY and VTU with a per-face ``patch`` index."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from packbed.output.cfd.region import PatchedSurface
from packbed.output.export import atomic_path


def _normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


def stl_text(surface: PatchedSurface) -> str:
    out = io.StringIO()
    for k, name in enumerate(surface.names):
        faces = surface.faces[surface.patch == k]
        if not len(faces):
            continue
        tri = surface.vertices[faces]
        block = np.concatenate([_normals(surface.vertices, faces)[:, None, :], tri], axis=1).reshape(-1, 12)
        out.write(f"solid {name}\n")
        row = ("  facet normal {:.9g} {:.9g} {:.9g}\n    outer loop\n" + "      vertex {:.17g} {:.17g} {:.17g}\n" * 3
               + "    endloop\n  endfacet\n")
        out.write("".join(row.format(*values) for values in block.tolist()))
        out.write(f"endsolid {name}\n")
    return out.getvalue()


def write_stl(surface: PatchedSurface, path: Path) -> None:
    with atomic_path(Path(path)) as tmp:
        tmp.write_text(stl_text(surface))


def write_obj(surface: PatchedSurface, path: Path) -> None:
    out = io.StringIO()
    out.write("# packbed region; one group per patch\n")
    out.write("".join("v {:.17g} {:.17g} {:.17g}\n".format(*v) for v in surface.vertices.tolist()))
    for k, name in enumerate(surface.names):
        faces = surface.faces[surface.patch == k] + 1
        if len(faces):
            out.write(f"g {name}\n")
            out.write("".join("f {} {} {}\n".format(*f) for f in faces.tolist()))
    with atomic_path(Path(path)) as tmp:
        tmp.write_text(out.getvalue())


def write_ply(surface: PatchedSurface, path: Path) -> None:
    import trimesh

    mesh = trimesh.Trimesh(surface.vertices, surface.faces, process=False)
    mesh.face_attributes["patch"] = surface.patch.astype(np.int32)
    data = mesh.export(file_type="ply")
    with atomic_path(Path(path)) as tmp:
        tmp.write_bytes(data)


def write_vtu(surface: PatchedSurface, path: Path) -> None:
    import meshio

    grid = meshio.Mesh(surface.vertices, [("triangle", surface.faces)],
                       cell_data={"patch": [surface.patch.astype(np.int32)]},
                       field_data={name: np.array([k, 2]) for k, name in enumerate(surface.names)})
    with atomic_path(Path(path)) as tmp:
        meshio.write(tmp, grid, file_format="vtu")


WRITERS = {"stl": write_stl, "obj": write_obj, "ply": write_ply, "vtu": write_vtu}
