"""scripts/fit_cell_estimate.py recovers the constants of meshes made to obey them, and says so when it is given
nothing it can fit."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from conftest import load_script
from packbed.output.cfd.openfoam import CaseSettings, CellTerms


@pytest.fixture(scope="module")
def fit():
    return load_script("fit_cell_estimate")


def meshed_case(root: Path, n: float, layers: int, band: float, particles: float, wall: float) -> Path:
    """A case directory as packbed writes it and snappyHexMesh and checkMesh leave it, its cells and layers
    exactly those of the constants given."""
    case = root / f"case_{n:g}_{layers}"
    case.mkdir()
    info = {"fluid_volume": 80.0, "particle_area": 200.0, "wall_area": 110.0, "cells_per_dp": n, "refinement": 1,
            "layers": layers, "column": {"radius": 2.0, "z_inlet": -1.0, "z_outlet": 7.0}}
    (case / "packbed.json").write_text(json.dumps(info))
    terms = CellTerms.of(80.0, 200.0, 110.0, CaseSettings(cells_per_dp=n, refinement=1, layers=layers))
    cells = terms.cells(band, particles, wall)
    (case / "log.checkMesh").write_text(f"Mesh stats\n    points:           1\n    cells:            {cells:.0f}\n")
    if layers:
        added_particles = layers * (1 - particles * terms.stack_particles)
        added_wall = layers * (1 - wall * terms.stack_wall)
        (case / "log.snappyHexMesh").write_text(
            "patch           faces    layers   overall thickness\n"
            "                                  [m]       [%]\n"
            "-----           -----    ------   ---       ---\n"
            f"fluid_wall      6403     {added_wall:.6f}     0.05      32.9\n"
            f"fluid_particles 20481    {added_particles:.6f}      0.0209    20.6\n\n")
    return case


def test_the_fit_recovers_the_constants_the_meshes_obey(fit, tmp_path, capsys):
    cases = [meshed_case(tmp_path, n, layers, 0.7, 6.5, 1.2) for n in (6.0, 9.0, 13.5, 20.25) for layers in (3, 0)]
    (tmp_path / "not_meshed").mkdir()
    assert fit.main([str(c) for c in cases] + [str(tmp_path / "not_meshed")]) == 0
    out = capsys.readouterr().out
    found = dict(re.findall(r"(BAND_CELLS|LAYER_COLLAPSE_PARTICLES|LAYER_COLLAPSE_WALL) ([0-9.]+)", out))
    assert float(found["BAND_CELLS"]) == pytest.approx(0.7, rel=1e-2)
    assert float(found["LAYER_COLLAPSE_PARTICLES"]) == pytest.approx(6.5, rel=1e-2)
    assert float(found["LAYER_COLLAPSE_WALL"]) == pytest.approx(1.2, rel=1e-2)
    assert out.startswith("8 meshed cases")  # the directory without a mesh is left out
    # each case's fitted estimate over its cells, all of them 1 here
    assert re.findall(r"\| ([0-9.]+) \| [0-9.]+ / [0-9.]+$", out, re.MULTILINE) == ["1.000"] * 8


def test_nothing_to_fit_is_one_line_and_exit_2(fit, tmp_path, capsys):
    case = meshed_case(tmp_path, 6.0, 0, 0.7, 6.5, 1.2)
    assert fit.main([str(case)]) == 2
    assert capsys.readouterr().err.strip() == "fit_cell_estimate: no meshed case with prism layers among those given"
