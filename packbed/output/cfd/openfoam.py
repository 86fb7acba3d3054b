"""An OpenFOAM case (v1912, openfoam.com, as Debian's ``openfoam`` package installs it) for a treated bed.

The case meshes the fluid region (:func:`packbed.output.cfd.region.fluid_region`,
one multi-solid STL with the solids inlet, outlet, wall and particles) with
blockMesh (a box of cubic cells ``1/cells_per_dp`` Dp wide around the column)
and snappyHexMesh (castellated and snapped, refined ``refinement`` levels at
the particles), and solves steady laminar flow with simpleFoam.

Lengths are in units of Dp (Dp = 1); the superficial velocity U enters at the
inlet (default 1) and the kinematic viscosity is nu = U·Dp/Re_p, so the case
runs at the particle Reynolds number asked for. Pressure is kinematic (p/rho).
The pressure drop per length is written by two function objects: the
area-averaged pressure on cutting planes ``probe_margin`` Dp inside the bed's
bottom and top (``postProcessing/pBottom``, ``pTop``).
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from packbed.output.cfd.region import PatchedSurface, fluid_region
from packbed.output.cfd.treatment import Treatment
from packbed.output.cfd.writers import stl_text
from packbed.output.progress import stage
from packbed.errors import PackbedError

SURFACE = "fluid"
HEADER = """/*--------------------------------*- C++ -*----------------------------------*\\
  written by packbed (packbed export --format openfoam) for OpenFOAM v1912
\\*---------------------------------------------------------------------------*/
FoamFile
{{
    version     2.0;
    format      ascii;
    class       {cls};
    location    "{location}";
    object      {name};
}}
"""


@dataclass
class CaseSettings:
    cells_per_dp: float = 8.0
    refinement: int = 1  # snappyHexMesh levels at the particles
    reynolds: float = 5.0
    velocity: float = 1.0
    iterations: int = 2000
    probe_margin: float = 2.0  # Dp inside the bed's bottom and top, where the pressure is averaged

    @property
    def viscosity(self) -> float:
        return self.velocity / self.reynolds


def check_settings(settings: CaseSettings) -> None:
    for name, value, low in (("--cells-per-dp", settings.cells_per_dp, 1.0), ("--reynolds", settings.reynolds, 0.0),
                             ("--velocity", settings.velocity, 0.0)):
        if not (math.isfinite(value) and value > low):
            raise PackbedError(f"{name}: must be a finite number > {low:g}, got {value:g}")


def _dict(cls: str, location: str, name: str, body: str) -> str:
    return HEADER.format(cls=cls, location=location, name=name) + body.strip() + "\n"


def _vec(v: Sequence[float]) -> str:
    return "(" + " ".join(f"{x:.10g}" for x in v) + ")"


def fluid_point(bed: Any, shapes: Sequence[Any], surface: PatchedSurface, cell: float) -> np.ndarray:
    """A point that is fluid: inside the column, outside every particle, a cell away from any surface.

    Tried in order: the middle of the empty inlet section, then points spread through the bed; a
    candidate counts only if its 26 neighbours one cell away lie outside every particle (the bed's
    kernels) and the cube two cells wide around it lies wholly inside the exported fluid region.
    """
    from packbed.output.cfd.region import _manifold3d, _to_manifold
    from packbed.solids.geometry import BedGeometry
    from packbed.kernels.points import depths

    col = surface.info["column"]
    rc, z0, z1 = col["radius"], col["z_inlet"], col["z_outlet"]
    geometry = BedGeometry.from_bed(bed, shapes)
    fluid = _to_manifold(surface.vertices, surface.faces)
    box = _manifold3d().Manifold.cube((2 * cell, 2 * cell, 2 * cell), True)
    rng = np.random.default_rng(12345)
    # irrational-looking offsets: never on a cell face of the background mesh
    candidates = [np.array([0.1234567 * rc, 0.0765432 * rc, z0 + 0.4876543 * (-z0)])] if -z0 > 2 * cell else []
    r = (rc - 2 * cell) * np.sqrt(rng.random(4000))
    t = 2 * math.pi * rng.random(4000)
    candidates += list(np.column_stack([r * np.cos(t), r * np.sin(t), z0 + 2 * cell + (z1 - z0 - 4 * cell) * rng.random(4000)]))
    offsets = np.array([[i, j, k] for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)], float) * cell
    for point in candidates:
        around = point + offsets
        if np.hypot(around[:, 0], around[:, 1]).max() >= rc or around[:, 2].min() <= z0 or around[:, 2].max() >= z1:
            continue
        if np.any(depths(geometry, around) > 0.0):
            continue
        if (fluid ^ box.translate(tuple(point))).volume() > (1 - 1e-9) * (2 * cell) ** 3:
            return point
    raise PackbedError("no point of the fluid region lies a cell away from every surface; use a finer --cells-per-dp")


def block_mesh_dict(surface: PatchedSurface, settings: CaseSettings) -> tuple[str, dict[str, Any]]:
    col = surface.info["column"]
    h = 1.0 / settings.cells_per_dp
    rc = col["radius"]
    lo = np.array([-rc - 2 * h, -rc - 2 * h, col["z_inlet"] - 2 * h])
    hi = np.array([rc + 2 * h, rc + 2 * h, col["z_outlet"] + 2 * h])
    n = np.ceil((hi - lo) / h).astype(int)
    hi = lo + n * h  # cubic cells exactly h wide
    corners = [(lo[0], lo[1], lo[2]), (hi[0], lo[1], lo[2]), (hi[0], hi[1], lo[2]), (lo[0], hi[1], lo[2]),
               (lo[0], lo[1], hi[2]), (hi[0], lo[1], hi[2]), (hi[0], hi[1], hi[2]), (lo[0], hi[1], hi[2])]
    body = f"""
