"""The axial porosity and centre-distribution analysers on beds built by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from packbed.plugin.analyser import AnalysisContext
from packbed_plugins.axial import Axial
from packbed_plugins.centres import Centres
from beds import hand_context

SIGMAS = 4.5


def context_for(plugins, diameter, kind_table, centres, kinds=None, seed: int = 9) -> AnalysisContext:
    return hand_context(plugins, diameter, kind_table, centres, kinds=kinds, seed=seed)


def make(cls, **values):
    return cls(**{**{k: p.default for k, p in cls.params.items()}, **values})


def test_axial_profile_of_a_stack_of_upright_cylinders(plugins):
    # a wide cylinder on the base, a narrow one on it: each slice's porosity is one minus an area ratio
    kinds = [{"shape": "cylinder", "diameter": 1.6, "height": 1.0},
             {"shape": "cylinder", "diameter": 1.0, "height": 1.0}]
    ctx = context_for(plugins, 2.0, kinds, [[0.0, 0.0, 0.5], [0.0, 0.0, 1.5]], kinds=[0, 1])
    result = make(Axial, thickness=0.25, points_per_slice=4000).analyse(ctx)
    z_lo, z_hi = np.array(result["z_lo"]), np.array(result["z_hi"])
    p, err = np.array(result["porosity"]), np.array(result["stderr"])
    top = 1.5 + math.hypot(0.5, 0.5)  # highest centre plus the narrow cylinder's bounding radius
    assert z_lo[0] == 0.0 and z_hi[-1] >= top > z_lo[-1]
    np.testing.assert_allclose(result["z"], 0.5 * (z_lo + z_hi))
    exact = np.where(z_hi <= 1.0, 1.0 - 0.8**2, np.where(z_hi <= 2.0, 1.0 - 0.5**2, 1.0))
    assert np.all(np.abs(p - exact) <= SIGMAS * err + 1e-12)
    assert np.all(p[z_lo >= 2.0] == 1.0)
    assert result["points"] == [4000] * len(p)
    np.testing.assert_allclose(err, np.sqrt(p * (1 - p) / 4000))


def test_axial_range_can_be_given(plugins):
    ctx = context_for(plugins, 2.0, [{"shape": "cylinder"}], [[0.0, 0.0, 0.5]])
    result = make(Axial, thickness=0.5, points_per_slice=500, z_min=0.25, z_max=1.25).analyse(ctx)
    assert result["z_lo"] == [0.25, 0.75] and result["z_hi"] == [0.75, 1.25]
    empty = make(Axial, z_min=3.0, z_max=2.0).analyse(ctx)
    assert empty["porosity"] is None and "empty range" in empty["error"]


def test_centres_top_view_and_radial_histogram(plugins):
    rc = 2.0
    centres = [[1.5, 0.0, 0.5], [0.0, -1.5, 0.5], [0.0, 0.0, 0.5], [0.3, 0.4, 1.5], [-1.45, 0.0, 2.5]]
    ctx = context_for(plugins, 2 * rc, [{"shape": "cylinder"}], centres)
    result = make(Centres, bin_width=0.25).analyse(ctx)
    assert result["elements"] == 5 and result["x"][4] == -1.45 and result["z"][3] == 1.5 and result["kind"] == [0] * 5
    assert (result["z_min"], result["z_max"], result["column_radius"]) == (0.0, 2.5, rc)
    h = result["radial"]
    assert h["xi_lo"][0] == 0.0 and h["xi_hi"][-1] == rc and len(h["counts"]) == 8
    # xi = Rc - r: 0.5, 0.5, 2.0 (the axis), 1.5, 0.55
    # xi = Rc (the axis) belongs to the last bin, which np.histogram closes on the right
    expected = np.histogram([0.5, 0.5, 2.0, 1.5, 0.55], bins=np.arange(0, 2.01, 0.25))[0]
    assert h["counts"] == expected.tolist() and sum(h["counts"]) == 5
    k = 2  # the bin [0.5, 0.75) holds three centres
    volume = math.pi * ((rc - 0.5) ** 2 - (rc - 0.75) ** 2) * 2.5
    assert h["counts"][k] == 3 and h["density"][k] == pytest.approx(3 / volume)


def test_centres_in_a_height_window(plugins):
    centres = [[0.0, 0.0, 0.5], [1.0, 0.0, 1.5], [0.0, 1.0, 2.5]]
    ctx = context_for(plugins, 4.0, [{"shape": "cylinder"}], centres)
    result = make(Centres, z_min=1.0, z_max=2.0).analyse(ctx)
    assert result["elements"] == 1 and result["x"] == [1.0] and result["y"] == [0.0]
    assert sum(result["radial"]["counts"]) == 1
