"""Every input checked before the run (issue 13): values the schema allows but arithmetic or the engine cannot.

Each case was a crash (exit 1), a run that failed half-way, or a bed frozen in
mid-air passed off as whole (exit 0); each must now be refused before the run
with one line naming the key and the limit.
"""

from __future__ import annotations

import pytest
import yaml
from click.testing import CliRunner

from packbed.cli import main
from packbed.config.yamlio import parse_yaml

BASE = "stop: {max_elements: 3, fill_height: null}\nanalysers: []\n"


def refused(tmp_path, section: str, *fragments: str) -> str:
    (tmp_path / "p.yaml").write_text(BASE + section + "\n")
    result = CliRunner().invoke(main, ["run", str(tmp_path / "p.yaml"), "--out", str(tmp_path / "out"), "--quiet"])
    assert result.exit_code == 2, (result.exit_code, result.stderr, result.exception)
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("packbed: error: "), result.stderr
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    assert not (tmp_path / "out").exists()  # refused before anything was written
    return lines[0]


@pytest.mark.parametrize("section, fragments", [
    # arithmetic on values the schema allows used to raise OverflowError / ZeroDivisionError (exit 1)
    ("column: {diameter: 1.0e+308}", ("column.diameter", "cell grid")),
    ("settle: {stiffness: 5.0e-324}", ("settle.stiffness", "sink")),
    ("particles: [{shape: cylinder, height: 5.0e-324}]", ("particles[0]",)),  # too thin (or the shape check's mesh)
    ("settle: {mobility_translation: 5.0e-324}", ("settle.mobility_translation", "rest band")),
    ("settle: {mobility_rotation: 5.0e-324}", ("settle.mobility_rotation", "rest band")),
    ("stages: [{forces: [{force: gravity, magnitude: 5.0e-324}]}]", ("stages[0]", "too small")),
], ids=["diameter-overflow", "stiffness-tiny", "height-tiny", "mobility-t-tiny", "mobility-r-tiny", "gravity-tiny"])
def test_extreme_values_are_refused_not_crashed(tmp_path, section, fragments):
    refused(tmp_path, section, *fragments)


@pytest.mark.parametrize("section, fragments", [
    # non-finite state mid-run
    ("settle: {stiffness: 1.0e+20}", ("settle.stiffness", "must be <=", "float64 spacing", "rest band")),
    ("settle: {mobility_rotation: 1.0e+308}", ("settle.mobility_rotation", "must be >=", "float64 resolution")),
    # froze every element in mid-air and exited 0
    ("settle: {time_step: 1.0e+154}", ("settle.time_step", "must be >=", "float64 resolution")),
    ("settle: {mobility_translation: 1.0e+308}", ("settle.mobility_translation", "float64 resolution")),
    # a rest band kept in range by a huge eps: the step's solve would overflow
    ("settle: {time_step: 1.0e+154, eps_translation: 1.0e+152, eps_rotation: 1.0e+152}",
     ("settle.time_step", "step matrix", "square root of the largest float64")),
    # no orientation fits, after seconds of spawning
    ("column: {diameter: 1.001}", ("column.diameter", "must be >= 1.04", "orientation", "100000")),
], ids=["stiffness-1e20", "mobility-r-1e308", "dt-1e154", "mobility-t-1e308", "dt-eps-huge", "diameter-1.001"])
def test_values_the_engine_cannot_run_are_refused_with_the_limit(tmp_path, section, fragments):
    refused(tmp_path, section, *fragments)


def test_limits_keep_the_documented_range_open(build):
    """The refusals must not reach into what docs/stability.md measured as clean."""
    from conftest import SMALL, merged

    for sections in ({"settle": {"stiffness": 1e6}}, {"settle": {"stiffness": 1.0}}, {"settle": {"time_step": 0.1}},
                     {"column": {"diameter": 1.1}}, {"settle": {"mobility_rotation": 1e3}}):
        build(merged(SMALL, **sections))


def test_numbers_as_people_write_them():
    data, _ = parse_yaml("a: 1e-3\nb: 1e20\nc: -2E+1\nd: 1.0e-3\ne: 10\nf: '1e-3'\ng: e5\n", "x.yaml")
    assert data == {"a": 1e-3, "b": 1e20, "c": -20.0, "d": 1e-3, "e": 10, "f": "1e-3", "g": "e5"}
    assert isinstance(data["e"], int)
    assert yaml.safe_load("a: 1e-3")["a"] == "1e-3"  # what plain YAML 1.1 reads, for the record


def test_exponent_numbers_run(plugins):
    from packbed.pipeline import build_pipeline

    data, locate = parse_yaml(BASE + "settle: {time_step: 1e-3, stiffness: 1e2, eps_translation: 1e-5}\n", "p.yaml")
    pipeline = build_pipeline(data, "p.yaml", locate, plugins)
    assert pipeline.settle.time_step == 1e-3 and pipeline.settle.stiffness == 100.0


def test_particle_unknown_key_lists_every_allowed_key(tmp_path):
    line = refused(tmp_path, "particles: [{shape: cylinder, fractoin: 1}]", "particles[0].fractoin")
    for key in ("diameter", "height", "markers", "fraction", "rim_density", "shape"):
        assert key in line, key
    assert "did you mean 'fraction'" in line


def test_narrow_column_message_does_not_contradict_itself(tmp_path):
    line = refused(tmp_path, "column: {diameter: 1.00009}", "column.diameter", "must be >")
    threshold = float(line.split("must be > ")[1].split()[0])
    got = float(line.rsplit("got ", 1)[1])
    assert not got > threshold  # the value shown as refused is not above the value shown as needed


def test_too_thin_ring_says_so(tmp_path):
    # the shape contract's mesh check may refuse it first; either way no impossible marker count is asked for
    line = refused(tmp_path, "particles: [{shape: raschig_ring, inner_diameter: 0.999999}]", "particles[0]")
    assert "markers >=" not in line and "e+15" not in line  # no marker count beyond the allowed 200,000


def test_particle_keys_leave_the_pipeline_name_alone(build):
    from conftest import SMALL, merged

    assert build(merged(SMALL, name="tiny")).name == "tiny"  # the key check once reused the name's variable