scale 1;

vertices
(
{chr(10).join("    " + _vec(c) for c in corners)}
);

blocks
(
    hex (0 1 2 3 4 5 6 7) ({n[0]} {n[1]} {n[2]}) simpleGrading (1 1 1)
);

edges ();

boundary
(
    background
    {{
        type patch;
        faces
        (
            (0 3 2 1) (4 5 6 7) (0 1 5 4) (1 2 6 5) (2 3 7 6) (3 0 4 7)
        );
    }}
);
"""
    return _dict("dictionary", "system", "blockMeshDict", body), {"cell": h, "cells": [int(x) for x in n]}


def snappy_dict(location: np.ndarray, settings: CaseSettings) -> str:
    level = settings.refinement
    body = f"""
castellatedMesh true;
snap            true;
addLayers       false;

geometry
{{
    {SURFACE}.stl
    {{
        type triSurfaceMesh;
        name {SURFACE};
    }}
}}

castellatedMeshControls
{{
    maxLocalCells 20000000;
    maxGlobalCells 50000000;
    minRefinementCells 0;
    maxLoadUnbalance 0.10;
    nCellsBetweenLevels 2;
    features ();
    refinementSurfaces
    {{
        {SURFACE}
        {{
            level (0 0);
            regions
            {{
                particles {{ level ({level} {level}); patchInfo {{ type wall; }} }}
                wall      {{ level (0 0); patchInfo {{ type wall; }} }}
                inlet     {{ level (0 0); patchInfo {{ type patch; }} }}
                outlet    {{ level (0 0); patchInfo {{ type patch; }} }}
            }}
        }}
    }}
    resolveFeatureAngle 30;
    refinementRegions {{}}
    locationInMesh {_vec(location)};
    allowFreeStandingZoneFaces true;
}}

snapControls
{{
    nSmoothPatch 3;
    tolerance 2.0;
    nSolveIter 50;
    nRelaxIter 5;
    nFeatureSnapIter 10;
    implicitFeatureSnap true;
    explicitFeatureSnap false;
    multiRegionFeatureSnap false;
}}

