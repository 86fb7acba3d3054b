"""Numerical stability at the extremes (issue 5, docs/stability.md).

Each parameter at both ends of the issue's range, the others at their
published values (fixed step): either the fill passes every check of
:func:`stability_sweep.audit` (finite, nothing lost, inside the column, no
element frozen while still moving as the NumPy twin of the forces sees it,
step-capped elements reported, overlap within :func:`packbed.config.limits.overlap_bound`,
no wall through a wall) or the pipeline is refused at validation with one
line naming the key and the limit (``packbed run``, exit 2).

The beds are small (3-8 elements) so that the file runs in well under three
minutes on two shared cores; ``benchmarks/stability_sweep.py`` runs the same
points with more elements and seeds and the values in between.
"""

from __future__ import annotations

import copy
import math
import sys

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from conftest import REPO

sys.path.insert(0, str(REPO / "benchmarks"))

import stability_sweep as sweep  # noqa: E402
from packbed.cli import main  # noqa: E402
from packbed.engine import Run  # noqa: E402
from packbed.errors import PipelineError  # noqa: E402
from packbed.kernels import settle as K  # noqa: E402
from packbed.config.limits import (  # noqa: E402
    REST_BAND_FRACTION, SINK, SINK_POWER, marker_spacing, markers_for_spacing, overlap_bound,
)
from packbed.pipeline import build_pipeline  # noqa: E402

RING_2PC = {"shape": "raschig_ring", "diameter": 1.0, "height": 1.0, "inner_diameter": 0.96}

#: (pipeline_data keywords, elements) of the points that must run; a dt of 1e-4 takes ten
#: times the published steps and 17,400 or 20,000 markers 25 times the work per step, so those get fewer.
RUNS = {
    "k=1": ({"settle": {"stiffness": 1.0}}, 12),
    "k=1e6": ({"settle": {"stiffness": 1e6}}, 12),
    "dt=1e-4": ({"settle": {"time_step": 1e-4}}, 3),
    "dt=1e-1": ({"settle": {"time_step": 0.1}}, 12),
    "markers=20": ({"particle": {"markers": 20}}, 12),
    "markers=20000": ({"particle": {"markers": 20000}}, 3),
    "H/D=0.1": ({"particle": {"height": 0.1}}, 12),
    "H/D=10 (D=1)": ({"particle": {"height": 10.0}}, 5),
    "H/D=10 (D=0.1)": ({"particle": {"diameter": 0.1, "height": 1.0}}, 12),
    "ring wall 2% (17,400 markers)": ({"particle": {**RING_2PC, "markers": 17400}}, 3),
    "Dc=1.1": ({"column": 1.1}, 6),
    "Dc=50": ({"column": 50.0}, 12),
    "F_CF=0": ({"f_cf": 0.0}, 8),
    "F_CF=100": ({"f_cf": 100.0}, 8),
    # 1e-9 asks |F| < 1e-6 of the weight: some elements take more than a short cap, and must be reported
    "eps_s=1e-9": ({"settle": {"eps_translation": 1e-9, "max_steps": 20000}}, 6),
    "eps_s=1e-4": ({"settle": {"eps_translation": 1e-4}}, 12),
    # the exact contact model at the extremes (its rest is judged on the kernel's own forces: the
    # twin has no copy of the points the model finds)
    "exact k=1": ({"settle": {"contact": "exact", "stiffness": 1.0}}, 8),
    "exact k=1e6": ({"settle": {"contact": "exact", "stiffness": 1e6}}, 8),
    "exact dt=1e-1": ({"settle": {"contact": "exact", "time_step": 0.1}}, 8),
    "exact markers=20": ({"settle": {"contact": "exact"}, "particle": {"markers": 20}}, 8),
    "exact F_CF=100": ({"settle": {"contact": "exact"}, "f_cf": 100.0}, 8),
}


@pytest.fixture(scope="module")
def results(plugins):
    """Every point of :data:`RUNS` filled and audited once for the module."""
    out = {}
    for name, (keywords, elements) in RUNS.items():
        out[name] = sweep.run_point(sweep.pipeline_data(**keywords, elements=elements), plugins)
    return out


@pytest.mark.parametrize("name", RUNS)
def test_extreme_point_runs_cleanly(results, name):
    result = results[name]
    assert "refused" not in result and "failed" not in result, result
    assert result["problems"] == [], result["problems"]
    assert result["elements"] == RUNS[name][1]
    assert result["finite"]
    assert result["overlap"] <= result["bound"] and result["container"] <= result["bound"]


def test_long_steps_are_held_by_the_travel_cap(results):
    """dt = 0.1 and F_CF = 100 ask for steps far longer than a marker spacing: the cap shortens them."""
    for name in ("dt=1e-1", "F_CF=100"):
        assert results[name]["travel_capped_steps"] > 0, name
    # the published step never needs it
    assert results["F_CF=0"]["travel_capped_steps"] == 0


