"""A named preset runs, or the user is told which of the file's keys override it (issue 13)."""

from __future__ import annotations

import json

from click.testing import CliRunner

from conftest import REPO, SMALL, merged, write_yaml
from packbed.cli import main
from packbed.pipeline import build_pipeline
from packbed.study import apply_preset
from packbed.config.yamlio import load_yaml


def c1_with(settle_extra: dict, plugins):
    data, locate = load_yaml(REPO / "configs" / "paper" / "c1.yaml")
    data["settle"].update(settle_extra)
    data["stop"] = {"fill_height": None, "max_elements": 1}
    return build_pipeline(data, "c1.yaml", locate, plugins)


def test_a_preset_the_file_overrides_is_named_in_one_warning(plugins):
    pipeline = c1_with({"preset": "fast"}, plugins)
    assert pipeline.settle["step"] == "fixed"  # explicit keys still win, as the README says ...
    assert pipeline.preset_overrides == {"settle.step": "fixed"}
    assert len(pipeline.warnings) == 1  # ... but the user is told, on one line, which ones
    warning = pipeline.warnings[0]
    assert "settle.preset 'fast'" in warning and "settle.step: 'fixed'" in warning and "\n" not in warning
    assert pipeline.describe()["settle"]["preset_overrides"] == {"settle.step": "fixed"}  # report.json says so


def test_precise_overridden_by_stiffness_and_markers(plugins):
    pipeline = c1_with({"preset": "precise"}, plugins)
    assert pipeline.preset_overrides == {"settle.stiffness": 100.0, "settle.step": "fixed", "particles[0].markers": 750}


def test_a_preset_the_file_leaves_alone_gives_no_warning(plugins):
    data = merged(SMALL, settle={"preset": "fast"})
    pipeline = build_pipeline(data, "small.yaml", lambda key: None, plugins)
    assert pipeline.warnings == [] and pipeline.preset_overrides == {}
    assert "preset_overrides" not in pipeline.describe()["settle"]
    unnamed = build_pipeline(merged(SMALL, settle={"step": "fixed"}), "small.yaml", lambda key: None, plugins)
    assert unnamed.warnings == []  # no preset named: explicit keys are just the settings


def test_study_preset_is_what_runs(plugins):
    data, locate = load_yaml(REPO / "configs" / "paper" / "c1.yaml")
    apply_preset(data, "precise")
    pipeline = build_pipeline(data, "c1.yaml", locate, plugins)
    assert pipeline.preset_overrides == {}
    assert pipeline.settle["step"] == "adaptive" and pipeline.settle["stiffness"] == 1000.0
    assert pipeline.particles[0].markers == 3000 and pipeline.particles[0].rim_density == 4.0


def test_cli_prints_the_warning_and_report_records_it(tmp_path):
    path = write_yaml(tmp_path / "p.yaml", merged(SMALL, settle={"preset": "fast", "step": "fixed"},
                                                  stop={"max_elements": 2, "fill_height": None}))
    result = CliRunner().invoke(main, ["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    assert result.exit_code == 0, result.stderr
    warnings = [line for line in result.stderr.splitlines() if line.startswith("packbed: warning: ")]
    assert len(warnings) == 1 and "settle.step" in warnings[0]
    settle = json.loads((tmp_path / "out" / "report.json").read_text())["pipeline"]["settle"]
    assert settle["preset"] == "fast" and settle["step"] == "fixed"
    assert settle["preset_overrides"] == {"settle.step": "fixed"}
