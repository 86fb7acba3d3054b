"""A named preset runs: the file's keys override its own preset (recorded in report.json, never printed while it
runs, issues 13 and 27); ``packbed run --preset`` overrides the file (issue 27)."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from conftest import REPO, SMALL, merged, write_yaml
from packbed.cli import main
from packbed.pipeline import build_pipeline
from packbed.config.presets import replaced_by, with_preset
from packbed.config.yamlio import load_yaml


def c1_with(settle_extra: dict, plugins):
    data, locate = load_yaml(REPO / "configs" / "paper" / "c1.yaml")
    data["settle"].update(settle_extra)
    data["stop"] = {"fill_height": None, "max_elements": 1}
    return build_pipeline(data, "c1.yaml", locate, plugins)


def test_a_preset_the_file_overrides_is_recorded_not_printed(plugins):
    pipeline = c1_with({"preset": "fast"}, plugins)
    assert pipeline.settle.step == "fixed"  # explicit keys still win over the file's own preset, as the README says
    assert pipeline.preset_overrides == {"settle.step": "fixed"}
    assert not hasattr(pipeline, "warnings")  # no warning printed while a run goes on (issue 27) ...
    assert pipeline.describe()["settle"]["preset_overrides"] == {"settle.step": "fixed"}  # ... report.json says so


def test_precise_overridden_by_stiffness_and_markers(plugins):
    pipeline = c1_with({"preset": "precise"}, plugins)
    assert pipeline.preset_overrides == {"settle.stiffness": 100.0, "settle.step": "fixed", "particles[0].markers": 750}


def test_a_preset_the_file_leaves_alone_gives_no_warning(plugins):
    data = merged(SMALL, settle={"preset": "fast"})
    pipeline = build_pipeline(data, "small.yaml", lambda key: None, plugins)
    assert pipeline.preset_overrides == {}
    assert "preset_overrides" not in pipeline.describe()["settle"]
    unnamed = build_pipeline(merged(SMALL, settle={"step": "fixed"}), "small.yaml", lambda key: None, plugins)
    assert unnamed.preset_overrides == {}  # no preset named: explicit keys are just the settings


def test_study_preset_is_what_runs(plugins):
    data, locate = load_yaml(REPO / "configs" / "paper" / "c1.yaml")
    data = with_preset(data, "precise")
    pipeline = build_pipeline(data, "c1.yaml", locate, plugins)
    assert pipeline.preset_overrides == {}
    assert pipeline.settle.step == "adaptive" and pipeline.settle.stiffness == 1000.0
    assert pipeline.particles[0].markers == 3000 and pipeline.particles[0].rim_density == 4.0


def test_cli_prints_no_warning_and_report_records_the_override(tmp_path):
    path = write_yaml(tmp_path / "p.yaml", merged(SMALL, settle={"preset": "fast", "step": "fixed"},
                                                  stop={"max_elements": 2, "fill_height": None}))
    result = CliRunner().invoke(main, ["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    assert result.exit_code == 0, result.stderr
    assert "warning" not in result.stderr
    settle = json.loads((tmp_path / "out" / "report.json").read_text())["pipeline"]["settle"]
    assert settle["preset"] == "fast" and settle["step"] == "fixed"
    assert settle["preset_overrides"] == {"settle.step": "fixed"}


def test_command_line_preset_replaces_the_keys_it_sets(plugins):
    """``packbed run --preset``: the command line wins over the file, its preset and its explicit keys alike."""
    data, locate = load_yaml(REPO / "configs" / "paper" / "c1.yaml")
    pipeline = build_pipeline(data, "c1.yaml", locate, plugins, preset="precise")
    assert pipeline.settle.preset == "precise" and pipeline.command_preset == "precise"
    assert pipeline.settle.step == "adaptive" and pipeline.settle.stiffness == 1000.0 and pipeline.settle.edge_check
    assert pipeline.particles[0].markers == 3000 and pipeline.particles[0].rim_density == 4.0
    assert pipeline.settle.time_step == 1e-3  # keys the preset leaves alone keep the file's value
    assert pipeline.preset_overrides == {}
    assert data["settle"]["step"] == "fixed"  # the caller's data is left as it was
    assert replaced_by(data, "precise") == {"settle.stiffness": 100.0, "settle.step": "fixed",
                                            "particles[0].markers": 750}
    same = build_pipeline(with_preset(data, "precise"), "c1.yaml", locate, plugins)
    assert same.settle == pipeline.settle


def test_cli_preset_runs_a_paper_case(tmp_path, plugins):
    """``packbed run --preset fast`` on C1 (cut to 3 elements): the preset runs, and the run directory keeps
    the pipeline that ran, so a resume would run it too."""
    data, _ = load_yaml(REPO / "configs" / "paper" / "c1.yaml")
    data["stop"] = {"fill_height": None, "max_elements": 3}
    data["analysers"] = ["geometric"]
    path = write_yaml(tmp_path / "c1.yaml", data)
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["run", "--preset", "fast", str(path), "--out", str(out), "--quiet"])
    assert result.exit_code == 0, result.stderr
    assert "warning" not in result.stderr
    settle = json.loads((out / "report.json").read_text())["pipeline"]["settle"]
    assert settle["preset"] == "fast" and settle["step"] == "adaptive" and "preset_overrides" not in settle
    kept = (out / "pipeline.yaml").read_text()
    assert kept.startswith("# c1.yaml run with 'packbed run --preset fast', which replaced settle.step: 'fixed'\n")
    again, locate = load_yaml(out / "pipeline.yaml")
    assert build_pipeline(again, str(out / "pipeline.yaml"), locate, plugins).settle.as_dict() == settle


def test_cli_preset_with_resume_is_refused(tmp_path):
    result = CliRunner().invoke(main, ["run", "--resume", str(tmp_path), "--preset", "fast"])
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "--preset" in lines[0]


def test_a_preset_run_resumes_to_the_bed_it_would_have_given(tmp_path, plugins):
    """The run directory keeps the pipeline ``--preset`` made, so the resume runs the preset too."""
    import signal

    import numpy as np

    from packbed.runs import runner
    from packbed.solids.bed import Bed
    from packbed.pipeline import load_pipeline

    data = merged(SMALL, settle={"step": "fixed", "time_step": 0.05}, stop={"max_elements": 10, "fill_height": None},
                  run={"checkpoint_every": 2, "checkpoint_seconds": 600.0})
    file = write_yaml(tmp_path / "p.yaml", data)
    runner.execute(load_pipeline(file, plugins, preset="fast"), plugins, tmp_path / "whole")

    def stop_after_five(run):
        if run.geometry.n == 5:
            raise runner._Signal(signal.SIGINT)  # what the SIGINT handler raises

    with pytest.raises(runner.Interrupted):
        runner.execute(load_pipeline(file, plugins, preset="fast"), plugins, tmp_path / "cut", progress=stop_after_five)
    report, restored = runner.resume(tmp_path / "cut", plugins)
    assert restored == 4 and report["pipeline"]["settle"]["step"] == "adaptive"
    assert report["pipeline"]["settle"]["time_step"] == 0.05  # a key the preset leaves alone stays the file's
    whole, cut = Bed.load(tmp_path / "whole" / "bed.npz"), Bed.load(tmp_path / "cut" / "bed.npz")
    assert np.array_equal(whole.centres, cut.centres) and np.array_equal(whole.quats, cut.quats)
    fixed = runner.execute(load_pipeline(file, plugins), plugins, tmp_path / "fixed")  # without the preset: another bed
    assert fixed["pipeline"]["settle"]["step"] == "fixed"
    assert not np.array_equal(Bed.load(tmp_path / "fixed" / "bed.npz").centres, whole.centres)
