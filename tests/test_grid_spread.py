"""The neighbour grid with a 1:5 size spread: cells sized by the kinds' typical radius, queries padded by the
largest, and every query still finds exactly the elements a search of the whole bed finds."""

from __future__ import annotations

import numpy as np
import pytest

from packbed.solids.geometry import BedGeometry
from packbed.kernels.grid import gather_near


@pytest.fixture(scope="module")
def spread_geometry(plugins):
    sphere = plugins.shapes.get("sphere")
    rng = np.random.default_rng(3)
    geometry = BedGeometry([sphere(diameter=0.6)], column_radius=5.0, height_hint=8.0, max_bounding_radius=1.5)
    for _ in range(1500):
        diameter = float(np.exp(rng.uniform(np.log(0.6), np.log(3.0))))  # 1:5
        r = 5.0 * np.sqrt(rng.random())
        theta = 2 * np.pi * rng.random()
        centre = np.array([r * np.cos(theta), r * np.sin(theta), 8.0 * rng.random()])
        geometry.add(0, centre, np.array([1.0, 0.0, 0.0, 0.0]), shape=sphere(diameter=diameter))
    return geometry


def test_cells_follow_the_kind_and_queries_the_largest(spread_geometry):
    g = spread_geometry
    assert g.cell == pytest.approx(0.6) and g.reach == pytest.approx(1.5)
    assert g.brad[: g.n].max() > 1.4 and g.brad[: g.n].min() < 0.35


@pytest.mark.parametrize("reach", [0.3, 0.8, 1.5])
def test_every_query_finds_what_the_whole_bed_holds(spread_geometry, reach):
    g = spread_geometry
    rng = np.random.default_rng(int(10 * reach))
    scratch = np.empty(g.n, dtype=np.int64)
    out = np.empty(g.n, dtype=np.int64)
    centres, brad = g.centres[: g.n], g.brad[: g.n]
    skin = 0.2
    for _ in range(300):
        x, y, z = rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-1, 9)
        count = gather_near(x, y, z, reach, skin, g.reach, g.centres, g.brad, g.head, g.next, g.origin, g.cell,
                            scratch, out)
        found = set(out[:count].tolist())
        limit = reach + brad + skin
        want = set(np.flatnonzero(np.sum((centres - [x, y, z]) ** 2, axis=1) < limit**2).tolist())
        assert found == want


def test_a_small_query_reads_fewer_elements_than_on_a_grid_sized_for_the_largest(spread_geometry, plugins):
    from packbed.kernels.grid import gather_box

    g = spread_geometry
    coarse = BedGeometry(g.shapes, 5.0, height_hint=8.0, max_bounding_radius=1.5, cell_radius=1.5)
    for j in range(g.n):
        coarse.add(0, g.centres[j], g.quats[j], shape=g.shape_of(j))
    scratch = np.empty(g.n, dtype=np.int64)
    visited = {}
    for name, grid in (("typical", g), ("largest", coarse)):
        total = 0
        for j in range(0, g.n, 7):
            x, y, z = grid.centres[j]
            box = 0.3 + 0.2 + grid.reach
            total += gather_box(x - box, y - box, z - box, x + box, y + box, z + box, grid.head, grid.next,
                                grid.origin, grid.cell, scratch)
        visited[name] = total
    assert visited["typical"] < 0.6 * visited["largest"]


def test_undrawn_grids_are_the_grids_of_before(plugins):
    """Without drawn shapes the cells are twice the largest radius, as before (the bed hashes pin the beds)."""
    cylinder, sphere = plugins.shapes.get("cylinder"), plugins.shapes.get("sphere")
    g = BedGeometry([cylinder(), sphere(diameter=0.5)], 5.0)
    assert g.cell == 2.0 * cylinder().bounding_radius() * 1.0000001
    assert 0.5 * g.cell == g.reach
