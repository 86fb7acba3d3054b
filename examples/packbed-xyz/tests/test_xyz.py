"""The exporter's own tests: the file it writes, and its options working from packbed's command line with no
edit of packbed (``packbed export RUN --format xyz --option KEY=VALUE``), bad ones refused in one line."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from packbed.solids.bed import Bed
from packbed.cli import main
from packbed_xyz import XyzExporter

PIPELINE = {
    "name": "tiny",
    "seed": 5,
    "column": {"diameter": 4.0},
    "particles": [{"shape": "cylinder", "diameter": 1.0, "height": 1.0, "markers": 300}],
    "settle": {"step": "adaptive"},
    "stop": {"fill_height": None, "max_elements": 10},
    "analysers": [],
}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    from packbed.plugin.manager import load_plugins
    from packbed.pipeline import build_pipeline
    from packbed.runs.runner import execute

    plugins = load_plugins()
    out = tmp_path_factory.mktemp("run") / "tiny"
    execute(build_pipeline(json.loads(json.dumps(PIPELINE)), "tiny.yaml", lambda key: None, plugins), plugins, out)
    return out


def export(*args):
    return CliRunner().invoke(main, ["export", *map(str, args)])


def read_xyz(path):
    lines = path.read_text().splitlines()
    return int(lines[0]), lines[1], [line.split() for line in lines[2:]]


def test_registered_through_its_entry_point():
    from packbed.plugin.manager import load_plugins

    plugins = load_plugins()
    assert isinstance(plugins.exporters.get("xyz"), XyzExporter)
    assert plugins.exporters.source("xyz") == "xyz"


def test_defaults_write_every_centre_and_quaternion(run_dir):
    result = export(run_dir, "--format", "xyz")
    assert result.exit_code == 0, result.output
    bed = Bed.load(run_dir / "bed.npz")
    n, header, rows = read_xyz(run_dir / "bed.xyz")
    assert n == len(bed) == len(rows) and "orientation:R:4" in header
    values = np.array([[float(v) for v in row[1:]] for row in rows])
    assert {row[0] for row in rows} == {"cylinder"}
    assert np.allclose(values[:, :3], bed.centres, rtol=1e-5) and np.allclose(values[:, 3:], bed.quats, atol=1e-5)


def test_options_from_the_command_line(run_dir, tmp_path):
    out = tmp_path / "scaled.xyz"
    result = export(run_dir, "--format", "xyz", "--out", out, "--option", "precision=3",
                    "--option", "units_scale=0.005", "--option", "orientation=false")
    assert result.exit_code == 0, result.output
    bed = Bed.load(run_dir / "bed.npz")
    _, header, rows = read_xyz(out)
    assert "orientation" not in header and "units_scale=0.005" in header
    assert all(len(row) == 4 for row in rows)  # species and position only
    for row, centre in zip(rows, bed.centres):
        for text, value in zip(row[1:], centre * 0.005):
            assert text == f"{value:.3g}"  # three significant digits, in metres


def test_the_exporters_options_are_listed():
    result = CliRunner().invoke(main, ["plugins"])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    start = lines.index(next(line for line in lines if line.startswith("export xyz:")))
    listed = [line.split()[1].rstrip(":") for line in lines[start + 1:start + 4]]
    assert listed == ["precision", "units_scale", "orientation"]


@pytest.mark.parametrize("option, words", [
    ("precision=0", ["export xyz: option 'precision'", "must be an integer >= 1 and <= 17, got 0"]),
    ("precision=high", ["option 'precision'", "got 'high'"]),
    ("units_scale=-1", ["option 'units_scale'", "> 0"]),
    ("colour=red", ["export xyz: option 'colour': unknown; allowed: precision, units_scale, orientation"]),
    ("precison=3", ["did you mean 'precision'?"]),
    ("precision", ["write KEY=VALUE"]),
])
def test_a_bad_option_is_one_line_with_exit_code_2(run_dir, tmp_path, option, words):
    out = tmp_path / "x.xyz"
    result = export(run_dir, "--format", "xyz", "--out", out, "--option", option)
    assert result.exit_code == 2
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("packbed: error: ")
    for word in words:
        assert word in result.stderr, (word, result.stderr)
    assert not out.exists()
