"""The pores analyser (an extra: porespy and OpenPNM): the voxel image, its numbers against closed forms and
Kozeny–Carman, declared outputs from YAML to the report and a sweep, and the refusals (bad resolution, memory,
no extra). Small beds at low resolution: each analysis takes a second or two."""

from __future__ import annotations

import math

import numpy as np
import pytest

from packbed.config.units import check_units
from packbed.errors import PipelineError
from packbed.plugin.analyser import check_analyser

from beds import hand_context
from conftest import cli_here, write_yaml

extra = pytest.mark.skipif(
    __import__("packbed_plugins.pores", fromlist=["missing_extra"]).missing_extra() is not None,
    reason="needs the pores extra (pip install 'packbed[pores]': porespy, openpnm)")


@pytest.fixture(scope="module")
def sphere_bed(plugins):
    """A settled bed of unit spheres in a column of Dc = 4 filled to 8 Dp (seeded), with units for the m² values:
    a packed bed, which Kozeny–Carman is for (spheres placed at random without touching are far looser)."""
    import packbed
    from packbed.plugin.analyser import AnalysisContext
    from packbed.solids.geometry import BedGeometry

    units, _, _ = check_units({"particle_size": "2 mm"})
    pipeline = packbed.load_pipeline({"name": "spheres", "seed": 5, "column": {"diameter": 4.0},
                                      "particles": [{"shape": "sphere"}], "settle": {"step": "adaptive"},
                                      "stop": {"fill_height": 8.0}, "analysers": []})
    bed = packbed.fill(pipeline, progress=False)
    return AnalysisContext(bed, BedGeometry.from_bed(bed, bed.shapes(plugins)), 8.0, 5, units=units)


@pytest.fixture(scope="module")
def analysed(sphere_bed):
    from packbed_plugins.pores import Pores

    return Pores(voxels_per_dp=8, z_min=2.0, z_max=6.0, points=50_000, surface_points=200).analyse(sphere_bed)


@extra
@pytest.mark.external  # porespy and OpenPNM at work: seconds each, run by CI
def test_the_result_holds_what_it_declares(analysed):
    from packbed_plugins.pores import Pores

    assert check_analyser(Pores, analysed) == []
    assert analysed["shape"] == [32, 32, 32] and (analysed["z_min"], analysed["z_max"]) == (2.0, 6.0)
    assert analysed.get("error") is None


@extra
@pytest.mark.external  # porespy and OpenPNM at work: seconds each, run by CI
def test_the_image_porosity_is_the_beds(analysed):
    # the voxels' fluid share inside the column against the Monte Carlo ε of the same window: the voxelisation
    # error at 8 voxels per Dp is a few per cent of the solid, far below a wrong inside test (all fluid: 1.0)
    assert analysed["porosity"] == pytest.approx(analysed["montecarlo_porosity"], abs=0.02)
    assert 0.3 < analysed["porosity"] < 0.8


@extra
@pytest.mark.external  # porespy and OpenPNM at work: seconds each, run by CI
def test_kozeny_carman_is_its_formula_on_the_beds_numbers(analysed):
    eps, a_v = analysed["montecarlo_porosity"], analysed["a_v"]
    assert analysed["kozeny_carman"] == pytest.approx(eps**3 / (5.0 * a_v**2), rel=1e-12)
    # unit spheres: a_v = 6 (1 − ε) in the bulk, so k_KC = ε³ / (180 (1 − ε)²) to a_v's sampling error
    assert analysed["kozeny_carman"] == pytest.approx(eps**3 / (180 * (1 - eps) ** 2), rel=0.1)
    k = analysed["permeability"]
    assert k > 0 and analysed["permeability_ratio"] == pytest.approx(k / analysed["kozeny_carman"], rel=1e-12)
    # the network's k is the same order as Kozeny-Carman's (docs/pores.md: 0.3-0.9 of it, by conduit model)
    assert 0.05 < analysed["permeability_ratio"] < 5.0
    assert analysed["permeability_m2"] == pytest.approx(k * 0.002**2, rel=1e-12)


@extra
@pytest.mark.external  # porespy and OpenPNM at work: seconds each, run by CI
def test_tortuosities_and_pore_sizes_are_physical(analysed):
    assert 1.0 <= analysed["tortuosity_geometric"] < 1.5 and analysed["geodesic_reached"] > 0.9
    assert analysed["tortuosity_diffusive"] >= 1.0 and analysed["diffusion"]["converged"]
    psd = analysed["psd"]
    assert sum(psd["volume_fraction"]) == pytest.approx(1.0) and psd["cumulative"][-1] == pytest.approx(1.0)
    # one row per whole radius in voxels (1/8 Dp here): diameters 0.25, 0.5, ... Dp, each bin 2 voxels wide
    assert psd["diameter"][:2] == [0.25, 0.5] and psd["diameter_upper"][0] == psd["diameter_lower"][1]
    # pores between unit spheres: a mean local thickness of a few tenths of a Dp
    assert 0.1 < psd["mean"] < 1.0 and max(psd["diameter_upper"]) < 2.0
    assert psd["diameter"][0] <= psd["median"] <= psd["diameter"][-1]
    assert analysed["network"]["inlet_pores"] > 0 and analysed["network"]["pores_kept"] > 10


