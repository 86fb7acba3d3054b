"""Meshed for real: the exported OpenFOAM case goes through blockMesh, snappyHexMesh and checkMesh.

Runs where OpenFOAM v1912 is installed (Debian: ``apt-get install openfoam``;
``.ci/run`` installs it when it may) and is skipped, saying so, elsewhere.
Cheap on purpose: a Dc = 4 column of 12 cylinders (six on the base, six resting
on them: contacts with the base, the wall and each other) at 4
background cells per Dp, one refinement level at the particles (about 9,500
cells, some 3 s of snappyHexMesh per treatment on one core; 30 cylinders took
twice that and meshed nothing the 12 do not).
"""

from __future__ import annotations

import pytest

from conftest import SMALL, fill_run, merged
from packbed.output.cfd.openfoam import failed_checks, openfoam_env, run_tool

ENV = openfoam_env()

pytestmark = [
    pytest.mark.openfoam,
    pytest.mark.skipif(ENV is None, reason="OpenFOAM (blockMesh, snappyHexMesh, checkMesh) is not installed; "
                                           "Debian: apt-get install openfoam"),
]


@pytest.fixture(scope="module")
def run_dir(plugins, tmp_path_factory):
    data = merged(SMALL, name="foam", seed=4, stop={"max_elements": 12}, settle={"preset": "fast"})
    return fill_run(data, tmp_path_factory.mktemp("foam") / "run", plugins, "foam.yaml")


@pytest.mark.parametrize("treat", ["shrink:0.99", "caps:0.02", "bridges:0.2"])
def test_each_treatment_meshes_and_passes_checkmesh(run_dir, tmp_path, treat):
    from click.testing import CliRunner

    from packbed.cli import main

    case = tmp_path / "case"
    result = CliRunner().invoke(main, ["export", str(run_dir), "--format", "openfoam", "--out", str(case),
                                       "--treat", treat, "--cells-per-dp", "4"])
    assert result.exit_code == 0, result.output
    run_tool(case, ENV, "blockMesh")
    snappy = run_tool(case, ENV, "snappyHexMesh", "-overwrite")
    assert "Finished meshing without any errors" in snappy
    report = run_tool(case, ENV, "checkMesh")
    assert failed_checks(report) == 0, report[-3000:]
    boundary = (case / "constant/polyMesh/boundary").read_text()
    for patch in ("fluid_inlet", "fluid_outlet", "fluid_wall", "fluid_particles"):
        assert patch in boundary, patch
    cells = int(report.split("cells:", 1)[1].split()[0])
    assert 2_000 < cells < 200_000
