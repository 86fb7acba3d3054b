"""The contacts analyser on beds built by hand, whose contacts, coordination and orientation are known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from beds import hand_context
from packbed.kernels.rotation import matrices, random_quaternion
from packbed.solids.proximity import BASE, WALL, find_contacts
from packbed_plugins.contacts import ContactsAnalyser, axis_cosines

CYLINDER = [{"shape": "cylinder", "diameter": 1.0, "height": 1.0}]
SPHERE = [{"shape": "sphere", "diameter": 1.0}]
RING = [{"shape": "raschig_ring", "diameter": 1.0, "height": 1.0, "inner_diameter": 0.5}]
#: A quaternion turning local z onto world x: a cylinder lying down.
LYING = [math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0]


def analyser(**values) -> ContactsAnalyser:
    return ContactsAnalyser(**{**{k: p.default for k, p in ContactsAnalyser.params.items()}, **values})


def pairs(contacts) -> dict[tuple[int, int], int]:
    return {(int(a), int(b)): k for k, (a, b) in enumerate(zip(contacts.element, contacts.other))}


@pytest.mark.parametrize("delta", [-0.005, 0.02, 0.08])
def test_side_by_side_cylinders_give_their_gap_point_and_normal(plugins, delta):
    ctx = hand_context(plugins, 8.0, CYLINDER, [[-0.5, 0.0, 1.0], [0.5 - delta, 0.0, 1.0]])
    c = find_contacts(ctx.geometry, 0.01)
    assert list(pairs(c)) == [(0, 1)]
    assert c.gap[0] == pytest.approx(-delta, abs=1e-6)
    assert c.normal[0] == pytest.approx([1.0, 0.0, 0.0], abs=1e-6)
    # the middle of the approach lies halfway between the two side faces, within the faces' height
    assert c.point[0, 0] == pytest.approx(-0.5 * delta, abs=1e-6)
    assert abs(c.point[0, 1]) < 0.5 and 0.5 <= c.point[0, 2] <= 1.5


def test_a_gap_wider_than_the_tolerance_is_no_contact(plugins):
    ctx = hand_context(plugins, 8.0, CYLINDER, [[0.0, 0.0, 1.0], [0.0, 0.0, 2.02]])
    assert len(find_contacts(ctx.geometry, 0.01)) == 0
    c = find_contacts(ctx.geometry, 0.03)
    assert c.gap == pytest.approx([0.02], abs=1e-6) and c.normal[0] == pytest.approx([0, 0, 1], abs=1e-6)


def test_gap_does_not_change_when_the_pair_is_turned_as_a_whole(plugins):
    rng = np.random.default_rng(3)
    for shape, local, gap in ((CYLINDER, [[0, 0, -0.5], [0, 0, 0.5 + 0.004]], 0.004),
                              (RING, [[-0.5, 0, 0], [0.5 - 0.01, 0, 0]], -0.01)):
        q = random_quaternion(rng)
        rot = matrices(q[None, :])[0]
        centres = np.asarray(local, float) @ rot.T + [0.2, -0.1, 3.0]
        c = find_contacts(hand_context(plugins, 8.0, shape, centres, quats=[q, q]).geometry, 0.01)
        assert len(c) == 1 and c.gap[0] == pytest.approx(gap, abs=1e-5), shape
        axis = (centres[1] - centres[0]) / np.linalg.norm(centres[1] - centres[0])
        assert c.normal[0] @ axis == pytest.approx(1.0, abs=1e-4)


def test_rim_to_rim_contact_of_tilted_cylinders_is_found_between_markers(plugins):
    # two cylinders lying crosswise, one on the other: they touch at one point of their side lines
    q_x = LYING
    q_y = [math.cos(math.pi / 4), -math.sin(math.pi / 4), 0.0, 0.0]  # local z onto world y
    ctx = hand_context(plugins, 8.0, CYLINDER, [[0, 0, 0.5], [0, 0, 1.5 + 0.003]], quats=[q_x, q_y])
    c = find_contacts(ctx.geometry, 0.01, points=500)  # sparse points: the climb must find the touching point
    k = pairs(c)[(0, 1)]
    assert c.gap[k] == pytest.approx(0.003, abs=1e-6)
    assert c.point[k] == pytest.approx([0.0, 0.0, 1.0015], abs=1e-4)


def test_wall_and_base_contacts(plugins):
    rc = 2.0
    centres = [[rc - 0.5 + 0.004, 0.0, 0.5 - 0.002], [0.0, 0.0, 0.52], [0.0, rc - 0.5 - 0.003, 2.0]]
    c = find_contacts(hand_context(plugins, 2 * rc, SPHERE, centres).geometry, 0.01)
    p = pairs(c)
    assert set(p) == {(0, WALL), (0, BASE), (2, WALL)}  # element 1: 0.02 above the base, no contact
    assert c.gap[p[(0, WALL)]] == pytest.approx(-0.004, abs=1e-6)
    assert c.gap[p[(0, BASE)]] == pytest.approx(-0.002, abs=1e-6)
    assert c.gap[p[(2, WALL)]] == pytest.approx(0.003, abs=1e-6)
    assert c.normal[p[(2, WALL)]] == pytest.approx([0, 1, 0], abs=1e-6)
    assert c.normal[p[(0, BASE)]] == pytest.approx([0, 0, -1])
    assert np.hypot(*c.point[p[(2, WALL)], :2]) == pytest.approx(rc - 0.0015, abs=1e-6)


def test_a_kernel_without_outside_distance_still_gives_overlaps(plugins, monkeypatch):
    """The test cube's kernel returns -1 outside and has no surface kernel: overlaps are found, gaps are not."""
    import importlib
    from pathlib import Path

    from packbed.plugin.manager import load_plugins

    monkeypatch.syspath_prepend(str(Path(__file__).parent / "plugins"))  # importable, as numba's cache needs
    fixture_cube = importlib.import_module("fixture_cube")
    cubes = load_plugins((fixture_cube,), entry_points=False)
    table = [{"shape": "fixture_cube", "half": 0.4}]
    ctx = hand_context(cubes, 8.0, table, [[0, 0, 1], [0.8 - 0.03, 0, 1], [0, 0, 1.8 + 0.005]])
    c = find_contacts(ctx.geometry, 0.01)
    assert list(pairs(c)) == [(0, 1)]
    assert c.gap[0] == pytest.approx(-0.03, abs=0.01)