@extra
@pytest.mark.external  # porespy and OpenPNM at work: seconds each, run by CI
def test_one_sphere_in_an_empty_window_gives_its_closed_form_porosity(plugins):
    from packbed_plugins.pores import Pores

    # a sphere of diameter 2 centred in a column of Dc = 4 over z 2-6: solid share (4/3 π) / (π 4 · 4) = 1/12
    ctx = hand_context(plugins, 4.0, [{"shape": "sphere", "diameter": 2.0}], [[0.0, 0.0, 4.0], [0.0, 0.0, 12.0]])
    result = Pores(voxels_per_dp=10, z_min=2.0, z_max=6.0, points=20_000, surface_points=64).analyse(ctx)
    assert result["porosity"] == pytest.approx(11 / 12, abs=0.004)
    # the wide-open column around it: a straight path for nearly every outlet voxel
    assert result["tortuosity_geometric"] == pytest.approx(1.0, abs=0.05)


@extra
def test_geometric_tortuosity_of_straight_and_slanted_channels():
    from packbed_plugins.pores import geometric_tortuosity

    straight = np.zeros((5, 5, 9), dtype=bool)
    straight[2, 2, :] = True
    assert geometric_tortuosity(straight) == (pytest.approx(1.0), 1.0)
    slanted = np.zeros((9, 5, 9), dtype=bool)
    for k in range(9):  # one voxel per layer, each a diagonal step from the last
        slanted[k, 2, k] = True
    assert geometric_tortuosity(slanted)[0] == pytest.approx(math.sqrt(2.0))
    closed = straight.copy()
    closed[2, 2, 4] = False  # no path: nothing reached, no number
    assert geometric_tortuosity(closed) == (None, 0.0)


def test_the_diffusion_resolution_is_at_most_the_images(monkeypatch):
    from packbed_plugins import pores

    monkeypatch.setattr(pores, "missing_extra", lambda: None)
    assert pores.Pores(voxels_per_dp=6, diffusion_voxels_per_dp=20).values["diffusion_voxels_per_dp"] == 6
    assert pores.Pores(voxels_per_dp=20).values["diffusion_voxels_per_dp"] == 10


def test_the_memory_estimate_grows_with_the_cube_of_the_resolution():
    from packbed_plugins.pores import BYTES_PER_VOXEL, memory_estimate, voxel_counts

    assert voxel_counts(5.0, 16.0, 20) == 200 * 200 * 320  # a C1 window at 20 voxels per Dp
    assert memory_estimate(5.0, 16.0, 20, 10) == 200 * 200 * 320 * BYTES_PER_VOXEL
    assert memory_estimate(5.0, 16.0, 40, 10) == pytest.approx(8 * memory_estimate(5.0, 16.0, 20, 10), rel=1e-9)


HEAD = {"name": "p", "seed": 2, "column": {"diameter": 4.0}, "particles": [{"shape": "sphere"}],
        "settle": {"step": "adaptive"}, "stop": {"fill_height": 6.0}}


@pytest.mark.parametrize("value, words", [(0, ">= 4"), (1e6, "<= 100"), (-5, ">= 4"), (float("nan"), "a finite number"),
                                          ("fine", "a finite number")])
def test_a_bad_resolution_is_refused_naming_the_key(plugins, tmp_path, monkeypatch, value, words):
    from packbed.pipeline import load_pipeline
    from packbed_plugins import pores

    monkeypatch.setattr(pores, "missing_extra", lambda: None)  # the refusal is the key's, with or without the extra
    path = write_yaml(tmp_path / "bad.yaml", {**HEAD, "analysers": [{"analyser": "pores", "voxels_per_dp": value}]})
    with pytest.raises(PipelineError) as info:
        load_pipeline(path, plugins)
    assert info.value.key == "analysers[0].voxels_per_dp" and words in str(info.value)