addLayersControls
{{
    relativeSizes true;
    layers {{}}
    expansionRatio 1.0;
    finalLayerThickness 0.3;
    minThickness 0.1;
    nGrow 0;
    featureAngle 60;
    nRelaxIter 3;
    nSmoothSurfaceNormals 1;
    nSmoothNormals 3;
    nSmoothThickness 10;
    maxFaceThicknessRatio 0.5;
    maxThicknessToMedialRatio 0.3;
    minMedialAxisAngle 90;
    nBufferCellsNoExtrude 0;
    nLayerIter 50;
}}

meshQualityControls
{{
    #include "meshQualityDict"
    nSmoothScale 4;
    errorReduction 0.75;
}}

mergeTolerance 1e-6;
"""
    return _dict("dictionary", "system", "snappyHexMeshDict", body)


MESH_QUALITY = """
// OpenFOAM's caseDicts/meshQualityDict defaults, but boundary skewness held to 4: checkMesh fails any face above 4
maxNonOrtho 65;
maxBoundarySkewness 4;
maxInternalSkewness 4;
maxConcave 80;
minVol 1e-13;
minTetQuality 1e-15;
minArea -1;
minTwist 0.02;
minDeterminant 0.001;
minFaceWeight 0.05;
minVolRatio 0.01;
minTriangleTwist -1;
nSmoothScale 4;
errorReduction 0.75;
"""


def control_dict(settings: CaseSettings, z_bottom: float, z_top: float) -> str:
    planes = []
    for name, z in (("pBottom", z_bottom), ("pTop", z_top)):
        planes.append(f"""
    {name}
    {{
        type            surfaceFieldValue;
        libs            ("libfieldFunctionObjects.so");
        writeControl    timeStep;
        writeInterval   10;
        log             false;
        writeFields     false;
        regionType      sampledSurface;
        name            {name};
        sampledSurfaceDict
        {{
            type        cuttingPlane;
            planeType   pointAndNormal;
            pointAndNormalDict
            {{
                point   (0 0 {z:.10g});
                normal  (0 0 1);
            }}
            interpolate false;
        }}
        operation       areaAverage;
        fields          (p U);
    }}""")
    body = f"""
application     simpleFoam;
startFrom       latestTime;
startTime       0;
stopAt          endTime;
endTime         {settings.iterations};
deltaT          1;
writeControl    timeStep;
writeInterval   {settings.iterations};
purgeWrite      0;
writeFormat     ascii;
writePrecision  10;
writeCompression off;
timeFormat      general;
timePrecision   6;
runTimeModifiable true;

functions
{{{"".join(planes)}
}}
"""
    return _dict("dictionary", "system", "controlDict", body)


FV_SCHEMES = """
ddtSchemes { default steadyState; }
gradSchemes { default Gauss linear; grad(U) cellLimited Gauss linear 1; }
divSchemes
{
    default         none;
    div(phi,U)      bounded Gauss linearUpwind grad(U);
    div((nuEff*dev2(T(grad(U))))) Gauss linear;
}
// snapped cells are non-orthogonal near the particles: limit the correction
laplacianSchemes { default Gauss linear limited corrected 0.5; }
interpolationSchemes { default linear; }
snGradSchemes { default limited corrected 0.5; }
"""

FV_SOLUTION = """
solvers
{
    p
    {
        solver          GAMG;
        tolerance       1e-08;
        relTol          0.05;
        smoother        GaussSeidel;
    }
    U
    {
        solver          smoothSolver;
        smoother        symGaussSeidel;
        tolerance       1e-08;
        relTol          0.1;
    }
}

SIMPLE
{
    nNonOrthogonalCorrectors 1;
    consistent      yes;
    residualControl
    {
        p               1e-5;
        U               1e-6;
    }
}