def test_simple_cubic_spheres_have_coordination_six_inside(plugins):
    # a 5 x 5 x 5 lattice of touching spheres, spacing 1 Dp, in a column wide enough to leave them off the wall
    grid = np.arange(-2, 3, dtype=float)
    centres = np.array([[x, y, z + 0.5] for x in grid for y in grid for z in range(5)])
    ctx = hand_context(plugins, 12.0, SPHERE, centres)
    result = analyser(tolerance=0.01, top_margin=0.0, points=2000).analyse(ctx)
    per = np.array(result["coordination"]["per_element"])
    inner = np.all(np.abs(centres[:, :2]) < 1.5, axis=1) & (centres[:, 2] > 1) & (centres[:, 2] < 4)
    assert set(per[inner]) == {6}
    corner = np.all(np.abs(centres[:, :2]) == 2, axis=1) & (centres[:, 2] == 0.5)
    assert set(per[corner]) == {3}
    assert result["counts"]["element_pairs"] == 3 * 5 * 5 * 4
    assert result["counts"]["base"] == 25 and result["counts"]["wall"] == 0
    assert sum(result["coordination"]["distribution"]["all"]) == len(centres)
    assert result["coordination"]["mean"] == pytest.approx(2 * 300 / 125)
    assert max(abs(g) for g in result["contacts"]["gap"]) < 1e-6


def test_order_parameter_and_angles(plugins):
    centres = [[x, 0.0, 0.5] for x in (-2.0, 0.0, 2.0)] + [[x, 0.0, 3.0] for x in (-2.0, 0.0, 2.0)]
    upright = [1.0, 0.0, 0.0, 0.0]
    quats = [upright] * 3 + [LYING] * 3
    ctx = hand_context(plugins, 8.0, CYLINDER, centres, quats=quats)
    result = analyser(top_margin=0.0).analyse(ctx)
    o = result["orientation"]
    assert o["theta"] == pytest.approx([0.0] * 3 + [90.0] * 3, abs=1e-6)
    assert o["order_parameter"] == pytest.approx(0.25)  # half at S = 1, half at S = -1/2
    assert o["histogram"]["counts"][0] == 3 and o["histogram"]["counts"][-1] == 3
    # an isotropic set of axes has S near 0
    rng = np.random.default_rng(1)
    cos = axis_cosines(np.array([random_quaternion(rng) for _ in range(20000)]))
    assert abs(np.mean(1.5 * cos**2 - 0.5)) < 0.02


def test_radial_profile_splits_wall_zone_from_interior(plugins):
    rc = 3.0
    # one pair touching at the wall, one pair touching at the axis
    centres = [[rc - 0.5, 0.0, 0.5], [rc - 0.5, 0.0, 1.5], [0.0, 0.0, 0.5], [0.0, 0.0, 1.5], [0.0, 0.0, 4.0]]
    ctx = hand_context(plugins, 2 * rc, CYLINDER, centres)
    result = analyser(top_margin=1.0, wall_zone=1.0).analyse(ctx)
    c = result["coordination"]
    assert result["elements_counted"] == 4  # the one at z = 4 is within top_margin of the top
    assert c["interior"] == 1.0 and c["wall_zone"] == 1.0 and c["wall_contacts_wall_zone"] == 1.0
    r = result["radial"]
    ring = [k for k, n in enumerate(r["elements"]) if n]
    assert len(ring) == 2 and r["xi_lo"][ring[0]] == 0.5 and r["xi_hi"][ring[-1]] >= rc - 0.25
    assert r["wall_contacts"][ring[0]] == 1.0 and r["wall_contacts"][ring[-1]] == 0.0


def test_contacts_analyser_runs_on_every_shipped_shape(plugins, build, tmp_path):
    from conftest import SMALL, merged
    from packbed.runs.runner import execute

    for index, particle in enumerate( ({"shape": "cylinder", "diameter": 1.0, "height": 1.0},
                     {"shape": "raschig_ring", "diameter": 1.0, "height": 1.0, "inner_diameter": 0.5},
                     {"shape": "sphere", "diameter": 1.0})):
        data = merged(SMALL, particles=[{**particle, "markers": 750}],
                      analysers=[{"analyser": "contacts", "points": 1000, "top_margin": 0.0}])
        report = execute(build(data), plugins, tmp_path / str(index))
        result = report["analysers"]["contacts"]
        assert result["counts"]["element_pairs"] > 0 and result["counts"]["base"] > 0, particle
        assert result["coordination"]["mean"] > 0.5, particle
        # settled elements rest on something: every contact reported is within the tolerance
        assert max(result["contacts"]["gap"]) < 0.01
