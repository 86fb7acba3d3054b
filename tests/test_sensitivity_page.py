"""The sensitivity report on a tiny one-knob-at-a-time sweep: tornado plot and table from packbed report,
docs/sensitivity.md from scripts/sensitivity_page.py (issue 11). Slow: it fills ten tiny beds."""

from __future__ import annotations

import csv
import math

import pytest

from conftest import load_script, write_yaml
from test_sweep import run_here, run_members_here

pytestmark = pytest.mark.slow


BASE = {
    "name": "tiny",
    "seed": 1,
    "column": {"diameter": 4.0},
    "particles": [{"shape": "cylinder", "diameter": 1.0, "height": 1.0, "markers": 200}],
    "settle": {"step": "adaptive"},
    "stop": {"fill_height": None, "max_elements": 14},
    "analysers": [
        "geometric",
        {"analyser": "montecarlo", "points": 5000, "z_min": 0.3, "z_max": 1.2},
        {"analyser": "radial", "z_min": 0.3, "z_max": 1.2, "height": None, "stderr": 0.2,
         "min_points_per_ring": 100, "max_points_per_ring": 200},
        {"analyser": "overlap", "points": 1000},
    ],
}
SWEEP = {
    "name": "tinysens",
    "seeds": [3, 4],
    "matrix": [
        {"pipeline": ["base.yaml"]},
        {"pipeline": ["base.yaml"], "settle.stiffness": [50.0, 200.0]},
        {"pipeline": ["base.yaml"], "settle.edge_check": [True]},
    ],
}


@pytest.fixture(scope="module")
def swept(tmp_path_factory, plugins):
    folder = tmp_path_factory.mktemp("sens")
    write_yaml(folder / "base.yaml", BASE)
    file = write_yaml(folder / "sweep.yaml", SWEEP)
    out = folder / "out"
    run_members_here(file, out, plugins)
    return folder, out


def rows(path):
    with open(path) as handle:
        return list(csv.DictReader(handle))


def test_report_of_a_one_knob_sweep_draws_the_tornado(swept):
    folder, out = swept
    result = run_here("report", str(out))
    assert result.returncode == 0, result.stderr
    assert (out / "report" / "tornado.png").stat().st_size > 0
    summary = {r["group"]: r for r in rows(out / "report" / "summary.csv")}
    effects = rows(out / "report" / "tornado.csv")
    assert {r["knob"] for r in effects} == {"settle.stiffness", "settle.edge_check"}
    assert {r["quantity"] for r in effects} == {"montecarlo", "radial_min", "overlap_mean"}
    baseline = summary["base"]
    for r in effects:
        group = next(g for g in summary.values() if g[r["knob"]] not in ("", None) and
                     float(g[r["knob"]] == "True" if r["value"] == "True" else g[r["knob"]] or "nan") ==
                     float(r["value"] == "True" if r["value"] == "True" else r["value"]))
        expected = float(group[f"{r['quantity']}_mean"]) - float(baseline[f"{r['quantity']}_mean"])
        assert float(r["difference"]) == pytest.approx(expected, abs=1e-12)
        assert float(r["ci95_half_width"]) > 0
    assert 0.0 < float(baseline["radial_min_mean"]) < 1.0 and 0.0 <= float(baseline["radial_min_xi_mean"]) <= 1.0


def test_the_page_generator_ranks_the_knobs(swept, tmp_path):
    folder, out = swept
    module = load_script("sensitivity_page")
    page = tmp_path / "sensitivity.md"
    assert module.main([str(out), "--out", str(page)]) == 0
    text = page.read_text()
    assert (tmp_path / "sensitivity_tornado.png").stat().st_size > 0
    assert "packbed sweep sweep.yaml --out out" in text and "![tornado plot](sensitivity_tornado.png)" in text
    assert str(tmp_path) not in text and str(folder) not in text  # no path of this machine
    assert "4 groups, 8 of 8 members finished" in text
    assert "Members by the packbed revision that ran them" in text
    from packbed.sweep import sensitivity
    from packbed.sweep.ensemble import aggregate

    groups = aggregate(out)[1]
    found = [e for e in sensitivity.effects(groups) if e.quantity == "montecarlo"]
    # the page labels a quantity as its analyser declares it
    label = next(q[1] for q in sensitivity.quantities(groups) if q[0] == "montecarlo")
    line = next(l for l in text.splitlines() if l.startswith(f"| {label} |"))
    in_line = sorted(("stiffness", "edge_check"), key=line.index)  # both are there, else index raises
    assert [sensitivity.knob_label(e.knob) for e in found] == in_line
    sizes = [e.size for e in found]
    assert sizes == sorted(sizes, reverse=True) and all(math.isfinite(s) for s in sizes)


def test_the_cost_pilot_fills_the_baseline_and_the_named_value(swept, tmp_path):
    folder, _ = swept
    module = load_script("sweep_cost")
    out = tmp_path / "cost.json"
    assert module.main([str(folder / "sweep.yaml"), "--elements", "5", "--pilot", "settle.stiffness=200.0",
                        "--full-elements", "base=14", "--json", str(out)]) == 0
    import json

    result = json.loads(out.read_text())
    assert sorted(p["group"] for p in result["pilots"]) == ["base", "base_stiffness-200.0"]
    assert all(p["elements"] == 5 and p["cpu"] > 0 for p in result["pilots"])
    rows = {r["group"]: r for r in result["groups"]}
    assert rows["base"]["piloted"] and rows["base_stiffness-200.0"]["piloted"] and not rows["base_stiffness-50.0"]["piloted"]
    low, high = rows["base_stiffness-50.0"]["member_cpu_low"], rows["base_stiffness-50.0"]["member_cpu_high"]
    assert {low, high} == {rows["base"]["member_cpu_low"], rows["base_stiffness-200.0"]["member_cpu_low"]}
    assert result["total_cpu_hours"]["low"] * 3600 == pytest.approx(
        sum(r["members"] * r["member_cpu_low"] for r in rows.values()))


def test_members_are_counted_by_the_revision_that_ran_them():
    from packbed.sweep.pages import revisions

    reports = [{"packbed_source": "d444fa2"}] * 3 + [{"packbed_source": "1d50dbe"}, {}, {"packbed_source": None}]
    assert revisions(reports) == "d444fa2 (3), not recorded (2), 1d50dbe (1)"