relaxationFactors
{
    equations { U 0.9; }
    fields { p 0.5; }
}
"""


def initial_fields(settings: CaseSettings) -> dict[str, str]:
    u = settings.velocity
    boundary_u = f"""
    "{SURFACE}_inlet"     {{ type fixedValue; value uniform (0 0 {u:.10g}); }}
    "{SURFACE}_outlet"    {{ type inletOutlet; inletValue uniform (0 0 0); value uniform (0 0 {u:.10g}); }}
    "{SURFACE}_(wall|particles)" {{ type noSlip; }}
"""
    boundary_p = f"""
    "{SURFACE}_inlet"     {{ type zeroGradient; }}
    "{SURFACE}_outlet"    {{ type fixedValue; value uniform 0; }}
    "{SURFACE}_(wall|particles)" {{ type zeroGradient; }}
"""
    return {
        "U": _dict("volVectorField", "0", "U", f"""
dimensions      [0 1 -1 0 0 0 0];
internalField   uniform (0 0 {u:.10g});
boundaryField
{{{boundary_u}}}
"""),
        "p": _dict("volScalarField", "0", "p", f"""
dimensions      [0 2 -2 0 0 0 0];
internalField   uniform 0;
boundaryField
{{{boundary_p}}}
"""),
    }


def readme(settings: CaseSettings, info: dict[str, Any]) -> str:
    return f"""packbed OpenFOAM case (OpenFOAM v1912; Debian: apt-get install openfoam)

Lengths in units of Dp. Superficial velocity U = {settings.velocity:g}, nu = {settings.viscosity:.6g}
(Re_p = U Dp / nu = {settings.reynolds:g}); p is kinematic (p / rho).
Background cells: {settings.cells_per_dp:g} per Dp, {settings.refinement} refinement level(s) at the particles.
Treatment: {info['treatment']}; porosity of the fluid geometry {info['porosity_exported']:.4f}
(bed, Monte Carlo: {info['porosity_bed']:.4f}) in z {info['porosity_zone'][0]:.4g}-{info['porosity_zone'][1]:.4g}.

Mesh and run (source /usr/share/openfoam/etc/bashrc first if blockMesh is not on PATH):

    ./Allrun            # blockMesh, snappyHexMesh -overwrite, checkMesh, simpleFoam

The area-averaged pressure on the planes z = {info['probe_planes'][0]:.4g} and z = {info['probe_planes'][1]:.4g}
is in postProcessing/pBottom and postProcessing/pTop: their difference over the distance is the pressure drop
per length.
"""


ALLRUN = """#!/bin/sh
# Mesh and solve this case: blockMesh, snappyHexMesh, checkMesh, simpleFoam (logs in log.*).
cd "${0%/*}" || exit 1
set -e
blockMesh > log.blockMesh 2>&1
snappyHexMesh -overwrite > log.snappyHexMesh 2>&1
checkMesh > log.checkMesh 2>&1
simpleFoam > log.simpleFoam 2>&1
"""

ALLMESH = """#!/bin/sh
# Mesh only: blockMesh, snappyHexMesh, checkMesh (logs in log.*).
cd "${0%/*}" || exit 1
set -e
blockMesh > log.blockMesh 2>&1
snappyHexMesh -overwrite > log.snappyHexMesh 2>&1
checkMesh > log.checkMesh 2>&1
"""


def _ours(case: Path) -> bool:
    try:
        return (case / "README").read_text().startswith("packbed OpenFOAM case")
    except OSError:
        return False


def _writing(files: dict[str, str]):
    """``files.items()`` inside a progress stage (silent outside ``packbed export``): the STL is the big one."""
    with stage(f"writing the case ({len(files)} files)"):
        yield from files.items()


#: The files of a case that do not depend on the settings (write_case adds the surface and the fields of 0/).
CASE_FILES = ("system/blockMeshDict", "system/snappyHexMeshDict", "system/meshQualityDict", "system/controlDict",
              "system/fvSchemes", "system/fvSolution", "constant/transportProperties",
              "constant/turbulenceProperties", "Allrun", "Allmesh", "README")


def case_file_names(settings: CaseSettings) -> list[str]:
    """Every file :func:`write_case` writes for ``settings``, relative to the case."""
    return [*CASE_FILES, f"constant/triSurface/{SURFACE}.stl", *(f"0/{name}" for name in initial_fields(settings))]


def check_case_target(case: Path, names: Any) -> set[str]:
    """Refuse ``case`` where writing ``names`` there would replace what packbed did not write; the names an
    earlier export of packbed's recorded there (none for a new case)."""
    from packbed.runs import rundir

    if case.exists() and not case.is_dir():
        raise PackbedError(f"{case}: exists and is not a directory; give --out a case directory")
    previous = rundir.read_folder_record(case) if case.is_dir() else set()
    if previous is None:  # no record: a case of an older packbed (its README says so) or none of packbed's
        previous = set(names) if _ours(case) else None
    if case.is_dir() and any(case.iterdir()) and previous is None:
        raise PackbedError(f"{case}: a directory that is no packbed OpenFOAM case; give --out a new or packbed-written one")
    previous = previous or set()
    # a re-export replaces the files packbed wrote and only those: the user's notes and results (100/U) stay
    clash = sorted(name for name in names if (case / name).exists() and name not in previous)
    if clash:
        raise PackbedError(f"{case}: {rundir.listed(clash)} not written by packbed; a re-export replaces only "
                           "packbed's own files: move them away first")
    return previous


