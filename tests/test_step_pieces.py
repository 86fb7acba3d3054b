"""Each compiled piece of a settle step against its NumPy twin (tests/naive.py), on whole arrays.

The neighbour list, the free path of a fall, the contact assembly (F, M and
the 6x6 stiffness K), the semi-implicit step and the rest test are compiled
functions of their own (packbed/kernels/); here each is called directly at
many poses among frozen elements and compared with a twin that shares no code.
"""

from __future__ import annotations

import numpy as np
import pytest

import naive
from packbed.kernels.assembly import assemble_contacts
from packbed.kernels.layout import new_memory, new_pair_seeds
from packbed.kernels.freefall import free_path
from packbed.kernels.neighbours import active_neighbours, new_neighbour_list, refresh_neighbours
from packbed.kernels.rotation import quat_to_matrix
from packbed.kernels.step import STRETCH_BELOW, at_rest, cap_travel, semi_implicit_step, step_size, stretched_step, travel_of

C4_STAGES = [
    {"name": "gravity", "forces": ["gravity"]},
    {"name": "press", "forces": ["gravity", {"force": "centrifugal", "magnitude": 1.0}]},
]


def crowded(small_run, n_frozen: int = 14, seed: int = 11, **settle):
    """A run with ``n_frozen`` cylinders frozen at random poses low in a Dc = 4 column, and their twins."""
    run = small_run(settle={"step": "fixed", **settle}, stages=C4_STAGES)
    rng = np.random.default_rng(seed)
    frozen = []
    for _ in range(n_frozen):
        centre = np.array([*rng.uniform(-1.3, 1.3, 2), rng.uniform(0.5, 2.0)])
        quat = naive.random_unit_quats(rng, 1)[0]
        run.geometry.add(0, centre, quat)
        frozen.append(naive.Element(naive.cylinder(), centre, quat))
    return run, frozen, rng


def rotation(quat) -> np.ndarray:
    R = np.empty((3, 3))
    quat_to_matrix(np.ascontiguousarray(quat, dtype=np.float64), R)
    return R


def test_neighbour_list_matches_every_element_tried(small_run):
    run, frozen, rng = crowded(small_run)
    g = run.geometry
    cfg = run._settings[0][0]
    for _ in range(60):
        centre = np.array([*rng.uniform(-1.5, 1.5, 2), rng.uniform(0.0, 3.0)])
        neighbours, rebuilt = refresh_neighbours(centre, cfg["bounding_radius"], cfg["skin"], g.frozen(),
                                                 new_neighbour_list(4))  # too small: it must grow
        assert rebuilt
        n_active = active_neighbours(centre, cfg["bounding_radius"], g.frozen(), neighbours)
        listed, active = naive.neighbour_lists(centre, cfg["bounding_radius"], cfg["skin"], g.centres[: g.n],
                                               g.brad[: g.n])
        np.testing.assert_array_equal(np.sort(neighbours.near[: neighbours.count[0]]), listed)
        np.testing.assert_array_equal(np.sort(neighbours.active[:n_active]), active)
        # within a skin of the build it is kept; a skin away it is rebuilt
        again, rebuilt = refresh_neighbours(centre + [0.5 * cfg["skin"], 0.0, 0.0], cfg["bounding_radius"],
                                            cfg["skin"], g.frozen(), neighbours)
        assert not rebuilt and again.count[0] == neighbours.count[0]
        _, rebuilt = refresh_neighbours(centre + [1.01 * cfg["skin"], 0.0, 0.0], cfg["bounding_radius"], cfg["skin"],
                                        g.frozen(), neighbours)
        assert rebuilt


