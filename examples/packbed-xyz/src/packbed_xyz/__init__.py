"""Element centres and orientations as an extended XYZ file: a third-party exporter for packbed.

One line per element: its shape's name, its centre (x, y, z) and its unit
quaternion (w, x, y, z), the format OVITO, ASE and VMD read as particles.
The options are declared in ``params``, so ``packbed export RUN --format
xyz --option precision=4 --option units_scale=0.005`` reaches them without
any edit of packbed, and ``packbed plugins`` lists them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from packbed.output.export import atomic_path
from packbed.plugin import Param, hookimpl


class XyzExporter:
    name = "xyz"
    suffix = ".xyz"
    description = "extended XYZ: shape, centre and orientation quaternion per element (OVITO, ASE)"
    params = {
        "precision": Param(int, 6, ge=1, le=17, help="significant digits of every number"),
        "units_scale": Param(float, 1.0, gt=0, help="length of one Dp in the file's unit (0.005: metres for 5 mm)"),
        "orientation": Param(bool, True, help="write the quaternion columns"),
    }

    def __call__(self, bed: Any, shapes: Any, path: str | Path, report: Any = None, *, precision: int = 6,
                 units_scale: float = 1.0, orientation: bool = True) -> dict[str, Any]:
        names = [entry["shape"] for entry in bed.kind_table]
        centres = np.asarray(bed.centres, dtype=float) * units_scale
        quats = np.asarray(bed.quats, dtype=float)
        properties = "species:S:1:pos:R:3" + (":orientation:R:4" if orientation else "")
        diameter = bed.column_diameter * units_scale
        lines = [str(len(bed)), f'Properties={properties} column_diameter={diameter:.{precision}g} units_scale={units_scale:g}']
        for i in range(len(bed)):
            numbers = [*centres[i], *(quats[i] if orientation else ())]
            lines.append(" ".join([names[int(bed.kinds[i])], *(f"{v:.{precision}g}" for v in numbers)]))
        with atomic_path(Path(path)) as tmp:
            tmp.write_text("\n".join(lines) + "\n")
        return {"elements": len(bed), "faces": 0, "fields": ["species", "pos"] + (["orientation"] if orientation else [])}

    def __repr__(self) -> str:
        return "<exporter xyz (.xyz)>"


@hookimpl
def packbed_register_exporters(registry):
    registry.add(XyzExporter())
