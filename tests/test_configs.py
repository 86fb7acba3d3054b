"""Every shipped pipeline in configs/ loads, and runs (cut to a few elements); the paper ones are SPEC section 3."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import REPO
from packbed.kernels import settle as K

# configs/sweeps holds sweep files, not pipelines: test_sweep.py checks every member they expand to
CONFIGS = sorted(p for p in (REPO / "configs").glob("**/*.yaml") if p.relative_to(REPO / "configs").parts[0] != "sweeps")
IDS = [str(path.relative_to(REPO / "configs")) for path in CONFIGS]


def test_configs_exist():
    names = set(IDS)
    assert "quickstart.yaml" in names
    assert {f"paper/c{i}.yaml" for i in range(1, 7)} <= names


@pytest.mark.parametrize("path", CONFIGS, ids=IDS)
def test_config_loads(plugins, path: Path):
    from packbed.pipeline import load_pipeline

    pipeline = load_pipeline(path, plugins)
    assert pipeline.name and pipeline.particles and pipeline.stages
    assert pipeline.stop.fill_height is not None or pipeline.stop.max_elements is not None


@pytest.mark.parametrize("path", CONFIGS, ids=IDS)
def test_config_runs(plugins, path: Path):
    """The pipeline as written, but stopped after three elements and without analysers."""
    from packbed.engine import Run
    from packbed.pipeline import build_pipeline
    from packbed.config.yamlio import load_yaml

    data, locate = load_yaml(path)
    data["stop"] = {"max_elements": 3, "fill_height": None}
    data["analysers"] = []
    pipeline = build_pipeline(data, str(path), locate, plugins)
    run = Run(pipeline, plugins)
    bed = run.fill()
    assert len(bed) == 3
    assert np.all(bed.status == K.STATUS_REST)
    assert all(len(r["stages"]) == len(pipeline.stages) for r in run.state.records)
    assert np.all(bed.centres[:, 2] > 0.0)


# SPEC section 3: the six published cases
PAPER = {1: (10.0, 0.0), 2: (15.0, 0.0), 3: (20.0, 0.0), 4: (10.0, 1.0), 5: (15.0, 1.0), 6: (20.0, 1.0)}
PUBLISHED = {"stiffness": 100.0, "time_step": 1e-3, "eps_translation": 1e-5, "eps_rotation": 1e-5,
             "mobility_translation": 1.0, "mobility_rotation": 1.0, "step": "fixed"}


@pytest.mark.parametrize("case", PAPER)
def test_paper_configs_are_the_published_cases(plugins, case):
    from packbed.pipeline import load_pipeline

    pipeline = load_pipeline(REPO / "configs" / "paper" / f"c{case}.yaml", plugins)
    diameter, f_cf = PAPER[case]
    assert pipeline.column_diameter == diameter
    assert [p.shape.describe() for p in pipeline.particles] == [{"shape": "cylinder", "diameter": 1.0, "height": 1.0}]
    assert pipeline.particles[0].markers == 750
    for key, value in PUBLISHED.items():
        assert getattr(pipeline.settle, key) == value, key
    assert pipeline.stop.fill_height == 20.0
    forces = [[f.describe() for f in stage.forces] for stage in pipeline.stages]
    if f_cf == 0.0:  # loose: one gravity stage
        assert forces == [[{"force": "gravity", "magnitude": 1.0}]]
    else:  # dense: gravity, gravity + centrifugal, gravity again
        gravity = {"force": "gravity", "magnitude": 1.0}
        assert forces == [[gravity], [gravity, {"force": "centrifugal", "magnitude": f_cf}], [gravity]]