def test_the_cli_refuses_a_bad_resolution_in_one_line_with_exit_2(tmp_path):
    (tmp_path / "bad.yaml").write_text("name: p\ncolumn:\n  diameter: 4\nstop:\n  fill_height: 6\n"
                                       "analysers:\n  - analyser: pores\n    voxels_per_dp: 0\n")
    result = cli_here("run", "bad.yaml", "--out", str(tmp_path / "out"), "--quiet", cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr and "analysers[0]" in lines[0]
    assert not (tmp_path / "out").exists()


def test_a_resolution_the_machine_cannot_hold_is_refused_with_the_estimate(plugins, tmp_path, monkeypatch):
    from packbed.pipeline import load_pipeline
    from packbed_plugins import pores

    monkeypatch.setattr(pores, "missing_extra", lambda: None)
    monkeypatch.setattr(pores, "available_memory", lambda: 2**30)  # a machine with 1 GiB free
    path = write_yaml(tmp_path / "big.yaml", {**HEAD, "column": {"diameter": 10.0}, "stop": {"fill_height": 20.0},
                                               "analysers": [{"analyser": "pores", "voxels_per_dp": 40}]})
    with pytest.raises(PipelineError) as info:
        load_pipeline(path, plugins)
    need = pores.memory_estimate(5.0, 16.0, 40, 10)
    assert info.value.key == "analysers[0].voxels_per_dp"
    assert f"{need / 2**30:.3g} GiB" in str(info.value) and "1 GiB available" in str(info.value)
    # the same resolution on a small window fits
    write_yaml(path, {**HEAD, "analysers": [{"analyser": "pores", "voxels_per_dp": 10}]})
    assert load_pipeline(path, plugins).analysers[0].name == "pores"


def test_on_the_real_window_too_big_is_an_error_before_any_voxel(plugins, monkeypatch):
    from packbed_plugins import pores

    monkeypatch.setattr(pores, "missing_extra", lambda: None)
    monkeypatch.setattr(pores, "available_memory", lambda: 10 * 2**20)
    monkeypatch.setattr(pores, "voxelise", lambda *a: pytest.fail("voxelised past the refusal"))
    ctx = hand_context(plugins, 4.0, [{"shape": "sphere", "diameter": 1.0}], [[0.0, 0.0, 4.0], [0.0, 0.0, 12.0]])
    result = pores.Pores(voxels_per_dp=20, z_min=2.0, z_max=6.0).analyse(ctx)
    assert result["permeability"] is None and "GiB" in result["error"] and result["memory_estimate"] > 10 * 2**20


def test_without_the_extra_the_pipeline_says_how_to_install_it(plugins, tmp_path, monkeypatch):
    from packbed.pipeline import load_pipeline
    from packbed_plugins import pores

    monkeypatch.setattr(pores, "missing_extra", lambda: "porespy")
    path = write_yaml(tmp_path / "p.yaml", {**HEAD, "analysers": ["pores"]})
    with pytest.raises(PipelineError) as info:
        load_pipeline(path, plugins)
    assert info.value.key == "analysers[0]" and "pip install 'packbed[pores]'" in str(info.value)


@extra
@pytest.mark.external  # porespy and OpenPNM at work: seconds each, run by CI
def test_from_yaml_to_the_run_table_report_json_packbed_report_and_a_sweep(tmp_path):
    """A small fill with pores from YAML: its declared outputs in the run table, report.json, ``packbed report``'s
    CSV and figure, and a sweep's aggregate of the member report."""
    import csv
    import json

    from packbed.sweep.ensemble import declared, resolve

    data = {**HEAD, "units": {"particle_size": "3 mm"},
            "analysers": [{"analyser": "pores", "voxels_per_dp": 6, "z_min": 1.0, "z_max": 4.0,
                           "points": 20_000, "surface_points": 64}]}
    write_yaml(tmp_path / "p.yaml", data)
    run = cli_here("run", "p.yaml", "--out", str(tmp_path / "run"), "--quiet", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert "network permeability k (SNOW2, Stokes flow) / Dp²" in run.stdout and "/ m²" in run.stdout
    report = json.loads((tmp_path / "run" / "report.json").read_text())
    result = report["analysers"]["pores"]
    assert result["permeability"] > 0 and result["permeability_m2"] == pytest.approx(result["permeability"] * 9e-6)
    assert "pores" in report["timings"]["analysis"]
    member = resolve(report)
    scalars = {scalar.key: scalar for scalar in declared([member])[0]}
    assert {"pores_permeability", "pores_kozeny_carman", "pores_tortuosity_geometric",
            "pores_tortuosity_diffusive", "pores_porosity"} <= set(scalars)
    assert scalars["pores_permeability"].read(member) == pytest.approx(result["permeability"])
    shown = cli_here("report", str(tmp_path / "run"), "--out", str(tmp_path / "plots"), cwd=tmp_path)
    assert shown.returncode == 0, shown.stderr
    with open(tmp_path / "plots" / "pores_psd.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == len(result["psd"]["diameter"]) >= 2 and {"diameter", "volume_fraction", "cumulative"} <= set(rows[0])
    assert (tmp_path / "plots" / "pores_psd.png").is_file()