def write_case(bed: Any, shapes: Sequence[Any], case: Path, treatment: Treatment, settings: CaseSettings,
               **region_options: Any) -> dict[str, Any]:
    """Write the case directory ``case`` (whole or not at all: built beside it, then renamed)."""
    check_settings(settings)
    check_case_target(Path(case), case_file_names(settings))  # refused before the region's minutes, not after
    surface = fluid_region(bed, shapes, treatment, **region_options)
    info = dict(surface.info)
    cell = 1.0 / settings.cells_per_dp
    with stage("case dictionaries (a point in the fluid, the background mesh)"):
        location = fluid_point(bed, shapes, surface, cell)
    blocks, block_info = block_mesh_dict(surface, settings)
    z_top = info["porosity_zone"][1]
    margin = min(settings.probe_margin, 0.25 * z_top)
    planes = (margin, z_top - margin)
    info.update({"location_in_mesh": location.tolist(), "background": block_info, "probe_planes": list(planes),
                 "reynolds": settings.reynolds, "velocity": settings.velocity, "viscosity": settings.viscosity,
                 "cells_per_dp": settings.cells_per_dp, "refinement": settings.refinement})
    files = {
        "system/blockMeshDict": blocks,
        "system/snappyHexMeshDict": snappy_dict(location, settings),
        "system/meshQualityDict": _dict("dictionary", "system", "meshQualityDict", MESH_QUALITY),
        "system/controlDict": control_dict(settings, *planes),
        "system/fvSchemes": _dict("dictionary", "system", "fvSchemes", FV_SCHEMES),
        "system/fvSolution": _dict("dictionary", "system", "fvSolution", FV_SOLUTION),
        "constant/transportProperties": _dict("dictionary", "constant", "transportProperties",
                                              f"transportModel  Newtonian;\nnu              {settings.viscosity:.10g};"),
        "constant/turbulenceProperties": _dict("dictionary", "constant", "turbulenceProperties",
                                               "simulationType laminar;"),
        f"constant/triSurface/{SURFACE}.stl": stl_text(surface),
        "Allrun": ALLRUN,
        "Allmesh": ALLMESH,
        "README": readme(settings, info),
    }
    for name, text in initial_fields(settings).items():
        files[f"0/{name}"] = text
    assert set(files) == set(case_file_names(settings)), "case_file_names must list what write_case writes"
    case = Path(case)
    from packbed.runs import rundir

    previous = check_case_target(case, files)
    case.parent.mkdir(parents=True, exist_ok=True)
    build = Path(tempfile.mkdtemp(prefix=f".{case.name}.", dir=case.parent))
    try:
        for name, text in _writing(files):
            path = build / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
        for script in ("Allrun", "Allmesh"):
            os.chmod(build / script, 0o755)
        os.chmod(build, 0o755)
        if not case.exists():
            rundir.write_folder_record(build, set(files))
            os.replace(build, case)  # a new case appears whole
        else:
            # the record first, naming old and new: a re-export cut short leaves nothing packbed cannot clear
            rundir.write_folder_record(case, previous | set(files))
            for name in files:
                (case / name).parent.mkdir(parents=True, exist_ok=True)
                os.replace(build / name, case / name)
            for name in sorted(previous - set(files)):  # what an earlier export wrote and this one does not
                if (case / name).is_file() and not (case / name).is_symlink():
                    (case / name).unlink()
            rundir.write_folder_record(case, set(files))
    finally:
        shutil.rmtree(build, ignore_errors=True)
    info["faces"] = len(surface.faces)
    info["patches"] = list(surface.names)
    return info