def test_step_capped_elements_are_reported(results):
    result = results["eps_s=1e-9"]
    assert result["step_capped"] > 0  # what a short cap does to a 1e-9 rest test: it must show, not hide
    assert result["step_capped"] < result["elements"]  # ... and the rest still come to rest


def test_overlap_grows_with_the_marker_gap(results):
    """Few markers leave wide gaps for edges to rest in: the measured overlap, and the bound, grow with them."""
    assert results["markers=20"]["overlap"] > results["markers=20000"]["overlap"]
    assert results["markers=20"]["bound"] > 5 * results["markers=20000"]["bound"]


# ---------------------------------------------------------------------------
# refused at validation: one line, the key and the limit
# ---------------------------------------------------------------------------

REFUSED = {
    "dt=1e-6": ({"settle": {"time_step": 1e-6}}, "settle.time_step", ["rest band", "time_step >= 0.0001"]),
    "dt=1e-5": ({"settle": {"time_step": 1e-5}}, "settle.time_step", ["rest band", "time_step >= 0.0001"]),
    "eps_s=1e-2": ({"settle": {"eps_translation": 1e-2}}, "settle.eps_translation", ["eps_translation <= 0.0001"]),
    "eps_s=1e-3": ({"settle": {"eps_translation": 1e-3}}, "settle.eps_translation", ["eps_translation <= 0.0001"]),
    "eps_phi=1e-3": ({"settle": {"eps_rotation": 1e-3}}, "settle.eps_rotation", ["eps_rotation <= 0.0001", "tipping"]),
    "ring wall 2% (750 markers)": ({"particle": RING_2PC}, "particles[0].markers", ["must be >= ", "thinnest wall 0.02"]),
    "ring wall 10%, k=30": ({"particle": {**RING_2PC, "inner_diameter": 0.8}, "settle": {"stiffness": 30.0}},
                            "settle.stiffness", ["half the thinnest wall (0.05 Dp)", "stiffness >= "]),
    "ring wall 10%, F_CF=4": ({"particle": {**RING_2PC, "inner_diameter": 0.8}, "f_cf": 4.0},
                              "stages[1].forces[1].magnitude", ["under the load 5 ", "half the thinnest wall"]),
}


