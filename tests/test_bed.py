"""A small filled bed: every element in the column, none lost; the bed files round-trip; report.json is whole."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

import naive
from conftest import SMALL, merged
from packbed.solids.bed import Bed
from packbed.kernels import settle as K

N = 36


@pytest.fixture(scope="module")
def filled(plugins):
    """A Dc = 4 column of 36 equilateral cylinders, adaptive step."""
    from packbed.engine import Run
    from packbed.pipeline import build_pipeline

    data = merged(SMALL, seed=3, stop={"max_elements": N, "fill_height": None})
    run = Run(build_pipeline(data, "bed.yaml", lambda key: None, plugins), plugins)
    return run, run.fill()


def test_no_element_lost(filled):
    run, bed = filled
    assert len(bed) == N == run.geometry.n
    assert run.state.stop_reason == "max_elements"
    assert np.array_equal(bed.status, np.zeros(N))  # all came to rest; none hit the cap


def test_every_element_inside_the_column(filled):
    run, bed = filled
    radius = run.pipeline.column_radius
    k = run.pipeline.settle.stiffness
    # a resting element carries its weight on its contacts, so a marker sinks about 1/k;
    # wedged between the wall and a neighbour the reactions can exceed the weight (1.4/k was
    # the deepest over 12 such beds), hence a bound of 3/k
    tol = 3.0 / k
    for i in range(N):
        points = bed.centres[i] + naive.rotate(bed.quats[i], run.markers[bed.kinds[i]])
        assert points[:, 2].min() >= -tol, f"element {i} below the base"
        assert np.hypot(points[:, 0], points[:, 1]).max() <= radius + tol, f"element {i} through the wall"
    # and the kernel saw no marker of the last stage deeper than that in anything
    assert max(r["stages"][-1]["max_depth"] for r in run.state.records) <= tol


def test_elements_rest_on_something(filled):
    # a frozen element floats nowhere: its lowest marker touches the base or another element
    run, bed = filled
    from packbed.kernels.points import depths

    for i in range(N):
        points = bed.centres[i] + naive.rotate(bed.quats[i], run.markers[bed.kinds[i]])
        low = points[:, 2].min()
        touching_others = (depths(run.geometry, points, exclude=i) > 0).any()
        assert low < 1e-3 or touching_others, f"element {i} hangs in the air"


def test_unit_quaternions_and_spread(filled):
    _, bed = filled
    np.testing.assert_allclose(np.linalg.norm(bed.quats, axis=1), 1.0, atol=1e-12)
    # the bed grows upwards: later elements sit higher on average
    z = bed.centres[:, 2]
    assert z[N // 2 :].mean() > z[: N // 2].mean()


def test_save_load_round_trip_is_exact(filled, tmp_path):
    _, bed = filled
    bed.save(tmp_path / "bed.npz")
    back = Bed.load(tmp_path / "bed.npz")
    for name in ("kinds", "centres", "quats", "status"):
        assert np.array_equal(getattr(back, name), getattr(bed, name)), name
        assert getattr(back, name).dtype == getattr(bed, name).dtype, name
    assert back.column_diameter == bed.column_diameter
    assert back.kind_table == bed.kind_table
    assert back.meta == bed.meta


def test_load_refuses_what_is_not_a_bed(tmp_path):
    from packbed.errors import PackbedError

    with pytest.raises(PackbedError, match="no bed file"):
        Bed.load(tmp_path / "missing.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(PackbedError, match="not a readable packbed bed file"):
        Bed.load(tmp_path / "junk.npz")


def test_csv_header_and_values(small_run, tmp_path):
    run = small_run(
        particles=[{"shape": "cylinder", "markers": 300}, {"shape": "raschig_ring", "inner_diameter": 0.4, "markers": 300}],
        stop={"max_elements": 12, "fill_height": None},
    )
    bed = run.fill()
    bed.write_csv(tmp_path / "bed.csv")
    with open(tmp_path / "bed.csv", newline="") as handle:
        rows = list(csv.reader(handle))
    header = rows[0]
    assert header[:9] == ["id", "shape", "x", "y", "z", "qw", "qx", "qy", "qz"]
    assert header[9:] == ["diameter", "height", "inner_diameter"]  # every kind's parameters, once each
    assert len(rows) == 1 + len(bed)
    for i, row in enumerate(rows[1:]):
        entry = bed.kind_table[bed.kinds[i]]
        assert int(row[0]) == i and row[1] == entry["shape"]
        # floats written so that they parse back to the same bits
        assert [float(v) for v in row[2:5]] == bed.centres[i].tolist()
        assert [float(v) for v in row[5:9]] == bed.quats[i].tolist()
        for name, cell in zip(header[9:], row[9:]):
            assert (float(cell) == entry[name]) if name in entry else cell == ""


def test_report_json(plugins, build, tmp_path):
    from packbed.runs.runner import execute

    data = merged(
        SMALL, seed=4, stop={"max_elements": 30, "fill_height": None},
        analysers=["geometric", {"analyser": "montecarlo", "points": 20000, "z_min": 0.5}],
    )
    pipeline = build(data)
    report = execute(pipeline, plugins, tmp_path / "run")
    on_disk = json.loads((tmp_path / "run" / "report.json").read_text())
    assert on_disk["complete"] is True
    assert on_disk["seed"] == 4
    assert on_disk["counts"]["elements"] == 30 and on_disk["counts"]["step_capped"] == 0
    assert on_disk["stop_reason"] == "max_elements"
    for key in ("fill", "analysis_total"):
        assert on_disk["timings"][key] >= 0.0
    assert set(on_disk["timings"]["analysis"]) == {"geometric", "montecarlo"}
    geometric, mc = on_disk["analysers"]["geometric"], on_disk["analysers"]["montecarlo"]
    assert 0.0 < geometric["porosity"] < 1.0 and geometric["elements_below"] <= 30
    assert 0.0 < mc["porosity"] < 1.0 and mc["points"] == 20000
    assert mc["stderr"] == pytest.approx(math.sqrt(mc["porosity"] * (1 - mc["porosity"]) / 20000))
    assert on_disk["pipeline"]["column"]["diameter"] == 4.0
    # the report returned is the one written, and the bed beside it is the run's
    assert json.loads(json.dumps(report)) == on_disk
    bed = Bed.load(tmp_path / "run" / "bed.npz")
    assert len(bed) == 30 and (tmp_path / "run" / "bed.csv").is_file()
    assert bed.status.tolist() == [0] * 30 and K.STATUS_REST == 0


def test_csv_list_parameters_parse_back(small_run, plugins, tmp_path):
    """A composite's parts (a list of tables with lists in them) come back from bed.csv as they went in,
    and rebuild the element's shape; a Python repr (single quotes) would not parse as JSON."""
    from packbed.solids.bed import read_csv

    parts = [{"type": "sphere", "centre": [0.0, 0.0, -0.45], "diameter": 0.6},
             {"type": "cylinder", "centre": [0.0, 0.0, 0.0], "diameter": 0.3, "height": 0.9},
             {"type": "sphere", "centre": [0.0, 0.0, 0.45], "diameter": 0.6}]
    run = small_run(particles=[{"shape": "composite", "parts": parts, "markers": 300},
                               {"shape": "cylinder", "markers": 300}],
                    stop={"max_elements": 6, "fill_height": None})
    bed = run.fill()
    bed.write_csv(tmp_path / "bed.csv")
    raw = list(csv.DictReader((tmp_path / "bed.csv").open(newline="")))
    rows = read_csv(tmp_path / "bed.csv")
    assert len(rows) == len(bed) and {int(k) for k in bed.kinds} == {0, 1}
    for i, row in enumerate(rows):
        entry = bed.kind_table[int(bed.kinds[i])]
        assert {k: v for k, v in row.items() if k not in ("id", "x", "y", "z", "qw", "qx", "qy", "qz")} == entry
        assert [row[k] for k in ("x", "y", "z")] == bed.centres[i].tolist()
        if entry["shape"] == "composite":
            assert json.loads(raw[i]["parts"]) == entry["parts"]  # any JSON reader, not only packbed's
            rebuilt = plugins.shapes.get("composite")(**{k: v for k, v in entry.items() if k != "shape"})
            assert rebuilt.describe() == entry
        else:
            assert raw[i]["parts"] == ""
