"""Writes the mesh files the example pipelines and the benchmark read (configs/examples/meshes/).

    python configs/examples/make_meshes.py [--check]

``cylinder.stl``: the equilateral cylinder (D = H = 1, 256 sides), the built-in
``cylinder`` as a triangle mesh, for the benchmark's mesh-against-built-in
comparison. ``bean.stl``: two overlapping spheres of diameter 0.8 whose centres
are 0.5 apart, a concave waist between them (manifold3d's union). The files are
deterministic; ``--check`` exits 1 if the committed ones differ from what this
script writes.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent / "meshes"


def cylinder():
    import trimesh

    return trimesh.creation.cylinder(radius=0.5, height=1.0, sections=256)


def bean():
    import manifold3d as m3
    import trimesh

    spheres = [m3.Manifold.sphere(0.4, 48).translate((0.0, 0.0, dz)) for dz in (-0.25, 0.25)]
    solid = m3.Manifold.batch_boolean(spheres, m3.OpType.Add)
    mesh = solid.to_mesh64() if hasattr(solid, "to_mesh64") else solid.to_mesh()
    return trimesh.Trimesh(np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3],
                           np.asarray(mesh.tri_verts, dtype=np.int64), process=True)


MESHES = {"cylinder.stl": cylinder, "bean.stl": bean}


def render(name: str) -> bytes:
    return MESHES[name]().export(file_type="stl")


def main(argv: list[str]) -> int:
    HERE.mkdir(exist_ok=True)
    stale = []
    for name in MESHES:
        data = render(name)
        path = HERE / name
        if "--check" in argv:
            if not path.is_file() or path.read_bytes() != data:
                stale.append(name)
        else:
            path.write_bytes(data)
            print(f"wrote {path.relative_to(Path.cwd()) if path.is_relative_to(Path.cwd()) else path}")
    if stale:
        print(f"stale: {', '.join(stale)}; run python configs/examples/make_meshes.py", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
