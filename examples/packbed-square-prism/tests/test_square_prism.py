"""The plugin's own tests: the contract (packbed.plugin.check_shape), its geometry, and a short fill through packbed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from packbed.plugin import check_shape
from packbed_square_prism import SquarePrism


@pytest.mark.parametrize("side, height", [(0.8, 1.0), (1.0, 0.3), (0.5, 2.0)])
def test_passes_every_check(side, height):
    assert check_shape(SquarePrism(side=side, height=height)) == []


def test_a_wrong_bounding_radius_is_caught():
    class Tight(SquarePrism):
        def bounding_radius(self):
            return 0.5 * self.values["height"]

    failures = check_shape(Tight())
    assert failures and "check 'bounding'" in failures[0]


def test_volume_and_edges():
    prism = SquarePrism(side=0.8, height=1.0)
    assert math.isclose(prism.volume(), prism.mesh().volume)
    edges = prism.edge_markers(750)
    # every edge marker lies on two faces at once
    on_faces = (np.isclose(np.abs(edges[:, :2]), 0.4).sum(axis=1) + np.isclose(np.abs(edges[:, 2]), 0.5))
    assert len(edges) > 0 and (on_faces >= 2).all()


def test_registered_through_its_entry_point():
    from packbed.plugin.manager import load_plugins

    plugins = load_plugins()
    assert plugins.shapes.get("square_prism") is SquarePrism
    assert plugins.shapes.source("square_prism") == "square_prism"


def test_fills_a_small_column():
    from packbed.engine import Run
    from packbed.plugin.manager import load_plugins
    from packbed.pipeline import build_pipeline

    plugins = load_plugins()
    data = {
        "seed": 3,
        "column": {"diameter": 4.0},
        "particles": [{"shape": "square_prism", "side": 0.8, "height": 1.0, "markers": 400}],
        "settle": {"preset": "fast"},
        "stop": {"max_elements": 12, "fill_height": None},
        "analysers": [],
    }
    run = Run(build_pipeline(data, "prism.yaml", lambda key: None, plugins), plugins)
    bed = run.fill()
    assert len(bed) == 12
    assert (bed.status == 0).all()  # every prism came to rest
    assert bed.centres[:, 2].max() < 4.0  # stacked, not spread through the air
