"""The analyser's own tests: its declaration against a real result (packbed.plugin.testing), and, with no edit of
packbed, its outputs where packbed shows results: the run table and report.json, `packbed report`'s plots and
CSVs, a sweep's aggregate with its confidence band, and a VTU export's cell data."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from packbed.cli import main
from packbed.plugin.testing import check_analyser
from packbed_neighbours import Neighbours

#: a 24-element bed of equilateral cylinders: well under a second a fill once the kernels are compiled
PIPELINE = {
    "name": "tiny",
    "column": {"diameter": 4.0},
    "particles": [{"shape": "cylinder", "diameter": 1.0, "height": 1.0, "markers": 300}],
    "settle": {"step": "adaptive"},
    "stop": {"fill_height": None, "max_elements": 24},
    "analysers": ["geometric", {"analyser": "neighbours", "cutoff": 1.2, "slice": 0.5, "top_margin": 0.0}],
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two finished run directories of the pipeline, seeds 1 and 2, made as `packbed run` makes them."""
    from packbed.plugin.manager import load_plugins
    from packbed.pipeline import build_pipeline
    from packbed.runs.runner import execute

    plugins = load_plugins()
    base = tmp_path_factory.mktemp("runs")
    out = []
    for seed in (1, 2):
        pipeline = build_pipeline(json.loads(json.dumps(PIPELINE)), "tiny.yaml", lambda key: None, plugins, seed=seed)
        execute(pipeline, plugins, base / f"seed{seed}")
        out.append(base / f"seed{seed}")
    return out


def report_of(run_dir):
    return json.loads((run_dir / "report.json").read_text())


def rows(path):
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_registered_through_its_entry_point():
    from packbed.plugin.manager import load_plugins

    plugins = load_plugins()
    assert plugins.analysers.get("neighbours") is Neighbours
    assert plugins.analysers.source("neighbours") == "neighbours"


def test_the_declaration_fits_a_real_result(runs):
    result = report_of(runs[0])["analysers"]["neighbours"]
    assert check_analyser(Neighbours, result) == []
    # the count is symmetric: every neighbour pair is counted at both ends
    assert sum(result["per_element"]) % 2 == 0 and result["mean"] > 0


def test_a_wrong_declaration_is_caught(runs):
    from packbed.plugin.analyser import Scalar

    class Misspelt(Neighbours):
        outputs = (Scalar("neighbours_mean", "maen", "mean neighbours per element"),)

    failures = check_analyser(Misspelt, report_of(runs[0])["analysers"]["neighbours"])
    assert failures and "'maen' is not in the result" in failures[0]


def test_the_scalar_is_in_report_json_and_the_run_table(runs):
    report = report_of(runs[0])
    result = report["analysers"]["neighbours"]
    # the declaration travels with the result, so the report reads without this package
    assert {d["name"] for d in result["declared"]} == {"neighbours_mean", "neighbours_height", "neighbours"}
    out = CliRunner().invoke(main, ["report", "--no-plots", str(runs[0])])
    assert out.exit_code == 0, out.output
    line = next(line for line in out.output.splitlines() if "mean neighbours per element" in line)
    assert f"{result['mean']:8.4f}" in line and f"{result['mean_stderr']:10.5f}" in line
    assert "centres closer than 1.2 Dp" in line


def test_the_curve_is_plotted_and_tabulated_by_packbed_report(runs, tmp_path):
    out = CliRunner().invoke(main, ["report", *map(str, runs), "--out", str(tmp_path)])
    assert out.exit_code == 0, out.output
    assert (tmp_path / "neighbours_height.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = rows(tmp_path / "neighbours_height.csv")
    assert list(table[0]) == ["run", "z", "neighbours", "stderr"]
    assert {r["run"] for r in table} == {"tiny seed 1", "tiny seed 2"}
    profile = report_of(runs[0])["analysers"]["neighbours"]["profile"]
    mine = [r for r in table if r["run"] == "tiny seed 1"]
    assert [float(r["z"]) for r in mine] == profile["z"]
    assert [float(r["neighbours"]) if r["neighbours"] else None for r in mine] == profile["mean"]


def test_the_sweep_aggregate_has_the_scalar_and_the_curve_with_its_band(runs, tmp_path):
    from packbed.runs.report import load_report
    from packbed.sweep.ensemble import aggregate_groups, write_outputs

    reports = [load_report(d) for d in runs]
    groups = aggregate_groups([("base", {}, reports, [1, 2], [])])
    values = [r["analysers"]["neighbours"]["mean"] for r in reports]
    stats = groups[0].scalars["neighbours_mean"]
    assert stats["n"] == 2 and stats["mean"] == pytest.approx(np.mean(values), abs=1e-12)
    half = 12.706204736174707 * np.std(values, ddof=1) / math.sqrt(2)  # t(0.975, 1 degree of freedom)
    assert stats["ci_hi"] - stats["mean"] == pytest.approx(half, rel=1e-9)

    written = write_outputs({"name": "tiny", "keys": []}, groups, tmp_path)
    summary = rows(tmp_path / "summary.csv")[0]
    assert float(summary["neighbours_mean_mean"]) == pytest.approx(np.mean(values), abs=1e-12)
    assert tmp_path / "neighbours_height.png" in written
    band = rows(tmp_path / "neighbours_height.csv")
    assert band and {"x", "n", "mean", "ci95_lo", "ci95_hi"} <= set(band[0])
    profiles = [r["analysers"]["neighbours"]["profile"] for r in reports]
    both = [r for r in band if r["n"] == "2"]
    assert both  # slices both seeds reach carry a confidence band
    for row in both:
        k = profiles[0]["z"].index(float(row["x"]))
        mean = np.mean([p["mean"][k] for p in profiles])
        assert float(row["mean"]) == pytest.approx(mean, abs=1e-12)
        assert float(row["ci95_lo"]) <= float(row["mean"]) <= float(row["ci95_hi"])


def test_the_count_per_element_is_vtu_cell_data(runs, tmp_path):
    import meshio

    out = CliRunner().invoke(main, ["export", str(runs[0]), "--format", "vtu", "--out", str(tmp_path / "bed.vtu")])
    assert out.exit_code == 0, out.output
    grid = meshio.read(tmp_path / "bed.vtu")
    ids = grid.cell_data["element_id"][0]
    counts = np.asarray(report_of(runs[0])["analysers"]["neighbours"]["per_element"], dtype=float)
    assert np.array_equal(grid.cell_data["neighbours"][0], counts[ids])
