"""Report plots of a sweep with many groups stay readable: small multiples, legends outside, no PNG over
about 2,000 px, no matplotlib layout warning. Synthetic reports: no bed is filled."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image

from packbed.output.plots import MAX_PIXELS, save_figure
from packbed.sweep.ensemble import OVERLAY_GROUPS, aggregate_groups, panels, write_outputs

KNOBS = {"settle.stiffness": [30.0, 300.0, 1000.0], "settle.time_step": [0.0005, 0.002],
         "settle.eps_rotation": [1e-6, 3e-6, 3e-5, 1e-4], "particles[0].markers": [250, 1500, 3000],
         "settle.spawn_clearance": [0.1, 2.0, 5.0], "settle.eps_translation": [1e-6, 3e-6, 3e-5, 1e-4],
         "settle.step": ["adaptive"], "settle.scheme": ["explicit"], "settle.edge_check": [True]}


def report(seed: int, shift: float) -> dict:
    """A report holding what the radial and montecarlo analysers write, as numbers that depend on the seed."""
    rng = np.random.default_rng(seed)
    xi = np.linspace(0.05, 4.95, 50)
    eps = 0.4 + 0.5 * np.exp(-3 * xi) * np.cos(2 * np.pi * xi) + shift + 0.01 * rng.standard_normal(50)
    return {"pipeline": {"name": "c1", "column": {"diameter": 10.0}}, "seed": seed,
            "analysers": {
                "radial": {"analyser": "radial", "params": {}, "xi": xi.tolist(), "r_inner": (5 - xi - 0.05).tolist(),
                           "r_outer": (5 - xi + 0.05).tolist(), "porosity": eps.tolist(),
                           "stderr": [0.005] * 50, "points": [1000] * 50, "capped_rings": 0, "z_min": 5.0,
                           "z_max": 15.0, "column_radius": 5.0, "mean": float(eps.mean()), "mean_stderr": 0.001},
                "montecarlo": {"analyser": "montecarlo", "params": {}, "porosity": 0.45 + shift + 0.002 * rng.standard_normal(),
                               "stderr": 0.0004, "points": 10000, "z_min": 2.0, "z_max": 18.0}}}


def groups_46():
    """46 groups as the sensitivity sweep has them: two pipelines, then each knob's values for each."""
    values = [{"pipeline": f"../paper/{p}.yaml"} for p in ("c1", "c4")]
    for key, choices in KNOBS.items():
        values += [{"pipeline": f"../paper/{p}.yaml", key: v} for p in ("c1", "c4") for v in choices]
    values = values[:46]
    found = [(f"g{i}", v, [report(10 * i + s, 0.002 * (i % 7)) for s in range(3)], [1, 2, 3], [])
             for i, v in enumerate(values)]
    return aggregate_groups(found)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    groups = groups_46()
    assert len(groups) == 46
    out = tmp_path_factory.mktemp("report")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        paths = write_outputs({"name": "many", "keys": []}, groups, out)
    return groups, paths, [str(w.message) for w in caught]


def test_no_plot_of_46_groups_is_over_2000_px_or_warns(written):
    _, paths, caught = written
    pngs = [p for p in paths if p.suffix == ".png"]
    assert {p.name for p in pngs} >= {"porosity.png", "radial_porosity.png"}
    for path in pngs:
        assert max(Image.open(path).size) <= MAX_PIXELS + 1, path.name
    assert not [m for m in caught if "collapsed" in m or "constrained_layout" in m], caught


def test_the_porosity_plot_lists_the_groups_down_the_page(written):
    _, paths, _ = written
    (porosity,) = [p for p in paths if p.name == "porosity.png"]
    width, height = Image.open(porosity).size
    assert height > width  # one row per group, not 46 labels squeezed along x


def test_many_groups_become_one_panel_per_knob_each_small():
    found = panels(groups_46())
    names = [name for name, _, _ in found]
    assert names[0] == "base" and "stiffness" in names and "eps_rotation" in names
    assert all(len(members) <= OVERLAY_GROUPS for _, members, _ in found)
    assert sum(len(members) for _, members, _ in found) == 46
    stiffness = next(labels for name, _, labels in found if name == "stiffness")
    assert stiffness[0] == "c1 30.0"  # short labels: the values, the knob is the panel's title


def test_a_panel_of_more_than_the_overlay_limit_is_split():
    from packbed.sweep.groups import GroupResult

    groups = [GroupResult(f"g{i}", f"x={i}", {"pipeline": "a.yaml", "x": i}, [1], [], [], {}) for i in range(19)]
    found = panels(groups)
    assert [len(m) for _, m, _ in found] == [8, 8, 3]
    assert found[0][0] == "x (1/3)"


def test_a_figure_drawn_larger_is_saved_within_the_pixel_limit(tmp_path):
    fig = Figure(figsize=(30.0, 8.0))
    fig.add_subplot().plot([0, 1], [0, 1])
    path = save_figure(fig, tmp_path / "wide.png")
    assert max(Image.open(path).size) <= MAX_PIXELS + 1


def test_a_legend_of_many_runs_goes_beside_the_axes_without_collapsing_them(tmp_path):
    from packbed.output.plots import legend

    fig = Figure(figsize=(7.0, 4.8), layout="constrained")
    ax = fig.add_subplot()
    for i in range(40):
        ax.plot([0, 1], [i, i + 1], label=f"a run with a long label {i}")
    legend(ax, list(range(40)))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        path = save_figure(fig, tmp_path / "many.png")
    assert not [w for w in caught if "collapsed" in str(w.message)]
    box = ax.get_legend().get_window_extent()
    assert box.x0 >= ax.get_window_extent().x1  # beside the axes, not over the data
    assert max(Image.open(path).size) <= MAX_PIXELS + 1
