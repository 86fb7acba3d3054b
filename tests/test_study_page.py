"""`packbed study` and docs/validation.md (issue 13): images are images, no path of the machine, options checked."""

from __future__ import annotations

import re
from pathlib import Path

from click.testing import CliRunner

from conftest import REPO, SMALL, merged
from packbed.cli import main
from packbed.study import main_command, write_validation

IMAGE = re.compile(r"!\[[^\]]*\]\(([^)]+)\)")
MACHINE_PATH = re.compile(r"(?<![\w.])/(work|tmp|root|home)/")


def test_the_validation_page_embeds_only_images_that_exist():
    page = (REPO / "docs" / "validation.md").read_text()
    links = IMAGE.findall(page)
    assert links
    for link in links:
        assert link.endswith(".png"), link
        assert (REPO / "docs" / link).is_file(), link
    assert not MACHINE_PATH.search(page), MACHINE_PATH.search(page).group(0)


def test_the_generator_writes_png_links_and_no_machine_path(plugins, tmp_path):
    from packbed.pipeline import build_pipeline
    from packbed.runs.runner import execute

    runs = tmp_path / "runs"
    pipeline = build_pipeline(merged(SMALL, name="c1", stop={"max_elements": 5, "fill_height": None},
                                     analysers=["geometric", "centres"]), "c1.yaml", lambda key: None, plugins)
    report = execute(pipeline, plugins, runs / "c1")
    command = main_command(["study", "--runs", str(runs), "--docs", str(tmp_path / "docs"), "--jobs", "2"])
    path = write_validation({"c1": report}, runs, tmp_path / "docs", command=command, wall=60.0, preset=None)
    page = path.read_text()
    links = IMAGE.findall(page)
    assert any("centres_top" in link for link in links)
    for link in links:
        assert link.endswith(".png") and (path.parent / link).is_file(), link
    assert str(tmp_path) not in page and not MACHINE_PATH.search(page)
    assert "packbed study --runs RUNS_DIR --docs DOCS_DIR --jobs 2" in page
    assert "RUNS_DIR" in page.split("## Global porosity")[0]  # the placeholder is explained


def test_an_older_study_command_loses_its_machine_path(plugins, tmp_path):
    """study.json of an earlier run still holds the absolute path: the page must not repeat it."""
    assert main_command(["study", "--runs", "/srv/cluster/study_runs", "--jobs", "2"]) == "packbed study --runs RUNS_DIR --jobs 2"
    assert main_command(["study", "--runs=runs/x"]) == "packbed study --runs=runs/x"


def test_empty_cases_are_one_line():
    result = CliRunner().invoke(main, ["study", "--cases", ",,,"])
    assert result.exit_code == 2 and len(result.stderr.splitlines()) == 1, (result.exit_code, result.stderr)
    assert "--cases" in result.stderr


def test_report_only_needs_no_configs_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no configs/paper here
    result = CliRunner().invoke(main, ["study", "--report-only", "--runs", str(tmp_path / "runs")])
    assert result.exit_code == 2, result.stderr
    assert "study.json" in result.stderr and "configs" not in result.stderr
    malformed = tmp_path / "runs"
    malformed.mkdir()
    (malformed / "study.json").write_text("[1, 2]")
    result = CliRunner().invoke(main, ["study", "--report-only", "--runs", str(malformed)])
    assert result.exit_code == 2 and "malformed" in result.stderr, result.stderr


def test_study_runs_need_their_configs(tmp_path):
    result = CliRunner().invoke(main, ["study", "--configs", str(tmp_path / "nowhere"), "--cases", "c1"])
    assert result.exit_code == 2 and "nowhere" in result.stderr, result.stderr
    assert Path(tmp_path / "nowhere").exists() is False