def test_free_path_matches_twin(small_run):
    run, frozen, rng = crowded(small_run)
    g = run.geometry
    cfg = run._settings[0][0]
    markers = run.markers[0]
    paths = []
    for _ in range(60):
        centre = np.array([*rng.uniform(-1.2, 1.2, 2), rng.uniform(0.6, 5.0)])
        quat = naive.random_unit_quats(rng, 1)[0]
        direction = rng.normal(size=3) * [0.3, 0.3, 1.0] - [0.0, 0.0, 1.0]
        direction /= np.linalg.norm(direction)
        got = free_path(centre, rotation(quat), markers, *direction, cfg, g.frozen(), np.empty(4096, dtype=np.int64))
        want = naive.free_path(centre, quat, markers, direction, cfg["column_radius"], cfg["lookahead"],
                               cfg["bounding_radius"], g.centres[: g.n], g.brad[: g.n])
        assert got == pytest.approx(want, rel=1e-12, abs=1e-12)
        paths.append(want)
    paths = np.array(paths)
    assert (paths == 0).sum() > 5 and (paths > 0).sum() > 20  # blocked and free poses both tested


@pytest.mark.parametrize("stage_index, edge_check", [(0, False), (0, True), (1, True)])
def test_contact_assembly_matches_twin(small_run, stage_index, edge_check):
    """F, M and every entry of K (upper triangle), with edge markers and a field force."""
    run, frozen, rng = crowded(small_run, edge_check=edge_check)
    g = run.geometry
    stage = run.stages[stage_index]
    settings = run._settings[0].copy()
    settings[0]["n_fields"] = stage.n_fields
    cfg = settings[0]
    element = run.kind_elements[0]
    assert run.contact.model[0].py_func.__name__ == "no_contact"  # the markers alone: the model adds nothing
    edges = [g.edge_store[s: s + n] for s, n in zip(g.edge_start[: g.n], g.edge_len[: g.n])]
    assert all(len(e) > 0 for e in edges)  # stored always, tested by the kernel with edge_check only
    if not edge_check:
        edges = []
    field = None
    if stage.n_fields:
        field = lambda p: np.array([p[0], p[1], 0.0]) / np.hypot(p[0], p[1])  # noqa: E731  F_CF = 1
    touching = 0
    for _ in range(40):
        centre = np.array([*rng.uniform(-1.4, 1.4, 2), rng.uniform(0.3, 2.5)])
        quat = naive.random_unit_quats(rng, 1)[0]
        R = rotation(quat)
        neighbours, _ = refresh_neighbours(centre, cfg["bounding_radius"], cfg["skin"], g.frozen(), new_neighbour_list(256))
        n_active = active_neighbours(centre, cfg["bounding_radius"], g.frozen(), neighbours)
        near_base = centre[2] - cfg["bounding_radius"] < 0.0
        near_wall = np.hypot(centre[0], centre[1]) + cfg["bounding_radius"] > cfg["column_radius"]
        K, gen = np.zeros((6, 6)), np.zeros(6)
        contacts, exact, deepest = assemble_contacts(centre, R, element.mover, g.frozen(), stage.forces, settings,
                                                     neighbours, n_active, near_base, near_wall,
                                                     new_pair_seeds(256), run.contact, new_memory(1), K, gen)
        want = naive.contact_assembly(centre, quat, element.markers, stage.uniform, cfg["stiffness"],
                                      cfg["column_radius"], frozen, edges, naive.cylinder(), field, cfg["field_scale"])
        assert contacts == want["contacts"] and exact == 0
        assert deepest == pytest.approx(want["max_depth"], abs=1e-12)
        np.testing.assert_allclose(gen[:3], want["force"], rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(gen[3:], want["moment"], rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(K, np.triu(want["K"]), rtol=1e-10, atol=1e-9)
        touching += want["contacts"] > 0
    assert touching > 20


def test_semi_implicit_step_matches_twin():
    rng = np.random.default_rng(5)
    for _ in range(50):
        J = rng.normal(size=(rng.integers(0, 12), 6))
        K_full = rng.uniform(10.0, 1e4) * J.T @ J
        force, moment = rng.normal(size=3), rng.normal(size=3)
        h, cf, cm = rng.uniform(1e-4, 1e-1), rng.uniform(0.2, 5.0), rng.uniform(0.2, 5.0)
        dq = np.zeros(6)
        semi_implicit_step(np.triu(K_full), np.concatenate([force, moment]), h, cf, cm, dq, np.empty((7, 6)))
        np.testing.assert_allclose(dq, naive.semi_implicit_step(K_full, force, moment, h, cf, cm), rtol=1e-9, atol=1e-14)


def test_stretched_step_travels_its_target_and_no_further():
    """The solved step sized by its travel (settle.step_sizing: solved): against stiff contacts it is
    lengthened until it travels the target, never beyond the target or h_max; one that travels enough is
    the plain semi-implicit step."""
    rng = np.random.default_rng(12)
    radius, target, cf, cm = 0.7, 0.01, 1.0, 1.0
    stretched = 0
    for _ in range(200):
        J = rng.normal(size=(rng.integers(0, 8), 6))
        K_full = rng.uniform(10.0, 1e4) * J.T @ J
        gen = np.concatenate([rng.normal(size=3), rng.normal(size=3)]) * rng.uniform(0.01, 10.0)
        h, h_max = 10.0 ** rng.uniform(-3, -1), 1.0
        plain = naive.semi_implicit_step(K_full, gen[:3], gen[3:], h, cf, cm)
        dq = np.zeros(6)
        taken = stretched_step(np.triu(K_full), gen.copy(), h, h_max, target, cf, cm, radius, dq, np.empty((7, 6)),
                               np.empty((7, 6)))
        solved = naive.semi_implicit_step(K_full, gen[:3], gen[3:], taken, cf, cm)
        # the step solved at the length taken, shortened to the target where it goes beyond
        np.testing.assert_allclose(dq, solved * min(1.0, target / travel_of(solved, radius)) if taken > h else solved,
                                   rtol=1e-9, atol=1e-14)
        assert h <= taken <= h_max
        if travel_of(plain, radius) >= STRETCH_BELOW * target:
            assert taken == h
        else:
            assert travel_of(dq, radius) <= target * (1 + 1e-9)
            stretched += taken > h
            if taken < h_max:
                assert travel_of(dq, radius) > travel_of(plain, radius)
    assert stretched > 30
    # at h_max already: the step as sized
    dq = np.zeros(6)
    assert stretched_step(np.zeros((6, 6)), np.ones(6), 1.0, 1.0, target, cf, cm, radius, dq, np.empty((7, 6)),
                          np.empty((7, 6))) == 1.0


def test_travel_cap_and_step_size(small_run):
    run = small_run(settle={"step": "adaptive"})
    cfg = run._settings[0].copy()[0]
    cfg["load_travel"] = 1.0
    dq = np.array([0.3, 0.0, 0.4, 0.0, 0.0, 0.0])
    assert cap_travel(dq, 0.5, 0.1)
    np.testing.assert_allclose(dq, [0.06, 0.0, 0.08, 0.0, 0.0, 0.0], rtol=1e-14)
    assert not cap_travel(dq, 0.5, 0.2)
    # the adaptive step moves a marker max_disp, within [dt, max_step_factor dt]
    f = 3.0
    h = step_size(cfg, f, 0.0)
    assert h == pytest.approx(min(max(cfg["dt"], cfg["max_disp"] / (cfg["cf"] * f)), cfg["max_step_factor"] * cfg["dt"]))
    assert step_size(cfg, 1e-12, 0.0) == cfg["max_step_factor"] * cfg["dt"]
    assert step_size(cfg, 1e12, 0.0) == cfg["dt"]


def test_rest_test_matches_twin(small_run):
    run = small_run(settle={"step": "fixed"})
    cfg = run._settings[0][0]
    rng = np.random.default_rng(8)
    band = cfg["eps_s"] / (cfg["cf"] * cfg["dt"])
    verdicts = []
    for _ in range(200):
        force, moment = rng.normal(size=3), rng.normal(size=3)
        force *= rng.uniform(0.5, 1.5) * band / np.linalg.norm(force)
        moment *= rng.uniform(0.2, 1.2) * band / np.linalg.norm(moment)
        got = at_rest(np.linalg.norm(force), np.linalg.norm(moment), cfg)
        assert got == naive.at_rest(force, moment, cfg["dt"], cfg["cf"], cfg["cm"], cfg["eps_s"], cfg["eps_phi"])
        verdicts.append(got)
    assert 20 < sum(verdicts) < 180