# ---- running OpenFOAM ------------------------------------------------------

#: Where OpenFOAM v1912's environment script lies in Debian's package and in openfoam.com's own builds.
BASHRC_CANDIDATES = ("/usr/share/openfoam/etc/bashrc", "/usr/lib/openfoam/openfoam1912/etc/bashrc",
                     "/opt/openfoam1912/etc/bashrc")


def openfoam_env() -> dict[str, str] | None:
    """An environment in which blockMesh, snappyHexMesh, checkMesh and simpleFoam run, or None.

    Debian puts the binaries on PATH but they still need the variables its
    ``etc/bashrc`` sets (WM_PROJECT_DIR and friends); that script is sourced
    in a bash child and its environment taken over. ``FOAM_BASHRC`` names
    another script to try first.
    """
    import subprocess

    env = dict(os.environ)
    if shutil.which("blockMesh", path=env.get("PATH")) and env.get("WM_PROJECT_DIR"):
        return env
    candidates = ([env["FOAM_BASHRC"]] if env.get("FOAM_BASHRC") else []) + list(BASHRC_CANDIDATES)
    for script in candidates:
        if not Path(script).is_file():
            continue
        try:
            # no positional arguments: the script reads them as settings (and sourced itself as one)
            done = subprocess.run(["bash", "-c", '. "$PACKBED_FOAM_SCRIPT" >/dev/null 2>&1; env -0'],
                                  capture_output=True, timeout=60, env={**env, "PACKBED_FOAM_SCRIPT": script},
                                  stdin=subprocess.DEVNULL)
        except (OSError, subprocess.TimeoutExpired):
            continue
        sourced = dict(item.split("=", 1) for item in done.stdout.decode(errors="replace").split("\0") if "=" in item)
        if sourced.get("WM_PROJECT_DIR") and shutil.which("blockMesh", path=sourced.get("PATH")):
            return sourced
    return None


def run_tool(case: Path, env: dict[str, str], *command: str, timeout: float = 3600) -> str:
    """Run one OpenFOAM tool in ``case``, its output kept in ``log.<tool>``; raises on a non-zero exit."""
    import subprocess

    done = subprocess.run(list(command), cwd=case, env=env, capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)
    log = done.stdout + done.stderr
    (Path(case) / f"log.{command[0]}").write_text(log)
    if done.returncode != 0:
        tail = " | ".join(line.strip() for line in log.strip().splitlines()[-6:])
        raise RuntimeError(f"{command[0]} failed in {case} (exit {done.returncode}): {tail}")
    return log


def failed_checks(checkmesh_log: str) -> int | None:
    """checkMesh's count of failed checks (0 for 'Mesh OK.'), None if the log says neither."""
    import re

    if "Mesh OK." in checkmesh_log:
        return 0
    found = re.search(r"Failed (\d+) mesh checks", checkmesh_log)
    return int(found.group(1)) if found else None
