"""``packbed export --treat`` says what it is doing: each stage (treatment, union, porosity check, writing)
on stderr with its seconds, the summary on stdout; the library itself stays silent."""

from __future__ import annotations

import io
import re

import pytest

from conftest import SMALL, cli_here, fill_run, merged
from packbed import public
from packbed.output.progress import reporting, stage


@pytest.fixture(scope="module")
def run_dir(plugins, tmp_path_factory):
    data = merged(SMALL, name="progress", stop={"max_elements": 6}, settle={"preset": "fast"})
    return fill_run(data, tmp_path_factory.mktemp("progress") / "run", plugins, "progress.yaml")


SECONDS = r": \d+\.\d s( in all)?$"


def test_a_treated_export_prints_its_stages_with_seconds_on_stderr(run_dir, tmp_path):
    proc = cli_here("export", str(run_dir), "--treat", "shrink:0.99", "--out", str(tmp_path / "solid.stl"))
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    done = [line.strip() for line in lines if re.search(SECONDS, line)]
    names = [line.split(":")[0] for line in done]
    assert [n.split(" (")[0] for n in names] == ["treatment", "union", "porosity check", "writing stl", "export"], lines
    assert done[-1].endswith("s in all")
    assert "solid region" in proc.stdout and " ..." not in proc.stdout  # stages on stderr, the summary on stdout


def test_a_plain_export_prints_no_stages(run_dir, tmp_path):
    proc = cli_here("export", str(run_dir), "--out", str(tmp_path / "bed.stl"))
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr


def test_the_api_prints_nothing_unless_asked(run_dir, tmp_path, capsys):
    public.export(run_dir, tmp_path / "s.stl", treat="shrink:0.99")
    assert capsys.readouterr().err == ""
    stream = io.StringIO()
    with reporting(stream, what="mine"):
        with stage("one"):
            pass
    assert re.fullmatch(r"  one \.\.\.\n  one: \d+\.\d s\nmine: \d+\.\d s in all\n", stream.getvalue())


def test_a_failed_stage_prints_no_time_for_it():
    stream = io.StringIO()
    with pytest.raises(ValueError):
        with reporting(stream, what="all"):
            with stage("bad"):
                raise ValueError("x")
    assert stream.getvalue() == "  bad ...\n"


def test_the_study_says_it_writes_its_page_after_the_sweep(tmp_path, monkeypatch):
    import types

    import packbed.study as study
    import packbed.sweep.run as sweep_run

    monkeypatch.setattr(study, "load_study", lambda *a, **k: None)
    monkeypatch.setattr(sweep_run, "run_sweep", lambda *a, **k: types.SimpleNamespace(failed=[]))
    monkeypatch.setattr(study, "rewrite_validation", lambda runs, docs, cases: docs / "validation.md")
    monkeypatch.setattr(study, "revision", lambda: "x")
    stream = io.StringIO()
    with reporting(stream):
        page, _ = study.run_study(tmp_path / "s.yaml", tmp_path, tmp_path / "docs")
    assert page == tmp_path / "docs" / "validation.md"
    assert re.search(r"validation page .*: \d+\.\d s$", stream.getvalue().strip())
