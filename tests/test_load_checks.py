"""Bed and report files are checked on load (issue 13): a damaged one is one line and exit 2, never a crash
(exit 1) and never an export of NaN coordinates or collapsed bodies passed off as whole (exit 0)."""

from __future__ import annotations

import io
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from conftest import SMALL, fill_run, merged
from packbed.cli import main

PIPELINE = merged(SMALL, name="loadcheck", stop={"max_elements": 5, "fill_height": None},
                  analysers=["geometric", "centres"])


@pytest.fixture(scope="module")
def finished(plugins, tmp_path_factory) -> Path:
    return fill_run(merged(PIPELINE), tmp_path_factory.mktemp("loadcheck") / "run", plugins, "loadcheck.yaml")


def copy_of(finished: Path, tmp_path: Path) -> Path:
    target = tmp_path / "run"
    shutil.copytree(finished, target)
    return target


def assert_one_line(result, *fragments: str) -> str:
    assert result.exit_code == 2, (result.exit_code, result.stderr, result.exception)
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("packbed: error: "), result.stderr
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    return lines[0]


def damage_report(report: dict, how: str) -> object:
    if how == "list":
        return [report]
    if how == "string":
        return "report"
    if how == "no-pipeline":
        return {k: v for k, v in report.items() if k != "pipeline"}
    if how == "pipeline-null":
        return {**report, "pipeline": None}
    if how == "counts-strings":
        return {**report, "counts": {"elements": "5", "step_capped": "0"}}
    if how == "counts-list":
        return {**report, "counts": [5]}
    if how == "timings-strings":
        return {**report, "timings": {"fill": "fast"}}
    if how == "bed-height-string":
        return {**report, "bed_height": "tall"}
    if how == "seed-float":
        return {**report, "seed": 1.5}
    if how == "analysers-list":
        return {**report, "analysers": ["geometric"]}
    if how == "analyser-not-object":
        return {**report, "analysers": {"geometric": 3}}
    if how == "params-list":
        return {**report, "analysers": {k: {**v, "params": [1]} for k, v in report["analysers"].items()}}
    if how == "result-missing-keys":
        return {**report, "analysers": {k: {"analyser": v["analyser"]} for k, v in report["analysers"].items()}}
    if how == "curve-objects":
        geometric = report["analysers"]["geometric"]
        curve = {**geometric["curve"], "h": [{"h": 1}] * len(geometric["curve"]["h"])}
        return {**report, "analysers": {**report["analysers"], "geometric": {**geometric, "curve": curve}}}
    if how == "centres-not-lists":
        centres = report["analysers"]["centres"]
        return {**report, "analysers": {**report["analysers"], "centres": {**centres, "x": 3}}}
    raise AssertionError(how)


REPORT_DAMAGE = ["list", "string", "no-pipeline", "pipeline-null", "counts-strings", "counts-list", "timings-strings",
                 "bed-height-string", "seed-float", "analysers-list", "analyser-not-object", "params-list",
                 "result-missing-keys", "curve-objects", "centres-not-lists"]


@pytest.mark.parametrize("how", REPORT_DAMAGE)
def test_malformed_report_is_one_line(finished, tmp_path, how):
    run_dir = copy_of(finished, tmp_path)
    path = run_dir / "report.json"
    path.write_text(json.dumps(damage_report(json.loads(path.read_text()), how)))
    before = sorted(p.name for p in run_dir.iterdir())
    assert_one_line(CliRunner().invoke(main, ["report", str(run_dir)]), "report.json")
    assert sorted(p.name for p in run_dir.iterdir()) == before  # no plot written from a damaged report


def test_truncated_report_is_one_line(finished, tmp_path):
    run_dir = copy_of(finished, tmp_path)
    path = run_dir / "report.json"
    path.write_text(path.read_text()[:100])
    assert_one_line(CliRunner().invoke(main, ["report", str(run_dir)]), "report.json")


def test_the_report_of_a_whole_run_still_reads(finished, tmp_path):
    run_dir = copy_of(finished, tmp_path)
    result = CliRunner().invoke(main, ["report", str(run_dir)])
    assert result.exit_code == 0, result.stderr
    assert "not plotted, no result of their analyser" in result.stdout  # radial, overlap, axial are not in it
    assert "'radial'" in result.stdout and "'geometric'" not in result.stdout


def rewrite_bed(run_dir: Path, **changes) -> None:
    path = run_dir / "bed.npz"
    with np.load(path, allow_pickle=False) as data:
        arrays = {name: data[name] for name in data.files}
    header = json.loads(bytes(arrays["header"]).decode())
    for name, value in changes.items():
        if name in ("column_diameter", "kind_table"):
            header[name] = value
        else:
            arrays[name] = value(arrays[name]) if callable(value) else value
    arrays["header"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    path.write_bytes(buffer.getvalue())


def nan_centre(centres):
    centres = centres.copy()
    centres[2, 1] = np.nan
    return centres


def zero_quat(quats):
    quats = quats.copy()
    quats[1] = 0.0
    return quats


def long_quat(quats):
    return quats * 2.0


BED_DAMAGE = {
    "nan-centre": ({"centres": nan_centre}, "non-finite centre"),
    "inf-centre": ({"centres": lambda c: np.where(c > 0.5, np.inf, c)}, "non-finite centre"),
    "zero-quaternion": ({"quats": zero_quat}, "quaternion of length 0"),
    "unnormalised-quaternion": ({"quats": long_quat}, "not a rotation"),
    "kinds-shorter": ({"kinds": lambda k: k[:-2]}, "3 elements, but centres has shape"),
    "kinds-out-of-range": ({"kinds": lambda k: k + 3}, "kinds outside"),
    "quats-wrong-width": ({"quats": lambda q: q[:, :3]}, "quats has shape"),
    "centres-1d": ({"centres": lambda c: c.ravel()}, "centres must be"),
    "status-odd": ({"status": lambda s: s + 7}, "status values"),
    "diameter-nan": ({"column_diameter": float("nan")}, "column_diameter"),
    "diameter-negative": ({"column_diameter": -1.0}, "column_diameter"),
    "kind-table-empty": ({"kind_table": []}, "kind table"),
    "kind-table-strings": ({"kind_table": ["cylinder"]}, "kind table"),
}


@pytest.mark.parametrize("name", BED_DAMAGE)
def test_damaged_bed_is_refused_on_export(finished, tmp_path, name):
    changes, fragment = BED_DAMAGE[name]
    run_dir = copy_of(finished, tmp_path)
    rewrite_bed(run_dir, **changes)
    out = tmp_path / "bed.stl"
    assert_one_line(CliRunner().invoke(main, ["export", str(run_dir), "--out", str(out)]), "bed.npz", fragment)
    assert not out.exists()


def test_whole_bed_still_exports(finished, tmp_path):
    run_dir = copy_of(finished, tmp_path)
    result = CliRunner().invoke(main, ["export", str(run_dir), "--out", str(tmp_path / "bed.stl")])
    assert result.exit_code == 0, result.stderr
    assert (tmp_path / "bed.stl").stat().st_size > 0
