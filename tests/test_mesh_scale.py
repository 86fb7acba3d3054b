"""A mesh kind with a drawn scale: one distance grid for every element, each scaled in the kernel.

A uniform scale s maps depth(x; s) = s depth(x / s; 1) with the normal unchanged, so a variant of a
mesh shape keeps its kind's grid and markers (docs/plugins.md, the mesh family). Before, each drawn
element built and stored a grid of its own (61 MB per element for the bean at 0.01 Dp).
"""

from __future__ import annotations

import numpy as np

from conftest import REPO
from packbed.config import distributions as dist
from packbed.toolkit.surface import evaluate

BEAN = REPO / "configs/examples/meshes/bean.stl"


def _bean(plugins, **values):
    return plugins.shapes.get("mesh")(file=str(BEAN), grid_spacing=0.02, **values)


def test_a_rescaled_mesh_is_the_mesh_built_at_that_scale(plugins):
    root = _bean(plugins, diameter=0.8)
    scaled = dist.variant(root, {"diameter": 1.1})
    built = _bean(plugins, diameter=1.1)  # its own grid, at its own spacing: agrees to the grid's resolution
    ratio = 1.1 / 0.8
    assert np.isclose(scaled.volume(), built.volume(), rtol=1e-9)
    assert np.isclose(scaled.bounding_radius(), built.bounding_radius(), rtol=1e-9)
    assert np.allclose(scaled.markers(300), ratio * root.markers(300))
    assert np.isclose(scaled.min_feature(), ratio * root.min_feature())
    rng = np.random.default_rng(5)
    points = rng.uniform(-0.7, 0.7, size=(4000, 3))
    a = evaluate(type(scaled).kernel, points, scaled.kernel_params())
    b = evaluate(type(built).kernel, points, built.kernel_params())
    near = np.abs(b[:, 0]) < 0.05
    assert near.sum() > 200
    assert np.abs(a[near, 0] - b[near, 0]).max() < 0.5 * 0.02 * ratio  # half a (scaled) spacing
    # exactly the scaled kernel of the root: depth s d(x / s), the same normal
    c = evaluate(type(root).kernel, points / ratio, root.kernel_params())
    assert np.allclose(a[:, 0], ratio * c[:, 0], rtol=1e-12, atol=1e-15)
    assert np.allclose(a[:, 1:], c[:, 1:], rtol=1e-12, atol=1e-15)
    # no grid of its own: its kernel vector is a view of the root's buffer
    assert np.shares_memory(scaled.kernel_params(), root.kernel_params())


def test_drawn_scales_share_one_grid_in_the_bed(small_run):
    run = small_run(particles=[{"shape": "mesh", "file": str(BEAN), "grid_spacing": 0.02, "markers": 300,
                                "scale": {"distribution": "uniform", "min": 0.6, "max": 0.9}}],
                    stop={"max_elements": 6, "fill_height": None})
    bed = run.fill()
    g = run.geometry
    assert len(set(bed.drawn[:, 0].tolist())) == 6  # every element its own scale
    grid = run.shapes[0].kernel_params().size
    assert g._param_used < 2 * grid  # one grid for the kind and its six variants, not seven
    for j in range(g.n):
        assert g.params_of(j)[0] == bed.drawn[j, 0] / run.shapes[0].values["scale"]
        assert g.brad[j] == g.shape_of(j).bounding_radius()


def test_other_drawn_values_build_their_own_shape(plugins):
    root = _bean(plugins, diameter=0.8)
    finer = dist.variant(root, {"grid_spacing": 0.03})
    assert not np.shares_memory(finer.kernel_params(), root.kernel_params())
    assert finer.kernel_params()[0] == 1.0


def test_a_second_shape_of_the_same_solid_reads_the_grid_the_first_sampled(plugins):
    """A sweep worker's next member (or a notebook's next fill) of one mesh: the grid is sampled once per process,
    and a different spacing or size (another solid) gets its own."""
    first = _bean(plugins, diameter=0.9)._grid
    again = _bean(plugins, diameter=0.9)._grid
    assert again is first and not first.flags.writeable
    finer = plugins.shapes.get("mesh")(file=str(BEAN), grid_spacing=0.015, diameter=0.9)._grid
    larger = _bean(plugins, diameter=1.2)._grid
    assert finer is not first and finer.size > first.size
    assert larger is not first and not np.array_equal(larger, first)
