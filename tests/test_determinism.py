"""SPEC section 2: the same seed and scene give the same bed, bit for bit, on the same machine."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import SMALL, cli_here, merged, run_cli, write_yaml
from packbed.solids.bed import Bed

SCENES = {
    "cylinders": {},
    # several kinds, a field force and three stages: every random draw and kernel path
    "mixed dense": {
        "particles": [
            {"shape": "cylinder", "markers": 400, "fraction": 2.0},
            {"shape": "raschig_ring", "inner_diameter": 0.5, "markers": 400},
            {"shape": "sphere", "diameter": 0.8, "markers": 300},
        ],
        "stages": [
            {"name": "gravity", "forces": ["gravity"]},
            {"name": "press", "forces": ["gravity", {"force": "centrifugal", "magnitude": 1.0}]},
            {"name": "relax", "forces": ["gravity"]},
        ],
    },
}


def fill(small_run, seed: int, scene: str) -> Bed:
    return small_run(seed=seed, stop={"max_elements": 25, "fill_height": None}, **SCENES[scene]).fill()


def same_bed(a: Bed, b: Bed) -> bool:
    return (
        np.array_equal(a.kinds, b.kinds)
        and np.array_equal(a.centres, b.centres)
        and np.array_equal(a.quats, b.quats)
        and np.array_equal(a.status, b.status)
    )


@pytest.mark.parametrize("scene", SCENES)
def test_same_seed_same_bed(small_run, scene):
    first, second = fill(small_run, 5, scene), fill(small_run, 5, scene)
    assert len(first) == 25
    assert same_bed(first, second)


@pytest.mark.parametrize("scene", SCENES)
def test_other_seed_other_bed(small_run, scene):
    first, other = fill(small_run, 5, scene), fill(small_run, 6, scene)
    assert len(other) == 25
    # not one element in the same place: the seed drives every spawn
    assert not np.any(np.all(first.centres == other.centres, axis=1))


def test_mixed_scene_uses_every_kind(small_run):
    bed = fill(small_run, 5, "mixed dense")
    assert set(bed.kinds.tolist()) == {0, 1, 2}


def test_cli_runs_are_identical_and_match_the_library(tmp_path, small_run):
    data = merged(SMALL, seed=11, stop={"max_elements": 15, "fill_height": None})
    pipeline_file = write_yaml(tmp_path / "det.yaml", data)
    beds = []
    # "a" in a fresh interpreter (its own hash seed, its own import order), "b" through the CLI in this one
    for name, cli in (("a", run_cli), ("b", cli_here)):
        result = cli("run", str(pipeline_file), "--out", str(tmp_path / name), "--quiet")
        assert result.returncode == 0, result.stderr
        beds.append(Bed.load(tmp_path / name / "bed.npz"))
    assert len(beds[0]) == 15
    assert same_bed(beds[0], beds[1])
    assert (tmp_path / "a" / "bed.csv").read_bytes() == (tmp_path / "b" / "bed.csv").read_bytes()
    # a fresh interpreter gives what this one gives
    here = small_run(seed=11, stop={"max_elements": 15, "fill_height": None}).fill()
    assert same_bed(beds[0], here)


def test_cli_seed_option_overrides_the_file(tmp_path, small_run):
    pipeline_file = write_yaml(tmp_path / "det.yaml", merged(SMALL, seed=11, stop={"max_elements": 8, "fill_height": None}))
    result = cli_here("run", str(pipeline_file), "--seed", "12", "--out", str(tmp_path / "s"), "--quiet")
    assert result.returncode == 0, result.stderr
    bed = Bed.load(tmp_path / "s" / "bed.npz")
    assert same_bed(bed, small_run(seed=12, stop={"max_elements": 8, "fill_height": None}).fill())
    assert not same_bed(bed, small_run(seed=11, stop={"max_elements": 8, "fill_height": None}).fill())