def invoke(tmp_path, data):
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return CliRunner().invoke(main, ["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])


@pytest.mark.parametrize("name", REFUSED)
def test_outside_the_limits_is_refused_in_one_line(tmp_path, name):
    keywords, key, fragments = REFUSED[name]
    result = invoke(tmp_path, sweep.pipeline_data(**keywords))
    assert result.exit_code == 2, (result.exit_code, result.stderr, result.exception)
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("packbed: error: "), result.stderr
    assert "Traceback" not in result.stderr + result.stdout
    assert "sweep.yaml:" in lines[0] and f" {key}: " in lines[0], lines[0]
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    assert not (tmp_path / "out" / "bed.npz").exists()


def build(plugins, data):
    return build_pipeline(copy.deepcopy(data), "sweep.yaml", lambda key: None, plugins)


def refusal(plugins, data) -> str:
    with pytest.raises(PipelineError) as info:
        build(plugins, data)
    return str(info.value)


def test_rest_band_limit_is_where_the_docs_put_it(plugins):
    dt = 1e-3
    edge = REST_BAND_FRACTION * dt  # C_F = weight = 1
    build(plugins, sweep.pipeline_data(settle={"eps_translation": edge}))
    assert "settle.eps_translation" in refusal(plugins, sweep.pipeline_data(settle={"eps_translation": edge * 1.01}))
    # the band is measured against the weight: half the gravity halves what is allowed
    light = sweep.pipeline_data(settle={"eps_translation": edge})
    light["stages"] = [{"name": "gravity", "forces": [{"force": "gravity", "magnitude": 0.5}]}]
    assert "uniform force 0.5" in refusal(plugins, light)
    # and a faster mobility narrows the band as much as a longer step
    build(plugins, sweep.pipeline_data(settle={"eps_translation": edge * 2, "mobility_translation": 2.0}))


def test_marker_limit_for_thin_walls_is_the_count_it_names(plugins):
    """The count a refusal asks for builds, one fewer does not."""
    message = refusal(plugins, sweep.pipeline_data(particle=RING_2PC))
    need = int(message.split("must be >= ")[1].split()[0])
    pipeline = build(plugins, sweep.pipeline_data(particle={**RING_2PC, "markers": need}))
    shape = pipeline.particles[0].shape
    assert need >= markers_for_spacing(shape, shape.min_feature())  # no wider apart than the wall
    assert "particles[0]" in refusal(plugins, sweep.pipeline_data(particle={**RING_2PC, "markers": need - 1}))


def test_sink_limit_names_a_stiffness_that_passes(plugins):
    data = sweep.pipeline_data(particle={**RING_2PC, "inner_diameter": 0.8}, settle={"stiffness": 30.0})
    message = refusal(plugins, data)
    need = float(message.split("stiffness >= ")[1].split(",")[0])
    pipeline = build(plugins, sweep.pipeline_data(particle={**RING_2PC, "inner_diameter": 0.8},
                                                  settle={"stiffness": need * 1.01}))
    shape = pipeline.particles[0].shape
    s = marker_spacing(shape, 750)
    assert SINK * (s * s / (need * 1.01)) ** SINK_POWER <= 0.5 * shape.min_feature()


def test_published_pipelines_pass_the_limits(plugins):
    from packbed.pipeline import load_pipeline

    for path in sorted((REPO / "configs").rglob("*.yaml")):
        if path.relative_to(REPO / "configs").parts[0] != "sweeps":  # sweep files: test_sweep.py checks their members
            load_pipeline(path, plugins)


def test_overlap_bound_formula(plugins):
    """The bound the docs state: 0.75 s + 1.5 (W s^2 / k)^0.4, W the heaviest stage load."""
    pipeline = build(plugins, sweep.pipeline_data(f_cf=10.0))
    s = marker_spacing(pipeline.particles[0].shape, 750)
    assert overlap_bound(pipeline) == pytest.approx(0.75 * s + 1.5 * (11.0 * s * s / 100.0) ** 0.4)
    published = build(plugins, sweep.pipeline_data())
    assert overlap_bound(published) < overlap_bound(pipeline)


# ---------------------------------------------------------------------------
# the audit can fail: beds made wrong on purpose
# ---------------------------------------------------------------------------

def placed(plugins, data, poses):
    """A run whose bed is ``poses`` [(centre, quat)], frozen as if each had come to rest."""
    data = copy.deepcopy(data)
    data["stop"]["max_elements"] = len(poses)
    run = Run(build(plugins, data), plugins)
    for centre, quat in poses:
        run.geometry.add(0, np.array(centre, dtype=float), np.array(quat, dtype=float))
        run.state.records.append({"status": K.STATUS_REST, "stages": [{"steps": 0, "max_depth": 0.0}]})
    return run


UP = (1.0, 0.0, 0.0, 0.0)
SIDE = (math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0)


def test_audit_sees_walls_through_walls(plugins):
    ring = sweep.pipeline_data(particle={**RING_2PC, "markers": 17400})
    # a ring upright on the base, a second lying across its wall: the overlap depth cannot
    # show it (no point is deeper than half the 0.02 wall), the crossing test must
    crossed = placed(plugins, ring, [((0.0, 0.0, 0.5), UP), ((0.49, 0.0, 0.55), SIDE)])
    result = sweep.audit(crossed, crossed.bed(), dense=2000)
    assert result["crossings"] >= 1 and result["overlap"] <= 0.01 + 1e-12
    assert any("through a wall" in p for p in result["problems"])
    apart = placed(plugins, ring, [((-1.0, 0.0, 0.5), UP), ((1.0, 0.0, 0.5), UP)])
    assert sweep.audit(apart, apart.bed(), dense=2000)["crossings"] == 0


def test_audit_sees_overlap_floating_and_moving_elements(plugins):
    cylinder = sweep.pipeline_data()
    # one cylinder on the base, a second sunk 0.3 Dp into it, a third in mid-air
    run = placed(plugins, cylinder, [((0.0, 0.0, 0.5), UP), ((0.0, 0.0, 1.2), UP), ((1.0, 1.0, 3.0), UP)])
    result = sweep.audit(run, run.bed(), dense=2000)
    assert result["overlap"] == pytest.approx(0.3, abs=0.01)
    problems = " | ".join(result["problems"])
    assert "deeper than the bound" in problems
    assert "no contact" in problems  # the one in mid-air
    assert "above the rest band" in problems  # and the sunk one is pushed out hard: not at rest
    # outside the column
    out = placed(plugins, cylinder, [((1.9, 0.0, 0.5), UP)])
    assert any("outside the column" in p for p in sweep.audit(out, out.bed(), dense=2000)["problems"])


def test_what_the_refusals_prevent(plugins):
    """Outside the limits, with the check switched off, the failures the limits name do happen."""
    with sweep.unchecked():
        floating = sweep.run_point(sweep.pipeline_data(settle={"eps_translation": 1e-2}, elements=4), plugins)
        crossed = sweep.run_point(sweep.pipeline_data(particle=RING_2PC, elements=8), plugins)
    # a rest band of 10 weights: every element frozen in mid-air, without a single step
    assert floating["unsupported"] == 4 and floating["mean_steps"] == 0
    # 750 markers 0.09 apart on a 0.02 wall: rings through rings, and the overlap depth alone would not tell
    assert crossed["crossings"] > 0 and crossed["overlap"] <= 0.01 + 1e-12
